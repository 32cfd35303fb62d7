//! `vantage run --source`: a run on recorded clouds set up before any process starts — the
//! source opened and its first view read, the hint checked against it, the frame the pipeline
//! runs in chosen, and the rig (the planner's base circle) placed through the first view's
//! sensor.
//!
//! The frame, in order: `--camera-pose` (sensor → a z-up world, the same for every view); else
//! the bag's /tf when it places the first cloud (each view then at its own pose, in the tf
//! tree's root); else the table frame of the first view's dominant plane, kept for every view
//! (a camera that stood still: a folder of frames from a tripod). The hint is in the first
//! view's own frame, as `vantage perceive` takes it.

use std::path::Path;

use anyhow::{bail, Context as _, Result};
use cloud::Point;
use nalgebra::{Isometry3, Point3, Vector3};
use node::recorded::Recorded;
use segmenter::FrameParams;
use world::Rig;

use crate::graph::SourceSettings;
use crate::real_view::{frame_view, nearest_to, FrameSource, HINT_REACH};

/// Where the pipeline's frame comes from in a run on recorded clouds.
#[derive(Clone, Debug, PartialEq)]
pub enum RunFrame {
    CameraPose,
    /// The bag's /tf, in this root frame.
    Tf(String),
    TablePlane,
}

/// A run on recorded clouds, ready to start.
pub struct RecordedRun {
    pub source: SourceSettings,
    pub rig: Rig,
    pub frame: RunFrame,
    pub views: usize,
    /// What was opened, for a person.
    pub describe: String,
    /// A warning for the user (a world frame whose z is not up, …).
    pub warnings: Vec<String>,
}

/// How far (°) the table's normal may lean from the world's z before the frame is suspect.
const MAX_TABLE_TILT_DEG: f32 = 20.0;

/// How far (m) the table's centre may be from the frame's origin, about the simulator's table
/// half-size, before the planner's base circle is said to be off.
const MAX_TABLE_OFFSET: f32 = 0.5;

/// `--source ros2:TOPIC`: the topic's name, when `source` names one.
pub fn ros2_topic(source: &Path) -> Option<&str> {
    source.to_str()?.strip_prefix("ros2:")
}

/// Takes the first usable cloud of the ROS 2 topic `topic` and the transforms heard with it
/// into the bag `out` (the bridge crate's `ros2source --probe`: the launcher itself speaks no
/// DDS), waiting at most `wait_s` for it; the run is then planned on that bag with [`plan`].
pub fn probe_ros2(topic: &str, out: &Path, world_frame: Option<&str>, wait_s: f64) -> Result<()> {
    let program = crate::graph::find_binary("ros2source");
    if !program.exists() {
        bail!(
            "{} is not built (cargo build --release --workspace builds every binary)",
            program.display()
        );
    }
    let mut cmd = std::process::Command::new(&program);
    cmd.args(["--topic", topic, "--wait", &wait_s.to_string(), "--probe"])
        .arg(out);
    if let Some(f) = world_frame {
        cmd.args(["--world-frame", f]);
    }
    let status = cmd
        .status()
        .with_context(|| format!("starting {}", program.display()))?;
    if !status.success() {
        bail!("no first cloud from ROS 2 topic {topic} (ros2source said why above)");
    }
    Ok(())
}

/// Opens `from`, reads its first view and settles the frame, the hint and the rig.
pub fn plan(
    from: &Path,
    topic: Option<&str>,
    world_frame: Option<&str>,
    hint_input: Point,
    camera_pose: Option<Isometry3<f32>>,
    frame_params: &FrameParams,
) -> Result<RecordedRun> {
    let from = std::path::absolute(from).with_context(|| from.display().to_string())?;
    let recorded = Recorded::open(&from, topic, world_frame)?;
    let first = recorded.view(0)?;
    let Some((_, gap)) = nearest_to(&first.points, &hint_input) else {
        bail!("{}: no finite point", first.name);
    };
    if gap > HINT_REACH {
        bail!(
            "--hint {:.3},{:.3},{:.3} is {gap:.2} m from the nearest point of {} (at most {HINT_REACH} m): \
             is it in that cloud's own frame and in metres?",
            hint_input.x,
            hint_input.y,
            hint_input.z,
            first.name
        );
    }
    let (pose, frame) = match (camera_pose, &first.pose) {
        (Some(p), _) => (Some(p), RunFrame::CameraPose),
        (None, Some((root, p))) => (Some(*p), RunFrame::Tf(root.clone())),
        (None, None) => {
            if let Some(why) = &first.no_pose {
                bail!("{}: its pose from /tf: {why}", first.name);
            }
            (None, RunFrame::TablePlane)
        }
    };
    let view = frame_view(&first.points, hint_input, pose, frame_params)
        .with_context(|| first.name.clone())?;
    let mut warnings: Vec<String> = view.coarse.iter().cloned().collect();
    // The table in the pipeline's frame: its height for the rig; its tilt, which says whether
    // the world frame has z up; and its centre's distance from the origin, about which the
    // planner's base circle is centred, as the simulator's is about the table's centre (a
    // /tf root such as `map` far from the table makes the proposed views meaningless; they are
    // only logged here).
    let table_height = match view.source {
        FrameSource::TablePlane => 0.0,
        FrameSource::CameraPose => {
            let (to_table, _) = segmenter::table_frame(&first.points, frame_params)
                .map_err(|e| anyhow::anyhow!("{}: finding the table plane: {e}", first.name))?;
            let table_to_frame = view.to_frame * to_table.inverse();
            let normal = table_to_frame * Vector3::z();
            let tilt = normal.z.clamp(-1.0, 1.0).acos().to_degrees();
            if tilt > MAX_TABLE_TILT_DEG {
                warnings.push(format!(
                    "the table's normal is {tilt:.0}° from the world frame's z: the stages want z up \
                     (a camera pose or /tf root whose z is not up gives wrong primitives and views)"
                ));
            }
            let centre = table_to_frame * Point3::origin();
            let off = centre.x.hypot(centre.y);
            if off > MAX_TABLE_OFFSET {
                warnings.push(format!(
                    "the table's centre is {off:.2} m from the world frame's origin: the planner's \
                     base circle is centred on the origin, so the views it proposes are off (they \
                     are logged, nothing moves); a frame with its origin under the table fixes it"
                ));
            }
            centre.z
        }
    };
    let sensor = view.sensor;
    let rig = Rig {
        radius: sensor.x.hypot(sensor.y),
        head_height: sensor.z,
        table_height,
    };
    // With /tf, the source looks every cloud up in the root found here: a tree that later grows
    // a frame above it (a `map` over `odom`) must not move the run into another frame.
    let (fixed, world_frame) = match &frame {
        RunFrame::Tf(root) => (None, Some(root.clone())),
        _ => (Some(view.to_frame), world_frame.map(str::to_string)),
    };
    Ok(RecordedRun {
        source: SourceSettings {
            from,
            topic: topic.map(str::to_string),
            world_frame,
            to_frame: fixed,
            hint: view.hint,
            ros2: None,
        },
        rig,
        frame,
        views: recorded.len(),
        describe: recorded.describe(),
        warnings,
    })
}
