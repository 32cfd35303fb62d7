//! Splitting a Euclidean cluster where two objects touch: at concave creases between voxel
//! patches (in the manner of LCCP, Stein et al. 2014), keeping small parts with their neighbour.
//!
//! Objects are mostly convex seen from outside; where one touches another — a box on a box,
//! two cans side by side — the surfaces meet in a concave crease or a step. Each voxel's normal
//! (towards the sensor) is its own points' plane, or its neighbourhood's where it has too few;
//! a voxel whose own points bend straddles a crease. A link between neighbouring voxel centroids
//! a, b is a *step* when either lies in front of the other's tangent plane by more than
//! `step_sine` of its length; else *smooth* when the normals are within `concave_deg` (and
//! neither voxel is creased); else *convex* when (nₐ − n_b)·(a − b) ≥ 0 (LCCP's test), else
//! *concave*. Smooth links make patches (a face, a can's side); two patches are one part when
//! at least `convex_share` of the links across their boundary are convex, or when either is a
//! container's inside (it bends inwards), unless that joins two large patches that meet at a
//! concave boundary (a small patch convex to both would bridge them). A part smaller than
//! `min_part_voxels` (a mug's handle, noise at an edge) joins the neighbouring part it shares
//! most links with, and a part within the footprint of the parts around it that rise above it
//! (a pan's bottom) joins them.

use cloud::normals::{plane_normal, Moments};
use cloud::planar::{convex_hull, ConvexPolygon};
use cloud::Point;

