//! A tap copying the clouds only while they are wanted (a live view with no client subscribed
//! to them): a scan or segments sample taken while its channel is not wanted comes with its
//! header and no points, and with its points again once it is; the small channels always whole.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wire::log::LogMessage;
use wire::messages::{CommandHeader, LabelledPoint, ScanHeader, SegmentsHeader, Stamp, WirePoint};
use wire::services::{COMMAND, SCAN, SEGMENTS};
use wire::{ChannelId, Outbox, Services, Tap};

/// Whatever the tap holds now, as (channel, seq, points, a scan's robot angle from its header).
fn take(tap: &Tap) -> Vec<(&'static str, u64, usize, f32)> {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got = Vec::new();
    while got.len() < 3 && Instant::now() < deadline {
        tap.drain(|m: LogMessage| {
            let points = match &m {
                LogMessage::Scan(s) => s.payload.len(),
                LogMessage::Segments(s) => s.payload.len(),
                LogMessage::Command(c) => c.payload.len(),
                _ => usize::MAX,
            };
            let theta = match &m {
                LogMessage::Scan(s) => s.header.robot_theta,
                _ => 0.0,
            };
            got.push((m.channel().name(), m.stamp().seq, points, theta));
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    got
}

#[test]
fn a_tap_copies_a_clouds_points_only_while_its_channel_is_wanted() {
    let prefix = format!("vantage-tap-clouds-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let scans = Outbox::<WirePoint, ScanHeader>::open(&services, &SCAN).unwrap();
    let segments = Outbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS).unwrap();
    let commands = Outbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let scan_wanted = Arc::new(AtomicBool::new(false));
    let wanted = scan_wanted.clone();
    // The segments never wanted, the scan as the flag says.
    let tap = Tap::open(&services)
        .unwrap()
        .copying_clouds_while(move |c| c == ChannelId::Scan && wanted.load(Ordering::SeqCst));
    let observation = |seq: u64| {
        let header = ScanHeader {
            stamp: Stamp::new(seq, seq),
            robot_theta: 0.5,
            ..Default::default()
        };
        scans.send(header, 1000, |_| WirePoint::default()).unwrap();
        let header = SegmentsHeader {
            stamp: Stamp::new(seq, seq),
            ..Default::default()
        };
        segments
            .send(header, 1000, |_| LabelledPoint::default())
            .unwrap();
        let header = CommandHeader {
            stamp: Stamp::new(seq, seq),
            ..Default::default()
        };
        commands.send(header, 3, |_| 7).unwrap();
    };
    observation(1);
    assert_eq!(
        take(&tap),
        [
            ("scan", 1, 0, 0.5),
            ("segments", 1, 0, 0.0),
            ("command", 1, 3, 0.0)
        ]
    );
    scan_wanted.store(true, Ordering::SeqCst);
    observation(2);
    assert_eq!(
        take(&tap),
        [
            ("scan", 2, 1000, 0.5),
            ("segments", 2, 0, 0.0),
            ("command", 2, 3, 0.0)
        ]
    );
}
