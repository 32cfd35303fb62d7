//! Δ(a) against the simulator's truth: nothing to gain where the robot already stands, most
//! to gain where the true pan's handle comes into view.

mod common;

use belief::{class_models, Belief, BeliefParams};
use common::first_view;
use planner::{Planner, PlannerParams, Situation};
use world::truth::target_coverage;
use world::{builtin_scene, Database, Pr2Params, Rig, RobotPose};

#[test]
fn gain_is_zero_where_the_robot_stands_and_largest_where_the_handle_shows() {
    let f = first_view("scene1");
    let (db, models, scene, start) = (&f.db, &f.models, &f.scene, f.start);
    // Constructed: the true pan at eight rotations about its axis, and a bowl where it is.
    let pan = db.index_of("frying_pan").unwrap();
    let bowl = db.index_of("bowl").unwrap();
    let truth = scene.target().pose();
    let axis = models[pan].axis.unwrap();
    let mut poses: Vec<(usize, cloud::Pose2)> = truth
        .turns_about(axis, 8)
        .into_iter()
        .map(|p| (pan, p))
        .collect();
    poses.push((bowl, truth));
    let belief = Belief::uniform(&poses);
    let planner = f.planner();
    let rig = f.rig();
    let history = [start];
    let situation = f.after(&belief, &rig, &history);
    let here = planner.expected_gains(&situation, &[start]);
    assert_eq!(
        here,
        vec![0.0],
        "the pose the robot is at shows nothing new"
    );

    let grid: Vec<RobotPose> = planner.actions(&history).iter().map(|a| a.robot).collect();
    let gains = planner.expected_gains(&situation, &grid);
    // What each view really shows of the true pan's handle.
    let handle: Vec<f32> = grid
        .iter()
        .map(|&r| target_coverage(&f.sim.scan(r, 1), &f.sim, scene, db, 0.006).seen_asymmetric)
        .collect();
    for ((r, g), h) in grid.iter().zip(&gains).zip(&handle) {
        println!(
            "θ {:+.1} torso {:.3}: Δ {g:.4}, handle {:.0} % seen",
            r.theta,
            r.torso,
            100.0 * h
        );
    }
    let best = (0..grid.len())
        .max_by(|&a, &b| gains[a].total_cmp(&gains[b]))
        .unwrap();
    assert!(
        handle[best] >= 0.2,
        "the view of largest Δ shows {:.0} % of the handle",
        100.0 * handle[best]
    );
    let max_where = |keep: &dyn Fn(f32) -> bool| {
        (0..grid.len())
            .filter(|&k| keep(handle[k]))
            .map(|k| gains[k])
            .fold(0.0, f64::max)
    };
    let showing = max_where(&|h| h >= 0.2);
    let hiding = max_where(&|h| h < 0.02);
    assert!(
        showing > hiding,
        "best Δ where the handle shows {showing:.4}, where it does not {hiding:.4}"
    );
}

/// A target that no class fits: the planner looks from a new side (a bearing at least
/// `new_side_deg` from every view taken) until `views_before_unknown` views showed it, and
/// only then says "unknown"; at once when the target is already larger than every class.
#[test]
fn no_fit_is_unknown_only_after_looking_or_when_the_target_is_larger_than_every_class() {
    let db = Database::builtin();
    let models = class_models(&db);
    let scene = builtin_scene("scene1").unwrap();
    let pr2 = Pr2Params::default();
    let params = PlannerParams::default();
    let planner = Planner::new(
        &models,
        pr2.camera.clone(),
        params.clone(),
        BeliefParams::default(),
    );
    let rig = Rig::of(&scene, &pr2);
    let nothing = Belief::uniform(&[]);
    let situation = |history: &[RobotPose], size| {
        planner.next(&Situation {
            belief: &nothing,
            primitives: &[],
            table_z: rig.table_height,
            history,
            rig: &rig,
            target_size: size,
            target_views: history.len(),
        })
    };
    let mug_sized = Some([0.1, 0.1]);
    let mut history = vec![RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    }];
    while history.len() < params.views_before_unknown {
        let planner::Command::Move { to, .. } = situation(&history, mug_sized) else {
            panic!(
                "after {} views: {:?}",
                history.len(),
                situation(&history, mug_sized)
            );
        };
        for h in &history {
            let gap = cloud::pose::wrap_angle(to.theta - h.theta)
                .abs()
                .to_degrees();
            assert!(
                gap >= params.new_side_deg - 1e-3,
                "{to:?} is {gap:.0}° from {h:?}"
            );
        }
        history.push(to);
    }
    let planner::Command::GiveUp { why } = situation(&history, mug_sized) else {
        panic!("still looking after {} views", history.len());
    };
    assert!(why.contains("seen from 3 views"), "{why}");
    // Taller than every class by more than the margin: no view can make it fit.
    let tallest = models.iter().map(|m| m.height).fold(0.0f32, f32::max);
    let tall = Some([0.1, tallest * params.larger_than_classes + 0.01]);
    let planner::Command::GiveUp { why } = situation(&history[..1], tall) else {
        panic!("a target taller than every class is looked at");
    };
    assert!(why.contains("more than every class"), "{why}");
}

/// The situation after `history` with nothing around the target but the table.
fn without_obstacles<'a>(
    belief: &'a Belief,
    rig: &'a Rig,
    history: &'a [RobotPose],
) -> Situation<'a> {
    common::situation(belief, rig, history, &[], rig.table_height)
}

