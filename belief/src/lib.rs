//! Steps 3–5 of DESIGN §1 (paper eq. 12–18, §V-B–C, Algorithm 1 lines 9–26): hypotheses from
//! the registrations, the unnormalised belief update with the priors, and the stop decision.
//!
//! [`model`] holds what each class is, [`observation`] what was seen, [`weight`] the weight
//! and the priors as pure functions (the planner reuses them), [`decision`] the grasp.
//!
//! # How it works
//!
//! Steps 3–5. `params.rs` (e_T, ε_p, Q, the confidence and ruled-out floors, and why);
//! `model.rs` (per class: surface points and labels with their `NearestGrid`, the body and handle
//! apart, part hulls as half-spaces, mesh with an any-hit occlusion test (`blocks`), the hull faces
//! each point lies on (`clear_towards`: an exact skip of that test), footprint, axis, grasps);
//! `observation.rs` (what was seen, the camera's view, `Reduced`: the target and obstacle points
//! downsampled as an update weighs them, and `Evidence`: the target's KD-tree and
//! `ObservedDepth`, a coarse depth image of the observed obstacles, made once per update for every
//! hypothesis); `weight.rs`: the
//! fitness error, w = 1 − min(e/e_T, 1) and the priors — collision (observed obstacle points deep
//! in the part hulls), visibility per part (model points that should be in view, not
//! self-occluded, neither behind a primitive nor behind observed obstacle points, yet unseen),
//! unexplained (observed target points off the hypothesis's surface), table (seen table points
//! whose line of sight the hypothesis would block) — as pure functions the planner reuses.
//! `lib.rs::Belief` spawns hypotheses (one per 45° sector when only the symmetric part matched),
//! re-aligns each rotation hypothesis within its fixed sector to fit every view so far (a class's
//! rotations share their distances to its symmetric body, `BodyDistances`: the same at every turn
//! about the axis; only the handle is looked up per rotation), multiplies
//! (a later view that contradicts every hypothesis is not applied), and says when it is
//! `settled`: f ≥ Q·(1 − 1/N), the best state (same-pose hypotheses merged, and a rotation
//! held at its sector's edge with the neighbour whose minimum lies past it) holds
//! `min_confidence`, is not ruled out, fitted the last view within `accept_error` (normalised
//! confidence alone would make a lone look-alike of an object the database lacks "certain"), was
//! neither moved past `same_state` nor started afresh by the last view (`Hypothesis::moved`),
//! and — for a class with a handle — some view has shown the handle where it puts it; `fits` tells
//! "unknown" from a search that gave up. The rotation probes are kept one per viewpoint, at most
//! `max_probe_views`, so an update costs the same however long the robot has been looking. `decision.rs`: the best feasible grasp from the first of a list of
//! base poses, or "unknown".
//!
//! *Invariant*: probabilities are never renormalised (eq. 15); normalisation happens only in
//! reporting (`Belief::best`) and in the planner's expectation (eq. 21).

pub mod decision;
pub mod model;
pub mod observation;
pub mod params;
pub mod weight;

use cloud::Pose2;
use rayon::prelude::*;
use world::symmetry::REVOLVE;

pub use decision::{decide, Decision};
pub use model::{class_models, ClassModel};
pub use observation::{Camera, Evidence, Observation, Reduced};
pub use params::BeliefParams;
pub use weight::{weigh, Weighing};

/// A class's registration, as the belief takes it (the registrar's output, plain data).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub class_index: usize,
    pub pose: Pose2,
    /// The registrar's fitness error e (m).
    pub error: f32,
    /// Bit k set when symmetry label k was matched.
    pub symmetry_labels: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hypothesis {
    pub class_index: usize,
    pub pose: Pose2,
    /// The pose it was spawned at: the centre of its sector of rotations, which stays fixed so
    /// that the sectors keep tiling the turn however the poses are re-aligned.
    pub anchor: Pose2,
    /// Unnormalised probability p(φ).
    pub p: f64,
    pub last_weight: f32,
    pub last_error: f32,
    pub prior_flags: u32,
    /// Some applied view showed the asymmetric part (a handle) where this hypothesis puts it.
    pub asymmetric_seen: bool,
    /// The last applied view moved it farther than `same_state` ([`moved_apart`]), or started
    /// it afresh in place of the states the earlier views had ([`Belief::restarted`]): only
    /// one view has seen it where it stands, so it is not a state to grasp yet. A state kept
    /// (`--state`) by an older build has none: at rest.
    #[serde(default)]
    pub moved: bool,
    /// The applied views it fitted within `accept_error`, priors included: bit 0 the latest,
    /// one bit per view, the last 32 kept; a view from where the last was taken replaces it.
    #[serde(default)]
    pub fitted: u32,
    /// ... and those it fitted worse than `accept_error + outfit_margin`: clearly not well
    /// ([`outfitted`]).
    #[serde(default)]
    pub misfitted: u32,
}

/// Whether two hypotheses are one state (see `BeliefParams::same_state`).
fn same_state(
    a: &Hypothesis,
    b: &Hypothesis,
    models: &[ClassModel],
    params: &BeliefParams,
) -> bool {
    let [distance, yaw_deg] = params.same_state;
    let model = &models[a.class_index];
    let axis = model.axis.filter(|_| model.symmetric_whole);
    let (d, yaw) = a.pose.error_modulo(&b.pose, axis);
    a.class_index == b.class_index && d <= distance && yaw <= yaw_deg.to_radians()
}

