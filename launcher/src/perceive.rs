//! `vantage perceive CLOUD --hint X,Y,Z --out DIR`: one real view through the stages — the
//! frame, the segments, and unless `--only segment` the registrations, the hypotheses and the
//! view the planner would take next — written as `segments.pcd`, `perception.json` and
//! `overlay.png` (DESIGN §4).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use std::borrow::Cow;

use cloud::io::{PcdEncoding, PcdFields};
use cloud::{Point, Primitive};
use pipeline::{BeliefStage, PlanStage, RegisterStage, Scan, Stage};
use planner::Command;
use serde::Serialize;
use world::{Rig, RobotPose};

use crate::episode::StageParams;
use crate::pinhole::Pinhole;
use crate::real_view::{
    frame_view, nearest_to, point_labels, segment_view, FrameSource, FramedView, HINT_REACH,
};

#[derive(clap::Args, Debug)]
pub struct PerceiveArgs {
    /// A cloud: PCD (ascii, binary, binary_compressed) or PLY.
    pub cloud: PathBuf,
    /// A point on or near the target, in the cloud's own frame (m).
    #[arg(long, allow_negative_numbers = true)]
    pub hint: String,
    /// The camera's pose in a world frame with z up (sensor → world): x,y,z,qx,qy,qz,qw.
    /// Without it the dominant plane defines the table frame.
    #[arg(long, allow_negative_numbers = true)]
    pub camera_pose: Option<String>,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    pub db: String,
    /// `segment`: stop after the segmenter (no templates are built).
    #[arg(long)]
    pub only: Option<String>,
    /// Stage parameters (as `vantage run --params`).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Folder for segments.pcd, perception.json and overlay.png (made if missing).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Serialize)]
struct Report {
    input: InputReport,
    frame: FrameReport,
    table: TableReport,
    target: TargetReport,
    obstacles: Vec<ObstacleReport>,
    /// Absent with `--only segment`.
    #[serde(skip_serializing_if = "Option::is_none")]
    registrations: Option<Vec<RegistrationReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    hypotheses: Option<Vec<HypothesisReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    next: Option<NextReport>,
    timings_ms: Timings,
}

#[derive(Serialize)]
struct InputReport {
    file: String,
    points: usize,
    finite: usize,
    width: usize,
    height: usize,
    organised: bool,
    has_colour: bool,
}

#[derive(Serialize)]
struct FrameReport {
    /// `camera_pose` (the world frame of --camera-pose) or `table_plane`.
    source: FrameSource,
    /// Input frame → the frame every pose below is in (4 × 4, row-major).
    input_to_frame: [[f32; 4]; 4],
    /// The sensor's position in that frame.
    sensor: [f32; 3],
    hint_input: [f32; 3],
    hint: [f32; 3],
    /// Distance from the hint to the nearest point of the cloud (m).
    hint_to_cloud: f32,
}

#[derive(Serialize)]
struct TableReport {
    /// n·p + d = 0, n up.
    normal: [f32; 3],
    d: f32,
    points: usize,
}

#[derive(Serialize)]
struct TargetReport {
    points: usize,
    centroid: [f32; 3],
    /// Axis-aligned extent in the frame (m).
    size: [f32; 3],
    height_above_table: f32,
}

#[derive(Serialize)]
struct ObstacleReport {
    label: u32,
    points: usize,
    primitive: Primitive,
    fit_share: f32,
}

#[derive(Serialize)]
struct RegistrationReport {
    class: String,
    x: f32,
    y: f32,
    yaw: f32,
    /// The paper's e: mean distance of the matched points (m).
    error: f32,
    correspondences: usize,
}

#[derive(Serialize)]
struct HypothesisReport {
    class: String,
    x: f32,
    y: f32,
    yaw: f32,
    /// p(φ) after this view (never renormalised), and normalised.
    p: f64,
    p_normalised: f64,
    last_weight: f32,
}

#[derive(Serialize)]
#[serde(tag = "action", rename_all = "snake_case")]
enum NextReport {
    /// A base angle and torso height on the circle around the table (the frame's origin).
    Move {
        theta: f32,
        torso: f32,
        expected_gain: f64,
        cost: f32,
    },
    Grasp {
        class: String,
        x: f32,
        y: f32,
        yaw: f32,
        confidence: f64,
    },
    GiveUp {
        why: String,
    },
}

#[derive(Default, Serialize)]
struct Timings {
    read: f64,
    frame: f64,
    segment: f64,
    /// Reading (or building) the derived data: templates, class models, planner views.
    #[serde(skip_serializing_if = "Option::is_none")]
    derived: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    register: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    belief: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    plan: Option<f64>,
    write: f64,
    total: f64,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

pub fn perceive(args: &PerceiveArgs) -> Result<()> {
    let start = Instant::now();
    let only_segment = match args.only.as_deref() {
        None => false,
        Some("segment") => true,
        Some(other) => bail!("--only {other}: expected segment"),
    };
    let hint_input = node::flags::point(&args.hint, "--hint")?;
    let camera_pose = (args.camera_pose.as_deref())
        .map(|t| node::flags::pose(t, "--camera-pose"))
        .transpose()?;
    let params: StageParams = crate::episode::load_stage_params(args.params.as_deref())?;
    let mut timings = Timings::default();

    let t = Instant::now();
    let data = cloud::io::read_cloud(&args.cloud)?;
    timings.read = ms(t);
    let finite = data.points.iter().filter(|p| p.is_finite()).count();
    let file = args.cloud.display().to_string();
    if data.points.is_empty() {
        bail!("{file}: the cloud has no points");
    }
    if finite == 0 {
        bail!(
            "{file}: none of its {} points is finite (all NaN)",
            data.points.len()
        );
    }
    let (_, hint_gap) = nearest_to(&data.points, &hint_input).expect("a finite point exists");
    if hint_gap > HINT_REACH {
        bail!(
            "--hint {:.3},{:.3},{:.3} is {hint_gap:.2} m from the nearest point of {file} (at most \
             {HINT_REACH} m): is it in the cloud's own frame and in metres?",
            hint_input.x,
            hint_input.y,
            hint_input.z
        );
    }
    let view = frame_view(&data.points, hint_input, camera_pose, &params.frame)
        .with_context(|| file.clone())?;
    // A cloud whose floats are too coarse may still give a plane (a level table far out in a
    // map frame): its objects then smear, which the user is told before anything else.
    if let Some(note) = &view.coarse {
        eprintln!("warning: {file}: {note}");
    }
    timings.frame = view.frame_ms;
    let (segments, seg_ms) = segment_view(&view, &params.segmenter).with_context(|| {
        format!(
            "{file}: segmenting with the hint at {:?} in the frame",
            view.hint
        )
    })?;
    timings.segment = seg_ms;
    let labels = point_labels(data.points.len(), &view, &segments, &params.segmenter);
    let target_pts: Vec<Point> = segments.target.iter().map(|&i| view.points[i]).collect();
    let centroid = cloud::centroid(&target_pts).unwrap_or(view.hint);
    let (lo, hi) = cloud::bounds(&target_pts).unwrap_or((centroid, centroid));
    let table_z = segments.table.z_at(centroid.x, centroid.y);

    let mut report = Report {
        input: InputReport {
            file: file.clone(),
            points: data.points.len(),
            finite,
            width: data.width,
            height: data.height,
            organised: data.is_organised(),
            has_colour: data.colors.is_some(),
        },
        frame: FrameReport {
            source: view.source,
            input_to_frame: {
                let m = view.to_frame.to_homogeneous();
                std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
            },
            sensor: [view.sensor.x, view.sensor.y, view.sensor.z],
            hint_input: [hint_input.x, hint_input.y, hint_input.z],
            hint: [view.hint.x, view.hint.y, view.hint.z],
            hint_to_cloud: hint_gap,
        },
        table: TableReport {
            normal: segments.table.normal.into(),
            d: segments.table.d,
            points: labels.iter().filter(|&&l| l == 1).count(),
        },
        target: TargetReport {
            points: segments.target.len(),
            centroid: [centroid.x, centroid.y, centroid.z],
            size: [hi.x - lo.x, hi.y - lo.y, hi.z - lo.z],
            height_above_table: hi.z - table_z,
        },
        obstacles: segments
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| ObstacleReport {
                label: 3 + k as u32,
                points: o.indices.len(),
                primitive: o.primitive,
                fit_share: o.fit_share,
            })
            .collect(),
        registrations: None,
        hypotheses: None,
        next: None,
        timings_ms: Timings::default(),
    };
    if !only_segment {
        decide(
            &args.db,
            &params,
            &view,
            &segments,
            &mut report,
            &mut timings,
        )?;
    }

