//! A simulated 640 × 480 scan of a six-object scene. Goal (DESIGN §7): under 50 ms here.
//!
//! `cargo bench -p world --bench scan`

use criterion::{criterion_group, criterion_main, Criterion};
use world::scene::{RobotStart, Scene, SceneObject, Table};
use world::{Database, Pr2Params, RobotPose, SimWorld};

fn six_objects() -> Scene {
    let o = |name: &str, x: f32, y: f32, yaw: f32, target: bool| SceneObject {
        name: name.into(),
        x,
        y,
        yaw,
        target,
    };
    Scene {
        name: "six".into(),
        table: Table::default(),
        robot: RobotStart::default(),
        objects: vec![
            o("frying_pan", 0.05, 0.0, 1.2, true),
            o("bowl", -0.3, -0.2, 0.0, false),
            o("mug", 0.25, -0.25, 0.5, false),
            o("drinking_glass", 0.3, 0.25, 0.0, false),
            o("saucepan", -0.3, 0.18, 2.0, false),
            o("plate", -0.05, -0.25, 0.0, false),
        ],
        obstacles: vec![],
    }
}

fn bench(c: &mut Criterion) {
    let db = Database::builtin();
    let scene = six_objects();
    scene.validate(&db).expect("the bench scene is valid");
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let robot = RobotPose {
        theta: 0.0,
        torso: 0.1,
    };
    let n = sim.scan(robot, 0).points.len();
    println!(
        "scan of {} bodies: {n} points, {} threads",
        sim.body_count(),
        rayon::current_num_threads()
    );
    c.bench_function("scan_640x480_six_objects", |b| {
        b.iter(|| sim.scan(robot, 1))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
