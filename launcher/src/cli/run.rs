//! `vantage run`: the closed loop on one scene, as the graph of processes or in this process.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use launcher::episode::Stages;
use launcher::summary::Outcome;

use super::shared::{graph_settings, WorldArgs};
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
    #[arg(long)]
    in_process: bool,
}

/// The closed loop on one scene — the graph of processes, or with `--in-process` the stage
/// libraries in this process — each observation printed, the summary written.
pub fn run(args: RunArgs) -> Result<()> {
    let mut graph = launcher::open::graph(args.graph.as_deref())?;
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
