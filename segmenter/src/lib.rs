//! Step 1 of DESIGN §1: from a scan, the table (plane and a downsampled set of its points), the
//! target segment (the cluster at the hint) and the obstacles with their primitives.
//!
//! The pipeline: [`table`] finds the plane, the points above it are clustered ([`cluster`]),
//! points in the table band that lie within an object's footprint and a little above the plane
//! join that object (they are its lowest part, such as a pan's bottom), and every obstacle gets
//! a primitive ([`fit`]).
//!
//! # How it works
//!
//! Step 1. `params.rs` (every threshold, with why), `table.rs` (RANSAC plane below the hint),
//! `cluster.rs` (Euclidean clusters of 1 cm voxel centroids over the KD-tree), `fit.rs` (sphere,
//! cylinder, box), and `lib.rs::segment` which strings them together: classify each point (above
//! the table / past the seen table's edge by at most `max_overhang` / table band / other),
//! cluster (a cluster must stand on the seen table; what overhangs only joins one), let band
//! points slightly above the plane inside an object's footprint join it (a pan's bottom is 4 mm
//! up), join target pieces that an occluder cut apart (no larger than the cluster at the hint,
//! the gap between them hidden by other primitives or by the target's own), and hand on the
//! obstacles, a sphere or cylinder the sensor saw the table through replaced by the next shape.
//! Degenerate input is a `SegmentError`, never a panic.
//!
//! `frame.rs`: the table frame of a cloud in its sensor's frame (the dominant plane by RANSAC, z
//! up on the sensor's side, the table top at z = 0, the sensor on +x), for real clouds that come
//! without a camera pose. `cluster.rs::split_at_gaps`: a cluster parted where a tighter tolerance
//! (1.5 cm) leaves two large, thick pieces that each stand on the table (objects 1.5–2 cm apart; a
//! handle or a pot's far inside is none). `convexity.rs`: an LCCP-like split of a cluster at
//! concave creases and steps between smooth voxel patches (a box on a box, a can against a
//! box), small parts and a container's inside rejoined; on by default (its params say why). One
//! neighbour search (`cluster::Neighbours`, on a fixed-radius grid) serves the clustering and
//! both splits. The target is the cluster the hint lies on (a point within 3 mm), else the first whose
//! footprint holds it, else the nearest.
//!
//! *Invariant*: the library returns indices into the input points (read in place from shared
//! memory by the segmenter process), never copies of the cloud. It works in a frame with z up and
//! the table below the objects: the world frame (simulator, or a real cloud with a camera pose) or
//! the table frame; it never guesses gravity.

pub mod cluster;
pub mod convexity;
pub mod fit;
pub mod frame;
pub mod params;
mod ransac;
pub mod table;

use cloud::planar::{convex_hull, BoxGrid, ConvexPolygon};
use cloud::{estimate_normals, floor_i32, KdTree, Occluders, Point, Primitive, VoxelGrid};
use rayon::prelude::*;

pub use convexity::{ConvexityParams, VoxelSurface};
pub use frame::{table_frame, transform_points, FrameParams};
pub use params::{PrimitiveParams, SegmenterParams};
pub use table::TablePlane;

/// What the segmenter needs of a scan.
pub struct SegmenterInput<'a> {
    /// World-frame points; NaN and infinite ones are skipped and counted.
    pub points: &'a [Point],
    /// Sensor position (world frame), toward which normals are oriented.
    pub sensor: Point,
    /// A point on or near the target: the user's pointer, later the previous estimate.
    pub hint: Point,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Indices into the input points.
    pub indices: Vec<usize>,
    pub primitive: Primitive,
    /// Share of inliers of the kept sphere or cylinder; 1 for a box.
    pub fit_share: f32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Segments {
    pub table: TablePlane,
    /// Indices into the input points of the target segment.
    pub target: Vec<usize>,
    pub obstacles: Vec<Obstacle>,
    /// Table points, one per `table_cell` cell (cell centroids).
    pub table_points: Vec<Point>,
    /// The table's extent: the convex hull (counter-clockwise, in x, y) of the plane's sampled
    /// inliers. A point in the plane's band outside it (by `table_margin`) is not the table.
    pub table_hull: ConvexPolygon,
    /// Input points that were NaN or infinite.
    pub non_finite: usize,
}

/// Why no segments could be made; each is a state the stages downstream report as "target not
/// visible" rather than a crash.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SegmentError {
    #[error("the scan is empty")]
    EmptyScan,
    #[error("none of the scan's {0} points is finite")]
    NoFinitePoints(usize),
    #[error("the target hint is not a finite point")]
    BadHint,
    #[error("no table plane below the hint: best had {inliers} of {samples} sampled points")]
    NoTable { inliers: usize, samples: usize },
    #[error("nothing stands on the table")]
    NothingOnTable,
    /// `scene`: the table and every cluster as an obstacle, for a planner that looks for the
    /// target behind them.
    #[error(
        "no cluster holds the hint or lies within {max} m of it other than a whole object \
         standing apart (nearest at {nearest} m)"
    )]
    TargetNotFound {
        nearest: f32,
        max: f32,
        scene: Box<Segments>,
    },
}

