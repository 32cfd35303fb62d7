//! The `planner` process: `vantage/belief` and `vantage/segments` in, `vantage/command` out.
//!
//! The belief of seq n is paired with the segments of seq n (published before it). The robot
//! poses of the run up to a seq are those up to the seq before and its own (kept per seq, so a
//! repeated seq sees the same history); the grid of actions is laid about its first pose.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Result;
use belief::{class_models, Belief, BeliefParams, Hypothesis};
use clap::Parser;
use cloud::Primitive;
use planner::{Command, Planner, PlannerParams, Situation};
use serde::{Deserialize, Serialize};
use wire::messages::{
    BeliefHeader, CommandHeader, CommandKind, HypothesisRecord, LabelledPoint, SegmentsHeader,
    Stamp, Transform, WirePose2, LABEL_TARGET,
};
use wire::services::{BELIEF, COMMAND, SEGMENTS};
use wire::stage::StateStore;
use wire::{Inbox, Outbox, Services};
use world::{Database, Pr2Params, Rig, RobotPose};

#[derive(Parser)]
#[command(about = "Chooses where the robot looks next, or the grasp")]
struct Args {
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    db: String,
    /// A TOML file of NodeParams; defaults for whatever it leaves out.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Keep the robot's poses of the run here, for a restart after a crash.
    #[arg(long)]
    state: Option<PathBuf>,
}

/// What the planner process needs to know beyond its own parameters: the belief's (its stop
/// rule and priors, which must be the belief process's own) and the robot's geometry.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct NodeParams {
    planner: PlannerParams,
    belief: BeliefParams,
    pr2: Pr2Params,
    /// Where the robot stands and aims its camera (base radius, head height, table height).
    /// Without it: the PR2's head height, a 1 m base circle, and the table height measured
    /// at the table centre from each scan's plane.
    rig: Option<Rig>,
}

fn main() -> ExitCode {
    wire::stage::exit_code("planner", run(Args::parse()))
}

/// What the planner keeps of one segments message.
struct Seen {
    robot: RobotPose,
    primitives: Vec<Primitive>,
    /// The table top under the target, and at the table centre (where the camera aims).
    table_z: f32,
    table_height: f32,
}

fn seen(h: &SegmentsHeader, payload: &[LabelledPoint]) -> Seen {
    let target: Vec<cloud::Point> = payload
        .iter()
        .filter(|l| l.label == LABEL_TARGET)
        .map(|l| l.point.0)
        .collect();
    let table_z = h.table_z_under(&target);
    Seen {
        robot: RobotPose {
            theta: h.robot_theta,
            torso: h.robot_torso,
        },
        primitives: h.cloud_primitives(),
        table_z,
        table_height: h.table_z_at(0.0, 0.0).unwrap_or(table_z),
    }
}

/// Keeps a segments message, and the poses of the run up to it: those up to the seq before,
/// and its own (a seq with none before it starts a new run).
fn take(
    held: &mut BTreeMap<u64, Seen>,
    history: &mut StateStore<Vec<RobotPose>>,
    h: &SegmentsHeader,
    payload: &[LabelledPoint],
) -> Result<()> {
    let seq = h.stamp.seq;
    let s = seen(h, payload);
    let mut poses = history
        .latest_before(seq)
        .map(|(_, p)| p)
        .unwrap_or_default();
    poses.push(s.robot);
    history.keep(seq, poses)?;
    held.insert(seq, s);
    Ok(())
}

