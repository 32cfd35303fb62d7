//! Seeded random scenes: a target partly hidden from the start pose by one to four obstacles or
//! other database objects, nothing intersecting, everything on the table; or, in the
//! [`RandomSceneParams::behind_tall_box`] family, a target behind a tall box that hides the
//! telling part and often all of it.

use parry3d::query::distance;
use parry3d::shape::ConvexPolyhedron;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::database::Database;
use crate::error::WorldError;
use crate::mesh::Mesh;
use crate::scene::{Obstacle, RobotStart, Scene, SceneObject, ShapeKind, Table};
use crate::sim::{scene_meshes, Pr2Params, RobotPose, SimWorld};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomSceneParams {
    /// The share of the target hidden from the start pose must lie in this range.
    pub hidden_share: [f32; 2],
    /// Gap kept between the table edge and every object (m).
    pub edge_margin: f32,
    /// Least gap between any two bodies' convex hulls (m): objects set down by hand do not
    /// touch, and the segmenter's 2 cm clustering tells them apart.
    pub min_gap: f32,
    /// Probability that an occluder is a plain shape rather than a database object.
    pub shape_probability: f32,
    /// Scenes drawn before giving up.
    pub max_attempts: usize,
    /// Image downscale for the visibility check (4: a 160 × 120 render).
    pub check_downscale: usize,
    /// What stands between the robot and the target.
    pub first_occluder: FirstOccluder,
}

/// The first occluder, the one between the target and the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum FirstOccluder {
    /// A plain shape or a database object, as every other occluder.
    Any,
    /// A box `footprint` (depth along the line of sight, width across it, m) and a height drawn
    /// from `height`, turned at most `max_turn` (rad) from facing the robot.
    TallBox {
        footprint: [f32; 2],
        height: [f32; 2],
        max_turn: f32,
    },
}

impl Default for RandomSceneParams {
    fn default() -> Self {
        Self {
            hidden_share: [0.2, 0.8],
            edge_margin: 0.02,
            min_gap: 0.03,
            shape_probability: 0.6,
            max_attempts: 500,
            check_downscale: 4,
            first_occluder: FirstOccluder::Any,
        }
    }
}

/// The families of seeded scenes, by name: `random` (a target partly hidden by 1–4 occluders)
/// and `behind` ([`RandomSceneParams::behind_tall_box`]).
pub const FAMILIES: [&str; 2] = ["random", "behind"];

impl RandomSceneParams {
    /// The parameters of the family `name` (one of [`FAMILIES`]).
    pub fn family(name: &str) -> Option<Self> {
        match name {
            "random" => Some(Self::default()),
            "behind" => Some(Self::behind_tall_box()),
            _ => None,
        }
    }

    /// The hard family: a tall box (7 × 16 cm, 18–28 cm high) stands 3–10 cm in front of the
    /// target's footprint and hides 50–100 % of it from the start pose — the handle, most of the body, or
    /// all of it — with up to three more occluders anywhere.
    pub fn behind_tall_box() -> Self {
        Self {
            hidden_share: [0.5, 1.0],
            first_occluder: FirstOccluder::TallBox {
                footprint: [0.07, 0.16],
                height: [0.18, 0.28],
                max_turn: 0.3,
            },
            ..Self::default()
        }
    }
}

/// Scene `seed` of the family `family` (one of [`FAMILIES`]), named `FAMILY-SEED`.
pub fn family_scene(db: &Database, family: &str, seed: u64) -> Result<Scene, WorldError> {
    let params = RandomSceneParams::family(family).ok_or_else(|| {
        WorldError::invalid(
            family,
            format!("no such scene family; there are {}", FAMILIES.join(", ")),
        )
    })?;
    let mut scene = random_scene(db, seed, &params)?;
    scene.name = format!("{family}-{seed}");
    Ok(scene)
}

/// Draws scenes from `seed` until one satisfies every rule; the same seed gives the same scene.
pub fn random_scene(
    db: &Database,
    seed: u64,
    params: &RandomSceneParams,
) -> Result<Scene, WorldError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let origin = format!("random scene {seed}");
    if db.objects.is_empty() {
        return Err(WorldError::invalid(&origin, "the database has no objects"));
    }
    for _ in 0..params.max_attempts {
        let scene = draw(db, &mut rng, seed, params);
        if accept(&scene, db, params)? {
            return Ok(scene);
        }
    }
    Err(WorldError::invalid(
        origin,
        format!("no valid scene in {} attempts", params.max_attempts),
    ))
}

