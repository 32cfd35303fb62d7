//! Views chosen by what they newly show of objects placed where the belief or the user puts
//! them: the hint's place while no view has shown the target, the leading state while the views
//! so far showed only a sliver of it, the handle of a state that is settled but for it, and the
//! states' unseen surface when no view is predicted to tell them apart.

use belief::{Camera, Hypothesis};
use cloud::{Point, Pose2};
use world::symmetry::ASYMMETRIC;
use world::RobotPose;

use crate::actions::{cost, same_pose};
use crate::visibility::Placed;
use crate::{Command, Planner, Situation};

/// One object the view should show, which of its samples count, and which of them the views
/// taken could already show.
pub(crate) struct Wanted<'a> {
    placed: Placed<'a>,
    counts: Box<dyn Fn(usize) -> bool + 'a>,
    /// What one shown sample is worth: 1 to count samples, 1 / n for a share of n.
    unit: f64,
    before: Vec<bool>,
}

impl Planner<'_> {
    fn past_cameras(&self, s: &Situation) -> Vec<Camera> {
        (s.history.iter())
            .map(|&r| self.camera_at(s.rig, r))
            .collect()
    }

    fn wanted<'a>(
        &self,
        s: &Situation,
        past: &[Camera],
        placed: Placed<'a>,
        counts: Box<dyn Fn(usize) -> bool + 'a>,
        unit: f64,
    ) -> Wanted<'a> {
        let margin = self.belief_params.visibility.self_margin;
        let before = placed.visible_from_any(past, s.primitives, margin);
        Wanted {
            placed,
            counts,
            unit,
            before,
        }
    }

    /// A move to `to`, its expected gain Δ(a) as the greedy choice would weigh it.
    fn move_to(&self, s: &Situation, here: RobotPose, to: RobotPose) -> Command {
        Command::Move {
            to,
            expected_gain: self.expected_gains(s, &[to])[0],
            cost: cost(here, to, &self.params.cost),
        }
    }

    /// The unvisited grid pose that newly shows the most of `wanted` (summed over them: the
    /// samples that count, visible from it and from no view taken, each worth its `unit`) per
    /// cost, if it shows at least `least`; the first of equals in grid order. With what it
    /// shows.
    fn newly_showing(
        &self,
        s: &Situation,
        here: RobotPose,
        wanted: &[Wanted],
        least: f64,
    ) -> Option<(RobotPose, f64)> {
        let margin = self.belief_params.visibility.self_margin;
        let mut best: Option<(RobotPose, f64, f64)> = None;
        for a in self.actions(s.history) {
            if s.history.iter().any(|&h| same_pose(h, a.robot)) {
                continue;
            }
            let camera = self.camera_at(s.rig, a.robot);
            let shown: f64 = (wanted.iter())
                .map(|w| {
                    let now = w.placed.visible(&camera, s.primitives, margin);
                    let n = (now.iter().zip(&w.before).enumerate())
                        .filter(|&(i, (&n, &b))| n && !b && (w.counts)(i))
                        .count();
                    n as f64 * w.unit
                })
                .sum();
            let score = shown / f64::from(cost(here, a.robot, &self.params.cost));
            if shown >= least && best.is_none_or(|b| score > b.2) {
                best = Some((a.robot, shown, score));
            }
        }
        best.map(|(to, shown, _)| (to, shown))
    }

    /// The next view while no view has shown the target: the one that newly shows the most of
    /// the classes placed at `hint` (their mean share) per cost, if some view is expected to
    /// show at least `search_min_share`; else give up — the target was not found, which is not
    /// "unknown".
    pub fn search(&self, s: &Situation, hint: Point) -> Command {
        let Some(&here) = s.history.last() else {
            return Command::GiveUp {
                why: "no observation yet".into(),
            };
        };
        let taken = s.history.len();
        if !hint.is_finite() {
            return Command::GiveUp {
                why: "the target is not in view and the scan names no hint to look for it at"
                    .into(),
            };
        }
        if taken >= self.params.max_observations {
            return Command::GiveUp {
                why: format!("the target was not found in {taken} views of the hint's place"),
            };
        }
        let pose = Pose2 {
            x: hint.x,
            y: hint.y,
            yaw: 0.0,
        };
        let classes = self.models.len().max(1) as f64;
        let past = self.past_cameras(s);
        let wanted: Vec<Wanted> = (self.models.iter().zip(self.classes.iter()))
            .map(|(m, v)| {
                let unit = 1.0 / (v.samples.len().max(1) as f64 * classes);
                self.wanted(
                    s,
                    &past,
                    Placed::new(m, v, pose, s.table_z),
                    Box::new(|_| true),
                    unit,
                )
            })
            .collect();
        let least = f64::from(self.params.search_min_share);
        match self.newly_showing(s, here, &wanted, least) {
            Some((to, share)) => Command::Move {
                to,
                expected_gain: share,
                cost: cost(here, to, &self.params.cost),
            },
            None => Command::GiveUp {
                why: format!(
                    "the target was not found: after {taken} views no view is expected to show \
                     {:.0} % more of the hint's place",
                    100.0 * least
                ),
            },
        }
    }

    /// If the views so far could show less than `min_seen_share` of state `h` (a sliver past
    /// an occluder: not a state to grasp yet), its surface as [`Self::look_closer`] wants it.
    pub(crate) fn on_a_sliver(&self, s: &Situation, h: &Hypothesis) -> Option<Wanted<'_>> {
        let view = &self.classes[h.class_index];
        let placed = Placed::new(&self.models[h.class_index], view, h.pose, s.table_z);
        let n = view.samples.len().max(1) as f64;
        let wanted = self.wanted(
            s,
            &self.past_cameras(s),
            placed,
            Box::new(|_| true),
            1.0 / n,
        );
        let seen = wanted.before.iter().filter(|&&b| b).count() as f64 / n;
        (seen < f64::from(self.params.min_seen_share)).then_some(wanted)
    }

    /// Before a grasp on a sliver ([`Self::on_a_sliver`]): the view that newly shows the most of
    /// it per cost, if one shows at least `closer_min_share` more.
    pub(crate) fn look_closer(
        &self,
        s: &Situation,
        here: RobotPose,
        sliver: Wanted<'_>,
    ) -> Option<Command> {
        let least = f64::from(self.params.closer_min_share);
        let (to, _) = self.newly_showing(s, here, &[sliver], least)?;
        Some(self.move_to(s, here, to))
    }

    /// Greedy's last resort while the belief has not settled and no view is predicted to tell
    /// the states apart (nor a new side is left): the view that newly shows the most of the
    /// states' surface per cost, each state weighted by its share of the mass, if one shows at
    /// least `unseen_min_share` of it. The prediction then misses something — surface no view
    /// has seen, a part the segmenter cut off — and showing that is what is left to do.
    pub fn show_unseen(&self, s: &Situation, here: RobotPose) -> Option<RobotPose> {
        let mass = s.belief.mass();
        let past = self.past_cameras(s);
        let wanted: Vec<Wanted> = (self.taking_part(s).into_iter())
            .map(|h| {
                let view = &self.classes[h.class_index];
                let placed = Placed::new(&self.models[h.class_index], view, h.pose, s.table_z);
                let unit = h.p / mass / view.samples.len().max(1) as f64;
                self.wanted(s, &past, placed, Box::new(|_| true), unit)
            })
            .collect();
        let least = f64::from(self.params.unseen_min_share);
        self.newly_showing(s, here, &wanted, least)
            .map(|(to, _)| to)
    }

    /// The view that newly shows most of hypothesis `best`'s handle per cost, if any shows
    /// enough of it for the belief to count it seen (`VisibilityParams::min_points`).
    pub(crate) fn verify(&self, s: &Situation, here: RobotPose, best: usize) -> Option<Command> {
        let h = &s.belief.hypotheses[best];
        let view = &self.classes[h.class_index];
        let placed = Placed::new(&self.models[h.class_index], view, h.pose, s.table_z);
        let handle = Box::new(|i: usize| view.part_label[view.part[i]] == ASYMMETRIC);
        let wanted = [self.wanted(s, &self.past_cameras(s), placed, handle, 1.0)];
        let least = self.belief_params.visibility.min_points as f64;
        let (to, _) = self.newly_showing(s, here, &wanted, least)?;
        Some(self.move_to(s, here, to))
    }
}
