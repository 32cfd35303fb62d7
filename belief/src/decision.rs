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
    // An "obstacle" standing within the decided object's own footprint, or holding a share of
    // its surface, is a piece of it that the segmenter cut off (a handle past an occluder, or
    // parted from its body at their concave junction): it does not block its grasps.
    let inverse = pose.inverse();
    let to_world = pose.lifted(table_z);
    let surface: Vec<Point> = model.points.iter().map(|p| to_world.apply(p)).collect();
    let holds_a_piece = |primitive: &Primitive| {
        let inside = surface.iter().filter(|p| primitive.contains(p)).count();
        inside as f32 >= params.piece_of_object * surface.len() as f32
    };
    let primitives: Vec<Primitive> = primitives
        .iter()
        .filter(|p| {
            let [x, y] = p.footprint_center();
            let q = inverse.transform_point(&Point::new(x, y, 0.0));
            !model.footprint.contains([q.x, q.y], 0.0) && !holds_a_piece(p)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::class_models;
    use cloud::Pose2;
    use world::Database;

    /// A mug's handle parted from its body comes out as a sphere over the handle, its centre
    /// past the mug's footprint: it is a piece of the mug and blocks nothing. A sphere on the
    /// handle's way in that holds next to none of the mug still blocks it.
    #[test]
    fn an_obstacle_holding_a_piece_of_the_object_does_not_block_its_grasps() {
        let db = Database::builtin();
        let models = class_models(&db);
        let mug = db.index_of("mug").unwrap();
        let [handle] = &models[mug].grasps[..] else {
            panic!("the built-in mug has one grasp, by its handle");
        };
        let table_z = 0.75;
        let pose = Pose2::new(0.1, -0.2, 0.7);
        let belief = Belief::uniform(&[(mug, pose)]);
        let to_world = pose.lifted(table_z);
        let sphere = |object_frame: Point, radius: f32| {
            let c = to_world.apply(&object_frame);
            Primitive::Sphere {
                center: [c.x, c.y, c.z],
                radius,
                z_min: table_z,
                z_max: c.z + radius,
            }
        };
        let grasp = handle.pose.translation.vector;
        assert!(
            grasp.x > 0.05 && models[mug].radius < 0.08,
            "the handle runs along +x"
        );
        // Centred 8.5 cm out, past the footprint (the handle ends at 7.3 cm), over the handle.
        let over_handle = sphere(Point::new(0.085, 0.0, grasp.z), 0.045);
        // The gripper comes down on the handle; a ball beside its way, over the handle's end.
        let approach = handle.pose.rotation * nalgebra::Vector3::x();
        assert!(approach.z < -0.99, "{approach:?}");
        let ahead = sphere(Point::new(0.095, 0.0, grasp.z + 0.07), 0.035);
        let base = Point::new(0.8, -0.2, 0.0);
        let decided = |primitives: &[Primitive], params: &BeliefParams| {
            decide(&belief, &models, table_z, primitives, &[base], params)
        };
        let params = BeliefParams::default();
        assert!(matches!(
            decided(&[over_handle], &params),
            Decision::Grasp { .. }
        ));
        assert!(matches!(
            decided(&[ahead], &params),
            Decision::Unknown { .. }
        ));
        let never = BeliefParams {
            piece_of_object: 2.0,
            ..BeliefParams::default()
        };
        assert!(matches!(
            decided(&[over_handle], &never),
            Decision::Unknown { .. }
        ));
    }
}
