//! `vantage run`: the closed loop on one scene, as the graph of processes or in this process.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use launcher::episode::Stages;
use launcher::summary::Outcome;

use super::shared::{graph_settings, LiveArgs, WorldArgs};
use world::Scene;

#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// greedy, bfs or random (default: the graph's [params.planner], greedy).
    #[arg(long)]
    policy: Option<String>,
    /// Seeds the scan noise (and the random policy).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Stage parameters (TOML with [segmenter], [registrar], [belief], [planner], … tables);
    /// they replace the graph's [params].
    #[arg(long)]
    params: Option<PathBuf>,
    /// Write the run's summary (DESIGN §4) here.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// The graph file (default: the built-in closed loop, launcher/graphs/closed_loop.toml).
    #[arg(long)]
    graph: Option<PathBuf>,
    /// Where the recorder writes the MCAP log (default: runs/SCENE-POLICY-seedN.mcap).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Do not record (a graph without a recorder node never records).
    #[arg(long, conflicts_with = "record")]
    no_record: bool,
    /// The iceoryx2 service prefix (default: the graph's). Two runs at once need two.
    #[arg(long)]
    prefix: Option<String>,
    /// Give up on a run that has not decided after this long (s).
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    /// The stage libraries in this process instead of the graph (what `vantage eval` runs).
    #[arg(long, conflicts_with = "source")]
    in_process: bool,
    /// Real clouds in place of pr2sim, open loop (commands logged, nothing moves): a PCD or
    /// PLY file, a folder of them (name order), a ROS 2 MCAP bag or a rosbag2 folder — or
    /// `ros2:TOPIC`, a PointCloud2 topic over DDS (domain ROS_DOMAIN_ID; implies --ros2).
    #[arg(long, requires = "hint")]
    source: Option<PathBuf>,
    /// With --source: a point on the target, `x,y,z`, in the first cloud's own frame.
    #[arg(long, allow_hyphen_values = true)]
    hint: Option<String>,
    /// With --source: sensor → a z-up world frame for every cloud, `x,y,z,qx,qy,qz,qw`
    /// (default: the bag's /tf, else the table frame of the first cloud).
    #[arg(long, allow_hyphen_values = true)]
    camera_pose: Option<String>,
    /// With a bag: its PointCloud2 topic (needed when it has several).
    #[arg(long)]
    topic: Option<String>,
    /// With a bag or ROS 2: the /tf frame to run in (default: the top of the cloud frame's tree).
    #[arg(long)]
    world_frame: Option<String>,
    /// With --source ros2:TOPIC: end after this many answered views (0: when the planner
    /// grasps or gives up, or at --timeout).
    #[arg(long, default_value_t = 0)]
    views: u64,
    /// With --source ros2:TOPIC: wait at most this long (s) for its first cloud.
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
    #[command(flatten)]
    live: LiveArgs,
}

/// The closed loop on one scene — the graph of processes, or with `--in-process` the stage
/// libraries in this process — each observation printed, the summary written.
pub fn run(args: RunArgs) -> Result<()> {
    if args.in_process && args.live.any() {
        bail!(
            "--live and --ros2 serve the graph of processes; they mean nothing with --in-process"
        );
    }
    let mut graph = args
        .live
        .apply(launcher::open::graph(args.graph.as_deref())?);
    if args.no_record {
        graph
            .nodes
            .retain(|n| n.role != launcher::graph::Role::Recorder);
    }
    let mut params = match &args.params {
        Some(_) => launcher::episode::load_stage_params(args.params.as_deref())?,
        None => graph.params.clone(),
    };
    if let Some(p) = &args.policy {
        params.planner.policy = p.parse().map_err(anyhow::Error::msg).context("--policy")?;
    }
    // In one process every part; for the graph, none here: `run_graph` makes sure the
    // processes find theirs.
    let parts = if args.in_process {
        pipeline::Parts::ALL
    } else {
        pipeline::Parts::NONE
    };
    let (db, derived) = launcher::open::derived(&args.world.db, &params, parts)?;
    if args.source.is_some() {
        return run_recorded(&args, &graph, params, &db);
    }
    let scene = Scene::resolve(&args.world.scene, &db)?;
    let s = if args.in_process {
        let policy = params.planner.policy;
        let stages = Stages::with_derived(&db, params, derived);
        let planner = stages.planner(policy);
        let s = launcher::episode::run_episode(&stages, &planner, &scene, args.seed)?;
        for (k, st) in s.steps.iter().enumerate() {
            println!("{}", launcher::episode::describe_step(k + 1, st));
        }
        s
    } else {
        let record = record_path(&args, &scene.name, &params)?;
        let prefix = args.prefix.clone().unwrap_or_else(|| graph.prefix.clone());
        let settings = graph_settings(
            prefix,
            &args.world,
            &db,
            &scene,
            args.seed,
            params,
            record.clone(),
        );
        let limits = launcher::live::Limits {
            run: std::time::Duration::from_secs_f64(args.timeout),
            ..Default::default()
        };
        let s = launcher::live::run_graph(&graph, &settings, &db, Some(&scene), limits, None)?;
        if let Some(r) = &record {
            println!("recorded the run to {}", r.display());
        }
        s
    };
    match &s.decision {
        Some(d) => println!(
            "decision: {} at ({:.3}, {:.3}, {:+.2}), confidence {:.2}; truth: {}; total cost {:.1} s",
            d.class,
            d.x,
            d.y,
            d.yaw,
            d.confidence,
            match s.correct {
                Some(true) => "right",
                _ => "wrong",
            },
            s.total_cost
        ),
        None => println!("no grasp: {}", s.why.as_deref().unwrap_or("")),
    }
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(&s)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote the summary to {}", path.display());
    }
    if s.outcome != Outcome::Grasp {
        bail!("the run ended without a grasp");
    }
    Ok(())
}

