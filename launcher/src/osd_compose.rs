//! `vantage bench compose`: cluttered frames made from OSD's learn frames, a development set
//! for clutter that holds nothing of the test split.
//!
//! OSD's learn split has boxes, stacked boxes, occluded and cylindric objects, but none of the
//! test split's mixed and complex scenes, where objects stand touching or a few millimetres
//! apart. A composite takes one learn frame (the base) and sets down beside its objects whole
//! objects of other learn frames (donors: standing, clear of their neighbours and hidden
//! nowhere in their own image), at a gap drawn from `0..=max_gap` between footprints, then
//! renders them into the base's depth image: each donor point goes through the base camera's
//! intrinsics (fitted from its organised cloud), onto its pixel's ray, and the nearer surface
//! wins. Pixels its points skip (they fall on the base's pixels unevenly) are filled from a
//! smooth neighbourhood of the donor (`fill_gaps`), which can also grow its silhouette by up
//! to two pixels at an edge. The donor is turned about the table's normal so that the base
//! camera sees the side its own camera saw, and is placed only where it keeps its range and
//! elevation to the camera roughly as recorded.
//!
//! What a composite cannot give: the Kinect's shadow beside a donor (the base's table stays
//! visible there), light and colour matched between frames, contact forces (a donor never
//! leans on or stands on another object). Footprints are the hulls of what each camera saw, so
//! the gap is between seen sides: where a donor stands before a neighbour, their unseen backs
//! may reach into it (a donor is never set straight behind one, where this is worst).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use cloud::io::{PcdEncoding, PcdFields};
use cloud::planar::{convex_hull, ConvexPolygon};
use cloud::Point;
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::osd::{
    category, frame_number, is_table, label_value, labelled_objects, split_frames, LEARN_CATEGORIES,
};
use crate::pinhole::Pinhole;

/// `vantage bench compose`'s flags.
#[derive(clap::Args, Debug)]
pub struct ComposeArgs {
    /// The mOSD folder; only its learn split is read.
    #[arg(long)]
    pub osd: PathBuf,
    /// Writes OUT/composite/compositeN.pcd (OSD's fields and labels) and
    /// OUT/composite/manifest.json; `vantage bench segment --osd OUT --split composite` scores
    /// them.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Composites made on each learn frame.
    #[arg(long, default_value_t = 2)]
    pub per_frame: usize,
    /// Objects set down in each composite (fewer where no place is found).
    #[arg(long, default_value_t = 2)]
    pub donors: usize,
    /// Largest gap between a donor's footprint and its neighbour's, metres.
    #[arg(long, default_value_t = 0.015)]
    pub max_gap: f32,
    /// Only the learn frames of this OSD category, as bases and as donors (boxes, stacked,
    /// occluded, cylindric): with `cylindric` and a small `--max-gap`, round objects touching.
    #[arg(long)]
    pub category: Option<String>,
}

/// The table's frame of one camera: origin on the plane (the table points' centroid), z up
/// towards the camera, x the camera's x laid on the plane.
#[derive(Clone, Copy, Debug)]
struct TableFrame {
    origin: Vector3<f64>,
    /// Rows: the table's axes in the camera frame.
    axes: Matrix3<f64>,
}

impl TableFrame {
    fn fit(table: &[Point]) -> Option<Self> {
        if table.len() < 1000 {
            return None;
        }
        let v = |p: &Point| Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
        let c = table.iter().map(v).sum::<Vector3<f64>>() / table.len() as f64;
        let cov = table
            .iter()
            .map(|p| (v(p) - c) * (v(p) - c).transpose())
            .sum::<Matrix3<f64>>();
        let eigen = cov.symmetric_eigen();
        let smallest = eigen.eigenvalues.imin();
        let mut z = eigen.eigenvectors.column(smallest).into_owned();
        if z.dot(&-c) < 0.0 {
            z = -z;
        }
        let x = (Vector3::x() - z * z.x).try_normalize(1e-6)?;
        let y = z.cross(&x);
        Some(Self {
            origin: c,
            axes: Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]),
        })
    }

    fn table_coords(&self, p: &Point) -> Vector3<f64> {
        self.axes * (Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)) - self.origin)
    }

    fn camera_coords(&self, q: &Vector3<f64>) -> Vector3<f64> {
        self.axes.transpose() * q + self.origin
    }

    /// The camera's centre in table coordinates.
    fn camera(&self) -> Vector3<f64> {
        self.axes * -self.origin
    }
}

/// One learn frame, read once.
struct Frame {
    name: String,
    points: Vec<Point>,
    labels: Vec<u32>,
    colors: Vec<u32>,
    width: usize,
    height: usize,
    table: TableFrame,
    /// `None` for an unorganised frame: a donor, never a base.
    camera: Option<Pinhole>,
    objects: Vec<Object>,
}

