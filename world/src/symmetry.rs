//! Per-point revolve-symmetry labels: is the surface invariant under rotation about a vertical
//! axis at this point? A pan's body is, its handle is not.

use cloud::Point;
use nalgebra::Point3;
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The point's neighbourhood is not invariant under rotation about the axis.
pub const ASYMMETRIC: u8 = 0;
/// The point's neighbourhood is invariant under every rotation about the object's axis.
pub const REVOLVE: u8 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SymmetryParams {
    /// Rotations tested per point, evenly spaced over a turn (the identity excluded). 12 gives
    /// 30° steps: any part that is not revolve-symmetric moves off the surface at one of them.
    pub rotations: usize,
    /// A rotated point counts as on the surface within this distance (m). 3 mm covers the
    /// faceting of a 16-segment mesh at 13 cm radius and stays well below a handle's offset.
    pub tolerance: f32,
    /// An axis is accepted only if at least this share of the surface is symmetric about it.
    /// 0.3 takes a duck (43 % symmetric about its best axis) as a body with a large "handle":
    /// its rotations are re-aligned about that axis and converge. Held instead as a class with
    /// no axis (0.6 was tried), its several records refitted to a few poses 10–20° apart that no
    /// view tells apart, and 8 of the 10 failures of `data/thirdparty` held-out runs were ducks
    /// that never settled.
    pub min_share: f32,
    /// An asymmetric part (asymmetric points linked within `part_link`) counts only if some
    /// rotation moves one of its points this far (m) off the surface; a smaller one is made
    /// symmetric. 1 cm is above what a fit can tell (the true class fits a view at a mean 2.4–4.5 mm):
    /// a scanned cup's uneven floor (6.5 mm) cannot fix its yaw, while a handle (31–187 mm in
    /// the built-in and third-party models) or a duck's head (28 mm) can.
    pub min_part_deviation: f32,
    /// Asymmetric points within this distance (m) belong to one part: 2.5 × the 5 mm sampling
    /// spacing links a surface's neighbours and nothing across a gap.
    pub part_link: f32,
}

impl Default for SymmetryParams {
    fn default() -> Self {
        Self {
            rotations: 12,
            tolerance: 0.003,
            min_share: 0.3,
            min_part_deviation: 0.01,
            part_link: 0.0125,
        }
    }
}

fn rotated_on_surface(
    shape: &TriMesh,
    p: &Point,
    axis: [f32; 2],
    rotations: usize,
    tolerance: f32,
) -> bool {
    let (dx, dy) = (p.x - axis[0], p.y - axis[1]);
    (1..rotations).all(|k| {
        let (s, c) = (std::f32::consts::TAU * k as f32 / rotations as f32).sin_cos();
        let q = Point3::new(axis[0] + c * dx - s * dy, axis[1] + s * dx + c * dy, p.z);
        shape.distance_to_local_point(&q, false) <= tolerance
    })
}

/// How far (m) the farthest of `rotations − 1` rotations of `p` about the axis lies off the
/// surface.
fn deviation(shape: &TriMesh, p: &Point, axis: [f32; 2], rotations: usize) -> f32 {
    let (dx, dy) = (p.x - axis[0], p.y - axis[1]);
    (1..rotations)
        .map(|k| {
            let (s, c) = (std::f32::consts::TAU * k as f32 / rotations as f32).sin_cos();
            let q = Point3::new(axis[0] + c * dx - s * dy, axis[1] + s * dx + c * dy, p.z);
            shape.distance_to_local_point(&q, false)
        })
        .fold(0.0, f32::max)
}