/// Where the log goes (`runs/NAME-POLICY-seedN.mcap` unless told), made ready: an earlier
/// run's log at the path the user asked for is replaced (a restarted recorder, by contrast,
/// never overwrites the log it was writing). `None` with `--no-record`.
fn record_path(
    args: &RunArgs,
    name: &str,
    params: &launcher::episode::StageParams,
) -> Result<Option<PathBuf>> {
    if args.no_record {
        return Ok(None);
    }
    let record = args.record.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/{name}-{}-seed{}.mcap",
            params.planner.policy.name(),
            args.seed
        ))
    });
    if record.exists() {
        std::fs::remove_file(&record).with_context(|| format!("replacing {}", record.display()))?;
    }
    if let Some(dir) = record.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(Some(record))
}

/// `--source`: the graph on recorded clouds, open loop; it succeeds once every view was
/// answered (or the planner decided), whatever it decided — there is no truth to check.
fn run_recorded(
    args: &RunArgs,
    graph: &launcher::graph::Graph,
    mut params: launcher::episode::StageParams,
    db: &world::Database,
) -> Result<()> {
    let from = args.source.as_deref().expect("--source");
    let hint = node::flags::point(args.hint.as_deref().expect("clap requires it"), "--hint")?;
    let camera_pose = (args.camera_pose.as_deref())
        .map(|t| node::flags::pose(t, "--camera-pose"))
        .transpose()?;
    let ros2 = launcher::recorded_run::ros2_topic(from);
    if ros2.is_some() && args.topic.is_some() {
        bail!("--source ros2:TOPIC names the topic; --topic is for a bag");
    }
    let stem = match ros2 {
        Some(topic) => format!("ros2{}", topic.replace('/', "-")),
        None => (from.file_stem().and_then(|s| s.to_str()))
            .unwrap_or("clouds")
            .to_string(),
    };
    let name = format!("source-{stem}");
    let record = record_path(args, &name, &params)?;
    // A ROS 2 topic: its first cloud into a bag beside the log, and the run planned on it.
    let probed = ros2.map(|_| match &record {
        Some(r) => r.with_extension("first-cloud.mcap"),
        None => std::env::temp_dir().join(format!("vantage-{name}-first-cloud.mcap")),
    });
    if let (Some(topic), Some(bag)) = (ros2, &probed) {
        launcher::recorded_run::probe_ros2(topic, bag, args.world_frame.as_deref(), args.wait)?;
    }
    let mut run = launcher::recorded_run::plan(
        probed.as_deref().unwrap_or(from),
        ros2.or(args.topic.as_deref()),
        args.world_frame.as_deref(),
        hint,
        camera_pose,
        &params.frame,
    )?;
    if ros2.is_some() {
        run.source.ros2 = Some(launcher::graph::Ros2Source { views: args.views });
        run.describe = format!(
            "ROS 2 topic {stem} (planned on its first cloud, kept in {})",
            run.describe
        );
    }
    for w in &run.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "source: {} — the pipeline's frame: {:?}; the hint there ({:.3}, {:.3}, {:.3})",
        run.describe, run.frame, run.source.hint.x, run.source.hint.y, run.source.hint.z
    );
    params.rig = Some(run.rig);
    let prefix = args.prefix.clone().unwrap_or_else(|| graph.prefix.clone());
    let source = run.source.clone();
    let settings = launcher::graph::RunSettings::on_source(
        prefix,
        &name,
        db,
        args.seed,
        params,
        record.clone(),
        run,
    );
    let limits = launcher::live::Limits {
        run: std::time::Duration::from_secs_f64(args.timeout),
        ..Default::default()
    };
    let graph = graph.clone().with_source(&source);
    let s = launcher::live::run_graph(&graph, &settings, db, None, limits, None)?;
    if let Some(r) = &record {
        println!("recorded the run to {}", r.display());
    }
    let last = match &s.decision {
        Some(d) => format!(
            "grasp {} at ({:.3}, {:.3}, {:+.2}), confidence {:.2}",
            d.class, d.x, d.y, d.yaw, d.confidence
        ),
        None => s
            .why
            .clone()
            .unwrap_or_else(|| "the planner would look again".into()),
    };
    println!("open loop on {} view(s): {last}", s.observations);
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(&s)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote the summary to {}", path.display());
    }
    if s.observations == 0 {
        bail!("no view was answered");
    }
    Ok(())
}
