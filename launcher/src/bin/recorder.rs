//! The `recorder` process: subscribes to every service of a graph and writes the MCAP log of
//! DESIGN §5. Samples are copied out of shared memory at once (the stages' buffers stay free)
//! into a bounded queue; a writer thread encodes and writes them and ends a chunk at least every
//! `--flush-ms`, so a crash loses about that much. Drops are counted, printed at exit and
//! written into the log's `recorder` metadata, never silent.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use wire::log::LogWriter;
use wire::tap::relay;
use wire::{Services, Tap};

#[derive(Parser)]
#[command(about = "Records every service of a graph into an MCAP log")]
struct Args {
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// The log to write.
    #[arg(long)]
    out: PathBuf,
    /// The database's class names, comma-separated, in order: they name classes in the log.
    #[arg(long, default_value = "", value_delimiter = ',')]
    class_names: Vec<String>,
    /// NAME=FILE: a text file (the graph, a stage's parameters) to keep as metadata NAME.
    #[arg(long = "meta", value_name = "NAME=FILE")]
    meta: Vec<String>,
    /// NAME=FILE: a text file read when the recorder stops (if it exists then), kept as
    /// metadata NAME: the launcher leaves each process's CPU time and memory there.
    #[arg(long = "meta-at-exit", value_name = "NAME=FILE")]
    meta_at_exit: Vec<String>,
    /// End the open chunk at least this often (ms): a crash loses at most about this much.
    #[arg(long, default_value_t = 1000)]
    flush_ms: u64,
    /// Messages held between receiving and writing; more are dropped and counted.
    #[arg(long, default_value_t = 32)]
    queue: usize,
}

fn main() -> ExitCode {
    wire::stage::exit_code("recorder", run(Args::parse()))
}

/// `path`, or the first of `STEM.1.mcap`, `STEM.2.mcap`, … that does not exist: a log is never
/// overwritten.
fn free_path(path: &std::path::Path) -> PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path.with_extension("");
    (1..)
        .map(|k| PathBuf::from(format!("{}.{k}.mcap", stem.display())))
        .find(|p| !p.exists())
        .expect("some number is free")
}

/// Keeps the text file of a `NAME=FILE` argument as metadata NAME (`path`, `toml`); a file
/// that is not there is an error only when `required`.
fn keep_file(writer: &mut LogWriter, arg: &str, required: bool) -> Result<()> {
    let (name, file) = arg
        .split_once('=')
        .with_context(|| format!("{arg}: expected NAME=FILE"))?;
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(_) if !required => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("metadata {name}: reading {file}")),
    };
    writer.metadata(
        name,
        [
            ("path".to_string(), file.to_string()),
            ("toml".to_string(), text),
        ]
        .into(),
    )?;
    Ok(())
}

fn run(args: Args) -> Result<()> {
    // The node first, and its termination handling: from here on SIGINT and SIGTERM end the
    // recording with a whole file.
    let services = Services::new(&args.prefix)?;
    let _ = services.node.wait(Duration::ZERO);
    let names = args
        .class_names
        .iter()
        .filter(|n| !n.is_empty())
        .cloned()
        .collect();
    let out = free_path(&args.out);
    if out != args.out {
        // A recorder restarted after a crash: the cut log stays for `vantage mcap recover`.
        eprintln!(
            "recorder: {} exists; recording to {}",
            args.out.display(),
            out.display()
        );
    }
    let mut writer = LogWriter::create(&out, names)?;
    for m in &args.meta {
        keep_file(&mut writer, m, true)?;
    }
    writer.flush()?;

    let tap = Tap::open(&services)?;
    let flush_every = Duration::from_millis(args.flush_ms.max(1));
    // Until SIGINT or SIGTERM; the tick only keeps the wait short.
    let relayed = relay(
        &tap,
        args.queue,
        Duration::from_millis(500),
        move |rx| -> Result<LogWriter> {
            let mut last_flush = Instant::now();
            loop {
                match rx.recv_timeout(flush_every) {
                    Ok((t, m)) => writer.write(&m, t)?,
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return Ok(writer),
                }
                if last_flush.elapsed() >= flush_every {
                    writer.flush()?;
                    last_flush = Instant::now();
                }
            }
        },
    );
    let mut writer = relayed
        .worker
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))??;
    for m in &args.meta_at_exit {
        keep_file(&mut writer, m, false)?;
    }
    writer.metadata("recorder", relayed.counts.metadata())?;
    writer.finish()?;
    eprintln!("recorder: {}", relayed.counts.line());
    relayed.watched?;
    Ok(())
}