/// Least share of the sampled points the table must hold.
const MIN_TABLE_SHARE: f32 = 0.05;

pub fn segment(input: &SegmenterInput, params: &SegmenterParams) -> Result<Segments, SegmentError> {
    let pts = input.points;
    if pts.is_empty() {
        return Err(SegmentError::EmptyScan);
    }
    if !input.hint.is_finite() {
        return Err(SegmentError::BadHint);
    }
    let non_finite = pts.par_iter().filter(|p| !p.is_finite()).count();
    if non_finite == pts.len() {
        return Err(SegmentError::NoFinitePoints(pts.len()));
    }

    let samples = finite_samples(pts, pts.len() - non_finite, params.plane_samples);
    let (plane, inliers) =
        table::find_table(&samples, &input.hint, params).ok_or(SegmentError::NoTable {
            inliers: 0,
            samples: samples.len(),
        })?;
    if (inliers as f32) < MIN_TABLE_SHARE * samples.len() as f32 || inliers < 3 {
        return Err(SegmentError::NoTable {
            inliers,
            samples: samples.len(),
        });
    }
    let table_hull = ConvexPolygon::new(&convex_hull(
        &samples
            .iter()
            .filter(|p| plane.height_of(p).abs() <= params.plane_threshold)
            .map(|p| [p.x, p.y])
            .collect::<Vec<_>>(),
    ));

    // Each point's class, in one parallel pass: above the table and within its extent, or
    // within `max_overhang` of it; in the table band, low or high (only high ones can be an
    // object's bottom); or neither.
    const OTHER: u8 = 0;
    const ABOVE: u8 = 1;
    const BAND_LOW: u8 = 2;
    const BAND_HIGH: u8 = 3;
    const OVERHANG: u8 = 4;
    let class: Vec<u8> = pts
        .par_iter()
        .map(|p| {
            let h = plane.height_of(p);
            if !p.is_finite() {
                OTHER
            } else if h.abs() <= params.plane_threshold {
                if h > params.footprint_min_height {
                    BAND_HIGH
                } else {
                    BAND_LOW
                }
            } else if h > 0.0 && h <= params.max_object_height {
                if table_hull.contains([p.x, p.y], params.table_margin) {
                    ABOVE
                } else if table_hull.contains([p.x, p.y], params.max_overhang) {
                    OVERHANG
                } else {
                    OTHER
                }
            } else {
                OTHER
            }
        })
        .collect();
    let of_class = |c: u8| -> Vec<usize> { (0..pts.len()).filter(|&i| class[i] == c).collect() };
    let above: Vec<usize> = (0..pts.len())
        .filter(|&i| matches!(class[i], ABOVE | OVERHANG))
        .collect();
    let above_pts: Vec<Point> = above.iter().map(|&i| pts[i]).collect();
    let grid = VoxelGrid::new(&above_pts, params.voxel);
    // One neighbour search serves the clustering and both splits.
    let mut reach = params.cluster_tolerance.max(params.gap_tolerance);
    if params.convexity.enabled {
        reach = reach
            .max(params.convexity.link_distance)
            .max(params.convexity.normal_radius);
    }
    let neighbours = cluster::Neighbours::new(&grid.centroids, reach);
    let mut on_table = vec![false; grid.len()];
    for (j, &i) in above.iter().enumerate() {
        on_table[grid.voxel_of[j] as usize] |= class[i] == ABOVE;
    }
    // An overhang belongs to what stands on the table, or to nothing.
    let clusters: Vec<Vec<u32>> = cluster::clusters_of(
        &grid.centroids,
        &neighbours,
        params.cluster_tolerance,
        params.min_cluster_voxels,
    )
    .into_iter()
    .filter(|c| c.iter().any(|&v| on_table[v as usize]))
    .collect();
    if clusters.is_empty() {
        return Err(SegmentError::NothingOnTable);
    }
    // Objects a centimetre apart are one cluster at the wide tolerance; a tighter one parts
    // them where each piece is large.
    let rule = cluster::GapRule {
        tolerance: params.gap_tolerance,
        min_voxels: params.min_split_voxels,
        min_thickness: params.min_split_thickness,
        max_lift: params.max_split_lift,
    };
    let clusters = cluster::split_at_gaps(&grid.centroids, &neighbours, clusters, &rule, |p| {
        plane.height_of(p)
    });
    // Objects that touch (a box on a box, cans side by side) are one Euclidean cluster; their
    // concave creases part them.
    let own_normals = if params.convexity.enabled {
        convexity::voxel_normals(
            &above_pts,
            &grid.voxel_of,
            grid.len(),
            params.convexity.voxel_normal_points,
            params.convexity.voxel_normal_curvature,
        )
    } else {
        Vec::new()
    };
    let clusters = convexity::split_clusters(
        &grid.centroids,
        &own_normals,
        &neighbours,
        clusters,
        &input.sensor,
        &params.convexity,
    );
    let mut cluster_of_voxel = vec![u32::MAX; grid.len()];
    for (k, c) in clusters.iter().enumerate() {
        for &v in c {
            cluster_of_voxel[v as usize] = k as u32;
        }
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); clusters.len()];
    for (j, &i) in above.iter().enumerate() {
        let k = cluster_of_voxel[grid.voxel_of[j] as usize];
        if k != u32::MAX {
            members[k as usize].push(i);
        }
    }

    // Band points within an object's footprint and a little above the plane belong to the
    // object; the rest is table.
    let footprint_of = |c: &[u32]| -> (ConvexPolygon, [f32; 4]) {
        let xy: Vec<[f32; 2]> = c
            .iter()
            .map(|&v| [grid.centroids[v as usize].x, grid.centroids[v as usize].y])
            .collect();
        let hull = convex_hull(&xy);
        let bb = hull.iter().fold(
            [
                f32::INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::NEG_INFINITY,
            ],
            |b, q| {
                [
                    b[0].min(q[0]),
                    b[1].min(q[1]),
                    b[2].max(q[0]),
                    b[3].max(q[1]),
                ]
            },
        );
        (ConvexPolygon::new(&hull), bb)
    };
    let footprints: Vec<(ConvexPolygon, [f32; 4])> =
        clusters.iter().map(|c| footprint_of(c)).collect();
    let band_high = of_class(BAND_HIGH);
    // The first footprint that holds each band point; a grid of their bounding boxes offers
    // the few that may (a cluttered frame has hundreds of clusters).
    let boxes = BoxGrid::new(
        &footprints
            .iter()
            .map(|(_, bb)| *bb)
            .collect::<Vec<[f32; 4]>>(),
    );
    let owner: Vec<Option<usize>> = band_high
        .par_iter()
        .map(|&i| {
            let q = [pts[i].x, pts[i].y];
            boxes.candidates(q).find(|&k| {
                let (hull, bb) = &footprints[k];
                q[0] >= bb[0]
                    && q[0] <= bb[2]
                    && q[1] >= bb[1]
                    && q[1] <= bb[3]
                    && hull.contains(q, 0.001)
            })
        })
        .collect();
    let mut table_points_idx = of_class(BAND_LOW);
    for (&i, o) in band_high.iter().zip(&owner) {
        match o {
            Some(k) => members[*k].push(i),
            None => table_points_idx.push(i),
        }
    }
    // Each list is two ascending runs (the points above, then the band's): a stable sort
    // merges runs in one pass, where an unstable one sorts from scratch. Indices are unique, so
    // the order is the same.
    for m in &mut members {
        m.sort();
    }
    // A quarter of the table's points still puts several in every 1 cm cell at table range.
    let table_sample: Vec<usize> = table_points_idx.iter().step_by(4).copied().collect();
    let table_points = cell_centroids(pts, &table_sample, params.table_cell, table_hull.vertices());

    // Obstacles: a primitive each, fitted on a sample of the cluster's points. The target gets
    // one too: it only serves below, as an occluder (a handle whose junction the body hides
    // from the sensor is a piece cut off by the target itself).
    let fit_cluster = |k: usize, m: &[usize], seen: Option<&fit::SeenTable>| {
        let cpts: Vec<Point> = m
            .iter()
            .step_by((m.len() / params.fit_points.max(1)).max(1))
            .map(|&i| pts[i])
            .collect();
        // Only the cylinder needs normals: a sphere is tried first, without them.
        let normals = || estimate_normals(&cpts, params.normal_radius, &input.sensor);
        let seed = params.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let (primitive, fit_share) =
            fit::fit_primitive(&cpts, normals, &plane, seen, &params.primitives, seed);
        (k, primitive, fit_share)
    };
    // What goes out as an obstacle must not fill space the sensor saw empty (a rim's few points
    // fit a circle beside them): such a sphere or cylinder gives way to the next shape. Only
    // the obstacles handed on: the target and piece rules below keep the first fits, which
    // they were made with (a piece's join can rest on its neighbour's sphere as an occluder).
    let seen_table = fit::SeenTable::new(&table_points, input.sensor);
    let settle = |k: usize, primitive: &Primitive, share: f32, indices: &[usize]| {
        if fit::seen_through(primitive, &seen_table) {
            let (_, primitive, share) = fit_cluster(k, indices, Some(&seen_table));
            (primitive, share)
        } else {
            (*primitive, share)
        }
    };
    let fitted: Vec<(usize, Primitive, f32)> = (0..clusters.len())
        .collect::<Vec<_>>()
        .par_iter()
        .map(|&k| fit_cluster(k, &members[k], None))
        .collect();
    // A container's inside seen over its rim joins the container (`SegmenterParams::join_insides`
    // says when it was measured).
    let container = if params.join_insides {
        insides(&grid.centroids, &clusters, &fitted, params)
    } else {
        (0..clusters.len()).collect()
    };
    let (clusters, members, footprints, fitted) =
        if container.iter().enumerate().all(|(k, &c)| c == k) {
            (clusters, members, footprints, fitted)
        } else {
            let (clusters, members, kept) = merge_into_containers(&container, clusters, members);
            // Only a container that took an inside is fitted again; each keeps its seed.
            let took_inside = |q: usize| (0..container.len()).any(|k| k != q && container[k] == q);
            let fitted: Vec<(usize, Primitive, f32)> = kept
                .par_iter()
                .enumerate()
                .map(|(new_k, &q)| {
                    let (_, primitive, share) = if took_inside(q) {
                        fit_cluster(q, &members[new_k], None)
                    } else {
                        fitted[q]
                    };
                    (new_k, primitive, share)
                })
                .collect();
            let footprints = clusters.iter().map(|c| footprint_of(c)).collect();
            (clusters, members, footprints, fitted)
        };
    let mut members = members;
    let cluster_points = |k: usize| -> Vec<Point> {
        clusters[k]
            .iter()
            .map(|&v| grid.centroids[v as usize])
            .collect()
    };

    // The target: the cluster the hint lies on (a point within `hint_on_surface`: a user
    // clicks a point of the cloud), nearest first; else the first cluster whose footprint holds
    // the hint below its top (the hint inside the object, as a previous estimate's centre is);
    // else the first whose fitted primitive holds it (a pan's rim seen past an occluder: the
    // arc's hull misses the centre, the cylinder through it does not); else the one with the
    // point nearest the hint. A footprint is the hull of what is seen, so a neighbour's (a box
    // under a box) can reach over the object the user clicked.
    let nearest_point: Vec<f32> = (0..clusters.len())
        .map(|k| {
            members[k]
                .iter()
                .map(|&i| pts[i].distance(&input.hint))
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    let holds_hint = |k: usize| -> bool {
        let top = members[k]
            .iter()
            .map(|&i| pts[i].z)
            .fold(f32::NEG_INFINITY, f32::max);
        footprints[k].0.contains([input.hint.x, input.hint.y], 0.0)
            && input.hint.z <= top + params.max_hint_distance
    };
    // A whole object standing apart: its primitive fits most of it and its footprint ends
    // farther than `neighbour_gap` from the hint. Only what a primitive fitted to a part of the
    // target reaches toward the hint is taken for the target on nearness alone.
    let elsewhere = |k: usize| {
        let (_, primitive, share) = &fitted[k];
        *share >= params.whole_fit_share
            && primitive.footprint_distance([input.hint.x, input.hint.y]) > params.neighbour_gap
    };
    let closest = |ks: &mut dyn Iterator<Item = usize>| {
        ks.min_by(|&a, &b| nearest_point[a].total_cmp(&nearest_point[b]))
    };
    let held =
        closest(&mut (0..clusters.len()).filter(|&k| nearest_point[k] <= params.hint_on_surface))
            .or_else(|| (0..clusters.len()).find(|&k| holds_hint(k)))
            .or_else(|| (0..clusters.len()).find(|&k| fitted[k].1.contains(&input.hint)));
    let target_k = held
        .or_else(|| closest(&mut (0..clusters.len()).filter(|&k| !elsewhere(k))))
        .or_else(|| closest(&mut (0..clusters.len())))
        .expect("clusters is not empty");
    let nearest = nearest_point[target_k];
    let found = held.is_some() || (nearest <= params.max_hint_distance && !elsewhere(target_k));

    if !found {
        let obstacles = fitted
            .iter()
            .map(|(k, primitive, fit_share)| {
                let indices = std::mem::take(&mut members[*k]);
                let (primitive, fit_share) = settle(*k, primitive, *fit_share, &indices);
                Obstacle {
                    indices,
                    primitive,
                    fit_share,
                }
            })
            .collect();
        return Err(SegmentError::TargetNotFound {
            nearest,
            max: params.max_hint_distance,
            scene: Box::new(Segments {
                table_hull,
                table: plane,
                target: Vec::new(),
                obstacles,
                table_points,
                non_finite,
            }),
        });
    }

    // Pieces of the target that an occluder cut off join it.
    let target_voxels = TargetVoxels::new(cluster_points(target_k));
    let mut target = std::mem::take(&mut members[target_k]);
    let at_hint = target.len().max(1) as f32;
    let mut obstacles = Vec::new();
    for (k, primitive, fit_share) in fitted.iter().filter(|(k, _, _)| *k != target_k) {
        let small_enough = (members[*k].len() as f32) <= params.max_piece_ratio * at_hint;
        // A piece of the target itself (a handle's tip, a strip of rim, the far end of a box
        // lying behind a can), not a neighbour behind the occluder, whose foot the occluder may
        // hide too: asked last, of the few pieces whose gap is hidden
        // (`SegmenterParams::whole_pieces_apart`).
        let own_piece = || {
            !params.whole_pieces_apart
                || !rule.large_and_thick(&grid.centroids, &clusters[*k])
                || as_high(
                    &fitted[target_k].1,
                    primitive,
                    params.piece_height_tolerance,
                )
        };
        let others = fitted.iter().filter(|(j, _, _)| j != k).map(|(_, p, _)| p);
        if small_enough
            && split_by_occlusion(
                &target_voxels,
                &cluster_points(*k),
                others,
                &input.sensor,
                params,
            )
            && own_piece()
        {
            target.extend_from_slice(&members[*k]);
        } else {
            let indices = std::mem::take(&mut members[*k]);
            let (primitive, fit_share) = settle(*k, primitive, *fit_share, &indices);
            obstacles.push(Obstacle {
                indices,
                primitive,
                fit_share,
            });
        }
    }
    // Ascending runs, one per piece joined (see `members`).
    target.sort();
    Ok(Segments {
        table_hull,
        table: plane,
        target,
        obstacles,
        table_points,
        non_finite,
    })
}

/// Every cluster merged into its container (`container[k]`, itself for most): the merged
/// clusters' voxels and points (each sorted), and for each the index it had before, in the
/// order of the containers.
fn merge_into_containers(
    container: &[usize],
    clusters: Vec<Vec<u32>>,
    members: Vec<Vec<usize>>,
) -> (Vec<Vec<u32>>, Vec<Vec<usize>>, Vec<usize>) {
    let kept: Vec<usize> = (0..clusters.len()).filter(|&k| container[k] == k).collect();
    let mut merged_clusters = Vec::with_capacity(kept.len());
    let mut merged_members = Vec::with_capacity(kept.len());
    for &q in &kept {
        let mut voxels = Vec::new();
        let mut points = Vec::new();
        for k in (0..clusters.len()).filter(|&k| container[k] == q) {
            voxels.extend_from_slice(&clusters[k]);
            points.extend_from_slice(&members[k]);
        }
        voxels.sort_unstable();
        points.sort_unstable();
        merged_clusters.push(voxels);
        merged_members.push(points);
    }
    (merged_clusters, merged_members, kept)
}

/// For each cluster, the cluster whose container it is the inside of (itself if none). A
/// container's inside seen over its rim is often a cluster of its own: the rim is a few
/// millimetres thick and a depth camera loses it at the edge, so nothing links the inside to
/// the outer wall within `cluster_tolerance` (OSD's bowls and pots, seen from above). Such a
/// cluster lies within the upright cylinder or sphere fitted to the outer wall: at least
/// `inside_share` of its voxels within `inside_margin` of that solid, the wall's own voxels
/// around the axis at its radius over a quarter turn or more. Only round containers:
/// a box is fitted to every point's footprint, so a neighbour that leans over it would be
/// "inside" too. Chains resolve to the outermost container; of two clusters each inside the
/// other (the inside fits a cylinder too), the larger is the container.
fn insides(
    centroids: &[Point],
    clusters: &[Vec<u32>],
    fitted: &[(usize, Primitive, f32)],
    params: &SegmenterParams,
) -> Vec<usize> {
    let margin = params.inside_margin;
    // A wall: the cluster lies around the primitive's axis, at its radius, over at least a
    // quarter turn. A flat face fits a sphere or cylinder far wider than itself (a box's top
    // fits a 30 cm ball's cap), whose solid then holds the neighbours beside and below it.
    let wall = |q: usize| -> bool {
        let (axis, radius) = match fitted[q].1 {
            Primitive::Cylinder { center, radius, .. } => (center, radius),
            Primitive::Sphere { center, radius, .. } => ([center[0], center[1]], radius),
            Primitive::Box { .. } => return false,
        };
        let mut turns = [false; 36];
        let mut widest = 0.0f32;
        for &v in &clusters[q] {
            let p = centroids[v as usize];
            let (dx, dy) = (p.x - axis[0], p.y - axis[1]);
            widest = widest.max(dx.hypot(dy));
            let bin = ((dy.atan2(dx) + std::f32::consts::PI) / (2.0 * std::f32::consts::PI) * 36.0)
                as usize;
            turns[bin.min(35)] = true;
        }
        radius <= widest + margin && turns.iter().filter(|&&t| t).count() >= 9
    };
    let walls: Vec<bool> = (0..clusters.len()).map(wall).collect();
    // A bowl's wall, or a pot's short one, fits a sphere. A solid ball fits one too, but
    // nothing can be seen inside a solid: a cluster within it is an inside.
    let grown: Vec<Primitive> = fitted.iter().map(|f| f.1.inflated(margin)).collect();
    let inside_of = |k: usize, q: usize| -> bool {
        if !walls[q] {
            return false;
        }
        let c = &clusters[k];
        let held = c
            .iter()
            .filter(|&&v| grown[q].contains(&centroids[v as usize]))
            .count();
        held as f32 >= params.inside_share * c.len() as f32
    };
    let n = clusters.len();
    let mut container: Vec<usize> = (0..n).collect();
    for k in 0..n {
        // The largest cluster that holds it, first of equals.
        let holder = (0..n)
            .filter(|&q| q != k && inside_of(k, q))
            .filter(|&q| !(inside_of(q, k) && clusters[q].len() < clusters[k].len()))
            .max_by(|&a, &b| clusters[a].len().cmp(&clusters[b].len()).then(b.cmp(&a)));
        if let Some(q) = holder {
            container[k] = q;
        }
    }
    // Resolve chains (k in q in r) to their end; a cycle of equals stays where it closes.
    (0..n)
        .map(|k| {
            let mut at = k;
            for _ in 0..n {
                if container[at] == at {
                    break;
                }
                at = container[at];
            }
            at
        })
        .collect()
}

/// About `wanted` of the `finite` finite points, drawn evenly through the cloud (for the plane
/// searches: the same draw whatever the thread count).
pub(crate) fn finite_samples(points: &[Point], finite: usize, wanted: usize) -> Vec<Point> {
    let stride = (finite / wanted.max(1)).max(1);
    points
        .iter()
        .filter(|p| p.is_finite())
        .step_by(stride)
        .copied()
        .collect()
}

/// The target's voxel centroids as the piece rule measures a piece against them.
struct TargetVoxels {
    points: Vec<Point>,
    tree: KdTree,
    bounds: (Point, Point),
}

impl TargetVoxels {
    fn new(points: Vec<Point>) -> Self {
        Self {
            tree: KdTree::new(&points),
            bounds: bounds_of(&points),
            points,
        }
    }
}

/// The bounds of `points` (infinite ones when there are none).
fn bounds_of(points: &[Point]) -> (Point, Point) {
    cloud::bounds(points).unwrap_or((
        Point::new(f32::INFINITY, f32::INFINITY, f32::INFINITY),
        Point::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY),
    ))
}

