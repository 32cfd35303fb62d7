//! `vantage mcap`: what a log holds, or a log cut short recovered.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;

#[derive(Subcommand)]
pub enum McapCommand {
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

pub fn mcap_info(path: &std::path::Path) -> Result<()> {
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

pub fn mcap(command: McapCommand) -> Result<()> {
    match command {
        McapCommand::Info { log } => mcap_info(&log)?,
        McapCommand::Recover { log, out } => {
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
    }
    Ok(())
}