/// Whether rotation hypothesis `b` is held at the edge of its sector that borders `a`'s, while
/// `a` has found its best turn inside its own: `b`'s best fit lies past its sector, in `a`'s,
/// so the two stand for one minimum of the fit, not two (see `BeliefParams::edge_joins`). A
/// duck's views fit turns 20–30° apart almost alike (w 0.87 against 0.84), and its sector
/// neighbours, each pinned at the edge nearest the truth, kept a third of the mass each view
/// after view: the class certain, the pose "unresolved" after twelve views.
fn pinned_toward(
    b: &Hypothesis,
    a: &Hypothesis,
    models: &[ClassModel],
    params: &BeliefParams,
) -> bool {
    let model = &models[b.class_index];
    let Some(axis) = model.axis.filter(|_| !model.symmetric_whole) else {
        return false;
    };
    if !params.edge_joins || params.rotations < 2 || a.class_index != b.class_index {
        return false;
    }
    let half = sector_half(params);
    // The farthest turn `best_in_sector` tries; a little less, for rounding.
    let edge = sector_steps(params) as f32 * params.sector_step - 1e-4;
    let turn = |h: &Hypothesis| cloud::pose::wrap_angle(h.pose.yaw - h.anchor.yaw);
    let (turn_b, turn_a) = (turn(b), turn(a));
    let borders =
        cloud::pose::wrap_angle(a.anchor.yaw - b.anchor.yaw - turn_b.signum() * 2.0 * half).abs()
            <= 1e-3;
    turn_b.abs() >= edge
        && turn_a.abs() < edge
        && borders
        && same_axis(
            axis_in_world(&a.anchor, axis),
            axis_in_world(&b.anchor, axis),
        )
}

/// Half a rotation hypothesis's sector: it stands for turns within ±this of its anchor (rad).
fn sector_half(params: &BeliefParams) -> f32 {
    std::f32::consts::PI / params.rotations as f32
}

/// The steps of `sector_step` each way from the anchor that [`best_in_sector`] tries.
fn sector_steps(params: &BeliefParams) -> i32 {
    (sector_half(params) / params.sector_step.max(1e-3)).floor() as i32
}

/// Whether the belief may stop ([`Belief::settled`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Settled {
    No,
    /// It would stop, but the most probable state (this hypothesis) has a handle that no view
    /// has shown: look at it first.
    Unconfirmed(usize),
    Yes,
}

/// Whether an observation was applied to the belief.
#[derive(Clone, Debug, PartialEq)]
pub enum UpdateOutcome {
    Applied,
    /// Not applied, and why (see [`Belief::update`]).
    Rejected {
        why: String,
    },
}

/// The hypotheses and their unnormalised probabilities.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Belief {
    pub hypotheses: Vec<Hypothesis>,
    /// Hypotheses at the first view: N of the paper.
    pub initial_count: usize,
    pub steps: usize,
    /// A few target points of every applied view (world frame, with the table height under
    /// them): a rotation hypothesis is re-aligned to fit all views at once, not the last one.
    /// At most `max_probe_views`, one per viewpoint.
    pub probes: Vec<Probe>,
}

/// A few target points of one view, for re-aligning rotations across views.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Probe {
    /// World frame.
    pub points: Vec<cloud::Point>,
    /// The table's height under them.
    pub table_z: f32,
    /// Where the camera was.
    pub from: [f32; 3],
}

/// Cameras closer than this (m) took the same view: a PR2's base and torso repeat to about a
/// centimetre.
const SAME_VIEWPOINT: f32 = 0.01;

/// The hypothesis fitted the last view within `accept_error` (its weight, priors included).
fn fits_well(h: &Hypothesis, params: &BeliefParams) -> bool {
    h.last_weight >= weight::weight_of_error(params.accept_error, params.e_t)
}

/// The hypothesis fitted the last view worse than `accept_error + outfit_margin`.
fn fits_clearly_worse(h: &Hypothesis, params: &BeliefParams) -> bool {
    h.last_weight < weight::weight_of_error(params.accept_error + params.outfit_margin, params.e_t)
}

/// Whether `rival` is no rival to `best` (see `BeliefParams::outfit_views`): `best` fitted each
/// of the last `outfit_views` views within `accept_error`, and `rival` fitted each of them
/// clearly worse.
fn outfitted(rival: &Hypothesis, best: &Hypothesis, params: &BeliefParams) -> bool {
    // The histories keep 32 views.
    let k = params.outfit_views.min(32);
    if k == 0 {
        return false;
    }
    let views = (u64::MAX >> (64 - k)) as u32;
    best.fitted & views == views && rival.misfitted & views == views
}

/// Q·(1 − 1/N): the utility a belief of N first-view hypotheses stops at (see
/// `BeliefParams::q`); what reports draw as the goal line.
pub fn stop_utility(q: f32, initial_count: usize) -> f64 {
    q as f64 * (1.0 - 1.0 / initial_count.max(1) as f64)
}

