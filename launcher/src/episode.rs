//! The closed loop in one process (`vantage eval`): the simulated PR2 scans, the stage
//! libraries segment, register, update the belief and plan, the robot moves, until the
//! planner grasps or gives up. No IPC; the same calls the stage binaries make.

use std::time::Instant;

use belief::{
    class_models, Belief, BeliefParams, Candidate, ClassModel, Observation, UpdateOutcome,
};
use cloud::{Point, Primitive};
use planner::{Command, Planner, PlannerParams, Policy, Situation};
use registrar::{ClassFit, Registrar, RegistrarParams, Target};
use segmenter::{segment, SegmenterInput, SegmenterParams};
use serde::{Deserialize, Serialize};
use world::truth::pose_error;
use world::{Database, Pr2Params, Rig, RobotPose, Scene, SimWorld};

use crate::summary::{
    ActionRecord, DecisionRecord, HypothesisRecord, Latency, ObjectPose, Outcome, RobotRecord,
    StepRecord, Summary,
};

/// Every stage's parameters: what a graph file or `--params` sets.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StageParams {
    pub pr2: Pr2Params,
    pub segmenter: SegmenterParams,
    pub registrar: RegistrarParams,
    pub belief: BeliefParams,
    pub planner: PlannerParams,
    /// A decision is right when its pose is this close to the truth (m, deg), modulo symmetry.
    pub tolerance: Tolerance,
    /// The table frame of a real cloud without a camera pose (`perceive`, `bench segment`).
    pub frame: segmenter::FrameParams,
}

/// `--params FILE`: every table optional, anything left out at its default.
pub fn load_stage_params(path: Option<&std::path::Path>) -> anyhow::Result<StageParams> {
    use anyhow::Context as _;
    Ok(match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str(&text).with_context(|| format!("{}", path.display()))?
        }
        None => StageParams::default(),
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tolerance {
    pub distance: f32,
    pub yaw_deg: f32,
}

impl Default for Tolerance {
    fn default() -> Self {
        Self {
            distance: 0.02,
            yaw_deg: 10.0,
        }
    }
}

/// The stages, built once and shared by every episode (templates and self-occlusion tables
/// are the costly parts).
pub struct Stages<'d> {
    pub db: &'d Database,
    pub params: StageParams,
    pub registrar: Registrar,
    pub models: Vec<ClassModel>,
}

impl<'d> Stages<'d> {
    pub fn new(db: &'d Database, params: StageParams) -> Self {
        Self {
            registrar: Registrar::new(db, params.registrar.clone()),
            models: class_models(db),
            db,
            params,
        }
    }