/// The label of every point for a vertical axis through (axis[0], axis[1]): asymmetric where a
/// rotation moves it off the surface by more than `tolerance`, unless its whole part stays
/// within `min_part_deviation` (see [`SymmetryParams`]).
pub fn revolve_labels(
    shape: &TriMesh,
    points: &[Point],
    axis: [f32; 2],
    params: &SymmetryParams,
) -> Vec<u8> {
    let deviations: Vec<f32> = points
        .par_iter()
        .map(|p| deviation(shape, p, axis, params.rotations))
        .collect();
    let mut labels: Vec<u8> = deviations
        .iter()
        .map(|&d| {
            if d <= params.tolerance {
                REVOLVE
            } else {
                ASYMMETRIC
            }
        })
        .collect();
    for part in asymmetric_parts(points, &labels, params.part_link) {
        let largest = part.iter().map(|&i| deviations[i]).fold(0.0, f32::max);
        if largest < params.min_part_deviation {
            for i in part {
                labels[i] = REVOLVE;
            }
        }
    }
    labels
}

/// The asymmetric points grouped into parts: linked within `link`, each part's indices
/// ascending, parts in the order of their first point (deterministic).
fn asymmetric_parts(points: &[Point], labels: &[u8], link: f32) -> Vec<Vec<usize>> {
    let index: Vec<usize> = (0..points.len())
        .filter(|&i| labels[i] == ASYMMETRIC)
        .collect();
    let subset: Vec<Point> = index.iter().map(|&i| points[i]).collect();
    let grid = cloud::RadiusGrid::new(&subset, link);
    let mut part_of = vec![usize::MAX; subset.len()];
    let mut parts = Vec::new();
    for seed in 0..subset.len() {
        if part_of[seed] != usize::MAX {
            continue;
        }
        let id = parts.len();
        part_of[seed] = id;
        let mut members = vec![seed];
        let mut next = 0;
        while next < members.len() {
            for j in grid.within(&subset[members[next]]) {
                let j = j as usize;
                if part_of[j] == usize::MAX {
                    part_of[j] = id;
                    members.push(j);
                }
            }
            next += 1;
        }
        let mut part: Vec<usize> = members.into_iter().map(|k| index[k]).collect();
        part.sort_unstable();
        parts.push(part);
    }
    parts
}

fn share(shape: &TriMesh, probe: &[Point], axis: [f32; 2], params: &SymmetryParams) -> f32 {
    let rotations = params.rotations.clamp(3, 6);
    let n = probe
        .iter()
        .filter(|p| rotated_on_surface(shape, p, axis, rotations, params.tolerance))
        .count();
    n as f32 / probe.len().max(1) as f32
}

/// The vertical axis about which the largest share of the surface is invariant, found by a
/// coarse-to-fine grid search over the footprint; `None` when no axis reaches `min_share`.
/// Returns the axis and its share.
pub fn find_revolve_axis(
    shape: &TriMesh,
    points: &[Point],
    params: &SymmetryParams,
) -> Option<([f32; 2], f32)> {
    let (lo, hi) = cloud::bounds(points)?;
    let stride = (points.len() / 300).max(1);
    let probe: Vec<Point> = points.iter().step_by(stride).copied().collect();
    let score = |c: &[f32; 2]| share(shape, &probe, *c, params);
    let mut centre = [(lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0];
    let mut half = [(hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0];
    let mut steps = 10; // 11 × 11 candidates on the first pass
    let mut best = (centre, -1.0f32);
    // Each pass searches the box around the best so far with a finer grid.
    while half[0].max(half[1]) > params.tolerance / 4.0 {
        let candidates: Vec<[f32; 2]> = (0..=steps)
            .flat_map(|i| {
                (0..=steps).map(move |j| {
                    [
                        centre[0] - half[0] + 2.0 * half[0] * i as f32 / steps as f32,
                        centre[1] - half[1] + 2.0 * half[1] * j as f32 / steps as f32,
                    ]
                })
            })
            .collect();
        let scored: Vec<f32> = candidates.par_iter().map(score).collect();
        // Ties go to the first candidate, so the search is deterministic.
        for (c, s) in candidates.iter().zip(scored) {
            if s > best.1 {
                best = (*c, s);
            }
        }
        centre = best.0;
        half = [half[0] * 2.0 / steps as f32, half[1] * 2.0 / steps as f32];
        steps = 6;
    }
    (best.1 >= params.min_share).then_some(best)
}