impl Belief {
    /// The first view's hypotheses (Algorithm 1 lines 9–14): every class with e < e_T; a class
    /// whose matched points all carry the revolve label gets one hypothesis per rotation about
    /// its axis, unless it is symmetric as a whole (its rotations are all the same state);
    /// p = 1/N. Empty when no class is under e_T.
    pub fn spawn(candidates: &[Candidate], models: &[ClassModel], params: &BeliefParams) -> Self {
        let mut poses: Vec<(usize, Pose2)> = Vec::new();
        for c in candidates.iter().filter(|c| c.error < params.e_t) {
            let model = &models[c.class_index];
            let only_symmetric = c.symmetry_labels == 1 << REVOLVE;
            match model.axis {
                Some(axis) if only_symmetric && !model.symmetric_whole => poses.extend(
                    c.pose
                        .turns_about(axis, params.rotations)
                        .into_iter()
                        .map(|p| (c.class_index, p)),
                ),
                _ => poses.push((c.class_index, c.pose)),
            }
        }
        Self::uniform(&poses)
    }

    /// Hypotheses at these (class, pose) states, each with p = 1/N, before any observation.
    pub fn uniform(poses: &[(usize, Pose2)]) -> Self {
        let p = 1.0 / poses.len().max(1) as f64;
        let hypotheses = poses
            .iter()
            .map(|&(class_index, pose)| Hypothesis {
                class_index,
                pose,
                anchor: pose,
                p,
                last_weight: 1.0,
                last_error: 0.0,
                prior_flags: 0,
                asymmetric_seen: false,
                moved: false,
                fitted: 0,
                misfitted: 0,
            })
            .collect::<Vec<_>>();
        Self {
            initial_count: hypotheses.len(),
            hypotheses,
            steps: 0,
            probes: Vec::new(),
        }
    }

    /// Eq. 15: p(φ) ← w·p(φ) for every hypothesis, never renormalised. A rotation hypothesis
    /// is first re-aligned within its sector (see `BeliefParams::sector_step`).
    ///
    /// A later observation that contradicts every hypothesis (each fits beyond e_T or violates
    /// a prior: every weight ≤ ε_p) is not applied: after a first view that some class fitted,
    /// it is far more likely a bad segment (two objects merged into the target, a handle lost
    /// behind an occluder) than proof that the target is none of them, and applying it would
    /// all but end the belief, or crown whichever hypothesis it contradicts least.
    pub fn update(
        &mut self,
        obs: &Observation,
        models: &[ClassModel],
        params: &BeliefParams,
    ) -> UpdateOutcome {
        let reduced = Reduced::new(obs, params);
        let obs = &reduced.of(obs);
        let evidence = Evidence::new(*obs, params);
        let stride = (obs.target.len() / params.sector_probe.max(1)).max(1);
        let probe: Vec<cloud::Point> = obs.target.iter().step_by(stride).copied().collect();
        let mut probes = self.probes.clone();
        let from: [f32; 3] = obs.camera.pose.translation.vector.into();
        let distance = |a: &[f32; 3]| {
            a.iter()
                .zip(&from)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f32>()
                .sqrt()
        };
        // A view from where the last one was taken shows the same surface again (a robot
        // scanning on from one spot): it replaces that view in the fit histories, as in the
        // probes, rather than counting as another view.
        let again = self
            .probes
            .last()
            .is_some_and(|p| distance(&p.from) < SAME_VIEWPOINT);
        probes.retain(|p| distance(&p.from) >= SAME_VIEWPOINT);
        probes.push(Probe {
            points: probe,
            table_z: obs.table_z,
            from,
        });
        // Past the cap, the oldest but the first (the view the hypotheses came from) go.
        while probes.len() > params.max_probe_views.max(2) {
            probes.remove(1);
        }
        let (bodies, body_of) =
            BodyDistances::shared(&self.hypotheses, models, obs, &probes, params);
        let weighings: Vec<(Pose2, Weighing)> = self
            .hypotheses
            .par_iter()
            .zip(&body_of)
            .map(|(h, body)| {
                let model = &models[h.class_index];
                let Some((axis, body)) = model.axis.zip(body.map(|k| &bodies[k])) else {
                    let pose = match model.axis {
                        None => refit_over_views(&probes, model, h, params),
                        Some(_) => h.pose,
                    };
                    return (pose, weigh(&evidence, model, &pose, params));
                };
                let pose = if params.rotations > 1 {
                    best_in_sector(&probes, &body.probes, model, h, axis, params)
                } else {
                    h.pose
                };
                // A pose that is not a turn of its anchor (made so by hand) has its body
                // elsewhere: weighed on its own.
                let shared = same_axis(axis_in_world(&pose, axis), body.axis_world)
                    .then_some(&body.target[..]);
                let w = weight::weigh_with_body(&evidence, model, &pose, params, shared);
                if w.prior_flags & weight::PRIOR_VISIBILITY != 0 && params.rotations > 1 {
                    if let Some(hidden) =
                        hidden_in_sector(&evidence, model, h, &pose, &w, axis, params, shared)
                    {
                        return hidden;
                    }
                }
                (pose, w)
            })
            .collect();
        let best_weight = weighings
            .iter()
            .map(|(_, w)| w.weight)
            .fold(0.0f32, f32::max);
        // The first view is the one the hypotheses came from: it is always applied.
        if self.steps > 0 && !weighings.is_empty() && best_weight <= params.epsilon_p {
            let best_error = weighings
                .iter()
                .map(|(_, w)| w.error)
                .fold(f32::INFINITY, f32::min);
            return UpdateOutcome::Rejected {
                why: format!(
                    "every hypothesis is contradicted (best weight {best_weight:.3}, best e = {:.1} mm)",
                    best_error * 1e3
                ),
            };
        }
        for (h, (pose, w)) in self.hypotheses.iter_mut().zip(weighings) {
            h.moved = moved_apart(&models[h.class_index], &h.pose, &pose, params);
            h.pose = pose;
            h.p *= w.weight as f64;
            h.last_weight = w.weight;
            h.last_error = w.error;
            h.prior_flags = w.prior_flags;
            h.asymmetric_seen |= w.asymmetric_seen;
            let kept = |history: u32| if again { history & !1 } else { history << 1 };
            h.fitted = kept(h.fitted) | fits_well(h, params) as u32;
            h.misfitted = kept(h.misfitted) | fits_clearly_worse(h, params) as u32;
        }
        self.steps += 1;
        self.probes = probes;
        UpdateOutcome::Applied
    }

