//! `vantage`: the one command of the project — the closed loop (`run`, `eval`), scenes and
//! scans today; the process graph, recording, replay, benchmarks and reports as their issues
//! land.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use cloud::io::{write_pcd, PcdEncoding};
use launcher::episode::Stages;
use launcher::summary::Outcome;
use planner::Policy;
use world::random_scene::{random_scene, RandomSceneParams};
use world::truth::target_coverage;
use world::{Database, Pr2Params, RobotPose, Scene, SimWorld};

#[derive(Parser)]
#[command(
    name = "vantage",
    version,
    about = "Where to look next before grasping an occluded object"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the main job: the graph of processes (pr2sim, segmenter, registrar, belief,
    /// planner, recorder) on a scene (built in: scene1) until the robot grasps or gives up.
    Run(RunArgs),
    /// Scenes: make random ones, or show what the robot sees of one.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Simulate one depth scan and write it as PCD or PLY.
    Scan(ScanArgs),
    /// Run scenes in closed loop in this process (no IPC), the policies side by side.
    Eval(EvalArgs),
    /// Start one stage alone on the inputs a log recorded, in lockstep; with --diff, compare
    /// its outputs with the recorded ones (exit 1 when they differ).
    Replay(ReplayArgs),
    /// Per-process latency, CPU and memory over graph runs (the built-in scenes, or --log),
    /// the decision cycle; with --ipc the hand-off of clouds, iceoryx2 against a socket.
    Bench(BenchArgs),
    /// The receiving process of `bench --ipc` (started by it).
    #[command(hide = true)]
    BenchPeer {
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        socket: PathBuf,
        #[arg(long)]
        count: usize,
    },
    /// Greedy against the optimal policy (exhaustive search) on small random instances, beside
    /// the bound of the paper's §IV-C.
    Optimal(OptimalArgs),
    /// The graph free-running (pr2sim scanning at --rate) for --duration: scans lost, the
    /// decision cycle and each process's memory, per window.
    Soak(SoakArgs),
    /// Plots and an index.html of a run (summary JSON or MCAP log) or a batch (eval --json).
    Report(ReportArgs),
    /// One real view (a PCD or PLY cloud, in its sensor's frame) through the stages: segments,
    /// registrations, hypotheses and the next view, as files.
    Perceive(launcher::perceive::PerceiveArgs),
    /// MCAP logs: what one holds, or recover one cut short.
    #[command(subcommand)]
    Mcap(McapCommand),
}

#[derive(Args)]
struct SoakArgs {
    /// A graph TOML file; default: the built-in graph.
    #[arg(long)]
    graph: Option<PathBuf>,
    #[command(flatten)]
    world: WorldArgs,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scans per second.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// How long (s).
    #[arg(long, default_value_t = 600.0)]
    duration: f64,
    /// One line of figures per window (s).
    #[arg(long, default_value_t = 30.0)]
    window: f64,
    /// Record the soak to this MCAP file (about 50 MB/s at 10 scans/s); default: no log.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write the windows and the verdict as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct OptimalArgs {
    /// How many random instances.
    #[arg(long, default_value_t = 50)]
    instances: u64,
    /// Instance i is seeded seed + i.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hypotheses per instance: 3 … this (at most 8).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(3..=8))]
    max_hypotheses: u8,
    /// Actions per instance: 6 … this (at most 12).
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u8).range(6..=12))]
    max_actions: u8,
    /// Write the rows as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct ReportArgs {
    /// `vantage run --summary` JSON, `vantage eval --json` JSON, or a log `vantage run` recorded.
    input: PathBuf,
    /// Folder to write the PNGs and index.html into (made if missing).
    #[arg(long)]
    out: PathBuf,
    /// The database the runs used (`builtin` or a manifest), for the objects on the maps.
    #[arg(long, default_value = "builtin")]
    db: String,
}

