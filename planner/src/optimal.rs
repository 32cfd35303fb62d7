//! Greedy against the optimal policy on small abstract instances of the viewpoint problem
//! (paper §IV): hypotheses with a prior, actions whose observation tells some hypotheses
//! apart, the multiplicative update and the stop at f ≥ Q. The optimal adaptive policy comes
//! from exhaustive search over action sequences and outcomes (a memoised decision tree), so
//! greedy's cost can be set beside it and beside the bound of §IV-C.
//!
//! An instance is abstract — no geometry — but keeps what the bound is about: the truth keeps
//! its mass (w = 1 for the truth), the other hypotheses lose mass by the weights of what the
//! chosen view shows, and actions cost eq. 10 on the real action grid.

use std::collections::HashMap;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use world::RobotPose;

use crate::actions::{action_grid, cost};
use crate::gain::expected_gain;
use crate::params::{ActionParams, CostParams};

/// One small instance: N hypotheses, K actions.
#[derive(Clone, Debug)]
pub struct Instance {
    /// The prior p₀(φ) (1/N each, as the belief spawns them).
    pub prior: Vec<f64>,
    /// `label[a][φ]`: what action a shows when φ is the truth. Truths with the same label
    /// look alike from a; the robot observes the label.
    pub label: Vec<Vec<u8>>,
    /// `weight[a][l][ψ]`: the weight of ψ after a showed label l (1 for the ψ that show l).
    pub weight: Vec<Vec<Vec<f64>>>,
    /// `cost[from][a]`, eq. 10; `from` = K is the start pose.
    pub cost: Vec<Vec<f64>>,
    /// Stop when f = 1 − Σ p reaches this.
    pub goal: f64,
}

/// What the random instances are drawn from.
#[derive(Clone, Debug)]
pub struct InstanceParams {
    pub hypotheses: std::ops::RangeInclusive<usize>,
    pub actions: std::ops::RangeInclusive<usize>,
    /// Weights of the hypotheses a view contradicts, uniform in this range.
    pub contradicted_weight: (f64, f64),
    /// The belief's Q: the goal is Q·(1 − 1/N), as `belief::stop_utility`.
    pub q: f32,
}

impl Default for InstanceParams {
    fn default() -> Self {
        Self {
            hypotheses: 3..=8,
            actions: 6..=12,
            contradicted_weight: (0.05, 0.6),
            q: belief::BeliefParams::default().q,
        }
    }
}

impl Instance {
    pub fn hypotheses(&self) -> usize {
        self.prior.len()
    }

    pub fn actions(&self) -> usize {
        self.label.len()
    }

    /// A seeded random instance: K actions drawn from the planner's action grid about the
    /// start pose (their eq. 10 costs), each telling the hypotheses apart into a random number
    /// of look-alike groups. Redrawn until every truth can reach the goal by taking every
    /// action, so that every policy ends.
    pub fn random(seed: u64, params: &InstanceParams) -> Instance {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        loop {
            let n = rng.random_range(params.hypotheses.clone());
            let k = rng.random_range(params.actions.clone());
            let start = RobotPose {
                theta: 0.0,
                torso: 0.1,
            };
            let mut grid = action_grid(start, &ActionParams::default());
            grid.shuffle(&mut rng);
            grid.truncate(k);
            let poses: Vec<RobotPose> = grid.iter().map(|a| a.robot).collect();
            let costs = CostParams::default();
            let cost_table = poses
                .iter()
                .chain(std::iter::once(&start))
                .map(|&from| {
                    poses
                        .iter()
                        .map(|&to| cost(from, to, &costs) as f64)
                        .collect()
                })
                .collect();
            let mut label = Vec::with_capacity(k);
            let mut weight = Vec::with_capacity(k);
            for _ in 0..k {
                let groups = rng.random_range(1..=n) as u8;
                let l: Vec<u8> = (0..n).map(|_| rng.random_range(0..groups)).collect();
                let (lo, hi) = params.contradicted_weight;
                let w: Vec<Vec<f64>> = (0..groups)
                    .map(|g| {
                        (0..n)
                            .map(|psi| {
                                if l[psi] == g {
                                    1.0
                                } else {
                                    rng.random_range(lo..hi)
                                }
                            })
                            .collect()
                    })
                    .collect();
                label.push(l);
                weight.push(w);
            }
            let instance = Instance {
                prior: vec![1.0 / n as f64; n],
                label,
                weight,
                cost: cost_table,
                goal: belief::stop_utility(params.q, n),
            };
            let all = (1u32 << k) - 1;
            if (0..n).all(|phi| instance.reached(all, instance.consistent(all, phi))) {
                return instance;
            }
        }
    }

