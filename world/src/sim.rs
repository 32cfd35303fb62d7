//! The simulated PR2: a base on a circle around the table, a torso, and a head depth camera
//! aimed at the table centre whose rays are cast against the scene's meshes.

use cloud::Point;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d::bounding_volume::Aabb;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::database::Database;
use crate::error::WorldError;
use crate::mesh::Mesh;
use crate::scene::{Scene, Table};

/// Ground-truth id of the table top; scene object i is `1 + i`, obstacle j is `1 + n_objects + j`.
pub const TABLE_ID: u16 = 0;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraParams {
    pub width: usize,
    pub height: usize,
    /// Horizontal and vertical field of view (degrees), a Kinect's 58° × 45°.
    pub hfov_deg: f32,
    pub vfov_deg: f32,
    /// Returns beyond this depth (m) are dropped, as a structured-light sensor loses them.
    pub max_range: f32,
    /// Add the range noise of DESIGN §6 (σ = 1.2 mm + 1.9 mm·(z − 0.4)²).
    pub noise: bool,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            hfov_deg: 58.0,
            vfov_deg: 45.0,
            max_range: 3.5,
            noise: true,
        }
    }
}

impl CameraParams {
    /// The same camera with every image dimension divided by `factor`, for quick checks.
    pub fn scaled_down(&self, factor: usize) -> Self {
        Self {
            width: (self.width / factor).max(1),
            height: (self.height / factor).max(1),
            ..self.clone()
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Pr2Params {
    /// Height of the head camera above the floor with the torso fully down (m).
    pub head_height: f32,
    pub camera: CameraParams,
}

impl Default for Pr2Params {
    fn default() -> Self {
        Self {
            head_height: 1.15,
            camera: CameraParams::default(),
        }
    }
}

/// Where the robot stands: angle on the base circle and torso height.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotPose {
    pub theta: f32,
    pub torso: f32,
}

impl RobotPose {
    /// Where the robot ends up when told to go here: the torso within its travel
    /// (0 … `scene::TORSO_MAX`). The simulated robot and the closed loop both move so.
    pub fn within_travel(self) -> Self {
        Self {
            torso: self.torso.clamp(0.0, crate::scene::TORSO_MAX),
            ..self
        }
    }
}

/// Where the robot can stand and where its camera then is: a base circle about the table
/// centre (the world origin), the head camera above the base aimed at the table-top centre.
/// The simulator and the planner (which predicts views from poses not yet visited) share it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// Radius of the base circle (m).
    pub radius: f32,
    /// Camera height with the torso down (m).
    pub head_height: f32,
    /// Height of the table top (m): the camera looks at its centre.
    pub table_height: f32,
}

impl Rig {
    pub fn of(scene: &Scene, params: &Pr2Params) -> Self {
        Self {
            radius: scene.robot.radius,
            head_height: params.head_height,
            table_height: scene.table.height,
        }
    }

    /// Camera to world, optical frame.
    pub fn sensor_pose(&self, robot: RobotPose) -> Isometry3<f32> {
        look_at(self.eye(robot), Point3::new(0.0, 0.0, self.table_height))
    }

    fn eye(&self, robot: RobotPose) -> Point3<f32> {
        Point3::new(
            self.radius * robot.theta.cos(),
            self.radius * robot.theta.sin(),
            self.head_height + robot.torso,
        )
    }

    /// The base's centre on the floor.
    pub fn base(&self, robot: RobotPose) -> Point {
        Point::new(
            self.radius * robot.theta.cos(),
            self.radius * robot.theta.sin(),
            0.0,
        )
    }
}

/// The noise seed of observation `step` (0 first) of a run seeded `seed`: the in-process loop
/// and the `pr2sim` process draw the same scans.
pub fn scan_seed(seed: u64, step: usize) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ step as u64
}

