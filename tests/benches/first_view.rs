//! The slow tail of the decision cycle (issue #20), in one process so that a change is seen
//! without the graph's noise: every cycle of the built-in scenes run closed loop (greedy) with
//! the stages' own `step`s, each stage's time per cycle, and the slowest cycles; then a first
//! view's registration broken down — the target's description (normals, FPFH), SAC-IA per
//! class (its feature neighbours and its scores) and the whole `Registrar::register` as the
//! stage runs it (rayon over the classes). `vantage bench` measures the graph itself.
//!
//! `cargo bench -p tests --bench first_view`

#[path = "../tests/common.rs"]
mod common;

use std::time::Instant;

use cloud::Point;
use launcher::episode::{run_episode, Stages};
use pipeline::StageParams;
use planner::Policy;
use registrar::{align, template::describe_target, Registrar, RegistrarParams, Target};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld, BUILTIN_SCENES};

/// Milliseconds per call of `f`, the median of `runs`.
fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// The value at `q` (0–1) of sorted `v`, nearest rank.
fn quantile(v: &[f64], q: f64) -> f64 {
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

/// Every cycle of the built-in scenes, `runs` times each, one scene at a time: per cycle the
/// median of each stage's time over the runs (the decisions are the same every run).
fn cycles(db: &Database, runs: usize) {
    let stages = Stages::new(db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    // (scene, seq, [segment, register, belief, plan]) per cycle.
    let mut rows: Vec<(&str, usize, [f64; 4])> = Vec::new();
    for name in BUILTIN_SCENES {
        let scene = builtin_scene(name).expect("a built-in scene");
        let mut per_run: Vec<Vec<[f64; 4]>> = Vec::new();
        for _ in 0..runs {
            let summary = run_episode(&stages, &planner, &scene, 0).expect("the scene runs");
            per_run.push(
                summary
                    .steps
                    .iter()
                    .map(|s| {
                        let l = &s.latency;
                        [l.segment_ms, l.register_ms, l.belief_ms, l.plan_ms]
                    })
                    .collect(),
            );
        }
        for seq in 0..per_run[0].len() {
            let mut median = [0.0; 4];
            for (stage, m) in median.iter_mut().enumerate() {
                let mut v: Vec<f64> = per_run.iter().map(|r| r[seq][stage]).collect();
                v.sort_by(f64::total_cmp);
                *m = v[v.len() / 2];
            }
            rows.push((name, seq + 1, median));
        }
    }
    let names = ["segmenter", "registrar", "belief", "planner", "cycle"];
    println!(
        "{} cycles of the built-in scenes in one process, median of {runs} runs each",
        rows.len()
    );
    println!(
        "{:<10} {:>8} {:>8} {:>8}",
        "stage", "p50 ms", "p90 ms", "p99 ms"
    );
    for (k, name) in names.iter().enumerate() {
        let mut v: Vec<f64> = rows
            .iter()
            .map(|r| if k < 4 { r.2[k] } else { r.2.iter().sum() })
            .collect();
        v.sort_by(f64::total_cmp);
        println!(
            "{name:<10} {:>8.1} {:>8.1} {:>8.1}",
            quantile(&v, 0.5),
            quantile(&v, 0.9),
            quantile(&v, 0.99)
        );
    }
    rows.sort_by(|a, b| b.2.iter().sum::<f64>().total_cmp(&a.2.iter().sum()));
    println!("slowest cycles (ms):");
    println!(
        "{:<8} {:>4} {:>7} {:>10} {:>10} {:>8} {:>8}",
        "scene", "seq", "cycle", names[0], names[1], names[2], names[3]
    );
    for (scene, seq, t) in rows.iter().take(6) {
        println!(
            "{scene:<8} {seq:>4} {:>7.1} {:>10.1} {:>10.1} {:>8.1} {:>8.1}",
            t.iter().sum::<f64>(),
            t[0],
            t[1],
            t[2],
            t[3]
        );
    }
}

fn main() {
    let db = Database::builtin();
    cycles(&db, 5);
    let params = RegistrarParams::default();
    let reg = Registrar::new(&db, params.clone());
    let pr2 = Pr2Params::default();
    let runs = 15;
    let features: usize = reg.templates.iter().map(|t| t.features.len()).sum();
    println!(
        "{} classes, {features} template features in all",
        reg.templates.len()
    );
    println!(
        "first view, median of {runs}; sac-ia = the sum over classes on one thread, of which \
         neighbours = the feature look-ups"
    );
    println!(
        "{:<8} {:>7} {:>10} {:>9} {:>12} {:>12}",
        "scene", "points", "describe", "sac-ia", "neighbours", "register"
    );
    for name in ["scene1", "scene2", "scene3", "scene4"] {
        let scene = builtin_scene(name).expect("a built-in scene");
        let sim = SimWorld::new(&scene, &db, pr2.clone()).expect("the built-in scene renders");
        let start = RobotPose {
            theta: scene.robot.theta,
            torso: scene.robot.torso,
        };
        let v = common::view(&sim, &scene, &db, start, 0).expect("a first view");
        let sensor = Point::from(v.scan.sensor_pose.translation.vector);
        let target = Target {
            points: &v.target,
            sensor,
            table_z: v.table_z,
        };
        let described = describe_target(&v.target, &sensor, &params);
        let describe_ms = median_ms(runs, || {
            std::hint::black_box(describe_target(&v.target, &sensor, &params));
        });
        let sac_ms = median_ms(runs, || {
            for t in &reg.templates {
                std::hint::black_box(align::sac_ia(&described, v.table_z, t, &params, 1));
            }
        });
        let neighbours_ms = median_ms(runs, || {
            for t in &reg.templates {
                for feature in &described.features {
                    std::hint::black_box(t.feature_neighbours(feature, params.feature_pool));
                }
            }
        });
        let register_ms = median_ms(runs, || {
            std::hint::black_box(reg.register(&target));
        });
        println!(
            "{name:<8} {:>7} {describe_ms:>10.2} {sac_ms:>9.2} {neighbours_ms:>12.2} {register_ms:>12.2}",
            v.target.len(),
        );
    }
}
