//! `vantage bench`: per-stage latency of graph runs (from their logs: the time from a stage's
//! input being published to its output being published), the decision cycle (scan published →
//! command published), each process's CPU time and peak memory; and with `--ipc`, the hand-off
//! of clouds between two processes through iceoryx2 against a copy through a Unix socket.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use cloud::Point;
use serde::Serialize;
use wire::log::Log;
use wire::messages::{ScanHeader, Stamp, WirePoint};
use wire::services::monotonic_ns;
use wire::{Inbox, Outbox, ServiceSpec, Services};

use crate::supervisor::Usage;

/// p50, p90, p99 and max of a sample, in its unit.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Percentiles {
    pub n: usize,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub max: f64,
}

impl Percentiles {
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        // Nearest rank: the smallest value with at least q of the sample at or below it.
        let at = |q: f64| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            let rank = (q * v.len() as f64).ceil() as usize;
            v[rank.clamp(1, v.len()) - 1]
        };
        Self {
            n: v.len(),
            p50: at(0.5),
            p90: at(0.9),
            p99: at(0.99),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The stages of a graph (pr2sim aside), each with the channel whose messages are its steps
/// (timed from there) and the one it writes.
fn stages() -> impl Iterator<Item = (&'static str, &'static str, &'static str)> {
    wire::EDGES
        .iter()
        .filter(|e| e.node != "pr2sim")
        .map(|e| (e.node, e.reads[0].name(), e.writes.name()))
}

#[derive(Clone, Debug, Serialize)]
pub struct StageRow {
    pub stage: String,
    /// Input published → output published (ms).
    pub latency_ms: Percentiles,
    /// Over the runs' processes: CPU time summed (s), peak memory the largest (MiB).
    pub cpu_s: Option<f64>,
    pub peak_mib: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct GraphBench {
    pub logs: usize,
    pub observations: usize,
    pub stages: Vec<StageRow>,
    /// Scan published → command published (ms).
    pub decision_cycle_ms: Percentiles,
    /// The slowest decision cycles, slowest first, each with its stages' latencies: where a
    /// tail comes from.
    pub slowest: Vec<SlowCycle>,
    /// The other processes (pr2sim, recorder): CPU and memory.
    pub others: Vec<(String, Usage)>,
    /// Every decision cycle: (run, seq, ms), in log order; runs of the same scenes pair up
    /// cycle for cycle (the same seed gives the same decisions).
    #[serde(skip)]
    pub cycles: Vec<(String, u64, f64)>,
}

/// How many of the slowest cycles the table breaks down.
const SLOWEST_SHOWN: usize = 5;

/// One decision cycle taken apart.
#[derive(Clone, Debug, Serialize)]
pub struct SlowCycle {
    /// The scene of its run (from the log's `run` metadata), or the log's number.
    pub run: String,
    pub seq: u64,
    pub cycle_ms: f64,
    /// Each stage's latency in this cycle (ms), in graph order; NaN where the log lacks it.
    pub stage_ms: Vec<f64>,
}

/// The scene a log's run was on (its `run` metadata), else `log N`.
fn run_name(log: &Log, index: usize) -> String {
    crate::live::RunInfo::of_log(log, Path::new(""))
        .map(|run| run.scene)
        .unwrap_or_else(|_| format!("log {index}"))
}

fn publish_times(log: &Log) -> BTreeMap<(&'static str, u64), u64> {
    log.messages
        .iter()
        .map(|(_, m)| ((m.service(), m.stamp().seq), m.stamp().publish_ns))
        .collect()
}

fn usage_of(log: &Log) -> BTreeMap<String, Usage> {
    log.metadata
        .get("usage")
        .and_then(|m| m.get("toml"))
        .and_then(|t| toml::from_str(t).ok())
        .unwrap_or_default()
}

/// Latencies and usage over the given logs.
pub fn from_logs(logs: &[Log]) -> GraphBench {
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); stages().count()];
    let mut cycle = Vec::new();
    let mut slowest = Vec::new();
    let mut cycles = Vec::new();
    let mut usage: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    let mut observations = 0;
    for (index, log) in logs.iter().enumerate() {
        let t = publish_times(log);
        let run = run_name(log, index);
        let ms = |a: Option<&u64>, b: Option<&u64>| match (a, b) {
            (Some(&a), Some(&b)) if b >= a && a > 0 => Some((b - a) as f64 / 1e6),
            _ => None,
        };
        for seq in log.of("scan").map(|m| m.stamp().seq) {
            observations += 1;
            let mut stage_ms = Vec::new();
            for (k, (_, input, output)) in stages().enumerate() {
                let x = ms(t.get(&(input, seq)), t.get(&(output, seq)));
                if let Some(x) = x {
                    per_stage[k].push(x);
                }
                stage_ms.push(x.unwrap_or(f64::NAN));
            }
            if let Some(x) = ms(t.get(&("scan", seq)), t.get(&("command", seq))) {
                cycle.push(x);
                cycles.push((run.clone(), seq, x));
                slowest.push(SlowCycle {
                    run: run.clone(),
                    seq,
                    cycle_ms: x,
                    stage_ms,
                });
            }
        }
        for (name, u) in usage_of(log) {
            let e = usage.entry(name).or_default();
            e.0 += u.cpu_s;
            e.1 = e.1.max(u.peak_mib);
        }
    }
    let rows = stages()
        .zip(&per_stage)
        .map(|((name, _, _), v)| StageRow {
            stage: name.to_string(),
            latency_ms: Percentiles::of(v),
            cpu_s: usage.get(name).map(|u| u.0),
            peak_mib: usage.get(name).map(|u| u.1),
        })
        .collect();
    let others = usage
        .iter()
        .filter(|(n, _)| !stages().any(|(s, _, _)| s == n.as_str()))
        .map(|(n, u)| {
            (
                n.clone(),
                Usage {
                    cpu_s: u.0,
                    peak_mib: u.1,
                    // A log keeps the peak, not the memory at one moment.
                    rss_mib: f64::NAN,
                },
            )
        })
        .collect();
    slowest.sort_by(|a, b| b.cycle_ms.total_cmp(&a.cycle_ms));
    slowest.truncate(SLOWEST_SHOWN);
    GraphBench {
        logs: logs.len(),
        observations,
        stages: rows,
        decision_cycle_ms: Percentiles::of(&cycle),
        slowest,
        others,
        cycles,
    }
}

