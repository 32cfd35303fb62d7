//! The summary of one run (DESIGN §4): what `vantage run --summary` and `vantage eval --json`
//! write, and what reports read back.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Grasp,
    /// No database class fits the target.
    Unknown,
    GaveUp,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectPose {
    pub class: String,
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    pub class: String,
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
    /// Gripper pose in the world frame, row-major 4 × 4.
    pub grasp_pose: [[f32; 4]; 4],
    pub confidence: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotRecord {
    pub theta: f32,
    pub torso: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HypothesisRecord {
    pub class: String,
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
    /// Unnormalised p(φ).
    pub p: f64,
    pub last_weight: f32,
    pub prior_flags: u32,
    /// Some view showed its asymmetric part (a handle) where it puts it.
    pub asymmetric_seen: bool,
    /// The last view moved it farther than the belief's `same_state` or started it afresh:
    /// not a state to grasp yet.
    #[serde(default)]
    pub moved: bool,
    /// The views (bit 0 the latest) it fitted within `accept_error`, and clearly worse
    /// (`belief::Hypothesis::fitted`, `misfitted`).
    #[serde(default)]
    pub fitted: u32,
    #[serde(default)]
    pub misfitted: u32,
}

/// What the planner commanded after an observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ActionRecord {
    Move {
        theta: f32,
        torso: f32,
        expected_gain: f64,
    },
    /// Grasp, standing here.
    Grasp {
        theta: f32,
        torso: f32,
    },
    GiveUp {
        why: String,
    },
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    pub scan_ms: f64,
    pub segment_ms: f64,
    pub register_ms: f64,
    pub belief_ms: f64,
    pub plan_ms: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Where the observation was taken.
    pub robot: RobotRecord,
    pub action: ActionRecord,
    /// c(a) of the move; for a grasp, the motion to the pose it is grasped from.
    pub cost: f32,
    /// f = 1 − M after this observation.
    pub utility: f64,
    pub hypotheses: Vec<HypothesisRecord>,
    pub latency: Latency,
    /// The obstacle primitives the segmenter fitted to this observation.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<cloud::Primitive>,
    /// Why the observation could not be used, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scene: String,
    pub policy: String,
    pub seed: u64,
    pub outcome: Outcome,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// The target's class and pose (simulation only).
    pub truth: Option<ObjectPose>,
    pub decision: Option<DecisionRecord>,
    /// The decision's class is the truth's and its pose within the tolerance, modulo symmetry
    /// (simulation only).
    pub correct: Option<bool>,
    pub steps: Vec<StepRecord>,
    /// The utility the belief stops at, Q·(1 − 1/N) (what reports mark on the utility plot).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_utility: Option<f64>,
    /// The scene as simulated: table, objects, obstacles (simulation only; the report's map).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<world::Scene>,
    pub total_cost: f32,
    pub observations: usize,
    /// Points of the target in the first scan, by the simulator's truth (simulation in one
    /// process only): 0 when the scene hides it wholly from the start pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_points_at_start: Option<usize>,
    /// Per process of a graph run (`vantage run`; empty in one process): what it cost.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub processes: Vec<ProcessRecord>,
}

/// One process of a graph run: CPU time (user + system, over its life, startup included) and
/// peak resident memory (shared memory it mapped included).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessRecord {
    pub name: String,
    pub cpu_s: f64,
    pub peak_mib: f64,
}
