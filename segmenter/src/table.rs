//! The table: a RANSAC plane, near-horizontal, below the target hint.

use cloud::normals::plane_normal;
use cloud::Point;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::params::SegmenterParams;
use crate::ransac::count_beating;

/// The plane n·p + d = 0 with n pointing up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TablePlane {
    pub normal: Vector3<f32>,
    pub d: f32,
}

impl TablePlane {
    /// Signed height of a point above the plane (m).
    pub fn height_of(&self, p: &Point) -> f32 {
        self.normal.dot(&p.to_vector()) + self.d
    }

    /// The plane's z at (x, y).
    pub fn z_at(&self, x: f32, y: f32) -> f32 {
        -(self.normal.x * x + self.normal.y * y + self.d) / self.normal.z
    }

    fn through(a: &Point, b: &Point, c: &Point) -> Option<Self> {
        let n = (b.to_vector() - a.to_vector()).cross(&(c.to_vector() - a.to_vector()));
        let n = n.try_normalize(1e-12)?;
        let n = if n.z < 0.0 { -n } else { n };
        Some(Self {
            normal: n,
            d: -n.dot(&a.to_vector()),
        })
    }
}

/// Finds the table among `samples` (finite points): the near-horizontal plane with the most
/// inliers whose height lies between `hint.z − max_object_height` and the hint. Refined by a
/// least-squares fit to its inliers. Returns the plane and its inlier count among the samples.
pub fn find_table(
    samples: &[Point],
    hint: &Point,
    params: &SegmenterParams,
) -> Option<(TablePlane, usize)> {
    if samples.len() < 3 {
        return None;
    }
    let min_cos = params.plane_max_tilt_deg.to_radians().cos();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut best: Option<(TablePlane, usize)> = None;
    for _ in 0..params.plane_iterations {
        let pick = |rng: &mut ChaCha8Rng| samples[rng.random_range(0..samples.len())];
        let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let Some(plane) = TablePlane::through(&a, &b, &c) else {
            continue;
        };
        if plane.normal.z < min_cos {
            continue;
        }
        let below_hint = plane.height_of(hint);
        if !(0.0..=params.max_object_height).contains(&below_hint) {
            continue;
        }
        let Some(inliers) = count_beating(samples.len(), best.map(|(_, n)| n), |i| {
            plane.height_of(&samples[i]).abs() <= params.plane_threshold
        }) else {
            continue;
        };
        best = Some((plane, inliers));
    }
    let (plane, _) = best?;
    let inlier_idx: Vec<usize> = (0..samples.len())
        .filter(|&i| plane.height_of(&samples[i]).abs() <= params.plane_threshold)
        .collect();
    let refined = plane_normal(samples, &inlier_idx)
        .map(|n| {
            let n = if n.z < 0.0 { -n } else { n };
            let centre =
                cloud::centroid(&inlier_idx.iter().map(|&i| samples[i]).collect::<Vec<_>>())
                    .unwrap_or_default();
            TablePlane {
                normal: n,
                d: -n.dot(&centre.to_vector()),
            }
        })
        .filter(|p| p.normal.z >= min_cos)
        .unwrap_or(plane);
    let count = samples
        .iter()
        .filter(|p| refined.height_of(p).abs() <= params.plane_threshold)
        .count();
    Some((refined, count))
}