/// Cycle for cycle, `with` against `without` (runs of the same scenes): per cycle the mean
/// over `with`'s runs of it over the mean over `without`'s, and the median of those ratios (the
/// p50 by nearest rank, as every figure here) with the number of cycles paired. A p50 of a few
/// dozen cycles falls between the cheap follow-up views and the first ones, where a few
/// milliseconds of the host move it; the paired ratio compares each cycle with itself.
pub fn paired_ratio(without: &GraphBench, with: &GraphBench) -> Option<(f64, usize)> {
    fn means(b: &GraphBench) -> BTreeMap<(&str, u64), f64> {
        let mut sums: BTreeMap<(&str, u64), (f64, usize)> = BTreeMap::new();
        for (run, seq, ms) in &b.cycles {
            let e = sums.entry((run.as_str(), *seq)).or_default();
            e.0 += ms;
            e.1 += 1;
        }
        sums.into_iter()
            .map(|(k, (sum, n))| (k, sum / n as f64))
            .collect()
    }
    let (a, b) = (means(without), means(with));
    let ratios: Vec<f64> = a
        .iter()
        .filter_map(|(k, &x)| b.get(k).map(|&y| y / x))
        .collect();
    let p = Percentiles::of(&ratios);
    (p.n > 0).then_some((p.p50, p.n))
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// The decision cycle without and with a live-view client, side by side (the same scenes, each
/// run plain, live, live, plain by `vantage bench`; `how` the robot paced them), and the
/// bridge's cost.
pub fn live_table(plain: &GraphBench, live: &GraphBench, how: &str) -> String {
    let (a, b) = (&plain.decision_cycle_ms, &live.decision_cycle_ms);
    let bridge = live.others.iter().find(|(n, _)| n == "bridge");
    format!(
        "live view (a Foxglove client subscribed to every channel), decision cycle, {how}:\n\
         {:<18} {:>4} {:>9} {:>9} {:>9}\n\
         {:<18} {:>4} {:>9.1} {:>9.1} {:>9.1}\n\
         {:<18} {:>4} {:>9.1} {:>9.1} {:>9.1}\n\
         p50 with / without: {:.3} (goal ≤ 1.05); cycle for cycle, the median of with / without: {}{}\n",
        "",
        "n",
        "p50 ms",
        "p90 ms",
        "p99 ms",
        "without",
        a.n,
        a.p50,
        a.p90,
        a.p99,
        "with a client",
        b.n,
        b.p50,
        b.p90,
        b.p99,
        b.p50 / a.p50,
        paired_ratio(plain, live).map_or("-".into(), |(r, n)| format!("{r:.3} over {n} cycles")),
        bridge.map_or(String::new(), |(_, u)| format!(
            "; bridge {:.2} CPU s, peak {:.0} MiB",
            u.cpu_s, u.peak_mib
        ))
    )
}

pub fn graph_table(b: &GraphBench) -> String {
    let mut s = format!(
        "{} logs, {} observations; latency = input published → output published\n\
         {:<16} {:>4} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        b.logs,
        b.observations,
        "process",
        "n",
        "p50 ms",
        "p90 ms",
        "p99 ms",
        "max ms",
        "CPU s",
        "peak MiB"
    );
    let row = |name: &str, p: &Percentiles, cpu: Option<f64>, mem: Option<f64>| {
        format!(
            "{name:<16} {:>4} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9} {:>9}\n",
            p.n,
            p.p50,
            p.p90,
            p.p99,
            p.max,
            opt(cpu, 2),
            opt(mem, 0)
        )
    };
    for r in &b.stages {
        s += &row(&r.stage, &r.latency_ms, r.cpu_s, r.peak_mib);
    }
    for (name, u) in &b.others {
        s += &format!(
            "{name:<16} {:>4} {:>9} {:>9} {:>9} {:>9} {:>9.2} {:>9.0}\n",
            "", "", "", "", "", u.cpu_s, u.peak_mib
        );
    }
    s += &row("decision cycle", &b.decision_cycle_ms, None, None);
    s += &format!(
        "decision cycle p50 {:.1} ms (goal < 250 ms); CPU time is over each process's life, \
         startup (reading the cache of derived data) included\n",
        b.decision_cycle_ms.p50
    );
    s += &slowest_table(b);
    s
}

/// The slowest cycles, each stage's share of it; "between" is the rest (hand-offs, waiting).
fn slowest_table(b: &GraphBench) -> String {
    if b.slowest.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "slowest decision cycles (ms):\n{:<14} {:>4} {:>7}",
        "run", "seq", "cycle"
    );
    for r in &b.stages {
        s += &format!(" {:>10}", r.stage);
    }
    s += &format!(" {:>8}\n", "between");
    for c in &b.slowest {
        s += &format!("{:<14} {:>4} {:>7.1}", c.run, c.seq, c.cycle_ms);
        for x in &c.stage_ms {
            s += &format!(" {x:>10.1}");
        }
        let staged: f64 = c.stage_ms.iter().filter(|x| x.is_finite()).sum();
        s += &format!(" {:>8.1}\n", c.cycle_ms - staged);
    }
    s
}