    /// The truths that show what `phi` shows from every action in `taken` (a bit set).
    fn consistent(&self, taken: u32, phi: usize) -> u32 {
        (0..self.hypotheses())
            .filter(|&psi| {
                (0..self.actions())
                    .filter(|a| taken & (1 << a) != 0)
                    .all(|a| self.label[a][psi] == self.label[a][phi])
            })
            .fold(0, |s, psi| s | (1 << psi))
    }

    /// p(ψ) after the actions `taken` showed what the truths in `cell` show.
    fn belief(&self, taken: u32, cell: u32) -> Vec<f64> {
        let phi = cell.trailing_zeros() as usize;
        let mut p = self.prior.clone();
        for a in (0..self.actions()).filter(|a| taken & (1 << a) != 0) {
            let w = &self.weight[a][self.label[a][phi] as usize];
            for (p, w) in p.iter_mut().zip(w) {
                *p *= w;
            }
        }
        p
    }

    fn reached(&self, taken: u32, cell: u32) -> bool {
        1.0 - self.belief(taken, cell).iter().sum::<f64>() >= self.goal - 1e-12
    }

    /// The cells `cell` splits into by what action a shows.
    fn split(&self, a: usize, cell: u32) -> Vec<u32> {
        let mut out: Vec<(u8, u32)> = Vec::new();
        for phi in (0..self.hypotheses()).filter(|phi| cell & (1 << phi) != 0) {
            let l = self.label[a][phi];
            match out.iter_mut().find(|(m, _)| *m == l) {
                Some((_, s)) => *s |= 1 << phi,
                None => out.push((l, 1 << phi)),
            }
        }
        out.into_iter().map(|(_, s)| s).collect()
    }

    fn mass_of(&self, cell: u32) -> f64 {
        (0..self.hypotheses())
            .filter(|phi| cell & (1 << phi) != 0)
            .map(|phi| self.prior[phi])
            .sum()
    }

    /// What greedy pays when `truth` is the truth: from the start, the untaken action of
    /// largest Δ(a)/c(a) (eq. 21–23 on the belief as it stands), until the goal.
    pub fn greedy_cost(&self, truth: usize) -> f64 {
        let (mut taken, mut at, mut spent) = (0u32, self.actions(), 0.0);
        let all = (1u32 << self.actions()) - 1;
        loop {
            let cell = self.consistent(taken, truth);
            if self.reached(taken, cell) || taken == all {
                return spent;
            }
            let p = self.belief(taken, cell);
            let best = (0..self.actions())
                .filter(|a| taken & (1 << a) == 0)
                .map(|a| {
                    let gain = expected_gain(&p, |phi, psi| {
                        self.weight[a][self.label[a][phi] as usize][psi] as f32
                    });
                    (a, gain / self.cost[at][a])
                })
                .max_by(|x, y| x.1.total_cmp(&y.1).then(y.0.cmp(&x.0)))
                .map(|(a, _)| a)
                .expect("an action is left");
            spent += self.cost[at][best];
            taken |= 1 << best;
            at = best;
        }
    }

