//! The decision when the belief stops: the most probable hypothesis's best feasible grasp in
//! the world frame, or "unknown" when nothing is left to believe.

use cloud::{Point, Primitive};
use nalgebra::{Isometry3, Vector3};

use crate::model::ClassModel;
use crate::params::BeliefParams;
use crate::Belief;

#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    Grasp {
        class_index: usize,
        pose: cloud::Pose2,
        /// Gripper pose in the world frame (x: approach, y: closing).
        grasp: Isometry3<f32>,
        confidence: f64,
        /// Index of the base pose (of those `decide` was given) to grasp from.
        base: usize,
    },
    /// No class fits (none under e_T, or every hypothesis weighed to zero), or the best one has
    /// no feasible grasp.
    Unknown { why: String },
}

/// Length of the approach line that must be free of obstacles (m).
const APPROACH_CLEARANCE: f32 = 0.1;

/// Whether the gripper can come in along its approach axis without meeting a primitive, and
/// the grasp point is within reach of the base.
pub fn feasible(
    grasp: &Isometry3<f32>,
    primitives: &[Primitive],
    base: &Point,
    reach: f32,
) -> bool {
    let at = Point::from(grasp.translation.vector);
    let approach: Vector3<f32> = grasp.rotation * Vector3::x();
    let back = Point::from(at.to_vector() - approach * APPROACH_CLEARANCE);
    let reachable = (at.x - base.x).hypot(at.y - base.y) <= reach;
    reachable && !Primitive::any_occludes(primitives, &at, &back, 0.005)
}

/// The most probable state's best feasible grasp from the first of `bases` (robot base
/// positions, in order of preference: where the robot stands, then where it could go) from
/// which any grasp is feasible; among those, the grasp nearest that base.
pub fn decide(
    belief: &Belief,
    models: &[ClassModel],
    table_z: f32,
    primitives: &[Primitive],
    bases: &[Point],
    params: &BeliefParams,
) -> Decision {
    let Some((best, confidence)) = belief.best(models, params) else {
        return Decision::Unknown {
            why: "no class fits the target".into(),
        };
    };
    if !belief.viable(models, params) {
        return Decision::Unknown {
            why: "no class fits the target: every hypothesis is ruled out".into(),
        };
    }
    let model = &models[best.class_index];
    let pose = best.pose;
    // An "obstacle" standing within the decided object's own footprint is a piece of it that
    // the segmenter cut off (a handle past an occluder): it does not block its grasps.
    let inverse = pose.inverse();
    let primitives: Vec<Primitive> = primitives
        .iter()
        .filter(|p| {
            let [x, y] = p.footprint_center();
            let q = inverse.transform_point(&Point::new(x, y, 0.0));
            !model.footprint.contains([q.x, q.y], 0.0)
        })
        .copied()
        .collect();
    let world_of_object = pose.to_isometry(table_z);
    let grasps: Vec<Isometry3<f32>> = model
        .grasps
        .iter()
        .map(|g| world_of_object * g.pose)
        .collect();
    for (k, base) in bases.iter().enumerate() {
        let dist = |g: &Isometry3<f32>| (g.translation.x - base.x).hypot(g.translation.y - base.y);
        let nearest = grasps
            .iter()
            .filter(|g| feasible(g, &primitives, base, params.reach))
            .min_by(|a, b| dist(a).total_cmp(&dist(b)));
        if let Some(g) = nearest {
            return Decision::Grasp {
                class_index: best.class_index,
                pose,
                grasp: *g,
                confidence,
                base: k,
            };
        }
    }
    Decision::Unknown {
        why: format!(
            "{}: no feasible grasp from any of {} base poses",
            model.name,
            bases.len()
        ),
    }
}