fn draw(db: &Database, rng: &mut ChaCha8Rng, seed: u64, params: &RandomSceneParams) -> Scene {
    let table = Table::default();
    let robot = RobotStart {
        radius: 1.0,
        theta: 0.0,
        torso: rng.random_range(0.0..=0.2),
    };
    let target_class = &db.objects[rng.random_range(0..db.objects.len())];
    let t = SceneObject {
        name: target_class.name.clone(),
        x: rng.random_range(-0.25..0.05),
        y: rng.random_range(-0.15..0.15),
        yaw: rng.random_range(-std::f32::consts::PI..std::f32::consts::PI),
        target: true,
    };
    let mut scene = Scene {
        name: format!("random-{seed}"),
        table,
        robot,
        objects: vec![t.clone()],
        obstacles: Vec::new(),
    };
    let others = rng.random_range(1..=4);
    for k in 0..others {
        if let (
            0,
            FirstOccluder::TallBox {
                footprint,
                height,
                max_turn,
            },
        ) = (k, &params.first_occluder)
        {
            scene.obstacles.push(Obstacle {
                shape: ShapeKind::Box,
                size: Some([
                    footprint[0],
                    footprint[1],
                    rng.random_range(height[0]..=height[1]),
                ]),
                radius: None,
                height: None,
                // Its near face 3–10 cm beyond the target's footprint, so that every class
                // fits behind it.
                x: t.x
                    + target_class.footprint_radius()
                    + footprint[0] / 2.0
                    + rng.random_range(0.03..0.1),
                y: t.y + rng.random_range(-0.1..0.1),
                yaw: rng.random_range(-max_turn..=*max_turn),
            });
            continue;
        }
        // The first occluder stands between the target and the robot (+x), the rest anywhere.
        let (x, y) = if k == 0 {
            (
                t.x + rng.random_range(0.12..0.3),
                t.y + rng.random_range(-0.12..0.12),
            )
        } else {
            (rng.random_range(-0.5..0.5), rng.random_range(-0.35..0.35))
        };
        let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        if rng.random::<f32>() < params.shape_probability {
            let shape = match rng.random_range(0..3) {
                0 => Obstacle {
                    shape: ShapeKind::Box,
                    size: Some([
                        rng.random_range(0.04..0.2),
                        rng.random_range(0.04..0.25),
                        rng.random_range(0.08..0.3),
                    ]),
                    radius: None,
                    height: None,
                    x,
                    y,
                    yaw,
                },
                1 => Obstacle {
                    shape: ShapeKind::Cylinder,
                    size: None,
                    radius: Some(rng.random_range(0.025..0.07)),
                    height: Some(rng.random_range(0.08..0.3)),
                    x,
                    y,
                    yaw: 0.0,
                },
                _ => Obstacle {
                    shape: ShapeKind::Sphere,
                    size: None,
                    radius: Some(rng.random_range(0.03..0.08)),
                    height: None,
                    x,
                    y,
                    yaw: 0.0,
                },
            };
            scene.obstacles.push(shape);
        } else {
            let class = &db.objects[rng.random_range(0..db.objects.len())];
            scene.objects.push(SceneObject {
                name: class.name.clone(),
                x,
                y,
                yaw,
                target: false,
            });
        }
    }
    scene
}

fn hull(mesh: &Mesh) -> Option<ConvexPolyhedron> {
    ConvexPolyhedron::from_convex_hull(&mesh.vertices)
}

/// The rules: on the table, no two bodies' convex hulls within `min_gap` (conservative: hulls
/// apart means bodies apart), and the hidden share of the target within range.
fn accept(scene: &Scene, db: &Database, params: &RandomSceneParams) -> Result<bool, WorldError> {
    let meshes = scene_meshes(scene, db)?;
    let (hx, hy) = (
        scene.table.size[0] / 2.0 - params.edge_margin,
        scene.table.size[1] / 2.0 - params.edge_margin,
    );
    for (_, m) in &meshes {
        let Some((lo, hi)) = m.bounds() else {
            return Ok(false);
        };
        if lo.x < -hx || hi.x > hx || lo.y < -hy || hi.y > hy {
            return Ok(false);
        }
    }
    let hulls: Vec<ConvexPolyhedron> = match meshes
        .iter()
        .map(|(_, m)| hull(m))
        .collect::<Option<Vec<_>>>()
    {
        Some(h) => h,
        None => return Ok(false),
    };
    let id = nalgebra::Isometry3::identity();
    for i in 0..hulls.len() {
        for j in i + 1..hulls.len() {
            if distance(&id, &hulls[i], &id, &hulls[j]).map_or(true, |d| d < params.min_gap) {
                return Ok(false);
            }
        }
    }
    let sim = SimWorld::new(scene, db, Pr2Params::default())?;
    let robot = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let (seen, alone) = sim.visibility(robot, sim.target_id(), params.check_downscale);
    if alone < 20 {
        return Ok(false);
    }
    let hidden = 1.0 - seen as f32 / alone as f32;
    Ok(hidden >= params.hidden_share[0] && hidden <= params.hidden_share[1])
}
