//! The process graph by hand (the launcher's graph is issue #7): pr2sim, segmenter, registrar,
//! belief and planner as their own processes on one iceoryx2 prefix, a built-in scene to a
//! grasp — the same moves and the same decision as the closed loop in one process.
//!
//! The stage binaries are looked up beside this test's own (target/<profile>/), where
//! `cargo test --workspace` builds them.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use launcher::episode::{run_episode, StageParams, Stages};
use launcher::summary::ActionRecord;
use planner::Policy;
use wire::messages::{
    BeliefHeader, CommandHeader, CommandKind, HypothesisRecord, LabelledPoint, Registration,
    RegistrationsHeader, ScanHeader, SegmentsHeader, WirePoint,
};
use wire::services::{BELIEF, COMMAND, REGISTRATIONS, SCAN, SEGMENTS};
use wire::stage::ChildGuard;
use wire::{Inbox, Services};
use world::{builtin_scene, Database, Pr2Params, Rig};

fn binary(name: &str) -> PathBuf {
    let dir = std::env::current_exe()
        .unwrap()
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .to_path_buf();
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo test --workspace` (or `cargo build --workspace`)",
        path.display()
    );
    path
}

fn spawn(name: &str, args: &[&str]) -> ChildGuard {
    ChildGuard(
        Command::new(binary(name))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    )
}

#[test]
fn the_graph_grasps_scene1_as_the_closed_loop_does() {
    graph_agrees_with_the_closed_loop("scene1");
}

#[test]
fn the_graph_grasps_scene4_as_the_closed_loop_does() {
    // Five observations, the torso raised on the way.
    graph_agrees_with_the_closed_loop("scene4");
}

fn graph_agrees_with_the_closed_loop(name: &str) {
    let prefix = format!("vantage-graph-test-{name}-{}", std::process::id());
    let scene = builtin_scene(name).unwrap();
    let pr2 = Pr2Params::default();
    let rig = Rig::of(&scene, &pr2);
    let dir = tempfile::tempdir().unwrap();
    let planner_params = dir.path().join("planner.toml");
    std::fs::write(
        &planner_params,
        format!(
            "[rig]\nradius = {}\nhead_height = {}\ntable_height = {}\n",
            rig.radius, rig.head_height, rig.table_height
        ),
    )
    .unwrap();
    let services = Services::new(&prefix).unwrap();
    let commands = Inbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let p = ["--prefix", prefix.as_str()];
    let mut stages = vec![
        spawn("segmenter", &p),
        spawn("registrar", &p),
        spawn("belief", &p),
        spawn(
            "planner",
            &[&p[..], &["--params", planner_params.to_str().unwrap()]].concat(),
        ),
    ];
    // Every stage listening before the first scan: no message is kept for a late reader.
    let deadline = Instant::now() + Duration::from_secs(120);
    let listening = || {
        services
            .subscriber_count::<WirePoint, ScanHeader>(&SCAN)
            .unwrap()
            >= 1
            && services
                .subscriber_count::<LabelledPoint, SegmentsHeader>(&SEGMENTS)
                .unwrap()
                >= 3
            && services
                .subscriber_count::<Registration, RegistrationsHeader>(&REGISTRATIONS)
                .unwrap()
                >= 1
            && services
                .subscriber_count::<HypothesisRecord, BeliefHeader>(&BELIEF)
                .unwrap()
                >= 1
    };
    while !listening() {
        assert!(Instant::now() < deadline, "the stages never all subscribed");
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut robot = spawn(
        "pr2sim",
        &[&p[..], &["--scene", name, "--seed", "0"]].concat(),
    );

    let mut moves = Vec::new();
    let decision = loop {
        let c = commands.next(Duration::from_secs(120)).unwrap();
        let h = *c.expect("a command within 2 minutes").user_header();
        match h.kind {
            k if k == CommandKind::Move as u32 => moves.push((h.theta, h.torso)),
            k if k == CommandKind::Grasp as u32 => break h,
            _ => panic!("the graph gave up after {} moves", moves.len()),
        }
    };

    let db = Database::builtin();
    let in_process = Stages::new(&db, StageParams::default());
    let planner = in_process.planner(Policy::Greedy);
    let s = run_episode(&in_process, &planner, &scene, 0).unwrap();
    let expected_moves: Vec<(f32, f32)> = s
        .steps
        .iter()
        .filter_map(|st| match st.action {
            ActionRecord::Move { theta, torso, .. } => Some((theta, torso)),
            _ => None,
        })
        .collect();
    assert_eq!(moves, expected_moves, "the same moves");
    let d = s.decision.expect("the closed loop grasps");
    assert_eq!(db.objects[decision.class_index as usize].name, d.class);
    assert_eq!(
        (decision.pose.x, decision.pose.y, decision.pose.yaw),
        (d.x, d.y, d.yaw),
        "the same pose"
    );
    assert_eq!(s.correct, Some(true));

    // pr2sim ends on the grasp; the stages end on SIGTERM.
    let deadline = Instant::now() + Duration::from_secs(30);
    while robot.0.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "pr2sim did not end on the grasp");
        std::thread::sleep(Duration::from_millis(20));
    }
    for stage in &mut stages {
        assert!(stage.terminate().unwrap().success());
    }
}
