//! A 300k-point scan sent from one process to another through iceoryx2 arrives intact.
//!
//! The test re-runs its own binary as the publishing child (selected by an environment
//! variable), so both ends are real, separate processes.

use std::process::Command;
use std::time::Duration;

use cloud::Point;
use wire::messages::{as_points, ScanHeader, Stamp, WirePoint};
use wire::services::{monotonic_ns, SCAN};
use wire::Services;

const N: usize = 300_000;
const CHILD_ENV: &str = "VANTAGE_IPC_CHILD_PREFIX";

/// The payload both ends know: a deterministic pattern that no slice shift or truncation keeps.
fn expected(i: usize) -> Point {
    let t = i as f32;
    Point::new(t * 1e-5, (t * 0.001).sin(), (t * 0.0007).cos() + 0.75)
}

fn child(prefix: &str) {
    let services = Services::new(prefix).unwrap();
    let publisher = services.publisher::<WirePoint, ScanHeader>(&SCAN).unwrap();
    let ready = services
        .event("ready")
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();
    let ack = services
        .event("ack")
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let mut sample = publisher.loan_slice_uninit(N).unwrap();
    let header = sample.user_header_mut();
    header.stamp = Stamp::new(7, 123_456_789);
    header.robot_theta = 0.4;
    header.robot_torso = 0.2;
    header.target_hint = [0.1, 0.2, 0.8];
    let mut sample = sample.write_from_fn(|i| WirePoint(expected(i)));
    sample.user_header_mut().stamp.publish_ns = monotonic_ns();
    sample.send().unwrap();
    ready.notify().unwrap();
    // Stay until the parent has read the sample: the segment is this process's.
    ack.timed_wait(|_| {}, Duration::from_secs(20)).unwrap();
}

#[test]
fn scan_of_300k_points_crosses_processes_intact() {
    if let Ok(prefix) = std::env::var(CHILD_ENV) {
        child(&prefix);
        return;
    }
    let prefix = format!("vantage-test-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let subscriber = services.subscriber::<WirePoint, ScanHeader>(&SCAN).unwrap();
    let ready = services
        .event("ready")
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let ack = services
        .event("ack")
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();

    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "scan_of_300k_points_crosses_processes_intact",
            "--nocapture",
        ])
        .env(CHILD_ENV, &prefix)
        .spawn()
        .unwrap();
    let woke = ready.timed_wait(|_| {}, Duration::from_secs(30)).unwrap();
    assert!(woke > 0, "the child never announced its sample");
    let sample = subscriber.receive().unwrap().expect("a sample is waiting");
    let received_ns = monotonic_ns();
    let header = *sample.user_header();
    assert_eq!(header.stamp.seq, 7);
    assert_eq!(header.stamp.stamp_ns, 123_456_789);
    assert_eq!(header.stamp.schema_version, wire::SCHEMA_VERSION);
    assert_eq!((header.robot_theta, header.robot_torso), (0.4, 0.2));
    assert!(header.stamp.publish_ns > 0 && header.stamp.publish_ns <= received_ns);
    let points = as_points(sample.payload());
    assert_eq!(points.len(), N);
    for (i, p) in points.iter().enumerate() {
        assert_eq!(*p, expected(i), "point {i}");
    }
    drop(sample);
    ack.notify().unwrap();
    let status = child.wait().unwrap();
    assert!(status.success(), "child exited with {status}");
}

/// A wait of less than a microsecond returns: iceoryx2 hands the socket whole microseconds,
/// and a zero `timeval` would mean "for ever" (a free-running pr2sim hung there in a soak).
#[test]
fn a_wait_shorter_than_a_microsecond_returns() {
    let (done, finished) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let prefix = format!("vantage-ipc-short-wait-{}", std::process::id());
        let services = Services::new(&prefix).unwrap();
        let inbox = wire::Inbox::<WirePoint, ScanHeader>::open(&services, &SCAN).unwrap();
        for ns in [1, 500, 999] {
            assert!(inbox.next(Duration::from_nanos(ns)).unwrap().is_none());
            inbox.wait(Duration::from_nanos(ns)).unwrap();
        }
        done.send(()).unwrap();
    });
    finished
        .recv_timeout(Duration::from_secs(30))
        .expect("a 1 ns wait did not return within 30 s");
}
