//! The `recorder` process: subscribes to every service of a graph and writes the MCAP log of
//! DESIGN §5. Samples are copied out of shared memory at once (the stages' buffers stay free)
//! into a bounded queue; a writer thread encodes and writes them and ends a chunk at least every
//! `--flush-ms`, so a crash loses about that much. Drops are counted, printed at exit and
//! written into the log's `recorder` metadata, never silent.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc::{sync_channel, RecvTimeoutError, TrySendError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use std::ops::ControlFlow;
use wire::log::{LogMessage, LogWriter};
use wire::services::monotonic_ns;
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

use wire::ChannelId;

/// Per service: received, dropped because the queue was full, and missed (a gap in seq: a
/// sample the recorder never saw).
#[derive(Default)]
struct Counters {
    received: [u64; ChannelId::ALL.len()],
    dropped: [u64; ChannelId::ALL.len()],
    missed: [u64; ChannelId::ALL.len()],
    last_seq: [u64; ChannelId::ALL.len()],
}

impl Counters {
    fn metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        for (i, s) in ChannelId::ALL.iter().map(|c| c.name()).enumerate() {
            m.insert(format!("{s}.received"), self.received[i].to_string());
            m.insert(format!("{s}.dropped"), self.dropped[i].to_string());
            m.insert(format!("{s}.missed"), self.missed[i].to_string());
        }
        m
    }

    fn any_lost(&self) -> bool {
        self.dropped.iter().chain(&self.missed).any(|&n| n > 0)
    }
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

    let (tx, rx) = sync_channel::<(u64, LogMessage)>(args.queue.max(1));
    let flush_every = Duration::from_millis(args.flush_ms.max(1));
    let writing = std::thread::spawn(move || -> Result<LogWriter> {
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
    });

    let mut counters = Counters::default();
    let mut push = |m: LogMessage| {
        let k = m.channel().index();
        let seq = m.stamp().seq;
        counters.received[k] += 1;
        if counters.last_seq[k] != 0 && seq > counters.last_seq[k] + 1 {
            counters.missed[k] += seq - counters.last_seq[k] - 1;
        }
        counters.last_seq[k] = counters.last_seq[k].max(seq);
        if let Err(TrySendError::Full(_)) = tx.try_send((monotonic_ns(), m)) {
            counters.dropped[k] += 1;
        }
    };
    // Until SIGINT or SIGTERM; the tick only keeps the wait short.
    let watched = tap.watch(Duration::from_millis(500), |messages| {
        messages.into_iter().for_each(&mut push);
        ControlFlow::Continue(())
    });
    drop(tx);
    let mut writer = writing
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))??;
    for m in &args.meta_at_exit {
        keep_file(&mut writer, m, false)?;
    }
    writer.metadata("recorder", counters.metadata())?;
    writer.finish()?;
    let line: Vec<String> = ChannelId::ALL
        .iter()
        .map(|c| (c.index(), c.name()))
        .map(|(i, s)| {
            format!(
                "{s} {} (dropped {}, missed {})",
                counters.received[i], counters.dropped[i], counters.missed[i]
            )
        })
        .collect();
    eprintln!(
        "recorder: {}{}",
        line.join(", "),
        if counters.any_lost() {
            " — MESSAGES LOST"
        } else {
            ""
        }
    );
    watched?;
    Ok(())
}
