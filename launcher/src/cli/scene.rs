//! `vantage scene`: random scenes, and what the robot sees of one.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use world::random_scene::family_scene;
use world::truth::target_coverage;
use world::{Database, RobotPose, Scene, SimWorld};

use super::shared::{load_world, robot_pose, ViewpointArgs, WorldArgs};

#[derive(Subcommand)]
pub enum SceneCommand {
    /// Write a seeded random scene: a target partly hidden by 1–4 obstacles or objects
    /// (`--family random`), or behind a tall box that often hides it wholly (`behind`).
    Random {
        #[arg(long)]
        seed: u64,
        #[arg(long, default_value = "random")]
        family: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "builtin")]
        db: String,
    },
    /// Print the scene's bodies and how much of each the robot sees from its start pose.
    Show {
        #[command(flatten)]
        world: WorldArgs,
        #[command(flatten)]
        at: ViewpointArgs,
    },
}

pub fn show(scene: &Scene, db: &Database, sim: &SimWorld, robot: RobotPose) {
    let scan = sim.scan(robot, 0);
    println!(
        "scene {} from θ = {:.3} rad, torso = {:.3} m: {} points",
        scene.name,
        robot.theta,
        robot.torso,
        scan.points.len()
    );
    for id in 0..=sim.body_count() as u16 {
        let n = scan.truth.iter().filter(|&&t| t == id).count();
        let marker = if id == sim.target_id() {
            "  (target)"
        } else {
            ""
        };
        println!(
            "  {:>3} {:<16} {:>7} points{marker}",
            id,
            sim.name_of(id),
            n
        );
    }
    let c = target_coverage(&scan, sim, scene, db, 0.006);
    println!(
        "target {}: {:.0} % of its surface seen, {:.0} % of its asymmetric part",
        scene.target().name,
        100.0 * c.seen,
        100.0 * c.seen_asymmetric
    );
}

pub fn scene(command: SceneCommand) -> Result<()> {
    match command {
        SceneCommand::Random {
            seed,
            family,
            out,
            db,
        } => {
            let db = launcher::open::database(&db)?;
            let scene = family_scene(&db, &family, seed)?;
            std::fs::write(&out, scene.to_toml())
                .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "wrote {} ({} objects, {} obstacles)",
                out.display(),
                scene.objects.len(),
                scene.obstacles.len()
            );
        }
        SceneCommand::Show { world, at } => {
            let (db, scene, sim) = load_world(&world)?;
            let robot = robot_pose(&scene, &at)?;
            show(&scene, &db, &sim, robot);
        }
    }
    Ok(())
}
