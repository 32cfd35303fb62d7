//! The `ros2source` process: scans from a ROS 2 `sensor_msgs/PointCloud2` topic over DDS in
//! place of the simulated robot (`vantage run --source ros2:TOPIC`). Open loop, as the
//! `source` of recorded clouds: the newest cloud is sent on `vantage/scan` in the pipeline's
//! frame, the planner's command for it awaited, and the next view it asks for published as a
//! `geometry_msgs/PoseStamped` goal on `/vantage/next_view` (the grasp goes out on
//! `/vantage/grasp` through the bridge); then the newest cloud again.
//!
//! `--probe OUT.mcap` takes the first usable cloud and the transforms heard with it into a
//! bag and exits: `vantage run` plans the run on it (hint, frame, rig) as on a recorded bag.
//!
//! Samples that are malformed, oversized or unusable are dropped and counted, never a crash
//! (`wire::log::ros_in`); clouds that came while the pipeline was busy are passed over.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use bridge::ros2::{domain_from_env, Ros2In, Ros2Out};
use clap::Parser;
use nalgebra::Isometry3;
use node::open_loop::{Answer, OpenLoop};
use node::{Context, NodeArgs};
use planner::Command;
use wire::log::bag::BagWriter;
use wire::log::codec::Topic;
use wire::log::ros::{self, Header, PoseStamped, Time};
use wire::log::ros_in::{cloud_sample, tf_sample, CloudSample, Intake};
use wire::log::tf::TfTree;

/// The next view the planner asks for: where the camera should be (optical frame, z forward).
pub const NEXT_VIEW: Topic = Topic::new("/vantage/next_view", "geometry_msgs/PoseStamped");

#[derive(Parser)]
#[command(
    about = "A ROS 2 PointCloud2 topic as the graph's scans, one view per command (open loop)"
)]
struct Args {
    #[command(flatten)]
    node: NodeArgs,
    /// The PointCloud2 topic, e.g. /camera/depth/points.
    #[arg(long)]
    topic: String,
    /// Take the first usable cloud and the transforms heard with it into this bag, and exit.
    #[arg(long)]
    probe: Option<PathBuf>,
    /// The /tf frame the pipeline runs in (each cloud looked up in it at its stamp).
    #[arg(long)]
    world_frame: Option<String>,
    /// Sensor → pipeline frame for every view, `x,y,z,qx,qy,qz,qw` (a fixed camera, or the
    /// table frame `vantage run` found in the first cloud).
    #[arg(long)]
    to_frame: Option<String>,
    /// The target hint in the pipeline's frame, `x,y,z` (not needed with --probe).
    #[arg(long, allow_hyphen_values = true)]
    hint: Option<String>,
    /// Wait at most this long (s) for the first cloud (--probe) or for a reader of the scans.
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
    /// With --probe: after the first cloud, wait at most this long (s) for /tf to place it.
    #[arg(long, default_value_t = 1.0)]
    tf_wait: f64,
    /// Go on to the next cloud when no command came this long (s) after a scan.
    #[arg(long, default_value_t = 60.0)]
    answer_within: f64,
    /// End after this many views were answered (0: when the planner grasps or gives up).
    #[arg(long, default_value_t = 0)]
    views: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    wire::stage::exit_code("ros2source", run(&args))
}

fn run(args: &Args) -> Result<()> {
    let domain = domain_from_env()?;
    let mut input = Ros2In::open(domain, &args.topic)?;
    match &args.probe {
        Some(out) => probe(&mut input, out, args),
        None => serve(&mut input, args),
    }
}

/// Every sample of the cloud topic and the transforms, decoded as they come.
struct Heard {
    intake: Intake,
    tf_intake: Intake,
    tree: TfTree,
    /// With --probe: the transforms' raw samples, to be written to the bag.
    keep: Option<Vec<(Vec<u8>, bool)>>,
    passed_over: u64,
}

impl Heard {
    fn new(keep: bool) -> Self {
        Self {
            intake: Intake::default(),
            tf_intake: Intake::default(),
            tree: TfTree::default(),
            keep: keep.then(Vec::new),
            passed_over: 0,
        }
    }

