//! `vantage`: the one command of the project. Each subcommand lives in `cli/` with its own
//! arguments; this file only names them and reports an error's chain of causes.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cli;
use cli::bench::BenchArgs;
use cli::eval::EvalArgs;
use cli::mcap::McapCommand;
use cli::optimal::OptimalArgs;
use cli::replay::ReplayArgs;
use cli::report::ReportArgs;
use cli::run::RunArgs;
use cli::scan::ScanArgs;
use cli::scene::SceneCommand;
use cli::soak::SoakArgs;

#[derive(Parser)]
#[command(
    name = "vantage",
    version,
    about = "Where to look next before grasping an occluded object"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the main job: the graph of processes (pr2sim, segmenter, registrar, belief,
    /// planner, recorder) on a scene (built in: scene1) until the robot grasps or gives up.
    Run(RunArgs),
    /// Scenes: make random ones, or show what the robot sees of one.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Simulate one depth scan and write it as PCD or PLY.
    Scan(ScanArgs),
    /// Run scenes in closed loop in this process (no IPC), the policies side by side.
    Eval(EvalArgs),
    /// Start one stage alone on the inputs a log recorded, in lockstep; with --diff, compare
    /// its outputs with the recorded ones (exit 1 when they differ).
    Replay(ReplayArgs),
    /// Per-process latency, CPU and memory over graph runs (the built-in scenes, or --log),
    /// the decision cycle; with --ipc the hand-off of clouds, iceoryx2 against a socket.
    Bench(BenchArgs),
    /// The receiving process of `bench --ipc` (started by it).
    #[command(hide = true)]
    BenchPeer {
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        socket: PathBuf,
        #[arg(long)]
        count: usize,
    },
    /// Greedy against the optimal policy (exhaustive search) on small random instances, beside
    /// the bound of the paper's §IV-C.
    Optimal(OptimalArgs),
    /// The graph free-running (pr2sim scanning at --rate) for --duration: scans lost, the
    /// decision cycle and each process's memory, per window.
    Soak(SoakArgs),
    /// Plots and an index.html of a run (summary JSON or MCAP log) or a batch (eval --json).
    Report(ReportArgs),
    /// One real view (a PCD or PLY cloud, in its sensor's frame) through the stages: segments,
    /// registrations, hypotheses and the next view, as files.
    Perceive(launcher::perceive::PerceiveArgs),
    /// MCAP logs: what one holds, or recover one cut short.
    #[command(subcommand)]
    Mcap(McapCommand),
    /// The cache of derived data (templates, class models, planner views): build it, or say
    /// what it holds. Where: $VANTAGE_CACHE (or `off`), else ~/.cache/vantage.
    #[command(subcommand)]
    Db(cli::db::DbCommand),
}

fn main() -> std::process::ExitCode {
    // `vantage eval | head` ends quietly when the reader goes, as Unix tools do, not with a
    // panic at the next print (Rust ignores SIGPIPE, so each write fails instead). The graph's
    // processes die with it (PR_SET_PDEATHSIG) and a cut log is recoverable.
    // SAFETY: called first, before any thread exists; it only sets this signal's disposition.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    // Errors are for the user: the chain of causes, without a backtrace.
    match execute(Cli::parse().command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Run(args) => cli::run::run(args)?,
        Command::Scene(command) => cli::scene::scene(command)?,
        Command::Eval(args) => cli::eval::eval(args)?,
        Command::Perceive(args) => launcher::perceive::perceive(&args)?,
        Command::Report(args) => cli::report::report(args)?,
        Command::Optimal(args) => cli::optimal::optimal(args)?,
        Command::Soak(args) => cli::soak::soak(args)?,
        Command::Replay(args) => cli::replay::replay(args)?,
        Command::Bench(args) => cli::bench::bench(args)?,
        Command::BenchPeer {
            prefix,
            socket,
            count,
        } => launcher::bench::ipc_peer(&prefix, &socket, count)?,
        Command::Mcap(command) => cli::mcap::mcap(command)?,
        Command::Db(command) => cli::db::db(command)?,
        Command::Scan(args) => cli::scan::scan(args)?,
    }
    Ok(())
}