    pub fn planner(&self, policy: Policy) -> Planner<'_> {
        Planner::new(
            &self.models,
            self.params.pr2.camera.clone(),
            PlannerParams {
                policy,
                ..self.params.planner.clone()
            },
            self.params.belief.clone(),
        )
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The registrar's fits as the belief takes them.
pub fn candidates(fits: &[ClassFit]) -> Vec<Candidate> {
    fits.iter()
        .map(|f| Candidate {
            class_index: f.class_index,
            pose: f.pose,
            error: f.fitness.error,
            symmetry_labels: f.fitness.symmetry_labels,
        })
        .collect()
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
/// "unknown", not a grasp).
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
    let rig = Rig::of(scene, &params.pr2);
    let mut robot = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let mut hint = scene.target_hint(world_db);
    let mut history: Vec<RobotPose> = Vec::new();
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut belief: Option<Belief> = None;
    let mut fits: Vec<ClassFit> = Vec::new();
    let mut primitives: Vec<Primitive> = Vec::new();
    let mut table_z = scene.table.height;
    let mut total_cost = 0.0;
    let (outcome, why, decision) = loop {
        let mut latency = Latency::default();
        let mut note = None;
        let t = Instant::now();
        let scan = sim.scan(robot, world::sim::scan_seed(seed, history.len()));
        latency.scan_ms = ms(t);
        history.push(robot);
        let sensor = Point::from(scan.sensor_pose.translation.vector);
        let t = Instant::now();
        let segmented = segment(
            &SegmenterInput {
                points: &scan.points,
                sensor,
                hint,
            },
            &params.segmenter,
        );
        latency.segment_ms = ms(t);
        match segmented {
            Ok(seg) if !seg.target.is_empty() => {
                let target: Vec<Point> = seg.target.iter().map(|&i| scan.points[i]).collect();
                let obstacle_points: Vec<Point> = seg
                    .obstacles
                    .iter()
                    .flat_map(|o| o.indices.iter().map(|&i| scan.points[i]))
                    .collect();
                primitives = seg.obstacles.iter().map(|o| o.primitive).collect();
                // The table under the target's centroid, as the stage processes take it.
                let c = cloud::centroid(&target).unwrap_or(hint);
                table_z = seg.table.z_at(c.x, c.y);
                let t = Instant::now();
                let reg_target = Target {
                    points: &target,
                    sensor,
                    table_z,
                };
                fits = if belief.is_none() {
                    stages.registrar.register(&reg_target)
                } else {
                    stages.registrar.refine(&reg_target, &fits)
                };
                latency.register_ms = ms(t);
                let t = Instant::now();
                let b = belief.get_or_insert_with(|| {
                    Belief::spawn(&candidates(&fits), &stages.models, &params.belief)
                });
                let obs = Observation {
                    target: &target,
                    obstacle_points: &obstacle_points,
                    primitives: &primitives,
                    table_points: &seg.table_points,
                    table_z,
                    camera: planner.camera_at(&rig, robot),
                };
                if let UpdateOutcome::Rejected { why } =
                    b.update(&obs, &stages.models, &params.belief)
                {
                    note = Some(why);
                }
                latency.belief_ms = ms(t);
                // The next scan's hint: the centre of the most probable state (the segment's
                // own centroid moves with what the view shows of the object). The planner
                // process sends the same state with its move, for `pr2sim`.
                if let Some((h, _)) = b.best(&stages.models, &params.belief) {
                    let object = &db.objects[h.class_index];
                    hint = scene.centre_on_table(object, h.pose.x, h.pose.y);
                }
            }
            Ok(_) => note = Some("the target segment is empty".to_string()),
            Err(e) => note = Some(format!("segmentation: {e}")),
        }
        let Some(b) = belief.as_ref() else {
            break (
                Outcome::Unknown,
                Some(format!(
                    "target not visible at the first view ({})",
                    note.unwrap_or_default()
                )),
                None,
            );
        };
        let t = Instant::now();
        let command = planner.next(&Situation {
            belief: b,
            primitives: &primitives,
            table_z,
            history: &history,
            rig: &rig,
        });
        latency.plan_ms = ms(t);
        let (action, cost) = match &command {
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
                    class: stages.models[h.class_index].name.clone(),
                    x: h.pose.x,
                    y: h.pose.y,
                    yaw: h.pose.yaw,
                    p: h.p,
                    last_weight: h.last_weight,
                    prior_flags: h.prior_flags,
                    asymmetric_seen: h.asymmetric_seen,
                })
                .collect(),
            latency,
            obstacles: primitives.clone(),
            note,
        });
        match command {
            Command::Move { to, cost, .. } => {
                total_cost += cost;
                robot = to;
            }
            Command::Grasp {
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
                            class: stages.models[class_index].name.clone(),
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
                let outcome = if !b.fits(&stages.models, &params.belief) {
                    Outcome::Unknown
                } else {
                    Outcome::GaveUp
                };
                break (outcome, Some(why), None);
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
        observations: history.len(),
        steps,
        stop_utility: belief.as_ref().map(|b| b.stop_utility(&params.belief)),
        layout: Some(scene.clone()),
        total_cost,
        processes: Vec::new(),
    })
}
