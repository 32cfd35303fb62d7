//! Shared by the pipeline tests: one simulated view through the segmenter, as the belief sees it.

#![allow(dead_code)]

use belief::{class_models, Belief, BeliefParams, Camera, Candidate, Observation};
use cloud::{Point, Primitive};
use planner::{Planner, PlannerParams, Situation};
use registrar::{Registrar, Target};
use segmenter::{segment, SegmenterInput, SegmenterParams, Segments};
use world::{builtin_scene, Database, Pr2Params, Rig, RobotPose, Scan, Scene, SimWorld};

/// A view's segments, owned, so that an `Observation` can borrow them.
pub struct View {
    pub scan: Scan,
    pub segments: Segments,
    pub target: Vec<Point>,
    pub obstacle_points: Vec<Point>,
    pub primitives: Vec<Primitive>,
    pub table_z: f32,
}

impl View {
    pub fn observation(&self) -> Observation<'_> {
        let cam = Pr2Params::default().camera;
        Observation {
            target: &self.target,
            obstacle_points: &self.obstacle_points,
            primitives: &self.primitives,
            table_points: &self.segments.table_points,
            table_z: self.table_z,
            camera: Camera::new(self.scan.sensor_pose, &cam),
        }
    }
}

pub fn view(
    sim: &SimWorld,
    scene: &Scene,
    db: &Database,
    robot: RobotPose,
    seed: u64,
) -> Option<View> {
    let scan = sim.scan(robot, seed);
    let input = SegmenterInput {
        points: &scan.points,
        sensor: Point::from(scan.sensor_pose.translation.vector),
        hint: scene.target_hint(db),
    };
    let segments = segment(&input, &SegmenterParams::default()).ok()?;
    let target = segments.target.iter().map(|&i| scan.points[i]).collect();
    let obstacle_points = segments
        .obstacles
        .iter()
        .flat_map(|o| o.indices.iter().map(|&i| scan.points[i]))
        .collect();
    let primitives = segments.obstacles.iter().map(|o| o.primitive).collect();
    let c = scene.target_hint(db);
    let table_z = segments.table.z_at(c.x, c.y);
    Some(View {
        scan,
        segments,
        target,
        obstacle_points,
        primitives,
        table_z,
    })
}

/// The registrar's fits of a view's target, as the belief takes them.
pub fn candidates(reg: &Registrar, v: &View) -> Vec<Candidate> {
    let sensor = Point::from(v.scan.sensor_pose.translation.vector);
    let fits = reg.register(&Target {
        points: &v.target,
        sensor,
        table_z: v.table_z,
    });
    pipeline::stages::candidates(&fits, usize::MAX)
}

/// A binary of the workspace, beside this test's own (target/<profile>/), where
/// `cargo test --workspace` builds them.
pub fn binary(name: &str) -> std::path::PathBuf {
    let dir = std::env::current_exe()
        .unwrap()
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .to_path_buf();
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo test --workspace` (or `cargo build --workspace`)",
        path.display()
    );
    path
}

/// Decodes a PNG whole and checks it is `size` and not blank (a chart has more than a
/// background and a frame).
pub fn check_png(path: &std::path::Path, size: (u32, u32)) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{} is not a PNG: {e}", path.display()));
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut pixels)
        .unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
    assert_eq!((info.width, info.height), size, "{}", path.display());
    let channels = info.line_size / info.width as usize;
    let colours: std::collections::BTreeSet<&[u8]> =
        pixels[..info.buffer_size()].chunks(channels).collect();
    assert!(
        colours.len() > 16,
        "{} has only {} colours: blank?",
        path.display(),
        colours.len()
    );
}

/// `vantage ARGS` (the binary beside this test), its output shown on stderr for a failing test.
pub fn vantage<S: AsRef<str>>(args: &[S]) -> std::process::Output {
    vantage_with(args, &[])
}

/// [`vantage`] with environment variables set for it (`ROS_DOMAIN_ID`, …).
pub fn vantage_with<S: AsRef<str>>(args: &[S], env: &[(&str, &str)]) -> std::process::Output {
    let args: Vec<&str> = args.iter().map(AsRef::as_ref).collect();
    let out = std::process::Command::new(binary("vantage"))
        .args(&args)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    eprintln!(
        "vantage {}:\n{}{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A built-in scene, the robot at its start, and the view it has from there.
pub struct FirstView {
    pub db: Database,
    pub models: Vec<belief::ClassModel>,
    pub scene: world::Scene,
    pub pr2: Pr2Params,
    pub sim: SimWorld,
    pub start: RobotPose,
    pub view: View,
}

pub fn first_view(scene: &str) -> FirstView {
    let db = Database::builtin();
    let models = class_models(&db);
    let scene = builtin_scene(scene).unwrap();
    let pr2 = Pr2Params::default();
    let sim = SimWorld::new(&scene, &db, pr2.clone()).unwrap();
    let start = RobotPose {
        theta: scene.robot.theta,
        torso: scene.robot.torso,
    };
    let view = view(&sim, &scene, &db, start, 0).unwrap();
    FirstView {
        db,
        models,
        scene,
        pr2,
        sim,
        start,
        view,
    }
}

impl FirstView {
    pub fn planner(&self) -> Planner<'_> {
        Planner::new(
            &self.models,
            self.pr2.camera.clone(),
            PlannerParams::default(),
            BeliefParams::default(),
        )
    }

    pub fn rig(&self) -> Rig {
        Rig::of(&self.scene, &self.pr2)
    }

    /// The planner's situation after this view, observed from `history`.
    pub fn after<'a>(
        &'a self,
        belief: &'a Belief,
        rig: &'a Rig,
        history: &'a [RobotPose],
    ) -> Situation<'a> {
        situation(
            belief,
            rig,
            history,
            &self.view.primitives,
            self.view.table_z,
        )
    }
}

/// The planner's situation with `belief`, observed from `history` (every view showed the
/// target), among `primitives` on a table top at `table_z`.
pub fn situation<'a>(
    belief: &'a Belief,
    rig: &'a Rig,
    history: &'a [RobotPose],
    primitives: &'a [Primitive],
    table_z: f32,
) -> Situation<'a> {
    Situation {
        belief,
        primitives,
        table_z,
        history,
        rig,
        target_size: None,
        target_views: history.len(),
    }
}
