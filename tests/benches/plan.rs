//! Planning (issue #6): Δ(a) over 48 actions (16 base angles × 3 torso levels) for the 16
//! pan and saucepan rotations of scene 1's first view, on that view's obstacle primitives.
//! Goal: under 100 ms here. "cold" builds the planner each time (every self-occlusion bin is
//! cast anew, as at a process's first plan); "warm" reuses it (every later step and scene).
//!
//! `cargo bench -p tests --bench plan`

#[path = "../tests/common.rs"]
mod common;

use belief::{class_models, Belief, BeliefParams};
use criterion::{criterion_group, criterion_main, Criterion};
use planner::{Planner, PlannerParams, Situation};
use registrar::{Registrar, RegistrarParams};
use world::{builtin_scene, Database, Pr2Params, Rig, RobotPose, SimWorld};

fn bench(c: &mut Criterion) {
    let db = Database::builtin();
    let models = class_models(&db);
    let params = BeliefParams::default();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let scene = builtin_scene("scene1").unwrap();
    let pr2 = Pr2Params::default();
    let sim = SimWorld::new(&scene, &db, pr2.clone()).unwrap();
    let start = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let v = common::view(&sim, &scene, &db, start, 0).unwrap();
    let mut belief = Belief::spawn(&common::candidates(&reg, &v), &models, &params);
    // Sixteen hypotheses, all with mass (before any update: p = 1/N each).
    belief.hypotheses.truncate(16);
    assert_eq!(belief.hypotheses.len(), 16, "scene 1 spawns 16 rotations");
    let rig = Rig::of(&scene, &pr2);
    let history = [start];
    let situation = Situation {
        belief: &belief,
        primitives: &v.primitives,
        table_z: v.table_z,
        history: &history,
        rig: &rig,
        target_size: None,
        target_views: history.len(),
    };
    let new_planner = || {
        Planner::new(
            &models,
            pr2.camera.clone(),
            PlannerParams::default(),
            params.clone(),
        )
    };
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
        v.primitives.len()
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