use crate::cluster::{Dsu, FlatLists, Neighbours};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConvexityParams {
    /// Split clusters at concave creases at all. On OSD's learn frames it raises the mean
    /// target IoU from 0.827 to 0.914 (share ≥ 0.8 from 70.5 % to 86.6 %: stacked boxes, cans
    /// against boxes); the simulator's truth test keeps the same 5 of 69 views below IoU 0.95
    /// with the same IoUs. `false` gives the plain Euclidean clusters (and gap split).
    pub enabled: bool,
    /// Neighbouring voxels whose normals are within this angle (degrees), and neither a step
    /// nor creased, lie on one smooth surface; sharper links are convex edges or concave
    /// creases. Normals of a flat Kinect surface at 1 m scatter by a few degrees; a crease
    /// between a box's top and the side of a box on it is 90°. OSD learn: 20 best of 20–30.
    pub concave_deg: f32,
    /// Neighbouring voxel centroids are linked within this distance (m): the clustering's own
    /// 2 cm, so that a split comes from a crease, never from a gap the clustering bridged (at
    /// 1.5 cm a pot's far inside, linked to its near wall only by the rim's sparse sides, fell
    /// off as an object).
    pub link_distance: f32,
    /// Radius of the voxel normals (m): the nearest ring of a 1 cm grid and a little more;
    /// at 2 cm a crease is smoothed over too many voxels to be cut, at 1.2 cm the simulated
    /// pans' normals are noisy enough to be cut (both tried on OSD learn and the simulator).
    pub normal_radius: f32,
    /// A link is a step, and cut, when either end lies in front of the other's tangent plane by
    /// more than this share of the link's length (the sine of the angle the link leaves the
    /// surface by). LCCP's angle test keeps links between parallel normals, so the front of a
    /// box set back on a wider box (or a can before a box) stays linked to the front below it;
    /// on a convex surface each end lies behind the other's plane, on one flat surface within
    /// the normals' scatter of it.
    pub step_sine: f32,
    /// Two smooth patches are one part when at least this share of the links across their
    /// boundary is convex: a box's edge is convex all along, a crease between objects concave
    /// nearly all along, with a few links where the normals blend over `normal_radius`.
    pub convex_share: f32,
    /// Convex links join patches directly (LCCP's rule: any path of convex or smooth links
    /// makes one part) rather than by the share across their boundary.
    pub convex_links_join: bool,
    /// A smooth patch is a container's inside, joined to every patch it meets, when its mean
    /// curvature along its links, −Σ (nᵢ − nⱼ)·(pᵢ − pⱼ) / Σ |pᵢ − pⱼ|², bends inwards by at
    /// least this (1/m). Links around a cylinder of radius R average about 1/(2R), those along
    /// its axis add nothing: 1 takes walls up to 50 cm across (a frying pan's far wall, only
    /// 4 cm high, at 2 the simulated scene 1's pan parted); a flat face is 0 ± its noise
    /// averaged over all its links ...
    pub inside_curvature: f32,
    /// ... out of at least this many links.
    pub inside_min_links: usize,
    /// A voxel's normal is its own points' plane when it has at least this many points (a
    /// Kinect at 0.7 m puts about 80 in a 1 cm face), else its neighbourhood's. A plane through
    /// fewer noisy points is itself noise: at 6 a third of the simulator's voxels (sparser, at
    /// 1–1.5 m) came out creased and its pans fell apart; 20–40 alike on OSD learn's frames.
    pub voxel_normal_points: u32,
    /// ... and when they are that flat: surface variation λ₀ / (λ₀ + λ₁ + λ₂) at most this
    /// (0 a plane, 1/3 isotropic). A 1 cm patch with 1.5 mm noise is about 0.02; one across a
    /// right-angled crease 0.1 or more.
    pub voxel_normal_curvature: f32,
    /// Two large patches (at least `min_part_voxels`, neither a container's inside) that meet
    /// across a concave boundary (at least `APART_MIN_LINKS` links, fewer than `convex_share`
    /// of them convex) are not made one part by the joins across patch boundaries: no chain
    /// of them through the small patches between (a rim's strip, a crease's blended normals,
    /// a mug's inside seen past a tin beside it) joins the two. Joins are taken surest first
    /// (by their share of convex links; an inside's by the length of its boundary), and a
    /// join that would break this is left out. The later merges (small or thin parts into
    /// their neighbour, a container's bottom) do not ask: held to it too, they changed the
    /// development sets by ±0.001. Measured (mean target IoU, before → now): OSD learn 0.952
    /// → 0.961; learn composites (`vantage bench compose --seed 1`) 0.876 → 0.893; learn's
    /// round objects set down touching (`--category cylindric --max-gap 0.005 --seed 1`)
    /// 0.792 → 0.832, with no object worse by 0.05 in these three; dense composites (`--seed
    /// 5 --donors 6`) 0.803 → 0.837, 5 objects worse; the simulator's truth test keeps the
    /// same 3 of 69 views below 0.95. Held out: composites of `--seed 2` 0.888 → 0.911 (1
    /// object worse by 0.05, 25 better), round ones of `--seed 2` 0.803 → 0.839 (6 worse, 35
    /// better); OSD's test split 0.780 → 0.792, 65.1 % →
    /// 69.2 % at ≥ 0.8 (stacked 0.695 → 0.785), but 22 objects lose more than 0.05 (29 gain),
    /// nearly all in its densest complex frames (56–64). The test frames were not looked
    /// into; in the one dense-composite loss looked into, a face this rule parted from a
    /// wrong merge was then taken by the occlusion-piece rule's "as high" case
    /// (`piece_height_tolerance`): with that case off, the object scores 0.995, not 0.687.
    pub creases_keep_apart: bool,
    /// Parts of fewer voxels join their neighbour: at 1 cm, 40 voxels is a 6 × 6 cm face, less
    /// than what a box or a can shows at arm's length, more than a mug's handle.
    pub min_part_voxels: usize,
    /// ... and so do thinner parts (m, across the footprint and in height, as the gap split's
    /// `min_split_thickness`): a pan's handle is long enough to pass the count, but 2–3 cm wide
    /// and high, and meets its body at a concave crease.
    pub min_part_thickness: f32,
}

