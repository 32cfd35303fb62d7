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
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool")
        .install(|| print_breakdown(&belief, &obs, &models, &params));
    c.bench_function("belief_update_scene1_first_view", |b| {
        b.iter(|| {
            let mut bl = belief.clone();
            bl.update(&obs, &models, &params);
            bl
        })
    });
}

/// Where an update's time goes (run it on a one-thread pool): each part, summed over the
/// hypotheses at their current poses, each weighed alone (the update also turns them within
/// their sectors first, and shares the body distances among a class's rotations).
fn print_breakdown(
    belief: &Belief,
    obs: &belief::Observation,
    models: &[belief::ClassModel],
    params: &BeliefParams,
) {
    use belief::weight::{collides, fitness_error, hides_seen_table, visibility};
    use std::time::Instant;
    const REPEATS: u32 = 20;
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3 / REPEATS as f64;
    let t = Instant::now();
    for _ in 0..REPEATS {
        std::hint::black_box(belief::Reduced::new(obs, params));
    }
    let downsample = ms(t);
    let full = *obs;
    let reduced = belief::Reduced::new(obs, params);
    let obs = reduced.of(obs);
    let t = Instant::now();
    for _ in 0..REPEATS {
        std::hint::black_box(belief::Evidence::new(obs, params));
    }
    let evidence_ms = ms(t);
    let evidence = belief::Evidence::new(obs, params);
    let each = |part: &dyn Fn(&belief::ClassModel, &cloud::Pose2)| {
        let t = Instant::now();
        for _ in 0..REPEATS {
            for h in &belief.hypotheses {
                part(&models[h.class_index], &h.pose);
            }
        }
        ms(t)
    };
    let fit = each(&|m, p| {
        std::hint::black_box(fitness_error(
            obs.target,
            m,
            p,
            obs.table_z,
            params.fitness_cap,
        ));
    });
    let collision = each(&|m, p| {
        std::hint::black_box(collides(&obs, m, p, params));
    });
    let seen = each(&|m, p| {
        std::hint::black_box(visibility(&evidence, m, p, params));
    });
    let table = each(&|m, p| {
        std::hint::black_box(hides_seen_table(&obs, m, p, params));
    });
    let t = Instant::now();
    for _ in 0..REPEATS {
        belief.clone().update(&full, models, params);
    }
    let whole = ms(t);
    println!(
        "one thread, ms: the whole update {whole:.2}; downsampling {downsample:.2}, evidence {evidence_ms:.2}; over the \
         hypotheses, each alone: fit {fit:.2}, collision {collision:.2}, visibility {seen:.2}, table {table:.2} \
         ({} target, {} obstacle points after downsampling)",
        reduced.target.len(),
        reduced.obstacle_points.len()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
