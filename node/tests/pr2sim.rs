//! The `pr2sim` binary as its own process: the first scan from the scene's start pose, the next
//! from wherever a move sends it (with its hint at the state the move names), the very points
//! the library scans with the same seed; a grasp ends it.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wire::messages::{CommandHeader, CommandKind, ScanHeader, Stamp, WirePoint, WirePose2};
use wire::services::{COMMAND, SCAN};
use wire::{Inbox, Outbox, Services};
use world::sim::scan_seed;
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn next_scan(scans: &Inbox<WirePoint, ScanHeader>) -> (ScanHeader, Vec<cloud::Point>) {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(s) = scans.next(Duration::from_millis(100)).unwrap() {
            return (*s.user_header(), s.payload().iter().map(|p| p.0).collect());
        }
        assert!(Instant::now() < deadline, "no scan came");
    }
}

#[test]
fn pr2sim_scans_where_the_planner_sends_it() {
    let prefix = format!("vantage-pr2sim-test-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let scans = Inbox::<WirePoint, ScanHeader>::open(&services, &SCAN).unwrap();
    let commands = Outbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let seed = 3;
    let child = Command::new(env!("CARGO_BIN_EXE_pr2sim"))
        .args(["--prefix", &prefix, "--scene", "scene1", "--seed", "3"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = wire::stage::ChildGuard(child);

    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let start = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let (h, points) = next_scan(&scans);
    assert_eq!(h.stamp.seq, 1);
    assert_eq!((h.robot_theta, h.robot_torso), (start.theta, start.torso));
    assert_eq!(points, sim.scan(start, scan_seed(seed, 0)).points);
    let t = scene.target();
    let pointer = scene.centre_on_table(db.get(&t.name).unwrap(), t.x, t.y);
    assert_eq!(h.target_hint, [pointer.x, pointer.y, pointer.z]);

    // A move to θ = 0.4, raising the torso, naming a bowl at (0.1, 0.05) as the best state.
    let bowl = db.index_of("bowl").unwrap();
    let to = RobotPose {
        theta: 0.4,
        torso: 0.2,
    };
    let send = |kind: CommandKind, seq: u64| {
        commands
            .send(
                CommandHeader {
                    stamp: Stamp::new(seq, 0),
                    kind: kind as u32,
                    theta: to.theta,
                    torso: to.torso,
                    class_index: bowl as u32,
                    pose: WirePose2 {
                        x: 0.1,
                        y: 0.05,
                        yaw: 0.0,
                    },
                    ..Default::default()
                },
                0,
                |_| 0u8,
            )
            .unwrap()
    };
    let deadline = Instant::now() + Duration::from_secs(30);
    while commands.subscribers() == 0 {
        assert!(
            Instant::now() < deadline,
            "pr2sim never subscribed to commands"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    send(CommandKind::Move, 1);
    let (h, points) = next_scan(&scans);
    assert_eq!(h.stamp.seq, 2);
    assert_eq!((h.robot_theta, h.robot_torso), (to.theta, to.torso));
    assert_eq!(points, sim.scan(to, scan_seed(seed, 1)).points);
    let there = scene.centre_on_table(&db.objects[bowl], 0.1, 0.05);
    assert_eq!(h.target_hint, [there.x, there.y, there.z]);

    send(CommandKind::Grasp, 2);
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(status) = child.0.try_wait().unwrap() {
            assert!(status.success(), "pr2sim ended with {status}");
            break;
        }
        assert!(Instant::now() < deadline, "pr2sim did not end on the grasp");
        std::thread::sleep(Duration::from_millis(20));
    }
}
