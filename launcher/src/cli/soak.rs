//! `vantage soak`: the graph free-running for a while, every window's figures.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::shared::{graph_settings, open_world, LiveArgs, WorldArgs};

#[derive(Args)]
pub struct SoakArgs {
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
    #[command(flatten)]
    live: LiveArgs,
}

pub fn soak(args: SoakArgs) -> Result<()> {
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
    let mut graph = args
        .live
        .apply(launcher::open::graph(args.graph.as_deref())?);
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
    let (db, scene) = open_world(&args.world)?;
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
    launcher::live::run_graph(
        &graph,
        &settings,
        &db,
        Some(&scene),
        limits,
        Some(&mut soak),
    )?;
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