/// An object of a frame (every part of label 10·k + j), in its table's coordinates.
struct Object {
    k: u32,
    indices: Vec<usize>,
    footprint: Vec<[f32; 2]>,
    centre: [f64; 2],
    bottom: f64,
    /// Nearest point of another object, metres: a donor must stand clear in its own frame,
    /// or it brings a neighbour's occlusion with it.
    clearance: f64,
    /// Its pixels that border a nearer object in its own image (`usize::MAX` in a frame that
    /// is no image): another object hid part of it, and the hole would come with it.
    occluded_pixels: usize,
}

/// A donor must stand on its table (its lowest point this near it) …
const DONOR_STANDS_WITHIN: f64 = 0.02;
/// … clear of its frame's other objects …
const DONOR_CLEARANCE: f64 = 0.03;
/// … hidden nowhere by a nearer object (a few pixels of edge noise aside) …
const DONOR_OCCLUDED_PIXELS: usize = 10;
/// … and be seen whole enough to be worth moving.
const DONOR_MIN_POINTS: usize = 1500;
/// A donor keeps its range to the camera within these ratios (closer, its points would spread
/// over more pixels than they cover; farther, fewer) …
const RANGE_RATIO: (f64, f64) = (0.85, 1.2);
/// … and its elevation seen from the camera within this many degrees.
const ELEVATION_DEG: f64 = 8.0;
/// A donor slides from this far out from its neighbour's centre towards it, by this step,
/// metres.
const SLIDE_FROM: f64 = 0.5;
const SLIDE_STEP: f64 = 0.001;
/// Attempts at placing each donor.
const ATTEMPTS: usize = 60;

fn read_frame(path: &Path) -> Result<Frame> {
    let data = cloud::io::read_pcd(path)?;
    let raw_labels = data
        .scalar("label")
        .with_context(|| format!("{}: no label field", path.display()))?;
    let labels: Vec<u32> = raw_labels
        .iter()
        .map(|&l| label_value(l).unwrap_or(0))
        .collect();
    let colors = data
        .colors
        .clone()
        .unwrap_or_else(|| vec![0; data.points.len()]);
    let table_points: Vec<Point> = data
        .points
        .iter()
        .zip(&labels)
        .filter(|(p, &l)| p.is_finite() && is_table(l))
        .map(|(p, _)| *p)
        .collect();
    let table = TableFrame::fit(&table_points)
        .with_context(|| format!("{}: too few table points", path.display()))?;
    // A base must be a camera's image: every point on its pixel's ray to within half a pixel.
    let camera = (data.height >= 2 && data.width * data.height == data.points.len())
        .then(|| Pinhole::fit(&data.points, data.width, 1))
        .flatten()
        .filter(|c| c.worst_residual(&data.points, data.width) < 0.5);
    let organised = camera.is_some().then_some(data.width);
    let objects = objects_of(&data.points, raw_labels, &labels, &table, organised);
    Ok(Frame {
        name: path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("?")
            .to_string(),
        points: data.points,
        labels,
        colors,
        width: data.width,
        height: data.height,
        table,
        camera,
        objects,
    })
}

/// The frame's objects, as the bench scores them ([`labelled_objects`]); `width` is the
/// image's, for an organised frame.
fn objects_of(
    points: &[Point],
    raw_labels: &[f64],
    labels: &[u32],
    table: &TableFrame,
    width: Option<usize>,
) -> Vec<Object> {
    let mut objects: Vec<Object> = labelled_objects(points, raw_labels)
        .into_iter()
        .map(|(k, indices, _)| {
            let q: Vec<Vector3<f64>> = indices
                .iter()
                .map(|&i| table.table_coords(&points[i]))
                .collect();
            let flat: Vec<[f32; 2]> = q.iter().map(|v| [v.x as f32, v.y as f32]).collect();
            let n = q.len() as f64;
            Object {
                k,
                footprint: convex_hull(&flat),
                centre: [
                    q.iter().map(|v| v.x).sum::<f64>() / n,
                    q.iter().map(|v| v.y).sum::<f64>() / n,
                ],
                bottom: q.iter().map(|v| v.z).fold(f64::INFINITY, f64::min),
                clearance: f64::INFINITY,
                occluded_pixels: width.map_or(usize::MAX, |w| {
                    occluded_pixels(points, labels, w, k, &indices)
                }),
                indices,
            }
        })
        .collect();
    // Clearance by footprints: enough to tell an object standing apart from one in a group.
    for a in 0..objects.len() {
        let clearance = (0..objects.len())
            .filter(|&b| b != a)
            .map(|b| footprint_gap(&objects[a].footprint, &objects[b].footprint))
            .fold(f64::INFINITY, f64::min);
        objects[a].clearance = clearance;
    }
    objects
}

