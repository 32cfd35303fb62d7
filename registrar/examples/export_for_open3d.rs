//! Exports what `bench/open3d_compare.py` needs to run Open3D's FPFH + RANSAC + ICP on the
//! same clouds as our registrar (issue #4): for five views of built-in scene 1 (the frying pan
//! behind a box and a bowl) that show at least 20 % of its handle (the first five, base angles
//! from −1.6 rad in steps of 0.1 at the start torso height, each its own noise seed; views of the body alone fix the yaw only modulo its
//! symmetry, for either method), the target
//! segment as PCD (the simulator's own labels, so both sides get the same points), every
//! class's template as the sensor samples it (object frame, z above the table top), the truth,
//! and our registrar's result and wall time for all six classes, in `views.json`.
//!
//! `cargo run --release -p registrar --example export_for_open3d -- OUT_DIR`

use std::time::Instant;

use cloud::io::{write_pcd, PcdEncoding};
use cloud::Point;
use registrar::{Registrar, RegistrarParams, Target};
use world::truth::{pose_error, target_coverage};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

fn main() -> anyhow::Result<()> {
    let out = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or_else(|| anyhow::anyhow!("usage: export_for_open3d OUT_DIR"))?,
    );
    std::fs::create_dir_all(&out)?;
    let db = Database::builtin();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let scene = builtin_scene("scene1").expect("built in");
    let sim = SimWorld::new(&scene, &db, Pr2Params::default())?;
    let truth = scene.target();
    let class = db
        .index_of(&truth.name)
        .expect("the target is in the database");
    for t in &reg.templates {
        let name = &db.objects[t.class_index].name;
        write_pcd(
            &out.join(format!("template_{name}.pcd")),
            &t.view_points,
            PcdEncoding::Binary,
        )?;
    }
    let mut views = Vec::new();
    let mut k = 0;
    for step in 0..=32 {
        if views.len() == 5 {
            break;
        }
        let theta = -1.6 + 0.1 * step as f32;
        let robot = RobotPose {
            theta,
            torso: scene.robot.torso,
        };
        let scan = sim.scan(robot, step);
        let seen = target_coverage(&scan, &sim, &scene, &db, 0.005);
        if seen.seen_asymmetric < 0.2 {
            continue;
        }
        let points: Vec<Point> = scan.points_of(sim.target_id());
        let file = format!("view{k}_target.pcd");
        k += 1;
        write_pcd(&out.join(&file), &points, PcdEncoding::Binary)?;
        let target = Target {
            points: &points,
            sensor: Point::from(scan.sensor_pose.translation.vector),
            table_z: scene.table.height,
        };
        let started = Instant::now();
        let fits = reg.register(&target);
        let ms = started.elapsed().as_secs_f64() * 1e3;
        let fit = fits
            .iter()
            .find(|f| f.class_index == class)
            .expect("every class is fitted");
        let (dxy, dyaw) = pose_error(&db.objects[class], &fit.pose, &truth.pose());
        eprintln!(
            "view {} (θ {theta:+.1}, handle {:.0} % seen): {} points, ours {ms:.1} ms, error {:.1} mm {:.2}°",
            k - 1,
            100.0 * seen.seen_asymmetric,
            points.len(),
            dxy * 1e3,
            dyaw.to_degrees()
        );
        views.push(serde_json::json!({
            "view": k - 1,
            "theta": theta,
            "handle_seen": seen.seen_asymmetric,
            "target": file,
            "points": points.len(),
            "table_z": scene.table.height,
            "sensor": [target.sensor.x, target.sensor.y, target.sensor.z],
            "truth": {"class": truth.name, "x": truth.x, "y": truth.y, "yaw": truth.yaw},
            "ours": {
                "ms_all_classes": ms,
                "x": fit.pose.x, "y": fit.pose.y, "yaw": fit.pose.yaw,
                "error_mm": dxy * 1e3, "error_deg": dyaw.to_degrees(),
            },
        }));
    }
    std::fs::write(
        out.join("views.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "threads": rayon::current_num_threads(),
            "classes": db.objects.len(),
            "views": views,
        }))?,
    )?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
