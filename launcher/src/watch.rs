//! The run as its messages tell it — steps, the last command, the summary — built the same way
//! live (`vantage run`) and from a recorded log (`vantage report LOG.mcap`).

use std::collections::BTreeMap;

use wire::log::LogMessage;
use wire::messages::{BeliefHeader, CommandHeader, CommandKind, HypothesisRecord};
use world::{Database, Scene};

use crate::episode::{is_correct, truth_of, Tolerance};
use crate::summary::{
    ActionRecord, DecisionRecord, HypothesisRecord as HypothesisSummary, Latency, Outcome,
    RobotRecord, StepRecord, Summary,
};

/// What one observation's messages said, gathered by seq as they arrive.
#[derive(Default)]
struct Seen {
    robot: Option<RobotRecord>,
    scan_ns: u64,
    segments_ns: u64,
    segments_status: u32,
    registrations_ns: u64,
    belief: Option<(BeliefHeader, Vec<HypothesisRecord>)>,
    belief_ns: u64,
    obstacles: Vec<cloud::Primitive>,
}

/// The run as its messages tell it, live or from a log. It keeps what it has not yet been
/// asked for and a bounded window of seqs: a soak that runs all day holds no more after an hour
/// than after a minute.
pub struct Watch {
    /// The database's class names, by index.
    classes: Vec<String>,
    seen: BTreeMap<u64, Seen>,
    /// The steps taken since the last [`Watch::take_steps`] (every step, when never asked).
    pub steps: Vec<StepRecord>,
    /// Steps taken in all.
    pub steps_done: usize,
    /// The last step's action.
    pub last_action: Option<ActionRecord>,
    /// Messages seen per service (`scan`, `segments`, …).
    pub received: BTreeMap<&'static str, usize>,
    /// The command that ended the run (grasp, give up, unknown) and its give-up text.
    pub last: Option<(CommandHeader, String)>,
    total_cost: f32,
    /// The recent seqs whose command came (a scan sent again after a crash brings its command
    /// again, a few seqs later at most).
    decided: std::collections::BTreeSet<u64>,
    /// Hypotheses at the first view (the stop utility's N).
    first_view: Option<usize>,
}

/// Seqs this far behind the newest are forgotten: their messages will not be completed (the
/// scans a free-running robot sends faster than the pipeline answers).
const SEQ_HORIZON: u64 = 256;

fn ms_between(from: u64, to: u64) -> f64 {
    if from == 0 || to < from {
        0.0
    } else {
        (to - from) as f64 / 1e6
    }
}

impl Watch {
    pub fn new(classes: Vec<String>) -> Self {
        Self {
            classes,
            seen: BTreeMap::new(),
            steps: Vec::new(),
            steps_done: 0,
            last_action: None,
            received: BTreeMap::new(),
            last: None,
            total_cost: 0.0,
            decided: Default::default(),
            first_view: None,
        }
    }

    /// The steps taken since the last call; from then on the watch keeps only newer ones.
    pub fn take_steps(&mut self) -> Vec<StepRecord> {
        std::mem::take(&mut self.steps)
    }

    fn forget_before(&mut self, seq: u64) {
        let horizon = seq.saturating_sub(SEQ_HORIZON);
        self.seen = self.seen.split_off(&horizon);
        self.decided = self.decided.split_off(&horizon);
    }

    /// Scans seen (a scan sent again counts again).
    pub fn scans(&self) -> usize {
        self.received.get("scan").copied().unwrap_or(0)
    }

    fn class(&self, i: u32) -> String {
        self.classes
            .get(i as usize)
            .cloned()
            .unwrap_or_else(|| format!("class {i}"))
    }

    /// Takes one message; returns the printed line of an observation when its command came.
    pub fn take(&mut self, m: LogMessage) -> Option<String> {
        let seq = m.stamp().seq;
        let publish = m.stamp().publish_ns;
        *self.received.entry(m.service()).or_default() += 1;
        let old = |k: u64| k + 2 * SEQ_HORIZON < seq;
        if self.seen.first_key_value().is_some_and(|(&k, _)| old(k))
            || self.decided.first().is_some_and(|&k| old(k))
        {
            self.forget_before(seq);
        }
        let seen = self.seen.entry(seq).or_default();
        match m {
            LogMessage::Scan(s) => {
                seen.robot = Some(RobotRecord {
                    theta: s.header.robot_theta,
                    torso: s.header.robot_torso,
                });
                seen.scan_ns = publish;
            }
            LogMessage::Segments(s) => {
                seen.segments_ns = publish;
                seen.segments_status = s.header.status;
                seen.obstacles = s.header.cloud_primitives();
            }
            LogMessage::Registrations(_) => seen.registrations_ns = publish,
            LogMessage::Belief(b) => {
                seen.belief = Some((b.header, b.payload));
                seen.belief_ns = publish;
            }
            // A scan sent again (after a crash) brings its command again: one step per seq.
            LogMessage::Command(_) if self.decided.contains(&seq) => {}
            LogMessage::Command(c) => {
                self.decided.insert(seq);
                return Some(self.step(seq, publish, c.header, c.payload));
            }
        }
        None
    }

