//! Grasp poses: generated for any object (a handle grasp, or rim grasps for round ones).
//!
//! Gripper frame convention: x is the approach direction (from the gripper into the object),
//! y the direction in which the fingers close, z = x × y.

use cloud::Point;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::symmetry::{ASYMMETRIC, REVOLVE};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspKind {
    Handle,
    Rim,
    /// Given in the database manifest.
    Manifest,
}

/// A gripper pose in the object frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    pub pose: Isometry3<f32>,
    pub kind: GraspKind,
}

/// The gripper pose at `position` approaching along `approach`, closing along `closing`
/// (made orthogonal to the approach).
pub fn gripper_pose(
    position: Point,
    approach: Vector3<f32>,
    closing: Vector3<f32>,
) -> Isometry3<f32> {
    let x = approach.normalize();
    let y = (closing - x * x.dot(&closing)).normalize();
    let z = x.cross(&y);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(position.to_vector()),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Rim grasps to spread around a round object.
const RIM_GRASPS: usize = 8;

/// Grasps for an object from its labelled surface points and symmetry axis:
/// - with asymmetric points (a handle): one top-down grasp on the handle, at the handle point
///   nearest the handle's centroid, closing across the handle's radial direction;
/// - otherwise: top-down grasps on the rim (the outermost points of the top 5 mm), closing
///   radially, spread evenly around the axis.
pub fn generate_grasps(points: &[Point], labels: &[u8], axis: Option<[f32; 2]>) -> Vec<Grasp> {
    let axis = axis.unwrap_or_else(|| {
        let c = cloud::centroid(points).unwrap_or_default();
        [c.x, c.y]
    });
    let down = -Vector3::z();
    let handle: Vec<Point> = points
        .iter()
        .zip(labels)
        .filter(|(_, &l)| l == ASYMMETRIC)
        .map(|(p, _)| *p)
        .collect();
    if !handle.is_empty() && labels.contains(&REVOLVE) {
        let c = cloud::centroid(&handle).unwrap_or_default();
        let at = *handle
            .iter()
            .min_by(|a, b| a.distance_squared(&c).total_cmp(&b.distance_squared(&c)))
            .unwrap_or(&c);
        let radial = Vector3::new(at.x - axis[0], at.y - axis[1], 0.0);
        let across = Vector3::new(-radial.y, radial.x, 0.0);
        let across = if across.norm() > 1e-6 {
            across
        } else {
            Vector3::y()
        };
        return vec![Grasp {
            pose: gripper_pose(at, down, across),
            kind: GraspKind::Handle,
        }];
    }
    let Some((_, hi)) = cloud::bounds(points) else {
        return Vec::new();
    };
    let radius = |p: &Point| ((p.x - axis[0]).powi(2) + (p.y - axis[1]).powi(2)).sqrt();
    let rim_radius = points
        .iter()
        .filter(|p| p.z > hi.z - 0.005)
        .map(radius)
        .fold(0.0f32, f32::max);
    if rim_radius <= 0.0 {
        return Vec::new();
    }
    (0..RIM_GRASPS)
        .map(|k| {
            let a = std::f32::consts::TAU * k as f32 / RIM_GRASPS as f32;
            let radial = Vector3::new(a.cos(), a.sin(), 0.0);
            let at = Point::new(
                axis[0] + rim_radius * a.cos(),
                axis[1] + rim_radius * a.sin(),
                hi.z - 0.01,
            );
            Grasp {
                pose: gripper_pose(at, down, radial),
                kind: GraspKind::Rim,
            }
        })
        .collect()
}
