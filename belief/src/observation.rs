//! One observation as the belief sees it: the segments of a scan and where the camera was.

use cloud::{voxel_downsample, KdTree, Point, Primitive, VoxelMode};

use crate::BeliefParams;
use nalgebra::Isometry3;

/// The camera's field of view, for "should this point be visible".
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Camera to world, optical frame (z forward, x right, y down).
    pub pose: Isometry3<f32>,
    /// tan of half the horizontal and of half the vertical field of view.
    pub tan_half_fov: [f32; 2],
    pub max_range: f32,
}

impl Camera {
    /// A camera of the simulated PR2's kind at `pose`.
    pub fn new(pose: Isometry3<f32>, params: &world::sim::CameraParams) -> Self {
        Self {
            pose,
            tan_half_fov: [
                (params.hfov_deg.to_radians() / 2.0).tan(),
                (params.vfov_deg.to_radians() / 2.0).tan(),
            ],
            max_range: params.max_range,
        }
    }

    pub fn position(&self) -> Point {
        Point::from(self.pose.translation.vector)
    }

    /// Image coordinates in [−1, 1]² and depth of a world point in front of the camera.
    pub fn project(&self, p: &Point) -> Option<(f32, f32, f32)> {
        let c = self.pose.inverse_transform_point(&p.to_point3());
        (c.z > 0.0).then(|| {
            (
                c.x / c.z / self.tan_half_fov[0],
                c.y / c.z / self.tan_half_fov[1],
                c.z,
            )
        })
    }

    /// Whether a world point projects inside the image, in range.
    pub fn in_view(&self, p: &Point) -> bool {
        self.project(p)
            .is_some_and(|(u, v, z)| z <= self.max_range && u.abs() <= 1.0 && v.abs() <= 1.0)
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

/// The points an update weighs: the target reduced to `fit_voxel` (a near view returns tens of
/// thousands of points, and e barely changes) and the obstacle points to `obstacle_voxel`
/// (centroids). Build the [`Observation`] of them with [`Reduced::of`].
pub struct Reduced {
    pub target: Vec<Point>,
    pub obstacle_points: Vec<Point>,
}

impl Reduced {
    pub fn new(obs: &Observation, params: &BeliefParams) -> Self {
        let voxel =
            |points: &[Point], leaf: f32| voxel_downsample(points, leaf, VoxelMode::Centroid).0;
        let (target, obstacle_points) = rayon::join(
            || voxel(obs.target, params.fit_voxel),
            || voxel(obs.obstacle_points, params.obstacle_voxel),
        );
        Self {
            target,
            obstacle_points,
        }
    }

    /// `obs` with these points in place of its own.
    pub fn of<'a>(&'a self, obs: &Observation<'a>) -> Observation<'a> {
        Observation {
            target: &self.target,
            obstacle_points: &self.obstacle_points,
            ..*obs
        }
    }
}

/// An observation with what every hypothesis's weighing looks up in it, made once per update:
/// a KD-tree over the target and the observed obstacles' depth image.
pub struct Evidence<'a> {
    pub obs: Observation<'a>,
    pub target_tree: KdTree,
    pub obstacle_depth: ObservedDepth,
}

impl<'a> Evidence<'a> {
    pub fn new(obs: Observation<'a>, params: &BeliefParams) -> Self {
        Self {
            target_tree: KdTree::new(obs.target),
            obstacle_depth: ObservedDepth::new(
                obs.camera,
                obs.obstacle_points,
                params.visibility.depth_cells,
            ),
            obs,
        }
    }
}

/// What the observed obstacles hide from the camera: a coarse depth image of their points
/// (each splatted over its cell's neighbours, so that a 1 cm voxel grid leaves no holes).
/// A point behind it was not visible, whatever the primitives fitted to the obstacles say: a
/// box seen from the front is fitted as a thin slab, and the handle behind it is hidden.
pub struct ObservedDepth {
    camera: Camera,
    width: usize,
    height: usize,
    depth: Vec<f32>,
}

impl ObservedDepth {
    /// `cells` across the image's width (the height in proportion).
    pub fn new(camera: Camera, points: &[Point], cells: usize) -> Self {
        let width = cells.max(1);
        let ratio = camera.tan_half_fov[1] / camera.tan_half_fov[0];
        let height = ((width as f32 * ratio).round() as usize).max(1);
        let mut out = Self {
            camera,
            width,
            height,
            depth: vec![f32::INFINITY; width * height],
        };
        for p in points {
            if let Some((col, row, z)) = out.project(p) {
                for r in row.saturating_sub(1)..(row + 2).min(height) {
                    for c in col.saturating_sub(1)..(col + 2).min(width) {
                        let d = &mut out.depth[r * width + c];
                        *d = d.min(z);
                    }
                }
            }
        }
        out
    }

    fn project(&self, p: &Point) -> Option<(usize, usize, f32)> {
        let (u, v, z) = self.camera.project(p)?;
        if u.abs() > 1.0 || v.abs() > 1.0 {
            return None;
        }
        let col = (((u + 1.0) / 2.0 * self.width as f32) as usize).min(self.width - 1);
        let row = (((v + 1.0) / 2.0 * self.height as f32) as usize).min(self.height - 1);
        Some((col, row, z))
    }

    /// Whether an observed obstacle point lies in front of `p`, by more than `margin` (m).
    pub fn hides(&self, p: &Point, margin: f32) -> bool {
        self.project(p)
            .is_some_and(|(col, row, z)| self.depth[row * self.width + col] < z - margin)
    }
}
