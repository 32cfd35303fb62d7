//! `vantage bench segment --osd DIR`: the segmenter on labelled real Kinect frames (the Object
//! Segmentation Database), target IoU per object, beside Open3D's usual pipeline on the same
//! frames and hints (`bench/osd_open3d.py`).
//!
//! Per frame: the labels give the objects (label 10·k + j is part j of object k); every object
//! of at least `MIN_OBJECT_POINTS` finite points is a target once, its hint the object's point
//! nearest its centroid (in the camera frame, as a user would click it). The frame is found once
//! (no camera pose: the table plane's), then the segmenter runs once per hint.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use cloud::Point;
use segmenter::{FrameParams, SegmenterParams};
use serde::{Deserialize, Serialize};

use crate::real_view::{frame_view, segment_view};

/// Objects smaller than this (finite points) are not scored: slivers at the image border.
pub const MIN_OBJECT_POINTS: usize = 200;

/// One labelled object of one frame, and what a segmenter made of it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ObjectScore {
    pub frame: String,
    /// k of label 10·k + j.
    pub object: u32,
    pub points: usize,
    /// Camera frame, metres.
    pub hint: [f32; 3],
    pub iou: f64,
    /// Why no target segment came out, if none did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A labelled object of a frame: k, its finite points (sorted indices into the file's points)
/// and its hint (camera frame).
pub type LabelledObject = (u32, Vec<usize>, Point);

/// A frame's name and its labelled objects, as both methods are scored against them.
pub type FrameTruth = (String, Vec<LabelledObject>);

impl ObjectScore {
    fn of(frame: &str, (k, truth, hint): &LabelledObject, iou: f64, error: Option<String>) -> Self {
        Self {
            frame: frame.to_string(),
            object: *k,
            points: truth.len(),
            hint: [hint.x, hint.y, hint.z],
            iou,
            error,
        }
    }
}

/// A frame's name: its file's stem (`learn20`).
fn frame_name(path: &Path) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("?")
        .to_string()
}

/// A frame's time: finding the frame once, and segmenting (median over its hints).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FrameTime {
    pub frame: String,
    pub frame_ms: f64,
    pub segment_ms: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OsdRun {
    pub method: String,
    pub objects: Vec<ObjectScore>,
    pub frames: Vec<FrameTime>,
}

/// Mean IoU, share ≥ 0.8 and ≥ 0.5 over some objects.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct IouSummary {
    pub objects: usize,
    pub mean: f64,
    pub at_least_08: f64,
    pub at_least_05: f64,
}

pub fn summarise<'a>(scores: impl Iterator<Item = &'a ObjectScore>) -> IouSummary {
    let ious: Vec<f64> = scores.map(|s| s.iou).collect();
    let n = ious.len().max(1) as f64;
    IouSummary {
        objects: ious.len(),
        mean: ious.iter().sum::<f64>() / n,
        at_least_08: ious.iter().filter(|&&v| v >= 0.8).count() as f64 / n,
        at_least_05: ious.iter().filter(|&&v| v >= 0.5).count() as f64 / n,
    }
}

/// N of a frame named `{split}N` (`learn20` → 20); `None` for any other name.
pub fn frame_number(name: &str, split: &str) -> Option<u32> {
    name.strip_prefix(split)?.parse().ok()
}

/// The frames of a split: `DIR/SPLIT/SPLITn.pcd` (the mOSD layout) or `DIR/SPLITn.pcd`, in
/// numeric order.
pub fn split_frames(dir: &Path, split: &str) -> Result<Vec<PathBuf>> {
    if !["learn", "test", "composite"].contains(&split) {
        bail!("--split {split}: expected learn, test or composite (`vantage bench compose`)");
    }
    let folder = if dir.join(split).is_dir() {
        dir.join(split)
    } else {
        dir.to_path_buf()
    };
    let mut frames: Vec<(u32, PathBuf)> = std::fs::read_dir(&folder)
        .with_context(|| format!("reading {}", folder.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let n = frame_number(p.file_stem()?.to_str()?, split)?;
            (p.extension()? == "pcd").then_some((n, p))
        })
        .collect();
    frames.sort();
    if frames.is_empty() {
        bail!(
            "no {split}N.pcd frames in {} (expected the mOSD layout: DIR/learn, DIR/test)",
            folder.display()
        );
    }
    Ok(frames.into_iter().map(|(_, p)| p).collect())
}

