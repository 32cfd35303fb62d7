//! `vantage replay`: one stage alone, fed its recorded inputs in lockstep (the inputs of one
//! observation, then wait for its output), its outputs recorded and, with `--diff`, compared
//! with the ones the log holds, message by message.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use wire::log::{Log, LogMessage, LogWriter, Owned};
use wire::messages::{
    BeliefHeader, HypothesisRecord, LabelledPoint, Registration, RegistrationsHeader, ScanHeader,
    SegmentsHeader, WirePoint,
};

use wire::{ChannelId, Outbox, Services, Stamped, Tap};

use crate::graph::{Launch, NodeSpec, RestartPolicy, Role, RunSettings};
use crate::live::RunInfo;
use crate::supervisor::Supervisor;

/// What a stage reads, in pipeline order (the order the graph publishes them), and what it
/// writes: its edge of the graph. `None` for a node that is not a stage.
pub fn io_of(role: Role) -> Option<(Vec<ChannelId>, ChannelId)> {
    if role.is_robot() || role == Role::Recorder {
        return None;
    }
    let e = wire::channels::edge(role.name())?;
    let mut reads = e.reads.to_vec();
    reads.sort();
    Some((reads, e.writes))
}

/// Publishers for recorded messages.
struct Feeder {
    scan: Option<Outbox<WirePoint, ScanHeader>>,
    segments: Option<Outbox<LabelledPoint, SegmentsHeader>>,
    registrations: Option<Outbox<Registration, RegistrationsHeader>>,
    belief: Option<Outbox<HypothesisRecord, BeliefHeader>>,
}

fn send<T: Copy + std::fmt::Debug + wire::ZeroCopySend, H>(
    out: &Option<Outbox<T, H>>,
    m: &Owned<H, T>,
) -> Result<()>
where
    H: Copy + std::fmt::Debug + Default + Stamped + wire::ZeroCopySend,
{
    let out = out.as_ref().context("a publisher for this input")?;
    out.send(m.header, m.payload.len(), |i| m.payload[i])?;
    Ok(())
}

impl Feeder {
    fn open(services: &Services, inputs: &[ChannelId]) -> Result<Self> {
        let open = |c: ChannelId| inputs.contains(&c).then_some(c.spec());
        Ok(Self {
            scan: open(ChannelId::Scan)
                .map(|s| Outbox::open(services, s))
                .transpose()?,
            segments: open(ChannelId::Segments)
                .map(|s| Outbox::open(services, s))
                .transpose()?,
            registrations: open(ChannelId::Registrations)
                .map(|s| Outbox::open(services, s))
                .transpose()?,
            belief: open(ChannelId::Belief)
                .map(|s| Outbox::open(services, s))
                .transpose()?,
        })
    }

    /// Every input has its stage subscribed.
    fn listened(&self) -> bool {
        let ok = |n: Option<usize>| n.is_none_or(|n| n >= 1);
        ok(self.scan.as_ref().map(Outbox::subscribers))
            && ok(self.segments.as_ref().map(Outbox::subscribers))
            && ok(self.registrations.as_ref().map(Outbox::subscribers))
            && ok(self.belief.as_ref().map(Outbox::subscribers))
    }

    fn send(&self, m: &LogMessage) -> Result<()> {
        match m {
            LogMessage::Scan(m) => send(&self.scan, m),
            LogMessage::Segments(m) => send(&self.segments, m),
            LogMessage::Registrations(m) => send(&self.registrations, m),
            LogMessage::Belief(m) => send(&self.belief, m),
            LogMessage::Command(_) => bail!("no stage reads commands"),
        }
    }
}

#[derive(Clone, Debug)]
pub struct ReplayOptions {
    pub stage: Role,
    /// The stage's binary (default: the one beside `vantage`).
    pub binary: Option<String>,
    /// Parameters to use instead of the recorded ones.
    pub params: Option<PathBuf>,
    /// The database to use instead of the recorded path (the same content, elsewhere).
    pub db: Option<String>,
    /// Where to write the replayed outputs.
    pub out: Option<PathBuf>,
    /// How long one observation's output may take.
    pub timeout: Duration,
}

/// One observation: the recorded output and the replayed one.
pub struct Replayed {
    pub seq: u64,
    pub recorded: Option<LogMessage>,
    pub replayed: Option<LogMessage>,
}

/// The database the replayed stage opens: `--db`, else the one the log recorded; checked
/// against the recorded content hash when the stage uses a database (the segmenter does not).
fn database_of(info: &RunInfo, opts: &ReplayOptions) -> Result<String> {
    let name = opts.db.clone().unwrap_or_else(|| info.db.clone());
    if opts.stage == Role::Segmenter {
        return Ok(name);
    }
    let db = crate::open::database(&name).with_context(|| match &opts.db {
        Some(_) => "--db".to_string(),
        None => format!(
            "the log recorded the database as {}; give --db to point at it elsewhere",
            info.db
        ),
    })?;
    if let Some(recorded) = &info.db_hash {
        let hash = db.content_hash();
        anyhow::ensure!(
            &hash == recorded,
            "the database {name} is not the one the log was recorded with (content hash {hash}, \
             recorded {recorded}): its templates and models would differ; give --db the \
             recorded database"
        );
    }
    Ok(db.absolute_origin())
}