    fn take_transforms(&mut self, input: &mut Ros2In) {
        for (raw, is_static) in input.transforms() {
            match tf_sample(&raw.0) {
                Ok(msg) => {
                    for t in &msg.transforms {
                        if let Err(why) = self.tree.insert(t, is_static) {
                            self.tf_intake
                                .reject(&wire::log::ros_in::Rejected::Unusable(why));
                        }
                    }
                    self.tf_intake.used += 1;
                    if let Some(k) = &mut self.keep {
                        k.push((raw.0, is_static));
                    }
                }
                Err(r) => self.tf_intake.reject(&r),
            }
        }
    }

    /// The newest usable cloud waiting, if any.
    fn newest_cloud(&mut self, input: &mut Ros2In) -> Option<(CloudSample, Vec<u8>)> {
        self.take_transforms(input);
        let (raw, passed) = input.newest_cloud();
        self.passed_over += passed;
        let raw = raw?;
        match cloud_sample(&raw.0) {
            Ok(c) => {
                self.intake.used += 1;
                Some((c, raw.0))
            }
            Err(r) => {
                self.intake.reject(&r);
                None
            }
        }
    }

    fn line(&self, topic: &str) -> String {
        format!(
            "{topic}: {} ({} passed over while busy); /tf: {}",
            self.intake.line(),
            self.passed_over,
            self.tf_intake.line()
        )
    }
}

/// How often a waiting source says that it is still waiting.
const SAY_EVERY: Duration = Duration::from_secs(10);
/// How much /tf history is kept while serving (tf2's default buffer).
const TF_WINDOW_NS: u64 = 10_000_000_000;
/// How long to sleep when nothing came (DDS readers are polled).
const POLL: Duration = Duration::from_millis(5);

fn probe(input: &mut Ros2In, out: &Path, args: &Args) -> Result<()> {
    let mut heard = Heard::new(true);
    let start = Instant::now();
    let deadline = start + node::flags::seconds(args.wait, "--wait")?;
    let mut said = start;
    let (first, raw) = loop {
        if let Some(c) = heard.newest_cloud(input) {
            break c;
        }
        let now = Instant::now();
        if now > deadline {
            bail!(
                "no usable PointCloud2 on {} (DDS domain {}) within {} s — {}. Is the topic \
                 right (`ros2 topic list`), ROS_DOMAIN_ID the publisher's, and its type \
                 sensor_msgs/msg/PointCloud2 (a publisher of another type does not match)?",
                args.topic,
                input.domain,
                args.wait,
                heard.line(&args.topic)
            );
        }
        if now.duration_since(said) > SAY_EVERY {
            eprintln!("ros2source: waiting for a cloud on {}", args.topic);
            said = now;
        }
        std::thread::sleep(POLL);
    };
    // The transforms may trail the cloud: wait a little for them to place it.
    let stamp = first.message.header.stamp.ns();
    let placed = Instant::now() + node::flags::seconds(args.tf_wait, "--tf-wait")?;
    let root = args.world_frame.as_deref();
    while Instant::now() < placed && heard.tree.lookup(first.frame(), root, stamp).is_err() {
        heard.take_transforms(input);
        std::thread::sleep(POLL);
    }
    let mut bag = BagWriter::create(out)?;
    let now = wire::services::monotonic_ns();
    for (cdr, is_static) in heard.keep.take().unwrap_or_default() {
        let topic = if is_static { "/tf_static" } else { "/tf" };
        bag.write(topic, "tf2_msgs/TFMessage", now, &cdr)?;
    }
    bag.write(&args.topic, "sensor_msgs/PointCloud2", now, &raw)?;
    bag.finish()?;
    println!(
        "ros2source: the first cloud of {} ({} × {}, frame `{}`) and {} transform message(s) in {}",
        args.topic,
        first.message.width,
        first.message.height,
        first.frame(),
        heard.tf_intake.used,
        out.display()
    );
    if heard.intake.dropped() + heard.tf_intake.dropped() > 0 {
        println!("ros2source: before it — {}", heard.line(&args.topic));
    }
    Ok(())
}

