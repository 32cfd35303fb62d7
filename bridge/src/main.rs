//! The `bridge` process: the graph's channels served live to Foxglove (`vantage run|soak
//! --live`). It reads every channel as the recorder does and writes none; the stages know
//! nothing of it.

use std::process::ExitCode;
use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;

use anyhow::{Context as _, Result};
use clap::Parser;
use wire::tap::relay;
use wire::{Services, Tap};

#[derive(Parser)]
#[command(about = "Serves the graph's channels live over the Foxglove WebSocket protocol")]
struct Args {
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// HOST:PORT to serve on (port 0: any free one, printed).
    #[arg(long, default_value = "127.0.0.1:8765")]
    live: String,
    /// The database's class names, comma-separated, in order (they name classes in markers).
    #[arg(long, default_value = "", value_delimiter = ',')]
    class_names: Vec<String>,
    /// Messages held between the graph and the server; more are dropped and counted.
    #[arg(long, default_value_t = 64)]
    queue: usize,
}

fn main() -> ExitCode {
    wire::stage::exit_code("bridge", run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    let services = Services::new(&args.prefix)?;
    let _ = services.node.wait(Duration::ZERO);
    let (host, port) = args
        .live
        .rsplit_once(':')
        .and_then(|(h, p)| Some((h.trim_matches(['[', ']']), p.parse::<u16>().ok()?)))
        .with_context(|| format!("--live {:?}: expected HOST:PORT", args.live))?;
    let names = args
        .class_names
        .into_iter()
        .filter(|n| !n.is_empty())
        .collect();
    let mut live = bridge::Live::start(host, port, names)?;
    println!(
        "bridge: serving the live view on ws://{host}:{} (Foxglove: open a connection to it)",
        live.port()
    );
    let tap = Tap::open(&services)?;
    let relayed = relay(&tap, args.queue, Duration::from_millis(500), move |rx| {
        loop {
            match rx.recv_timeout(Duration::from_millis(500)) {
                Ok((t, m)) => live.publish(&m, t),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        let clients = live.clients();
        live.stop();
        clients
    });
    let clients = relayed
        .worker
        .map_err(|_| anyhow::anyhow!("the server thread panicked"))?;
    eprintln!(
        "bridge: {} ({clients} client(s) at the end)",
        relayed.counts.line()
    );
    relayed.watched?;
    Ok(())
}