/// The service the IPC benchmark sends clouds on: one subscriber, room for the largest cloud.
pub const BENCH_CLOUD: ServiceSpec = ServiceSpec {
    name: "bench_cloud",
    initial_slice_len: 1 << 20,
    max_subscribers: 1,
    buffer: 2,
};

pub const IPC_SIZES: [usize; 4] = [10_000, 100_000, 300_000, 1_000_000];

#[derive(Clone, Debug, Serialize)]
pub struct IpcRow {
    pub points: usize,
    /// Publish → received, the payload written before and read after (µs).
    pub iceoryx2_us: Percentiles,
    /// Serialise → write to a Unix socket → read → deserialise (µs).
    pub socket_us: Percentiles,
    /// Socket p50 / iceoryx2 p50.
    pub speedup_p50: f64,
}

fn cloud(n: usize, k: usize) -> Vec<Point> {
    (0..n)
        .map(|i| Point::new(i as f32 * 1e-6, k as f32, 0.75))
        .collect()
}

fn checksum(points: &[Point]) -> f64 {
    points.iter().map(|p| f64::from(p.x + p.y + p.z)).sum()
}

/// One line the peer prints per received cloud.
fn peer_line(transport: &str, points: usize, ns: u64, sum: f64) -> String {
    format!("{transport} {points} {ns} {sum}")
}

