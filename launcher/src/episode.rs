//! The closed loop in one process (`vantage eval`): the simulated PR2 scans, the stage
//! libraries segment, register, update the belief and plan, the robot moves, until the
//! planner grasps or gives up. No IPC; the same calls the stage binaries make.

use std::borrow::Cow;

use pipeline::{
    BeliefStage, CycleStates, Derived, Parts, Pipeline, PlanStage, RegisterStage, Scan,
    SegmentStage,
};
use planner::{Command, Planner, Policy};
use world::truth::pose_error;
use world::{Database, RobotPose, Scene, SimWorld};

pub use pipeline::{load_stage_params, StageParams, Tolerance};

use crate::summary::{
    ActionRecord, DecisionRecord, HypothesisRecord, Latency, ObjectPose, Outcome, RobotRecord,
    StepRecord, Summary,
};

/// The stages, built once and shared by every episode (templates and self-occlusion tables
/// are the costly parts).
pub struct Stages<'d> {
    pub db: &'d Database,
    pub params: StageParams,
    pub segment: SegmentStage,
    pub register: RegisterStage,
    /// The class models and the planner's views (the templates are the registrar's).
    pub derived: Derived,
}

impl<'d> Stages<'d> {
    /// Every derived part built here, in memory.
    pub fn new(db: &'d Database, params: StageParams) -> Self {
        let derived = Derived::build(db, &params, Parts::ALL);
        Self::with_derived(db, params, derived)
    }

    /// Over derived parts of `db` and `params` built before (all of them: the cache's).
    pub fn with_derived(db: &'d Database, params: StageParams, mut derived: Derived) -> Self {
        Self {
            segment: SegmentStage {
                params: params.segmenter.clone(),
            },
            register: RegisterStage::new(std::mem::take(&mut derived.templates), &params),
            derived,
            db,
            params,
        }
    }

    /// The planner of the parameters with `policy`.
    pub fn planner(&self, policy: Policy) -> Planner<'_> {
        pipeline::planner(&self.derived, &self.params, Some(policy))
    }

    pub fn belief(&self) -> BeliefStage<'_> {
        BeliefStage::new(&self.derived.models, &self.params)
    }
}

/// One observation as `vantage run` prints it.
pub fn describe_step(k: usize, st: &StepRecord) -> String {
    let best = st
        .hypotheses
        .iter()
        .max_by(|a, b| a.p.total_cmp(&b.p))
        .map_or("-".to_string(), |h| {
            format!("{} at ({:.3}, {:.3}, {:+.2})", h.class, h.x, h.y, h.yaw)
        });
    let action = match &st.action {
        ActionRecord::Move {
            theta,
            torso,
            expected_gain,
        } => format!(
            "move to θ {theta:+.2}, torso {torso:.3} (Δ {expected_gain:.3}, cost {:.1} s)",
            st.cost
        ),
        ActionRecord::Grasp { .. } => "grasp".to_string(),
        ActionRecord::GiveUp { why } => format!("give up: {why}"),
    };
    format!(
        "observation {k} from θ {:+.2}, torso {:.3}: {} hypotheses, f = {:.3}, best {best}; {action}{}",
        st.robot.theta,
        st.robot.torso,
        st.hypotheses.len(),
        st.utility,
        st.note.as_ref().map_or(String::new(), |n| format!(" [{n}]"))
    )
}

/// The target's true class and pose (simulation only).
pub fn truth_of(scene: &Scene) -> ObjectPose {
    let t = scene.target();
    ObjectPose {
        class: t.name.clone(),
        x: t.x,
        y: t.y,
        yaw: t.yaw,
    }
}

/// A decision is right when its class is the target's and its pose is within the tolerance
/// of the truth, modulo the class's symmetry.
pub fn is_correct(
    db: &Database,
    scene: &Scene,
    tolerance: &Tolerance,
    class_index: usize,
    pose: &cloud::Pose2,
) -> bool {
    let truth = scene.target();
    let Some(model) = db.objects.get(class_index) else {
        return false;
    };
    let (dxy, dyaw) = pose_error(model, pose, &truth.pose());
    model.name == truth.name && dxy <= tolerance.distance && dyaw <= tolerance.yaw_deg.to_radians()
}

/// One scene in closed loop with one planner, from the scene's start pose.
pub fn run_episode(
    stages: &Stages,
    planner: &Planner,
    scene: &Scene,
    seed: u64,
) -> Result<Summary, world::WorldError> {
    run_episode_in(stages, planner, scene, stages.db, seed)
}

