//! `vantage report`: plots and pages of a run or a batch.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct ReportArgs {
    /// `vantage run --summary` JSON, `vantage eval --json` JSON, or a log `vantage run` recorded.
    input: PathBuf,
    /// Folder to write the PNGs and index.html into (made if missing).
    #[arg(long)]
    out: PathBuf,
    /// The database the runs used (`builtin` or a manifest), for the objects on the maps.
    #[arg(long, default_value = "builtin")]
    db: String,
}

pub fn report(args: ReportArgs) -> Result<()> {
    let runs = launcher::report::load_runs(&args.input)?;
    let db = launcher::open::database(&args.db)
        .map_err(|e| eprintln!("the maps have no objects: {e:#}"))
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
