//! `vantage run`: the graph as processes — stale resources removed, every node started (the
//! robot last, once all others listen), watched on every service through a WaitSet, a status
//! line, restarts, the shutdown, and the run's summary built from the messages themselves.

use std::collections::BTreeMap;
use std::ops::ControlFlow;

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use indicatif::{ProgressBar, ProgressStyle};
use wire::log::LogMessage;
use wire::tap::Ended;
use wire::{ChannelId, Services, Tap};
use world::{Database, Scene};

use crate::graph::{Graph, Launch, Role, RunSettings};
use crate::soak::Soak;
use crate::summary::{ActionRecord, ProcessRecord, Summary};
use pipeline::Parts;

use crate::supervisor::{Event, NodeState, Supervisor, Usage};
use crate::watch::{RunContext, Watch};

/// How long a run may take, and how long the stages may take to start listening.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub startup: Duration,
    pub run: Duration,
    /// After each stop signal.
    pub grace: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            startup: Duration::from_secs(180),
            run: Duration::from_secs(600),
            grace: Duration::from_secs(3),
        }
    }
}

/// Per channel, how many subscribers the graph has once every node that reads it (its edges),
/// the recorder and the launcher's own tap listen — the robot aside: it starts once they do.
fn expected_subscribers(graph: &Graph) -> Vec<(usize, ChannelId)> {
    let in_graph =
        |node: &str| (Role::ALL.iter()).any(|&r| !r.is_robot() && r.name() == node && graph.has(r));
    ChannelId::ALL
        .iter()
        .map(|&c| {
            let readers = wire::channels::readers(c).filter(|n| in_graph(n)).count();
            let watchers = graph.nodes.iter().filter(|n| n.role.watches_all()).count();
            (readers + watchers + 1, c)
        })
        .collect()
}

fn status_line(sup: &Supervisor, observation: usize, utility: f64, next: &str) -> String {
    let nodes: Vec<String> = sup
        .nodes
        .iter()
        .map(|n| {
            let mark = match &n.state {
                NodeState::Running => "●".to_string(),
                NodeState::Restarting(_) => format!("↻{}", n.restarts + 1),
                NodeState::Done => "✓".to_string(),
                NodeState::Failed(_) => "✗".to_string(),
                NodeState::Stopped => "○".to_string(),
            };
            format!("{} {mark}", n.name())
        })
        .collect();
    format!(
        "{} │ observation {observation} │ f {utility:.3} │ {next}",
        nodes.join("  ")
    )
}

/// What a replay needs to know of the run besides the graph and the parameters.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    pub scene: String,
    /// "builtin" or the manifest's absolute path (as typed, in logs from before that).
    pub db: String,
    /// The database's content hash (none in logs from before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub db_hash: Option<String>,
    pub seed: u64,
    pub prefix: String,
}

impl RunInfo {
    /// The `run` metadata of a log that `vantage run` recorded (`path` names it in errors).
    pub fn of_log(log: &wire::log::Log, path: &std::path::Path) -> Result<Self> {
        log.metadata
            .get("run")
            .and_then(|m| m.get("toml"))
            .map(|t| toml::from_str(t))
            .transpose()
            .with_context(|| format!("{}: the `run` metadata", path.display()))?
            .with_context(|| {
                format!(
                    "{}: no `run` metadata (a log that `vantage run` recorded has it)",
                    path.display()
                )
            })
    }
}

fn run_text(s: &RunSettings) -> String {
    toml::to_string(&RunInfo {
        scene: s.scene.clone(),
        db: s.db.clone(),
        db_hash: s.db_hash.clone(),
        seed: s.seed,
        prefix: s.prefix.clone(),
    })
    .expect("plain fields serialise")
}