    /// A view weighed ([`Self::update`]) and, when `may_restart` (the belief was not spawned
    /// from this very view) and the states held fit it poorly ([`Self::worth_restarting`]),
    /// replaced by a fresh start from it ([`Self::restarted`]) if one fits it clearly better.
    /// What happened, for the view's note: why the view was not applied, and the restart.
    pub fn observe(
        &mut self,
        obs: &Observation,
        candidates: &[Candidate],
        models: &[ClassModel],
        params: &BeliefParams,
        may_restart: bool,
    ) -> Option<String> {
        let outcome = self.update(obs, models, params);
        // The best fit any state held gave this view: one that fits it well takes the mass by
        // itself, with what the earlier views established.
        let (held, why) = match outcome {
            UpdateOutcome::Rejected { why } => (0.0, Some(why)),
            UpdateOutcome::Applied => (
                self.hypotheses
                    .iter()
                    .map(|h| h.last_weight)
                    .fold(0.0, f32::max),
                None,
            ),
        };
        let fresh = (may_restart && Self::worth_restarting(held, params))
            .then(|| self.restarted(candidates, obs, models, params, held))
            .flatten();
        let Some(fresh) = fresh else {
            return why;
        };
        *self = fresh;
        let before = why
            .unwrap_or_else(|| format!("the best state held fits this view at weight {held:.3}"));
        Some(format!(
            "{before}: started again from this view, which a fresh state fits better"
        ))
    }

    /// A belief spawned afresh from this view's registrations (`candidates`) and weighed by
    /// it, if one of its states fits the view well (within `accept_error`, no prior violated)
    /// and better by `restart_gain` than any state held did (`held`: the best weight this view
    /// gave one, 0 for a view that contradicted every hypothesis). Worth asking when `held` is
    /// under `restart_above`'s weight. The hypotheses of a first view that showed a sliver may
    /// all be off — a bunny fitted 2 cm and 90° wrong, a mug 7 cm off behind a box while a
    /// glass fits its body — and no later view agrees with the truth's absence; a view some
    /// class explains clearly better (registered afresh, `registrar::Registrar::follow`) is
    /// then a better start than the old states, while a bad segment (two objects merged, a lost
    /// handle) fits nothing well and leaves the belief as it was. What is lost: the earlier
    /// views' weights (the fresh states start at 1/N) and which handles they showed. The probe
    /// points of the views so far are kept, so that re-alignments still fit every view.
    fn restarted(
        &self,
        candidates: &[Candidate],
        obs: &Observation,
        models: &[ClassModel],
        params: &BeliefParams,
        held: f32,
    ) -> Option<Belief> {
        let mut fresh = Self::spawn(candidates, models, params);
        if fresh.hypotheses.is_empty() {
            return None;
        }
        fresh.probes = self.probes.clone();
        fresh.update(obs, models, params);
        for h in &mut fresh.hypotheses {
            h.moved = true;
        }
        let gain = params.restart_gain / params.e_t;
        fresh
            .hypotheses
            .iter()
            .any(|h| fits_well(h, params) && h.last_weight > held + gain)
            .then_some(fresh)
    }

    /// Whether a view whose best fit by a state held had this weight (0: it contradicted
    /// every hypothesis) is worth a fresh start ([`Self::restarted`]).
    fn worth_restarting(held: f32, params: &BeliefParams) -> bool {
        held <= 0.0
            || (params.restart_above > 0.0
                && held < weight::weight_of_error(params.restart_above, params.e_t))
    }

    /// Eq. 16: M = Σ p.
    pub fn mass(&self) -> f64 {
        self.hypotheses.iter().map(|h| h.p).sum()
    }

    /// Eq. 18: f = 1 − M.
    pub fn utility(&self) -> f64 {
        1.0 - self.mass()
    }

    /// The utility at which this belief may stop: Q·(1 − 1/N), N its hypotheses at the first
    /// view (see `BeliefParams::q`).
    pub fn stop_utility(&self, params: &BeliefParams) -> f64 {
        stop_utility(params.q, self.initial_count)
    }