/// Whether two primitives could be one object seen in two pieces: as high as each other
/// (their tops within `tolerance`, m). A box lying behind a can shows both its ends, each as
/// high as the other, and a pan cut by a box its body's two sides, whatever shape each piece
/// fits; a neighbour behind the occluder is seldom as high.
fn as_high(a: &Primitive, b: &Primitive, tolerance: f32) -> bool {
    let top = |p: &Primitive| match *p {
        Primitive::Sphere { z_max, .. }
        | Primitive::Cylinder { z_max, .. }
        | Primitive::Box { z_max, .. } => z_max,
    };
    (top(a) - top(b)).abs() <= tolerance
}

/// The distance between two boxes (0 when they meet): no point of one is nearer the other.
fn box_gap(a: &(Point, Point), b: &(Point, Point)) -> f32 {
    let gap = |alo: f32, ahi: f32, blo: f32, bhi: f32| (blo - ahi).max(alo - bhi).max(0.0);
    let (x, y, z) = (
        gap(a.0.x, a.1.x, b.0.x, b.1.x),
        gap(a.0.y, a.1.y, b.0.y, b.1.y),
        gap(a.0.z, a.1.z, b.0.z, b.1.z),
    );
    (x * x + y * y + z * z).sqrt()
}

/// Whether `piece` is part of the target seen around an occluder: the straight gap between
/// their nearest points is at most `max_occluded_gap` long and, away from both ends, every
/// point of it is hidden from the sensor by one of the `occluders`.
fn split_by_occlusion<'p>(
    target: &TargetVoxels,
    piece: &[Point],
    occluders: impl IntoIterator<Item = &'p Primitive>,
    sensor: &Point,
    params: &SegmenterParams,
) -> bool {
    // Bounds farther apart than the gap allowed hold no nearer pair: said without measuring
    // (a cluttered frame has hundreds of pieces). The margin is far above rounding, so that
    // no piece the measure would take is turned away.
    if box_gap(&target.bounds, &bounds_of(piece)) > params.max_occluded_gap * (1.0 + 1e-4) + 1e-6 {
        return false;
    }
    let Some((b, (a_idx, gap))) = piece
        .iter()
        .filter_map(|p| target.tree.nearest(p).map(|n| (*p, n)))
        .min_by(|x, y| x.1 .1.total_cmp(&y.1 .1))
    else {
        return false;
    };
    let occluders = Occluders::new(occluders);
    if gap > params.max_occluded_gap || occluders.is_empty() {
        return false;
    }
    let a = target.points[a_idx];
    let steps = (gap / params.voxel).ceil() as usize;
    let hidden = |s: &Point| occluders.block(s, sensor, 0.0);
    let interior: Vec<Point> = (0..=steps)
        .map(|i| {
            let t = i as f32 / steps.max(1) as f32;
            Point::from(a.to_vector() * (1.0 - t) + b.to_vector() * t)
        })
        .filter(|s| {
            s.distance(&a) > params.cluster_tolerance && s.distance(&b) > params.cluster_tolerance
        })
        .collect();
    // A gap with nothing between the ends is two objects side by side, not one cut in two.
    !interior.is_empty() && interior.iter().all(hidden)
}

