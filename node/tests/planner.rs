//! The `planner` binary as its own process: a belief and its segments in, the command the
//! library gives on the same inputs out — a move while the hypotheses disagree, the grasp once
//! one holds the mass.

use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use belief::{class_models, Belief, BeliefParams};
use planner::{Command, Planner, PlannerParams, Situation};
use wire::messages::{
    BeliefHeader, CommandHeader, CommandKind, HypothesisRecord, LabelledPoint, Primitive,
    SegmentsHeader, Stamp, WirePoint, WirePose2, LABEL_TARGET, MAX_PRIMITIVES,
};
use wire::services::{BELIEF, COMMAND, SEGMENTS};
use wire::{Inbox, Outbox, Services};
use world::{builtin_scene, Database, Pr2Params, Rig, RobotPose};

#[test]
fn planner_process_matches_the_library() {
    let prefix = format!("vantage-planner-test-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let segments = Outbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS).unwrap();
    let beliefs = Outbox::<HypothesisRecord, BeliefHeader>::open(&services, &BELIEF).unwrap();
    let commands = Inbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let child = Process::new(env!("CARGO_BIN_EXE_planner"))
        .args(["--prefix", &prefix])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = wire::stage::ChildGuard(child);
    let start = Instant::now();
    while segments.subscribers() == 0 || beliefs.subscribers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the planner never subscribed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    let db = Database::builtin();
    let models = class_models(&db);
    let scene = builtin_scene("scene1").unwrap();
    let pr2 = Pr2Params::default();
    let planner = Planner::new(
        &models,
        pr2.camera.clone(),
        PlannerParams::default(),
        BeliefParams::default(),
    );
    let rig = Rig::of(&scene, &pr2);
    let table_z = scene.table.height;
    // The scene's box as the segmenter would report it.
    let obstacle = &scene.obstacles[0];
    let [sx, sy, sz] = obstacle.size.unwrap();
    let primitives = vec![cloud::Primitive::Box {
        center: [obstacle.x, obstacle.y],
        half_extents: [sx / 2.0, sy / 2.0],
        yaw: obstacle.yaw,
        z_min: table_z,
        z_max: table_z + sz,
    }];
    let pan = db.index_of("frying_pan").unwrap();
    let bowl = db.index_of("bowl").unwrap();
    let truth = scene.target().pose();
    let axis = models[pan].axis.unwrap();
    let mut poses: Vec<(usize, cloud::Pose2)> = truth
        .turns_about(axis, 8)
        .into_iter()
        .map(|p| (pan, p))
        .collect();
    poses.push((bowl, truth));
    let n = poses.len();
    let mut history = vec![RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    }];
    // Step 1: all equal, so the planner moves. Step 2: nine tenths of the mass are gone and
    // the true rotation holds what is left.
    for (seq, p) in [
        (1u64, vec![1.0 / n as f64; n]),
        (2, {
            let mut p = vec![1e-4; n];
            p[0] = 0.1;
            p
        }),
    ] {
        let robot = *history.last().unwrap();
        let mut header = SegmentsHeader {
            stamp: Stamp::new(seq, seq * 1000),
            table_plane: [0.0, 0.0, 1.0, -table_z],
            robot_theta: robot.theta,
            robot_torso: robot.torso,
            primitive_count: primitives.len() as u32,
            ..Default::default()
        };
        let mut wire_primitives = [Primitive::default(); MAX_PRIMITIVES];
        for (w, p) in wire_primitives.iter_mut().zip(&primitives) {
            *w = Primitive::from(*p);
        }
        header.primitives = wire_primitives;
        let target = cloud::Point::new(truth.x, truth.y, table_z + 0.02);
        segments
            .send(header, 1, |_| LabelledPoint {
                point: WirePoint(target),
                label: LABEL_TARGET,
            })
            .unwrap();
        let mut belief = Belief::uniform(&poses);
        belief.steps = seq as usize;
        for (h, &p) in belief.hypotheses.iter_mut().zip(&p) {
            h.p = p;
            // As if the handle had been seen: the grasp needs no verification view.
            h.asymmetric_seen = true;
        }
        let hs = &belief.hypotheses;
        beliefs
            .send(
                BeliefHeader {
                    stamp: Stamp::new(seq, seq * 1000),
                    mass: belief.mass() as f32,
                    utility: belief.utility() as f32,
                    step: seq as u32,
                    initial_count: n as u32,
                },
                hs.len(),
                |i| HypothesisRecord {
                    class_index: hs[i].class_index as u32,
                    pose: WirePose2::from(hs[i].pose),
                    probability: hs[i].p,
                    last_weight: 1.0,
                    prior_flags: 0,
                    asymmetric_seen: 1,
                    moved: 0,
                    anchor: WirePose2::from(hs[i].anchor),
                    fitted: hs[i].fitted,
                    misfitted: hs[i].misfitted,
                },
            )
            .unwrap();
        let expected = planner.next(&Situation {
            belief: &belief,
            primitives: &primitives,
            table_z,
            history: &history,
            rig: &rig,
            target_size: None,
            target_views: history.len(),
        });
        let deadline = Instant::now() + Duration::from_secs(60);
        let got = loop {
            if let Some(c) = commands.next(Duration::from_millis(100)).unwrap() {
                break *c.user_header();
            }
            assert!(Instant::now() < deadline, "no command for seq {seq}");
        };
        assert_eq!(got.stamp.seq, seq);
        match expected {
            Command::Move {
                to, expected_gain, ..
            } => {
                assert_eq!(seq, 1, "the planner moves while the hypotheses disagree");
                assert_eq!(got.kind, CommandKind::Move as u32);
                assert_eq!((got.theta, got.torso), (to.theta, to.torso));
                assert!((got.expected_gain as f64 - expected_gain).abs() < 1e-6);
                history.push(to);
            }
            Command::Grasp {
                class_index, pose, ..
            } => {
                assert_eq!(seq, 2, "the grasp once one state holds the mass");
                assert_eq!(got.kind, CommandKind::Grasp as u32);
                assert_eq!(got.class_index as usize, class_index);
                assert_eq!(cloud::Pose2::from(got.pose), pose);
            }
            Command::GiveUp { why } => panic!("the library gave up: {why}"),
        }
    }
    assert!(child.terminate().unwrap().success());
}