impl Default for ConvexityParams {
    fn default() -> Self {
        Self {
            enabled: true,
            concave_deg: 20.0,
            link_distance: 0.02,
            normal_radius: 0.016,
            step_sine: 0.25,
            convex_share: 0.5,
            voxel_normal_points: 20,
            convex_links_join: false,
            inside_curvature: 1.0,
            inside_min_links: 20,
            voxel_normal_curvature: 0.05,
            creases_keep_apart: true,
            min_part_voxels: 40,
            min_part_thickness: 0.04,
        }
    }
}

/// Fewest links across a concave boundary for its two patches to be kept apart.
const APART_MIN_LINKS: usize = 5;

/// Splits each cluster (indices into `centroids`) into its convex parts; parts keep the
/// clusters' order and are each sorted, so the result does not depend on threads.
///
/// `neighbours` must reach `link_distance` and `normal_radius`; the links and normals use only
/// neighbours within the same cluster.
pub fn split_clusters(
    centroids: &[Point],
    own_normals: &[VoxelSurface],
    neighbours: &Neighbours,
    clusters: Vec<Vec<u32>>,
    sensor: &Point,
    params: &ConvexityParams,
) -> Vec<Vec<u32>> {
    if !params.enabled {
        return clusters;
    }
    debug_assert!(own_normals.is_empty() || own_normals.len() == centroids.len());
    let position = crate::cluster::positions(centroids.len(), &clusters);
    clusters
        .into_par_iter()
        .map(|c| {
            split_one(
                centroids,
                own_normals,
                neighbours,
                &position,
                &c,
                sensor,
                params,
            )
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect()
}

fn split_one(
    centroids: &[Point],
    own_normals: &[VoxelSurface],
    all_neighbours: &Neighbours,
    position: &[u32],
    cluster: &[u32],
    sensor: &Point,
    params: &ConvexityParams,
) -> Vec<Vec<u32>> {
    if cluster.len() < 2 * params.min_part_voxels {
        return vec![cluster.to_vec()];
    }
    let pts: Vec<Point> = cluster.iter().map(|&v| centroids[v as usize]).collect();
    // Each voxel's neighbours in this cluster, as positions in it (the cluster is sorted).
    let reach = params.link_distance.max(params.normal_radius);
    let mut near = FlatLists::with_capacity(cluster.len());
    for &v in cluster {
        near.push_with(|out| {
            out.extend(
                all_neighbours
                    .of(centroids, v as usize, reach)
                    .filter_map(|j| {
                        let b = position[j as usize] as usize;
                        (b < cluster.len() && cluster[b] == j).then_some(b)
                    }),
            )
        });
    }
    let normals: Vec<Vector3<f32>> = (0..pts.len())
        .into_par_iter()
        .zip(cluster)
        .map(|(i, &v)| {
            let p = &pts[i];
            let to_sensor = (sensor.to_vector() - p.to_vector())
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::z);
            // A voxel's own points give the sharpest normal next to a crease, where the
            // neighbourhood's plane is tilted by the other side's voxels.
            let own = match own_normals.get(v as usize) {
                Some(VoxelSurface::Plane(n)) => Some(*n),
                _ => None,
            };
            let neighbourhood = || {
                let close: Vec<usize> = near
                    .get(i)
                    .iter()
                    .copied()
                    .filter(|&j| pts[j].distance(p) <= params.normal_radius)
                    .collect();
                plane_normal(&pts, &close)
            };
            match own.or_else(neighbourhood) {
                Some(n) if n.dot(&to_sensor) < 0.0 => -n,
                Some(n) => n,
                None => to_sensor,
            }
        })
        .collect();
    let cos_smooth = params.concave_deg.to_radians().cos();
    // A voxel whose own points bend (it straddles a crease) has a blended normal within the
    // smooth tolerance of both sides: it links by convexity only, never as smooth.
    let creased: Vec<bool> = cluster
        .iter()
        .map(|&v| matches!(own_normals.get(v as usize), Some(VoxelSurface::Crease)))
        .collect();
    // Links (i < j) and their kind.
    let links: Vec<(u32, u32, Link)> = (0..pts.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let (pts, normals, creased) = (&pts, &normals, &creased);
            near.get(i)
                .iter()
                .copied()
                .filter(move |&j| j > i && pts[j].distance(&pts[i]) <= params.link_distance)
                .map(move |j| {
                    let d = pts[i].to_vector() - pts[j].to_vector();
                    // How far each end lies in front of the other's tangent plane.
                    let step =
                        normals[j].dot(&d).max(-normals[i].dot(&d)) > params.step_sine * d.norm();
                    let kind = if step {
                        Link::Concave
                    } else if normals[i].dot(&normals[j]) >= cos_smooth
                        && !creased[i]
                        && !creased[j]
                    {
                        Link::Smooth
                    } else if (normals[i] - normals[j]).dot(&d) >= 0.0 {
                        Link::Convex
                    } else {
                        Link::Concave
                    };
                    (i as u32, j as u32, kind)
                })
        })
        .collect();
    if links.iter().all(|l| l.2 != Link::Concave) {
        return vec![cluster.to_vec()];
    }
    // Patches: the components of smooth links (a box's face, a can's side). Two patches are one
    // part when most links across their boundary are convex (a box's edge), so that a stray
    // link at a crease (normals blended over the radius) does not join two objects.
    let mut patches = Dsu::new(pts.len());
    for &(i, j, kind) in &links {
        if kind == Link::Smooth || (params.convex_links_join && kind == Link::Convex) {
            patches.union(i, j);
        }
    }
    let mut boundary: Boundary = Default::default();
    for &(i, j, kind) in &links {
        let (a, b) = (patches.root(i), patches.root(j));
        if a != b {
            let e = boundary.entry((a.min(b), a.max(b))).or_default();
            e.1 += 1;
            if kind == Link::Convex {
                e.0 += 1;
            }
        }
    }
    // A container's inside (a bowl's, a pan's wall seen from within) is a smooth patch that
    // bends inwards; it belongs with whatever it meets, across its rim and at its bottom,
    // where the creases are concave too. Flat faces bend either way by noise.
    let mut bends: Vec<(f32, f32, usize)> = vec![(0.0, 0.0, 0); pts.len()];
    for &(i, j, kind) in &links {
        if kind == Link::Smooth {
            let d = pts[i as usize].to_vector() - pts[j as usize].to_vector();
            let e = &mut bends[patches.root(i) as usize];
            e.0 -= (normals[i as usize] - normals[j as usize]).dot(&d);
            e.1 += d.norm_squared();
            e.2 += 1;
        }
    }
    // Its mean curvature along the links, κ ≈ −Σ Δn·d / Σ |d|² (1/m; > 0 bending inwards, as
    // seen from the sensor).
    let inside = |r: u32| {
        let (bend, length, n) = bends[r as usize];
        n >= params.inside_min_links && bend >= params.inside_curvature * length
    };
    let mut dsu = patches.clone();
    let size = {
        let mut n = vec![0usize; pts.len()];
        for i in 0..pts.len() as u32 {
            n[patches.root(i) as usize] += 1;
        }
        n
    };
    join_patches(&mut dsu, &boundary, &size, &inside, params);
    let roots = (0..pts.len() as u32).filter(|&i| dsu.root(i) == i).count();
    let isolated = (0..pts.len()).filter(|&i| near.get(i).len() <= 1).count();
    if roots <= 1 + isolated {
        // Nothing the cuts parted beyond voxels that had no neighbour anyway.
        return vec![cluster.to_vec()];
    }
    // Small or thin parts join the neighbour they share most links with, all of them each
    // round, until none is left small (or a small part has no neighbour: then it stays, as its own cluster
    // would).
    loop {
        let groups: std::collections::BTreeMap<u32, Vec<u32>> =
            dsu.groups().into_iter().map(|g| (g[0], g)).collect();
        let small: Vec<u32> = groups
            .iter()
            .filter(|(_, g)| {
                g.len() < params.min_part_voxels
                    || crate::cluster::thickness(&pts, g) < params.min_part_thickness
            })
            .map(|(&r, _)| r)
            .collect();
        if small.is_empty() {
            break;
        }
        // One pass over the links: for each small part, the links it shares with each other part.
        let is_small: Vec<bool> = {
            let mut v = vec![false; pts.len()];
            for &r in &small {
                v[r as usize] = true;
            }
            v
        };
        let mut shared: std::collections::BTreeMap<(u32, u32), usize> = Default::default();
        for &(i, j, _) in &links {
            let (a, b) = (dsu.root(i), dsu.root(j));
            if a == b {
                continue;
            }
            if is_small[a as usize] {
                *shared.entry((a, b)).or_default() += 1;
            }
            if is_small[b as usize] {
                *shared.entry((b, a)).or_default() += 1;
            }
        }
        let mut best: std::collections::BTreeMap<u32, (usize, u32)> = Default::default();
        for (&(r, other), &n) in &shared {
            let e = best.entry(r).or_insert((n, other));
            if n > e.0 {
                *e = (n, other);
            }
        }
        let merged = !best.is_empty();
        for (r, (_, other)) in best {
            dsu.union(r, other);
        }
        if !merged {
            break;
        }
    }
    merge_containers(&pts, &links, &mut dsu, params);
    // Positions are in cluster order, so each group maps to a sorted part, ordered by its first.
    dsu.groups()
        .into_iter()
        .map(|g| g.iter().map(|&a| cluster[a as usize]).collect())
        .collect()
}

