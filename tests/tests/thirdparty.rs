//! Meshes as users have them (`data/thirdparty`: bullet3's low-poly mug, a scanned cup, a
//! convex-decomposed duck, at their own scales and up axes) through the closed loop: a round
//! scan is symmetric despite its uneven floor, and a target a tall box hides wholly from the
//! start is looked for, found and grasped as what it is.

use launcher::episode::{run_episode, StageParams, Stages};
use launcher::summary::Outcome;
use planner::Policy;
use world::random_scene::family_scene;
use world::symmetry::ASYMMETRIC;
use world::Database;

fn thirdparty() -> Database {
    let manifest = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/thirdparty/manifest.toml"
    );
    Database::load(manifest).unwrap()
}

/// One closed-loop episode of the family scene `family`-`seed` (its target asserted to be
/// `target`) under `policy` and `params`.
fn episode(
    db: &Database,
    (family, seed, target): (&str, u64, &str),
    policy: Policy,
    params: StageParams,
) -> launcher::summary::Summary {
    let scene = family_scene(db, family, seed).unwrap();
    assert_eq!(scene.target().name, target);
    let stages = Stages::new(db, params);
    run_episode(&stages, &stages.planner(policy), &scene, seed).unwrap()
}

#[test]
fn third_party_meshes_get_labels_that_hold_up() {
    let db = thirdparty();
    let tumbler = db.get("tumbler").unwrap();
    assert!(
        tumbler.axis.is_some() && tumbler.symmetric_whole(),
        "a scanned cup is round"
    );
    assert_eq!(tumbler.grasps.len(), 8, "rim grasps");
    let mug = db.get("mug").unwrap();
    assert!(!mug.symmetric_whole());
    // Its handle runs along +y beyond the 41 mm body: that, and only that, is asymmetric.
    let axis = mug.axis.unwrap();
    let asymmetric: Vec<_> = (mug.points.iter().zip(&mug.labels))
        .filter(|(_, &l)| l == ASYMMETRIC)
        .map(|(p, _)| (p.x - axis[0]).hypot(p.y - axis[1]))
        .collect();
    assert!(
        !asymmetric.is_empty() && asymmetric.iter().all(|&r| r > 0.038),
        "{asymmetric:?}"
    );
    assert_eq!(mug.grasps.len(), 1, "a handle grasp");
    assert!(
        db.get("bunny").unwrap().axis.is_none(),
        "a bunny has no revolve axis"
    );
    // y-up meshes at their own scale: the duck stands about 77 mm high.
    let duck = db.get("duck").unwrap().height();
    assert!((0.07..0.085).contains(&duck), "duck height {duck}");
}