    /// Greedy's expected cost over the prior, and its worst case over the truths.
    pub fn greedy(&self) -> (f64, f64) {
        let costs: Vec<f64> = (0..self.hypotheses())
            .map(|t| self.greedy_cost(t))
            .collect();
        let expected = costs.iter().zip(&self.prior).map(|(c, p)| c * p).sum();
        (expected, costs.iter().copied().fold(0.0, f64::max))
    }

    /// The optimal adaptive policy's expected cost (over the prior) and, separately, the least
    /// worst-case cost any policy achieves: exhaustive search over every action at every
    /// branch, memoised on (where the robot is, what it has taken, what it has seen).
    pub fn optimal(&self) -> (f64, f64) {
        let everyone = (1u32 << self.hypotheses()) - 1;
        let mut memo = HashMap::new();
        let expected = self.best(self.actions(), 0, everyone, false, &mut memo);
        memo.clear();
        let worst = self.best(self.actions(), 0, everyone, true, &mut memo);
        (expected, worst)
    }

    fn best(
        &self,
        at: usize,
        taken: u32,
        cell: u32,
        worst: bool,
        memo: &mut HashMap<(usize, u32, u32), f64>,
    ) -> f64 {
        if self.reached(taken, cell) {
            return 0.0;
        }
        if let Some(&v) = memo.get(&(at, taken, cell)) {
            return v;
        }
        let mass = self.mass_of(cell);
        let mut best = f64::INFINITY;
        for a in (0..self.actions()).filter(|a| taken & (1 << a) == 0) {
            let mut value = self.cost[at][a];
            for part in self.split(a, cell) {
                let v = self.best(a, taken | (1 << a), part, worst, memo);
                if worst {
                    value = value.max(self.cost[at][a] + v);
                } else {
                    value += self.mass_of(part) / mass * v;
                }
            }
            best = best.min(value);
        }
        memo.insert((at, taken, cell), best);
        best
    }

    /// The bound of §IV-C: ln(Q / min p(φ) · c_max / c_min) + 1.
    pub fn bound(&self) -> f64 {
        let min_p = self.prior.iter().copied().fold(f64::INFINITY, f64::min);
        let costs = self.cost.iter().flatten().copied();
        let (lo, hi) = costs.fold((f64::INFINITY, 0.0f64), |(lo, hi), c| {
            (lo.min(c), hi.max(c))
        });
        (self.goal / min_p * hi / lo).ln() + 1.0
    }
}

/// Greedy beside the optimum on one instance.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    pub seed: u64,
    pub hypotheses: usize,
    pub actions: usize,
    pub goal: f64,
    pub greedy_expected: f64,
    pub optimal_expected: f64,
    pub greedy_worst: f64,
    pub optimal_worst: f64,
    pub bound: f64,
}

impl Comparison {
    pub fn of(seed: u64, params: &InstanceParams) -> Self {
        let i = Instance::random(seed, params);
        let (greedy_expected, greedy_worst) = i.greedy();
        let (optimal_expected, optimal_worst) = i.optimal();
        Self {
            seed,
            hypotheses: i.hypotheses(),
            actions: i.actions(),
            goal: i.goal,
            greedy_expected,
            optimal_expected,
            greedy_worst,
            optimal_worst,
            bound: i.bound(),
        }
    }

    pub fn expected_ratio(&self) -> f64 {
        self.greedy_expected / self.optimal_expected
    }

    pub fn worst_ratio(&self) -> f64 {
        self.greedy_worst / self.optimal_worst
    }
}

