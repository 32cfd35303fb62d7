//! One observation as the belief sees it: the segments of a scan and where the camera was.

use cloud::{voxel_downsample, Occluders, Point, Primitive, RadiusGrid, VoxelMode};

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

    /// Whether every point of the ball at `centre` (world frame) of `radius` is in view
    /// (`Some(true)`), none is (`Some(false)`), or it cannot tell. A millimetre to spare on
    /// each side, so that [`Camera::in_view`] of each point in the ball, rounding and all,
    /// answers the same: the planner asks this of a hypothesis before asking it of each of its
    /// samples.
    pub fn ball_in_view(&self, centre: &Point, radius: f32) -> Option<bool> {
        const SPARE: f32 = 1e-3;
        let c = self.pose.inverse_transform_point(&centre.to_point3());
        let r = radius + SPARE;
        // Signed distances to the four side planes, positive inside.
        let side = |t: f32, a: f32| [(t * c.z - a), (t * c.z + a)].map(|d| d / t.hypot(1.0));
        let [tx, ty] = self.tan_half_fov;
        let sides = side(tx, c.x).into_iter().chain(side(ty, c.y));
        let (mut inside, mut outside) = (c.z - r > 0.0 && c.z + r <= self.max_range, false);
        for d in sides {
            inside &= d >= r;
            outside |= d <= -r;
        }
        outside |= c.z + r < 0.0 || c.z - r > self.max_range;
        if outside {
            Some(false)
        } else if inside {
            Some(true)
        } else {
            None
        }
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
/// a fixed-radius grid over the target (the radius of the `BeliefParams` it is made with, which
/// must be those it is weighed with) and the observed obstacles' depth image.
pub struct Evidence<'a> {
    pub obs: Observation<'a>,
    /// The target's points, asked whether one lies within `visibility.seen_radius`.
    pub target_near: RadiusGrid,
    pub obstacle_depth: ObservedDepth,
    /// The observation's primitives, made ready for a sight line per model point.
    pub occluders: Occluders,
}

impl<'a> Evidence<'a> {
    pub fn new(obs: Observation<'a>, params: &BeliefParams) -> Self {
        Self {
            target_near: RadiusGrid::new(obs.target, params.visibility.seen_radius),
            obstacle_depth: ObservedDepth::new(
                obs.camera,
                obs.obstacle_points,
                params.visibility.depth_cells,
            ),
            occluders: Occluders::new(obs.primitives),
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

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    use super::*;

    /// Points of balls all over and around the view: where the ball test answers, every point
    /// of the ball (its centre, its surface along many directions) answers the same.
    #[test]
    fn a_ball_in_or_out_of_view_means_each_of_its_points_is() {
        let pose = Isometry3::from_parts(
            Translation3::new(-1.0, 0.2, 1.3),
            UnitQuaternion::face_towards(&Vector3::new(1.0, -0.1, -0.6), &Vector3::z()),
        );
        let camera = Camera::new(pose, &world::sim::CameraParams::default());
        let (mut told, mut asked) = (0, 0);
        let mut state = 0x9e37_79b9u32;
        let mut unit = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as f32 / u32::MAX as f32
        };
        for _ in 0..4000 {
            let centre = Point::new(
                -1.5 + 4.0 * unit(),
                -2.0 + 4.0 * unit(),
                -0.5 + 3.0 * unit(),
            );
            let radius = 0.3 * unit();
            asked += 1;
            let Some(all) = camera.ball_in_view(&centre, radius) else {
                continue;
            };
            told += 1;
            for _ in 0..40 {
                let d = Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5);
                let d = d.try_normalize(1e-6).unwrap_or(Vector3::x()) * radius * unit().sqrt();
                let p = Point::from(centre.to_vector() + d);
                assert_eq!(camera.in_view(&p), all, "{centre:?} r {radius}: {p:?}");
            }
        }
        // The test tells most balls apart; the rest are left to the points.
        assert!(told > asked / 2, "{told} of {asked}");
    }
}
