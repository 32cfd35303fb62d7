//! `vantage bench`: per-process figures over graph runs, the IPC hand-off, the segmenter on real frames.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use world::{Database, Scene};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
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
pub enum BenchStage {
    /// The segmenter on labelled Kinect frames (OSD): target IoU per object and time per
    /// frame, Open3D's plane + DBSCAN beside it with --open3d.
    Segment(launcher::osd::SegmentBenchArgs),
}

/// `vantage run`s per cache state in the startup rows.
const STARTUP_REPEATS: usize = 3;

pub fn bench(args: BenchArgs) -> Result<()> {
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
        let mut startup = None;
        let paths = if args.log.is_empty() {
            std::fs::create_dir_all(&dir)?;
            eprintln!(
                "starting `vantage run` on scene1 {STARTUP_REPEATS}× without a cache, once building it, {STARTUP_REPEATS}× with it …"
            );
            startup = Some(launcher::bench::startup_bench(&dir, STARTUP_REPEATS)?);
            let graph = launcher::graph::Graph::builtin();
            let db = Database::builtin();
            let mut paths = Vec::new();
            for name in world::BUILTIN_SCENES {
                let scene = Scene::resolve(name, &db)?;
                let path = dir.join(format!("{name}.mcap"));
                eprintln!("running the graph on {name} …");
                let mut settings = launcher::graph::RunSettings::new(
                    format!("vantage-bench-{}", std::process::id()),
                    name,
                    &db,
                    &scene,
                    0,
                    graph.params.clone(),
                    Some(path.clone()),
                );
                // The cache the startup runs built: the stages as a user's second run has them.
                settings.cache = cache::Location::Dir(dir.join("cache"));
                launcher::live::run_graph(
                    &graph,
                    &settings,
                    &db,
                    Some(&scene),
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
        if let Some(rows) = &startup {
            print!("{}", launcher::bench::startup_table(rows));
        }
        let _ = std::fs::remove_dir_all(&dir);
        serde_json::to_string_pretty(&serde_json::json!({ "graph": b, "startup": startup }))?
    };
    if let Some(path) = &args.json {
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
