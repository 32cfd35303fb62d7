//! The `source` process: recorded real clouds in place of the simulated robot (`vantage run
//! --source`). It publishes each view on `vantage/scan` — the points brought into the
//! pipeline's frame, the sensor's pose, the hint — waits for the planner's command for it,
//! logs it and goes on to the next view: open loop, nothing moves. It ends after the last view,
//! or when the planner grasps or gives up.
//!
//! The frame: `--to-frame` (sensor → pipeline frame, the same for every view: a fixed camera,
//! or the table frame `vantage run` found in the first view), else each view's pose from the
//! bag's /tf (the pipeline then runs in its world frame). The robot pose in each scan is the
//! sensor's place on the rig's circle ([rig] in the parameters), so that the planner's costs
//! start from where the camera was.

use std::borrow::Cow;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use clap::Parser;
use nalgebra::Point3;
use node::channels::command::decision;
use node::channels::{self, ScanChannel};
use node::recorded::Recorded;
use node::{Context, NodeArgs};
use pipeline::Scan;
use planner::Command;
use wire::messages::{CommandHeader, Stamp};
use wire::{Inbox, Services};
use world::RobotPose;

#[derive(Parser)]
#[command(about = "Recorded clouds as the graph's scans, one view per command (open loop)")]
struct Args {
    #[command(flatten)]
    node: NodeArgs,
    /// A PCD or PLY file, a folder of them, a ROS 2 MCAP bag or a rosbag2 folder.
    #[arg(long)]
    from: std::path::PathBuf,
    /// The bag's PointCloud2 topic (needed when it has several).
    #[arg(long)]
    topic: Option<String>,
    /// The bag's /tf frame the pipeline runs in (default: the top of the cloud's tree).
    #[arg(long)]
    world_frame: Option<String>,
    /// Sensor → pipeline frame for every view, `x,y,z,qx,qy,qz,qw`; without it each view's
    /// pose comes from the bag's /tf.
    #[arg(long)]
    to_frame: Option<String>,
    /// The target hint, in the pipeline's frame, `x,y,z`.
    #[arg(long, allow_hyphen_values = true)]
    hint: String,
    /// Wait at most this long (s) for a reader of the first scan.
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
    /// Go on to the next view when no command came this long (s) after a scan.
    #[arg(long, default_value_t = 60.0)]
    answer_within: f64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    wire::stage::exit_code("source", run(&args))
}

fn run(args: &Args) -> Result<()> {
    let ctx = Context::new(args.node.clone())?;
    let hint = node::flags::point(&args.hint, "--hint")?;
    let fixed = (args.to_frame.as_deref())
        .map(|t| node::flags::pose(t, "--to-frame"))
        .transpose()?;
    let recorded = Recorded::open(
        &args.from,
        args.topic.as_deref(),
        args.world_frame.as_deref(),
    )?;
    let rig = ctx.params.rig;
    let services = Services::new(&ctx.args.prefix)?;
    let node::robot::RobotPorts { scans, commands } =
        node::robot::RobotPorts::open(&services, args.wait)?;
    println!("source: {}", recorded.describe());
    let (mut sent, mut skipped) = (0u64, 0usize);
    for i in 0..recorded.len() {
        if services.node.wait(Duration::ZERO).is_err() {
            break;
        }
        let view = match recorded.view(i) {
            Ok(v) => v,
            Err(e) => {
                eprintln!("source: view {} skipped: {e:#}", i + 1);
                skipped += 1;
                continue;
            }
        };
        let to_frame = match (fixed, &view.pose) {
            (Some(p), _) => p,
            (None, Some((_, p))) => *p,
            (None, None) => {
                eprintln!(
                    "source: {} skipped: no pose for it ({})",
                    view.name,
                    view.no_pose.as_deref().unwrap_or(
                        "its frame is in no /tf; `vantage run --source` gives the table frame"
                    )
                );
                skipped += 1;
                continue;
            }
        };
        let points = segmenter::transform_points(&view.points, &to_frame);
        let sensor = to_frame.transform_point(&Point3::origin());
        let robot = RobotPose {
            theta: sensor.y.atan2(sensor.x),
            torso: rig.map_or(0.0, |r| sensor.z - r.head_height),
        }
        .within_travel();
        sent += 1;
        let scan = Scan {
            points: Cow::Owned(points),
            sensor_pose: to_frame,
            robot,
            hint,
        };
        channels::send::<ScanChannel>(
            &scans,
            &scan,
            Stamp::new(sent, wire::services::monotonic_ns()),
        )?;
        match answer(&services, &commands, sent, args.answer_within)? {
            Answer::Move(line) => println!("source: {} → {line}", view.name),
            Answer::Ended(line) => {
                println!("source: {} → {line}; the planner decided", view.name);
                return Ok(());
            }
            Answer::None => eprintln!(
                "source: no command for {} within {} s; going on",
                view.name, args.answer_within
            ),
            Answer::Stopped => break,
        }
    }
    println!(
        "source: {sent} views sent, {skipped} skipped, of {}",
        recorded.len()
    );
    if sent == 0 {
        bail!("no view could be sent");
    }
    Ok(())
}

enum Answer {
    /// The planner would move (said as a line); the next view comes.
    Move(String),
    /// A grasp or a give-up.
    Ended(String),
    None,
    Stopped,
}

/// Waits for the command of scan `seq`.
fn answer(
    services: &Services,
    commands: &Inbox<u8, CommandHeader>,
    seq: u64,
    within: f64,
) -> Result<Answer> {
    let until = Instant::now() + node::flags::seconds(within, "--answer-within")?;
    while Instant::now() < until {
        if services.node.wait(Duration::ZERO).is_err() {
            return Ok(Answer::Stopped);
        }
        let Some(c) = commands.next(Duration::from_millis(200))? else {
            continue;
        };
        let h = *c.user_header();
        let decided = decision(&h, c.payload());
        drop(c);
        let Some(d) = decided.filter(|_| h.stamp.seq == seq) else {
            continue;
        };
        return Ok(match d.command {
            Command::Move { to, cost, .. } => Answer::Move(format!(
                "would move to θ {:+.2}, torso {:.3} (cost {cost:.1} s)",
                to.theta, to.torso
            )),
            Command::Grasp {
                class_index,
                pose,
                confidence,
                ..
            } => Answer::Ended(format!(
                "grasp class {class_index} at ({:.3}, {:.3}, {:+.2}), confidence {confidence:.2}",
                pose.x, pose.y, pose.yaw
            )),
            Command::GiveUp { why } => Answer::Ended(format!("gives up: {why}")),
        });
    }
    Ok(Answer::None)
}