/// OSD's learn categories, from the dataset's README: (last frame, name), in frame order.
pub const LEARN_CATEGORIES: &[(u32, &str)] = &[
    (16, "boxes"),
    (24, "stacked"),
    (32, "occluded"),
    (44, "cylindric"),
];

/// OSD's categories by frame number, from the dataset's README.
pub fn category(split: &str, n: u32) -> &'static str {
    let bounds: &[(u32, &str)] = if split == "learn" {
        LEARN_CATEGORIES
    } else if split == "test" {
        &[
            (15, "boxes"),
            (23, "stacked"),
            (30, "occluded"),
            (42, "cylindric"),
            (54, "mixed"),
            (u32::MAX, "complex"),
        ]
    } else {
        &[]
    };
    bounds
        .iter()
        .find(|(last, _)| n <= *last)
        .map_or("other", |(_, c)| c)
}

/// A label as OSD writes it, a whole number: 0 none, 1–9 table ([`is_table`]), 10·k + j part
/// j of object k. `None` for anything else (NaN, negative, a fraction, 10⁶ or more).
pub fn label_value(l: f64) -> Option<u32> {
    ((0.0..1e6).contains(&l) && l.fract() == 0.0).then_some(l as u32)
}

pub fn is_table(label: u32) -> bool {
    (1..10).contains(&label)
}

/// A frame's scorable objects: (k, finite point indices, hint).
pub fn labelled_objects(points: &[Point], labels: &[f64]) -> Vec<LabelledObject> {
    let mut by_object: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
    for (i, (p, &l)) in points.iter().zip(labels).enumerate() {
        if let Some(l) = label_value(l).filter(|&l| l >= 10 && p.is_finite()) {
            by_object.entry(l / 10).or_default().push(i);
        }
    }
    by_object
        .into_iter()
        .filter(|(_, idx)| idx.len() >= MIN_OBJECT_POINTS)
        .filter_map(|(k, idx)| {
            let pts: Vec<Point> = idx.iter().map(|&i| points[i]).collect();
            let c = cloud::centroid(&pts)?;
            let hint = *pts
                .iter()
                .min_by(|a, b| a.distance(&c).total_cmp(&b.distance(&c)))?;
            Some((k, idx, hint))
        })
        .collect()
}

pub fn iou(segment: &[usize], truth: &[usize]) -> f64 {
    // Both sorted ascending.
    let (mut i, mut j, mut both) = (0, 0, 0usize);
    while i < segment.len() && j < truth.len() {
        match segment[i].cmp(&truth[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                both += 1;
                i += 1;
                j += 1;
            }
        }
    }
    let union = segment.len() + truth.len() - both;
    if union == 0 {
        0.0
    } else {
        both as f64 / union as f64
    }
}

/// Our segmenter on every frame, one frame at a time (the segmenter uses rayon inside, and the
/// per-frame time is one of the figures); with each frame's labelled objects, for Open3D's
/// scoring.
pub fn run_ours(
    frames: &[PathBuf],
    frame_params: &FrameParams,
    params: &SegmenterParams,
    progress: &indicatif::ProgressBar,
) -> Result<(OsdRun, Vec<FrameTruth>)> {
    let mut objects = Vec::new();
    let mut times = Vec::new();
    let mut truths = Vec::new();
    for path in frames {
        let name = frame_name(path);
        let data = cloud::io::read_pcd(path)?;
        let labels = data
            .scalar("label")
            .with_context(|| format!("{}: no label field", path.display()))?;
        let targets = labelled_objects(&data.points, labels);
        let first_hint = targets.first().map_or(Point::new(0.0, 0.0, 1.0), |t| t.2);
        let (frame_ms, segment_ms) = match frame_view(&data.points, first_hint, None, frame_params)
        {
            Ok(mut view) => {
                let mut seg_ms = Vec::new();
                for target in &targets {
                    view.hint = view.at(target.2);
                    let (iou_value, error) = match segment_view(&view, params) {
                        Ok((s, ms)) => {
                            seg_ms.push(ms);
                            (iou(&s.target, &target.1), None)
                        }
                        Err(e) => (0.0, Some(format!("{e:#}"))),
                    };
                    objects.push(ObjectScore::of(&name, target, iou_value, error));
                }
                (view.frame_ms, median(seg_ms))
            }
            Err(e) => {
                // No table frame: every object of the frame scores 0, with the reason.
                let why = format!("{e:#}");
                eprintln!("{}: {why}", path.display());
                for target in &targets {
                    objects.push(ObjectScore::of(&name, target, 0.0, Some(why.clone())));
                }
                (f64::NAN, f64::NAN)
            }
        };
        times.push(FrameTime {
            frame: name.clone(),
            frame_ms,
            segment_ms,
        });
        truths.push((name, targets));
        progress.inc(1);
    }
    let run = OsdRun {
        method: "vantage".into(),
        objects,
        frames: times,
    };
    Ok((run, truths))
}

