//! `vantage bench`: per-process figures over graph runs, the IPC hand-off, the segmenter on real frames.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use world::{Database, Scene};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    /// A stage alone on real data instead of the graph.
    #[command(subcommand)]
    stage: Option<BenchStage>,
    /// The hand-off of clouds of 10k … 1M points between two processes: iceoryx2 against
    /// serialise + Unix socket, in the same run.
    #[arg(long)]
    ipc: bool,
    /// Clouds per size for --ipc.
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// Logs of graph runs to measure (repeatable); without, the graph runs each built-in scene.
    #[arg(long)]
    log: Vec<PathBuf>,
    /// Write the figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// The Python that runs the live-view client (it needs `websockets` and
    /// `mcap-ros2-support`); each scene then runs a second time with `--live` and a client.
    #[arg(long, default_value = "python3")]
    live_client: String,
    /// The client it runs (a Foxglove WebSocket client that subscribes to every channel).
    #[arg(long, default_value = "scripts/foxglove_client.py")]
    live_script: PathBuf,
}

/// The Python for the live client, if it has what the client imports.
fn live_client(python: &str) -> Result<String, String> {
    let ok = std::process::Command::new(python)
        .args(["-c", "import websockets, mcap_ros2"])
        .output()
        .map_err(|e| format!("{python}: {e}"))?;
    if ok.status.success() {
        Ok(python.to_string())
    } else {
        Err(format!(
            "{python} lacks websockets or mcap-ros2-support (`{python} -m pip install websockets mcap-ros2-support`)"
        ))
    }
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

#[derive(Subcommand)]
pub enum BenchStage {
    /// The segmenter on labelled Kinect frames (OSD): target IoU per object and time per
    /// frame, Open3D's plane + DBSCAN beside it with --open3d.
    Segment(launcher::osd::SegmentBenchArgs),
    /// Cluttered frames composed from OSD's learn frames (objects of one set down beside
    /// another's, touching or millimetres apart) for `segment --split composite`.
    Compose(launcher::osd_compose::ComposeArgs),
}

/// `vantage run`s per cache state in the startup rows.
const STARTUP_REPEATS: usize = 3;

pub fn bench(args: BenchArgs) -> Result<()> {
    match &args.stage {
        Some(BenchStage::Segment(a)) => return launcher::osd::bench_segment(a),
        Some(BenchStage::Compose(a)) => return launcher::osd_compose::compose(a).map(|_| ()),
        None => {}
    }
    let json = if args.ipc {
        eprintln!(
            "sending {} clouds of each size through iceoryx2, then through a Unix socket …",
            args.count
        );
        let rows = launcher::bench::ipc_bench(args.count.max(1))?;
        print!("{}", launcher::bench::ipc_table(&rows));
        serde_json::to_string_pretty(&rows)?
    } else {
        let dir = std::env::temp_dir().join(format!("vantage-bench-runs-{}", std::process::id()));
        let mut startup = None;
        let mut live_paths = Vec::new();
        let mut plain_again = Vec::new();
        let (mut paced_live, mut paced_plain) = (Vec::new(), Vec::new());
        let paths = if args.log.is_empty() {
            std::fs::create_dir_all(&dir)?;
            eprintln!(
                "starting `vantage run` on scene1 {STARTUP_REPEATS}× without a cache, once building it, {STARTUP_REPEATS}× with it …"
            );
            startup = Some(launcher::bench::startup_bench(&dir, STARTUP_REPEATS)?);
            let graph = launcher::graph::Graph::builtin();
            let db = Database::builtin();
            let client = live_client(&args.live_client);
            if let Err(why) = &client {
                eprintln!("no live-view rows: {why}");
            }
            let mut paths = Vec::new();
            for name in world::BUILTIN_SCENES {
                let scene = Scene::resolve(name, &db)?;
                // Each scene plain, with the live view and a client twice, and plain again
                // (A B B A): a host whose speed drifts during the four runs slows both sides
                // alike. The graph's own rows are the first plain run's. Then the same four
                // with pr2sim pausing after each move (`PACED_SETTLE_MS`), as a robot that
                // moves between views leaves the bridge a gap to send the last observation in.
                let order: &[(bool, &str, u64)] = if client.is_ok() {
                    &[
                        (false, "", 0),
                        (true, "-live", 0),
                        (true, "-live2", 0),
                        (false, "-plain2", 0),
                        (false, "-paced", PACED_SETTLE_MS),
                        (true, "-paced-live", PACED_SETTLE_MS),
                        (true, "-paced-live2", PACED_SETTLE_MS),
                        (false, "-paced-plain2", PACED_SETTLE_MS),
                    ]
                } else {
                    &[(false, "", 0)]
                };
                for &(live, tag, settle_ms) in order {
                    let path = dir.join(format!("{name}{tag}.mcap"));
                    eprintln!(
                        "running the graph on {name}{}{} …",
                        if live { " with a live client" } else { "" },
                        if settle_ms > 0 {
                            format!(", {settle_ms} ms after each move")
                        } else {
                            String::new()
                        }
                    );
                    let graph = graph
                        .clone()
                        .with_robot_args(&["--settle-ms".to_string(), settle_ms.to_string()]);
                    let mut settings = launcher::graph::RunSettings::new(
                        format!("vantage-bench-{}", std::process::id()),
                        name,
                        &db,
                        &scene,
                        0,
                        graph.params.clone(),
                        Some(path.clone()),
                    );
                    // The cache the startup runs built: the stages as a user's second run has
                    // them.
                    settings.cache = cache::Location::Dir(dir.join("cache"));
                    let (graph, mut watcher) = match (live, &client) {
                        (true, Ok(python)) => {
                            let port = free_port()?;
                            let url = format!("ws://127.0.0.1:{port}");
                            let child = std::process::Command::new(python)
                                .arg(&args.live_script)
                                .arg(&url)
                                // Received, not decoded: Python's decoding of a cloud (a core
                                // for a while) is not what a viewer costs the robot.
                                .args(["--seconds", "600", "--decode", "none"])
                                .stdout(std::process::Stdio::null())
                                .stderr(std::process::Stdio::null())
                                .spawn()
                                .with_context(|| {
                                    format!("starting {}", args.live_script.display())
                                })?;
                            // Its imports done before the graph starts: the start of a
                            // client is not what is measured.
                            std::thread::sleep(std::time::Duration::from_millis(1500));
                            (
                                graph.clone().with_live(&format!("127.0.0.1:{port}")),
                                Some(child),
                            )
                        }
                        _ => (graph.clone(), None),
                    };
                    let ran = launcher::live::run_graph(
                        &graph,
                        &settings,
                        &db,
                        Some(&scene),
                        launcher::live::Limits::default(),
                        None,
                    );
                    if let Some(c) = watcher.as_mut() {
                        let _ = c.kill();
                        let _ = c.wait();
                    }
                    ran?;
                    match (live, settle_ms > 0, tag) {
                        (true, false, _) => live_paths.push(path),
                        (false, false, "") => paths.push(path),
                        (false, false, _) => plain_again.push(path),
                        (true, true, _) => paced_live.push(path),
                        (false, true, _) => paced_plain.push(path),
                    }
                }
            }
            paths
        } else {
            args.log.clone()
        };
        let logs = paths
            .iter()
            .map(|p| wire::log::read_log(p))
            .collect::<Result<Vec<_>, _>>()?;
        let b = launcher::bench::from_logs(&logs);
        print!("{}", launcher::bench::graph_table(&b));
        let read = |paths: &[std::path::PathBuf]| {
            paths
                .iter()
                .map(|p| wire::log::read_log(p))
                .collect::<Result<Vec<_>, _>>()
        };
        let live = if live_paths.is_empty() {
            None
        } else {
            // Both plain runs of each scene against both live ones.
            let plain = launcher::bench::from_logs(&read(&[paths.clone(), plain_again].concat())?);
            let l = launcher::bench::from_logs(&read(&live_paths)?);
            print!(
                "{}",
                launcher::bench::live_table(&plain, &l, "cycle after cycle")
            );
            Some((plain, l))
        };
        let paced = if paced_live.is_empty() {
            None
        } else {
            let plain = launcher::bench::from_logs(&read(&paced_plain)?);
            let l = launcher::bench::from_logs(&read(&paced_live)?);
            print!(
                "{}",
                launcher::bench::live_table(
                    &plain,
                    &l,
                    &format!("pr2sim waiting {PACED_SETTLE_MS} ms after each move")
                )
            );
            Some((plain, l))
        };
        if let Some(rows) = &startup {
            print!("{}", launcher::bench::startup_table(rows));
        }
        let dds = if args.log.is_empty() {
            dds_latency()
        } else {
            None
        };
        let _ = std::fs::remove_dir_all(&dir);
        serde_json::to_string_pretty(&serde_json::json!({
            "graph": b,
            "live": live.as_ref().map(live_json),
            "live_paced": paced.as_ref().map(live_json),
            "startup": startup,
            "dds": dds
        }))?
    };
    if let Some(path) = &args.json {
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// One live-view comparison as JSON: the runs without a client and with one, and the paired
/// ratio ([`launcher::bench::paired_ratio`]).
fn live_json(
    (without, with): &(launcher::bench::GraphBench, launcher::bench::GraphBench),
) -> serde_json::Value {
    serde_json::json!({
        "with": with,
        "without": without,
        "paired_ratio": launcher::bench::paired_ratio(without, with)
            .map(|(median, cycles)| serde_json::json!({ "median": median, "cycles": cycles })),
    })
}

/// How long pr2sim waits after each move in the paced live-view rows (ms): a fraction of the
/// seconds a PR2's base and torso take (the moves cost 2.6–9 s), enough for the bridge to send
/// an observation of a 640 × 480 scan before the next scan comes.
const PACED_SETTLE_MS: u64 = 200;

/// Points of the DDS rows' scan (issue #19's goal: a 300k-point scan), and how many are sent.
const DDS_POINTS: usize = 300_000;
const DDS_SCANS: usize = 25;

/// The DDS rows: `dds_latency` (the bridge crate's; the launcher speaks no DDS) sends 300k-point
/// PointCloud2s through the bridge's writer to a reader in another process, once with ROS 2's
/// default discovery (the reader advertises every interface: Ethernet-MTU datagrams) and once
/// with `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` on both ends (loopback-sized datagrams). Their
/// figures as it printed them, or `None` (and why) when it is missing or fails.
fn dds_latency() -> Option<serde_json::Value> {
    let program = launcher::graph::find_binary("dds_latency");
    let mut rows = serde_json::Map::new();
    for (key, range) in [("subnet", "SUBNET"), ("localhost", "LOCALHOST")] {
        eprintln!(
            "sending {DDS_SCANS} scans of {DDS_POINTS} points over DDS to another process \
             (discovery range {range}) …"
        );
        let out = std::process::Command::new(&program)
            .args(["--points", &DDS_POINTS.to_string()])
            .args(["--count", &DDS_SCANS.to_string(), "--json"])
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", range)
            .stderr(std::process::Stdio::inherit())
            .output();
        let parsed = match out {
            Ok(o) if o.status.success() => {
                serde_json::from_slice::<serde_json::Value>(&o.stdout).map_err(|e| e.to_string())
            }
            Ok(o) => Err(format!("it ended with {}", o.status)),
            Err(e) => Err(e.to_string()),
        };
        match parsed {
            Ok(v) => {
                let ms = |k: &str| v[k].as_f64().map_or("-".to_string(), |x| format!("{x:.1}"));
                println!(
                    "DDS, a {DDS_POINTS}-point scan from the bridge's writer to a reader in another \
                     process, discovery {range} ({} of {} received): p50 {} ms, p90 {} ms, \
                     max {} ms (goal p50 < 20 ms)",
                    v["received"],
                    v["sent"],
                    ms("p50_ms"),
                    ms("p90_ms"),
                    ms("max_ms")
                );
                rows.insert(key.into(), v);
            }
            Err(why) => eprintln!("no DDS row ({range}): {} failed: {why}", program.display()),
        }
    }
    (!rows.is_empty()).then_some(serde_json::Value::Object(rows))
}
