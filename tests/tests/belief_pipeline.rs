//! The belief on real segments and registrations of simulated views, checked against the
//! simulator's truth.

mod common;

use belief::weight::weigh;
use belief::{class_models, Belief, BeliefParams, Candidate, Evidence};
use cloud::Point;
use registrar::{Registrar, RegistrarParams};
use world::random_scene::{random_scene, RandomSceneParams};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

/// Scene 1 with the built-in database: its class models, the default belief parameters, the
/// registrar and the simulator, as the tests of one scene's views take them.
fn scene1() -> (
    Database,
    Vec<belief::ClassModel>,
    BeliefParams,
    Registrar,
    world::Scene,
    SimWorld,
) {
    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let models = class_models(&db);
    let reg = Registrar::new(&db, RegistrarParams::default());
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    (db, models, BeliefParams::default(), reg, scene, sim)
}

/// The fit histories count views from distinct viewpoints: a scan again from where the last
/// was taken (a robot scanning on from one spot) replaces that view, so that one viewpoint's
/// bias never counts as the several views `outfit_views` asks for.
#[test]
fn a_view_again_from_the_same_spot_replaces_the_last_in_the_fit_histories() {
    let (db, models, params, reg, scene, sim) = scene1();
    let at = |theta: f32, seed: u64| {
        let robot = RobotPose {
            theta,
            torso: scene.robot.torso,
        };
        common::view(&sim, &scene, &db, robot, seed).unwrap()
    };
    let first = at(0.0, 0);
    let mut belief = Belief::spawn(&common::candidates(&reg, &first), &models, &params);
    let histories = |b: &Belief| {
        b.hypotheses
            .iter()
            .map(|h| (h.fitted, h.misfitted))
            .collect::<Vec<_>>()
    };
    belief.update(&first.observation(), &models, &params);
    let once = histories(&belief);
    assert!(once.iter().all(|&(f, m)| f | m <= 1), "{once:?}");
    assert!(
        once.iter().any(|&(f, _)| f == 1),
        "some state fits the first view"
    );
    // The same spot again, another scan's noise: still one view.
    belief.update(&at(0.0, 1).observation(), &models, &params);
    assert!(histories(&belief).iter().all(|&(f, m)| f | m <= 1));
    // A new spot: a second view.
    belief.update(&at(1.2, 2).observation(), &models, &params);
    let twice = histories(&belief);
    assert!(twice.iter().all(|&(f, m)| f | m <= 0b11), "{twice:?}");
    assert!(twice.iter().any(|&(f, _)| f == 0b11), "{twice:?}");
}