/// Per pair of patches (their roots, the smaller first): the convex links and all links
/// across their boundary.
type Boundary = std::collections::BTreeMap<(u32, u32), (usize, usize)>;

/// Joins the patches (roots of `dsu`, each `size[root]` voxels) across their `boundary`
/// (convex links, all links per pair of roots): where at least `convex_share` of the links are
/// convex, or either is a container's `inside`. With `creases_keep_apart`, a join that would
/// make one part of two large patches whose own boundary is concave is left out
/// (`ConvexityParams::creases_keep_apart`).
fn join_patches(
    dsu: &mut Dsu,
    boundary: &Boundary,
    size: &[usize],
    inside: &dyn Fn(u32) -> bool,
    params: &ConvexityParams,
) {
    let joins = |convex: usize, all: usize| convex as f32 >= params.convex_share * all as f32;
    // At least one voxel: a non-root has none.
    let large = |r: u32| size[r as usize] >= params.min_part_voxels.max(1) && !inside(r);
    let apart: std::collections::BTreeSet<(u32, u32)> = boundary
        .iter()
        .filter(|(&(a, b), &(convex, all))| {
            params.creases_keep_apart
                && large(a)
                && large(b)
                && all >= APART_MIN_LINKS
                && !joins(convex, all)
        })
        .map(|(&pair, _)| pair)
        .collect();
    // The large patches of each part, under its root.
    let mut holds: Vec<Vec<u32>> = (0..size.len() as u32)
        .map(|r| if large(r) { vec![r] } else { Vec::new() })
        .collect();
    // The surest joins first, so that where one must be left out it is the doubtful one:
    // across convex edges by their share of convex links, then an inside's by their length
    // (its own rim and wall before a neighbour it only touches); of equals, the first pair.
    let mut order: Vec<_> = boundary
        .iter()
        .filter(|(&(a, b), &(convex, all))| joins(convex, all) || inside(a) || inside(b))
        .collect();
    order.sort_by_key(|(&(a, b), &(convex, all))| {
        if inside(a) || inside(b) {
            (1, std::cmp::Reverse(all))
        } else {
            (0, std::cmp::Reverse(convex * 1000 / all.max(1)))
        }
    });
    for (&(a, b), _) in order {
        let (ra, rb) = (dsu.root(a), dsu.root(b));
        if ra == rb {
            continue;
        }
        let clash = holds[ra as usize].iter().any(|&x| {
            holds[rb as usize]
                .iter()
                .any(|&y| apart.contains(&(x.min(y), x.max(y))))
        });
        if clash {
            continue;
        }
        dsu.union(a, b);
        let (kept, gone) = if dsu.root(a) == ra {
            (ra, rb)
        } else {
            (rb, ra)
        };
        let moved = std::mem::take(&mut holds[gone as usize]);
        holds[kept as usize].extend(moved);
    }
}