    /// Whether the belief may stop (Algorithm 1 line 24): f ≥ Q·(1 − 1/N) (see
    /// `BeliefParams::q`), the most probable state holds `min_confidence` of the mass, fits
    /// the last view within `accept_error`, is not ruled out, and was neither moved by the last
    /// view farther than `same_state` nor started afresh by it (`Hypothesis::moved`: a duck
    /// started again from a fourth view was grasped 31° off the truth at 0.87, on the evidence
    /// of that view alone) — and, for a class with a handle, some view has shown the handle where
    /// that state puts it. Without that last condition the rotation is known only to lie where
    /// no view could see the handle: a sector of 45°, not a pose to grasp by its handle.
    pub fn settled(&self, models: &[ClassModel], params: &BeliefParams) -> Settled {
        if self.hypotheses.is_empty() || self.mass() <= 0.0 {
            return Settled::No;
        }
        let Some((best, confidence)) = self.best(models, params) else {
            return Settled::No;
        };
        if !self.viable(models, params)
            || !fits_well(best, params)
            || best.moved
            || self.utility() < self.stop_utility(params)
            || confidence < params.min_confidence
        {
            return Settled::No;
        }
        let confirmed = self
            .hypotheses
            .iter()
            .any(|h| same_state(best, h, models, params) && h.asymmetric_seen);
        if models[best.class_index].has_handle() && !confirmed {
            let index = self
                .hypotheses
                .iter()
                .position(|h| std::ptr::eq(h, best))
                .unwrap_or(0);
            return Settled::Unconfirmed(index);
        }
        Settled::Yes
    }

    /// [`settled`](Self::settled) is `Yes`.
    pub fn should_stop(&self, models: &[ClassModel], params: &BeliefParams) -> bool {
        self.settled(models, params) == Settled::Yes
    }

    /// Whether some state is not ruled out: its mass is at least `ruled_out` of its start 1/N.
    /// When none is, no class fits the target, however the mass left is shared out (a single
    /// candidate that every view contradicts keeps a confidence of 1).
    pub fn viable(&self, models: &[ClassModel], params: &BeliefParams) -> bool {
        let n = self.initial_count.max(1) as f64;
        self.best_state(models, params)
            .is_some_and(|(_, state, _)| state >= params.ruled_out / n)
    }

    /// Whether some class fits the target: a state is not ruled out and the most probable one
    /// fitted the last view within `accept_error`. What tells "unknown" (nothing in the
    /// database is this object) from a search that gave up.
    pub fn fits(&self, models: &[ClassModel], params: &BeliefParams) -> bool {
        self.viable(models, params)
            && self
                .best(models, params)
                .is_some_and(|(best, _)| fits_well(best, params))
    }

    /// The most probable state — the hypothesis whose own and same-state companions' mass
    /// (see `BeliefParams::same_state`; a rotation held at its sector's edge counts with the
    /// neighbour it leans on, `BeliefParams::edge_joins`) is largest, the most probable of
    /// them — and that mass's normalised share, the confidence.
    pub fn best(&self, models: &[ClassModel], params: &BeliefParams) -> Option<(&Hypothesis, f64)> {
        self.best_state(models, params)
            .map(|(h, state, reckoned)| (h, state / reckoned))
    }

    /// The most probable state ([`Self::best`]), its mass, and the mass its confidence is a
    /// share of: all of it but the hypotheses it has outfitted ([`outfitted`]).
    fn best_state(
        &self,
        models: &[ClassModel],
        params: &BeliefParams,
    ) -> Option<(&Hypothesis, f64, f64)> {
        let m = self.mass();
        if m <= 0.0 {
            return None;
        }
        let in_state = |a: &Hypothesis, b: &Hypothesis| {
            same_state(a, b, models, params) || pinned_toward(b, a, models, params)
        };
        let state_mass = |a: &Hypothesis| {
            self.hypotheses
                .iter()
                .filter(|b| in_state(a, b))
                .map(|b| b.p)
                .sum::<f64>()
        };
        // The first of equals wins: the same choice on every run.
        let mut best: Option<(&Hypothesis, f64)> = None;
        for h in &self.hypotheses {
            let s = state_mass(h);
            let better = match best {
                None => true,
                Some((b, bs)) => s > bs || (s == bs && h.p > b.p),
            };
            if better {
                best = Some((h, s));
            }
        }
        let (h, s) = best?;
        let outfitted_mass: f64 = self
            .hypotheses
            .iter()
            .filter(|r| !in_state(h, r) && outfitted(r, h, params))
            .map(|r| r.p)
            .sum();
        Some((h, s, m - outfitted_mass))
    }
}

/// Whether a view's re-alignment moved a hypothesis from `before` to `after` farther than
/// `same_state`, so that the two are not one state. For a class with an axis only the axis
/// counts: turning about it is the sector search, which the handle's being seen confirms.
fn moved_apart(model: &ClassModel, before: &Pose2, after: &Pose2, params: &BeliefParams) -> bool {
    let [distance, degrees] = params.same_state;
    match model.axis {
        Some(axis) => {
            let [a, b] = [axis_in_world(before, axis), axis_in_world(after, axis)];
            (a[0] - b[0]).hypot(a[1] - b[1]) > distance
        }
        None => {
            let (d, turn) = after.error_to(before);
            d > distance || turn > degrees.to_radians()
        }
    }
}

/// A class's symmetric body about one axis in the world: every observed target point's and
/// every probe point's distance to it, capped at the fitness cap. Turning about the axis
/// leaves a symmetric body where it is, and the rotation hypotheses of one registration all
/// turn about the same axis; so these are worked out once and shared by all of them (the
/// approximation [`best_in_sector`] makes across its angles: the body's surface samples are
/// not themselves symmetric).
struct BodyDistances {
    /// Where the axis is in the world (x, y).
    axis_world: [f32; 2],
    /// Per observed (reduced) target point.
    target: Vec<f32>,
    /// Per probe point, the probes in order.
    probes: Vec<f32>,
}

/// Axes closer than this (m) are one: the rotations of one registration put it in the same
/// place but for rounding.
const SAME_AXIS: f32 = 1e-5;