#[test]
fn scene1_pan_and_bowl_then_the_handle_decides() {
    let (db, models, params, reg, scene, sim) = scene1();
    let pan = db.index_of("frying_pan").unwrap();
    let bowl = db.index_of("bowl").unwrap();

    let first = common::view(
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
    let mut belief = Belief::spawn(&common::candidates(&reg, &first), &models, &params);
    let count = |b: &Belief, c: usize| b.hypotheses.iter().filter(|h| h.class_index == c).count();
    println!(
        "first view: {:?}",
        belief
            .hypotheses
            .iter()
            .map(|h| (models[h.class_index].name.as_str(), h.pose.yaw))
            .collect::<Vec<_>>()
    );
    assert!(
        count(&belief, pan) >= 4,
        "pan hypotheses at several rotations"
    );
    assert!(
        count(&belief, bowl) == 1,
        "one bowl hypothesis: its rotations are all one state"
    );
    belief.update(&first.observation(), &models, &params);
    let table = |b: &Belief| {
        b.hypotheses
            .iter()
            .map(|h| {
                format!(
                    "  {:<12} yaw {:+.2} p {:.2e} w {:.3} e {:.4} priors {:03b}",
                    models[h.class_index].name,
                    h.pose.yaw,
                    h.p,
                    h.last_weight,
                    h.last_error,
                    h.prior_flags
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    println!("after the first view:\n{}", table(&belief));
    let truth = scene.target().pose();

    // From θ = 1.2 the handle is in view (from 0.8 the segmenter cuts its tip off: issue #3).
    let second = common::view(
        &sim,
        &scene,
        &db,
        RobotPose {
            theta: 1.2,
            torso: scene.robot.torso,
        },
        1,
    )
    .unwrap();
    belief.update(&second.observation(), &models, &params);
    println!("after the second view:\n{}", table(&belief));
    let (best, confidence) = belief.best(&models, &params).unwrap();
    let (dxy, dyaw) = best.pose.error_to(&truth);
    println!("after the handle view: best {} at {dxy:.3} m, {:.1}°, confidence {confidence:.2}, f = {:.3}", models[best.class_index].name, dyaw.to_degrees(), belief.utility());
    assert_eq!(best.class_index, pan);
    assert!(
        dxy < 0.02 && dyaw < 25f32.to_radians(),
        "the right rotation wins"
    );
    // The hypotheses near the truth (two sectors may converge on it) hold most of the mass;
    // the bowl is gone. A rotation whose handle this view cannot see (it hides behind the
    // bowl) may keep a little: nothing contradicts it yet.
    let m = belief.mass();
    let near: f64 = belief
        .hypotheses
        .iter()
        .filter(|h| h.class_index == pan && h.pose.error_to(&truth).1 < 25f32.to_radians())
        .map(|h| h.p)
        .sum();
    assert!(
        near / m >= 0.8,
        "hypotheses near the truth hold {:.2} of the mass",
        near / m
    );
    for h in belief.hypotheses.iter().filter(|h| h.class_index != pan) {
        assert!(
            h.p / m < 0.01,
            "{} keeps {:.3} of the mass",
            models[h.class_index].name,
            h.p / m
        );
    }
}

#[test]
fn the_true_hypothesis_takes_no_prior_penalty_in_50_random_scenes() {
    let db = Database::builtin();
    let models = class_models(&db);
    let params = BeliefParams::default();
    let mut checked = 0;
    let mut poor = Vec::new();
    let mut missed = Vec::new();
    for seed in 0..60u64 {
        let scene = random_scene(&db, 500 + seed, &RandomSceneParams::default()).unwrap();
        let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
        let Some(v) = common::view(
            &sim,
            &scene,
            &db,
            RobotPose {
                theta: scene.robot.theta,
                torso: scene.robot.torso,
            },
            seed,
        ) else {
            continue;
        };
        // The priors judge the segments they are given: a target segment that is not the
        // target (IoU < 0.95, the segmenter's own bar; issue #3) is counted, not judged.
        let id = sim.target_id();
        let found = v.segments.target.len();
        let hits = v
            .segments
            .target
            .iter()
            .filter(|&&i| v.scan.truth[i] == id)
            .count();
        let truth = v.scan.truth.iter().filter(|&&t| t == id).count();
        let iou = hits as f32 / (found + truth - hits).max(1) as f32;
        if iou < 0.95 {
            missed.push(format!("seed {seed}: target IoU {iou:.2}"));
            continue;
        }
        let obs = v.observation();
        let evidence = Evidence::new(obs, &params);
        let t = scene.target();
        let class = db.index_of(&t.name).unwrap();
        let w = weigh(&evidence, &models[class], &t.pose(), &params);
        assert_eq!(
            w.prior_flags, 0,
            "seed {seed}: the truth ({}) violates priors {:b} (e {:.4})",
            t.name, w.prior_flags, w.error
        );
        if w.weight < 0.5 {
            // A poor fit of the truth is a segmentation miss (issue #3), not a prior.
            poor.push(format!("seed {seed}: {} e {:.4}", t.name, w.error));
        }
        checked += 1;
    }
    println!(
        "{checked} scenes; the truth fits poorly (w < 0.5) in {}:\n{}\nsegmentation misses, not judged: {}\n{}",
        poor.len(),
        poor.join("\n"),
        missed.len(),
        missed.join("\n")
    );
    assert!(checked >= 50, "only {checked} scenes segmented");
}

#[test]
fn each_prior_fires_on_a_violating_hypothesis_and_not_on_the_truth() {
    use belief::weight::{collides, hides_seen_table, unseen_violation};
    let db = Database::builtin();
    let models = class_models(&db);
    let params = BeliefParams::default();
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
    let obs = v.observation();
    let evidence = Evidence::new(obs, &params);
    let pan = &models[db.index_of("frying_pan").unwrap()];
    let truth = scene.target().pose();
    assert!(!collides(&obs, pan, &truth, &params));
    assert!(!unseen_violation(&evidence, pan, &truth, &params));
    assert!(!hides_seen_table(&obs, pan, &truth, &params));
    // Standing where the box is: it collides with the box's points.
    let box_pose = scene.obstacles[0].pose();
    assert!(collides(
        &obs,
        pan,
        &cloud::Pose2::new(box_pose.x, box_pose.y, 0.0),
        &params
    ));
    // Moved onto open table toward the robot: it would be in plain view, yet nothing was seen
    // there, and it would hide table that was seen.
    let moved = cloud::Pose2::new(0.35, -0.12, truth.yaw);
    assert!(unseen_violation(&evidence, pan, &moved, &params));
    assert!(hides_seen_table(&obs, pan, &moved, &params));
}

#[test]
fn stop_and_grasp_or_unknown() {
    use belief::{decide, Decision};
    let (db, models, params, reg, scene, sim) = scene1();
    let mut belief = None::<Belief>;
    let robot = RobotPose {
        theta: 1.2,
        torso: scene.robot.torso,
    };
    for (k, theta) in [0.0f32, 1.2].iter().enumerate() {
        let v = common::view(
            &sim,
            &scene,
            &db,
            RobotPose {
                theta: *theta,
                torso: robot.torso,
            },
            k as u64,
        )
        .unwrap();
        let b = belief
            .get_or_insert_with(|| Belief::spawn(&common::candidates(&reg, &v), &models, &params));
        b.update(&v.observation(), &models, &params);
    }
    let belief = belief.unwrap();
    assert!(
        belief.should_stop(&models, &params),
        "f = {:.3} after the handle view",
        belief.utility()
    );
    let v = common::view(&sim, &scene, &db, robot, 1).unwrap();
    let base = Point::new(robot.theta.cos(), robot.theta.sin(), 0.0);
    match decide(&belief, &models, v.table_z, &v.primitives, &[base], &params) {
        Decision::Grasp {
            class_index,
            grasp,
            confidence,
            ..
        } => {
            assert_eq!(models[class_index].name, "frying_pan");
            // The handle grasp of the true pan, within 2 cm.
            let t = scene.target();
            let truth_grasp =
                t.pose().to_isometry(scene.table.height) * db.get(&t.name).unwrap().grasps[0].pose;
            let off = (grasp.translation.vector - truth_grasp.translation.vector).norm();
            assert!(off < 0.02, "grasp {off} m from the true handle grasp");
            assert!(confidence > 0.3);
        }
        d => panic!("expected a grasp, got {d:?}"),
    }
    // Nothing under e_T: no hypothesis, and the outcome is unknown.
    let none = Belief::spawn(
        &[Candidate {
            class_index: 0,
            pose: cloud::Pose2::IDENTITY,
            error: 0.05,
            symmetry_labels: 2,
        }],
        &models,
        &params,
    );
    assert!(none.hypotheses.is_empty() && !none.should_stop(&models, &params));
    assert!(matches!(
        decide(&none, &models, 0.75, &[], &[Point::default()], &params),
        Decision::Unknown { .. }
    ));
}

/// The update shares a class's body distances among its rotation hypotheses; each must still
/// be weighed as if alone: the same priors, e within 0.2 mm + 2 % of its e alone below e_T
/// (the same zero weight beyond), and — against the exact distance to the mesh, the truth the
/// sampled surface stands for — an e that follows the exact error from one rotation to the
/// next at least as closely (alone, each rotation's e also carries how the body's random
/// samples happen to lie under its turn). Measured: 247 hypotheses, at most 0.34 mm apart;
/// spread about the exact error 0.047 mm alone, 0.029 mm shared.
#[test]
fn shared_body_distances_weigh_each_rotation_as_if_alone() {
    use parry3d::query::PointQuery;
    let db = Database::builtin();
    let models = class_models(&db);
    let params = BeliefParams::default();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let mut scenes = vec![builtin_scene("scene1").unwrap()];
    scenes.extend(
        (0..12).map(|s| random_scene(&db, 500 + s, &RandomSceneParams::default()).unwrap()),
    );
    // Per (scene, view, class): (exact, alone, shared) of each rotation hypothesis.
    let mut groups: std::collections::BTreeMap<(usize, usize, usize), Vec<[f32; 3]>> =
        Default::default();
    let mut worst = 0.0f32;
    for (n, scene) in scenes.iter().enumerate() {
        let sim = SimWorld::new(scene, &db, Pr2Params::default()).unwrap();
        let look = |theta: f32, seed: u64| {
            let robot = RobotPose {
                theta,
                torso: scene.robot.torso,
            };
            common::view(&sim, scene, &db, robot, seed)
        };
        let Some(first) = look(scene.robot.theta, 0) else {
            continue;
        };
        let mut belief = Belief::spawn(&common::candidates(&reg, &first), &models, &params);
        let views = [Some(first), look(scene.robot.theta + 0.6, 1)];
        for (k, v) in views.into_iter().flatten().enumerate() {
            let obs = v.observation();
            if belief.update(&obs, &models, &params) != belief::UpdateOutcome::Applied {
                continue;
            }
            // What the update weighs: the target and obstacles as it reduces them.
            let points = belief::Reduced::new(&obs, &params);
            let reduced = points.of(&obs);
            let evidence = Evidence::new(reduced, &params);
            for h in &belief.hypotheses {
                let model = &models[h.class_index];
                let (Some(_), Some(mesh)) = (&model.parts, &model.mesh) else {
                    continue;
                };
                let alone = weigh(&evidence, model, &h.pose, &params);
                let at = format!(
                    "{} view {k} {} yaw {:+.2}",
                    scene.name, model.name, h.pose.yaw
                );
                assert_eq!(alone.prior_flags, h.prior_flags, "{at}: priors");
                let to_object = h.pose.inverse().lifted(-reduced.table_z);
                let exact = points
                    .target
                    .iter()
                    .map(|p| {
                        let q = to_object.apply(p).to_point3();
                        let d = (mesh.project_local_point(&q, false).point - q).norm();
                        d.min(params.fitness_cap) as f64
                    })
                    .sum::<f64>()
                    / points.target.len() as f64;
                if alone.error >= params.e_t && h.last_error >= params.e_t {
                    // Beyond e_T the weight is 0 either way (and the grids coarser).
                    assert_eq!((alone.weight, h.last_weight), (0.0, 0.0), "{at}");
                    continue;
                }
                // Sampling noise, and the coarser grids far from the surface for a poor fit.
                let gap = (alone.error - h.last_error).abs();
                assert!(
                    gap < 2e-4 + 0.02 * alone.error,
                    "{at}: e {} alone, {} shared",
                    alone.error,
                    h.last_error
                );
                worst = worst.max(gap);
                groups.entry((n, k, h.class_index)).or_default().push([
                    exact as f32,
                    alone.error,
                    h.last_error,
                ]);
            }
        }
    }
    // How far each way's e strays from the exact one's, rotation to rotation: the spread of
    // (e − exact) within each group, pooled.
    let spread = |way: usize| {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for g in groups.values().filter(|g| g.len() > 1) {
            let offsets: Vec<f64> = g.iter().map(|r| (r[way] - r[0]) as f64).collect();
            let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
            sum += offsets.iter().map(|o| (o - mean).powi(2)).sum::<f64>();
            n += offsets.len() - 1;
        }
        (sum / n.max(1) as f64).sqrt()
    };
    let checked: usize = groups.values().map(Vec::len).sum();
    let (alone, shared) = (spread(1), spread(2));
    println!(
        "{checked} rotation hypotheses in {} groups; e alone against shared: at most {:.3} mm \
         apart; spread about the exact error, rotation to rotation: alone {:.4} mm, shared {:.4} mm",
        groups.len(),
        worst * 1e3,
        alone * 1e3,
        shared * 1e3
    );
    assert!(
        checked >= 40,
        "only {checked} rotation hypotheses were weighed"
    );
    assert!(
        shared <= alone,
        "shared e strays more from the exact error ({shared}) than alone ({alone})"
    );
}