/// What a voxel's own points say of the surface through it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VoxelSurface {
    /// They lie on a plane with this (unoriented) normal.
    Plane(Vector3<f32>),
    /// They bend: the voxel straddles a crease or an edge (or a silhouette's mixed pixels).
    Crease,
    /// Too few to tell.
    Sparse,
}

/// Each voxel's surface from its own points: a plane where it has at least `min_points` and
/// the smallest eigenvalue is at most `max_curvature` of the sum (PCL's surface variation).
pub fn voxel_normals(
    points: &[Point],
    voxel_of: &[u32],
    voxels: usize,
    min_points: u32,
    max_curvature: f32,
) -> Vec<VoxelSurface> {
    let mut moments: Vec<Option<Moments>> = vec![None; voxels];
    for (p, &v) in points.iter().zip(voxel_of) {
        if let Some(slot) = moments.get_mut(v as usize) {
            slot.get_or_insert_with(|| Moments::about(p)).add(p);
        }
    }
    moments
        .into_par_iter()
        .map(|m| {
            let Some(plane) = m
                .filter(|m| m.count() >= min_points.max(3) as usize)
                .and_then(|m| m.plane())
            else {
                return VoxelSurface::Sparse;
            };
            match plane.curvature() {
                None => VoxelSurface::Sparse,
                Some(c) if c > max_curvature as f64 => VoxelSurface::Crease,
                Some(_) => VoxelSurface::Plane(plane.normal),
            }
        })
        .collect()
}

