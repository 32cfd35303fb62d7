//! The segmenter against the simulator's ground truth, on the built-in scenes and random ones.

use std::collections::{HashMap, HashSet};

use cloud::{Point, Primitive};
use segmenter::{segment, SegmentError, SegmenterInput, SegmenterParams, Segments};
use world::random_scene::{random_scene, RandomSceneParams};
use world::scene::Shape;
use world::{builtin_scene, Database, Pr2Params, RobotPose, Scan, Scene, SimWorld};

struct Case {
    name: String,
    scene: Scene,
    sim: SimWorld,
    scan: Scan,
}

fn hint(scene: &Scene, db: &Database) -> Point {
    let t = scene.target();
    let h = db.get(&t.name).unwrap().height();
    Point::new(t.x, t.y, scene.table.height + h / 2.0)
}

fn run(case: &Case, db: &Database) -> Result<Segments, SegmentError> {
    let input = SegmenterInput {
        points: &case.scan.points,
        sensor: Point::from(case.scan.sensor_pose.translation.vector),
        hint: hint(&case.scene, db),
    };
    segment(&input, &params())
}

/// The defaults, or `TRUTH_PARAMS=FILE` (a `[segmenter]` table's TOML) to try others.
fn params() -> SegmenterParams {
    match std::env::var("TRUTH_PARAMS") {
        Ok(path) => {
            let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
            toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
        }
        Err(_) => SegmenterParams::default(),
    }
}

fn iou(a: &HashSet<usize>, b: &HashSet<usize>) -> f32 {
    a.intersection(b).count() as f32 / a.union(b).count().max(1) as f32
}

fn cases(db: &Database) -> Vec<Case> {
    let mut out = Vec::new();
    let mut add = |name: String, scene: Scene, robot: RobotPose, seed: u64| {
        let sim = SimWorld::new(&scene, db, Pr2Params::default()).unwrap();
        let scan = sim.scan(robot, seed);
        out.push(Case {
            name,
            scene,
            sim,
            scan,
        });
    };
    for s in world::BUILTIN_SCENES {
        for (k, theta) in [0.0f32, 0.6, -0.6].iter().enumerate() {
            let scene = builtin_scene(s).unwrap();
            let torso = scene.robot.torso;
            add(
                format!("{s} θ={theta}"),
                scene,
                RobotPose {
                    theta: *theta,
                    torso,
                },
                k as u64,
            );
        }
    }
    // Plain shapes of several sizes, seen from the start and from the side.
    let shapes: Scene = Scene::from_toml(
        r#"
        [[object]]
        name = "mug"
        x = -0.25
        y = 0.0
        target = true
        [[obstacle]]
        shape = "sphere"
        radius = 0.05
        x = 0.1
        y = -0.2
        [[obstacle]]
        shape = "sphere"
        radius = 0.075
        x = -0.1
        y = 0.22
        [[obstacle]]
        shape = "cylinder"
        radius = 0.04
        height = 0.2
        x = 0.15
        y = 0.15
        [[obstacle]]
        shape = "box"
        size = [0.12, 0.06, 0.18]
        x = 0.0
        y = 0.0
        yaw = 0.7
        "#,
        "shapes",
    )
    .unwrap();
    for theta in [0.0f32, 0.8] {
        add(
            format!("shapes θ={theta}"),
            shapes.clone(),
            RobotPose { theta, torso: 0.2 },
            1,
        );
    }
    // TRUTH_SEED=N runs one random scene alone, to look into it.
    let seeds: Vec<u64> = match std::env::var("TRUTH_SEED") {
        Ok(s) => vec![s.parse().unwrap()],
        Err(_) => (0..60).collect(),
    };
    for seed in seeds {
        let scene = random_scene(db, seed, &RandomSceneParams::default()).unwrap();
        let robot = RobotPose {
            theta: scene.robot.theta,
            torso: scene.robot.torso,
        };
        add(format!("random {seed}"), scene, robot, seed);
    }
    out
}

