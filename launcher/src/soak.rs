//! `vantage soak`: the graph free-running (pr2sim scanning at a fixed rate) for a long time,
//! sampled per window — scans in, commands out, scans lost, the decision cycle's percentiles,
//! each process's resident memory — so that growth and drops show over time.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bench::Percentiles;
use crate::supervisor::Supervisor;
use crate::watch::Watch;

/// One window of a soak.
#[derive(Clone, Debug, Serialize)]
pub struct SoakWindow {
    /// End of the window, seconds since the robot started.
    pub t_s: f64,
    pub scans: usize,
    pub commands: usize,
    /// Scans since the start that no command answered (in flight at the window's end
    /// included: at most a few).
    pub unanswered: usize,
    /// Scan published → command published, of the commands in this window (ms).
    pub cycle_ms: Percentiles,
    /// Messages per service in this window: where the losses are.
    pub messages: BTreeMap<String, usize>,
    /// Resident memory per process at the window's end (MiB).
    pub rss_mib: BTreeMap<String, f64>,
    /// CPU per process over the window (% of one core).
    pub cpu_pct: BTreeMap<String, f64>,
}

/// What a soak run gathers; the live loop calls [`Soak::tick`] on every wake-up.
pub struct Soak {
    pub duration: Duration,
    pub window: Duration,
    pub windows: Vec<SoakWindow>,
    started: Option<Instant>,
    window_started: Duration,
    received_before: BTreeMap<&'static str, usize>,
    cpu_before: BTreeMap<String, f64>,
}

impl Soak {
    pub fn new(duration: Duration, window: Duration) -> Self {
        Self {
            duration,
            window: window.max(Duration::from_secs(1)),
            windows: Vec::new(),
            started: None,
            window_started: Duration::ZERO,
            received_before: BTreeMap::new(),
            cpu_before: BTreeMap::new(),
        }
    }

    /// Closes a window when one is due; returns whether the soak is over, and the window's line
    /// when one closed.
    pub fn tick(&mut self, sup: &Supervisor, watch: &mut Watch) -> (bool, Option<String>) {
        let started = *self.started.get_or_insert_with(Instant::now);
        let elapsed = started.elapsed();
        let over = elapsed >= self.duration;
        if elapsed < self.window_started + self.window && !over {
            return (false, None);
        }
        let new_steps = watch.take_steps();
        let cycles: Vec<f64> = new_steps
            .iter()
            .map(|s| {
                let l = &s.latency;
                l.segment_ms + l.register_ms + l.belief_ms + l.plan_ms
            })
            .collect();
        let span = (elapsed - self.window_started).as_secs_f64().max(1e-9);
        // The launcher too: it keeps every step it watched.
        let usage: Vec<(String, crate::supervisor::Usage)> = sup
            .nodes
            .iter()
            .filter_map(|n| Some((n.name().to_string(), n.usage()?)))
            .chain(crate::supervisor::usage_of(std::process::id()).map(|u| ("launcher".into(), u)))
            .collect();
        let cpu_pct = usage
            .iter()
            .map(|(n, u)| {
                let before = self.cpu_before.get(n).copied().unwrap_or(0.0);
                (n.clone(), 100.0 * (u.cpu_s - before).max(0.0) / span)
            })
            .collect();
        let messages = watch
            .received
            .iter()
            .map(|(s, &c)| {
                let before = self.received_before.get(s).copied().unwrap_or(0);
                (s.to_string(), c - before)
            })
            .collect();
        let w = SoakWindow {
            t_s: elapsed.as_secs_f64(),
            scans: watch.scans() - self.received_before.get("scan").copied().unwrap_or(0),
            commands: new_steps.len(),
            unanswered: watch.scans().saturating_sub(watch.steps_done),
            cycle_ms: Percentiles::of(&cycles),
            messages,
            rss_mib: usage.iter().map(|(n, u)| (n.clone(), u.rss_mib)).collect(),
            cpu_pct,
        };
        let line = window_line(&w);
        self.windows.push(w);
        self.window_started = elapsed;
        self.received_before = watch.received.clone();
        self.cpu_before = usage.into_iter().map(|(n, u)| (n, u.cpu_s)).collect();
        (over, Some(line))
    }
}

fn window_line(w: &SoakWindow) -> String {
    let mem: Vec<String> = w
        .rss_mib
        .iter()
        .map(|(n, m)| {
            format!(
                "{n} {m:.0} MiB {:.0}%",
                w.cpu_pct.get(n).copied().unwrap_or(0.0)
            )
        })
        .collect();
    let channels: Vec<&str> = wire::ChannelId::ALL.iter().map(|c| c.name()).collect();
    let flow: Vec<String> = wire::ChannelId::ALL
        .iter()
        .map(|c| w.messages.get(c.name()).copied().unwrap_or(0).to_string())
        .collect();
    format!(
        "{:>6.0} s: messages {} {}, {} unanswered so far; \
         cycle p50 {:.0} p90 {:.0} p99 {:.0} max {:.0} ms; {}",
        w.t_s,
        channels.join("→"),
        flow.join("→"),
        w.unanswered,
        w.cycle_ms.p50,
        w.cycle_ms.p90,
        w.cycle_ms.p99,
        w.cycle_ms.max,
        mem.join(", ")
    )
}

/// The soak's verdict: rate achieved, losses, latency over the whole run, and per process the
/// memory growth from the first window (after start-up) to the last.
pub fn report(windows: &[SoakWindow], rate: f64) -> String {
    let (Some(first), Some(last)) = (windows.first(), windows.last()) else {
        return "no window completed\n".into();
    };
    let scans: usize = windows.iter().map(|w| w.scans).sum();
    let commands: usize = windows.iter().map(|w| w.commands).sum();
    let secs = last.t_s.max(1e-9);
    let mut out = format!(
        "{scans} scans in {secs:.0} s ({:.2}/s, asked {rate}/s), {commands} commands ({:.2}/s); \
         {} scans never answered ({:.1} %)\n",
        scans as f64 / secs,
        commands as f64 / secs,
        last.unanswered,
        100.0 * last.unanswered as f64 / scans.max(1) as f64
    );
    out += "memory (RSS MiB), first window → last: ";
    let growth: Vec<String> = last
        .rss_mib
        .iter()
        .map(|(n, end)| {
            let start = first.rss_mib.get(n).copied().unwrap_or(f64::NAN);
            format!("{n} {start:.0} → {end:.0} ({:+.1})", end - start)
        })
        .collect();
    out += &growth.join(", ");
    out += "\n";
    let p = |f: fn(&Percentiles) -> f64| {
        windows
            .iter()
            .map(|w| f(&w.cycle_ms))
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max)
    };
    out += &format!(
        "decision cycle per window, worst window: p50 {:.0} ms, p90 {:.0} ms, p99 {:.0} ms, max {:.0} ms\n",
        p(|q| q.p50),
        p(|q| q.p90),
        p(|q| q.p99),
        p(|q| q.max)
    );
    out
}
