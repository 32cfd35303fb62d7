//! Every stage's parameters in one struct: what a graph file's `[params]` or `--params` sets,
//! read the same way by the launcher, the closed loop and every stage process.

use std::path::Path;

use anyhow::Context as _;
use belief::BeliefParams;
use planner::PlannerParams;
use registrar::RegistrarParams;
use segmenter::{FrameParams, SegmenterParams};
use serde::{Deserialize, Serialize};
use world::{Pr2Params, Rig};

/// Every stage's parameters. Each process reads the whole file and takes its tables; `[pr2]`
/// (the camera) reaches the belief and the planner from here in both modes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StageParams {
    pub pr2: Pr2Params,
    pub segmenter: SegmenterParams,
    pub registrar: RegistrarParams,
    pub belief: BeliefParams,
    pub planner: PlannerParams,
    /// Where the robot stands and aims its camera (base radius, head height, table height).
    /// The launcher sets it from the scene; without it (a real cloud) the planner takes the
    /// PR2's head height, a 1 m base circle and the table height measured at the table centre.
    pub rig: Option<Rig>,
    /// A decision is right when its pose is this close to the truth (m, deg), modulo symmetry.
    pub tolerance: Tolerance,
    /// The table frame of a real cloud without a camera pose (`perceive`, `bench segment`).
    pub frame: FrameParams,
}

impl StageParams {
    /// The rig the parameters name, else the scene's (where its robot stands, its table).
    pub fn rig_or_of(&self, scene: &world::Scene) -> Rig {
        self.rig.unwrap_or_else(|| Rig::of(scene, &self.pr2))
    }
}

/// `--params FILE`: every table optional, anything left out at its default.
pub fn load_stage_params(path: Option<&Path>) -> anyhow::Result<StageParams> {
    Ok(match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str(&text)
                .with_context(|| format!("{}: not valid stage parameters", path.display()))?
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