    let t = Instant::now();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let pcd = args.out.join("segments.pcd");
    cloud::io::write_pcd_fields(
        &pcd,
        &PcdFields {
            points: &data.points,
            width: data.width,
            height: data.height,
            colors: data.colors.as_deref(),
            u32_fields: &[("label", &labels)],
        },
        PcdEncoding::BinaryCompressed,
    )?;
    overlay(
        &args.out.join("overlay.png"),
        &data,
        &view,
        &labels,
        &segments,
    )?;
    timings.write = ms(t);
    timings.total = ms(start);
    report.timings_ms = timings;
    let json = args.out.join("perception.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!(
        "{file}: table plane found ({:?} frame), target {} points ({:.0} × {:.0} × {:.0} mm), {} obstacles; {:.0} ms",
        view.source,
        report.target.points,
        report.target.size[0] * 1e3,
        report.target.size[1] * 1e3,
        report.target.size[2] * 1e3,
        report.obstacles.len(),
        report.timings_ms.total
    );
    if let Some(h) = report.hypotheses.as_ref() {
        println!(
            "{} hypotheses; next: {}",
            h.len(),
            serde_json::to_string(&report.next)?
        );
        if let (true, Some(closest)) = (h.is_empty(), closest_fit(&report.registrations)) {
            println!(
                "no class of the database fits the target: the closest, {}, at {:.1} mm \
                 (a hypothesis needs under e_T = {:.1} mm) — an object the database does not \
                 hold, or a segment that is not one object",
                closest.class,
                closest.error * 1e3,
                params.belief.e_t * 1e3
            );
        }
    }
    println!(
        "wrote segments.pcd, perception.json and overlay.png in {}",
        args.out.display()
    );
    Ok(())
}

/// The registration that fits the target best, if any fits at all.
fn closest_fit(fits: &Option<Vec<RegistrationReport>>) -> Option<&RegistrationReport> {
    fits.iter()
        .flatten()
        .filter(|f| f.error.is_finite())
        .min_by(|a, b| a.error.total_cmp(&b.error))
}

/// Registration, hypotheses and the next view for the segmented target: the stages' own
/// steps (as `vantage run` calls them), with the sensor as a Kinect-like camera at its real
/// pose and the robot's base circle through it.
fn decide(
    db_name: &str,
    params: &StageParams,
    view: &FramedView,
    segments: &segmenter::Segments,
    report: &mut Report,
    timings: &mut Timings,
) -> Result<()> {
    let t = Instant::now();
    let (db, mut derived) = crate::open::derived(db_name, params, pipeline::Parts::ALL)?;
    let register = RegisterStage::new(std::mem::take(&mut derived.templates), params);
    let models = &derived.models;
    timings.derived = Some(ms(t));
    // The robot's circle: centred on the frame's origin, through the sensor.
    let robot = RobotPose {
        theta: view.sensor.y.atan2(view.sensor.x),
        torso: 0.0,
    };
    let scan = Scan {
        points: Cow::Borrowed(&view.points),
        sensor_pose: view.to_frame,
        robot,
        hint: view.hint,
    };
    let seg = pipeline::stages::segmented(&scan, segments).segments;
    let t = Instant::now();
    let (fits, _) = register.step(1, &seg, None);
    timings.register = Some(ms(t));
    report.registrations = Some(
        fits.iter()
            .map(|f| RegistrationReport {
                class: db.objects[f.class_index].name.clone(),
                x: f.pose.x,
                y: f.pose.y,
                yaw: f.pose.yaw,
                error: f.fitness.error,
                correspondences: f.fitness.correspondences,
            })
            .collect(),
    );
    let t = Instant::now();
    let (believed, _) = BeliefStage::new(models, params).step(1, (&fits, &seg), None);
    timings.belief = Some(ms(t));
    let belief = &believed.belief;
    let mass = belief.mass().max(f64::MIN_POSITIVE);
    report.hypotheses = Some(
        belief
            .hypotheses
            .iter()
            .map(|h| HypothesisReport {
                class: models[h.class_index].name.clone(),
                x: h.pose.x,
                y: h.pose.y,
                yaw: h.pose.yaw,
                p: h.p,
                p_normalised: h.p / mass,
                last_weight: h.last_weight,
            })
            .collect(),
    );
    let t = Instant::now();
    let planner = pipeline::planner(&derived, params, None);
    let plan = PlanStage {
        rig: Some(Rig {
            radius: (view.sensor.x.powi(2) + view.sensor.y.powi(2)).sqrt(),
            head_height: view.sensor.z,
            table_height: seg.info.table_z_at(0.0, 0.0).unwrap_or_default(),
        }),
        ..PlanStage::new(&planner, params)
    };
    let (decision, _) = plan.step(1, (belief, &seg), None);
    let command = decision.command;
    timings.plan = Some(ms(t));
    report.next = Some(match command {
        Command::Move {
            to,
            expected_gain,
            cost,
        } => NextReport::Move {
            theta: to.theta,
            torso: to.torso,
            expected_gain,
            cost,
        },
        Command::Grasp {
            class_index,
            pose,
            confidence,
            ..
        } => NextReport::Grasp {
            class: models[class_index].name.clone(),
            x: pose.x,
            y: pose.y,
            yaw: pose.yaw,
            confidence,
        },
        Command::GiveUp { why } => NextReport::GiveUp { why },
    });
    Ok(())
}

/// The label colours of the overlay: nothing grey-black, table grey, target red, obstacles from
/// the palette.
fn label_colour(label: u32, base: Option<u32>) -> plots::RGBColor {
    let dim = |c: u32| {
        plots::RGBColor(
            ((c >> 16) & 0xff) as u8 / 3,
            ((c >> 8) & 0xff) as u8 / 3,
            (c & 0xff) as u8 / 3,
        )
    };
    match label {
        0 => base.map_or(plots::RGBColor(20, 20, 20), dim),
        1 => plots::RGBColor(150, 150, 150),
        2 => plots::RGBColor(230, 30, 30),
        k => {
            let c = plots::PALETTE[(k as usize - 3) % plots::PALETTE.len()];
            if c == plots::PALETTE[3] {
                plots::PALETTE[9]
            } else {
                c
            }
        }
    }
}

/// An organised cloud as its image, labels coloured and each obstacle's primitive outlined
/// (projected with a pinhole fitted to the organised points); otherwise a top view of the frame.
fn overlay(
    path: &Path,
    data: &cloud::io::PcdData,
    view: &FramedView,
    labels: &[u32],
    segments: &segmenter::Segments,
) -> Result<()> {
    let colours = data.colors.as_deref();
    if data.is_organised() {
        let pixels: Vec<plots::RGBColor> = labels
            .iter()
            .enumerate()
            .map(|(i, &l)| label_colour(l, colours.map(|c| c[i])))
            .collect();
        let mut lines = Vec::new();
        if let Some(project) = Pinhole::fit(&data.points, data.width, 7) {
            let to_input = view.to_frame.inverse();
            for (k, o) in segments.obstacles.iter().enumerate() {
                let outline: Vec<(i32, i32)> = primitive_outline(&o.primitive)
                    .into_iter()
                    .filter_map(|p| project.pixel(&to_input.transform_point(&p)))
                    .collect();
                if outline.len() > 1 {
                    lines.push((outline, label_colour(3 + k as u32, None)));
                }
            }
        }
        plots::raster(path, data.width as u32, data.height as u32, &pixels, &lines)?;
    } else {
        // Top view: 2 mm a pixel over the points' extent, at most 1000 × 1000.
        let finite: Vec<(usize, &Point)> = view
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.is_finite())
            .collect();
        let (lo, hi) = cloud::bounds(&finite.iter().map(|(_, p)| **p).collect::<Vec<_>>())
            .context("no finite point to draw")?;
        let span = (hi.x - lo.x).max(hi.y - lo.y).max(1e-3);
        let scale = (1000.0 / span).min(500.0);
        let (w, h) = (
            ((hi.x - lo.x) * scale).ceil() as u32 + 1,
            ((hi.y - lo.y) * scale).ceil() as u32 + 1,
        );
        let mut pixels = vec![plots::RGBColor(255, 255, 255); (w * h) as usize];
        let mut top = vec![f32::NEG_INFINITY; (w * h) as usize];
        for (i, p) in finite {
            let (u, v) = (((p.x - lo.x) * scale) as u32, ((hi.y - p.y) * scale) as u32);
            let at = (v.min(h - 1) * w + u.min(w - 1)) as usize;
            if p.z > top[at] {
                top[at] = p.z;
                pixels[at] = label_colour(labels[i], colours.map(|c| c[i]));
            }
        }
        let lines: Vec<_> = segments
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let pts = primitive_outline(&o.primitive)
                    .into_iter()
                    .map(|p| (((p.x - lo.x) * scale) as i32, ((hi.y - p.y) * scale) as i32))
                    .collect();
                (pts, label_colour(3 + k as u32, None))
            })
            .collect();
        plots::raster(path, w, h, &pixels, &lines)?;
    }
    Ok(())
}

