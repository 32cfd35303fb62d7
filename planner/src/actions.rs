//! The action set (base angle × torso height on a grid about the start pose) and its cost,
//! eq. 10 of the paper.

use world::RobotPose;

use crate::params::{ActionParams, CostParams};

/// One node of the action grid: the pose to move to, and its grid indices (for BFS).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Action {
    pub robot: RobotPose,
    /// Angle index, 0 at the start angle, negative clockwise.
    pub i: i32,
    /// Torso level index, 0 lowest.
    pub j: usize,
}

/// The grid about `start`: angles start + k·step for |k·step| ≤ arc, each at every torso
/// level; in order of angle index then level.
pub fn action_grid(start: RobotPose, params: &ActionParams) -> Vec<Action> {
    let step = params.theta_step.max(1e-3);
    let k_max = (params.arc_half_width.max(0.0) / step + 1e-4).floor() as i32;
    let levels = torso_levels(params);
    (-k_max..=k_max)
        .flat_map(|i| {
            levels.iter().enumerate().map(move |(j, &torso)| Action {
                robot: RobotPose {
                    theta: start.theta + i as f32 * step,
                    torso,
                },
                i,
                j,
            })
        })
        .collect()
}

fn torso_levels(params: &ActionParams) -> Vec<f32> {
    let [lo, hi] = params.torso_range;
    match params.torso_levels {
        0 | 1 => vec![lo],
        n => (0..n)
            .map(|j| lo + (hi - lo) * j as f32 / (n - 1) as f32)
            .collect(),
    }
}

/// Eq. 10: c_θ|Δθ| + c_h|Δh| + c_0 for moving from `from` to `to` and observing there.
pub fn cost(from: RobotPose, to: RobotPose, params: &CostParams) -> f32 {
    params.c_theta * (to.theta - from.theta).abs()
        + params.c_h * (to.torso - from.torso).abs()
        + params.c_0
}

/// Whether two poses are the same place (the robot has been here).
pub fn same_pose(a: RobotPose, b: RobotPose) -> bool {
    (a.theta - b.theta).abs() < 1e-4 && (a.torso - b.torso).abs() < 1e-4
}

/// The grid in breadth-first order from the node nearest `start` (4-neighbours: one angle step
/// either way, one torso level up or down; expanded in that order), which is the order in
/// which the paper's BFS baseline visits poses: least motion from the start first.
pub fn bfs_order(grid: &[Action], start: RobotPose) -> Vec<usize> {
    if grid.is_empty() {
        return Vec::new();
    }
    let nearest = (0..grid.len())
        .min_by(|&a, &b| {
            let d = |k: usize| {
                (grid[k].robot.theta - start.theta).abs()
                    + (grid[k].robot.torso - start.torso).abs()
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap_or(0);
    let index_of = |i: i32, j: i64| grid.iter().position(|a| a.i == i && a.j as i64 == j);
    let mut seen = vec![false; grid.len()];
    let mut order = vec![nearest];
    seen[nearest] = true;
    let mut head = 0;
    while head < order.len() {
        let a = grid[order[head]];
        head += 1;
        let j = a.j as i64;
        for (i, j) in [(a.i + 1, j), (a.i - 1, j), (a.i, j + 1), (a.i, j - 1)] {
            if let Some(k) = index_of(i, j) {
                if !seen[k] {
                    seen[k] = true;
                    order.push(k);
                }
            }
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_grid_spans_the_arc_at_three_levels() {
        let start = RobotPose {
            theta: 0.3,
            torso: 0.1,
        };
        let grid = action_grid(start, &ActionParams::default());
        assert_eq!(grid.len(), 17 * 3);
        let thetas: Vec<f32> = grid.iter().map(|a| a.robot.theta).collect();
        let (lo, hi) = (thetas[0], thetas[thetas.len() - 1]);
        assert!((lo - (0.3 - 1.6)).abs() < 1e-5 && (hi - (0.3 + 1.6)).abs() < 1e-5);
        let levels: Vec<f32> = grid[..3].iter().map(|a| a.robot.torso).collect();
        assert_eq!(levels, vec![0.0, 0.165, 0.33]);
    }

    #[test]
    fn cost_is_eq_10() {
        let c = CostParams {
            c_theta: 2.0,
            c_h: 10.0,
            c_0: 1.0,
        };
        let a = RobotPose {
            theta: 0.2,
            torso: 0.1,
        };
        let b = RobotPose {
            theta: -0.2,
            torso: 0.3,
        };
        assert!((cost(a, b, &c) - (2.0 * 0.4 + 10.0 * 0.2 + 1.0)).abs() < 1e-5);
        assert!((cost(a, a, &c) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn bfs_visits_every_node_once_nearest_hops_first() {
        let start = RobotPose {
            theta: 0.0,
            torso: 0.0,
        };
        let grid = action_grid(start, &ActionParams::default());
        let order = bfs_order(&grid, start);
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..grid.len()).collect::<Vec<_>>());
        let hops = |k: usize| grid[k].i.unsigned_abs() as usize + grid[k].j;
        assert_eq!(hops(order[0]), 0);
        assert!(order.windows(2).all(|w| hops(w[0]) <= hops(w[1])));
    }
}
