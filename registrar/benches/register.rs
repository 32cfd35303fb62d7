//! All built-in classes registered to one target segment (scene 1, first view), and the
//! ICP-only update. Goals (issue #4): under 100 ms and under 10 ms here.
//!
//! `cargo bench -p registrar --bench register`

use cloud::Point;
use criterion::{criterion_group, criterion_main, Criterion};
use registrar::{Registrar, RegistrarParams, Target};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn bench(c: &mut Criterion) {
    let db = Database::builtin();
    let built = std::time::Instant::now();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let nodes: usize = reg
        .templates
        .iter()
        .map(|t| t.model_surface.node_count() + t.coarse_surface.node_count())
        .sum();
    println!(
        "templates built in {:.0} ms; their nearest-point grids: {:.1} MiB",
        built.elapsed().as_secs_f64() * 1e3,
        nodes as f64 * 4.0 / (1 << 20) as f64
    );
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let scan = sim.scan(
        RobotPose {
            theta: 0.0,
            torso: scene.robot.torso,
        },
        0,
    );
    let points: Vec<Point> = scan.points_of(sim.target_id());
    let target = Target {
        points: &points,
        sensor: Point::from(scan.sensor_pose.translation.vector),
        table_z: scene.table.height,
    };
    let first = reg.register(&target);
    println!(
        "{} target points, {} classes, {} threads",
        points.len(),
        first.len(),
        rayon::current_num_threads()
    );
    let next_scan = sim.scan(
        RobotPose {
            theta: 0.4,
            torso: scene.robot.torso,
        },
        1,
    );
    let next_points: Vec<Point> = next_scan.points_of(sim.target_id());
    let next = Target {
        points: &next_points,
        sensor: Point::from(next_scan.sensor_pose.translation.vector),
        table_z: scene.table.height,
    };
    c.bench_function("register_first_view_6_classes", |b| {
        b.iter(|| reg.register(&target))
    });
    c.bench_function("refine_icp_6_classes", |b| {
        b.iter(|| reg.refine(&next, &first))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