/// How many of object `k`'s pixels (`indices`) have a 4-neighbour of another object more
/// than a centimetre nearer the camera.
fn occluded_pixels(
    points: &[Point],
    labels: &[u32],
    width: usize,
    k: u32,
    indices: &[usize],
) -> usize {
    let nearer = |i: usize, n: usize| {
        n < points.len()
            && points[n].is_finite()
            && labels[n] >= 10
            && labels[n] / 10 != k
            && points[n].z < points[i].z - 0.01
    };
    indices
        .iter()
        .filter(|&&i| {
            let (x, y) = (i % width, i / width);
            (x > 0 && nearer(i, i - 1))
                || (x + 1 < width && nearer(i, i + 1))
                || (y > 0 && nearer(i, i - width))
                || nearer(i, i + width)
        })
        .count()
}

/// The distance between two convex polygons (counter-clockwise), 0 when they overlap.
fn footprint_gap(a: &[[f32; 2]], b: &[[f32; 2]]) -> f64 {
    if a.len() < 3 || b.len() < 3 {
        return f64::INFINITY;
    }
    let (pa, pb) = (ConvexPolygon::new(a), ConvexPolygon::new(b));
    if a.iter().any(|&q| pb.contains(q, 0.0)) || b.iter().any(|&q| pa.contains(q, 0.0)) {
        return 0.0;
    }
    let edges = |p: &[[f32; 2]]| -> Vec<([f64; 2], [f64; 2])> {
        (0..p.len())
            .map(|i| (to64(p[i]), to64(p[(i + 1) % p.len()])))
            .collect()
    };
    let (ea, eb) = (edges(a), edges(b));
    if ea
        .iter()
        .any(|&(p, q)| eb.iter().any(|&(r, s)| segments_cross(p, q, r, s)))
    {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for &(p, q) in &ea {
        for &(r, s) in &eb {
            best = best.min(point_segment(p, r, s)).min(point_segment(r, p, q));
        }
    }
    best
}

fn to64(p: [f32; 2]) -> [f64; 2] {
    [f64::from(p[0]), f64::from(p[1])]
}

fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

fn segments_cross(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> bool {
    let orient = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).signum()
    };
    orient(p, q, r) * orient(p, q, s) < 0.0 && orient(r, s, p) * orient(r, s, q) < 0.0
}

/// Where a donor goes in the base's table: turned by `turn` about its centre, which lands on
/// `at`.
#[derive(Clone, Copy, Debug)]
struct Placement {
    at: [f64; 2],
    turn: f64,
}

impl Placement {
    fn apply(&self, centre: [f64; 2], q: &Vector3<f64>) -> Vector3<f64> {
        let (s, c) = self.turn.sin_cos();
        let (dx, dy) = (q.x - centre[0], q.y - centre[1]);
        Vector3::new(
            self.at[0] + c * dx - s * dy,
            self.at[1] + s * dx + c * dy,
            q.z,
        )
    }

    fn footprint(&self, donor: &Object) -> Vec<[f32; 2]> {
        donor
            .footprint
            .iter()
            .map(|v| {
                let q = self.apply(
                    donor.centre,
                    &Vector3::new(f64::from(v[0]), f64::from(v[1]), 0.0),
                );
                [q.x as f32, q.y as f32]
            })
            .collect()
    }
}

/// Where a donor's slide stopped: its placement and footprint there, its range from the base
/// camera (m), and the gap (m) to the nearest footprint, object `nearest`'s.
struct Slid {
    placement: Placement,
    footprint: Vec<[f32; 2]>,
    range: f64,
    gap: f64,
    nearest: u32,
}

/// What the manifest says of one donor.
#[derive(Serialize, Deserialize)]
struct DonorRecord {
    from: String,
    object: u32,
    /// Its object number k in the composite.
    k: u32,
    beside: u32,
    gap_m: f64,
    turn_deg: f64,
    points: usize,
    /// Pixels its points skipped, filled from their neighbours ([`fill_gaps`]).
    filled: usize,
}

#[derive(Serialize, Deserialize)]
struct CompositeRecord {
    file: String,
    base: String,
    donors: Vec<DonorRecord>,
}

/// The composite being built on a base frame: its points, labels and colours, and the
/// footprints (base table coordinates) that a new donor must keep its gap to.
#[derive(Clone)]
struct Composite<'a> {
    base: &'a Frame,
    camera: Pinhole,
    points: Vec<Point>,
    labels: Vec<u32>,
    colors: Vec<u32>,
    footprints: Vec<(u32, Vec<[f32; 2]>)>,
    table_hull: ConvexPolygon,
}

