//! One belief update of scene 1's first-view hypotheses (18: eight frying-pan and eight
//! saucepan rotations, a bowl, a plate) on the segments of a 640 × 480 scan. Goal (issue #5):
//! under 10 ms for 16 hypotheses here.
//!
//! `cargo bench -p tests --bench belief_update`

#[path = "../tests/common.rs"]
mod common;

use belief::{class_models, Belief, BeliefParams};
use criterion::{criterion_group, criterion_main, Criterion};
use registrar::{Registrar, RegistrarParams};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn bench(c: &mut Criterion) {
    let db = Database::builtin();
    // The models' nearest-point grids move work from every update to start-up: show its cost.
    let built = std::time::Instant::now();
    let models = class_models(&db);
    println!(
        "class models built in {:.0} ms",
        built.elapsed().as_secs_f64() * 1e3
    );
    let params = BeliefParams::default();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let v = common::view(
        &sim,
        &scene,
        &db,
        RobotPose {
            theta: 0.0,
            torso: scene.robot.torso,
        },
        0,
    )
    .unwrap();
    let candidates = common::candidates(&reg, &v);
    let belief = Belief::spawn(&candidates, &models, &params);
    let obs = v.observation();
    println!(
        "{} hypotheses; segments: {} target, {} obstacle, {} table points",
        belief.hypotheses.len(),
        obs.target.len(),
        obs.obstacle_points.len(),
        obs.table_points.len()
    );
    c.bench_function("belief_update_scene1_first_view", |b| {
        b.iter(|| {
            let mut bl = belief.clone();
            bl.update(&obs, &models, &params);
            bl
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
