//! The simulated PR2: ray casts against analytic shapes, determinism, and the built-in scenes.

use world::scene::{Obstacle, RobotStart, Scene, ShapeKind, Table};
use world::sim::TABLE_ID;
use world::truth::target_coverage;
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn shapes_scene() -> Scene {
    let shape = |shape, size, radius, height, x, y| Obstacle {
        shape,
        size,
        radius,
        height,
        x,
        y,
        yaw: 0.4,
    };
    Scene {
        name: "shapes".into(),
        table: Table::default(),
        robot: RobotStart::default(),
        objects: vec![world::scene::SceneObject {
            name: "plate".into(),
            x: -0.4,
            y: 0.25,
            yaw: 0.0,
            target: true,
        }],
        obstacles: vec![
            shape(ShapeKind::Sphere, None, Some(0.08), None, 0.0, -0.15),
            shape(
                ShapeKind::Box,
                Some([0.1, 0.16, 0.2]),
                None,
                None,
                0.0,
                0.15,
            ),
        ],
    }
}

/// Range noise at the scan's depths is at most ~2.5 mm (σ): 5σ bounds every point.
const NOISE_BOUND: f32 = 0.013;

#[test]
fn scanned_sphere_and_box_points_lie_on_their_surfaces() {
    let db = Database::builtin();
    let scene = shapes_scene();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let scan = sim.scan(
        RobotPose {
            theta: 0.0,
            torso: 0.2,
        },
        3,
    );
    let h = scene.table.height;
    let sphere_centre = nalgebra::Point3::new(0.0, -0.15, h + 0.08);
    let box_pose = scene.obstacles[1].pose().to_isometry(h);
    let (mut n_sphere, mut n_box, mut n_table) = (0, 0, 0);
    for (p, &id) in scan.points.iter().zip(&scan.truth) {
        match sim.name_of(id) {
            "obstacle1" => {
                n_sphere += 1;
                let d = (p.to_point3() - sphere_centre).norm() - 0.08;
                assert!(
                    d.abs() < NOISE_BOUND,
                    "sphere point {p:?} is {d} m off the surface"
                );
            }
            "obstacle2" => {
                n_box += 1;
                // Distance to the box surface, in the box frame (base centred at the origin).
                let q = box_pose.inverse() * p.to_point3();
                let c = nalgebra::Point3::new(q.x, q.y, q.z - 0.1);
                let out =
                    nalgebra::Vector3::new(c.x.abs() - 0.05, c.y.abs() - 0.08, c.z.abs() - 0.1);
                let d = out.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                assert!(
                    d.abs() < NOISE_BOUND,
                    "box point {p:?} is {d} m off the surface"
                );
            }
            "table" => {
                n_table += 1;
                assert!((p.z - h).abs() < NOISE_BOUND);
            }
            _ => {}
        }
    }
    assert!(
        n_sphere > 1000 && n_box > 1000 && n_table > 10000,
        "{n_sphere} {n_box} {n_table}"
    );
    assert_eq!(sim.name_of(TABLE_ID), "table");
}

#[test]
fn noiseless_points_are_exact_and_noise_has_the_documented_spread() {
    let db = Database::builtin();
    let scene = shapes_scene();
    let mut params = Pr2Params::default();
    params.camera.noise = false;
    let exact = SimWorld::new(&scene, &db, params)
        .unwrap()
        .scan(RobotPose::default(), 0);
    let noisy = SimWorld::new(&scene, &db, Pr2Params::default())
        .unwrap()
        .scan(RobotPose::default(), 0);
    let h = scene.table.height;
    let table_dev = |s: &world::Scan| -> Vec<f32> {
        s.points
            .iter()
            .zip(&s.truth)
            .filter(|(_, &t)| t == TABLE_ID)
            .map(|(p, _)| p.z - h)
            .collect()
    };
    assert!(table_dev(&exact).iter().all(|d| d.abs() < 1e-4));
    // Along the ray the depth error has σ(z); its vertical part is smaller by the ray's slope.
    let d = table_dev(&noisy);
    let rms = (d.iter().map(|x| x * x).sum::<f32>() / d.len() as f32).sqrt();
    assert!((0.0005..0.003).contains(&rms), "table rms {rms}");
}

#[test]
fn same_seed_same_scan_any_thread_count() {
    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let robot = RobotPose {
        theta: 0.3,
        torso: 0.1,
    };
    let a = sim.scan(robot, 42);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| sim.scan(robot, 42));
    assert_eq!(a.points, b.points);
    assert_eq!(a.truth, b.truth);
    let c = sim.scan(robot, 43);
    assert_ne!(a.points, c.points, "another seed gives other noise");
}

fn coverage(name: &str, theta: f32, torso: f32) -> world::truth::TargetCoverage {
    let db = Database::builtin();
    let scene = builtin_scene(name).unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let scan = sim.scan(RobotPose { theta, torso }, 0);
    target_coverage(&scan, &sim, &scene, &db, 0.006)
}

#[test]
fn builtin_scenes_hide_the_handle_from_the_start() {
    // Scene 1: the pan's body is in view, its handle is not; going around reveals it.
    let start = coverage("scene1", 0.0, 0.1);
    assert!(start.seen > 0.3 && start.seen_asymmetric < 0.1, "{start:?}");
    let around = coverage("scene1", 0.8, 0.1);
    assert!(around.seen_asymmetric > 0.1, "{around:?}");
    let start = coverage("scene2", 0.0, 0.1);
    assert!(start.seen > 0.2 && start.seen_asymmetric < 0.1, "{start:?}");
    // Scenes 3 and 4: partly visible with the torso down; raising it shows the handle.
    for s in ["scene3", "scene4"] {
        let low = coverage(s, 0.0, 0.0);
        let high = coverage(s, 0.0, 0.33);
        assert!(
            low.scan_points > 0 && low.seen_asymmetric < 0.1,
            "{s} low {low:?}"
        );
        assert!(high.seen_asymmetric > 0.3, "{s} high {high:?}");
    }
}