fn axis_in_world(pose: &Pose2, axis: [f32; 2]) -> [f32; 2] {
    let w = pose.transform_point(&cloud::Point::new(axis[0], axis[1], 0.0));
    [w.x, w.y]
}

fn same_axis(a: [f32; 2], b: [f32; 2]) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) <= SAME_AXIS
}

impl BodyDistances {
    /// The distances for every hypothesis of a class with a body and a handle, and per
    /// hypothesis the index of its own (none for the other classes).
    fn shared(
        hypotheses: &[Hypothesis],
        models: &[ClassModel],
        obs: &Observation,
        probes: &[Probe],
        params: &BeliefParams,
    ) -> (Vec<BodyDistances>, Vec<Option<usize>>) {
        // (class, its parts, the first member's anchor, the axis in the world), in hypothesis
        // order.
        let mut groups: Vec<(usize, &model::Parts, Pose2, [f32; 2])> = Vec::new();
        let body_of: Vec<Option<usize>> = hypotheses
            .iter()
            .map(|h| {
                let model = &models[h.class_index];
                let (axis, parts) = model.axis.zip(model.parts.as_ref())?;
                let w = axis_in_world(&h.anchor, axis);
                let found = groups
                    .iter()
                    .position(|&(c, _, _, a)| c == h.class_index && same_axis(a, w));
                Some(found.unwrap_or_else(|| {
                    groups.push((h.class_index, parts, h.anchor, w));
                    groups.len() - 1
                }))
            })
            .collect();
        let cap = params.fitness_cap;
        let bodies = groups
            .par_iter()
            .map(|&(_, parts, anchor, axis_world)| {
                let inv = anchor.inverse();
                let distances = |table_z: f32, points: &[cloud::Point]| {
                    let to_anchor = inv.lifted(-table_z);
                    points
                        .iter()
                        .map(|p| {
                            parts
                                .body
                                .nearest_within(&to_anchor.apply(p), cap)
                                .map_or(cap, |(_, d)| d)
                        })
                        .collect::<Vec<f32>>()
                };
                BodyDistances {
                    axis_world,
                    target: distances(obs.table_z, obs.target),
                    // The probes serve the sector search alone.
                    probes: if params.rotations > 1 {
                        probes
                            .iter()
                            .flat_map(|probe| distances(probe.table_z, &probe.points))
                            .collect()
                    } else {
                        Vec::new()
                    },
                }
            })
            .collect();
        (bodies, body_of)
    }
}

/// A rotation hypothesis stands for its sector (see `BeliefParams::sector_step`); when the view
/// did not show its distinguishing part where its pose puts it (the visibility prior fired), a
/// turn within the sector that keeps that part out of view and fits as well is the hypothesis
/// this view speaks for — the nearest such turn. Without it the rotation nearest the truth,
/// up to π/rotations off, is ruled out by a view from which the true handle is just hidden
/// (its own handle just visible), each rotation of a mug by one view or another, and a
/// handle-less class wins with confidence.
#[allow(clippy::too_many_arguments)]
fn hidden_in_sector(
    evidence: &Evidence,
    model: &ClassModel,
    h: &Hypothesis,
    pose: &Pose2,
    at_pose: &weight::Weighing,
    axis: [f32; 2],
    params: &BeliefParams,
    shared: Option<&[f32]>,
) -> Option<(Pose2, weight::Weighing)> {
    // Twice the re-alignment's step: a handle's visibility changes over several degrees, and
    // each turn tried costs a visibility test (the whole weighing only for one that passes).
    let step = 2.0 * params.sector_step.max(1e-3);
    let steps = (sector_half(params) / step).floor() as i32;
    let from = cloud::pose::wrap_angle(pose.yaw - h.anchor.yaw);
    let mut turns: Vec<f32> = (-steps..=steps).map(|k| k as f32 * step).collect();
    // Nearest first: the first that passes is the one.
    turns.sort_by(|a, b| (a - from).abs().total_cmp(&(b - from).abs()));
    // In parallel, the first in order kept: one hypothesis's turns can be most of an update,
    // and the other hypotheses leave a core idle.
    turns.into_par_iter().find_map_first(|angle| {
        let turned = h.anchor.rotated_about(axis, angle);
        if weight::unseen_violation(evidence, model, &turned, params) {
            return None;
        }
        let w = weight::weigh_with_body(evidence, model, &turned, params, shared);
        let hidden = w.prior_flags & weight::PRIOR_VISIBILITY == 0;
        (hidden && w.error <= at_pose.error + params.sector_min_gain).then_some((turned, w))
    })
}

