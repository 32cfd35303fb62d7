//! A tap holding until the command (the live view's bridge) leaves an observation's samples in
//! shared memory until its command comes, then hands them over whole and in pipeline order; a
//! cycle with no command is handed over once the hold has run out.

use std::ops::ControlFlow;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use wire::log::LogMessage;
use wire::messages::{CommandHeader, ScanHeader, Stamp, WirePoint};
use wire::services::{COMMAND, SCAN};
use wire::{Outbox, Services, Tap};

/// The channels' names of what one wake of the tap handed over, and when (since `t0`).
type Wake = (Vec<&'static str>, Duration);

fn watch_in_thread(prefix: String, hold: Duration) -> (mpsc::Receiver<Wake>, mpsc::Sender<()>) {
    let (woke, wakes) = mpsc::channel();
    let (stop, stopped) = mpsc::channel::<()>();
    let (ready, is_ready) = mpsc::channel();
    std::thread::spawn(move || {
        let services = Services::new(&prefix).unwrap();
        let tap = Tap::open(&services).unwrap().holding_until_command(hold);
        ready.send(()).unwrap();
        let t0 = Instant::now();
        tap.watch(Duration::from_millis(20), |got: Vec<LogMessage>| {
            if !got.is_empty() {
                let names = got.iter().map(|m| m.channel().name()).collect();
                let _ = woke.send((names, t0.elapsed()));
            }
            match stopped.try_recv() {
                Err(mpsc::TryRecvError::Empty) => ControlFlow::Continue(()),
                _ => ControlFlow::Break(()),
            }
        })
        .unwrap();
    });
    is_ready.recv_timeout(Duration::from_secs(10)).unwrap();
    (wakes, stop)
}

#[test]
fn a_held_tap_hands_an_observation_over_with_its_command_or_when_the_hold_runs_out() {
    let prefix = format!("vantage-tap-hold-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let scans = Outbox::<WirePoint, ScanHeader>::open(&services, &SCAN).unwrap();
    let commands = Outbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let (wakes, stop) = watch_in_thread(prefix.clone(), Duration::from_secs(30));
    let scan = |seq: u64| {
        let header = ScanHeader {
            stamp: Stamp::new(seq, seq * 1000),
            ..Default::default()
        };
        scans.send(header, 1000, |_| WirePoint::default()).unwrap();
    };
    scan(1);
    // Left in shared memory: nothing handed over while the cycle runs.
    assert!(wakes.recv_timeout(Duration::from_millis(300)).is_err());
    let command = CommandHeader {
        stamp: Stamp::new(1, 2000),
        ..Default::default()
    };
    commands.send(command, 0, |_| 0).unwrap();
    let (names, _) = wakes.recv_timeout(Duration::from_secs(10)).unwrap();
    assert_eq!(names, ["scan", "command"]);
    stop.send(()).unwrap();

    // With no command, the hold runs out.
    let hold = Duration::from_millis(400);
    let (wakes, stop) = watch_in_thread(prefix, hold);
    let sent = Instant::now();
    scan(2);
    let (names, _) = wakes.recv_timeout(Duration::from_secs(10)).unwrap();
    assert_eq!(names, ["scan"]);
    assert!(sent.elapsed() >= hold, "{:?}", sent.elapsed());
    stop.send(()).unwrap();
}
