//! `vantage run --source`: the graph fed by recorded real clouds instead of pr2sim — a folder of
//! PCD files, and a ROS 2 bag that the `rosbags` Python package wrote (a recorder nobody here
//! wrote), with the camera placed by its /tf and /tf_static. Open loop: the run is recorded, its
//! stages replay, and each view is segmented as `vantage perceive` segments that frame.
//!
//! The frame is OSD learn20 (data/osd: a real Kinect frame, labelled by hand; BSD-3).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::vantage;
use launcher::summary::Summary;
use wire::log::LogMessage;
use wire::messages::LABEL_TARGET;

fn learn20() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd/learn20.pcd")
}

/// A point on learn20's box (its labelled object 1), in the camera frame.
const HINT: &str = "--hint=-0.006,0.0967,0.7";

/// `vantage perceive --only segment` on learn20: its report.
fn perceived(dir: &Path) -> serde_json::Value {
    let out = dir.join("perceive");
    let o = vantage(&[
        "perceive".into(),
        learn20().display().to_string(),
        HINT.into(),
        "--only".into(),
        "segment".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert!(o.status.success());
    serde_json::from_slice(&std::fs::read(out.join("perception.json")).unwrap()).unwrap()
}

/// `vantage run --source …` recorded to `dir/run.mcap`; its summary and log.
fn run_source(dir: &Path, source: &Path, extra: &[&str]) -> (Summary, wire::log::Log) {
    let log = dir.join("run.mcap");
    let summary = dir.join("summary.json");
    let mut args = vec![
        "run".to_string(),
        "--source".into(),
        source.display().to_string(),
        HINT.into(),
        "--prefix".into(),
        // Per test: the tests of this file run at once in one process.
        format!(
            "vantage-source-{}-{}",
            source.file_name().unwrap().to_string_lossy(),
            std::process::id()
        ),
        "--record".into(),
        log.display().to_string(),
        "--summary".into(),
        summary.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let o = vantage(&args);
    assert!(o.status.success(), "vantage run --source failed");
    let s: Summary = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    (s, wire::log::read_log(&log).unwrap())
}

/// Target points in each recorded segmentation.
fn target_sizes(log: &wire::log::Log) -> Vec<usize> {
    log.of("segments")
        .map(|m| match m {
            LogMessage::Segments(s) => s.payload.iter().filter(|p| p.label == LABEL_TARGET).count(),
            _ => unreachable!(),
        })
        .collect()
}

fn replays_the_same(log: &Path, stage: &str) {
    let o = vantage(&[
        "replay".into(),
        log.display().to_string(),
        "--stage".into(),
        stage.into(),
        "--diff".into(),
    ]);
    assert!(o.status.success(), "replay of the {stage} differs");
}

#[test]
fn a_folder_of_pcd_files_feeds_the_graph_open_loop() {
    let dir = tempfile::tempdir().unwrap();
    let report = perceived(dir.path());
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    for name in ["0.pcd", "1.pcd"] {
        std::fs::copy(learn20(), frames.join(name)).unwrap();
    }
    let (s, log) = run_source(dir.path(), &frames, &[]);
    // No truth to check: the summary says so; each view that was answered is a step.
    assert!(s.truth.is_none() && s.correct.is_none());
    assert!(s.observations >= 1, "{s:?}");
    let scans: Vec<_> = log.of("scan").collect();
    assert_eq!(scans.len(), s.observations);
    for m in &scans {
        let LogMessage::Scan(scan) = m else {
            unreachable!()
        };
        // Every point of the organised 640 × 480 frame, NaN included, in the table frame.
        assert_eq!(scan.payload.len(), 640 * 480);
    }
    // The same frame and segmentation as perceive's.
    let want = report["target"]["points"].as_u64().unwrap() as usize;
    assert!(want > 1000, "{report}");
    assert!(
        target_sizes(&log).iter().all(|&n| n == want),
        "{:?} vs {want}",
        target_sizes(&log)
    );
    assert_eq!(log.of("command").count(), s.observations);
    replays_the_same(&dir.path().join("run.mcap"), "segmenter");
    replays_the_same(&dir.path().join("run.mcap"), "planner");
}

#[test]
fn a_ros2_bag_written_by_rosbags_feeds_the_graph_with_its_tf() {
    let dir = tempfile::tempdir().unwrap();
    let report = perceived(dir.path());
    // The table frame perceive found, as the camera's pose in a z-up world: the bag's /tf then
    // places the camera there, and the pipeline runs in the bag's `world`.
    let m: Vec<Vec<f32>> =
        serde_json::from_value(report["frame"]["input_to_frame"].clone()).unwrap();
    let pose = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(m[0][3], m[1][3], m[2][3]),
        nalgebra::UnitQuaternion::from_matrix(&nalgebra::Matrix3::from_fn(|r, c| m[r][c])),
    );
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
    // PCL's binary PCD for the script (it reads no LZF).
    let data = cloud::io::read_pcd(&learn20()).unwrap();
    let plain = dir.path().join("learn20-binary.pcd");
    cloud::io::write_pcd_fields(
        &plain,
        &cloud::io::PcdFields {
            points: &data.points,
            width: data.width,
            height: data.height,
            colors: data.colors.as_deref(),
            u32_fields: &[],
        },
        cloud::io::PcdEncoding::Binary,
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/rosbags_bag.py");
    let write_bag = |name: &str, extra: &[&str]| {
        let bag = dir.path().join(name);
        let o = Command::new("python3")
            .arg(&script)
            .arg(&bag)
            .arg(format!(
                "--pose={},{},{},{},{},{},{}",
                t.x, t.y, t.z, q.i, q.j, q.k, q.w
            ))
            .args(extra)
            .args([&plain, &plain])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{} (the rosbags package: `python3 -m pip install rosbags`, as scripts/setup.sh does):\n{}",
            script.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        bag
    };
    // The camera rises 3 cm from the first /tf sample to the last: each cloud's pose is an
    // interpolation (cloud k of 2 at k/3 of the way: 1 cm below, 1 cm above the pose given).
    let rise = 0.03f32;
    let bag = write_bag("bag", &["--rise", "0.03"]);
    // The same bag with zstd chunks (as `ros2 bag record -s mcap` may write them) gives the
    // same segments.
    let zstd = write_bag("zstd", &["--compress", "--rise", "0.03"]);
    let (_, zstd_log) = run_source(dir.path(), &zstd, &[]);
    let (s, log) = run_source(dir.path(), &bag, &[]);
    assert_eq!(target_sizes(&zstd_log), target_sizes(&log));
    assert!(s.observations >= 1, "{s:?}");
    // The sensor where /tf put it (world → base_link → camera, interpolated), in `world`.
    for (k, m) in log.of("scan").enumerate() {
        let LogMessage::Scan(scan) = m else {
            unreachable!()
        };
        let recorded = nalgebra::Isometry3::from(scan.header.sensor_pose);
        let between = (k + 1) as f32 / 3.0;
        let want = t + nalgebra::Vector3::z() * rise * (between - 0.5);
        let gap = (recorded.translation.vector - want).norm();
        let turn = recorded.rotation.angle_to(&pose.rotation);
        assert!(gap < 1e-4 && turn < 1e-4, "sensor {recorded} vs {pose}");
        assert_eq!(scan.payload.len(), 640 * 480);
    }
    // The same target as perceive's in the table frame (the same points, moved rigidly).
    let want = report["target"]["points"].as_u64().unwrap() as usize;
    for n in target_sizes(&log) {
        assert!(
            n.abs_diff(want) * 50 <= want,
            "{n} target points vs perceive's {want}"
        );
    }
    replays_the_same(&dir.path().join("run.mcap"), "segmenter");

    // What a user gets wrong is said: a topic the bag lacks, a hint far from the cloud.
    let o = vantage(&[
        "run".into(),
        "--source".into(),
        bag.display().to_string(),
        HINT.into(),
        "--topic".into(),
        "/nope".into(),
        "--no-record".into(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("/camera/depth_registered/points"),
        "{e}"
    );
    let o = vantage(&[
        "run".into(),
        "--source".into(),
        bag.display().to_string(),
        "--hint=3,3,3".into(),
        "--no-record".into(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("own frame"), "{e}");
}