/// One point per occupied square cell of the plane: the centroid of its points. The cells
/// tile the bounding box of the table's hull, held in a dense array (a hash map of 100k points
/// would cost more than the whole segmentation should).
fn cell_centroids(pts: &[Point], idx: &[usize], cell: f32, hull: &[[f32; 2]]) -> Vec<Point> {
    let Some((x0, y0, x1, y1)) = hull
        .iter()
        .fold(None, |b: Option<(f32, f32, f32, f32)>, q| {
            Some(b.map_or((q[0], q[1], q[0], q[1]), |b| {
                (b.0.min(q[0]), b.1.min(q[1]), b.2.max(q[0]), b.3.max(q[1]))
            }))
        })
    else {
        return Vec::new();
    };
    let nx = ((x1 - x0) / cell).ceil() as usize + 1;
    let ny = ((y1 - y0) / cell).ceil() as usize + 1;
    let mut sums = vec![([0.0f64; 3], 0u32); nx * ny];
    for &i in idx {
        let p = pts[i];
        let (cx, cy) = (floor_i32((p.x - x0) / cell), floor_i32((p.y - y0) / cell));
        if cx < 0 || cy < 0 || cx as usize >= nx || cy as usize >= ny {
            continue;
        }
        let slot = &mut sums[cy as usize * nx + cx as usize];
        slot.0[0] += p.x as f64;
        slot.0[1] += p.y as f64;
        slot.0[2] += p.z as f64;
        slot.1 += 1;
    }
    sums.iter()
        .filter(|(_, n)| *n > 0)
        .map(|(s, n)| {
            let n = *n as f64;
            Point::new((s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table at z = 0 (4 mm grid) and a sensor above it on +x.
    fn table() -> Vec<Point> {
        let mut pts = Vec::new();
        for i in 0..200 {
            for j in 0..200 {
                pts.push(Point::new(
                    -0.4 + i as f32 * 0.004,
                    -0.4 + j as f32 * 0.004,
                    0.0,
                ));
            }
        }
        pts
    }

    /// Points of a vertical cylinder's wall at bearings (degrees) in `bearings`, heights in `z`.
    fn wall(
        center: [f32; 2],
        radius: f32,
        bearings: std::ops::Range<i32>,
        z: (f32, f32),
    ) -> Vec<Point> {
        let mut pts = Vec::new();
        for b in bearings {
            let a = (b as f32).to_radians();
            let mut h = z.0;
            while h <= z.1 {
                pts.push(Point::new(
                    center[0] + radius * a.cos(),
                    center[1] + radius * a.sin(),
                    h,
                ));
                h += 0.003;
            }
        }
        pts
    }

    #[test]
    fn an_obstacle_handed_on_is_no_cylinder_the_table_was_seen_through() {
        // The table seen everywhere, so also where a cylinder through the arc would stand.
        let mut pts = table();
        // The target: a can's front, facing the sensor on +x.
        pts.extend(wall([0.1, 0.1], 0.04, -90..91, (0.005, 0.12)));
        // An obstacle's few centimetres of rim: a 30° arc of a 6 cm circle, 8 cm high.
        let first_arc = pts.len();
        pts.extend(wall([-0.1, -0.15], 0.06, -15..16, (0.005, 0.08)));
        let input = SegmenterInput {
            points: &pts,
            sensor: Point::new(0.8, 0.0, 0.6),
            hint: Point::new(0.06, 0.1, 0.05),
        };
        let segments = segment(&input, &SegmenterParams::default()).expect("segments");
        let arc = segments
            .obstacles
            .iter()
            .find(|o| o.indices.iter().any(|&i| i >= first_arc))
            .expect("the arc is an obstacle");
        assert!(
            matches!(arc.primitive, Primitive::Box { .. }),
            "{:?}",
            arc.primitive
        );
    }

    #[test]
    fn a_handle_over_the_tables_unseen_corner_stays_with_its_object_and_nothing_else_joins() {
        // The table seen only where x > -0.2: the corner beyond is the object's shadow.
        let mut pts: Vec<Point> = table().into_iter().filter(|p| p.x > -0.2).collect();
        // A can (its whole wall) near that edge, and a 12 cm bar (a pan's handle) from its wall
        // out over the unseen part, 10 cm past the seen table's hull.
        let can = wall([-0.14, 0.0], 0.04, -180..180, (0.005, 0.1));
        let mut handle = Vec::new();
        for i in 0..=40 {
            for k in 0..4 {
                let (x, z) = (-0.18 - i as f32 * 0.003, 0.085 + k as f32 * 0.003);
                handle.push(Point::new(x, 0.0, z));
            }
        }
        // Something as tall, 10 cm past the hull too but touching nothing on the table.
        let stray: Vec<Point> = (0..40)
            .flat_map(|i| (0..10).map(move |k| (i, k)))
            .map(|(i, k)| Point::new(-0.3, 0.2 + i as f32 * 0.003, 0.02 + k as f32 * 0.005))
            .collect();
        let first_handle = pts.len() + can.len();
        let first_stray = first_handle + handle.len();
        pts.extend(can.iter().chain(&handle).chain(&stray));
        let input = SegmenterInput {
            points: &pts,
            sensor: Point::new(0.8, 0.0, 0.6),
            hint: Point::new(-0.1, 0.0, 0.05),
        };
        let run = |params: &SegmenterParams| {
            let s = segment(&input, params).expect("segments");
            let target: std::collections::HashSet<usize> = s.target.iter().copied().collect();
            let held = (first_handle..first_stray)
                .filter(|i| target.contains(i))
                .count();
            let stray_anywhere = (first_stray..pts.len())
                .filter(|i| target.contains(i) || s.obstacles.iter().any(|o| o.indices.contains(i)))
                .count();
            (held, stray_anywhere)
        };
        let (held, stray) = run(&SegmenterParams::default());
        assert_eq!(held, handle.len(), "the handle's points in the target");
        assert_eq!(stray, 0, "a cluster wholly off the seen table is nothing");
        // Without the overhang, the handle's outer part is lost (what the belief then takes
        // for a handle seen missing).
        let strict = SegmenterParams {
            max_overhang: 0.0,
            ..SegmenterParams::default()
        };
        assert!(run(&strict).0 < handle.len() / 2);
    }

    #[test]
    fn a_neighbour_behind_an_occluder_stays_apart_and_the_targets_other_end_joins() {
        // Seen from +x: a can 20 cm high (the target), and 16 cm beside it a piece, the gap
        // between them hidden by a taller can in front of both. The share of the piece that
        // the target takes.
        let joined = |piece: Vec<Point>, params: &SegmenterParams| {
            let mut pts = table();
            pts.extend(wall([0.0, 0.08], 0.04, -90..91, (0.005, 0.2)));
            let first_piece = pts.len();
            pts.extend(&piece);
            let piece = first_piece..pts.len();
            pts.extend(wall([0.2, 0.0], 0.05, -90..91, (0.005, 0.3)));
            let input = SegmenterInput {
                points: &pts,
                sensor: Point::new(0.8, 0.0, 0.6),
                hint: Point::new(0.04, 0.08, 0.1),
            };
            let s = segment(&input, params).expect("segments");
            let held = s.target.iter().filter(|&&i| piece.contains(&i)).count();
            held as f32 / piece.len() as f32
        };
        let can = |height: f32| wall([0.0, -0.08], 0.04, -90..91, (0.005, height));
        let defaults = SegmenterParams::default();
        // A can 10 cm lower is a neighbour, though the occluder hides the gap to it ...
        assert_eq!(joined(can(0.1), &defaults), 0.0);
        // ... as is one whose foot the occluder hides too (seen from 4 cm up) ...
        assert_eq!(
            joined(wall([0.0, -0.08], 0.04, -90..91, (0.04, 0.1)), &defaults),
            0.0
        );
        // ... one as high is the target's other end (a box lying behind a can) ...
        assert!(joined(can(0.2), &defaults) > 0.95);
        // ... and so is a piece too small and thin to be an object (a handle's tip) ...
        let tip = wall([0.0, -0.07], 0.012, -90..91, (0.02, 0.04));
        assert!(joined(tip, &defaults) > 0.95);
        // ... while without the rule the neighbour is swallowed too, as it was.
        let before = SegmenterParams {
            whole_pieces_apart: false,
            ..SegmenterParams::default()
        };
        assert!(joined(can(0.1), &before) > 0.95);
    }

    #[test]
    fn a_bowls_inside_seen_over_its_rim_joins_its_wall_and_a_neighbour_does_not() {
        const R: f32 = 0.08;
        let mut pts = table();
        // The outer wall's near side, its silhouette's edges lost (as a Kinect loses them).
        let outer = wall([0.0, 0.0], R, -70..71, (0.005, 0.07));
        // Over the rim: the far inner wall and the bottom's far part, the rim's ends lost, so
        // more than the clustering's 2 cm lie between the inside and the wall.
        let mut inside = wall([0.0, 0.0], R - 0.004, 125..236, (0.015, 0.068));
        let mut r = 0.0;
        while r <= R - 0.01 {
            for b in 0..72 {
                let a = (b as f32 * 5.0).to_radians();
                let p = Point::new(r * a.cos(), r * a.sin(), 0.01);
                if p.x < -0.02 {
                    inside.push(p);
                }
            }
            r += 0.004;
        }
        // A can standing 2.5 cm beside the bowl: its own cluster, not inside the bowl.
        let can = wall([0.0, R + 0.025 + 0.035], 0.035, -90..91, (0.005, 0.12));
        let first_inside = pts.len() + outer.len();
        let first_can = first_inside + inside.len();
        pts.extend(outer.iter().chain(&inside).chain(&can));
        let input = SegmenterInput {
            points: &pts,
            sensor: Point::new(0.8, 0.0, 0.6),
            hint: Point::new(-0.05, 0.0, 0.01),
        };
        let params = SegmenterParams {
            join_insides: true,
            ..SegmenterParams::default()
        };
        let segments = segment(&input, &params).expect("segments");
        let target: std::collections::HashSet<usize> = segments.target.iter().copied().collect();
        let wall_held = (first_inside - outer.len()..first_inside)
            .filter(|i| target.contains(i))
            .count();
        let inside_held = (first_inside..first_can)
            .filter(|i| target.contains(i))
            .count();
        let can_held = (first_can..pts.len())
            .filter(|i| target.contains(i))
            .count();
        assert_eq!(inside_held, inside.len(), "the hint's cluster, the inside");
        assert!(
            wall_held as f32 >= 0.95 * outer.len() as f32,
            "the wall joins its inside: {wall_held} of {}",
            outer.len()
        );
        assert_eq!(can_held, 0, "the can beside the bowl stays an obstacle");
        // Without the rule the inside stands alone (what the test is about).
        let apart = SegmenterParams {
            join_insides: false,
            ..params
        };
        let alone = segment(&input, &apart).expect("segments");
        assert!(
            alone.target.iter().all(|&i| i >= first_inside),
            "without the rule the wall is another cluster"
        );
    }
}