impl<'a> Composite<'a> {
    fn new(base: &'a Frame, camera: Pinhole) -> Self {
        let table: Vec<[f32; 2]> = base
            .points
            .iter()
            .zip(&base.labels)
            .filter(|(p, &l)| p.is_finite() && is_table(l))
            .map(|(p, _)| {
                let q = base.table.table_coords(p);
                [q.x as f32, q.y as f32]
            })
            .collect();
        Self {
            base,
            camera,
            points: base.points.clone(),
            labels: base.labels.clone(),
            colors: base.colors.clone(),
            footprints: base
                .objects
                .iter()
                .map(|o| (o.k, o.footprint.clone()))
                .collect(),
            table_hull: ConvexPolygon::new(&convex_hull(&table)),
        }
    }

    /// Slides `donor` from half a metre out towards the footprint of `beside` along `bearing`
    /// until the nearest footprint is within `gap`; checks that it stands on the table, seen
    /// from the base camera as its own camera saw it.
    fn place(
        &self,
        donor_frame: &Frame,
        donor: &Object,
        beside: &[f32; 2],
        bearing: f64,
        gap: f64,
    ) -> Option<Slid> {
        let own_camera = donor_frame.table.camera();
        let (own_range, own_bearing) = planar_polar(own_camera, donor.centre);
        let own_elevation = own_camera.z.atan2(own_range);
        let base_camera = self.base.table.camera();
        let mut dist = SLIDE_FROM;
        let mut last: Option<Slid> = None;
        while dist > 0.0 {
            let at = [
                f64::from(beside[0]) + dist * bearing.cos(),
                f64::from(beside[1]) + dist * bearing.sin(),
            ];
            let (range, seen_bearing) = planar_polar(base_camera, at);
            let placement = Placement {
                at,
                turn: seen_bearing - own_bearing,
            };
            let footprint = placement.footprint(donor);
            let (nearest_k, nearest) = self
                .footprints
                .iter()
                .map(|(k, f)| (*k, footprint_gap(&footprint, f)))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            let here = Slid {
                placement,
                footprint,
                range,
                gap: nearest,
                nearest: nearest_k,
            };
            if nearest <= gap {
                // Never into a neighbour: a footprint that overlaps one steps back to the
                // last place that did not (at most a step beyond the gap).
                let slid = if nearest > 0.0 { here } else { last? };
                let ratio = slid.range / own_range;
                let elevation = base_camera.z.atan2(slid.range);
                let fits = (RANGE_RATIO.0..=RANGE_RATIO.1).contains(&ratio)
                    && (elevation - own_elevation).abs().to_degrees() <= ELEVATION_DEG
                    && slid
                        .footprint
                        .iter()
                        .all(|&v| self.table_hull.contains(v, -0.02));
                return fits.then_some(slid);
            }
            last = Some(here);
            dist -= SLIDE_STEP;
        }
        None
    }

    /// Renders the donor's points into the base image (the nearer surface wins) and labels
    /// them as object `k`. Returns (points shown, pixels filled); `None` when under 90 % of
    /// its points fall in the image.
    fn render(
        &mut self,
        donor_frame: &Frame,
        donor: &Object,
        placement: &Placement,
        k: u32,
    ) -> Option<(usize, usize)> {
        let (w, h) = (self.base.width, self.base.height);
        let mut nearest: Vec<Option<(f32, usize)>> = vec![None; w * h];
        let mut inside = 0usize;
        for &i in &donor.indices {
            let q = placement.apply(
                donor.centre,
                &donor_frame.table.table_coords(&donor_frame.points[i]),
            );
            let c = self.base.table.camera_coords(&q);
            if c.z <= 0.1 {
                continue;
            }
            let p = Point::new(c.x as f32, c.y as f32, c.z as f32);
            let (u, v) = self.camera.project(&p);
            let (u, v) = (u.round(), v.round());
            if u < 0.0 || v < 0.0 || u >= w as f64 || v >= h as f64 {
                continue;
            }
            inside += 1;
            let pixel = v as usize * w + u as usize;
            if nearest[pixel].is_none_or(|(z, _)| p.z < z) {
                nearest[pixel] = Some((p.z, i));
            }
        }
        if (inside as f64) < 0.9 * donor.indices.len() as f64 {
            return None;
        }
        let filled = fill_gaps(&mut nearest, w, h);
        let mut shown = 0;
        for (pixel, hit) in nearest.iter().enumerate() {
            let Some((z, i)) = *hit else { continue };
            let behind = self.points[pixel];
            if behind.is_finite() && behind.z < z - 0.005 {
                continue; // the base's surface is in front
            }
            let (u, v) = ((pixel % w) as f64, (pixel / w) as f64);
            // On the pixel's ray at the donor point's depth: an organised cloud, as a driver
            // writes it.
            self.points[pixel] = Point::new(
                ((u - self.camera.cx) * f64::from(z) / self.camera.fx) as f32,
                ((v - self.camera.cy) * f64::from(z) / self.camera.fy) as f32,
                z,
            );
            self.labels[pixel] = 10 * k + donor_frame.labels[i] % 10;
            self.colors[pixel] = donor_frame.colors[i];
            shown += 1;
        }
        Some((shown, filled))
    }
}

