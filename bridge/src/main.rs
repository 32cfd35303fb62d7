//! The `bridge` process: the graph's channels served live to Foxglove (`vantage run|soak
//! --live`) and published as ROS 2 topics over DDS (`--ros2`). It reads every channel as the
//! recorder does and writes none; the stages know nothing of it.

use std::process::ExitCode;
use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;

use anyhow::{Context as _, Result};
use clap::Parser;
use wire::tap::relay;
use wire::{Services, Tap};

#[derive(Parser)]
#[command(about = "The graph's channels live to Foxglove (WebSocket) and to ROS 2 (DDS)")]
struct Args {
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// Serve the Foxglove WebSocket protocol on HOST:PORT (port 0: any free one, printed).
    #[arg(long)]
    live: Option<String>,
    /// Publish every channel as a ROS 2 topic over DDS, on the domain ROS_DOMAIN_ID names.
    #[arg(long)]
    ros2: bool,
    /// The database's class names, comma-separated, in order (they name classes in markers).
    #[arg(long, default_value = "", value_delimiter = ',')]
    class_names: Vec<String>,
    /// Messages held between the graph and the sinks; more are dropped and counted.
    #[arg(long, default_value_t = 64)]
    queue: usize,
}

/// How much lower than the stages the bridge runs (nice(2) increment): a bystander, it takes
/// the CPU the stages leave, so that a viewer never lengthens the decision cycle on a busy
/// robot PC; its bounded queues absorb the wait.
const YIELD_TO_STAGES: i32 = 10;

fn main() -> ExitCode {
    // Before any thread is made (the WebSocket server's, DDS's): on Linux a thread's niceness is
    // its own, and threads inherit their creator's.
    // SAFETY: nice(2) changes only this process's scheduling priority.
    unsafe { libc::nice(YIELD_TO_STAGES) };
    wire::stage::exit_code("bridge", run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    anyhow::ensure!(
        args.live.is_some() || args.ros2,
        "nothing to bridge: give --live HOST:PORT, --ros2, or both"
    );
    let services = Services::new(&args.prefix)?;
    let _ = services.node.wait(Duration::ZERO);
    let live = match &args.live {
        Some(addr) => {
            let (host, port) = addr
                .rsplit_once(':')
                .and_then(|(h, p)| Some((h.trim_matches(['[', ']']), p.parse::<u16>().ok()?)))
                .with_context(|| format!("--live {addr:?}: expected HOST:PORT"))?;
            let live = bridge::Live::start(host, port)?;
            println!(
                "bridge: serving the live view on ws://{host}:{} (Foxglove: open a connection to it)",
                live.port()
            );
            Some(live)
        }
        None => None,
    };
    let ros2 = if args.ros2 {
        let out = bridge::ros2::Ros2Out::start(bridge::ros2::domain_from_env()?)?;
        println!(
            "bridge: publishing every channel as ROS 2 topics (rt/vantage/…) on DDS domain {}",
            out.domain
        );
        Some(out)
    } else {
        None
    };
    let names = args
        .class_names
        .into_iter()
        .filter(|n| !n.is_empty())
        .collect();
    // DDS takes each message at once and whole (other ROS 2 nodes may act on a scan; the
    // bridge does not know its readers). The live view alone waits for each observation's
    // command, the samples waiting in shared memory too instead of being copied out as the
    // stages start on them, and then copies a cloud's points only if a client subscribes to it.
    let tap = Tap::open(&services)?;
    let tap = match (&live, &ros2) {
        (Some(live), None) => tap
            .holding_until_command(bridge::LIVE_HOLD_AT_MOST)
            .copying_clouds_while(live.clouds_wanted()),
        _ => tap,
    };
    let mut bridge = bridge::Bridge::new(names, live, ros2);
    let relayed = relay(&tap, args.queue, Duration::from_millis(500), move |rx| {
        loop {
            match rx.recv_timeout(bridge.wait_at_most(Duration::from_millis(500))) {
                Ok((t, m)) => bridge.publish(m, t),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            bridge.flush_if_due();
        }
        bridge.flush();
        let clients = bridge.live.as_ref().map_or(0, |l| l.clients());
        let failed = bridge.ros2.as_ref().map_or(0, |r| r.failed);
        if let Some(l) = bridge.live.take() {
            l.stop();
        }
        (clients, failed)
    });
    let (clients, failed) = relayed
        .worker
        .map_err(|_| anyhow::anyhow!("the bridge's thread panicked"))?;
    eprintln!(
        "bridge: {} ({clients} live client(s) at the end, {failed} DDS writes dropped)",
        relayed.counts.line()
    );
    relayed.watched?;
    Ok(())
}
