//! Δ(a), the expected marginal utility of an action (paper eq. 19–23): for each hypothesis φ
//! taken as the truth, the observation a would give, the weight of every hypothesis against
//! it, and the mass those weights would remove, averaged with the normalised belief.
//!
//! What counts as the predicted observation departs from the paper in one way: only what the
//! view would show that no earlier view showed (under φ, with the obstacles known now). The
//! paper weighs the whole predicted view, so a view the robot has already taken would look as
//! informative as a new one, and a greedy robot could stand still; here the pose it is at
//! gains exactly nothing. The parts seen before count as matched — their evidence is already
//! in the belief — so the weight is that of the paper's full-view fitness error with the old
//! points contributing zero: e = Σ_new d / |visible|.

use belief::weight::{too_many_unexplained, too_many_unseen, weight_of_error};
use belief::{BeliefParams, Camera};
use cloud::Primitive;
use rayon::prelude::*;

use crate::visibility::Placed;

/// What the prediction needs of the world: where things are and what was looked at already.
pub struct Prediction<'a> {
    /// The hypotheses that take part (enough mass), placed in the world.
    pub placed: Vec<Placed<'a>>,
    /// Their unnormalised probabilities p(φ).
    pub p: Vec<f64>,
    pub primitives: &'a [Primitive],
    /// Every camera observed from so far.
    pub past: &'a [Camera],
}

/// Per sample of hypothesis x: the distance to the surface of hypothesis y (capped), for the
/// samples that some action could newly show.
struct Distances {
    n: usize,
    /// `[x * n + y]`: one entry per sample of x, `cap` where not needed.
    table: Vec<Vec<f32>>,
}

impl Distances {
    fn get(&self, x: usize, y: usize) -> &[f32] {
        &self.table[x * self.n + y]
    }
}

/// Δ(a) for each camera, eq. 21–23 with P(φ|ψ) the normalised belief.
///
/// Algorithm 1 (line 33) weighs every hypothesis's outcome by p̃ = 1/N; eq. 21 says
/// P(φ|ψ) ∝ p_ψ(φ), the belief as it stands. We follow eq. 21: once a view has all but ruled a
/// hypothesis out, the outcome "it was the truth" should not steer the robot as much as the
/// likely ones, or the robot pays to rule out what is already ruled out.
pub fn expected_gains(pred: &Prediction, cameras: &[Camera], params: &BeliefParams) -> Vec<f64> {
    let n = pred.placed.len();
    let mass: f64 = pred.p.iter().sum();
    if n == 0 || mass <= 0.0 || cameras.is_empty() {
        return vec![0.0; cameras.len()];
    }
    let margin = params.visibility.self_margin;
    let seen_before: Vec<Vec<bool>> = pred
        .placed
        .par_iter()
        .map(|h| h.visible_from_any(pred.past, pred.primitives, margin))
        .collect();
    // visible[a][h]
    let visible: Vec<Vec<Vec<bool>>> = cameras
        .par_iter()
        .map(|cam| {
            pred.placed
                .iter()
                .map(|h| h.visible(cam, pred.primitives, margin))
                .collect()
        })
        .collect();
    let needed: Vec<Vec<bool>> = (0..n)
        .map(|h| {
            (0..pred.placed[h].view.samples.len())
                .map(|i| !seen_before[h][i] && visible.iter().any(|v| v[h][i]))
                .collect()
        })
        .collect();
    let dist = distances(pred, &needed, params.fitness_cap);
    visible
        .par_iter()
        .map(|vis| {
            let views: Vec<ViewSummary> = (0..n)
                .map(|h| ViewSummary::of(&pred.placed[h], &vis[h], &seen_before[h]))
                .collect();
            expected_gain(&pred.p, |phi, psi| {
                predicted_weight(pred, phi, psi, &views, &dist, params)
            })
        })
        .collect()
}

/// Eq. 21–23 for one action: Σ_φ P(φ|ψ) Σ_{ψ′≠φ} (1 − w_φ(ψ′)) p(ψ′), the mass the action is
/// expected to remove, with P(φ|ψ) the normalised belief `p` and `weight(φ, ψ′)` the weight
/// of ψ′ when φ is the truth.
pub fn expected_gain(p: &[f64], weight: impl Fn(usize, usize) -> f32) -> f64 {
    let mass: f64 = p.iter().sum();
    if mass <= 0.0 {
        return 0.0;
    }
    let n = p.len();
    let mut gain = 0.0;
    for phi in 0..n {
        let mut removed = 0.0;
        for psi in (0..n).filter(|&psi| psi != phi) {
            removed += (1.0 - weight(phi, psi) as f64) * p[psi];
        }
        gain += p[phi] / mass * removed;
    }
    gain
}

/// Hypotheses holding less than this share of the mass between them may be left out of a first
/// prediction that bounds Δ (see [`Bounds`]): most of a plan's work goes to hypotheses the
/// belief has all but ruled out, which can change Δ only by what their mass allows.
const LIGHT_SHARE: f64 = 0.05;

/// Room for rounding in the bounds, as a share of the mass: far above the error of summing a
/// few hundred terms in f64, far below any difference in Δ that decides a choice.
const BOUND_SLACK: f64 = 1e-12;