/// Replays `opts.stage` on the inputs `log` holds; returns, per observation, both outputs.
pub fn replay(log: &Log, log_path: &Path, opts: &ReplayOptions) -> Result<Vec<Replayed>> {
    let (inputs, output) = io_of(opts.stage).with_context(|| {
        format!(
            "{} is not a stage that can be replayed (segmenter, registrar, belief, planner)",
            opts.stage.name()
        )
    })?;
    let info = RunInfo::of_log(log, log_path)?;
    let dir = std::env::temp_dir().join(format!("vantage-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let params_file = match &opts.params {
        Some(p) => p.clone(),
        None => {
            let text = crate::graph::params_of_log(log)
                .with_context(|| format!("{}: no `params` metadata", log_path.display()))?;
            let f = dir.join("params.toml");
            std::fs::write(&f, text)?;
            f
        }
    };
    let db = database_of(&info, opts)?;
    let prefix = format!("vantage-replay-{}", std::process::id());
    let settings = RunSettings {
        prefix: prefix.clone(),
        scene: info.scene.clone(),
        db,
        db_hash: None,
        class_names: Vec::new(),
        seed: info.seed,
        params: Default::default(),
        rig: world::Rig {
            radius: 0.0,
            head_height: 0.0,
            table_height: 0.0,
        },
        record: None,
        metadata: Vec::new(),
        cache: cache::Location::from_env(),
        source: None,
    };
    let spec = NodeSpec {
        role: opts.stage,
        name: None,
        binary: opts.binary.clone(),
        args: Vec::new(),
        restart: RestartPolicy::Never,
        max_restarts: 0,
        backoff_ms: 0,
        max_backoff_ms: 0,
    };
    let launch = Launch::of(&spec, &settings, Some(params_file), &dir);
    if !launch.program.exists() {
        bail!("{} is not built", launch.program.display());
    }
    let services = Services::new(&prefix)?;
    let feeder = Feeder::open(&services, &inputs)?;
    let tap = Tap::open_some(&services, &[output])?;
    let mut sup = Supervisor::new(vec![(spec, launch)], &dir);
    sup.start(0)?;
    let started = Instant::now();
    while !feeder.listened() {
        if let Some(crate::supervisor::Event::Exited { status, .. }) = sup.poll().into_iter().next()
        {
            bail!(
                "{} ended while starting ({status}):\n{}",
                opts.stage.name(),
                sup.nodes[0].log_tail(10)
            );
        }
        if started.elapsed() > Duration::from_secs(180) {
            bail!("{} did not subscribe within 3 minutes", opts.stage.name());
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    let mut seqs: Vec<u64> = log
        .messages
        .iter()
        .filter(|(_, m)| inputs.contains(&m.channel()))
        .map(|(_, m)| m.stamp().seq)
        .collect();
    seqs.sort_unstable();
    seqs.dedup();
    let mut writer = match &opts.out {
        Some(p) => Some(LogWriter::create(p, Vec::new())?),
        None => None,
    };
    let bar = crate::progress::counting(seqs.len() as u64, "observations", true);
    let mut results = Vec::new();
    for &seq in &seqs {
        // One message per input and seq: a seq sent twice (resent after a crash) carries the
        // same content, and the stage would only compute it again.
        for input in &inputs {
            if let Some(m) = log.of(input.name()).find(|m| m.stamp().seq == seq) {
                feeder.send(m)?;
            }
        }
        let deadline = Instant::now() + opts.timeout;
        let mut replayed = None;
        while replayed.is_none() && Instant::now() < deadline {
            // Wait on the output's own event: no busy loop.
            let mut got = Vec::new();
            tap.drain(|m| got.push(m))?;
            replayed = got
                .into_iter()
                .find(|m| m.channel() == output && m.stamp().seq == seq);
            if replayed.is_none() {
                tap.wait(Duration::from_millis(100))?;
            }
            if let Some(crate::supervisor::Event::Exited { status, .. }) =
                sup.poll().into_iter().next()
            {
                bail!(
                    "{} ended during the replay ({status}):\n{}",
                    opts.stage.name(),
                    sup.nodes[0].log_tail(10)
                );
            }
        }
        if let (Some(w), Some(m)) = (writer.as_mut(), replayed.as_ref()) {
            w.write(m, wire::services::monotonic_ns())?;
        }
        let recorded = log
            .of(output.name())
            .find(|m| m.stamp().seq == seq)
            .cloned();
        results.push(Replayed {
            seq,
            recorded,
            replayed,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    sup.stop_all(Duration::from_secs(3));
    if let Some(w) = writer {
        w.finish()?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(results)
}
