//! Looking for a target no view has shown: the view expected to show most of the place the user
//! pointed at (each class placed at the hint) that no view so far showed, per cost.

use cloud::{Point, Pose2};

use crate::actions::{cost, same_pose};
use crate::visibility::Placed;
use crate::{Command, Planner, Situation};

impl Planner<'_> {
    /// The next view while no view has shown the target: the unvisited grid pose with the
    /// largest newly seen share of the classes placed at `hint` per cost (the first of equals
    /// in grid order), if some pose is expected to show at least `search_min_share`; else give
    /// up — the target was not found, which is not "unknown".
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
        let placed: Vec<Placed> = (self.models.iter().zip(self.classes.iter()))
            .map(|(m, v)| Placed::new(m, v, pose, s.table_z))
            .collect();
        let margin = self.belief_params.visibility.self_margin;
        let past: Vec<_> = (s.history.iter())
            .map(|&r| self.camera_at(s.rig, r))
            .collect();
        let seen_before: Vec<Vec<bool>> = placed
            .iter()
            .map(|p| p.visible_from_any(&past, s.primitives, margin))
            .collect();
        let newly_seen = |to| -> f32 {
            let camera = self.camera_at(s.rig, to);
            let shares: f32 = (placed.iter().zip(&seen_before))
                .map(|(p, before)| {
                    let now = p.visible(&camera, s.primitives, margin);
                    let new = now.iter().zip(before).filter(|(n, b)| **n && !**b).count();
                    new as f32 / now.len().max(1) as f32
                })
                .sum();
            shares / placed.len().max(1) as f32
        };
        let best = self
            .actions(s.history)
            .into_iter()
            .filter(|a| !s.history.iter().any(|&h| same_pose(h, a.robot)))
            .filter_map(|a| {
                let share = newly_seen(a.robot);
                (share >= self.params.search_min_share).then(|| {
                    let c = cost(here, a.robot, &self.params.cost);
                    (a.robot, share, share / c.max(1e-3))
                })
            })
            .fold(None, |best: Option<(_, f32, f32)>, next| match best {
                Some(b) if b.2 >= next.2 => Some(b),
                _ => Some(next),
            });
        match best {
            Some((to, share, _)) => Command::Move {
                to,
                expected_gain: f64::from(share),
                cost: cost(here, to, &self.params.cost),
            },
            None => Command::GiveUp {
                why: format!(
                    "the target was not found: after {taken} views no view is expected to show \
                     {:.0} % more of the hint's place",
                    100.0 * self.params.search_min_share
                ),
            },
        }
    }
}