fn planar_polar(from: Vector3<f64>, to: [f64; 2]) -> (f64, f64) {
    let (dx, dy) = (to[0] - from.x, to[1] - from.y);
    ((dx * dx + dy * dy).sqrt(), dy.atan2(dx))
}

/// Composites from the learn frames as `args` asks; prints one line per composite and returns
/// how many it wrote.
pub fn compose(args: &ComposeArgs) -> Result<usize> {
    if !(0.0..=0.1).contains(&args.max_gap) {
        bail!("--max-gap {}: expected 0 to 0.1 m", args.max_gap);
    }
    if args.donors > 40 {
        bail!(
            "--donors {}: at most 40 (labels 10·k + j stay under 1000)",
            args.donors
        );
    }
    let mut paths = split_frames(&args.osd, "learn")?;
    if let Some(wanted) = &args.category {
        if !LEARN_CATEGORIES.iter().any(|(_, c)| c == wanted) {
            let known: Vec<&str> = LEARN_CATEGORIES.iter().map(|(_, c)| *c).collect();
            bail!("--category {wanted}: expected one of {}", known.join(", "));
        }
        paths.retain(|p| {
            p.file_stem()
                .and_then(|s| s.to_str())
                .and_then(|s| frame_number(s, "learn"))
                .is_some_and(|n| category("learn", n) == wanted)
        });
        if paths.is_empty() {
            bail!(
                "no learn frame of category {wanted} in {}",
                args.osd.display()
            );
        }
        if paths.len() < 2 {
            eprintln!(
                "only one learn frame of category {wanted}: a donor never comes from its own \
                 base, so nothing can be composed"
            );
        }
    }
    let bar = crate::progress::counting(paths.len() as u64, "frames read", true);
    // A frame that cannot serve (no label field, too little table seen) is left out, said.
    let frames: Vec<Frame> = paths
        .iter()
        .filter_map(|p| {
            bar.inc(1);
            read_frame(p)
                .map_err(|e| bar.suspend(|| eprintln!("skipping {}: {e:#}", p.display())))
                .ok()
        })
        .collect();
    bar.finish_and_clear();
    let donors: Vec<(usize, usize)> = frames
        .iter()
        .enumerate()
        .flat_map(|(f, frame)| {
            frame
                .objects
                .iter()
                .enumerate()
                .filter_map(move |(o, obj)| {
                    (obj.indices.len() >= DONOR_MIN_POINTS
                        && obj.bottom <= DONOR_STANDS_WITHIN
                        && obj.clearance >= DONOR_CLEARANCE
                        && obj.occluded_pixels <= DONOR_OCCLUDED_PIXELS)
                        .then_some((f, o))
                })
        })
        .collect();
    eprintln!(
        "{} learn frames, {} objects that can be moved (standing, {:.0} mm clear, unoccluded, ≥ {DONOR_MIN_POINTS} points)",
        frames.len(),
        donors.len(),
        DONOR_CLEARANCE * 1000.0
    );
    if donors.is_empty() {
        bail!("no learn object can be moved");
    }
    let folder = args.out.join("composite");
    std::fs::create_dir_all(&folder).with_context(|| format!("creating {}", folder.display()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut manifest = Vec::new();
    for base in &frames {
        let Some(camera) = base.camera else { continue };
        if base.objects.is_empty() {
            continue;
        }
        for _ in 0..args.per_frame {
            let mut composite = Composite::new(base, camera);
            let mut records = Vec::new();
            for d in 0..args.donors {
                let k = first_donor_k(base) + d as u32;
                if k >= 100 {
                    break; // labels 10·k + j under 1000, as OSD's
                }
                for _ in 0..ATTEMPTS {
                    let (df, dobj) = donors[rng.random_range(0..donors.len())];
                    if std::ptr::eq(&frames[df], base) {
                        continue;
                    }
                    let (_, beside) =
                        &composite.footprints[rng.random_range(0..composite.footprints.len())];
                    let Some(centre) = centre_of(beside) else {
                        continue;
                    };
                    // Beside or in front of its neighbour, not straight behind it, where the
                    // neighbour's unseen back could hold it and it would barely be seen.
                    let away = planar_polar(
                        base.table.camera(),
                        [f64::from(centre[0]), f64::from(centre[1])],
                    )
                    .1;
                    let bearing = away + rng.random_range(0.25..1.75) * std::f64::consts::PI;
                    let gap = rng.random_range(0.0..=f64::from(args.max_gap));
                    let donor = &frames[df].objects[dobj];
                    let Some(slid) = composite.place(&frames[df], donor, &centre, bearing, gap)
                    else {
                        continue;
                    };
                    let mut trial = composite.clone();
                    let Some((shown, filled)) =
                        trial.render(&frames[df], donor, &slid.placement, k)
                    else {
                        continue;
                    };
                    trial.footprints.push((k, slid.footprint));
                    composite = trial;
                    records.push(DonorRecord {
                        from: frames[df].name.clone(),
                        object: donor.k,
                        k,
                        beside: slid.nearest,
                        gap_m: slid.gap,
                        turn_deg: slid.placement.turn.to_degrees(),
                        points: shown,
                        filled,
                    });
                    break;
                }
            }
            if records.is_empty() {
                continue;
            }
            let n = manifest.len();
            let file = format!("composite{n}.pcd");
            cloud::io::write_pcd_fields(
                &folder.join(&file),
                &PcdFields {
                    points: &composite.points,
                    width: base.width,
                    height: base.height,
                    colors: Some(&composite.colors),
                    u32_fields: &[("label", &composite.labels)],
                },
                PcdEncoding::BinaryCompressed,
            )?;
            let line: Vec<String> = records
                .iter()
                .map(|r| {
                    format!(
                        "{}#{} beside #{} at {:.1} mm",
                        r.from,
                        r.object,
                        r.beside,
                        r.gap_m * 1000.0
                    )
                })
                .collect();
            println!("{file}: {} + {}", base.name, line.join(", "));
            manifest.push(CompositeRecord {
                file,
                base: base.name.clone(),
                donors: records,
            });
        }
    }
    let path = folder.join("manifest.json");
    std::fs::write(&path, serde_json::to_string_pretty(&manifest)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!("{} composites in {}", manifest.len(), folder.display());
    Ok(manifest.len())
}

/// A donor's points, turned and moved, fall on the base's pixels unevenly: some pixels get
/// two, and their neighbours none, which would show the table through the object. A pixel
/// none reached, with at least `FILL_NEIGHBOURS` of its 8 neighbours on one smooth patch of
/// the donor (depths within `FILL_SPREAD`), takes their mean depth, as a depth camera returns
/// a continuous surface; twice, so that two-pixel gaps close too. Returns the pixels filled.
fn fill_gaps(nearest: &mut [Option<(f32, usize)>], w: usize, h: usize) -> usize {
    const FILL_NEIGHBOURS: usize = 4;
    const FILL_SPREAD: f32 = 0.03;
    // Only pixels within two of the donor's can be filled in two passes.
    let Some((x0, y0, x1, y1)) = nearest
        .iter()
        .enumerate()
        .filter(|(_, hit)| hit.is_some())
        .fold(None, |b: Option<(usize, usize, usize, usize)>, (i, _)| {
            let (x, y) = (i % w, i / w);
            Some(b.map_or((x, y, x, y), |b| {
                (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y))
            }))
        })
    else {
        return 0;
    };
    let mut filled = 0;
    for _ in 0..2 {
        let mut fills = Vec::new();
        for y in y0.saturating_sub(2).max(1)..(y1 + 3).min(h.saturating_sub(1)) {
            for x in x0.saturating_sub(2).max(1)..(x1 + 3).min(w.saturating_sub(1)) {
                let pixel = y * w + x;
                if nearest[pixel].is_some() {
                    continue;
                }
                let around: Vec<(f32, usize)> = [
                    pixel - w - 1,
                    pixel - w,
                    pixel - w + 1,
                    pixel - 1,
                    pixel + 1,
                    pixel + w - 1,
                    pixel + w,
                    pixel + w + 1,
                ]
                .iter()
                .filter_map(|&n| nearest[n])
                .collect();
                if around.len() < FILL_NEIGHBOURS {
                    continue;
                }
                let (lo, hi) = around
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &(z, _)| {
                        (lo.min(z), hi.max(z))
                    });
                if hi - lo > FILL_SPREAD {
                    continue;
                }
                let z = around.iter().map(|a| a.0).sum::<f32>() / around.len() as f32;
                let source = around
                    .iter()
                    .min_by(|a, b| (a.0 - z).abs().total_cmp(&(b.0 - z).abs()))
                    .map(|a| a.1)
                    .unwrap_or(around[0].1);
                fills.push((pixel, z, source));
            }
        }
        filled += fills.len();
        for (pixel, z, source) in fills {
            nearest[pixel] = Some((z, source));
        }
    }
    filled
}

/// Donors are objects 50, 51, … of a composite (OSD's frames number theirs from 1), or follow
/// the base's highest; `compose` bounds `--donors` so that every label stays under 1000.
fn first_donor_k(base: &Frame) -> u32 {
    base.objects
        .iter()
        .map(|o| o.k + 1)
        .max()
        .unwrap_or(0)
        .max(50)
}

/// Below this gap (m) a donor and its neighbour count as touching in the bench's table.
const TOUCHING: f64 = 0.005;

/// Each object of the composites in `DIR/composite` by how near a donor stands to it, as the
/// manifest says: "touching" (a gap under 5 mm) or "near" for a donor and for the object it
/// was set down beside (the nearer of its donors); an object no donor stands by has none.
pub fn categories(dir: &Path) -> Result<std::collections::BTreeMap<(String, u32), &'static str>> {
    let mut nearest: std::collections::BTreeMap<(String, u32), f64> = Default::default();
    for record in read_manifest(dir)? {
        let frame = record.file.trim_end_matches(".pcd").to_string();
        for d in &record.donors {
            for k in [d.k, d.beside] {
                let e = nearest.entry((frame.clone(), k)).or_insert(d.gap_m);
                *e = e.min(d.gap_m);
            }
        }
    }
    let by_gap = |gap: f64| {
        if gap < TOUCHING {
            "touching (< 5 mm)"
        } else {
            "near"
        }
    };
    Ok(nearest
        .into_iter()
        .map(|(key, gap)| (key, by_gap(gap)))
        .collect())
}

