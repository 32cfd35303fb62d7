//! Step 6 of DESIGN §1 (paper eq. 10, 19–23, Algorithm 1 lines 24–36): when the belief has not
//! stopped, where the robot should look next — greedy by expected marginal utility per cost,
//! or one of the baselines (breadth-first, random).
//!
//! [`actions`] is the action grid and eq. 10, [`visibility`] the virtual observation,
//! [`gain`] Δ(a); this file strings them into the next command.
//!
//! # How it works
//!
//! Step 6. `params.rs` (policy, action grid, eq. 10's c_θ, c_h, c_0 in seconds, sampling);
//! `actions.rs` (the grid of base angles about the start × torso levels, the cost, the BFS order);
//! `visibility.rs` (the virtual observation: each class sampled per part as the belief samples
//! it, self-occlusion looked up per direction bin in the object frame and cast once per sample
//! and bin, on demand, then kept; primitives near the lines of sight); `gain.rs` (Δ(a), eq.
//! 21–23 with the normalised belief, on what a view would show that no earlier view showed;
//! `expected_gain` is the sum itself; `Bounds` bound it from the hypotheses holding most of
//! the mass, so that greedy predicts in full only the views that could win); `search.rs`
//! (while no view has shown the target: the view expected to show most of the hint's place per
//! cost); `optimal.rs` (small abstract instances of the problem: greedy against the optimal adaptive policy by memoised exhaustive search, and §IV-C's bound);
//! `lib.rs::Planner::next`: grasp when settled (from where the robot stands, else the nearest
//! grid pose that reaches), a verification view when only the handle is unconfirmed, else the
//! policy (greedy argmax Δ/c, BFS, random) or give up.
//!
//! *Invariant*: the planner never changes the belief; it weighs predictions with the belief's own
//! functions (`too_many_unseen`, `too_many_unexplained`, `weight_of_error`), so that what it
//! expects a view to do is what the belief will do with it. The pose the robot is at gains exactly
//! 0. Choices go to the first of equals, so they do not depend on the thread count.

pub mod actions;
pub mod gain;
pub mod optimal;
pub mod params;
pub mod search;
pub mod visibility;

use std::sync::Arc;

use belief::{decide, Belief, BeliefParams, Camera, ClassModel, Decision, Hypothesis, Settled};
use cloud::{Pose2, Primitive};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use world::sim::CameraParams;
use world::{Rig, RobotPose};

pub use actions::{action_grid, bfs_order, cost, same_pose, Action};
pub use params::{ActionParams, CostParams, PlannerParams, Policy};
use visibility::{ClassView, Placed};

/// What the robot should do next.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    Move {
        to: RobotPose,
        /// Δ(a): the mass the view is expected to remove.
        expected_gain: f64,
        /// c(a), eq. 10.
        cost: f32,
    },
    Grasp {
        class_index: usize,
        pose: Pose2,
        /// Gripper pose in the world frame.
        grasp: Isometry3<f32>,
        /// The state's normalised probability.
        confidence: f64,
        /// Where the robot stands to grasp (where it is, when it can reach from there).
        from: RobotPose,
        /// The motion to get there (eq. 10 without c_0).
        cost: f32,
    },
    GiveUp {
        why: String,
    },
}

/// The world as the planner sees it at one step.
pub struct Situation<'a> {
    pub belief: &'a Belief,
    pub primitives: &'a [Primitive],
    /// Table top under the target (m).
    pub table_z: f32,
    /// Every pose observed from, in order; the last is where the robot is.
    pub history: &'a [RobotPose],
    /// Where the robot can stand around this table.
    pub rig: &'a Rig,
    /// The target's size as at least two views showed it (per component the second largest
    /// over the views; `PlanState::target_size_again`): horizontal span and height above the
    /// table (m); `None` before two views showed it. One view's segment may hold a neighbour.
    pub target_size: Option<[f32; 2]>,
    /// How many of the views in `history` showed the target (those that looked for it and
    /// found nothing do not count towards "unknown").
    pub target_views: usize,
}