/// The receiving side (`vantage bench-peer`): `count` clouds on iceoryx2, then `count` per size
/// on the socket; one line per cloud on stdout.
pub fn ipc_peer(prefix: &str, socket: &Path, count: usize) -> Result<()> {
    let services = Services::new(prefix)?;
    let inbox = Inbox::<WirePoint, ScanHeader>::open(&services, &BENCH_CLOUD)?;
    let total = count * IPC_SIZES.len();
    let mut out = std::io::stdout().lock();
    let mut got = 0;
    while got < total {
        let Some(s) = inbox.next(Duration::from_secs(30))? else {
            bail!("no cloud within 30 s ({got} of {total})");
        };
        let received = monotonic_ns();
        let sent = s.user_header().stamp.publish_ns;
        // Read every point after the hand-off, in place.
        let sum = checksum(wire::messages::as_points(s.payload()));
        writeln!(
            out,
            "{}",
            peer_line("iceoryx2", s.payload().len(), received - sent, sum)
        )?;
        got += 1;
    }
    let mut stream = UnixStream::connect(socket)
        .with_context(|| format!("connecting to {}", socket.display()))?;
    let mut head = [0u8; 16];
    for _ in 0..total {
        stream.read_exact(&mut head)?;
        let started = u64::from_le_bytes(head[..8].try_into().expect("8 bytes"));
        let len = u64::from_le_bytes(head[8..].try_into().expect("8 bytes")) as usize;
        let mut bytes = vec![0u8; len * 12];
        stream.read_exact(&mut bytes)?;
        let points: Vec<Point> = bytes
            .chunks_exact(12)
            .map(|b| {
                let f = |i: usize| f32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
                Point::new(f(0), f(4), f(8))
            })
            .collect();
        let done = monotonic_ns();
        writeln!(
            out,
            "{}",
            peer_line("socket", len, done - started, checksum(&points))
        )?;
    }
    Ok(())
}