/// The rotation of the hypothesis's anchor about `axis` within ±π/rotations that fits the
/// probe points of every view best (mean of the views' fitness errors), if it fits better than
/// its current pose by `sector_min_gain`; else the current pose. `to_body` is each probe
/// point's distance to the body ([`BodyDistances`]). Views that do not show the asymmetric
/// part fit every rotation alike and must not move the hypothesis: noise would walk it about
/// its sector, away from where the views that did show the handle put it.
fn best_in_sector(
    probes: &[Probe],
    to_body: &[f32],
    model: &ClassModel,
    h: &Hypothesis,
    axis: [f32; 2],
    params: &BeliefParams,
) -> Pose2 {
    let (current, anchor) = (&h.pose, &h.anchor);
    let steps = sector_steps(params);
    let Some(parts) = &model.parts else {
        return *current;
    };
    // Every probe point in the anchor's object frame, with its distance to the body (the same
    // at every rotation about the axis).
    let inv = anchor.inverse();
    let points: Vec<(cloud::Point, f32)> = probes
        .iter()
        .flat_map(|probe| {
            let to_anchor = inv.lifted(-probe.table_z);
            probe.points.iter().map(move |p| to_anchor.apply(p))
        })
        .zip(to_body.iter().copied())
        .collect();
    if points.is_empty() {
        return *current;
    }
    // Points that no turn brings nearer the handle than the body add the same at every angle.
    let (fixed, turning): (Vec<_>, Vec<_>) = points
        .iter()
        .partition(|(q, to_body)| parts.handle_beyond_at_any_turn(q, axis, *to_body));
    let fixed_sum: f32 = fixed.iter().map(|(_, to_body)| to_body).sum();
    // The mean distance to the model turned by `angle` about the axis (from the anchor).
    let score = |angle: f32| {
        let (s, c) = (-angle).sin_cos();
        let sum: f32 = fixed_sum
            + turning
                .iter()
                .map(|(q, to_body)| {
                    let (x, y) = (q.x - axis[0], q.y - axis[1]);
                    let turned =
                        cloud::Point::new(axis[0] + c * x - s * y, axis[1] + s * x + c * y, q.z);
                    parts.surface_distance(&turned, *to_body)
                })
                .sum::<f32>();
        sum / points.len() as f32
    };
    let at_current = cloud::pose::wrap_angle(current.yaw - anchor.yaw);
    let mut best = (*current, score(at_current) - params.sector_min_gain);
    for k in -steps..=steps {
        let angle = k as f32 * params.sector_step;
        let s = score(angle);
        if s < best.1 {
            best = (anchor.rotated_about(axis, angle), s);
        }
    }
    best.0
}

