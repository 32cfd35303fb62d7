//! `vantage scan`: one simulated depth scan written as PCD or PLY.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use cloud::io::{write_pcd, PcdEncoding};

use super::shared::{load_world, robot_pose, ViewpointArgs, WorldArgs};

#[derive(Args)]
pub struct ScanArgs {
    #[command(flatten)]
    world: WorldArgs,
    #[command(flatten)]
    at: ViewpointArgs,
    /// Seeds the scan noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file; .pcd (binary) or .ply by extension.
    #[arg(long)]
    out: PathBuf,
}

pub fn write_scan(path: &std::path::Path, points: &[cloud::Point]) -> Result<()> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("ply") => cloud::io::write_ply(
            path,
            &cloud::io::PlyData {
                vertices: points.to_vec(),
                faces: vec![],
            },
            cloud::io::PlyEncoding::BinaryLittleEndian,
        )?,
        Some("pcd") => write_pcd(path, points, PcdEncoding::Binary)?,
        _ => bail!("{}: the output must end in .pcd or .ply", path.display()),
    }
    Ok(())
}

pub fn scan(args: ScanArgs) -> Result<()> {
    let (_, scene, sim) = load_world(&args.world)?;
    let robot = robot_pose(&scene, &args.at)?;
    let scan = sim.scan(robot, args.seed);
    write_scan(&args.out, &scan.points)?;
    println!(
        "wrote {} points to {}",
        scan.points.len(),
        args.out.display()
    );
    Ok(())
}