/// [`run_episode`] in a world whose objects come from `world_db`, which may hold objects the
/// stages' database does not (a target the robot has never seen: the outcome must be
/// "unknown", not a grasp). Every scan goes through the same stage `step`s, in the same order
/// and from the same states, as in the graph of processes; the robot follows each move as
/// `pr2sim` does.
pub fn run_episode_in(
    stages: &Stages,
    planner: &Planner,
    scene: &Scene,
    world_db: &Database,
    seed: u64,
) -> Result<Summary, world::WorldError> {
    let db = stages.db;
    let params = &stages.params;
    let sim = SimWorld::new(scene, world_db, params.pr2.clone())?;
    let belief_stage = stages.belief();
    let plan = PlanStage {
        // The scene's rig, as the launcher gives the planner process.
        rig: Some(params.rig_or_of(scene)),
        ..PlanStage::new(planner, params)
    };
    let pipeline = Pipeline {
        segment: &stages.segment,
        register: &stages.register,
        belief: &belief_stage,
        plan: &plan,
    };
    let mut states = CycleStates::default();
    let mut robot = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let mut hint = scene.target_hint(world_db);
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut total_cost = 0.0;
    let mut observations = 0;
    let target_id = sim.target_id();
    let mut target_points_at_start = None;
    let (outcome, why, decision) = loop {
        let t = std::time::Instant::now();
        let scan = sim.scan(robot, world::sim::scan_seed(seed, observations));
        let scan_ms = t.elapsed().as_secs_f64() * 1e3;
        target_points_at_start
            .get_or_insert_with(|| scan.truth.iter().filter(|&&id| id == target_id).count());
        observations += 1;
        let cycle = pipeline.cycle(
            observations as u64,
            Scan {
                points: Cow::Borrowed(&scan.points),
                sensor_pose: scan.sensor_pose,
                robot,
                hint,
            },
            &mut states,
        );
        let b = &cycle.belief;
        let command = &cycle.decision.command;
        let (action, cost) = match command {
            Command::Move {
                to,
                expected_gain,
                cost,
            } => (
                ActionRecord::Move {
                    theta: to.theta,
                    torso: to.torso,
                    expected_gain: *expected_gain,
                },
                *cost,
            ),
            Command::Grasp { from, cost, .. } => (
                ActionRecord::Grasp {
                    theta: from.theta,
                    torso: from.torso,
                },
                *cost,
            ),
            Command::GiveUp { why } => (ActionRecord::GiveUp { why: why.clone() }, 0.0),
        };
        steps.push(StepRecord {
            robot: RobotRecord {
                theta: robot.theta,
                torso: robot.torso,
            },
            action,
            cost,
            utility: b.utility(),
            hypotheses: b
                .hypotheses
                .iter()
                .map(|h| HypothesisRecord {
                    class: stages.derived.models[h.class_index].name.clone(),
                    x: h.pose.x,
                    y: h.pose.y,
                    yaw: h.pose.yaw,
                    p: h.p,
                    last_weight: h.last_weight,
                    prior_flags: h.prior_flags,
                    asymmetric_seen: h.asymmetric_seen,
                    moved: h.moved,
                    fitted: h.fitted,
                    misfitted: h.misfitted,
                })
                .collect(),
            latency: Latency {
                scan_ms,
                segment_ms: cycle.segment_ms,
                register_ms: cycle.register_ms,
                belief_ms: cycle.belief_ms,
                plan_ms: cycle.plan_ms,
            },
            obstacles: states
                .plan
                .as_ref()
                .map(|p| p.primitives.clone())
                .unwrap_or_default(),
            note: (!cycle.notes.is_empty()).then(|| cycle.notes.join("; ")),
        });
        match &cycle.decision.command {
            Command::Move { to, cost, .. } => {
                total_cost += cost;
                // As `pr2sim` moves: the torso within its travel.
                robot = to.within_travel();
                // The next scan's hint: the centre of the most probable state, as `pr2sim`
                // aims it from the move.
                if let Some(h) = (cycle.decision.believed)
                    .and_then(|(class, pose)| scene.hint_at(db, class, &pose))
                {
                    hint = h;
                }
            }
            &Command::Grasp {
                class_index,
                pose,
                grasp,
                confidence,
                cost,
                ..
            } => {
                total_cost += cost;
                let m = grasp.to_homogeneous();
                break (
                    Outcome::Grasp,
                    None,
                    Some((
                        class_index,
                        DecisionRecord {
                            class: stages.derived.models[class_index].name.clone(),
                            x: pose.x,
                            y: pose.y,
                            yaw: pose.yaw,
                            grasp_pose: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
                            confidence,
                        },
                        pose,
                    )),
                );
            }
            Command::GiveUp { why } => {
                let outcome = if cycle.decision.unknown {
                    Outcome::Unknown
                } else {
                    Outcome::GaveUp
                };
                break (outcome, Some(why.clone()), None);
            }
        }
    };
    let correct = decision
        .as_ref()
        .map(|(class_index, _, pose)| is_correct(db, scene, &params.tolerance, *class_index, pose));
    Ok(Summary {
        scene: scene.name.clone(),
        policy: planner.params.policy.name().to_string(),
        seed,
        outcome,
        why,
        truth: Some(truth_of(scene)),
        decision: decision.map(|(_, d, _)| d),
        correct: Some(correct.unwrap_or(false)),
        observations,
        steps,
        stop_utility: states
            .belief
            .as_ref()
            .filter(|b| b.steps > 0 || !b.hypotheses.is_empty())
            .map(|b| b.stop_utility(&params.belief)),
        layout: Some(scene.clone()),
        total_cost,
        target_points_at_start,
        processes: Vec::new(),
    })
}