/// A class with no revolve axis (a bunny) has nothing to turn its hypotheses about: each is a
/// registration record of the first view, and a view showing little of the object fits it a
/// centimetre or two and tens of degrees off. So each later view re-fits it to the probe
/// points of every view so far at once — ICP in (x, y, yaw) from its current pose — and keeps
/// the fit if it explains them better by `sector_min_gain` and stays within `refit_reach` of
/// where it was spawned (it stays near the minimum it was found in; two that meet are one
/// state to `Belief::best`, within `same_state`).
fn refit_over_views(
    probes: &[Probe],
    model: &ClassModel,
    h: &Hypothesis,
    params: &BeliefParams,
) -> Pose2 {
    let world: Vec<(cloud::Point, f32)> = probes
        .iter()
        .flat_map(|probe| probe.points.iter().map(|p| (*p, probe.table_z)))
        .collect();
    if world.is_empty() {
        return h.pose;
    }
    let cap = params.fitness_cap;
    // Each probe point in the object frame of `pose` (z above its table).
    let in_frame = |pose: &Pose2| {
        let inv = pose.inverse();
        world
            .iter()
            .map(move |(p, table_z)| inv.lifted(-table_z).apply(p))
    };
    let mean_distance = |pose: &Pose2| {
        in_frame(pose)
            .map(|q| {
                model
                    .surface
                    .nearest_within(&q, cap)
                    .map_or(cap, |(_, d)| d)
            })
            .sum::<f32>()
            / world.len() as f32
    };
    let [reach, reach_deg] = params.refit_reach;
    let mut pose = h.pose;
    for _ in 0..params.refit_iterations {
        let pairs: Vec<([f32; 2], [f32; 2])> = in_frame(&pose)
            .zip(&world)
            .filter_map(|(q, (p, _))| {
                let (i, _) = model
                    .surface
                    .nearest_within(&q, params.refit_pair_distance)?;
                let m = model.points[i];
                Some(([m.x, m.y], [p.x, p.y]))
            })
            .collect();
        let Some(next) = Pose2::from_pairs(&pairs) else {
            break;
        };
        let (moved, turned) = next.error_to(&pose);
        pose = next;
        if moved < 1e-4 && turned < 1e-4 {
            break;
        }
    }
    let (d, yaw) = pose.error_to(&h.anchor);
    let within = d <= reach && yaw <= reach_deg.to_radians();
    if within && mean_distance(&pose) < mean_distance(&h.pose) - params.sector_min_gain {
        pose
    } else {
        h.pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::Database;

    fn pose(x: f32, y: f32, yaw: f32) -> Pose2 {
        Pose2 { x, y, yaw }
    }

    fn models() -> (Vec<ClassModel>, usize) {
        let db = Database::builtin();
        let glass = db.index_of("drinking_glass").unwrap();
        (class_models(&db), glass)
    }

    #[test]
    fn a_state_not_at_rest_is_not_grasped() {
        let (models, glass) = models();
        let params = BeliefParams::default();
        let pose = pose(0.1, -0.2, 0.3);
        let mut belief = Belief::uniform(&[(glass, pose)]);
        assert_eq!(belief.settled(&models, &params), Settled::Yes);
        belief.hypotheses[0].moved = true;
        assert_eq!(belief.settled(&models, &params), Settled::No);
    }

    #[test]
    fn a_rotation_held_at_its_sector_edge_joins_the_neighbour_that_found_its_best_turn_inside() {
        let db = Database::builtin();
        let models = class_models(&db);
        let mug = db.index_of("mug").unwrap();
        let mut params = BeliefParams::default();
        let axis = models[mug].axis.expect("the mug has an axis");
        let start = pose(0.1, -0.2, 0.3);
        let mut belief = Belief::uniform(
            &start
                .turns_about(axis, params.rotations)
                .into_iter()
                .map(|p| (mug, p))
                .collect::<Vec<_>>(),
        );
        let edge = sector_steps(&params) as f32 * params.sector_step;
        let turn = |h: &mut Hypothesis, angle: f32| h.pose = h.anchor.rotated_about(axis, angle);
        // Sector 1 found its best turn inside; sector 0 is held at the edge it shares with 1,
        // sector 2 at the edge it shares with 3 (away from 1); the rest hold nothing.
        let hs = &mut belief.hypotheses;
        turn(&mut hs[1], 0.1);
        turn(&mut hs[0], edge);
        turn(&mut hs[2], edge);
        for (h, p) in hs.iter_mut().zip([0.3, 0.4, 0.3]) {
            h.p = p;
        }
        for h in &mut hs[3..] {
            h.p = 0.0;
        }
        let (best, share) = belief.best(&models, &params).unwrap();
        assert_eq!(best.anchor, belief.hypotheses[1].anchor);
        assert!((share - 0.7).abs() < 1e-9, "{share}");
        // Inside its sector, not at the edge: a state of its own.
        turn(&mut belief.hypotheses[0], edge - 2.0 * params.sector_step);
        assert!((belief.best(&models, &params).unwrap().1 - 0.4).abs() < 1e-9);
        turn(&mut belief.hypotheses[0], edge);
        // The neighbour held at its far edge found no minimum inside either.
        turn(&mut belief.hypotheses[1], edge);
        assert!((belief.best(&models, &params).unwrap().1 - 0.4).abs() < 1e-9);
        turn(&mut belief.hypotheses[1], 0.1);
        params.edge_joins = false;
        assert!((belief.best(&models, &params).unwrap().1 - 0.4).abs() < 1e-9);
    }

    #[test]
    fn a_state_that_fitted_the_last_views_well_outfits_a_rival_that_fitted_each_clearly_worse() {
        let db = Database::builtin();
        let models = class_models(&db);
        let mug = db.index_of("mug").unwrap();
        let mut params = BeliefParams::default();
        assert_eq!(params.outfit_views, 3);
        let mut belief = Belief::uniform(&[
            (mug, pose(0.1, -0.2, 0.3)),
            (mug, pose(0.1, -0.2, 0.3 + std::f32::consts::PI)),
            (mug, pose(0.2, -0.2, 0.3)),
        ]);
        let hs = &mut belief.hypotheses;
        for (h, (p, fitted, misfitted)) in hs.iter_mut().zip([
            (0.5, 0b1111, 0),
            (0.3, 0b1000, 0b0111),
            (0.2, 0b0100, 0b1011),
        ]) {
            (h.p, h.fitted, h.misfitted) = (p, fitted, misfitted);
        }
        let share = |b: &Belief, params: &BeliefParams| b.best(&models, params).unwrap().1;
        // The flip fitted each of the last three views clearly worse: its mass does not count;
        // the third missed one of them by less (bit 2 clear), so it does.
        assert!((share(&belief, &params) - 0.5 / 0.7).abs() < 1e-9);
        // The best state missed the latest view: nothing is dismissed.
        belief.hypotheses[0].fitted = 0b1110;
        assert!((share(&belief, &params) - 0.5).abs() < 1e-9);
        belief.hypotheses[0].fitted = 0b1111;
        // Only two views asked of the third: it is dismissed too.
        params.outfit_views = 2;
        assert!((share(&belief, &params) - 1.0).abs() < 1e-9);
        params.outfit_views = 0;
        assert!((share(&belief, &params) - 0.5).abs() < 1e-9);
        // Whether a state is ruled out reads its own mass (here 2.5·10⁻⁴ against the floor
        // 10⁻³/3), not its share of the mass reckoned (the whole 5·10⁻⁴).
        params.outfit_views = 2;
        for h in &mut belief.hypotheses {
            h.p *= 5e-4;
        }
        assert!((share(&belief, &params) - 1.0).abs() < 1e-9);
        assert!(!belief.viable(&models, &params));
    }

    #[test]
    fn moving_apart_is_measured_modulo_the_axis() {
        let (mut models, glass) = models();
        let params = BeliefParams::default();
        let [reach, degrees] = params.same_state;
        let before = pose(0.1, -0.2, 0.3);
        let axis = models[glass].axis.expect("the glass has an axis");
        let turned = before.rotated_about(axis, 1.0);
        let shifted = |d: f32| pose(before.x + d, before.y, before.yaw);
        let glass_model = &models[glass];
        assert!(!moved_apart(glass_model, &before, &turned, &params));
        assert!(!moved_apart(
            glass_model,
            &before,
            &shifted(0.5 * reach),
            &params
        ));
        assert!(moved_apart(
            glass_model,
            &before,
            &shifted(2.0 * reach),
            &params
        ));
        // Without an axis, a turn past `same_state` is a move.
        models[glass].axis = None;
        let no_axis = &models[glass];
        let turn = |deg: f32| pose(before.x, before.y, before.yaw + deg.to_radians());
        assert!(!moved_apart(
            no_axis,
            &before,
            &turn(0.5 * degrees),
            &params
        ));
        assert!(moved_apart(no_axis, &before, &turn(2.0 * degrees), &params));
        assert!(moved_apart(
            no_axis,
            &before,
            &shifted(2.0 * reach),
            &params
        ));
    }
}