/// The sending side: spawns the peer (this binary, `bench-peer`), sends `count` clouds of each
/// size through iceoryx2, then the same payloads through a Unix socket.
pub fn ipc_bench(count: usize) -> Result<Vec<IpcRow>> {
    let prefix = format!("vantage-bench-{}", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir)?;
    let socket = dir.join("cloud.sock");
    let listener = UnixListener::bind(&socket)?;
    let services = Services::new(&prefix)?;
    let outbox = Outbox::<WirePoint, ScanHeader>::open(&services, &BENCH_CLOUD)?;
    let me = std::env::current_exe()?;
    let child = Command::new(me)
        .args(["bench-peer", "--prefix", &prefix, "--socket"])
        .arg(&socket)
        .args(["--count", &count.to_string()])
        .stdout(Stdio::piped())
        .spawn()?;
    let mut child = wire::stage::ChildGuard(child);
    let started = Instant::now();
    while outbox.subscribers() == 0 {
        if started.elapsed() > Duration::from_secs(30) {
            bail!("the benchmark's peer did not subscribe");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let bar = crate::progress::counting((2 * count * IPC_SIZES.len()) as u64, "hand-offs", true);
    let clouds: Vec<Vec<Point>> = IPC_SIZES.iter().map(|&n| cloud(n, 1)).collect();
    // Summed before the clouds go: work on the sender's core right after a send delays the
    // receiver's wake-up whenever the scheduler puts both on that core (measured: a 1M-point
    // checksum there made the hand-off's p50 70 µs and its p99 1.5 ms).
    let sums: Vec<f64> = clouds.iter().map(|c| checksum(c)).collect();
    let mut expected: Vec<(usize, f64)> = Vec::new();
    for (c, &sum) in clouds.iter().zip(&sums) {
        for _ in 0..count {
            // Written into shared memory before the send; the clock starts in `send`.
            outbox.send(
                ScanHeader {
                    stamp: Stamp::new(0, 0),
                    ..Default::default()
                },
                c.len(),
                |i| WirePoint(c[i]),
            )?;
            expected.push((c.len(), sum));
            // The receiver is idle when the next cloud comes, as in the pipeline.
            std::thread::sleep(Duration::from_millis(5));
            bar.inc(1);
        }
    }
    let (mut stream, _) = listener.accept()?;
    for c in &clouds {
        for _ in 0..count {
            let t0 = monotonic_ns();
            let mut bytes = Vec::with_capacity(16 + c.len() * 12);
            bytes.extend_from_slice(&t0.to_le_bytes());
            bytes.extend_from_slice(&(c.len() as u64).to_le_bytes());
            for p in c {
                for v in [p.x, p.y, p.z] {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
            stream.write_all(&bytes)?;
            std::thread::sleep(Duration::from_millis(5));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let mut text = String::new();
    child
        .0
        .stdout
        .take()
        .context("the peer's stdout")?
        .read_to_string(&mut text)?;
    let status = child.0.wait()?;
    let _ = std::fs::remove_dir_all(&dir);
    if !status.success() {
        bail!("the benchmark's peer failed ({status})");
    }
    let mut times: BTreeMap<(String, usize), Vec<f64>> = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let [transport, n, ns, sum] = f[..] else {
            bail!("the peer said {line:?}");
        };
        let n: usize = n.parse()?;
        let sum: f64 = sum.parse()?;
        let want = expected[i % expected.len()];
        if n != want.0 || (sum - want.1).abs() > 1e-6 * want.1.abs().max(1.0) {
            bail!(
                "{transport}: cloud {i} arrived damaged ({n} points, checksum {sum} ≠ {})",
                want.1
            );
        }
        times
            .entry((transport.to_string(), n))
            .or_default()
            .push(ns.parse::<f64>()? / 1e3);
    }
    Ok(IPC_SIZES
        .iter()
        .map(|&n| {
            let i = Percentiles::of(times.get(&("iceoryx2".into(), n)).map_or(&[][..], |v| v));
            let s = Percentiles::of(times.get(&("socket".into(), n)).map_or(&[][..], |v| v));
            IpcRow {
                points: n,
                iceoryx2_us: i,
                socket_us: s,
                speedup_p50: s.p50 / i.p50,
            }
        })
        .collect())
}

pub fn ipc_table(rows: &[IpcRow]) -> String {
    let mut s = format!(
        "{:>9} │ {:>12} {:>12} {:>12} │ {:>12} {:>12} │ {:>8}\n",
        "points", "iox2 p50 µs", "iox2 p99 µs", "iox2 max µs", "sock p50 µs", "sock p99 µs", "×"
    );
    for r in rows {
        s += &format!(
            "{:>9} │ {:>12.1} {:>12.1} {:>12.1} │ {:>12.1} {:>12.1} │ {:>8.0}\n",
            r.points,
            r.iceoryx2_us.p50,
            r.iceoryx2_us.p99,
            r.iceoryx2_us.max,
            r.socket_us.p50,
            r.socket_us.p99,
            r.speedup_p50
        );
    }
    if let Some(r) = rows.iter().find(|r| r.points == 1_000_000) {
        s += &format!(
            "1M points: iceoryx2 p50 {:.1} µs (goal < 50), {:.0}× the socket (goal ≥ 100×)\n",
            r.iceoryx2_us.p50, r.speedup_p50
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = Percentiles::of(&v);
        assert_eq!(
            (p.n, p.p50, p.p90, p.p99, p.max),
            (100, 50.0, 90.0, 99.0, 100.0)
        );
        let one = Percentiles::of(&[7.0, f64::NAN]);
        assert_eq!((one.n, one.p50, one.max), (1, 7.0, 7.0));
        assert!(Percentiles::of(&[]).p50.is_nan());
    }

    #[test]
    fn runs_of_the_same_scenes_pair_cycle_for_cycle() {
        let bench = |cycles: &[(&str, u64, f64)]| GraphBench {
            logs: 0,
            observations: cycles.len(),
            stages: Vec::new(),
            decision_cycle_ms: Percentiles::default(),
            slowest: Vec::new(),
            others: Vec::new(),
            cycles: cycles.iter().map(|&(r, s, ms)| (r.into(), s, ms)).collect(),
        };
        // Two plain runs of scene1 (means 20 and 100 ms), one of scene2; with a client the
        // cheap cycle is 10 % dearer, the first view 2 % and scene2's 4 %; a cycle that only
        // one side has is left out.
        let without = bench(&[
            ("scene1", 1, 18.0),
            ("scene1", 2, 100.0),
            ("scene1", 1, 22.0),
            ("scene1", 2, 100.0),
            ("scene2", 1, 50.0),
        ]);
        let with = bench(&[
            ("scene1", 1, 22.0),
            ("scene1", 2, 102.0),
            ("scene2", 1, 52.0),
            ("scene2", 2, 40.0),
        ]);
        let (ratio, n) = paired_ratio(&without, &with).unwrap();
        assert_eq!(n, 3);
        assert!((ratio - 1.04).abs() < 1e-9, "{ratio}");
        assert!(paired_ratio(&without, &bench(&[])).is_none());
    }
}

/// What the cache of derived data holds when a run starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CacheState {
    /// `VANTAGE_CACHE=off`: every process derives its parts itself, as before there was a
    /// cache.
    Off,
    /// An empty cache: the launcher builds it (and keeps it) before starting the processes.
    Cold,
    /// The cache built: every process reads its parts.
    Warm,
}

/// The graph's start on scene 1, from `vantage run` being started.
#[derive(Clone, Debug, Serialize)]
pub struct StartupRow {
    pub cache: CacheState,
    /// Until pr2sim's first scan is on the wire: every process up, its services open, the
    /// graph listening (ms).
    pub ready_ms: Percentiles,
    /// Until the first command is on the wire (ms).
    pub first_command_ms: Percentiles,
}

/// `vantage run` on scene 1 `repeats` times per cache state (cold once: it is cold only once),
/// in `dir` (its cache folder is `dir/cache`, emptied first).
pub fn startup_bench(dir: &Path, repeats: usize) -> Result<Vec<StartupRow>> {
    let cache_dir = dir.join("cache");
    let _ = std::fs::remove_dir_all(&cache_dir);
    let vantage = crate::graph::find_binary("vantage");
    let mut rows = Vec::new();
    for (state, times) in [
        (CacheState::Off, repeats),
        (CacheState::Cold, 1),
        (CacheState::Warm, repeats),
    ] {
        let (mut ready, mut first) = (Vec::new(), Vec::new());
        for k in 0..times {
            let log = dir.join(format!("startup-{state:?}-{k}.mcap"));
            let env = match state {
                CacheState::Off => std::ffi::OsString::from("off"),
                _ => cache_dir.clone().into_os_string(),
            };
            let prefix = format!("vantage-startup-{}-{k}", std::process::id());
            let t0 = monotonic_ns();
            let out = Command::new(&vantage)
                .args(["run", "--scene", "scene1", "--prefix", &prefix, "--record"])
                .arg(&log)
                .env("VANTAGE_CACHE", &env)
                .stdin(Stdio::null())
                .output()
                .with_context(|| format!("starting {}", vantage.display()))?;
            if !out.status.success() {
                bail!(
                    "vantage run (cache {state:?}) failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            let log = wire::log::read_log(&log)?;
            let first_of = |service: &str| {
                log.of(service)
                    .map(|m| m.stamp().publish_ns)
                    .min()
                    .map(|ns| ns.saturating_sub(t0) as f64 / 1e6)
            };
            ready.extend(first_of("scan"));
            first.extend(first_of("command"));
        }
        rows.push(StartupRow {
            cache: state,
            ready_ms: Percentiles::of(&ready),
            first_command_ms: Percentiles::of(&first),
        });
    }
    Ok(rows)
}

pub fn startup_table(rows: &[StartupRow]) -> String {
    let mut s = format!(
        "startup, scene 1, from `vantage run` started (median of n, max)\n{:<8} {:>3} {:>18} {:>24}\n",
        "cache", "n", "graph ready ms", "first command ms"
    );
    for r in rows {
        s += &format!(
            "{:<8} {:>3} {:>9.0} ({:>6.0}) {:>15.0} ({:>6.0})\n",
            format!("{:?}", r.cache).to_lowercase(),
            r.first_command_ms.n,
            r.ready_ms.p50,
            r.ready_ms.max,
            r.first_command_ms.p50,
            r.first_command_ms.max
        );
    }
    let of = |c: CacheState| {
        rows.iter()
            .find(|r| r.cache == c)
            .map(|r| r.first_command_ms.p50)
    };
    if let (Some(off), Some(warm)) = (of(CacheState::Off), of(CacheState::Warm)) {
        s += &format!(
            "first command: warm cache {:.1}× faster than none\n",
            off / warm
        );
    }
    s
}
