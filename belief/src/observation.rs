//! One observation as the belief sees it: the segments of a scan and where the camera was.

use cloud::{Point, Primitive};
use nalgebra::Isometry3;

/// The camera's field of view, for "should this point be visible".
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Camera to world, optical frame (z forward, x right, y down).
    pub pose: Isometry3<f32>,
    pub hfov: f32,
    pub vfov: f32,
    pub max_range: f32,
}

impl Camera {
    /// A camera of the simulated PR2's kind at `pose`.
    pub fn new(pose: Isometry3<f32>, params: &world::sim::CameraParams) -> Self {
        Self {
            pose,
            hfov: params.hfov_deg.to_radians(),
            vfov: params.vfov_deg.to_radians(),
            max_range: params.max_range,
        }
    }

    pub fn position(&self) -> Point {
        Point::from(self.pose.translation.vector)
    }

    /// Whether a world point projects inside the image, in range.
    pub fn in_view(&self, p: &Point) -> bool {
        let c = self.pose.inverse_transform_point(&p.to_point3());
        c.z > 0.0
            && c.z <= self.max_range
            && (c.x / c.z).abs() <= (self.hfov / 2.0).tan()
            && (c.y / c.z).abs() <= (self.vfov / 2.0).tan()
    }
}

#[derive(Clone, Copy)]
pub struct Observation<'a> {
    /// The target segment (world frame).
    pub target: &'a [Point],
    /// Every obstacle segment's points.
    pub obstacle_points: &'a [Point],
    pub primitives: &'a [Primitive],
    /// The downsampled table points that were seen.
    pub table_points: &'a [Point],
    /// Height of the table top under the target.
    pub table_z: f32,
    pub camera: Camera,
}
