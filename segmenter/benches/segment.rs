//! Segmentation of a 640 × 480 scan of built-in scene 1. Goal (issue #3): under 15 ms here.
//!
//! `cargo bench -p segmenter --bench segment`

use cloud::Point;
use criterion::{criterion_group, criterion_main, Criterion};
use segmenter::{segment, SegmenterInput, SegmenterParams};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn bench(c: &mut Criterion) {
    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let scan = sim.scan(
        RobotPose {
            theta: 0.0,
            torso: 0.1,
        },
        0,
    );
    let input = SegmenterInput {
        points: &scan.points,
        sensor: Point::from(scan.sensor_pose.translation.vector),
        hint: Point::new(0.0, 0.0, 0.78),
    };
    let params = SegmenterParams::default();
    let seg = segment(&input, &params).unwrap();
    println!(
        "scan of {} points: target {} points, {} obstacles, {} table cells",
        scan.points.len(),
        seg.target.len(),
        seg.obstacles.len(),
        seg.table_points.len()
    );
    c.bench_function("segment_640x480_scene1", |b| {
        b.iter(|| segment(&input, &params).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