/// The table `vantage optimal` prints: one line per instance, then the ratios' summary.
pub fn table(rows: &[Comparison]) -> String {
    let mut out = format!(
        "{:>6} {:>3} {:>3} {:>6} | {:>9} {:>9} {:>6} | {:>9} {:>9} {:>6} | {:>6}\n",
        "seed",
        "N",
        "K",
        "goal",
        "greedy E",
        "optimal E",
        "ratio",
        "greedy W",
        "optimal W",
        "ratio",
        "bound"
    );
    for r in rows {
        out += &format!(
            "{:>6} {:>3} {:>3} {:>6.3} | {:>9.2} {:>9.2} {:>6.3} | {:>9.2} {:>9.2} {:>6.3} | {:>6.2}\n",
            r.seed,
            r.hypotheses,
            r.actions,
            r.goal,
            r.greedy_expected,
            r.optimal_expected,
            r.expected_ratio(),
            r.greedy_worst,
            r.optimal_worst,
            r.worst_ratio(),
            r.bound
        );
    }
    let n = rows.len().max(1) as f64;
    let mean = |f: fn(&Comparison) -> f64| rows.iter().map(f).sum::<f64>() / n;
    let max = |f: fn(&Comparison) -> f64| rows.iter().map(f).fold(0.0, f64::max);
    let optimal = |f: fn(&Comparison) -> f64| rows.iter().filter(|r| f(r) <= 1.0 + 1e-9).count();
    let within = rows.iter().filter(|r| r.worst_ratio() <= r.bound).count();
    out += &format!(
        "\n{} instances. Expected cost (E), greedy / optimal: mean {:.3}, max {:.3}, greedy optimal \
         in {}. Worst case (W): mean {:.3}, max {:.3}, greedy optimal in {}; within the bound of \
         §IV-C in {} of {} (mean bound {:.2}).\n",
        rows.len(),
        mean(Comparison::expected_ratio),
        max(Comparison::expected_ratio),
        optimal(Comparison::expected_ratio),
        mean(Comparison::worst_ratio),
        max(Comparison::worst_ratio),
        optimal(Comparison::worst_ratio),
        within,
        rows.len(),
        mean(|r| r.bound),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two hypotheses, two actions: only the dear one tells them apart.
    fn two_by_two() -> Instance {
        Instance {
            prior: vec![0.5, 0.5],
            label: vec![vec![0, 0], vec![0, 1]],
            weight: vec![vec![vec![1.0, 1.0]], vec![vec![1.0, 0.1], vec![0.1, 1.0]]],
            cost: vec![vec![2.0, 9.0], vec![2.0, 9.0], vec![2.0, 9.0]],
            goal: 0.4,
        }
    }

    #[test]
    fn the_only_telling_action_is_what_greedy_and_the_optimum_take() {
        let i = two_by_two();
        assert_eq!(i.greedy(), (9.0, 9.0));
        assert_eq!(i.optimal(), (9.0, 9.0));
    }

    #[test]
    fn the_optimum_is_never_worse_than_greedy() {
        for seed in 0..20 {
            let i = Instance::random(seed, &InstanceParams::default());
            let (g_exp, g_worst) = i.greedy();
            let (o_exp, o_worst) = i.optimal();
            assert!(o_exp <= g_exp + 1e-9, "seed {seed}: {o_exp} > {g_exp}");
            assert!(
                o_worst <= g_worst + 1e-9,
                "seed {seed}: {o_worst} > {g_worst}"
            );
            assert!(o_exp > 0.0, "seed {seed}: the goal is not reached for free");
        }
    }

    #[test]
    fn exhaustive_search_agrees_with_enumerating_every_fixed_order_when_nothing_adapts() {
        // One look-alike group everywhere but the last action: no outcome to adapt to until
        // then, so the optimum is the cheapest ordered subset that ends with a telling action.
        let mut i = two_by_two();
        i.label.push(vec![0, 1]);
        i.weight.push(vec![vec![1.0, 0.1], vec![0.1, 1.0]]);
        for row in &mut i.cost {
            row.push(4.0);
        }
        i.cost.push(vec![2.0, 9.0, 4.0]);
        assert_eq!(i.optimal(), (4.0, 4.0));
        assert_eq!(i.greedy(), (4.0, 4.0));
    }

    #[test]
    fn random_instances_are_seeded() {
        let a = Instance::random(7, &InstanceParams::default());
        let b = Instance::random(7, &InstanceParams::default());
        assert_eq!(a.label, b.label);
        assert_eq!(a.greedy(), b.greedy());
    }
}
