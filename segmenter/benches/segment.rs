//! Segmentation of a 640 × 480 scan of built-in scene 1 (goal of issue #3: under 15 ms here),
//! and of a real 640 × 480 Kinect frame (OSD learn36, data/osd): the table frame found, then the
//! segmentation, each timed, with the convexity split off beside it.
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
    // Without the two splits of touching objects (gaps, concave creases): what they cost.
    let mut plain = params.clone();
    plain.convexity.enabled = false;
    plain.min_split_voxels = usize::MAX;
    c.bench_function("segment_640x480_scene1_no_splits", |b| {
        b.iter(|| segment(&input, &plain).unwrap())
    });
    let mut gaps_only = params.clone();
    gaps_only.convexity.enabled = false;
    c.bench_function("segment_640x480_scene1_gap_split_only", |b| {
        b.iter(|| segment(&input, &gaps_only).unwrap())
    });

    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd/learn36.pcd");
    let frame = cloud::io::read_pcd(&path).unwrap();
    let frame_params = segmenter::FrameParams::default();
    c.bench_function("table_frame_kinect_learn36", |b| {
        b.iter(|| segmenter::table_frame(&frame.points, &frame_params).unwrap())
    });
    let (iso, _) = segmenter::table_frame(&frame.points, &frame_params).unwrap();
    let points = segmenter::transform_points(&frame.points, &iso);
    // The hint of OSD object 2 (the bench's: its point nearest its centroid), in the table frame.
    let labels = frame.scalar("label").unwrap();
    let object: Vec<Point> = (0..points.len())
        .filter(|&i| points[i].is_finite() && labels[i] >= 20.0 && labels[i] < 30.0)
        .map(|i| points[i])
        .collect();
    let c0 = cloud::centroid(&object).unwrap();
    let hint = *object
        .iter()
        .min_by(|a, b| a.distance(&c0).total_cmp(&b.distance(&c0)))
        .unwrap();
    let sensor = Point::from(iso.translation.vector);
    let real = SegmenterInput {
        points: &points,
        sensor,
        hint,
    };
    let seg = segment(&real, &params).unwrap();
    println!(
        "Kinect frame of {} points: target {} points, {} obstacles",
        points.len(),
        seg.target.len(),
        seg.obstacles.len()
    );
    c.bench_function("segment_kinect_learn36", |b| {
        b.iter(|| segment(&real, &params).unwrap())
    });
    c.bench_function("segment_kinect_learn36_no_splits", |b| {
        b.iter(|| segment(&real, &plain).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