/// Runs the graph to its decision and returns the summary: on a simulated scene (`truth`, the
/// summary then says whether the grasp is right), or on recorded clouds (`settings.source`:
/// the run ends once the source has sent its last view and its command came).
pub fn run_graph(
    graph: &Graph,
    settings: &RunSettings,
    db: &Database,
    truth: Option<&Scene>,
    limits: Limits,
    mut soak: Option<&mut Soak>,
) -> Result<Summary> {
    let cleaned = wire::services::remove_stale_resources()?;
    if cleaned > 0 {
        eprintln!("removed the stale resources of {cleaned} dead iceoryx2 node(s)");
    }
    let dir = std::env::temp_dir().join(format!(
        "vantage-run-{}-{}",
        settings.prefix.replace('/', "_"),
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let graph_file = dir.join("graph.toml");
    std::fs::write(&graph_file, &graph.text)?;

    let run_file = dir.join("run.toml");
    std::fs::write(&run_file, run_text(settings))?;
    let mut settings = settings.clone();
    settings.metadata = vec![("graph".into(), graph_file), ("run".into(), run_file)];
    // The parameters first (the recorder keeps them as metadata), then the launches: every
    // process reads the same file.
    let params_file = dir.join("params.toml");
    std::fs::write(&params_file, crate::graph::params_text(&settings)?)
        .with_context(|| format!("writing {}", params_file.display()))?;
    settings
        .metadata
        .push(("params".into(), params_file.clone()));
    // The derived data, read or built here once, from the file the processes read (the same
    // key): not built by each process at once.
    let params = pipeline::load_stage_params(Some(&params_file))?;
    cache::open(
        &settings.cache,
        &settings.db,
        &params,
        Parts::NONE,
        &mut |m| eprintln!("{m}"),
    )
    .with_context(|| format!("loading the database {}", settings.db))?;
    let launches: Vec<_> = graph
        .nodes
        .iter()
        .map(|n| {
            let f = (!n.role.watches_all()).then(|| params_file.clone());
            (n.clone(), Launch::of(n, &settings, f, &dir))
        })
        .collect();
    for (spec, l) in &launches {
        if !l.program.exists() {
            bail!(
                "node {}: {} is not built (cargo build --release --workspace builds every binary)",
                spec.name(),
                l.program.display()
            );
        }
    }
    let services = Services::new(&settings.prefix)?;
    // The watch reads the clouds' headers (robot pose, status, primitives), not their points.
    let tap = Tap::open_headers_of_clouds(&services)?;
    let mut sup = Supervisor::new(launches, &dir);
    let robot_role = graph.robot().role;
    let robot = sup
        .index(robot_role)
        .expect("a checked graph has one robot");

    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {msg}").expect("a valid template"));
    bar.enable_steady_tick(Duration::from_millis(250));

    for i in 0..sup.nodes.len() {
        if i != robot {
            sup.start(i)?;
        }
    }
    let want = expected_subscribers(graph);
    let started = Instant::now();
    loop {
        let have = want
            .iter()
            .map(|(_, c)| c.subscribers(&services))
            .collect::<Result<Vec<_>, _>>()?;
        if have.iter().zip(&want).all(|(h, (w, _))| h >= w) {
            break;
        }
        // A node that dies while the graph starts is restarted as its policy says (its
        // listeners then come back); one that may not be is the end of the run.
        for e in sup.poll() {
            match e {
                Event::Exited {
                    node,
                    status,
                    will_restart: true,
                } => {
                    let n = &sup.nodes[node];
                    let _ = wire::services::remove_stale_resources();
                    bar.suspend(|| {
                        eprintln!(
                            "{} ended while starting ({status}), restarting; its last words:\n{}",
                            n.name(),
                            n.log_tail(5)
                        )
                    });
                }
                Event::Exited { node, status, .. } => {
                    let n = &sup.nodes[node];
                    bail!(
                        "{} ended while starting ({status}); its last words:\n{}",
                        n.name(),
                        n.log_tail(10)
                    );
                }
                Event::Restarted { node, restarts } => {
                    let name = sup.nodes[node].name().to_string();
                    bar.suspend(|| eprintln!("{name} restarted ({restarts})"));
                }
            }
        }
        if started.elapsed() > limits.startup {
            let missing: Vec<String> = have
                .iter()
                .zip(&want)
                .filter(|(h, (w, _))| *h < w)
                .map(|(h, (w, c))| format!("{} {h}/{w}", c.name()))
                .collect();
            bail!(
                "the graph did not start listening within {:?} ({})",
                limits.startup,
                missing.join(", ")
            );
        }
        bar.set_message(format!(
            "{} │ starting ({:.0} s)",
            status_line(&sup, 0, 0.0, "waiting for every node to listen"),
            started.elapsed().as_secs_f64()
        ));
        std::thread::sleep(Duration::from_millis(50));
    }
    sup.start(robot)?;

    let mut watch = Watch::new(db.objects.iter().map(|o| o.name.clone()).collect());
    let run_started = Instant::now();
    let mut next = "scanning".to_string();
    let mut utility = 0.0;
    let mut ended: Result<()> = Ok(());
    let mut source_done: Option<Instant> = None;
    // The status line and the children are looked at on the tick when all is quiet.
    let how = tap.watch(Duration::from_millis(200), |messages| {
        for m in messages {
            if let LogMessage::Belief(b) = &m {
                utility = b.header.utility.into();
            }
            // A soak's observations come ten a second: its windows are printed instead.
            if let Some(line) = watch.take(m).filter(|_| soak.is_none()) {
                bar.suspend(|| println!("{line}"));
            }
        }
        for e in sup.poll() {
            let msg = match e {
                Event::Exited {
                    node,
                    status,
                    will_restart,
                } => {
                    let n = &sup.nodes[node];
                    if matches!(n.state, NodeState::Done) {
                        continue;
                    }
                    // A process killed outright leaves its iceoryx2 node behind.
                    let _ = wire::services::remove_stale_resources();
                    format!(
                        "{} ended ({status}){}; its last words:\n{}",
                        n.name(),
                        if will_restart { ", restarting" } else { "" },
                        n.log_tail(5)
                    )
                }
                Event::Restarted { node, restarts } => {
                    format!("{} restarted ({restarts})", sup.nodes[node].name())
                }
            };
            bar.suspend(|| eprintln!("{msg}"));
        }
        // A soak ends on its clock, not on the planner's decision (pr2sim runs free).
        if let Some(s) = soak.as_deref_mut() {
            let (over, line) = s.tick(&sup, &mut watch);
            if let Some(line) = line {
                bar.suspend(|| println!("{line}"));
            }
            if over {
                return ControlFlow::Break(());
            }
        } else if watch.last.is_some() {
            return ControlFlow::Break(());
        }
        // A source that sent its last view ends by itself once that view's command came; the
        // tap may see the command a moment after the source did.
        if robot_role == Role::Source && sup.nodes[robot].state == NodeState::Done {
            let since = *source_done.get_or_insert_with(Instant::now);
            if watch.steps_done >= watch.scans() || since.elapsed() > limits.grace {
                return ControlFlow::Break(());
            }
        }
        let failed = sup
            .nodes
            .iter()
            .find(|n| matches!(n.state, NodeState::Failed(_)) && !n.role().watches_all());
        let failure = if let Some(n) = failed {
            Some(anyhow::anyhow!("{} failed: {:?}", n.name(), n.state))
        } else if robot_role == Role::Pr2sim && sup.nodes[robot].state == NodeState::Done {
            Some(anyhow::anyhow!("pr2sim ended before the planner decided"))
        } else if run_started.elapsed() > limits.run {
            Some(anyhow::anyhow!("no decision within {:?}", limits.run))
        } else {
            None
        };
        if let Some(e) = failure {
            ended = Err(e);
            return ControlFlow::Break(());
        }
        if let Some(action) = &watch.last_action {
            next = match action {
                ActionRecord::Move { theta, torso, .. } => {
                    format!("moving to θ {theta:+.2}, torso {torso:.3}")
                }
                _ => "deciding".into(),
            };
        }
        bar.set_message(status_line(&sup, watch.steps_done, utility, &next));
        ControlFlow::Continue(())
    });
    match how {
        Ok(Ended::Stopped) => {}
        Ok(Ended::Signal) => ended = Err(anyhow::anyhow!("interrupted")),
        Err(e) => ended = Err(e.into()),
    }
    // The robot ends by itself on the decision; then the stages; the recorder last, so that it
    // has logged the decision.
    let deadline = Instant::now() + limits.grace;
    while ended.is_ok() && sup.nodes[robot].state == NodeState::Running && Instant::now() < deadline
    {
        sup.poll();
        std::thread::sleep(Duration::from_millis(10));
    }
    bar.set_message(status_line(&sup, watch.steps_done, utility, "stopping"));
    // What each process cost, read before it is stopped, for the summary and (through a file
    // the recorder reads as it stops) the log.
    let usage: BTreeMap<String, Usage> = sup
        .nodes
        .iter()
        .filter_map(|n| Some((n.name().to_string(), n.usage()?)))
        .collect();
    std::fs::write(
        dir.join(crate::graph::USAGE_FILE),
        toml::to_string(&usage).unwrap_or_default(),
    )?;
    sup.stop_all(limits.grace);
    let _ = wire::services::remove_stale_resources();
    bar.finish_and_clear();
    // What the nodes that account for their work said last: a source its views and the input
    // it dropped, the bridge its clients and drops, the recorder its counts.
    for role in [Role::Source, Role::Bridge] {
        if let Some(i) = sup.index(role) {
            let tail = sup.nodes[i].log_tail(1);
            if !tail.is_empty() {
                eprintln!("{tail}");
            }
        }
    }
    if let Some(i) = sup.index(Role::Recorder) {
        let n = &sup.nodes[i];
        let tail = n.log_tail(3 + 2 * n.restarts as usize);
        if !tail.is_empty() {
            eprintln!("{tail}");
        }
        if n.restarts > 0 {
            eprintln!(
                "the recorder restarted {} time(s): the log it was writing is cut short (`vantage mcap \
                 recover` it); the rest of the run is in the numbered files beside it",
                n.restarts
            );
        }
    }
    if let Err(e) = ended {
        return Err(e.context(format!("every node's log is in {}", dir.display())));
    }
    let _ = std::fs::remove_dir_all(&dir);

    let mut summary = watch.summary(&RunContext {
        scene_name: truth.map_or(settings.scene.clone(), |s| s.name.clone()),
        policy: settings.params.planner.policy.name().to_string(),
        seed: settings.seed,
        truth: truth.map(|s| (s, db)),
        tolerance: settings.params.tolerance,
        q: settings.params.belief.q,
    });
    summary.processes = usage
        .into_iter()
        .map(|(name, u)| ProcessRecord {
            name,
            cpu_s: u.cpu_s,
            peak_mib: u.peak_mib,
        })
        .collect();
    Ok(summary)
}