#[derive(Args)]
struct ReplayArgs {
    /// A log that `vantage run` recorded.
    log: PathBuf,
    /// segmenter, registrar, belief or planner.
    #[arg(long)]
    stage: String,
    /// Compare the outputs with the recorded ones, message by message.
    #[arg(long)]
    diff: bool,
    /// The stage's binary (default: the one beside vantage), e.g. a changed build.
    #[arg(long)]
    binary: Option<String>,
    /// The stage's parameters (default: the ones the log recorded).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Write the replayed outputs here (MCAP).
    #[arg(long)]
    out: Option<PathBuf>,
    /// How long one observation's output may take (s).
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct BenchArgs {
    /// A stage alone on real data instead of the graph.
    #[command(subcommand)]
    stage: Option<BenchStage>,
    /// The hand-off of clouds of 10k … 1M points between two processes: iceoryx2 against
    /// serialise + Unix socket, in the same run.
    #[arg(long)]
    ipc: bool,
    /// Clouds per size for --ipc.
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// Logs of graph runs to measure (repeatable); without, the graph runs each built-in scene.
    #[arg(long)]
    log: Vec<PathBuf>,
    /// Write the figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Subcommand)]
enum BenchStage {
    /// The segmenter on labelled Kinect frames (OSD): target IoU per object and time per
    /// frame, Open3D's plane + DBSCAN beside it with --open3d.
    Segment(launcher::osd::SegmentBenchArgs),
}

#[derive(Subcommand)]
enum McapCommand {
    /// Channels, message counts, metadata and the recorder's drop counters.
    Info { log: PathBuf },
    /// Copy what is readable of a log cut short (a crash) into a complete file.
    Recover {
        log: PathBuf,
        /// Default: LOG with `.recovered.mcap`.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Args)]
struct EvalArgs {
    /// `paper` (the built-in scenes), `random:N`, or a folder of scene TOML files.
    #[arg(long, default_value = "paper")]
    scenes: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    db: String,
    /// Comma-separated: greedy, bfs, random.
    #[arg(long, default_value = "greedy,bfs")]
    policy: String,
    /// Seeds the random scenes (scene i: seed + i) and the scan noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Stage parameters (TOML with [segmenter], [registrar], [belief], [planner], … tables).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Write every episode's summary here (a JSON array).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the report here: success and cost per policy, cost distributions, a page per
    /// scene (as `vantage report`).
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Args)]
struct WorldArgs {
    /// Built-in scene name (scene1 … scene4) or a scene TOML file.
    #[arg(long, default_value = "scene1")]
    scene: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    db: String,
}

#[derive(Args)]
struct RunArgs {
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
    #[arg(long)]
    in_process: bool,
}

#[derive(Subcommand)]
enum SceneCommand {
    /// Write a seeded random scene: a target partly hidden by 1–4 obstacles or objects.
    Random {
        #[arg(long)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "builtin")]
        db: String,
    },
    /// Print the scene's bodies and how much of each the robot sees from its start pose.
    Show {
        #[command(flatten)]
        world: WorldArgs,
        /// Robot pose to look from instead of the scene's start (θ in rad, torso in m).
        #[arg(long, allow_negative_numbers = true)]
        theta: Option<f32>,
        #[arg(long)]
        torso: Option<f32>,
    },
}

#[derive(Args)]
struct ScanArgs {
    #[command(flatten)]
    world: WorldArgs,
    #[arg(long, allow_negative_numbers = true)]
    theta: Option<f32>,
    #[arg(long)]
    torso: Option<f32>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file; .pcd (binary) or .ply by extension.
    #[arg(long)]
    out: PathBuf,
}

/// The closed loop on one scene — the graph of processes, or with `--in-process` the stage
/// libraries in this process — each observation printed, the summary written.
fn run(args: RunArgs) -> Result<()> {
    let mut graph = match &args.graph {
        Some(path) => launcher::graph::Graph::load(path)?,
        None => launcher::graph::Graph::builtin(),
    };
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
    let db = Database::load(&args.world.db)
        .with_context(|| format!("loading the database {}", args.world.db))?;
    let scene = Scene::resolve(&args.world.scene, &db)?;
    let s = if args.in_process {
        eprintln!("building the registration templates …");
        let policy = params.planner.policy;
        let stages = Stages::new(&db, params);
        let planner = stages.planner(policy);
        let s = launcher::episode::run_episode(&stages, &planner, &scene, args.seed)?;
        for (k, st) in s.steps.iter().enumerate() {
            println!("{}", launcher::episode::describe_step(k + 1, st));
        }
        s
    } else {
        let record = (!args.no_record).then(|| {
            args.record.clone().unwrap_or_else(|| {
                PathBuf::from(format!(
                    "runs/{}-{}-seed{}.mcap",
                    scene.name,
                    params.planner.policy.name(),
                    args.seed
                ))
            })
        });
        if let Some(r) = record.as_ref().filter(|r| r.exists()) {
            // The path the user asked for: an earlier run's log there is replaced (a restarted
            // recorder, by contrast, never overwrites the log it was writing).
            std::fs::remove_file(r).with_context(|| format!("replacing {}", r.display()))?;
        }
        if let Some(dir) = record.as_ref().and_then(|r| r.parent()) {
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
        }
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
        let s = launcher::live::run_graph(&graph, &settings, &db, &scene, limits, None)?;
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

fn replay(args: ReplayArgs) -> Result<()> {
    use launcher::graph::Role;
    let stage = Role::ALL
        .into_iter()
        .find(|r| r.name() == args.stage && launcher::replay::io_of(*r).is_some())
        .with_context(|| {
            format!(
                "--stage {}: expected segmenter, registrar, belief or planner",
                args.stage
            )
        })?;
    let log = wire::log::read_log(&args.log)?;
    if let Some(why) = &log.cut_short {
        eprintln!(
            "warning: {} was cut short ({why}); replaying what it holds",
            args.log.display()
        );
    }
    let opts = launcher::replay::ReplayOptions {
        stage,
        binary: args.binary.clone(),
        params: args.params.clone(),
        out: args.out.clone(),
        timeout: std::time::Duration::from_secs_f64(args.timeout),
    };
    let results = launcher::replay::replay(&log, &args.log, &opts)?;
    let mut differing = 0;
    for r in &results {
        let report: Vec<String> = match (&r.recorded, &r.replayed) {
            (Some(a), Some(b)) if args.diff => launcher::diff::differences(a, b),
            (Some(_), Some(_)) => Vec::new(),
            (None, Some(_)) => vec!["an output the log does not have".into()],
            (Some(_), None) => vec!["no output within the timeout".into()],
            (None, None) => Vec::new(),
        };
        if report.is_empty() {
            println!("seq {}: same", r.seq);
        } else {
            differing += 1;
            println!("seq {}: DIFFERS", r.seq);
            for line in report {
                println!("    {line}");
            }
        }
    }
    if let Some(out) = &args.out {
        println!("wrote the replayed outputs to {}", out.display());
    }
    if differing > 0 {
        bail!(
            "{differing} of {} {} outputs differ from the log",
            results.len(),
            stage.name()
        );
    }
    println!(
        "{}: {} outputs{}",
        stage.name(),
        results.len(),
        if args.diff {
            ", every one identical to the log"
        } else {
            ""
        }
    );
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    if let Some(BenchStage::Segment(a)) = &args.stage {
        return launcher::osd::bench_segment(a);
    }
    let json = if args.ipc {
        eprintln!(
            "sending {} clouds of each size through iceoryx2, then through a Unix socket …",
            args.count
        );
        let rows = launcher::bench::ipc_bench(args.count.max(1))?;
        print!("{}", launcher::bench::ipc_table(&rows));
        serde_json::to_string_pretty(&rows)?
    } else {
        let dir = std::env::temp_dir().join(format!("vantage-bench-runs-{}", std::process::id()));
        let paths = if args.log.is_empty() {
            std::fs::create_dir_all(&dir)?;
            let graph = launcher::graph::Graph::builtin();
            let db = Database::builtin();
            let mut paths = Vec::new();
            for name in world::BUILTIN_SCENES {
                let scene = Scene::resolve(name, &db)?;
                let path = dir.join(format!("{name}.mcap"));
                eprintln!("running the graph on {name} …");
                let settings = launcher::graph::RunSettings {
                    prefix: format!("vantage-bench-{}", std::process::id()),
                    scene: name.to_string(),
                    db: "builtin".into(),
                    class_names: db.objects.iter().map(|o| o.name.clone()).collect(),
                    seed: 0,
                    rig: world::Rig::of(&scene, &graph.params.pr2),
                    params: graph.params.clone(),
                    record: Some(path.clone()),
                    metadata: Vec::new(),
                };
                launcher::live::run_graph(
                    &graph,
                    &settings,
                    &db,
                    &scene,
                    launcher::live::Limits::default(),
                    None,
                )?;
                paths.push(path);
            }
            paths
        } else {
            args.log.clone()
        };
        let logs = paths
            .iter()
            .map(|p| wire::log::read_log(p))
            .collect::<Result<Vec<_>, _>>()?;
        let b = launcher::bench::from_logs(&logs);
        print!("{}", launcher::bench::graph_table(&b));
        let _ = std::fs::remove_dir_all(&dir);
        serde_json::to_string_pretty(&b)?
    };
    if let Some(path) = &args.json {
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn mcap_info(path: &std::path::Path) -> Result<()> {
    let log = wire::log::read_log(path)?;
    for (topic, n) in &log.records {
        println!("{topic:28} {n:5} records");
    }
    for (name, entries) in &log.metadata {
        match entries.get("toml") {
            Some(text) => println!("metadata {name}: {} lines of TOML", text.lines().count()),
            None => println!(
                "metadata {name}: {}",
                entries
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
        }
    }
    match &log.cut_short {
        Some(why) => println!(
            "cut short: {why} (`vantage mcap recover {}` makes a whole file)",
            path.display()
        ),
        None => println!("{} messages, complete", log.messages.len()),
    }
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    let policies: Vec<Policy> = args
        .policy
        .split(',')
        .map(|p| p.trim().parse::<Policy>())
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)
        .context("--policy")?;
    if args.report.is_some() {
        // Before the batch, not after it: a machine without a font would lose the run.
        plots::ensure_font().context("--report")?;
    }
    let params = launcher::episode::load_stage_params(args.params.as_deref())?;
    let db =
        Database::load(&args.db).with_context(|| format!("loading the database {}", args.db))?;
    let scenes = launcher::eval::load_scenes(&args.scenes, &db, args.seed)
        .with_context(|| format!("--scenes {}", args.scenes))?;
    eprintln!(
        "{} scenes × {} policies; building the registration templates …",
        scenes.len(),
        policies.len()
    );
    let stages = Stages::new(&db, params);
    let summaries = launcher::eval::evaluate(&stages, &scenes, &policies, args.seed, true)?;
    print!(
        "{}",
        launcher::eval::table(&launcher::eval::stats(&summaries, &policies))
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&summaries)?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {} summaries to {}", summaries.len(), path.display());
    }
    if let Some(dir) = &args.report {
        let w = launcher::report::write_report(dir, &summaries, Some(&db), true)?;
        println!("wrote {} plots and {}", w.images.len(), w.index.display());
    }
    Ok(())
}

/// A graph run's settings for a scene and database the user named.
fn graph_settings(
    prefix: String,
    world: &WorldArgs,
    db: &Database,
    scene: &Scene,
    seed: u64,
    params: launcher::episode::StageParams,
    record: Option<PathBuf>,
) -> launcher::graph::RunSettings {
    launcher::graph::RunSettings {
        prefix,
        scene: world.scene.clone(),
        db: world.db.clone(),
        class_names: db.objects.iter().map(|o| o.name.clone()).collect(),
        seed,
        rig: world::Rig::of(scene, &params.pr2),
        params,
        record,
        metadata: Vec::new(),
    }
}

fn soak(args: SoakArgs) -> Result<()> {
    let secs = |name: &str, v: f64| {
        anyhow::ensure!(
            v.is_finite() && v > 0.0,
            "--{name} must be positive, got {v}"
        );
        Ok(std::time::Duration::from_secs_f64(v))
    };
    let duration = secs("duration", args.duration)?;
    let window = secs("window", args.window)?;
    secs("rate", args.rate)?;
    let mut graph = match &args.graph {
        Some(path) => launcher::graph::Graph::load(path)?,
        None => launcher::graph::Graph::builtin(),
    };
    if args.record.is_none() {
        graph
            .nodes
            .retain(|n| n.role != launcher::graph::Role::Recorder);
    }
    for n in &mut graph.nodes {
        if n.role == launcher::graph::Role::Pr2sim {
            n.args.extend(["--rate".to_string(), args.rate.to_string()]);
        }
    }
    let db = Database::load(&args.world.db)
        .with_context(|| format!("loading the database {}", args.world.db))?;
    let scene = Scene::resolve(&args.world.scene, &db)?;
    let settings = graph_settings(
        format!("vantage-soak-{}", std::process::id()),
        &args.world,
        &db,
        &scene,
        args.seed,
        graph.params.clone(),
        args.record.clone(),
    );
    let limits = launcher::live::Limits {
        run: duration + std::time::Duration::from_secs(120),
        ..Default::default()
    };
    eprintln!(
        "soak: {} at {} scans/s for {:.0} s, a line every {:.0} s",
        scene.name, args.rate, args.duration, args.window
    );
    let mut soak = launcher::soak::Soak::new(duration, window);
    launcher::live::run_graph(&graph, &settings, &db, &scene, limits, Some(&mut soak))?;
    let verdict = launcher::soak::report(&soak.windows, args.rate);
    print!("{verdict}");
    if let Some(path) = &args.json {
        let doc = serde_json::json!({
            "scene": scene.name,
            "rate": args.rate,
            "duration_s": args.duration,
            "windows": soak.windows,
            "verdict": verdict,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn optimal(args: OptimalArgs) -> Result<()> {
    use planner::optimal::{table, Comparison, InstanceParams};
    use rayon::prelude::*;
    let params = InstanceParams {
        hypotheses: 3..=args.max_hypotheses as usize,
        actions: 6..=args.max_actions as usize,
        ..Default::default()
    };
    let bar = launcher::progress::counting(args.instances, "instances", true);
    let rows: Vec<Comparison> = (0..args.instances)
        .into_par_iter()
        .map(|i| {
            let c = Comparison::of(args.seed.wrapping_add(i), &params);
            bar.inc(1);
            c
        })
        .collect();
    bar.finish_and_clear();
    print!("{}", table(&rows));
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn report(args: ReportArgs) -> Result<()> {
    let runs = launcher::report::load_runs(&args.input)?;
    let db = Database::load(&args.db)
        .map_err(|e| {
            eprintln!(
                "the maps have no objects: loading the database {}: {e}",
                args.db
            )
        })
        .ok();
    let w = launcher::report::write_report(&args.out, &runs, db.as_ref(), true)?;
    println!(
        "{} run(s): wrote {} plots and {}",
        runs.len(),
        w.images.len(),
        w.index.display()
    );
    Ok(())
}

fn load_world(args: &WorldArgs) -> Result<(Database, Scene, SimWorld)> {
    let db =
        Database::load(&args.db).with_context(|| format!("loading the database {}", args.db))?;
    let scene = Scene::resolve(&args.scene, &db)?;
    let sim = SimWorld::new(&scene, &db, Pr2Params::default())?;
    Ok((db, scene, sim))
}

fn robot_pose(scene: &Scene, theta: Option<f32>, torso: Option<f32>) -> Result<RobotPose> {
    let pose = RobotPose {
        theta: theta.unwrap_or(scene.robot.theta),
        torso: torso.unwrap_or(scene.robot.torso),
    };
    if !(0.0..=world::scene::TORSO_MAX).contains(&pose.torso) {
        bail!(
            "--torso must be within 0 … {} m, got {}",
            world::scene::TORSO_MAX,
            pose.torso
        );
    }
    Ok(pose)
}

fn write_scan(path: &std::path::Path, points: &[cloud::Point]) -> Result<()> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("ply") => cloud::io::write_ply(
            path,
            &cloud::io::PlyData {
                vertices: points.to_vec(),
                faces: vec![],
            },
            cloud::io::PlyEncoding::BinaryLittleEndian,
        )?,
        Some("pcd") => write_pcd(path, points, PcdEncoding::Binary)?,
        _ => bail!("{}: the output must end in .pcd or .ply", path.display()),
    }
    Ok(())
}

fn show(scene: &Scene, db: &Database, sim: &SimWorld, robot: RobotPose) {
    let scan = sim.scan(robot, 0);
    println!(
        "scene {} from θ = {:.3} rad, torso = {:.3} m: {} points",
        scene.name,
        robot.theta,
        robot.torso,
        scan.points.len()
    );
    for id in 0..=sim.body_count() as u16 {
        let n = scan.truth.iter().filter(|&&t| t == id).count();
        let marker = if id == sim.target_id() {
            "  (target)"
        } else {
            ""
        };
        println!(
            "  {:>3} {:<16} {:>7} points{marker}",
            id,
            sim.name_of(id),
            n
        );
    }
    let c = target_coverage(&scan, sim, scene, db, 0.006);
    println!(
        "target {}: {:.0} % of its surface seen, {:.0} % of its asymmetric part",
        scene.target().name,
        100.0 * c.seen,
        100.0 * c.seen_asymmetric
    );
}

fn main() -> std::process::ExitCode {
    // Errors are for the user: the chain of causes, without a backtrace.
    match execute(Cli::parse().command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Run(args) => run(args)?,
        Command::Scene(SceneCommand::Random { seed, out, db }) => {
            let db = Database::load(&db)?;
            let scene = random_scene(&db, seed, &RandomSceneParams::default())?;
            std::fs::write(&out, scene.to_toml())
                .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "wrote {} ({} objects, {} obstacles)",
                out.display(),
                scene.objects.len(),
                scene.obstacles.len()
            );
        }
        Command::Scene(SceneCommand::Show {
            world,
            theta,
            torso,
        }) => {
            let (db, scene, sim) = load_world(&world)?;
            let robot = robot_pose(&scene, theta, torso)?;
            show(&scene, &db, &sim, robot);
        }
        Command::Eval(args) => eval(args)?,
        Command::Perceive(args) => launcher::perceive::perceive(&args)?,
        Command::Report(args) => report(args)?,
        Command::Optimal(args) => optimal(args)?,
        Command::Soak(args) => soak(args)?,
        Command::Replay(args) => replay(args)?,
        Command::Bench(args) => bench(args)?,
        Command::BenchPeer {
            prefix,
            socket,
            count,
        } => launcher::bench::ipc_peer(&prefix, &socket, count)?,
        Command::Mcap(McapCommand::Info { log }) => mcap_info(&log)?,
        Command::Mcap(McapCommand::Recover { log, out }) => {
            let out = out.unwrap_or_else(|| log.with_extension("recovered.mcap"));
            let r = wire::log::recover(&log, &out)?;
            match &r.cut_short {
                Some(why) => println!(
                    "{} was cut short ({why}); kept {} messages and {} metadata records in {}",
                    log.display(),
                    r.messages,
                    r.metadata,
                    out.display()
                ),
                None => println!(
                    "{} was whole; copied {} messages and {} metadata records to {}",
                    log.display(),
                    r.messages,
                    r.metadata,
                    out.display()
                ),
            }
        }
        Command::Scan(args) => {
            let (_, scene, sim) = load_world(&args.world)?;
            let robot = robot_pose(&scene, args.theta, args.torso)?;
            let scan = sim.scan(robot, args.seed);
            write_scan(&args.out, &scan.points)?;
            println!(
                "wrote {} points to {}",
                scan.points.len(),
                args.out.display()
            );
        }
    }
    Ok(())
}
