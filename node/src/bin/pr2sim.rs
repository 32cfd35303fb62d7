//! The `pr2sim` process: the simulated PR2. It publishes a scan on `vantage/scan` from the
//! scene's start pose, then one more after each move commanded on `vantage/command`, and ends
//! on a grasp or a give-up.
//!
//! Scan n (from 1) is drawn with `world::sim::scan_seed(seed, n − 1)`, and its hint is the
//! user's pointer at the target for the first and, after that, the centre of the state the
//! planner's move names: the same scans and hints as `vantage eval`'s loop in one process.
//!
//! With `--rate HZ` it runs free instead (`vantage soak`): a scan every 1/HZ s whatever the
//! planner says, moving when a move comes, never ending by itself.

use std::borrow::Cow;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Result;
use clap::Parser;
use cloud::Point;
use node::channels::command::decision;
use node::channels::{self, ScanChannel};
use node::{Context, NodeArgs};
use pipeline::{Decision, Scan};
use planner::Command;
use wire::messages::{CommandHeader, ScanHeader, Stamp, WirePoint};
use wire::{Inbox, Outbox, Services};
use world::{Database, RobotPose, Scene, SimWorld};

#[derive(Parser)]
#[command(about = "The simulated PR2: scans on request of the planner's moves")]
struct Args {
    #[command(flatten)]
    node: NodeArgs,
    /// Built-in scene name (scene1 … scene4) or a scene TOML file.
    #[arg(long, default_value = "scene1")]
    scene: String,
    /// Seeds the scan noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Wait at most this long (s) for a reader of the first scan.
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
    /// Scan again (the same seq, the same scan) when no command came this long (s) after a
    /// scan: a stage that crashed and restarted lost it. 0: never.
    #[arg(long, default_value_t = 10.0)]
    resend_after: f64,
    /// Free-running: scan at this rate (Hz) until stopped, following moves as they come and
    /// ignoring grasps and give-ups. 0: the closed loop (a scan per move).
    #[arg(long, default_value_t = 0.0)]
    rate: f64,
    /// Wait this long (ms) after following a move before scanning: the base and torso moving
    /// and the camera settling, which takes a real PR2 seconds (the moves' costs). 0: scan at
    /// once, cycle after cycle (what `vantage run` and the graph's bench rows do).
    #[arg(long, default_value_t = 0)]
    settle_ms: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    wire::stage::exit_code("pr2sim", run(&args))
}

fn run(args: &Args) -> Result<()> {
    let ctx = Context::new(args.node.clone())?;
    let (db, _) = ctx.derived("pr2sim", pipeline::Parts::NONE)?;
    let scene = Scene::resolve(&args.scene, &db)?;
    let sim = SimWorld::new(&scene, &db, ctx.params.pr2.clone())?;
    let mut hint = scene.target_hint(&db);
    let services = Services::new(&ctx.args.prefix)?;
    let node::robot::RobotPorts { scans, commands } =
        node::robot::RobotPorts::open(&services, args.wait)?;
    let mut robot = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    if args.rate > 0.0 {
        return free_run(
            args, &services, &scans, &commands, &sim, &db, &scene, robot, hint,
        );
    }
    let mut seq = 1u64;
    publish(&scans, &sim, robot, hint, seq, args.seed)?;
    let mut sent = Instant::now();
    while services.node.wait(Duration::ZERO).is_ok() {
        let Some(c) = commands.next(Duration::from_millis(200))? else {
            if args.resend_after > 0.0 && sent.elapsed().as_secs_f64() > args.resend_after {
                eprintln!(
                    "pr2sim: no command for scan {seq} within {} s; scanning again",
                    args.resend_after
                );
                publish(&scans, &sim, robot, hint, seq, args.seed)?;
                sent = Instant::now();
            }
            continue;
        };
        let h = *c.user_header();
        let decided = decision(&h, c.payload());
        drop(c);
        let Some(d) = decided.filter(|_| h.stamp.seq == seq) else {
            eprintln!(
                "pr2sim: ignored a command for seq {} (schema {}); waiting for seq {seq}",
                h.stamp.seq, h.stamp.schema_version
            );
            continue;
        };
        match &d.command {
            Command::Move { .. } => {
                follow(&d, &db, &scene, &mut robot, &mut hint);
                if args.settle_ms > 0 {
                    std::thread::sleep(Duration::from_millis(args.settle_ms));
                }
                seq += 1;
                publish(&scans, &sim, robot, hint, seq, args.seed)?;
                sent = Instant::now();
            }
            Command::Grasp {
                class_index,
                pose,
                from,
                confidence,
                ..
            } => {
                let name = db
                    .objects
                    .get(*class_index)
                    .map_or("?", |o| o.name.as_str());
                println!(
                    "pr2sim: grasp {name} at ({:.3}, {:.3}, {:+.2}) from θ {:+.2}, torso {:.3}, confidence {:.2}",
                    pose.x, pose.y, pose.yaw, from.theta, from.torso, confidence
                );
                return Ok(());
            }
            Command::GiveUp { why } => {
                println!("pr2sim: the planner gave up: {why}");
                return Ok(());
            }
        }
    }
    Ok(())
}

