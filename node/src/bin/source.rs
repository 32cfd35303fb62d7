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

use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::Parser;
use node::open_loop::{Answer, OpenLoop};
use node::recorded::Recorded;
use node::{Context, NodeArgs};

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
    let mut open_loop = OpenLoop::open(
        &ctx.args.prefix,
        hint,
        ctx.params.rig,
        args.wait,
        args.answer_within,
    )?;
    println!("source: {}", recorded.describe());
    let mut skipped = 0usize;
    for i in 0..recorded.len() {
        if open_loop.stopping() {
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
        match open_loop.offer(&view.points, to_frame)? {
            Answer::Move { line, .. } => println!("source: {} → {line}", view.name),
            Answer::Ended { line, .. } => {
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
    let sent = open_loop.sent;
    println!(
        "source: {sent} views sent, {skipped} skipped, of {}",
        recorded.len()
    );
    if sent == 0 {
        bail!("no view could be sent");
    }
    Ok(())
}
