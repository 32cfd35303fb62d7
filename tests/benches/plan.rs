//! Planning (issue #6): Δ(a) over 48 actions (16 base angles × 3 torso levels) for the 16
//! pan and saucepan rotations of scene 1's first view, on that view's obstacle primitives.
//! Goal: under 100 ms here. "cold" builds the planner each time (every self-occlusion bin is
//! cast anew, as at a process's first plan); "warm" reuses it (every later step and scene).
//!
//! Then scene 3 after its first update, where four of sixteen hypotheses hold nearly all the
//! mass (issue #20: the planner's p99): greedy's next view, which predicts in full only the
//! views that could win, beside Δ over every view of the grid.
//!
//! `cargo bench -p tests --bench plan`

#[path = "../tests/common.rs"]
mod common;

use belief::{Belief, BeliefParams};
use criterion::{criterion_group, criterion_main, Criterion};
use registrar::{Registrar, RegistrarParams};
use world::RobotPose;

fn bench(c: &mut Criterion) {
    let f = common::first_view("scene1");
    let reg = Registrar::new(&f.db, RegistrarParams::default());
    let mut belief = Belief::spawn(
        &common::candidates(&reg, &f.view),
        &f.models,
        &BeliefParams::default(),
    );
    // Sixteen hypotheses, all with mass (before any update: p = 1/N each).
    belief.hypotheses.truncate(16);
    assert_eq!(belief.hypotheses.len(), 16, "scene 1 spawns 16 rotations");
    let rig = f.rig();
    let history = [f.start];
    let situation = f.after(&belief, &rig, &history);
    let new_planner = || f.planner();
    let planner = new_planner();
    let actions: Vec<RobotPose> = (0..16)
        .flat_map(|i| {
            [0.0, 0.165, 0.33].map(|torso| RobotPose {
                theta: -1.5 + 0.2 * i as f32,
                torso,
            })
        })
        .collect();
    let gains = planner.expected_gains(&situation, &actions);
    let best = gains.iter().cloned().fold(0.0, f64::max);
    println!(
        "{} actions × {} hypotheses, {} primitives; largest Δ = {best:.4}",
        actions.len(),
        belief.hypotheses.len(),
        f.view.primitives.len()
    );
    let mut group = c.benchmark_group("plan_48_actions_16_hypotheses");
    group.sample_size(10);
    group.bench_function("warm", |b| {
        b.iter(|| planner.expected_gains(&situation, &actions))
    });
    group.bench_function("cold", |b| {
        b.iter(|| new_planner().expected_gains(&situation, &actions))
    });
    group.finish();
    greedy_after_an_update(c);
}

fn greedy_after_an_update(c: &mut Criterion) {
    let f = common::first_view("scene3");
    let params = BeliefParams::default();
    let reg = Registrar::new(&f.db, RegistrarParams::default());
    let mut belief = Belief::spawn(&common::candidates(&reg, &f.view), &f.models, &params);
    belief.update(&f.view.observation(), &f.models, &params);
    let rig = f.rig();
    let history = [f.start];
    let situation = f.after(&belief, &rig, &history);
    let planner = f.planner();
    let grid: Vec<RobotPose> = planner.actions(&history).iter().map(|a| a.robot).collect();
    println!(
        "scene 3 after its first update: {} hypotheses, {} views; greedy: {:?}",
        belief.hypotheses.len(),
        grid.len(),
        planner.next(&situation)
    );
    let mut group = c.benchmark_group("plan_scene3_after_its_first_update");
    group.sample_size(10);
    group.bench_function("greedy_next", |b| b.iter(|| planner.next(&situation)));
    group.bench_function("gains_of_every_view", |b| {
        b.iter(|| planner.expected_gains(&situation, &grid))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