#[test]
fn third_party_targets_hidden_or_round_are_decided_right() {
    let db = thirdparty();
    let stages = Stages::new(&db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    // behind-107 (the mug) and behind-110 (the tumbler): wholly hidden from the start;
    // random-106: the tumbler, once given up on for its uneven floor.
    for (family, seed) in [("behind", 107), ("behind", 110), ("random", 106)] {
        let scene = family_scene(&db, family, seed).unwrap();
        let s = run_episode(&stages, &planner, &scene, seed).unwrap();
        let first = &s.steps[0];
        eprintln!(
            "{}: {:?} after {} observations, first view {} hypotheses",
            scene.name,
            s.outcome,
            s.observations,
            first.hypotheses.len()
        );
        if family == "behind" {
            assert!(
                first.hypotheses.is_empty(),
                "{}: hidden at the start",
                scene.name
            );
        }
        assert_eq!(s.outcome, Outcome::Grasp, "{}: {:?}", scene.name, s.why);
        assert_eq!(s.correct, Some(true), "{}: {:?}", scene.name, s.decision);
    }
}

/// behind-126: a first view of 28 points leaves the duck 13° off. Refined only, ICP keeps it
/// near there however much of it later views show, and it is grasped at 1.00 confidence,
/// wrong; searched afresh once its target has grown (`reregister_growth`), it is grasped right.
#[test]
fn a_fit_to_a_sliver_is_searched_again_once_the_target_shows() {
    let db = thirdparty();
    let scene = family_scene(&db, "behind", 126).unwrap();
    let run = |params: StageParams| {
        let stages = Stages::new(&db, params);
        let s = run_episode(&stages, &stages.planner(Policy::Greedy), &scene, 126).unwrap();
        (s.outcome, s.correct, s.decision)
    };
    let mut refine_only = StageParams::default();
    refine_only.registrar.reregister_growth = f32::INFINITY;
    let (outcome, correct, decision) = run(refine_only);
    assert!(
        outcome == Outcome::Grasp && correct == Some(false),
        "refined only: {outcome:?}, right {correct:?}, {decision:?}"
    );
    let (outcome, correct, decision) = run(StageParams::default());
    assert!(
        outcome == Outcome::Grasp && correct == Some(true),
        "searched again: {outcome:?}, right {correct:?}, {decision:?}"
    );
}

#[test]
fn a_target_with_no_axis_is_held_in_several_poses_and_started_again_from_a_better_view() {
    let db = thirdparty();
    let stages = Stages::new(&db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    // The bunny, first seen as a sliver: before, its one registration was 2–5 cm and tens of
    // degrees off, every later view contradicted it, and the run gave up after 12 views.
    for (family, seed) in [("behind", 105), ("random", 113)] {
        let scene = family_scene(&db, family, seed).unwrap();
        assert_eq!(scene.target().name, "bunny", "{}", scene.name);
        let s = run_episode(&stages, &planner, &scene, seed).unwrap();
        let bunnies = |step: &launcher::summary::StepRecord| {
            step.hypotheses
                .iter()
                .filter(|h| h.class == "bunny")
                .count()
        };
        assert!(
            bunnies(&s.steps[0]) >= 2,
            "{}: several records of a class with no axis",
            scene.name
        );
        assert!(
            s.steps.iter().any(|step| step
                .note
                .as_deref()
                .is_some_and(|n| n.contains("started again"))),
            "{}: no restart from a better view",
            scene.name
        );
        assert_eq!(s.outcome, Outcome::Grasp, "{}: {:?}", scene.name, s.why);
        assert_eq!(s.correct, Some(true), "{}: {:?}", scene.name, s.decision);
    }
}

/// behind-138: the duck's roundish body is 39 % of it. Fitted again with that body's axis on
/// the tumbler's (the second fit meant for a mug whose handle is hidden), it fitted the first
/// view better 25° off, no later view was registered afresh, and it was grasped 19° off at
/// 0.975. The second fit is for a class whose round body is most of it.
#[test]
fn a_duck_is_not_fitted_as_a_round_body_with_a_handle() {
    let s = episode(
        &thirdparty(),
        ("behind", 138, "duck"),
        Policy::Greedy,
        StageParams::default(),
    );
    assert_eq!(s.outcome, Outcome::Grasp, "{:?}", s.why);
    assert_eq!(s.correct, Some(true), "{:?}", s.decision);
}

/// random-12030: the duck's views fit turns 20–30° apart almost alike. Its two sector
/// neighbours, each held at the edge nearest the truth, kept a third of the mass each view
/// after view, and greedy gave up after 11 views ("duck holds 100 % of the mass, its most
/// probable pose 4x %"). Reckoned one state with the sector that found its best turn inside
/// (`BeliefParams::edge_joins`), the duck is grasped, sooner.
#[test]
fn a_duck_whose_sector_neighbours_lean_on_its_sector_is_grasped() {
    let db = thirdparty();
    let run = |edge_joins: bool| {
        let mut params = StageParams::default();
        params.belief.edge_joins = edge_joins;
        episode(&db, ("random", 12030, "duck"), Policy::Greedy, params)
    };
    let apart = run(false);
    assert_eq!(apart.outcome, Outcome::GaveUp, "{:?}", apart.decision);
    let joined = run(true);
    assert_eq!(joined.outcome, Outcome::Grasp, "{:?}", joined.why);
    assert_eq!(joined.correct, Some(true), "{:?}", joined.decision);
    assert!(joined.observations < apart.observations);
}

/// Dev random-23015: a bunny, no revolve axis, whose 180° flip fitted every view at 6–7 mm
/// while the truth fitted each at about 3 mm. The linear weight moved the odds by only 1.2 a
/// view: after twelve views the truth held 78 %, under `min_confidence`, and greedy gave up.
/// The flip has fitted the last three views clearly worse than the truth fitted them well: it
/// no longer counts against the truth's confidence (`BeliefParams::outfit_views`).
#[test]
fn a_bunny_whose_flip_fits_every_view_clearly_worse_is_grasped() {
    let db = thirdparty();
    let run = |outfit_views: usize| {
        let mut params = StageParams::default();
        params.belief.outfit_views = outfit_views;
        episode(&db, ("random", 23015, "bunny"), Policy::Greedy, params)
    };
    let every_mass = run(0);
    assert_eq!(
        every_mass.outcome,
        Outcome::GaveUp,
        "{:?}",
        every_mass.decision
    );
    let outfitted = run(3);
    assert_eq!(outfitted.outcome, Outcome::Grasp, "{:?}", outfitted.why);
    assert_eq!(outfitted.correct, Some(true), "{:?}", outfitted.decision);
    assert!(outfitted.observations < every_mass.observations);
}

/// random-29078 under the random policy: the first view showed 445 points of a duck, a bunny
/// fitted them, and the baseline grasped the bunny at 0.90 on that sliver. Greedy looked closer
/// first (`min_seen_share`); now a baseline, too, does not grasp a state the views could show
/// only a sliver of: it keeps to its order, and grasps the duck once a view shows it.
#[test]
fn a_baseline_does_not_grasp_a_sliver() {
    let s = episode(
        &thirdparty(),
        ("random", 29078, "duck"),
        Policy::Random,
        StageParams::default(),
    );
    assert_eq!(s.outcome, Outcome::Grasp, "{:?}", s.why);
    assert_eq!(s.correct, Some(true), "{:?}", s.decision);
    assert!(s.observations > 1);
}
