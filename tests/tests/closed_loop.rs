//! The in-process closed loop (`vantage eval`) against the simulator's truth: scene 1 in a
//! few looks, greedy against BFS on random scenes, and the same decisions for the same seed.

mod common;

use launcher::episode::{run_episode, StageParams, Stages};
use launcher::eval::{evaluate, load_scenes, stats, table};
use launcher::summary::Outcome;
use planner::Policy;
use world::{builtin_scene, Database};

#[test]
fn greedy_grasps_scene1_right_within_three_observations() {
    let db = Database::builtin();
    let stages = Stages::new(&db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    let scene = builtin_scene("scene1").unwrap();
    let s = run_episode(&stages, &planner, &scene, 0).unwrap();
    println!("{}", serde_json::to_string_pretty(&s.decision).unwrap());
    assert_eq!(s.outcome, Outcome::Grasp, "{:?}", s.why);
    assert_eq!(s.correct, Some(true), "decision {:?}", s.decision);
    assert!(s.observations <= 3, "{} observations", s.observations);
}

#[test]
fn greedy_costs_less_than_bfs_on_30_random_scenes_and_succeeds_as_often() {
    let db = Database::builtin();
    let stages = Stages::new(&db, StageParams::default());
    // Seeds the development runs did not look at (they used 0 …).
    let seed = 5000;
    let scenes = load_scenes("random:30", &db, seed).unwrap();
    let policies = [Policy::Greedy, Policy::Bfs];
    let summaries = evaluate(&stages, &scenes, &policies, seed, false).unwrap();
    let st = stats(&summaries, &policies);
    println!("{}", table(&st));
    let (greedy, bfs) = (&st[0], &st[1]);
    assert_eq!(greedy.episodes, 30);
    assert!(
        greedy.mean_cost < bfs.mean_cost,
        "greedy {:.2} vs bfs {:.2}",
        greedy.mean_cost,
        bfs.mean_cost
    );
    assert!(
        greedy.correct >= bfs.correct,
        "greedy right in {}, bfs in {}",
        greedy.correct,
        bfs.correct
    );
}

#[test]
fn the_same_seed_gives_the_same_decisions_on_any_thread_count() {
    let db = Database::builtin();
    let stages = Stages::new(&db, StageParams::default());
    let scene = builtin_scene("scene2").unwrap();
    for policy in [Policy::Greedy, Policy::Random] {
        let planner = stages.planner(policy);
        let a = run_episode(&stages, &planner, &scene, 7).unwrap();
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = one_thread.install(|| run_episode(&stages, &planner, &scene, 7).unwrap());
        let path = |s: &launcher::summary::Summary| {
            s.steps
                .iter()
                .map(|st| (st.robot, st.action.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(path(&a), path(&b), "{policy:?}: the same moves");
        assert_eq!(a.decision, b.decision, "{policy:?}: the same decision");
        assert_eq!(a.total_cost, b.total_cost);
    }
}

#[test]
fn derived_data_read_from_the_cache_decides_as_data_built_in_memory() {
    let db = Database::builtin();
    let params = StageParams::default();
    let in_memory = Stages::new(&db, params.clone());
    let dir = tempfile::tempdir().unwrap();
    let location = cache::Location::Dir(dir.path().to_path_buf());
    // Built and kept, then read back: the views come back with every bin cast, where those
    // built in memory cast on demand.
    cache::open(
        &location,
        "builtin",
        &params,
        pipeline::Parts::NONE,
        &mut |_| {},
    )
    .unwrap();
    let opened = cache::open(
        &location,
        "builtin",
        &params,
        pipeline::Parts::ALL,
        &mut |_| {},
    )
    .unwrap();
    assert!(matches!(
        opened.provenance,
        cache::Provenance::Loaded { .. }
    ));
    let cached = Stages::with_derived(&db, params, opened.derived);
    let seed = 6100;
    let scenes = load_scenes("random:6", &db, seed).unwrap();
    for policy in [Policy::Greedy, Policy::Random] {
        let (a, b) = (in_memory.planner(policy), cached.planner(policy));
        for scene in &scenes {
            let x = run_episode(&in_memory, &a, scene, seed).unwrap();
            let y = run_episode(&cached, &b, scene, seed).unwrap();
            let steps = |s: &launcher::summary::Summary| {
                s.steps
                    .iter()
                    .map(|st| (st.robot, st.action.clone(), st.utility))
                    .collect::<Vec<_>>()
            };
            assert_eq!(steps(&x), steps(&y), "{policy:?} on {}", scene.name);
            assert_eq!(x.decision, y.decision, "{policy:?} on {}", scene.name);
        }
    }
}

/// behind-21040 (built-in): a tall box hides the mug's handle from the start pose. SAC-IA put
/// the mug 7 cm off its body; the glass fit the body, the mug's hypotheses fell to the
/// visibility prior in one view and the glass was grasped at 0.99. The mug fitted again with
/// its axis where the glass's is (`RegistrarParams::round_body_below`) keeps its body in
/// place, and greedy looks for the handle.
#[test]
fn a_mug_whose_handle_is_hidden_is_fitted_where_its_round_body_is() {
    let db = Database::builtin();
    let seed = 21040;
    let scene = world::random_scene::family_scene(&db, "behind", seed).unwrap();
    assert_eq!(scene.target().name, "mug");
    let sim = world::SimWorld::new(&scene, &db, world::Pr2Params::default()).unwrap();
    let start = world::RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let v = common::view(&sim, &scene, &db, start, world::sim::scan_seed(seed, 0)).unwrap();
    let mug = db.objects.iter().position(|o| o.name == "mug").unwrap();
    let mug_offset = |params: registrar::RegistrarParams| {
        let reg = registrar::Registrar::new(&db, params);
        let fits = reg.register(&registrar::Target {
            points: &v.target,
            sensor: cloud::Point::from(v.scan.sensor_pose.translation.vector),
            table_z: v.table_z,
        });
        let fit = fits.iter().find(|f| f.class_index == mug).unwrap();
        world::truth::pose_error(&db.objects[mug], &fit.pose, &scene.target().pose()).0
    };
    let off = mug_offset(registrar::RegistrarParams {
        round_body_below: 0.0,
        ..Default::default()
    });
    let on = mug_offset(registrar::RegistrarParams::default());
    assert!(off > 0.04, "without the second fit the mug is {off} m off");
    assert!(on < 0.015, "the mug's body is {on} m off");

    let stages = Stages::new(&db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    let s = run_episode(&stages, &planner, &scene, seed).unwrap();
    assert_eq!(s.outcome, Outcome::Grasp, "{:?}", s.why);
    assert_eq!(s.correct, Some(true), "decision {:?}", s.decision);
}
