//! `vantage run --source`: the graph fed by real clouds instead of pr2sim — a folder of PCD
//! files, a ROS 2 bag that the `rosbags` Python package wrote (a recorder nobody here wrote),
//! with the camera placed by its /tf and /tf_static, and a ROS 2 topic that Eclipse Cyclone
//! DDS's Python binding publishes (a DDS nobody here wrote), which hears the answers back. Open
//! loop: the run is recorded, its stages replay, and each view is segmented as `vantage
//! perceive` segments that frame.
//!
//! The frame is OSD learn20 (data/osd: a real Kinect frame, labelled by hand; BSD-3).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::{vantage, vantage_with};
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

/// The table frame `vantage perceive` found in learn20, as the camera's pose in a z-up world.
fn table_pose(report: &serde_json::Value) -> nalgebra::Isometry3<f32> {
    let m: Vec<Vec<f32>> =
        serde_json::from_value(report["frame"]["input_to_frame"].clone()).unwrap();
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(m[0][3], m[1][3], m[2][3]),
        nalgebra::UnitQuaternion::from_matrix(&nalgebra::Matrix3::from_fn(|r, c| m[r][c])),
    )
}

/// `--pose=x,y,z,qx,qy,qz,qw` as the Python scripts take it.
fn pose_flag(pose: &nalgebra::Isometry3<f32>) -> String {
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
    format!(
        "--pose={},{},{},{},{},{},{}",
        t.x, t.y, t.z, q.i, q.j, q.k, q.w
    )
}

/// learn20 as PCL's binary PCD, for the Python scripts (they read no LZF).
fn binary_learn20(dir: &Path) -> PathBuf {
    let data = cloud::io::read_pcd(&learn20()).unwrap();
    let plain = dir.join("learn20-binary.pcd");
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
    plain
}

/// `vantage run --source …` recorded to `dir/run.mcap`; its summary and log.
fn run_source(dir: &Path, source: &Path, extra: &[&str]) -> (Summary, wire::log::Log) {
    let (s, log, _) = run_source_with(dir, source, HINT, extra, &[]);
    (s, log)
}