/// Greedy's last resort: two states that no view tells apart (the same pan twice) still have
/// surface that no view has shown, and `show_unseen` goes to see it; once every pose has been
/// visited nothing is left, and the give-up says so, with what the belief holds.
#[test]
fn with_nothing_to_tell_apart_greedy_looks_at_what_no_view_has_shown_before_giving_up() {
    let db = Database::builtin();
    let models = class_models(&db);
    let scene = builtin_scene("scene1").unwrap();
    let pr2 = Pr2Params::default();
    // Room for a view from every pose: the budget is not what ends it here.
    let params = PlannerParams {
        max_observations: 1000,
        ..PlannerParams::default()
    };
    let planner = Planner::new(&models, pr2.camera.clone(), params, BeliefParams::default());
    let pan = db.index_of("frying_pan").unwrap();
    let truth = scene.target().pose();
    let twins = Belief::uniform(&[(pan, truth), (pan, truth)]);
    let rig = Rig::of(&scene, &pr2);
    let start = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let situation = |history| without_obstacles(&twins, &rig, history);
    let one = [start];
    let gains = planner.expected_gains(
        &situation(&one),
        &planner
            .actions(&one)
            .iter()
            .map(|a| a.robot)
            .collect::<Vec<_>>(),
    );
    // Below greedy's floor everywhere: no view is predicted to tell them apart.
    let floor = PlannerParams::default().min_gain * twins.mass();
    assert!(gains.iter().all(|&g| g <= floor), "twins: {gains:?}");
    let to = planner
        .show_unseen(&situation(&one), start)
        .expect("the far side of the pan is unseen");
    assert!(
        (to.theta - start.theta).abs() > 0.1,
        "another side, not {to:?}"
    );
    let everywhere: Vec<RobotPose> = std::iter::once(start)
        .chain(planner.actions(&one).iter().map(|a| a.robot))
        .collect();
    assert_eq!(planner.show_unseen(&situation(&everywhere), start), None);
    let planner::Command::GiveUp { why } = planner.next(&situation(&everywhere)) else {
        panic!("every pose visited, and still moving");
    };
    assert!(why.contains("that no view has shown"), "{why}");
    // And what it does know: the class, and that the twins are one state.
    assert!(
        why.ends_with("frying_pan holds 100 % of the mass, its most probable pose 100 %"),
        "{why}"
    );
}

/// At the observation budget the give-up says what the belief does hold: the leading class's
/// share of the mass apart from its most probable state's (two pan poses a quarter-turn apart
/// and a mug, equally likely: the pan is two thirds of the mass, each of its poses a third).
#[test]
fn a_give_up_tells_the_class_it_knows_from_the_pose_it_does_not() {
    let db = Database::builtin();
    let models = class_models(&db);
    let scene = builtin_scene("scene1").unwrap();
    let pr2 = Pr2Params::default();
    let params = PlannerParams {
        max_observations: 1,
        ..PlannerParams::default()
    };
    let planner = Planner::new(&models, pr2.camera.clone(), params, BeliefParams::default());
    let (pan, mug) = (
        db.index_of("frying_pan").unwrap(),
        db.index_of("mug").unwrap(),
    );
    let truth = scene.target().pose();
    let turned = cloud::Pose2 {
        yaw: truth.yaw + std::f32::consts::FRAC_PI_2,
        ..truth
    };
    let belief = Belief::uniform(&[(pan, truth), (pan, turned), (mug, truth)]);
    let rig = Rig::of(&scene, &pr2);
    let history = [RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    }];
    let planner::Command::GiveUp { why } =
        planner.next(&without_obstacles(&belief, &rig, &history))
    else {
        panic!("the budget is spent, and still moving");
    };
    assert!(
        why.starts_with("the belief has not settled after 1 observations"),
        "{why}"
    );
    assert!(
        why.ends_with("frying_pan holds 67 % of the mass, its most probable pose 33 %"),
        "{why}"
    );
}

/// Greedy predicts in full only the views that could win (the hypotheses the first update all
/// but ruled out bound Δ, `gain::Bounds`): its choice and its Δ are those of the argmax over
/// every view's full Δ per cost. Scene 3's first view leaves four of sixteen hypotheses with
/// nearly all the mass.
#[test]
fn greedy_over_the_views_that_could_win_chooses_as_over_every_view() {
    use registrar::{Registrar, RegistrarParams};
    let f = first_view("scene3");
    let (models, start) = (&f.models, f.start);
    let params = BeliefParams::default();
    let reg = Registrar::new(&f.db, RegistrarParams::default());
    let mut belief = Belief::spawn(&common::candidates(&reg, &f.view), models, &params);
    belief.update(&f.view.observation(), models, &params);
    let mass = belief.mass();
    let light = (belief.hypotheses.iter())
        .filter(|h| h.p / mass < 0.01)
        .count();
    assert!(light >= 4, "{light} hypotheses all but ruled out");
    let planner = f.planner();
    let rig = f.rig();
    let history = [start];
    let situation = f.after(&belief, &rig, &history);
    let grid: Vec<RobotPose> = planner.actions(&history).iter().map(|a| a.robot).collect();
    let gains = planner.expected_gains(&situation, &grid);
    let floor = planner.params.min_gain * mass;
    let mut best: Option<(RobotPose, f64, f64)> = None;
    for (&robot, &g) in grid.iter().zip(&gains).filter(|(_, &g)| g > floor) {
        let ratio = g / planner::cost(start, robot, &planner.params.cost) as f64;
        if best.is_none_or(|b| ratio > b.2) {
            best = Some((robot, g, ratio));
        }
    }
    let (to, gain, _) = best.expect("a view worth taking");
    match planner.next(&situation) {
        planner::Command::Move {
            to: chosen,
            expected_gain,
            ..
        } => assert_eq!((chosen, expected_gain), (to, gain)),
        other => panic!("expected a move to {to:?}, got {other:?}"),
    }
}
