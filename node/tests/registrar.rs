//! The `registrar` binary as its own process: segments in, the registrations out (one per
//! built-in class: each has a revolve axis),
//! equal to what the library computes; a failed segmentation gives an empty message and the
//! run goes on past it; SIGTERM ends it cleanly.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use cloud::Point;
use registrar::{Registrar, RegistrarParams, Target};
use wire::messages::{
    LabelledPoint, Registration, RegistrationsHeader, SegmentStatus, SegmentsHeader, Stamp,
    Transform, WirePoint, LABEL_TARGET,
};
use wire::services::{REGISTRATIONS, SEGMENTS};
use wire::{Inbox, Outbox, Services};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn await_message(
    inbox: &Inbox<Registration, RegistrationsHeader>,
) -> (RegistrationsHeader, Vec<Registration>) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        if let Some(s) = inbox.next(Duration::from_millis(500)).unwrap() {
            return (*s.user_header(), s.payload().to_vec());
        }
    }
    panic!("no registrations within 60 s");
}

#[test]
fn registrar_process_matches_the_library() {
    let prefix = format!("vantage-reg-test-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let segments = Outbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS).unwrap();
    let registrations =
        Inbox::<Registration, RegistrationsHeader>::open(&services, &REGISTRATIONS).unwrap();
    let mut child = wire::stage::ChildGuard(
        Command::new(env!("CARGO_BIN_EXE_registrar"))
            .args(["--prefix", &prefix])
            .stdin(Stdio::null())
            .spawn()
            .unwrap(),
    );

    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let views: Vec<(Vec<Point>, Point)> = [0.0f32, 0.8]
        .iter()
        .enumerate()
        .map(|(k, &theta)| {
            let scan = sim.scan(RobotPose { theta, torso: 0.1 }, k as u64);
            let pts = scan.points_of(sim.target_id());
            (pts, Point::from(scan.sensor_pose.translation.vector))
        })
        .collect();
    let header = |seq: u64, sensor: &Point| SegmentsHeader {
        stamp: Stamp::new(seq, seq * 1000),
        sensor_pose: Transform {
            translation: [sensor.x, sensor.y, sensor.z],
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        },
        table_plane: [0.0, 0.0, 1.0, -scene.table.height],
        ..Default::default()
    };
    let start = Instant::now();
    while segments.subscribers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the registrar never subscribed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    let lib = Registrar::new(&db, RegistrarParams::default());
    let mut previous: Option<Vec<registrar::ClassFit>> = None;
    for (k, (pts, sensor)) in views.iter().enumerate() {
        let seq = k as u64 + 1;
        segments
            .send(header(seq, sensor), pts.len(), |i| LabelledPoint {
                point: WirePoint(pts[i]),
                label: LABEL_TARGET,
            })
            .unwrap();
        let (h, regs) = await_message(&registrations);
        assert_eq!(h.stamp.seq, seq);
        let target = Target {
            points: pts,
            sensor: *sensor,
            table_z: scene.table.height,
        };
        let expected = match &previous {
            None => lib.register(&target),
            Some(p) => lib.follow(&target, p),
        };
        assert_eq!(regs.len(), db.objects.len());
        for (r, e) in regs.iter().zip(&expected) {
            assert_eq!(r.class_index as usize, e.class_index);
            assert_eq!(
                (r.pose.x, r.pose.y, r.pose.yaw),
                (e.pose.x, e.pose.y, e.pose.yaw),
                "view {k}"
            );
            assert_eq!(r.fitness, e.fitness.error);
            assert_eq!(r.symmetry_labels, e.fitness.symmetry_labels);
        }
        previous = Some(expected);
    }

    let mut failed = header(3, &views[0].1);
    failed.status = SegmentStatus::NoTable as u32;
    segments
        .send(failed, 0, |_| LabelledPoint::default())
        .unwrap();
    let (h, regs) = await_message(&registrations);
    assert_eq!((h.stamp.seq, regs.len()), (3, 0));

    // The run goes on past the failed view: seq 4 refines the fits of seq 2.
    let (pts, sensor) = &views[0];
    segments
        .send(header(4, sensor), pts.len(), |i| LabelledPoint {
            point: WirePoint(pts[i]),
            label: LABEL_TARGET,
        })
        .unwrap();
    let (h, regs) = await_message(&registrations);
    assert_eq!(h.stamp.seq, 4);
    let expected = lib.refine(
        &Target {
            points: pts,
            sensor: *sensor,
            table_z: scene.table.height,
        },
        previous.as_ref().unwrap(),
    );
    for (r, e) in regs.iter().zip(&expected) {
        assert_eq!(
            (r.pose.x, r.pose.y, r.pose.yaw),
            (e.pose.x, e.pose.y, e.pose.yaw)
        );
    }

    assert!(child.terminate().unwrap().success());
}
