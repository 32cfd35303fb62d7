//! `vantage replay`: one stage alone on a log's inputs, its outputs compared.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

#[derive(Args)]
pub struct ReplayArgs {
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
    /// `builtin` or a database manifest (default: the one the log recorded, by its absolute
    /// path); refused when its content differs from the recorded one.
    #[arg(long)]
    db: Option<String>,
    /// Write the replayed outputs here (MCAP).
    #[arg(long)]
    out: Option<PathBuf>,
    /// How long one observation's output may take (s).
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
}

pub fn replay(args: ReplayArgs) -> Result<()> {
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
        db: args.db.clone(),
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