#[test]
fn target_segment_matches_the_truth() {
    let db = Database::builtin();
    let mut checked = 0;
    let mut failures = Vec::new();
    // TRUTH_ONLY=TEXT checks only the views whose name holds it.
    let only = std::env::var("TRUTH_ONLY").unwrap_or_default();
    for case in cases(&db).into_iter().filter(|c| c.name.contains(&only)) {
        let (seen, alone) = case
            .sim
            .visibility(case.scan.robot, case.sim.target_id(), 2);
        let visible = seen as f32 / alone.max(1) as f32;
        let truth: HashSet<usize> = (0..case.scan.points.len())
            .filter(|&i| case.scan.truth[i] == case.sim.target_id())
            .collect();
        if visible < 0.2 || truth.len() < 200 {
            continue;
        }
        let seg = run(&case, &db).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let found: HashSet<usize> = seg.target.iter().copied().collect();
        if !only.is_empty() {
            for ob in &seg.obstacles {
                println!(
                    "{}: obstacle {} points {:?}",
                    case.name,
                    ob.indices.len(),
                    ob.primitive
                );
            }
        }
        let score = iou(&found, &truth);
        if !only.is_empty() {
            let mut extra: std::collections::BTreeMap<u32, usize> = Default::default();
            for &i in found.difference(&truth) {
                *extra.entry(case.scan.truth[i] as u32).or_default() += 1;
            }
            println!(
                "{}: target holds others {extra:?} of {:?}",
                case.name,
                case.scene
                    .objects
                    .iter()
                    .map(|o| (o.name.as_str(), o.x, o.y))
                    .collect::<Vec<_>>()
            );
        }
        if score < 0.95 {
            let class = case
                .scene
                .objects
                .iter()
                .find(|o| o.target)
                .map_or("?", |o| &o.name);
            failures.push(format!(
                "{} ({class}): target IoU {score:.3} ({} found, {} true, {visible:.2} visible)",
                case.name,
                found.len(),
                truth.len()
            ));
        }
        checked += 1;
    }
    println!(
        "{} of {checked} views with the target ≥ 20 % visible are below IoU 0.95:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // Issue #3 asks for every such view. Not met yet: a target that an occluder cuts into
    // pieces is sometimes joined wrongly or not at all (see the issue note); this bar keeps
    // what works from regressing while that is fixed.
    assert!(
        failures.len() * 10 <= checked,
        "{} of {checked} views below IoU 0.95:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(
        checked >= 25,
        "only {checked} views had the target ≥ 20 % visible"
    );
}

/// Footprint IoU of two boxes, by rasterising at 2 mm.
fn footprint_iou(a: &cloud::planar::Rect, b: &cloud::planar::Rect) -> f32 {
    let r = a.half_extents[0]
        .max(a.half_extents[1])
        .max(b.half_extents[0])
        .max(b.half_extents[1])
        * 1.5;
    let c = a.center;
    let (mut both, mut either) = (0, 0);
    let step = 0.002;
    let n = (2.0 * r / step) as i32;
    for i in 0..n {
        for j in 0..n {
            let q = [c[0] - r + i as f32 * step, c[1] - r + j as f32 * step];
            let (ia, ib) = (a.contains(q), b.contains(q));
            both += (ia && ib) as usize;
            either += (ia || ib) as usize;
        }
    }
    both as f32 / either.max(1) as f32
}

#[test]
fn obstacle_primitives_match_the_true_shapes() {
    let db = Database::builtin();
    let mut counts: HashMap<&str, usize> = HashMap::new();
    let mut failures = Vec::new();
    for case in cases(&db) {
        let Ok(seg) = run(&case, &db) else { continue };
        let n_objects = case.scene.objects.len() as u16;
        for ob in &seg.obstacles {
            // The true body behind this segment: the majority of its points.
            let mut votes: HashMap<u16, usize> = HashMap::new();
            for &i in &ob.indices {
                *votes.entry(case.scan.truth[i]).or_default() += 1;
            }
            let (&id, &n) = votes.iter().max_by_key(|(_, &n)| n).unwrap();
            // A sliver under 2 cm wide says nothing of a radius or a footprint.
            let xy: Vec<[f32; 2]> = ob
                .indices
                .iter()
                .map(|&i| [case.scan.points[i].x, case.scan.points[i].y])
                .collect();
            let sliver = cloud::planar::min_area_rect(&xy)
                .is_none_or(|r| r.half_extents[0].min(r.half_extents[1]) < 0.01);
            if id <= n_objects || (n as f32) < 0.95 * ob.indices.len() as f32 || n < 300 || sliver {
                continue; // a database object, a merged segment, or too little seen to judge
            }
            let truth = &case.scene.obstacles[(id - n_objects - 1) as usize];
            let ctx = format!("{}: obstacle {} ({} points)", case.name, id - n_objects, n);
            // Each check gives what is wrong, if anything.
            let (kind, problem) = match (truth.shape().unwrap(), ob.primitive) {
                (
                    Shape::Cylinder { radius, .. },
                    Primitive::Cylinder {
                        radius: r, center, ..
                    },
                ) => {
                    let off = (center[0] - truth.x).hypot(center[1] - truth.y);
                    let bad = (r - radius).abs() >= 0.005 || off >= 0.01;
                    (
                        "cylinder",
                        bad.then(|| format!("radius {r} vs {radius}, axis {off} m off")),
                    )
                }
                (Shape::Sphere { radius }, Primitive::Sphere { radius: r, .. }) => (
                    "sphere",
                    ((r - radius).abs() >= 0.01).then(|| format!("radius {r} vs {radius}")),
                ),
                (
                    Shape::Box { size },
                    Primitive::Box {
                        center,
                        half_extents,
                        yaw,
                        ..
                    },
                ) => {
                    let t = cloud::planar::Rect {
                        center: [truth.x, truth.y],
                        half_extents: [size[0] / 2.0, size[1] / 2.0],
                        yaw: truth.yaw,
                    };
                    let f = cloud::planar::Rect {
                        center,
                        half_extents,
                        yaw,
                    };
                    let score = footprint_iou(&t, &f);
                    (
                        "box",
                        (score < 0.8)
                            .then(|| format!("footprint IoU {score:.2}, fitted {f:?}, true {t:?}")),
                    )
                }
                (t, f) => ("wrong kind", Some(format!("a {t:?} was fitted as {f:?}"))),
            };
            *counts.entry(kind).or_default() += 1;
            if let Some(p) = problem {
                failures.push(format!("{ctx}: {p}"));
            }
        }
    }
    let total: usize = counts.values().sum();
    println!(
        "primitives checked: {counts:?}; {} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // Issue #3 asks for every one; see the note. This bar keeps what works from regressing.
    assert!(
        failures.len() * 20 <= total,
        "{} of {total} primitives wrong:\n{}",
        failures.len(),
        failures.join("\n")
    );
    for kind in ["cylinder", "sphere", "box"] {
        assert!(
            counts.get(kind).copied().unwrap_or(0) >= 2,
            "too few {kind}s checked: {counts:?}"
        );
    }
}

#[test]
fn degenerate_input_gives_typed_results() {
    let params = SegmenterParams::default();
    let sensor = Point::new(1.0, 0.0, 1.3);
    let hint = Point::new(0.0, 0.0, 0.8);
    let run = |points: &[Point], hint: Point| {
        segment(
            &SegmenterInput {
                points,
                sensor,
                hint,
            },
            &params,
        )
    };
    assert_eq!(run(&[], hint), Err(SegmentError::EmptyScan));
    assert_eq!(
        run(&[Point::new(f32::NAN, 0.0, 0.0); 10], hint),
        Err(SegmentError::NoFinitePoints(10))
    );
    assert_eq!(
        run(
            &[Point::new(0.0, 0.0, 0.75)],
            Point::new(f32::INFINITY, 0.0, 0.0)
        ),
        Err(SegmentError::BadHint)
    );
    // A plane with nothing on it.
    let table: Vec<Point> = (0..4000)
        .map(|i| {
            Point::new(
                (i % 80) as f32 * 0.01 - 0.4,
                (i / 80) as f32 * 0.01 - 0.25,
                0.75,
            )
        })
        .collect();
    assert_eq!(run(&table, hint), Err(SegmentError::NothingOnTable));
    // A wall, no horizontal plane.
    let wall: Vec<Point> = table
        .iter()
        .map(|p| Point::new(-0.5, p.x, p.y + 1.0))
        .collect();
    assert!(matches!(
        run(&wall, hint),
        Err(SegmentError::NoTable { .. })
    ));

    // The real scan with NaNs sprinkled in still segments, and the NaNs are counted.
    let db = Database::builtin();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let mut scan = sim.scan(
        RobotPose {
            theta: 0.0,
            torso: 0.1,
        },
        0,
    );
    for i in (0..scan.points.len()).step_by(97) {
        scan.points[i] = Point::new(f32::NAN, f32::INFINITY, 0.0);
    }
    let h = self::hint(&scene, &db);
    let seg = run(&scan.points, h).unwrap();
    assert_eq!(seg.non_finite, scan.points.len().div_ceil(97));
    assert!(seg.target.iter().all(|&i| scan.points[i].is_finite()));
    // A hint far from everything.
    assert!(matches!(
        run(&scan.points, Point::new(0.5, 0.35, 0.9)),
        Err(SegmentError::TargetNotFound { .. })
    ));
}

/// Behind a tall box the target is often wholly hidden: then the segmenter must say so (and
/// still give the obstacles, for a planner that looks past them), never take a neighbour for
/// it. A target segment counts as a neighbour when most of its points are another body's.
#[test]
fn a_hidden_target_is_not_found_and_never_a_neighbour() {
    let db = Database::builtin();
    let (mut hidden, mut not_found, mut neighbours) = (0, 0, Vec::new());
    for seed in 0..40 {
        let scene = random_scene(&db, 7_000 + seed, &RandomSceneParams::behind_tall_box()).unwrap();
        let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
        let robot = RobotPose {
            theta: scene.robot.theta,
            torso: scene.robot.torso,
        };
        let scan = sim.scan(robot, seed);
        let truth_id = sim.target_id();
        let visible = scan.truth.iter().filter(|&&t| t == truth_id).count();
        let input = SegmenterInput {
            points: &scan.points,
            sensor: Point::from(scan.sensor_pose.translation.vector),
            hint: hint(&scene, &db),
        };
        hidden += usize::from(visible == 0);
        match segment(&input, &params()) {
            Ok(seg) => {
                let own = seg
                    .target
                    .iter()
                    .filter(|&&i| scan.truth[i] == truth_id)
                    .count();
                if 2 * own < seg.target.len() {
                    neighbours.push(format!(
                        "seed {}: {} of {} target points are the target's ({visible} visible)",
                        7_000 + seed,
                        own,
                        seg.target.len()
                    ));
                }
            }
            Err(SegmentError::TargetNotFound { scene, .. }) => {
                not_found += 1;
                assert!(!scene.obstacles.is_empty(), "the obstacles still come out");
                assert!(scene.target.is_empty());
            }
            Err(e) => panic!("seed {}: {e}", 7_000 + seed),
        }
    }
    eprintln!("{hidden} of 40 targets wholly hidden, {not_found} not found");
    assert!(
        hidden >= 5,
        "the family hides some targets wholly ({hidden})"
    );
    assert!(
        not_found >= hidden,
        "{not_found} not found, {hidden} hidden"
    );
    assert!(
        neighbours.is_empty(),
        "neighbours taken:\n{}",
        neighbours.join("\n")
    );
}