/// One depth scan in the world frame (origin on the floor under the table centre, z up).
#[derive(Clone, Debug)]
pub struct Scan {
    pub points: Vec<Point>,
    /// For tests only: the ground-truth id of the surface each point came from.
    pub truth: Vec<u16>,
    /// Camera to world; the optical frame (z forward, x right, y down).
    pub sensor_pose: Isometry3<f32>,
    pub robot: RobotPose,
}

impl Scan {
    /// The points that came from body `id` (ground truth; for tests and tools).
    pub fn points_of(&self, id: u16) -> Vec<Point> {
        self.points
            .iter()
            .zip(&self.truth)
            .filter(|(_, &t)| t == id)
            .map(|(p, _)| *p)
            .collect()
    }
}

struct Body {
    shape: TriMesh,
    aabb: Aabb,
}

/// A scene made ready for ray casting: every object and obstacle as a world-frame TriMesh.
pub struct SimWorld {
    table: Table,
    rig: Rig,
    bodies: Vec<Body>,
    names: Vec<String>,
    target_id: u16,
    pub params: Pr2Params,
}

/// The world-frame mesh of every body of the scene: objects in order, then obstacles.
pub fn scene_meshes(scene: &Scene, db: &Database) -> Result<Vec<(String, Mesh)>, WorldError> {
    let mut out = Vec::new();
    let h = scene.table.height;
    for o in &scene.objects {
        let model = db.get(&o.name).ok_or_else(|| {
            WorldError::invalid(
                &scene.name,
                format!("object {:?} is not in the database", o.name),
            )
        })?;
        out.push((
            o.name.clone(),
            model.mesh.transformed(&o.pose().to_isometry(h)),
        ));
    }
    for (j, ob) in scene.obstacles.iter().enumerate() {
        let shape = ob
            .shape()
            .map_err(|e| WorldError::invalid(&scene.name, format!("obstacle {}: {e}", j + 1)))?;
        out.push((
            format!("obstacle{}", j + 1),
            shape.mesh().transformed(&ob.pose().to_isometry(h)),
        ));
    }
    Ok(out)
}

impl SimWorld {
    pub fn new(scene: &Scene, db: &Database, params: Pr2Params) -> Result<Self, WorldError> {
        let mut bodies = Vec::new();
        let mut names = vec!["table".to_string()];
        for (name, mesh) in scene_meshes(scene, db)? {
            let shape = mesh.to_trimesh().ok_or_else(|| {
                WorldError::invalid(&scene.name, format!("{name}: not a valid triangle mesh"))
            })?;
            let aabb = shape.local_aabb();
            bodies.push(Body { shape, aabb });
            names.push(name);
        }
        let target = scene
            .target_index()
            .ok_or_else(|| WorldError::invalid(&scene.name, "the scene has no target"))?;
        Ok(Self {
            table: scene.table.clone(),
            rig: Rig::of(scene, &params),
            bodies,
            names,
            target_id: 1 + target as u16,
            params,
        })
    }

    /// Name of a ground-truth id ("table", an object's class, "obstacleN").
    pub fn name_of(&self, id: u16) -> &str {
        self.names
            .get(id as usize)
            .map(String::as_str)
            .unwrap_or("?")
    }

    pub fn target_id(&self) -> u16 {
        self.target_id
    }

    pub fn body_count(&self) -> usize {
        self.bodies.len()
    }

    /// Camera pose for a robot pose: the head above the base, looking at the table-top centre.
    pub fn sensor_pose(&self, robot: RobotPose) -> Isometry3<f32> {
        self.rig.sensor_pose(robot)
    }

    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// A full scan with noise seeded by `seed`: the same seed and pose give the same points,
    /// however many threads run it.
    pub fn scan(&self, robot: RobotPose, seed: u64) -> Scan {
        self.render(robot, &self.params.camera, seed, &|_| true)
    }