fn serve(input: &mut Ros2In, args: &Args) -> Result<()> {
    let ctx = Context::new(args.node.clone())?;
    let hint = node::flags::point(args.hint.as_deref().context("--hint is needed")?, "--hint")?;
    let fixed = (args.to_frame.as_deref())
        .map(|t| node::flags::pose(t, "--to-frame"))
        .transpose()?;
    if fixed.is_none() && args.world_frame.is_none() {
        bail!("give the pipeline's frame: --to-frame (a fixed camera) or --world-frame (/tf)");
    }
    let rig = ctx.params.rig;
    let mut goals = Ros2Out::start_topics(input.domain, &[NEXT_VIEW])?;
    let mut open_loop = OpenLoop::open(&ctx.args.prefix, hint, rig, args.wait, args.answer_within)?;
    println!(
        "ros2source: scans from {} on DDS domain {}; next views on {}",
        args.topic, input.domain, NEXT_VIEW.name
    );
    let goal_frame = args
        .world_frame
        .as_deref()
        .unwrap_or(wire::log::codec::WORLD_FRAME);
    let mut heard = Heard::new(false);
    let (mut answered, mut said, mut unplaced) = (0u64, Instant::now(), 0u64);
    let outcome = loop {
        if open_loop.stopping() {
            break "stopped".to_string();
        }
        // tf2's buffer length: a tree fed for hours stays small.
        heard.tree.forget_older_than(TF_WINDOW_NS);
        let Some((cloud, _)) = heard.newest_cloud(input) else {
            if said.elapsed() > SAY_EVERY {
                eprintln!(
                    "ros2source: waiting for a cloud — {}",
                    heard.line(&args.topic)
                );
                said = Instant::now();
            }
            std::thread::sleep(POLL);
            continue;
        };
        let stamp = cloud.message.header.stamp;
        let name = format!("{} at {}.{:09} s", args.topic, stamp.sec, stamp.nanosec);
        let to_frame = match fixed {
            Some(p) => p,
            None => match heard
                .tree
                .lookup(cloud.frame(), args.world_frame.as_deref(), stamp.ns())
            {
                Ok((_, iso)) => iso.cast::<f32>(),
                Err(e) => {
                    unplaced += 1;
                    if said.elapsed() > SAY_EVERY {
                        eprintln!("ros2source: {name} passed over: its pose from /tf: {e}");
                        said = Instant::now();
                    }
                    continue;
                }
            },
        };
        match open_loop.offer(&cloud.points, to_frame)? {
            Answer::Move { line, command } => {
                println!("ros2source: {name} → {line}");
                if let (Command::Move { to, .. }, Some(rig)) = (&command, rig) {
                    let goal = goal_pose(rig.sensor_pose(*to), goal_frame, stamp);
                    goals.publish(&NEXT_VIEW, &ros::encode(&goal));
                }
            }
            Answer::Ended { line, .. } => {
                println!("ros2source: {name} → {line}; the planner decided");
                break "decided".into();
            }
            Answer::None => eprintln!(
                "ros2source: no command for {name} within {} s; going on",
                args.answer_within
            ),
            Answer::Stopped => break "stopped".into(),
        }
        answered += 1;
        if args.views > 0 && answered >= args.views {
            break format!("{answered} views answered");
        }
    };
    println!(
        "ros2source: {} sent, {outcome}; {}; {unplaced} not placed by /tf; {} DDS reads failed",
        open_loop.sent,
        heard.line(&args.topic),
        input.failed
    );
    if open_loop.sent == 0 {
        bail!("no view could be sent");
    }
    Ok(())
}

/// A camera pose as a `PoseStamped` in `frame`, stamped as the cloud it answers.
fn goal_pose(pose: Isometry3<f32>, frame: &str, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        pose: wire::log::codec::pose_of(&pose.into()),
    }
}