/// The outline of a primitive: its footprint at the top and bottom of its slab, joined.
fn primitive_outline(p: &Primitive) -> Vec<nalgebra::Point3<f32>> {
    let ring: Vec<[f32; 2]> = match *p {
        Primitive::Sphere { center, radius, .. } => circle([center[0], center[1]], radius),
        Primitive::Cylinder { center, radius, .. } => circle(center, radius),
        Primitive::Box {
            center,
            half_extents,
            yaw,
            ..
        } => {
            let corners = Primitive::box_corners(center, half_extents, yaw);
            corners.iter().chain(&corners[..1]).copied().collect()
        }
    };
    let (z_min, z_max) = match *p {
        Primitive::Sphere { z_min, z_max, .. }
        | Primitive::Cylinder { z_min, z_max, .. }
        | Primitive::Box { z_min, z_max, .. } => (z_min, z_max),
    };
    let at = |z: f32| {
        ring.iter()
            .map(move |q| nalgebra::Point3::new(q[0], q[1], z))
    };
    at(z_max).chain(at(z_min)).collect()
}

fn circle(c: [f32; 2], r: f32) -> Vec<[f32; 2]> {
    (0..=24)
        .map(|i| {
            let a = i as f32 / 24.0 * std::f32::consts::TAU;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect()
}