/// Bounds on Δ(a) (eq. 21–23, as [`expected_gain`] sums it) from a prediction over the heavy
/// hypotheses alone (those holding all but [`LIGHT_SHARE`] of the mass), for a choice that
/// needs the exact Δ only of the actions that could win. With every weight in [0, 1], the
/// heavy pairs' terms are the heavy prediction's Δ scaled by their share of the mass, and every
/// pair with a light member adds between nothing and all its mass.
pub struct Bounds {
    /// The heavy hypotheses (indices into `p`, in order).
    pub heavy: Vec<usize>,
    /// The heavy hypotheses' share of the mass.
    share: f64,
    /// The most the pairs with a light member can add to Δ.
    light_most: f64,
    slack: f64,
}

impl Bounds {
    /// `None` when no hypothesis is light enough to leave out (every one is then predicted).
    pub fn new(p: &[f64]) -> Option<Self> {
        let mass: f64 = p.iter().sum();
        if !(mass > 0.0 && mass.is_finite()) {
            return None;
        }
        let mut order: Vec<usize> = (0..p.len()).collect();
        order.sort_by(|&a, &b| p[b].total_cmp(&p[a]));
        let mut heavy = Vec::new();
        let mut held = 0.0;
        for &k in &order {
            if held >= (1.0 - LIGHT_SHARE) * mass {
                break;
            }
            held += p[k];
            heavy.push(k);
        }
        if heavy.len() == p.len() {
            return None;
        }
        heavy.sort_unstable();
        let heavy_mass: f64 = heavy.iter().map(|&k| p[k]).sum();
        // Σ_φ p_φ/M Σ_{ψ≠φ} p_ψ over every pair, less over the heavy pairs.
        let every: f64 = p.iter().map(|&q| q / mass * (mass - q)).sum();
        let heavy_pairs: f64 = heavy
            .iter()
            .map(|&k| p[k] / mass * (heavy_mass - p[k]))
            .sum();
        let light_most = every - heavy_pairs;
        Some(Self {
            heavy,
            share: heavy_mass / mass,
            light_most: light_most.max(0.0),
            slack: BOUND_SLACK * mass,
        })
    }

    /// The least Δ can be, given the heavy prediction's Δ.
    pub fn lower(&self, heavy_gain: f64) -> f64 {
        heavy_gain * self.share - self.slack
    }

    /// The most Δ can be, given the heavy prediction's Δ.
    pub fn upper(&self, heavy_gain: f64) -> f64 {
        heavy_gain * self.share + self.light_most + self.slack
    }
}

/// The actions that could have the greatest Δ per cost above `floor`, given bounds on their Δ:
/// all but those whose most per cost is below the best least per cost of an action above the
/// floor.
pub fn could_win(lower: &[f64], upper: &[f64], costs: &[f64], floor: f64) -> Vec<usize> {
    let best_least = (0..costs.len())
        .filter(|&k| lower[k] > floor)
        .map(|k| lower[k] / costs[k])
        .fold(f64::NEG_INFINITY, f64::max);
    (0..costs.len())
        .filter(|&k| upper[k] > floor && upper[k] / costs[k] >= best_least)
        .collect()
}

/// What one action would show of one hypothesis.
struct ViewSummary {
    /// Samples visible now and never before.
    new: Vec<usize>,
    /// Surface visible (in model points).
    shown: f32,
    /// Visible samples per part.
    expected: Vec<usize>,
}

impl ViewSummary {
    fn of(h: &Placed, visible: &[bool], seen_before: &[bool]) -> Self {
        let mut expected = vec![0; h.view.parts];
        let mut shown = 0.0;
        let mut new = Vec::new();
        for i in (0..visible.len()).filter(|&i| visible[i]) {
            expected[h.view.part[i]] += 1;
            shown += h.view.area[i];
            if !seen_before[i] {
                new.push(i);
            }
        }
        Self {
            new,
            shown,
            expected,
        }
    }
}

/// The weight of ψ against the new part of φ's predicted view (eq. 13, and of eq. 14 the
/// visibility prior, per part as the belief judges it, and the unexplained-points prior;
/// collision and table occlusion are judged on observed points, which a prediction does not
/// add to).
fn predicted_weight(
    pred: &Prediction,
    phi: usize,
    psi: usize,
    views: &[ViewSummary],
    dist: &Distances,
    params: &BeliefParams,
) -> f32 {
    let (of_phi, of_psi) = (&views[phi], &views[psi]);
    if of_phi.shown <= 0.0 || (of_phi.new.is_empty() && of_psi.new.is_empty()) {
        return 1.0;
    }
    let (view_phi, view_psi) = (pred.placed[phi].view, pred.placed[psi].view);
    let d_phi = dist.get(phi, psi);
    // Fitness over the view, the old points counting as matched; and the unexplained
    // points: φ's new points off ψ's surface (in model points, which are spaced as the
    // belief's reduced target is).
    let u = &params.unexplained;
    let (mut sum, mut far) = (0.0f32, 0.0f32);
    for &i in &of_phi.new {
        let a = view_phi.area[i];
        sum += a * d_phi[i];
        if d_phi[i] >= u.distance {
            far += a;
        }
    }
    let e = sum / of_phi.shown;
    let unexplained = too_many_unexplained(far as usize, of_phi.shown as usize, u);
    // Visibility: ψ's newly visible points where φ has no surface would be seen missing.
    // (φ's surface there is taken as visible: its own self-occlusion is not re-tested.)
    let v = &params.visibility;
    let d_psi = dist.get(psi, phi);
    let mut unseen = vec![0usize; view_psi.parts];
    for &j in &of_psi.new {
        if d_psi[j] >= v.seen_radius {
            unseen[view_psi.part[j]] += 1;
        }
    }
    let violated = unseen
        .iter()
        .zip(&of_psi.expected)
        .any(|(&u, &x)| too_many_unseen(u, x, v));
    let violations = violated as i32 + unexplained as i32;
    weight_of_error(e, params.e_t) * params.epsilon_p.powi(violations)
}

