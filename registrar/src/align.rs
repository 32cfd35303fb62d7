//! Alignment in (x, y, yaw): the closed-form two-point estimate, SAC-IA and ICP, and the
//! paper's fitness error.

use cloud::{Point, Pose2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::params::RegistrarParams;
use crate::template::{Described, Template};

/// A world point in the object frame of `pose`, its z measured from the table top.
fn to_object(inverse: &Pose2, q: &Point, table_z: f32) -> Point {
    let mut p = inverse.transform_point(q);
    p.z -= table_z;
    p
}

/// Nearest model point (index, distance) of each world point within `radius`, for the object
/// at `pose`, in the points' order. Bounded: a query far from the model would otherwise search
/// the whole tree.
fn nearest_model<'a>(
    tmpl: &'a Template,
    pose: &Pose2,
    table_z: f32,
    points: &'a [Point],
    radius: f32,
) -> impl Iterator<Item = (&'a Point, Option<(usize, f32)>)> + 'a {
    let inv = pose.inverse();
    points.iter().map(move |q| {
        let nearest = tmpl
            .model_surface
            .nearest_within(&to_object(&inv, q, table_z), radius);
        (q, nearest)
    })
}

/// Mean distance of the points to the coarse model at `pose`, each truncated at `truncation`:
/// the score of SAC-IA and of the rotation search, computed many times.
pub fn truncated_score(
    points: &[Point],
    table_z: f32,
    tmpl: &Template,
    pose: &Pose2,
    params: &RegistrarParams,
) -> f32 {
    let inv = pose.inverse();
    let d: f32 = points
        .iter()
        .map(|q| {
            let nearest = tmpl
                .coarse_surface
                .nearest_within(&to_object(&inv, q, table_z), params.truncation);
            nearest.map_or(params.truncation, |(_, d)| d)
        })
        .sum();
    d / points.len().max(1) as f32
}

/// The target points SAC-IA draws from, of `n`: about `keypoints` of them, evenly spaced.
pub fn keypoints(n: usize, params: &RegistrarParams) -> Vec<usize> {
    (0..n)
        .step_by((n / params.keypoints.max(1)).max(1))
        .collect()
}

/// SAC-IA restricted to (x, y, yaw): draws two target keypoints with distinct xy, a template
/// correspondence for each among its nearest in feature space, rejects pairs whose edge lengths
/// or heights above the table disagree, and keeps the pose with the lowest truncated mean
/// distance of the score points to the model. Returns that pose and its score.
pub fn sac_ia(
    target: &Described,
    table_z: f32,
    tmpl: &Template,
    params: &RegistrarParams,
    seed: u64,
) -> Option<(Pose2, f32)> {
    let n = target.points.len();
    if n < 2 || tmpl.view_points.is_empty() {
        return None;
    }
    let keypoints = &target.keypoints;
    // Per keypoint, its nearest template features among the view points at the same height
    // above the table: the height prerejection applied before the draw, not after it.
    let candidates: Vec<Vec<usize>> = keypoints
        .iter()
        .zip(&target.features)
        .map(|(&i, feature)| {
            let h = target.points[i].z - table_z;
            tmpl.feature_neighbours(feature, params.feature_pool)
                .into_iter()
                .filter(|&j| (tmpl.view_points[j].z - h).abs() <= params.z_tolerance)
                .take(params.feature_neighbours)
                .collect()
        })
        .collect();
    let score_set: Vec<Point> = target
        .points
        .iter()
        .step_by((n / params.score_points.max(1)).max(1))
        .copied()
        .collect();
    let score = |pose: &Pose2| truncated_score(&score_set, table_z, tmpl, pose, params);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<(Pose2, f32)> = None;
    let min_d2 = params.min_sample_distance * params.min_sample_distance;
    for _ in 0..params.sac_iterations {
        let (ki, kj) = (
            rng.random_range(0..keypoints.len()),
            rng.random_range(0..keypoints.len()),
        );
        let (qi, qj) = (target.points[keypoints[ki]], target.points[keypoints[kj]]);
        let dq2 = (qi.x - qj.x).powi(2) + (qi.y - qj.y).powi(2);
        if ki == kj || dq2 < min_d2 || candidates[ki].is_empty() || candidates[kj].is_empty() {
            continue;
        }
        let a = tmpl.view_points[candidates[ki][rng.random_range(0..candidates[ki].len())]];
        let b = tmpl.view_points[candidates[kj][rng.random_range(0..candidates[kj].len())]];
        // Prerejection: heights above the table, then edge lengths, must agree.
        if ((qi.z - table_z) - a.z).abs() > params.z_tolerance
            || ((qj.z - table_z) - b.z).abs() > params.z_tolerance
        {
            continue;
        }
        let (dq, dp) = (dq2.sqrt(), (a.x - b.x).hypot(a.y - b.y));
        if (dq - dp).abs() > params.edge_tolerance * dq.max(dp) {
            continue;
        }
        let Some(pose) =
            Pose2::from_pairs(&[([a.x, a.y], [qi.x, qi.y]), ([b.x, b.y], [qj.x, qj.y])])
        else {
            continue;
        };
        let s = score(&pose);
        if best.is_none_or(|(_, b)| s < b) {
            best = Some((pose, s));
            if s <= params.good_score {
                break;
            }
        }
    }
    best
}

/// ICP restricted to (x, y, yaw): pairs each target point with its nearest model point, drops
/// pairs farther than `max_correspondence_distance`, re-solves in closed form, until the pose
/// moves less than `icp_epsilon` or `iterations` pass.
pub fn icp(
    target: &[Point],
    table_z: f32,
    tmpl: &Template,
    init: Pose2,
    iterations: usize,
    params: &RegistrarParams,
) -> Pose2 {
    let stride = (target.len() / params.icp_points.max(1)).max(1);
    let target: Vec<Point> = target.iter().step_by(stride).copied().collect();
    let target = &target[..];
    let mut pose = init;
    // One buffer for every iteration's pairs: ICP runs tens of iterations per start.
    let mut pairs: Vec<([f32; 2], [f32; 2])> = Vec::with_capacity(target.len());
    for _ in 0..iterations {
        pairs.clear();
        pairs.extend(
            nearest_model(
                tmpl,
                &pose,
                table_z,
                target,
                params.max_correspondence_distance,
            )
            .filter_map(|(q, m)| {
                m.map(|(i, _)| {
                    let p = tmpl.model_points[i];
                    ([p.x, p.y], [q.x, q.y])
                })
            }),
        );
        let Some(next) = Pose2::from_pairs(&pairs) else {
            break;
        };
        let (dt, dyaw) = next.error_to(&pose);
        pose = next;
        if dt < params.icp_epsilon && dyaw < params.icp_epsilon {
            break;
        }
    }
    pose
}

/// How well the class at `pose` explains the target.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fitness {
    /// The paper's e: mean Euclidean distance from each target point to its nearest model point,
    /// each distance capped at `fitness_cap` (a point that far is unexplained either way, and
    /// the cap bounds the search).
    pub error: f32,
    /// Target points within `max_correspondence_distance` of the model.
    pub correspondences: usize,
    /// Bit k set when symmetry label k is matched (see `RegistrarParams::label_min_points`).
    pub symmetry_labels: u32,
}

pub fn fitness(
    target: &[Point],
    table_z: f32,
    tmpl: &Template,
    pose: &Pose2,
    params: &RegistrarParams,
) -> Fitness {
    let (mut sum, mut correspondences) = (0.0f64, 0usize);
    let mut per_label = [0usize; 32];
    for (_, m) in nearest_model(tmpl, pose, table_z, target, params.fitness_cap) {
        let Some((i, d)) = m else {
            sum += params.fitness_cap as f64;
            continue;
        };
        sum += d as f64;
        if d <= params.max_correspondence_distance {
            correspondences += 1;
        }
        if d <= params.label_distance {
            per_label[(tmpl.model_labels[i] as usize).min(31)] += 1;
        }
    }
    let needed = params
        .label_min_points
        .max((params.label_min_share * correspondences as f32).ceil() as usize);
    let labels = (0..32)
        .filter(|&k| per_label[k] >= needed.max(1))
        .fold(0u32, |m, k| m | 1 << k);
    let error = if target.is_empty() {
        f32::INFINITY
    } else {
        (sum / target.len() as f64) as f32
    };
    Fitness {
        error,
        correspondences,
        symmetry_labels: labels,
    }
}