/// `DIR/composite/manifest.json`, as `compose` wrote it.
fn read_manifest(dir: &Path) -> Result<Vec<CompositeRecord>> {
    let path = dir.join("composite/manifest.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (written by `vantage bench compose`)",
            path.display()
        )
    })?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a composite manifest", path.display()))
}

/// A footprint's vertex mean: where a donor's slide aims.
fn centre_of(footprint: &[[f32; 2]]) -> Option<[f32; 2]> {
    (!footprint.is_empty()).then(|| {
        let n = footprint.len() as f32;
        [
            footprint.iter().map(|v| v[0]).sum::<f32>() / n,
            footprint.iter().map(|v| v[1]).sum::<f32>() / n,
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The three learn frames the project carries (data/osd), composed with `seed`.
    fn composed(seed: u64, out: &Path) -> usize {
        let args = ComposeArgs {
            osd: Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd"),
            out: out.to_path_buf(),
            seed,
            per_frame: 1,
            donors: 2,
            max_gap: 0.015,
            category: None,
        };
        compose(&args).expect("composes")
    }

    #[test]
    fn a_category_keeps_bases_and_donors_to_its_frames() {
        // The carried frames: learn20 and learn21 are stacked (their objects touch: none can
        // be moved), learn36 cylindric (its objects can). Together they make composites.
        let args = |category: &str, out: &Path| ComposeArgs {
            osd: Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd"),
            out: out.to_path_buf(),
            seed: 3,
            per_frame: 2,
            donors: 2,
            max_gap: 0.015,
            category: Some(category.into()),
        };
        let dir = tempfile::tempdir().unwrap();
        // Stacked frames alone have no donor ...
        let err = compose(&args("stacked", dir.path())).unwrap_err();
        assert!(
            err.to_string().contains("no learn object can be moved"),
            "{err:#}"
        );
        // ... and learn36 alone nothing to set its donors beside but itself.
        assert_eq!(compose(&args("cylindric", dir.path())).unwrap(), 0);
        let err = compose(&args("mugs", dir.path())).unwrap_err();
        assert!(err.to_string().contains("--category mugs"), "{err:#}");
    }

    #[test]
    fn a_composite_is_its_base_with_real_objects_set_down_beside_its_own() {
        let dir = tempfile::tempdir().unwrap();
        let written = composed(3, dir.path());
        assert!(written >= 2, "{written} composites");
        let frames =
            crate::osd::split_frames(dir.path(), "composite").expect("the bench finds them");
        assert_eq!(frames.len(), written);
        let manifest = read_manifest(dir.path()).unwrap();
        for (path, record) in frames.iter().zip(&manifest) {
            let base_name = &record.base;
            let base = read_frame(
                &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/osd/{base_name}.pcd")),
            )
            .unwrap();
            let composite = read_frame(path).unwrap();
            assert_eq!(
                (composite.width, composite.height),
                (base.width, base.height)
            );
            let camera = base.camera.expect("an organised base");
            let mut donor_points = 0;
            for (i, (p, &l)) in composite.points.iter().zip(&composite.labels).enumerate() {
                if l >= 500 {
                    // A donor's point lies on its own pixel's ray, in front of the camera.
                    donor_points += 1;
                    let (u, v) = camera.project(p);
                    assert!(
                        (u - (i % base.width) as f64).abs() < 0.01,
                        "pixel {i}: u {u}"
                    );
                    assert!(
                        (v - (i / base.width) as f64).abs() < 0.01,
                        "pixel {i}: v {v}"
                    );
                } else if p.is_finite() {
                    // Everything else is the base as recorded, where the donor did not hide it.
                    assert_eq!(*p, base.points[i], "pixel {i}");
                    assert_eq!(l, base.labels[i], "pixel {i}");
                }
            }
            let donors = &record.donors;
            assert!(!donors.is_empty());
            assert!(
                donor_points >= 1000 * donors.len(),
                "{donor_points} donor points"
            );
            let by_gap = categories(dir.path()).unwrap();
            let frame = record.file.trim_end_matches(".pcd");
            for d in donors {
                assert_ne!(d.from, record.base, "a donor comes from another frame");
                // Within the drawn gap, or a slide's step past it where it stepped back.
                assert!(
                    d.gap_m > 0.0 && d.gap_m <= 0.015 + SLIDE_STEP,
                    "gap {}",
                    d.gap_m
                );
                for k in [d.k, d.beside] {
                    assert!(by_gap.contains_key(&(frame.to_string(), k)), "{frame} #{k}");
                }
            }
        }
    }

    #[test]
    fn the_same_seed_composes_the_same_frames_and_another_seed_others() {
        let (a, b, c) = (
            tempfile::tempdir().unwrap(),
            tempfile::tempdir().unwrap(),
            tempfile::tempdir().unwrap(),
        );
        composed(5, a.path());
        composed(5, b.path());
        composed(6, c.path());
        let bytes = |d: &tempfile::TempDir| {
            std::fs::read(d.path().join("composite/composite0.pcd")).unwrap()
        };
        assert_eq!(bytes(&a), bytes(&b));
        assert_ne!(bytes(&a), bytes(&c));
    }
}

#[cfg(test)]
mod geometry {
    use super::*;

    fn square(x: f32, y: f32, side: f32) -> Vec<[f32; 2]> {
        vec![[x, y], [x + side, y], [x + side, y + side], [x, y + side]]
    }

    #[test]
    fn footprints_are_as_far_apart_as_their_nearest_edges_and_overlapping_ones_touch() {
        let gap = footprint_gap(&square(0.0, 0.0, 0.1), &square(0.13, 0.05, 0.1));
        assert!((gap - 0.03).abs() < 1e-6, "{gap}");
        // A plus: two bars crossing with no corner inside the other.
        let bar = vec![[-0.1, -0.01], [0.1, -0.01], [0.1, 0.01], [-0.1, 0.01]];
        let upright = vec![[-0.01, -0.1], [0.01, -0.1], [0.01, 0.1], [-0.01, 0.1]];
        assert_eq!(footprint_gap(&bar, &upright), 0.0);
        assert_eq!(
            footprint_gap(&square(0.0, 0.0, 0.1), &square(0.02, 0.02, 0.05)),
            0.0
        );
    }

    #[test]
    fn a_tilted_table_gets_z_up_towards_the_camera_and_the_camera_above_it() {
        // Camera frame (z forward, y down): a table 1 m ahead, tilted, below the camera.
        let table: Vec<Point> = (0..40)
            .flat_map(|i| (0..40).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (x, z) = (-0.2 + i as f32 * 0.01, 0.8 + j as f32 * 0.01);
                Point::new(x, 0.4 + 0.3 * z, z)
            })
            .collect();
        let frame = TableFrame::fit(&table).expect("a plane");
        let camera = frame.camera();
        // The plane y = 0.4 + 0.3 z lies 0.4 / √1.09 from the camera.
        assert!(
            (camera.z - 0.4 / 1.09f64.sqrt()).abs() < 1e-4,
            "the camera stands above the table: {camera}"
        );
        for p in &table {
            assert!(frame.table_coords(p).z.abs() < 1e-4);
        }
        let back = frame.camera_coords(&frame.table_coords(&table[7]));
        assert!((back - table[7].to_vector().cast::<f64>()).norm() < 1e-6);
    }

    #[test]
    fn a_donor_is_turned_so_that_the_side_its_camera_saw_faces_the_base_camera() {
        // Table coordinates: its own camera stood on -y of it, the base camera on +x.
        let (own_camera, centre) = (Vector3::new(0.0, -1.0, 0.8), [0.0, 0.0]);
        let base_camera = Vector3::new(1.5, 0.3, 0.8);
        let at = [0.2, 0.1];
        let placement = Placement {
            at,
            turn: planar_polar(base_camera, at).1 - planar_polar(own_camera, centre).1,
        };
        let seen_side = placement.apply(centre, &Vector3::new(0.0, -0.05, 0.0));
        let far_side = placement.apply(centre, &Vector3::new(0.0, 0.05, 0.0));
        let to_base = |q: Vector3<f64>| (q.xy() - base_camera.xy()).norm();
        assert!(to_base(seen_side) < to_base(far_side) - 0.09);
        // Its centre lands where it was placed.
        let c = placement.apply(centre, &Vector3::new(0.0, 0.0, 0.0));
        assert!((c.x - at[0]).abs() < 1e-12 && (c.y - at[1]).abs() < 1e-12);
    }
}
