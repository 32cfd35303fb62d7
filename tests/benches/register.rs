//! A first view's registration (issue #20: the registrar is most of a first cycle), broken
//! down: the target's description (normals, FPFH), SAC-IA per class (its feature neighbours
//! and its scores) and the whole `Registrar::register` as the stage runs it (rayon over the
//! classes), on the first view of each built-in scene.
//!
//! `cargo bench -p tests --bench register`

#[path = "../tests/common.rs"]
mod common;

use std::time::Instant;

use cloud::Point;
use registrar::{align, template::describe, Registrar, RegistrarParams, Target};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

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

fn main() {
    let db = Database::builtin();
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
        let described = describe(&v.target, &sensor, &params);
        let describe_ms = median_ms(runs, || {
            std::hint::black_box(describe(&v.target, &sensor, &params));
        });
        let sac_ms = median_ms(runs, || {
            for t in &reg.templates {
                std::hint::black_box(align::sac_ia(&described, v.table_z, t, &params, 1));
            }
        });
        let keypoints: Vec<usize> = (0..described.points.len())
            .step_by((described.points.len() / params.keypoints.max(1)).max(1))
            .collect();
        let neighbours_ms = median_ms(runs, || {
            for t in &reg.templates {
                for &i in &keypoints {
                    std::hint::black_box(
                        t.feature_neighbours(&described.features[i], params.feature_pool),
                    );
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