/// A link between neighbouring voxels: within one smooth surface, across a convex edge, or
/// across a concave crease or a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Link {
    Smooth,
    Convex,
    Concave,
}

/// A container's inside is concave too: a pan's bottom meets its wall, a mug's inside its rim,
/// at a sharp concave crease. A part that a cut parted joins its neighbours again when it lies
/// (nearly all of its voxels) within the footprint of those that rise above it — a bottom
/// inside its wall, seen as a near and a far arc. A box on a box is the other way round: the higher one stands inside the
/// lower one's footprint, or beside what is seen of it.
fn merge_containers(
    pts: &[Point],
    links: &[(u32, u32, Link)],
    dsu: &mut Dsu,
    params: &ConvexityParams,
) {
    loop {
        // Each part by its root (its first member).
        let parts: std::collections::BTreeMap<u32, Vec<usize>> = dsu
            .groups()
            .into_iter()
            .map(|g| (g[0], g.into_iter().map(|i| i as usize).collect()))
            .collect();
        if parts.len() < 2 {
            return;
        }
        let hulls: std::collections::BTreeMap<u32, (ConvexPolygon, f32)> = parts
            .iter()
            .map(|(&r, idx)| {
                let xy: Vec<[f32; 2]> = idx.iter().map(|&i| [pts[i].x, pts[i].y]).collect();
                let top = idx
                    .iter()
                    .map(|&i| pts[i].z)
                    .fold(f32::NEG_INFINITY, f32::max);
                (r, (ConvexPolygon::new(&convex_hull(&xy)), top))
            })
            .collect();
        let mut adjacent: std::collections::BTreeSet<(u32, u32)> = Default::default();
        for &(i, j, _) in links {
            let (a, b) = (dsu.root(i), dsu.root(j));
            if a != b {
                adjacent.insert((a.min(b), a.max(b)));
            }
        }
        // The parts next to each that rise above it: together they are a container's wall
        // around it (a pan's near wall and far inner wall, each only an arc of it).
        let mut higher: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
        for &(a, b) in &adjacent {
            for (inner, outer) in [(a, b), (b, a)] {
                if hulls[&outer].1 > hulls[&inner].1 + params.link_distance {
                    higher.entry(inner).or_default().push(outer);
                }
            }
        }
        let mut joins: Vec<(u32, u32)> = Vec::new();
        for (inner, walls) in &higher {
            let xy: Vec<[f32; 2]> = walls
                .iter()
                .flat_map(|w| parts[w].iter().map(|&i| [pts[i].x, pts[i].y]))
                .collect();
            let hull = ConvexPolygon::new(&convex_hull(&xy));
            let idx = &parts[inner];
            let within = idx
                .iter()
                .filter(|&&i| hull.contains([pts[i].x, pts[i].y], params.link_distance))
                .count();
            if within as f32 >= 0.9 * idx.len() as f32 {
                joins.extend(walls.iter().map(|&w| (*inner, w)));
            }
        }
        if joins.is_empty() {
            return;
        }
        for (a, b) in joins {
            dsu.union(a, b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on() -> ConvexityParams {
        ConvexityParams {
            enabled: true,
            ..Default::default()
        }
    }

    #[test]
    fn a_small_patch_convex_to_two_objects_does_not_join_them() {
        // Patches 0 and 2 are large and meet at a concave boundary; patch 1, small, is convex
        // to both (a rim's strip between a mug and the tin it touches).
        let size = [50, 5, 50];
        let boundary: Boundary = [((0, 1), (5, 5)), ((0, 2), (0, 10)), ((1, 2), (5, 5))].into();
        let parts = |params: &ConvexityParams, inside: &dyn Fn(u32) -> bool| {
            let mut dsu = Dsu::new(3);
            join_patches(&mut dsu, &boundary, &size, inside, params);
            dsu.groups()
        };
        let not_inside = |_: u32| false;
        assert_eq!(parts(&on(), &not_inside), vec![vec![0, 1], vec![2]]);
        let bridged = ConvexityParams {
            creases_keep_apart: false,
            ..on()
        };
        assert_eq!(parts(&bridged, &not_inside), vec![vec![0, 1, 2]]);
        // A container's inside is no object of its own: its concave boundary binds nothing.
        let inside_0 = |r: u32| r == 0;
        assert_eq!(parts(&on(), &inside_0), vec![vec![0, 1, 2]]);
        // The small patch goes where its edge is surer: all convex to 2, three of five to 0.
        let surer: Boundary = [((0, 1), (3, 5)), ((0, 2), (0, 10)), ((1, 2), (5, 5))].into();
        let mut dsu = Dsu::new(3);
        join_patches(&mut dsu, &surer, &size, &not_inside, &on());
        assert_eq!(dsu.groups(), vec![vec![0], vec![1, 2]]);
        // Too few links across the crease to tell: joined as before.
        let few: Boundary = [((0, 1), (5, 5)), ((0, 2), (0, 4)), ((1, 2), (5, 5))].into();
        let mut dsu = Dsu::new(3);
        join_patches(&mut dsu, &few, &size, &not_inside, &on());
        assert_eq!(dsu.groups(), vec![vec![0, 1, 2]]);
    }

    /// Voxel centroids of the top and front (+x) faces of an axis-aligned box, as a sensor on
    /// +x above sees them; `hidden`: a footprint on the top covered by another box.
    fn box_faces(lo: [f32; 3], hi: [f32; 3], out: &mut Vec<Point>) {
        box_faces_under(lo, hi, None, out)
    }

    fn box_faces_under(lo: [f32; 3], hi: [f32; 3], hidden: Option<[f32; 4]>, out: &mut Vec<Point>) {
        let step = 0.01;
        let range = |a: f32, b: f32| {
            let n = ((b - a) / step).round() as usize;
            (0..=n).map(move |k| a + k as f32 * step)
        };
        // Top (z = hi) and front (x = hi, facing +x).
        for x in range(lo[0], hi[0]) {
            for y in range(lo[1], hi[1]) {
                let covered =
                    hidden.is_some_and(|h| x >= h[0] && x <= h[1] && y >= h[2] && y <= h[3]);
                if !covered {
                    out.push(Point::new(x, y, hi[2]));
                }
            }
        }
        for y in range(lo[1], hi[1]) {
            for z in range(lo[2], hi[2] - step) {
                out.push(Point::new(hi[0], y, z));
            }
        }
    }

    #[test]
    fn a_box_on_a_box_splits_and_one_box_does_not() {
        let sensor = Point::new(1.5, 0.0, 1.0);
        let mut pts = Vec::new();
        box_faces_under(
            [0.0, -0.15, 0.0],
            [0.2, 0.15, 0.1],
            Some([0.015, 0.125, -0.085, 0.085]),
            &mut pts,
        );
        let lower = pts.len();
        // A smaller box on top, set back from the lower one's front edge.
        box_faces([0.02, -0.08, 0.11], [0.12, 0.08, 0.25], &mut pts);
        let all: Vec<u32> = (0..pts.len() as u32).collect();
        // Ideal points blend the two sides' normals over the default 2 cm links (a real
        // Kinect's mixed pixels at a crease do not: tests/real_data.rs checks the default on
        // OSD's learn21); a tighter link shows the cut itself.
        let tight = ConvexityParams {
            link_distance: 0.015,
            normal_radius: 0.012,
            ..on()
        };
        let parts = split_clusters(
            &pts,
            &[],
            &Neighbours::new(&pts, 0.02),
            vec![all],
            &sensor,
            &tight,
        );
        assert_eq!(
            parts.len(),
            2,
            "{:?}",
            parts.iter().map(Vec::len).collect::<Vec<_>>()
        );
        let upper_part = parts.iter().find(|p| p.contains(&(lower as u32))).unwrap();
        let wrong = upper_part.iter().filter(|&&v| (v as usize) < lower).count();
        assert!(
            wrong * 20 < upper_part.len(),
            "{wrong} of {}",
            upper_part.len()
        );

        // One box alone: its convex edge between top and front is no cut.
        let mut one = Vec::new();
        box_faces([0.0, -0.15, 0.0], [0.2, 0.15, 0.1], &mut one);
        let all: Vec<u32> = (0..one.len() as u32).collect();
        assert_eq!(
            split_clusters(
                &one,
                &[],
                &Neighbours::new(&one, 0.02),
                vec![all.clone()],
                &sensor,
                &tight
            )
            .len(),
            1
        );
        assert_eq!(
            split_clusters(
                &one,
                &[],
                &Neighbours::new(&one, 0.02),
                vec![all],
                &sensor,
                &on()
            )
            .len(),
            1
        );
    }

    #[test]
    fn a_small_concave_part_stays_with_its_body() {
        // A box with a small tab (a handle-sized 3 × 3 cm plate) standing on its top.
        let sensor = Point::new(1.5, 0.0, 1.0);
        let mut pts = Vec::new();
        box_faces([0.0, -0.15, 0.0], [0.2, 0.15, 0.1], &mut pts);
        box_faces([0.05, -0.01, 0.11], [0.07, 0.02, 0.14], &mut pts);
        let all: Vec<u32> = (0..pts.len() as u32).collect();
        assert_eq!(
            split_clusters(
                &pts,
                &[],
                &Neighbours::new(&pts, 0.02),
                vec![all],
                &sensor,
                &on()
            )
            .len(),
            1
        );
    }
}
