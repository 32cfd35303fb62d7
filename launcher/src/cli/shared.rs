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

pub fn robot_pose(scene: &Scene, theta: Option<f32>, torso: Option<f32>) -> Result<RobotPose> {
    let pose = RobotPose {
        theta: theta.unwrap_or(scene.robot.theta),
        torso: torso.unwrap_or(scene.robot.torso),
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