    /// Casts one ray per pixel against the table and the bodies for which `include(id)` holds.
    pub fn render(
        &self,
        robot: RobotPose,
        camera: &CameraParams,
        seed: u64,
        include: &(dyn Fn(u16) -> bool + Sync),
    ) -> Scan {
        let pose = self.sensor_pose(robot);
        let origin = Point3::from(pose.translation.vector);
        let rot = pose.rotation.to_rotation_matrix();
        let fx = camera.width as f32 / 2.0 / (camera.hfov_deg.to_radians() / 2.0).tan();
        let fy = camera.height as f32 / 2.0 / (camera.vfov_deg.to_radians() / 2.0).tan();
        let (cx, cy) = (camera.width as f32 / 2.0, camera.height as f32 / 2.0);
        let active: Vec<(u16, &Body)> = self
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| (1 + i as u16, b))
            .filter(|(id, _)| include(*id))
            .collect();
        let rows: Vec<(Vec<Point>, Vec<u16>)> = (0..camera.height)
            .into_par_iter()
            .map(|v| {
                // One stream per row: the noise does not depend on how rows are scheduled.
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(v as u64);
                let mut pts = Vec::new();
                let mut ids = Vec::new();
                for u in 0..camera.width {
                    // Direction with unit depth: the ray parameter is the depth z itself.
                    let d_cam =
                        Vector3::new((u as f32 + 0.5 - cx) / fx, (v as f32 + 0.5 - cy) / fy, 1.0);
                    let ray = Ray::new(origin, rot * d_cam);
                    let Some((depth, id)) = self.cast(&ray, &active, camera.max_range) else {
                        continue;
                    };
                    let depth = if camera.noise {
                        let sigma = 0.0012 + 0.0019 * (depth - 0.4).powi(2);
                        let n: f32 = StandardNormal.sample(&mut rng);
                        depth + sigma * n
                    } else {
                        depth
                    };
                    pts.push(Point::from(ray.point_at(depth)));
                    ids.push(id);
                }
                (pts, ids)
            })
            .collect();
        let mut points = Vec::new();
        let mut truth = Vec::new();
        for (p, i) in rows {
            points.extend(p);
            truth.extend(i);
        }
        Scan {
            points,
            truth,
            sensor_pose: pose,
            robot,
        }
    }

    /// Nearest hit (depth, id) of the ray, within `max_depth`.
    fn cast(&self, ray: &Ray, bodies: &[(u16, &Body)], max_depth: f32) -> Option<(f32, u16)> {
        let mut best: Option<(f32, u16)> = None;
        // The table top, analytically: the plane z = height within the rectangle.
        if ray.dir.z < 0.0 {
            let t = (self.table.height - ray.origin.z) / ray.dir.z;
            let p = ray.point_at(t);
            if t > 0.0
                && t <= max_depth
                && p.x.abs() <= self.table.size[0] / 2.0
                && p.y.abs() <= self.table.size[1] / 2.0
            {
                best = Some((t, TABLE_ID));
            }
        }
        for (id, body) in bodies {
            let limit = best.map_or(max_depth, |b| b.0);
            if body.aabb.cast_local_ray(ray, limit, true).is_none() {
                continue;
            }
            if let Some(t) = body.shape.cast_local_ray(ray, limit, true) {
                if t < limit {
                    best = Some((t, *id));
                }
            }
        }
        best
    }

    /// Points of body `id` seen from `robot` with and without the other bodies, at a reduced
    /// resolution: the share of the body that the others hide is `1 − seen/alone`.
    pub fn visibility(&self, robot: RobotPose, id: u16, downscale: usize) -> (usize, usize) {
        let mut camera = self.params.camera.scaled_down(downscale);
        camera.noise = false;
        let count = |scan: Scan| scan.truth.iter().filter(|&&t| t == id).count();
        let seen = count(self.render(robot, &camera, 0, &|_| true));
        let alone = count(self.render(robot, &camera, 0, &|b| b == id));
        (seen, alone)
    }
}

/// Camera-to-world pose of an optical frame at `eye` whose z axis points at `target`, x to the
/// right and y down in the image (world z is up).
pub fn look_at(eye: Point3<f32>, target: Point3<f32>) -> Isometry3<f32> {
    let z = (target - eye).normalize();
    let x = z
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}
