//! A target the database does not hold (DESIGN's "unknown" outcome): the simulated world has
//! an object the stages have never seen, and the closed loop must end saying so — never with a
//! confident grasp of some class it resembles.

use launcher::episode::{run_episode_in, StageParams, Stages};
use launcher::summary::Outcome;
use planner::Policy;
use world::mesh::{cuboid, revolve};
use world::scene::{Obstacle, SceneObject, ShapeKind};
use world::{Database, DatabaseParams, ObjectModel, Scene};

/// The built-in database plus two shapes none of its classes has: a box and a cone.
fn world_with_strangers() -> Database {
    let mut db = Database::builtin();
    let params = DatabaseParams::default();
    let cone = revolve(&[(0.0, 0.0), (0.06, 0.0), (0.0, 0.16)], 48);
    for (name, mesh) in [("carton", cuboid([0.07, 0.11, 0.16])), ("cone", cone)] {
        db.objects
            .push(ObjectModel::from_mesh(name, mesh, Some(None), Vec::new(), &params).unwrap());
    }
    db
}

fn scene_with(target: &str, x: f32, y: f32, yaw: f32) -> Scene {
    Scene {
        name: format!("unknown-{target}"),
        table: Default::default(),
        robot: Default::default(),
        objects: vec![
            SceneObject {
                name: target.into(),
                x,
                y,
                yaw,
                target: true,
            },
            SceneObject {
                name: "bowl".into(),
                x: x + 0.05,
                y: y - 0.22,
                yaw: 0.0,
                target: false,
            },
        ],
        obstacles: vec![Obstacle {
            shape: ShapeKind::Box,
            size: Some([0.06, 0.1, 0.2]),
            radius: None,
            height: None,
            x: x + 0.18,
            y: y + 0.1,
            yaw: 0.3,
        }],
    }
}

#[test]
fn a_target_not_in_the_database_is_unknown_never_a_confident_grasp() {
    let world = world_with_strangers();
    let known = Database::builtin();
    let stages = Stages::new(&known, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    let mut outcomes = Vec::new();
    for target in ["carton", "cone"] {
        for (k, (x, y, yaw)) in [(0.0, 0.0, 0.0), (-0.1, 0.1, 1.0), (0.05, -0.05, 2.2)]
            .into_iter()
            .enumerate()
        {
            let scene = scene_with(target, x, y, yaw);
            let s = run_episode_in(&stages, &planner, &scene, &world, k as u64).unwrap();
            eprintln!(
                "{target} at ({x}, {y}, {yaw}): {:?} after {} observations ({})",
                s.outcome,
                s.observations,
                s.why.as_deref().unwrap_or("")
            );
            assert_ne!(
                s.outcome,
                Outcome::Grasp,
                "{target} at ({x}, {y}): grasped as {:?}",
                s.decision
            );
            assert_eq!(s.correct, Some(false));
            outcomes.push(s.outcome);
        }
    }
    // Not merely giving up: the run says no class fits.
    assert!(
        outcomes.iter().all(|&o| o == Outcome::Unknown),
        "{outcomes:?}"
    );
}
