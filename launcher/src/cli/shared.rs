//! What several subcommands share: the scene and database flags and the one way to open them, the graph.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use world::{Database, Pr2Params, RobotPose, Scene, SimWorld};

#[derive(Args)]
pub struct WorldArgs {
    /// Built-in scene name (scene1 … scene4) or a scene TOML file.
    #[arg(long, default_value = "scene1")]
    pub scene: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    pub db: String,
}

/// `--live [ADDR]`, `--ros2`: the run seen from outside while it goes on (a bridge node in the
/// graph).
#[derive(Args)]
pub struct LiveArgs {
    /// Serve every channel live over the Foxglove WebSocket protocol on ADDR (default
    /// 127.0.0.1:8765), as the log has them.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub live: Option<String>,
    /// Publish every channel as ROS 2 topics over DDS (rt/vantage/…, on the domain
    /// ROS_DOMAIN_ID names, default 0).
    #[arg(long)]
    pub ros2: bool,
}

impl LiveArgs {
    /// The graph, with the bridge when asked.
    pub fn apply(&self, mut graph: launcher::graph::Graph) -> launcher::graph::Graph {
        if let Some(addr) = &self.live {
            graph = graph.with_live(addr);
        }
        if self.ros2 {
            graph = graph.with_ros2();
        }
        graph
    }

    pub fn any(&self) -> bool {
        self.live.is_some() || self.ros2
    }
}

/// A graph run's settings for a scene and database the user named.
pub fn graph_settings(
    prefix: String,
    world: &WorldArgs,
    db: &Database,
    scene: &Scene,
    seed: u64,
    params: launcher::episode::StageParams,
    record: Option<PathBuf>,
) -> launcher::graph::RunSettings {
    launcher::graph::RunSettings::new(prefix, &world.scene, db, scene, seed, params, record)
}

/// The database and scene the flags name.
pub fn open_world(args: &WorldArgs) -> Result<(Database, Scene)> {
    let db = launcher::open::database(&args.db)?;
    let scene = Scene::resolve(&args.scene, &db)?;
    Ok((db, scene))
}

/// … and the simulated robot in that scene.
pub fn load_world(args: &WorldArgs) -> Result<(Database, Scene, SimWorld)> {
    let (db, scene) = open_world(args)?;
    let sim = SimWorld::new(&scene, &db, Pr2Params::default())?;
    Ok((db, scene, sim))
}

/// Where the robot looks from, when not from the scene's start pose.
#[derive(Args)]
pub struct ViewpointArgs {
    /// Base angle on its circle (rad; default: the scene's start).
    #[arg(long, allow_negative_numbers = true)]
    pub theta: Option<f32>,
    /// Torso height (m; default: the scene's start).
    #[arg(long)]
    pub torso: Option<f32>,
}

/// The pose the flags name, checked; the scene's start pose for what they leave out.
pub fn robot_pose(scene: &Scene, at: &ViewpointArgs) -> Result<RobotPose> {
    let pose = RobotPose {
        theta: at.theta.unwrap_or(scene.robot.theta),
        torso: at.torso.unwrap_or(scene.robot.torso),
    };
    if !(0.0..=world::scene::TORSO_MAX).contains(&pose.torso) {
        bail!(
            "--torso must be within 0 … {} m, got {}",
            world::scene::TORSO_MAX,
            pose.torso
        );
    }
    Ok(pose)
}