pub struct Planner<'m> {
    pub models: &'m [ClassModel],
    classes: Arc<[ClassView]>,
    pub params: PlannerParams,
    pub belief_params: BeliefParams,
    pub camera: CameraParams,
}

impl<'m> Planner<'m> {
    /// Builds each class's sampling (its self-occlusion table fills as views are predicted,
    /// and is kept for every later step and scene).
    pub fn new(
        models: &'m [ClassModel],
        camera: CameraParams,
        params: PlannerParams,
        belief_params: BeliefParams,
    ) -> Self {
        let classes = Self::views_of(models, &params);
        Self::with_views(models, classes.into(), camera, params, belief_params)
    }

    /// The planner over class views built before, one per model in order, as
    /// [`Planner::filled_views`] gives them (shared by planners of several policies).
    pub fn with_views(
        models: &'m [ClassModel],
        classes: Arc<[ClassView]>,
        camera: CameraParams,
        params: PlannerParams,
        belief_params: BeliefParams,
    ) -> Self {
        Self {
            models,
            classes,
            params,
            belief_params,
            camera,
        }
    }

    /// Each class's view, its self-occlusion table to be cast as planning asks.
    pub fn views_of(models: &[ClassModel], params: &PlannerParams) -> Vec<ClassView> {
        models
            .iter()
            .map(|m| ClassView::new(m, params.samples, params.direction_bin_deg))
            .collect()
    }

    /// Each class's view with its whole self-occlusion table cast, for the cache: a planner over
    /// them never casts.
    pub fn filled_views(
        models: &[ClassModel],
        params: &PlannerParams,
        belief_params: &BeliefParams,
    ) -> Vec<ClassView> {
        let views = Self::views_of(models, params);
        for (view, m) in views.iter().zip(models) {
            view.fill(m, belief_params.visibility.self_margin);
        }
        views
    }

    pub fn camera_at(&self, rig: &Rig, robot: RobotPose) -> Camera {
        Camera::new(rig.sensor_pose(robot), &self.camera)
    }

    /// The action grid about the first pose of `history`.
    pub fn actions(&self, history: &[RobotPose]) -> Vec<Action> {
        match history.first() {
            Some(&start) => action_grid(start, &self.params.actions),
            None => Vec::new(),
        }
    }