/// A move: the robot goes where it says (the torso within its travel), and the next scan's
/// hint is the centre of the state it names, as the closed loop in one process aims it.
fn follow(d: &Decision, db: &Database, scene: &Scene, robot: &mut RobotPose, hint: &mut Point) {
    let Command::Move { to, .. } = d.command else {
        return;
    };
    *robot = to.within_travel();
    if let Some(h) = d
        .believed
        .and_then(|(class, pose)| scene.hint_at(db, class, &pose))
    {
        *hint = h;
    }
}

/// `--rate`: a scan every period, the moves taken as they come (any seq: under load the
/// planner answers an older scan), until a signal ends the process.
#[allow(clippy::too_many_arguments)]
fn free_run(
    args: &Args,
    services: &Services,
    scans: &Outbox<WirePoint, ScanHeader>,
    commands: &Inbox<u8, CommandHeader>,
    sim: &SimWorld,
    db: &Database,
    scene: &Scene,
    mut robot: RobotPose,
    mut hint: Point,
) -> Result<()> {
    anyhow::ensure!(
        args.rate.is_finite() && args.rate <= 1000.0,
        "--rate must be a number of scans per second up to 1000, got {}",
        args.rate
    );
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let mut seq = 0u64;
    let mut next = Instant::now();
    let (mut moves, mut others) = (0u64, 0u64);
    while services.node.wait(Duration::ZERO).is_ok() {
        seq += 1;
        publish(scans, sim, robot, hint, seq, args.seed)?;
        next += period;
        // Behind schedule (a scan takes longer than the period): start again from now rather
        // than burst to catch up.
        let now = Instant::now();
        if next < now {
            next = now;
        }
        while let Some(c) = commands.next(next.saturating_duration_since(Instant::now()))? {
            let decided = decision(c.user_header(), c.payload());
            drop(c);
            match decided {
                Some(d) if matches!(d.command, Command::Move { .. }) => {
                    moves += 1;
                    follow(&d, db, scene, &mut robot, &mut hint);
                }
                Some(_) => others += 1,
                None => {}
            }
        }
    }
    println!(
        "pr2sim: {seq} scans at {} Hz; {moves} moves taken, {others} other commands",
        args.rate
    );
    Ok(())
}

fn publish(
    scans: &Outbox<WirePoint, ScanHeader>,
    sim: &SimWorld,
    robot: RobotPose,
    hint: Point,
    seq: u64,
    seed: u64,
) -> Result<()> {
    let scan = sim.scan(robot, world::sim::scan_seed(seed, seq as usize - 1));
    let plain = Scan {
        points: Cow::Borrowed(&scan.points),
        sensor_pose: scan.sensor_pose,
        robot,
        hint,
    };
    let stamp = Stamp::new(seq, wire::services::monotonic_ns());
    channels::send::<ScanChannel>(scans, &plain, stamp)?;
    Ok(())
}