/// `vantage bench segment`'s flags.
#[derive(clap::Args, Debug)]
pub struct SegmentBenchArgs {
    /// The mOSD folder (with learn/ and test/), from PointCloudLibrary/data's segmentation/mOSD.
    #[arg(long)]
    pub osd: PathBuf,
    /// learn (develop and tune on it), test (the figures; never tune on it) or composite
    /// (`vantage bench compose`'s frames, made from learn).
    #[arg(long, default_value = "learn")]
    pub split: String,
    /// A Python with open3d 0.20 installed: runs bench/osd_open3d.py on the same frames and
    /// hints, in the same run, and prints it beside ours.
    #[arg(long)]
    pub open3d: Option<PathBuf>,
    /// Only the first N frames of the split.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Stage parameters (as `vantage run --params`; [segmenter] and [frame] are used).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Every object's score and every frame's time, both methods, as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn bench_segment(args: &SegmentBenchArgs) -> Result<()> {
    let mut frames = split_frames(&args.osd, &args.split)?;
    if let Some(n) = args.frames {
        frames.truncate(n);
    }
    let params = crate::episode::load_stage_params(args.params.as_deref())?;
    let bar = crate::progress::counting(frames.len() as u64, "frames", true);
    let (ours, truths) = run_ours(&frames, &params.frame, &params.segmenter, &bar)?;
    bar.finish_and_clear();
    let mut runs = vec![ours];
    if let Some(python) = &args.open3d {
        runs.push(run_open3d(python, &frames, &truths)?);
    }
    // OSD's own categories by frame; a composite's objects by how near a donor stands.
    let by_gap = if args.split == "composite" {
        crate::osd_compose::categories(&args.osd)?
    } else {
        Default::default()
    };
    let category_of = |o: &ObjectScore| {
        if args.split == "composite" {
            let near = by_gap.get(&(o.frame.clone(), o.object));
            near.copied().unwrap_or("apart").to_string()
        } else {
            let n = frame_number(&o.frame, &args.split).unwrap_or(u32::MAX);
            category(&args.split, n).to_string()
        }
    };
    print!("{}", table(&args.split, &runs, &category_of));
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&runs)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Open3D on the same frames and hints (`bench/osd_open3d.py`), scored here with the same labels.
fn run_open3d(python: &Path, frames: &[PathBuf], truths: &[FrameTruth]) -> Result<OsdRun> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/osd_open3d.py");
    let dir = tempfile_dir()?;
    let mut job = Vec::new();
    for (path, (name, objects)) in frames.iter().zip(truths) {
        let hints: Vec<[f32; 3]> = objects.iter().map(|o| [o.2.x, o.2.y, o.2.z]).collect();
        let abs = std::fs::canonicalize(path).with_context(|| format!("{}", path.display()))?;
        job.push(serde_json::json!({"name": name, "path": abs, "hints": hints}));
    }
    let job_path = dir.join("job.json");
    std::fs::write(
        &job_path,
        serde_json::to_vec(&serde_json::json!({ "frames": job }))?,
    )?;
    eprintln!("running Open3D on the same {} frames …", frames.len());
    let status = std::process::Command::new(python)
        .arg(&script)
        .arg(&job_path)
        .arg(&dir)
        .stderr(std::process::Stdio::inherit())
        .stdout(std::process::Stdio::null())
        .status()
        .with_context(|| format!("starting {} {}", python.display(), script.display()))?;
    if !status.success() {
        bail!(
            "{} {} failed ({status})",
            python.display(),
            script.display()
        );
    }
    #[derive(Deserialize)]
    struct Time {
        frame: String,
        ms: f64,
    }
    let times: Vec<Time> = serde_json::from_slice(&std::fs::read(dir.join("times.json"))?)
        .context("Open3D's times.json")?;
    let mut objects = Vec::new();
    for (name, truth) in truths {
        let text = std::fs::read_to_string(dir.join(format!("{name}.targets")))
            .with_context(|| format!("Open3D's targets of {name}"))?;
        let lines: Vec<&str> = text.lines().collect();
        if lines.len() != truth.len() {
            bail!(
                "Open3D's targets of {name}: {} lines for {} hints",
                lines.len(),
                truth.len()
            );
        }
        for (object, line) in truth.iter().zip(lines) {
            let target: Vec<usize> =
                serde_json::from_str(line).with_context(|| format!("Open3D's target in {name}"))?;
            objects.push(ObjectScore::of(name, object, iou(&target, &object.1), None));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(OsdRun {
        method: "open3d-0.20 plane+dbscan".into(),
        objects,
        frames: times
            .into_iter()
            .map(|t| FrameTime {
                frame: t.frame,
                frame_ms: 0.0,
                segment_ms: t.ms,
            })
            .collect(),
    })
}

fn tempfile_dir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("vantage-osd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The figures of every method side by side: overall, per category (`category_of` an object),
/// and per-frame time.
pub fn table(split: &str, runs: &[OsdRun], category_of: &dyn Fn(&ObjectScore) -> String) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let mut cats: Vec<String> = Vec::new();
    for o in &runs[0].objects {
        let c = category_of(o);
        if !cats.contains(&c) {
            cats.push(c);
        }
    }
    let _ = writeln!(
        out,
        "OSD {split}: {} frames, {} objects (≥ {MIN_OBJECT_POINTS} points), hint at each object's point nearest its centroid",
        runs[0].frames.len(),
        runs[0].objects.len()
    );
    let _ = writeln!(
        out,
        "{:28} {:>10} {:>8} {:>8} {:>8} {:>12}",
        "method / category", "objects", "mean IoU", "≥ 0.8", "≥ 0.5", "ms / frame"
    );
    for run in runs {
        let s = summarise(run.objects.iter());
        let ms = median(
            run.frames
                .iter()
                .map(|f| f.frame_ms + f.segment_ms)
                .collect(),
        );
        let _ = writeln!(
            out,
            "{:28} {:>10} {:>8.3} {:>7.1}% {:>7.1}% {:>12.1}",
            run.method,
            s.objects,
            s.mean,
            100.0 * s.at_least_08,
            100.0 * s.at_least_05,
            ms
        );
        for c in &cats {
            let s = summarise(run.objects.iter().filter(|o| category_of(o) == *c));
            let _ = writeln!(
                out,
                "  {:26} {:>10} {:>8.3} {:>7.1}% {:>7.1}%",
                c,
                s.objects,
                s.mean,
                100.0 * s.at_least_08,
                100.0 * s.at_least_05
            );
        }
        let failed = run.objects.iter().filter(|o| o.error.is_some()).count();
        if failed > 0 {
            let _ = writeln!(out, "  {failed} hints gave no target segment");
        }
    }
    if runs.len() > 1 {
        let t = |r: &OsdRun| median(r.frames.iter().map(|f| f.frame_ms + f.segment_ms).collect());
        let _ = writeln!(
            out,
            "per-frame time, median: ours {:.1} ms, {} {:.1} ms: {:.1}× (same run; ours is \
             finding the table frame + one segmentation)",
            t(&runs[0]),
            runs[1].method,
            t(&runs[1]),
            t(&runs[1]) / t(&runs[0])
        );
    }
    out
}