    fn step(&mut self, seq: u64, publish: u64, h: CommandHeader, why: Vec<u8>) -> String {
        let why = String::from_utf8_lossy(&why).into_owned();
        let seen = self.seen.remove(&seq).unwrap_or_default();
        let (belief, hyps) = seen.belief.unwrap_or_default();
        let action = match h.kind {
            k if k == CommandKind::Move as u32 => ActionRecord::Move {
                theta: h.theta,
                torso: h.torso,
                expected_gain: h.expected_gain.into(),
            },
            k if k == CommandKind::Grasp as u32 => ActionRecord::Grasp {
                theta: h.theta,
                torso: h.torso,
            },
            _ => ActionRecord::GiveUp { why: why.clone() },
        };
        let robot = seen.robot.unwrap_or(RobotRecord {
            theta: f32::NAN,
            torso: f32::NAN,
        });
        let step = StepRecord {
            robot,
            action,
            cost: h.cost,
            utility: belief.utility.into(),
            hypotheses: hyps
                .iter()
                .map(|r| HypothesisSummary {
                    class: self.class(r.class_index),
                    x: r.pose.x,
                    y: r.pose.y,
                    yaw: r.pose.yaw,
                    p: r.probability,
                    last_weight: r.last_weight,
                    prior_flags: r.prior_flags,
                    asymmetric_seen: r.asymmetric_seen != 0,
                    moved: r.moved != 0,
                    fitted: r.fitted,
                    misfitted: r.misfitted,
                })
                .collect(),
            latency: Latency {
                scan_ms: 0.0,
                segment_ms: ms_between(seen.scan_ns, seen.segments_ns),
                register_ms: ms_between(seen.segments_ns, seen.registrations_ns),
                belief_ms: ms_between(seen.registrations_ns, seen.belief_ns),
                plan_ms: ms_between(seen.belief_ns, publish),
            },
            obstacles: seen.obstacles,
            note: (seen.segments_status != 0)
                .then(|| format!("segmenter status {}", seen.segments_status)),
        };
        self.steps_done += 1;
        let line = crate::episode::describe_step(self.steps_done, &step);
        if h.kind == CommandKind::Move as u32 || h.kind == CommandKind::Grasp as u32 {
            self.total_cost += h.cost;
        }
        self.first_view.get_or_insert(step.hypotheses.len());
        self.last_action = Some(step.action.clone());
        self.steps.push(step);
        if h.kind != CommandKind::Move as u32 {
            self.last = Some((h, why));
        }
        line
    }
}

/// What the messages do not say: the run they belong to.
pub struct RunContext<'a> {
    pub scene_name: String,
    pub policy: String,
    pub seed: u64,
    /// The simulated scene and its database, when known: the truth, the map, the check.
    pub truth: Option<(&'a Scene, &'a Database)>,
    pub tolerance: Tolerance,
    /// The belief's Q (`BeliefParams::q`).
    pub q: f32,
}

impl Watch {
    /// The summary of what was seen. A run whose last command never came (a log cut short)
    /// says so in `why`.
    pub fn summary(self, run: &RunContext) -> Summary {
        let (outcome, why, decision, correct) = match &self.last {
            Some((h, why)) => {
                let outcome = match h.kind {
                    k if k == CommandKind::Grasp as u32 => Outcome::Grasp,
                    k if k == CommandKind::Unknown as u32 => Outcome::Unknown,
                    _ => Outcome::GaveUp,
                };
                let decision = (outcome == Outcome::Grasp).then(|| {
                    let m = nalgebra::Isometry3::from(h.grasp_pose).to_homogeneous();
                    DecisionRecord {
                        class: self.class(h.class_index),
                        x: h.pose.x,
                        y: h.pose.y,
                        yaw: h.pose.yaw,
                        grasp_pose: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
                        confidence: h.confidence.into(),
                    }
                });
                let correct = run.truth.map(|(scene, db)| {
                    decision.is_some()
                        && is_correct(
                            db,
                            scene,
                            &run.tolerance,
                            h.class_index as usize,
                            &h.pose.into(),
                        )
                });
                (
                    outcome,
                    (!why.is_empty()).then(|| why.clone()),
                    decision,
                    correct,
                )
            }
            None => (
                Outcome::GaveUp,
                Some("the messages end before the planner's last command".to_string()),
                None,
                run.truth.map(|_| false),
            ),
        };
        let first_view = self.first_view.unwrap_or(0);
        Summary {
            scene: run.scene_name.clone(),
            policy: run.policy.clone(),
            seed: run.seed,
            outcome,
            why,
            truth: run.truth.map(|(scene, _)| truth_of(scene)),
            decision,
            correct,
            observations: self.steps_done,
            stop_utility: (first_view > 0).then(|| belief::stop_utility(run.q, first_view)),
            layout: run.truth.map(|(scene, _)| scene.clone()),
            steps: self.steps,
            total_cost: self.total_cost,
            target_points_at_start: None,
            processes: Vec::new(),
        }
    }
}
