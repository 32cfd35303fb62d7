//! The registrar against the simulator's truth, over 200 seeded views: random scenes (the
//! target partly hidden), the target segment taken from the ground truth.

use cloud::{Point, Pose2};
use registrar::{ClassFit, Registrar, RegistrarParams, Target};
use world::random_scene::{random_scene, RandomSceneParams};
use world::truth::target_coverage;
use world::{Database, Pr2Params, RobotPose, SimWorld};

struct View {
    class: usize,
    truth: Pose2,
    fits: Vec<ClassFit>,
    asymmetric_seen: f32,
    symmetric_whole: bool,
}

fn views(db: &Database, reg: &Registrar, n: u64) -> Vec<View> {
    let mut out = Vec::new();
    for seed in 0..n {
        let scene = random_scene(db, 1000 + seed, &RandomSceneParams::default()).unwrap();
        let sim = SimWorld::new(&scene, db, Pr2Params::default()).unwrap();
        // From the start pose or from somewhere else around the table.
        let theta = if seed % 2 == 0 {
            scene.robot.theta
        } else {
            (seed as f32 * 0.77).sin() * 1.2
        };
        let scan = sim.scan(
            RobotPose {
                theta,
                torso: scene.robot.torso,
            },
            seed,
        );
        let points: Vec<Point> = scan.points_of(sim.target_id());
        if points.len() < 100 {
            continue;
        }
        let target = Target {
            points: &points,
            sensor: Point::from(scan.sensor_pose.translation.vector),
            table_z: scene.table.height,
        };
        let t = scene.target();
        let class = db.index_of(&t.name).unwrap();
        let coverage = target_coverage(&scan, &sim, &scene, db, 0.006);
        out.push(View {
            class,
            truth: t.pose(),
            fits: reg.register(&target),
            asymmetric_seen: coverage.seen_asymmetric,
            symmetric_whole: db.objects[class].symmetric_whole(),
        });
    }
    out
}

#[test]
fn poses_and_classes_over_200_views() {
    let db = Database::builtin();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let all = views(&db, &reg, 220);
    assert!(all.len() >= 200, "only {} views", all.len());
    let (mut asym, mut asym_right, mut asym_smallest, mut sym, mut sym_right) = (0, 0, 0, 0, 0);
    let mut misses = Vec::new();
    for (k, v) in all.iter().enumerate() {
        let fit = &v.fits[v.class];
        let (dxy, dyaw) = fit.pose.error_to(&v.truth);
        let smallest = v.fits.iter().all(|f| f.fitness.error >= fit.fitness.error);
        if !v.symmetric_whole && v.asymmetric_seen >= 0.2 {
            asym += 1;
            let right = dxy <= 0.01 && dyaw <= 5f32.to_radians();
            asym_right += right as usize;
            asym_smallest += smallest as usize;
            if !right || !smallest {
                misses.push(format!(
                    "view {k} class {}: {dxy:.3} m, {:.1}°, e {:.4}, smallest {smallest}",
                    db.objects[v.class].name,
                    dyaw.to_degrees(),
                    fit.fitness.error
                ));
            }
        } else if v.symmetric_whole || v.asymmetric_seen < 0.02 {
            // Only the symmetric part is seen: right modulo the rotation about the axis.
            sym += 1;
            let right = dxy <= 0.01;
            sym_right += right as usize;
            if !right {
                misses.push(format!(
                    "view {k} class {} (symmetric part): {dxy:.3} m",
                    db.objects[v.class].name
                ));
            }
        }
    }
    println!("asymmetric part ≥ 20 % seen: {asym_right}/{asym} poses right, {asym_smallest}/{asym} smallest e");
    println!("symmetric part only: {sym_right}/{sym} poses right modulo symmetry");
    println!("misses:\n{}", misses.join("\n"));
    assert!(asym >= 40, "only {asym} views show the asymmetric part");
    // Issue #4 asks for 99 %. With ICP from the best rotation alone this gave 92 of 93: a mug
    // showing 22 % of its handle stopped 6.8° off (`rotation_starts`); now 93 of 93.
    assert!(
        asym_right as f32 >= 0.99 * asym as f32,
        "{asym_right}/{asym} poses within 1 cm and 5°"
    );
    assert!(
        asym_smallest as f32 >= 0.9 * asym as f32,
        "{asym_smallest}/{asym} with the smallest e"
    );
    assert!(
        sym_right as f32 >= 0.99 * sym as f32,
        "{sym_right}/{sym} symmetric views right"
    );
}

fn mug_view(db: &Database) -> (Vec<Point>, Point, f32) {
    let scene = world::builtin_scene("scene2").unwrap();
    let sim = SimWorld::new(&scene, db, Pr2Params::default()).unwrap();
    let scan = sim.scan(
        RobotPose {
            theta: 0.8,
            torso: 0.2,
        },
        3,
    );
    let points = scan.points_of(sim.target_id());
    (
        points,
        Point::from(scan.sensor_pose.translation.vector),
        scene.table.height,
    )
}

#[test]
fn a_plate_does_not_pass_for_a_mug_and_threads_do_not_change_the_fit() {
    let db = Database::builtin();
    let reg = Registrar::new(&db, RegistrarParams::default());
    let (points, sensor, table_z) = mug_view(&db);
    let target = Target {
        points: &points,
        sensor,
        table_z,
    };
    let fits = reg.register(&target);
    let mug = fits[db.index_of("mug").unwrap()];
    let plate = fits[db.index_of("plate").unwrap()];
    // e_T of the belief will be about 1 cm (issue #5); the plate must stay well above it.
    assert!(mug.fitness.error < 0.004, "mug e {}", mug.fitness.error);
    assert!(
        plate.fitness.error > 0.01,
        "plate e {}",
        plate.fitness.error
    );
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    assert_eq!(
        single.install(|| reg.register(&target)),
        fits,
        "one thread gives the same fits"
    );
    // A later view refines from the previous poses and keeps the mug.
    let refined = reg.refine(&target, &fits);
    let (dxy, dyaw) = refined[mug.class_index].pose.error_to(&mug.pose);
    assert!(
        dxy < 0.005 && dyaw < 0.05,
        "refine moved the mug by {dxy} m, {dyaw} rad"
    );
}