fn distances(pred: &Prediction, needed: &[Vec<bool>], cap: f32) -> Distances {
    let n = pred.placed.len();
    let table = (0..n * n)
        .into_par_iter()
        .map(|k| {
            let (x, y) = (k / n, k % n);
            let hx = &pred.placed[x];
            if x == y {
                return vec![0.0; hx.view.samples.len()];
            }
            let hy = &pred.placed[y];
            let inv = hy.pose.inverse();
            (0..hx.view.samples.len())
                .map(|i| {
                    if !needed[x][i] {
                        return cap;
                    }
                    let mut q = inv.transform_point(&hx.world(i));
                    q.z -= hy.table_z;
                    hy.model
                        .surface
                        .nearest_within(&q, cap)
                        .map_or(cap, |(_, d)| d)
                })
                .collect()
        })
        .collect();
    Distances { n, table }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The first of the greatest Δ per cost above `floor` among `actions`, as greedy takes it.
    fn best(actions: &[usize], gain: &[f64], costs: &[f64], floor: f64) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for &k in actions.iter().filter(|&&k| gain[k] > floor) {
            let ratio = gain[k] / costs[k];
            if best.is_none_or(|b| ratio > b.1) {
                best = Some((k, ratio));
            }
        }
        best.map(|b| b.0)
    }

    #[test]
    fn the_heavy_prediction_bounds_every_gain_and_the_actions_that_could_win_hold_the_best() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut bounded, mut pruned) = (0, 0);
        for _ in 0..3000 {
            let n = rng.random_range(1..14);
            let heavy_n = rng.random_range(1..=n);
            // A few hypotheses holding most of the mass, the rest all but ruled out (some
            // instances have none: nothing is then left out).
            let mut p: Vec<f64> = (0..n)
                .map(|k| match k < heavy_n {
                    true => rng.random_range(0.05..1.0),
                    false => rng.random_range(0.0..0.003),
                })
                .collect();
            p.rotate_left(rng.random_range(0..n));
            let actions = rng.random_range(1..40);
            // Weights in [0, 1], the ends included (a view that shows nothing new weighs 1).
            let w: Vec<Vec<f32>> = (0..actions)
                .map(|_| {
                    (0..n * n)
                        .map(|_| match rng.random_range(0..6) {
                            0 => 0.0,
                            1 => 1.0,
                            _ => rng.random::<f32>(),
                        })
                        .collect()
                })
                .collect();
            let costs: Vec<f64> = (0..actions).map(|_| rng.random_range(1.0..12.0)).collect();
            let mass: f64 = p.iter().sum();
            let floor = rng.random_range(0.0..0.3) * mass;
            let exact: Vec<f64> = (w.iter())
                .map(|w| expected_gain(&p, |i, j| w[i * n + j]))
                .collect();
            let Some(bounds) = Bounds::new(&p) else {
                continue;
            };
            bounded += 1;
            let h = &bounds.heavy;
            let heavy_p: Vec<f64> = h.iter().map(|&k| p[k]).collect();
            let heavy_gain: Vec<f64> = (w.iter())
                .map(|w| expected_gain(&heavy_p, |i, j| w[h[i] * n + h[j]]))
                .collect();
            let lower: Vec<f64> = heavy_gain.iter().map(|&g| bounds.lower(g)).collect();
            let upper: Vec<f64> = heavy_gain.iter().map(|&g| bounds.upper(g)).collect();
            for k in 0..actions {
                assert!(
                    lower[k] <= exact[k] && exact[k] <= upper[k],
                    "{p:?}, action {k}"
                );
            }
            let open = could_win(&lower, &upper, &costs, floor);
            pruned += (open.len() < actions) as usize;
            let all: Vec<usize> = (0..actions).collect();
            assert_eq!(
                best(&open, &exact, &costs, floor),
                best(&all, &exact, &costs, floor),
                "{p:?}"
            );
        }
        assert!(
            bounded > 1000,
            "only {bounded} instances left a hypothesis out"
        );
        assert!(
            pruned > 500,
            "only {pruned} of {bounded} left an action out"
        );
        println!("{pruned} of {bounded} left an action out");
    }
}