fn run(args: Args) -> Result<()> {
    let params: NodeParams = wire::stage::load_params(args.params.as_deref(), "planner")?;
    let db = Database::load(&args.db)
        .map_err(|e| anyhow::anyhow!("loading the database {}: {e}", args.db))?;
    let models = class_models(&db);
    let planner = Planner::new(
        &models,
        params.pr2.camera.clone(),
        params.planner.clone(),
        params.belief.clone(),
    );
    let services = Services::new(&args.prefix)?;
    let beliefs = Inbox::<HypothesisRecord, BeliefHeader>::open(&services, &BELIEF)?;
    let segments = Inbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS)?;
    let out = Outbox::<u8, CommandHeader>::open(&services, &COMMAND)?;
    let mut held: BTreeMap<u64, Seen> = BTreeMap::new();
    // (seq, pose) of this run's observations, in order.
    // The robot's poses of the run up to each seq.
    let mut history = StateStore::<Vec<RobotPose>>::open(args.state.as_deref())?;
    while services.node.wait(Duration::ZERO).is_ok() {
        while let Some(s) = segments.next(Duration::ZERO)? {
            take(&mut held, &mut history, s.user_header(), s.payload())?;
        }
        let Some(b) = beliefs.next(Duration::from_millis(200))? else {
            continue;
        };
        let header = *b.user_header();
        let seq = header.stamp.seq;
        let hypotheses: Vec<Hypothesis> = b
            .payload()
            .iter()
            .filter(|r| (r.class_index as usize) < models.len())
            .map(|r| Hypothesis {
                class_index: r.class_index as usize,
                pose: r.pose.into(),
                anchor: r.pose.into(),
                p: r.probability,
                last_weight: r.last_weight,
                last_error: 0.0,
                prior_flags: r.prior_flags,
                asymmetric_seen: r.asymmetric_seen != 0,
            })
            .collect();
        drop(b);
        wire::stage::wait_for_seq(&mut held, seq, Duration::from_secs(2), |held, wait| {
            if let Some(s) = segments.next(wait)? {
                take(held, &mut history, s.user_header(), s.payload())?;
            }
            Ok(())
        })?;
        let Some(now) = held.get(&seq) else {
            eprintln!("planner: no segments for seq {seq}; skipped");
            continue;
        };
        let poses: Vec<RobotPose> = history.after(seq).unwrap_or_default();
        let belief = Belief {
            initial_count: header.initial_count as usize,
            steps: header.step as usize,
            hypotheses,
            probes: Vec::new(),
        };
        let rig = params.rig.unwrap_or(Rig {
            radius: world::scene::RobotStart::default().radius,
            head_height: params.pr2.head_height,
            table_height: now.table_height,
        });
        let command = planner.next(&Situation {
            belief: &belief,
            primitives: &now.primitives,
            table_z: now.table_z,
            history: &poses,
            rig: &rig,
        });
        let (mut h, why) = to_message(seq, header.stamp.stamp_ns, &command);
        if let (Command::Move { .. }, Some((best, _))) =
            (&command, belief.best(&models, &params.belief))
        {
            // Where the target is now believed to be: `pr2sim` aims the next scan's hint there.
            h.class_index = best.class_index as u32;
            h.pose = WirePose2::from(best.pose);
        }
        if matches!(command, Command::GiveUp { .. }) && !belief.fits(&models, &params.belief) {
            // Nothing in the database fits: the outcome is "unknown", not a failed search.
            h.kind = CommandKind::Unknown as u32;
        }
        out.send(h, why.len(), |i| why.as_bytes()[i])?;
        held.retain(|&k, _| k > seq);
    }
    Ok(())
}

fn to_message(seq: u64, stamp_ns: u64, c: &Command) -> (CommandHeader, String) {
    let mut h = CommandHeader {
        stamp: Stamp::new(seq, stamp_ns),
        ..Default::default()
    };
    let why = match c {
        Command::Move {
            to,
            expected_gain,
            cost,
        } => {
            h.kind = CommandKind::Move as u32;
            (h.theta, h.torso) = (to.theta, to.torso);
            h.expected_gain = *expected_gain as f32;
            h.cost = *cost;
            String::new()
        }
        Command::Grasp {
            class_index,
            pose,
            grasp,
            confidence,
            from,
            cost,
        } => {
            h.kind = CommandKind::Grasp as u32;
            (h.theta, h.torso) = (from.theta, from.torso);
            h.cost = *cost;
            h.class_index = *class_index as u32;
            h.pose = WirePose2::from(*pose);
            h.grasp_pose = Transform::from(*grasp);
            h.confidence = *confidence as f32;
            String::new()
        }
        Command::GiveUp { why } => {
            h.kind = CommandKind::GiveUp as u32;
            why.clone()
        }
    };
    (h, why)
}
