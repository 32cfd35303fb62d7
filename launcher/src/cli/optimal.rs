//! `vantage optimal`: greedy against the exhaustive optimum on small instances.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

#[derive(Args)]
pub struct OptimalArgs {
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

pub fn optimal(args: OptimalArgs) -> Result<()> {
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
