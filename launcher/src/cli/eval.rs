//! `vantage eval`: scenes in closed loop in this process, the policies side by side.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use launcher::episode::Stages;
use planner::Policy;

#[derive(Args)]
pub struct EvalArgs {
    /// `paper` (the built-in scenes), `random:N` (a target partly hidden by 1–4 occluders),
    /// `behind:N` (a target behind a tall box, often wholly hidden), or a folder of scene TOMLs.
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

pub fn eval(args: EvalArgs) -> Result<()> {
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
    let (db, derived) = launcher::open::derived(&args.db, &params, pipeline::Parts::ALL)?;
    let scenes = launcher::eval::load_scenes(&args.scenes, &db, args.seed)
        .with_context(|| format!("--scenes {}", args.scenes))?;
    eprintln!("{} scenes × {} policies …", scenes.len(), policies.len());
    let stages = Stages::with_derived(&db, params, derived);
    let summaries = launcher::eval::evaluate(&stages, &scenes, &policies, args.seed, true)?;
    let stats = launcher::eval::stats(&summaries, &policies);
    let names: Vec<String> = policies.iter().map(|p| p.name().to_string()).collect();
    let calibration = launcher::eval::calibration(&summaries, &names);
    print!("{}", launcher::eval::table(&stats));
    print!("{}", launcher::eval::calibration_table(&calibration));
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&launcher::eval::EvalFile {
            runs: &summaries,
            stats,
            calibration,
        })?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {} summaries to {}", summaries.len(), path.display());
    }
    if let Some(dir) = &args.report {
        let w = launcher::report::write_report(dir, &summaries, Some(&db), true)?;
        println!("wrote {} plots and {}", w.images.len(), w.index.display());
    }
    Ok(())
}