/// [`run_source`] with environment variables for `vantage`.
fn run_source_with(
    dir: &Path,
    source: &Path,
    hint: &str,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (Summary, wire::log::Log, String) {
    let log = dir.join("run.mcap");
    let summary = dir.join("summary.json");
    let mut args = vec![
        "run".to_string(),
        "--source".into(),
        source.display().to_string(),
        hint.into(),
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
    let o = vantage_with(&args, env);
    assert!(o.status.success(), "vantage run --source failed");
    let s: Summary = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    let said = String::from_utf8_lossy(&o.stderr).into_owned();
    (s, wire::log::read_log(&log).unwrap(), said)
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
    let pose = table_pose(&report);
    let t = pose.translation.vector;
    let plain = binary_learn20(dir.path());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/rosbags_bag.py");
    let write_bag = |name: &str, extra: &[&str]| {
        let bag = dir.path().join(name);
        let o = Command::new("python3")
            .arg(&script)
            .arg(&bag)
            .arg(pose_flag(&pose))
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

/// `vantage run --source ros2:TOPIC`: Cyclone DDS (`scripts/ros2_camera.py`) publishes a cloud
/// in the camera's frame as a driver would (best effort), with the camera's pose latched on
/// /tf_static; the graph takes it off DDS, segments it, and answers on ROS 2 — the segments and
/// the command (through the bridge) and the next view as a PoseStamped goal — all heard by the
/// same Cyclone participant. The cloud is pr2sim's first view of scene 1 (a scene the planner
/// must look around in, so that it asks for a next view), taken into the camera's frame; bad
/// samples come between the clouds.
#[test]
fn a_ros2_topic_published_by_cyclone_dds_feeds_the_graph_and_hears_its_answers() {
    use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};
    let dir = tempfile::tempdir().unwrap();
    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let scan = sim.scan(
        RobotPose {
            theta: scene.robot.theta,
            torso: scene.robot.torso,
        },
        0,
    );
    let pose = scan.sensor_pose;
    let to_camera = pose.inverse();
    let points = segmenter::transform_points(&scan.points, &to_camera);
    let pcd = dir.path().join("scene1-camera.pcd");
    cloud::io::write_pcd_fields(
        &pcd,
        &cloud::io::PcdFields {
            points: &points,
            width: points.len(),
            height: 1,
            colors: None,
            u32_fields: &[],
        },
        cloud::io::PcdEncoding::Binary,
    )
    .unwrap();
    let hint = segmenter::transform_points(&[scene.target_hint(&db)], &to_camera)[0];
    let want_target = segmenter::segment(
        &segmenter::SegmenterInput {
            points: &scan.points,
            sensor: cloud::Point::from(pose.translation.vector),
            hint: scene.target_hint(&db),
        },
        &segmenter::SegmenterParams::default(),
    )
    .unwrap()
    .target
    .len();

    // A domain of its own (0 … 101: higher ones' ports reach into Linux's ephemeral range);
    // the soak test's runs in another test binary, never at the same time.
    let domain = (std::process::id() % 90 + 10).to_string();
    let topic = "/camera/depth_registered/points";
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/ros2_camera.py");
    let camera = Command::new("python3")
        .arg(&script)
        .arg(&pcd)
        .arg(pose_flag(&pose))
        .args(["--topic", topic, "--rate", "2", "--seconds", "150", "--bad"])
        .env("ROS_DOMAIN_ID", &domain)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut camera = wire::stage::ChildGuard(camera);
    let (s, log, said) = run_source_with(
        dir.path(),
        &PathBuf::from(format!("ros2:{topic}")),
        &format!("--hint={},{},{}", hint.x, hint.y, hint.z),
        &["--views", "2", "--timeout", "120"],
        &[("ROS_DOMAIN_ID", &domain)],
    );
    // The camera publishes until told to stop, as a driver does.
    camera.ask_to_stop();
    let heard = camera.wait_with_output().unwrap();
    let out = String::from_utf8_lossy(&heard.stdout);
    eprintln!("camera:\n{out}\n{}", String::from_utf8_lossy(&heard.stderr));
    assert!(
        heard.status.success(),
        "the Cyclone DDS camera did not hear every answer (`python3 -m pip install cyclonedds rosbags`)"
    );
    assert_eq!(s.observations, 2, "{s:?}");
    // Between the clouds came bad samples (no z, data cut short, a PoseStamped on the topic):
    // the clouds it looked at were dropped and counted, by kind, and the run went on (a writer
    // of another type does not match the reader: DDS itself keeps its samples away).
    let account = said
        .lines()
        .find(|l| l.starts_with("ros2source:") && l.contains(" sent, "))
        .unwrap_or_else(|| panic!("no account from ros2source in:\n{said}"));
    let dropped: u64 = (account.split(" dropped").next())
        .and_then(|a| a.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{account}"));
    assert!(dropped >= 1 && account.contains("unusable"), "{account}");
    // Every scan is the cloud sent, placed by /tf_static (world → camera), in `world`, and
    // segmented as the simulator's own scan is.
    for m in log.of("scan") {
        let LogMessage::Scan(scan) = m else {
            unreachable!()
        };
        let recorded = nalgebra::Isometry3::from(scan.header.sensor_pose);
        let gap = (recorded.translation.vector - pose.translation.vector).norm();
        assert!(
            gap < 1e-4 && recorded.rotation.angle_to(&pose.rotation) < 1e-4,
            "sensor {recorded} vs {pose}"
        );
        assert_eq!(scan.payload.len(), points.len());
    }
    let sizes = target_sizes(&log);
    assert_eq!(sizes.len(), 2);
    for n in sizes {
        assert!(
            n.abs_diff(want_target) * 50 <= want_target,
            "{n} target points vs {want_target} in the simulator's frame"
        );
    }
    let got: serde_json::Value = serde_json::from_str(&out).unwrap();
    let segments = &got["topics"]["/vantage/segments"]["first"];
    assert_eq!(
        segments["fields"],
        serde_json::json!(["x", "y", "z", "label"])
    );
    let n = segments["width"].as_u64().unwrap() * segments["height"].as_u64().unwrap();
    assert!(n > 1000, "{segments}");
    assert_eq!(segments["data_bytes"].as_u64().unwrap(), n * 16);
    assert_eq!(segments["frame_id"], "world");
    let command = &got["topics"]["/vantage/command"]["first"];
    assert_eq!(command["kind"], 0, "a move: {command}");
    // The next view: the camera on the rig's circle (through the first camera, about the
    // world's origin) at the torso the command names, looking towards the table's centre.
    let view = &got["topics"]["/vantage/next_view"]["first"];
    assert_eq!(view["frame_id"], "world");
    let p: Vec<f32> = serde_json::from_value(view["position"].clone()).unwrap();
    let at = pose.translation.vector;
    assert!(
        (p[0].hypot(p[1]) - at.xy().norm()).abs() < 1e-3,
        "{view} vs the first camera at {at}"
    );
    let torso = command["torso"].as_f64().unwrap() as f32;
    // The rig's head height is the first camera's (its torso counted as 0 there).
    assert!(
        (p[2] - (at.z + torso)).abs() < 1e-3,
        "{view}: torso {torso}"
    );
    let q: Vec<f32> = serde_json::from_value(view["orientation"].clone()).unwrap();
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[3], q[0], q[1], q[2],
    ));
    let forward = q * nalgebra::Vector3::z();
    let inward = -nalgebra::Vector3::new(p[0], p[1], 0.0).normalize();
    assert!(
        forward.xy().normalize().dot(&inward.xy()) > 0.99,
        "{view} looks {forward}"
    );
}
