//! The `segmenter` binary as its own process: a scan published on `vantage/scan` comes back
//! on `vantage/segments` labelled as the library labels it; bad input gives a status, and
//! SIGTERM ends the process cleanly.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use cloud::Point;
use segmenter::{segment, SegmenterInput, SegmenterParams};
use wire::messages::{
    LabelledPoint, ScanHeader, SegmentStatus, SegmentsHeader, Stamp, Transform, WirePoint,
    LABEL_TARGET,
};
use wire::services::{SCAN, SEGMENTS};
use wire::{Inbox, Outbox, Services};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn await_segments(
    inbox: &Inbox<LabelledPoint, SegmentsHeader>,
) -> (SegmentsHeader, Vec<LabelledPoint>) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        if let Some(s) = inbox.next(Duration::from_millis(500)).unwrap() {
            return (*s.user_header(), s.payload().to_vec());
        }
    }
    panic!("no segments within 30 s");
}

#[test]
fn segmenter_process_labels_a_scan() {
    let prefix = format!("vantage-seg-test-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let scans = Outbox::<WirePoint, ScanHeader>::open(&services, &SCAN).unwrap();
    let segments = Inbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS).unwrap();
    let mut child = wire::stage::ChildGuard(
        Command::new(env!("CARGO_BIN_EXE_segmenter"))
            .args(["--prefix", &prefix])
            .stdin(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let start = Instant::now();
    while scans.subscribers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the segmenter never subscribed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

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
    let t = scan.sensor_pose.translation.vector;
    let q = scan.sensor_pose.rotation.coords;
    let hint = [0.0, 0.0, 0.78];
    let header = ScanHeader {
        stamp: Stamp::new(1, 1000),
        robot_theta: 0.0,
        robot_torso: 0.1,
        sensor_pose: Transform {
            translation: [t.x, t.y, t.z],
            rotation_xyzw: [q.x, q.y, q.z, q.w],
        },
        target_hint: hint,
    };
    scans
        .send(header, scan.points.len(), |i| WirePoint(scan.points[i]))
        .unwrap();
    let (h, labelled) = await_segments(&segments);
    assert_eq!(h.stamp.seq, 1);
    assert_eq!(h.status, SegmentStatus::Ok as u32);

    let expected = segment(
        &SegmenterInput {
            points: &scan.points,
            sensor: Point::new(t.x, t.y, t.z),
            hint: Point::from(hint),
        },
        &SegmenterParams::default(),
    )
    .unwrap();
    let target: Vec<Point> = labelled
        .iter()
        .filter(|l| l.label == LABEL_TARGET)
        .map(|l| l.point.0)
        .collect();
    let expected_target: Vec<Point> = expected.target.iter().map(|&i| scan.points[i]).collect();
    assert_eq!(
        target, expected_target,
        "the process labels as the library does"
    );
    assert_eq!(h.primitive_count as usize, expected.obstacles.len());

    // An empty scan: a status. One of another schema version: skipped, no crash — the next
    // answer is to the scan after it.
    scans
        .send(
            ScanHeader {
                stamp: Stamp::new(2, 2000),
                ..header
            },
            0,
            |_| WirePoint::default(),
        )
        .unwrap();
    let (h, _) = await_segments(&segments);
    assert_eq!(
        (h.stamp.seq, h.status),
        (2, SegmentStatus::EmptyScan as u32)
    );
    let mut old = ScanHeader {
        stamp: Stamp::new(3, 3000),
        ..header
    };
    old.stamp.schema_version = 999;
    scans.send(old, 10, |_| WirePoint::default()).unwrap();
    let empty = ScanHeader {
        stamp: Stamp::new(4, 4000),
        ..header
    };
    scans.send(empty, 0, |_| WirePoint::default()).unwrap();
    let (h, _) = await_segments(&segments);
    assert_eq!(
        (h.stamp.seq, h.status),
        (4, SegmentStatus::EmptyScan as u32)
    );

    // SIGTERM: the node sees the termination request and the process exits 0.
    let status = child.terminate().unwrap();
    assert!(status.success(), "segmenter exited with {status}");
}