    /// The hypotheses a prediction weighs: those holding at least `min_share` of the mass.
    pub(crate) fn taking_part<'s>(&self, s: &'s Situation) -> Vec<&'s Hypothesis> {
        let mass = s.belief.mass();
        (s.belief.hypotheses.iter())
            .filter(|h| mass > 0.0 && h.p / mass >= self.params.min_share)
            .collect()
    }

    /// Δ(a) for moving to each of `to` (eq. 21–23).
    pub fn expected_gains(&self, s: &Situation, to: &[RobotPose]) -> Vec<f64> {
        self.gains_over(s, &self.taking_part(s), to)
    }

    /// Δ(a) for each of `to`, predicted over `hypotheses` alone (their mass normalising).
    fn gains_over(&self, s: &Situation, hypotheses: &[&Hypothesis], to: &[RobotPose]) -> Vec<f64> {
        let past: Vec<Camera> = s
            .history
            .iter()
            .map(|&r| self.camera_at(s.rig, r))
            .collect();
        let prediction = gain::Prediction {
            placed: hypotheses
                .iter()
                .map(|h| {
                    Placed::new(
                        &self.models[h.class_index],
                        &self.classes[h.class_index],
                        h.pose,
                        s.table_z,
                    )
                })
                .collect(),
            p: hypotheses.iter().map(|h| h.p).collect(),
            primitives: s.primitives,
            past: &past,
        };
        let cameras: Vec<Camera> = to.iter().map(|&r| self.camera_at(s.rig, r)).collect();
        gain::expected_gains(&prediction, &cameras, &self.belief_params)
    }

    /// The next command: grasp when the belief stops (Algorithm 1 lines 24–26), else the next
    /// view by the policy, or give up.
    pub fn next(&self, s: &Situation) -> Command {
        let Some(&here) = s.history.last() else {
            return Command::GiveUp {
                why: "no observation yet".into(),
            };
        };
        if !s.belief.viable(self.models, &self.belief_params) {
            return self.look_before_unknown(s, here);
        }
        match s.belief.settled(self.models, &self.belief_params) {
            // Settled on a sliver: greedy looks closer first; the baselines keep to their order
            // (a duck was grasped as a bunny at 0.90 on one view's 445 points).
            Settled::Yes => {
                // Past the last observation there is no looking again.
                let sliver = (s.history.len() < self.params.max_observations)
                    .then(|| s.belief.best(self.models, &self.belief_params))
                    .flatten()
                    .and_then(|(h, _)| self.on_a_sliver(s, h));
                match (self.params.policy, sliver) {
                    (_, None) => return self.grasp(s, here),
                    (Policy::Greedy, Some(w)) => {
                        return self
                            .look_closer(s, here, w)
                            .unwrap_or_else(|| self.grasp(s, here))
                    }
                    _ => {}
                }
            }
            // The baselines keep to their order until a view happens to show the handle.
            Settled::Unconfirmed(best) if self.params.policy == Policy::Greedy => {
                return self
                    .verify(s, here, best)
                    .unwrap_or_else(|| self.grasp(s, here));
            }
            _ => {}
        }
        if s.history.len() >= self.params.max_observations {
            return Command::GiveUp {
                why: format!(
                    "the belief has not settled after {} observations (f = {:.3}); {}",
                    s.history.len(),
                    s.belief.utility(),
                    self.what_is_known(s.belief)
                ),
            };
        }
        let grid = self.actions(s.history);
        let unvisited = |a: &Action| !s.history.iter().any(|&h| same_pose(h, a.robot));
        let chosen = match self.params.policy {
            // No view predicted to help while the belief has not settled: the prediction is
            // missing something (a surface no view has seen, a part the segmenter cut off), so
            // look from a new side, then at what no view has shown, before giving up.
            Policy::Greedy => self
                .greedy(s, &grid, here)
                .or_else(|| self.new_side_view(s, here).map(|to| (to, 0.0)))
                .or_else(|| self.show_unseen(s, here).map(|to| (to, 0.0))),
            Policy::Bfs => bfs_order(&grid, s.history[0])
                .into_iter()
                .map(|k| grid[k])
                .find(unvisited)
                .map(|a| (a.robot, self.expected_gains(s, &[a.robot])[0])),
            Policy::Random => {
                let open: Vec<Action> = grid.iter().copied().filter(unvisited).collect();
                let mut rng =
                    ChaCha8Rng::seed_from_u64(self.params.seed ^ ((s.history.len() as u64) << 32));
                (!open.is_empty())
                    .then(|| open[rng.random_range(0..open.len())])
                    .map(|a| (a.robot, self.expected_gains(s, &[a.robot])[0]))
            }
        };
        match chosen {
            Some((to, expected_gain)) => Command::Move {
                to,
                expected_gain,
                cost: cost(here, to, &self.params.cost),
            },
            None => Command::GiveUp {
                why: match self.params.policy {
                    Policy::Greedy => format!(
                        "no view is expected to tell the hypotheses apart, nor to show {:.0} % of \
                         their surface that no view has shown; {}",
                        100.0 * self.params.unseen_min_share,
                        self.what_is_known(s.belief)
                    ),
                    _ => format!(
                        "every pose has been visited; {}",
                        self.what_is_known(s.belief)
                    ),
                },
            },
        }
    }

    /// What the belief does hold when the planner gives up: the leading class's share of the
    /// mass and its most probable state's, so that a user reads "the class is known, its pose
    /// is not" apart from "the class is not known either".
    fn what_is_known(&self, belief: &Belief) -> String {
        let mass = belief.mass();
        let Some((best, state_share)) = belief.best(self.models, &self.belief_params) else {
            return "no state holds any mass".into();
        };
        let class_mass: f64 = belief
            .hypotheses
            .iter()
            .filter(|h| h.class_index == best.class_index)
            .map(|h| h.p)
            .sum();
        let name = self
            .models
            .get(best.class_index)
            .map_or("?", |m| m.name.as_str());
        format!(
            "{name} holds {:.0} % of the mass, its most probable pose {:.0} %",
            100.0 * class_mass / mass,
            100.0 * state_share
        )
    }

    /// No class fits what the views so far showed. "Unknown" only once the target was seen
    /// from `views_before_unknown` views, or two views showed it larger than every class; until
    /// then, the view that shows it from a new side (its bearing at least `new_side_deg` from
    /// every view taken) for the least motion per degree of novelty.
    fn look_before_unknown(&self, s: &Situation, here: RobotPose) -> Command {
        let largest = self.models.iter().fold([0.0f32; 2], |m, c| {
            [m[0].max(2.0 * c.radius), m[1].max(c.height)]
        });
        let factor = self.params.larger_than_classes;
        if let Some([span, height]) = s.target_size {
            if span > factor * largest[0] || height > factor * largest[1] {
                return Command::GiveUp {
                    why: format!(
                        "no class fits the target: it is {:.0} mm across and {:.0} mm high, more \
                         than every class ({:.0} × {:.0} mm at most)",
                        span * 1e3,
                        height * 1e3,
                        largest[0] * 1e3,
                        largest[1] * 1e3
                    ),
                };
            }
        }
        let seen = s.target_views;
        if seen >= self.params.views_before_unknown {
            return Command::GiveUp {
                why: format!("no class fits the target, seen from {seen} views"),
            };
        }
        match self.new_side_view(s, here) {
            Some(to) => Command::Move {
                to,
                expected_gain: 0.0,
                cost: cost(here, to, &self.params.cost),
            },
            None => Command::GiveUp {
                why: format!(
                    "no class fits the target, and no view shows it from a new side after {seen}"
                ),
            },
        }
    }

    /// The view that shows the target from a new side — its bearing about the table at least
    /// `new_side_deg` from every view taken — for the least motion per degree of novelty (the
    /// first of equals in grid order); `None` when every bearing has been looked from.
    fn new_side_view(&self, s: &Situation, here: RobotPose) -> Option<RobotPose> {
        let min_gap = self.params.new_side_deg.to_radians();
        let gap = |a: &Action| {
            (s.history.iter())
                .map(|h| cloud::pose::wrap_angle(a.robot.theta - h.theta).abs())
                .fold(f32::INFINITY, f32::min)
        };
        self.actions(s.history)
            .into_iter()
            .filter_map(|a| {
                let g = gap(&a);
                (g >= min_gap).then(|| {
                    (
                        a.robot,
                        g / cost(here, a.robot, &self.params.cost).max(1e-3),
                    )
                })
            })
            // The first of equals in grid order: deterministic.
            .fold(
                None,
                |best: Option<(RobotPose, f32)>, (to, score)| match best {
                    Some((_, b)) if b >= score => best,
                    _ => Some((to, score)),
                },
            )
            .map(|(to, _)| to)
    }

    /// The decision (Algorithm 1 lines 25–26), grasped from where the robot stands if it can
    /// be, else from the grid pose nearest in motion from which it can.
    fn grasp(&self, s: &Situation, here: RobotPose) -> Command {
        let mut stands = vec![here];
        let mut grid: Vec<RobotPose> = self.actions(s.history).iter().map(|a| a.robot).collect();
        grid.sort_by(|a, b| {
            cost(here, *a, &self.params.cost).total_cmp(&cost(here, *b, &self.params.cost))
        });
        stands.extend(grid);
        let bases: Vec<_> = stands.iter().map(|&r| s.rig.base(r)).collect();
        match decide(
            s.belief,
            self.models,
            s.table_z,
            s.primitives,
            &bases,
            &self.belief_params,
        ) {
            Decision::Grasp {
                class_index,
                pose,
                grasp,
                confidence,
                base,
            } => {
                let from = stands[base];
                Command::Grasp {
                    class_index,
                    pose,
                    grasp,
                    confidence,
                    from,
                    // The move to the grasping pose, without the observation's c_0.
                    cost: if base == 0 {
                        0.0
                    } else {
                        cost(here, from, &self.params.cost) - self.params.cost.c_0
                    },
                }
            }
            Decision::Unknown { why } => Command::GiveUp { why },
        }
    }

    /// argmax Δ(a)/c(a) over the grid (Algorithm 1 line 35); the first of equals wins, so the
    /// choice does not depend on the thread count.
    fn greedy(&self, s: &Situation, grid: &[Action], here: RobotPose) -> Option<(RobotPose, f64)> {
        let to: Vec<RobotPose> = grid.iter().map(|a| a.robot).collect();
        let costs: Vec<f64> = (to.iter())
            .map(|&robot| cost(here, robot, &self.params.cost) as f64)
            .collect();
        let floor = self.params.min_gain * s.belief.mass();
        let gains = self.gains_that_could_win(s, &to, &costs, floor);
        let mut best: Option<(RobotPose, f64, f64)> = None;
        for ((&robot, &c), g) in to.iter().zip(&costs).zip(gains) {
            let Some(g) = g.filter(|&g| g > floor) else {
                continue;
            };
            let ratio = g / c;
            if best.is_none_or(|b| ratio > b.2) {
                best = Some((robot, g, ratio));
            }
        }
        best.map(|(r, g, _)| (r, g))
    }

    /// Δ(a) for each of `to` that could have the greatest Δ per cost (`costs`) above `floor`,
    /// `None` for the others: [`gain::Bounds`] from the hypotheses that hold most of the mass,
    /// then the exact Δ (that of [`Self::expected_gains`], bit for bit) of the actions whose
    /// bound reaches the best. The same choice as over every action's Δ, for a fraction of
    /// the work when the belief has all but ruled out most hypotheses.
    fn gains_that_could_win(
        &self,
        s: &Situation,
        to: &[RobotPose],
        costs: &[f64],
        floor: f64,
    ) -> Vec<Option<f64>> {
        let taking_part = self.taking_part(s);
        let p: Vec<f64> = taking_part.iter().map(|h| h.p).collect();
        // The bounds hold while every predicted weight lies in [0, 1] and costs are positive.
        let b = &self.belief_params;
        let bounded = b.e_t > 0.0
            && (0.0..=1.0).contains(&b.epsilon_p)
            && costs.iter().all(|&c| c > 0.0 && c.is_finite());
        let Some(bounds) = gain::Bounds::new(&p).filter(|_| bounded) else {
            return (self.gains_over(s, &taking_part, to).into_iter())
                .map(Some)
                .collect();
        };
        let heavy: Vec<&Hypothesis> = bounds.heavy.iter().map(|&k| taking_part[k]).collect();
        let heavy_gains = self.gains_over(s, &heavy, to);
        let lower: Vec<f64> = heavy_gains.iter().map(|&g| bounds.lower(g)).collect();
        let upper: Vec<f64> = heavy_gains.iter().map(|&g| bounds.upper(g)).collect();
        let open = gain::could_win(&lower, &upper, costs, floor);
        let open_to: Vec<RobotPose> = open.iter().map(|&k| to[k]).collect();
        let mut gains = vec![None; to.len()];
        for (k, g) in open
            .into_iter()
            .zip(self.gains_over(s, &taking_part, &open_to))
        {
            gains[k] = Some(g);
        }
        gains
    }
}
