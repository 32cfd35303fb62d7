//! Ground truth the simulator knows and tests use: which part of the target a scan shows.

use cloud::{KdTree, Pose2};

use crate::database::{Database, ObjectModel};
use crate::scene::Scene;
use crate::sim::{Scan, SimWorld};
use crate::symmetry::ASYMMETRIC;

/// How much of the target a scan shows, measured on the model's own surface points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetCoverage {
    /// Target points in the scan.
    pub scan_points: usize,
    /// Share of the model's surface points with a scan point of the target within `radius`.
    pub seen: f32,
    /// The same share over the model's asymmetric points only (0 for a wholly symmetric object).
    pub seen_asymmetric: f32,
}

/// Coverage of the target by `scan`: model points (placed at the true pose) within `radius`
/// of a target return.
pub fn target_coverage(
    scan: &Scan,
    sim: &SimWorld,
    scene: &Scene,
    db: &Database,
    radius: f32,
) -> TargetCoverage {
    let target = scene.target();
    let model = db.get(&target.name).expect("validated scene");
    let id = sim.target_id();
    let hits = scan.points_of(id);
    let tree = KdTree::new(&hits);
    let pose = target.pose();
    let h = scene.table.height;
    let (mut seen, mut seen_asym, mut asym) = (0usize, 0usize, 0usize);
    for (p, &l) in model.points.iter().zip(&model.labels) {
        let mut w = pose.transform_point(p);
        w.z += h;
        let near = tree.nearest(&w).is_some_and(|(_, d)| d <= radius);
        seen += near as usize;
        if l == ASYMMETRIC {
            asym += 1;
            seen_asym += near as usize;
        }
    }
    TargetCoverage {
        scan_points: hits.len(),
        seen: seen as f32 / model.points.len().max(1) as f32,
        seen_asymmetric: if asym == 0 {
            0.0
        } else {
            seen_asym as f32 / asym as f32
        },
    }
}

/// A decided pose's error against the true one (distance m, yaw rad), modulo the object's
/// symmetry: for an object symmetric as a whole every rotation about its axis is the same
/// state (see `Pose2::error_modulo`).
pub fn pose_error(model: &ObjectModel, decided: &Pose2, truth: &Pose2) -> (f32, f32) {
    decided.error_modulo(truth, model.axis.filter(|_| model.symmetric_whole()))
}
