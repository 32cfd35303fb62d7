//! One real view (a cloud from a file, in its sensor's frame) brought into the frame the stages
//! work in, and segmented: what `vantage perceive` and `vantage bench segment --osd` share.
//!
//! Which frame holds where: the input cloud and the hint are in the input's frame (a camera's
//! own, PCL's z forward and y down, or already a world frame). With a camera pose (sensor →
//! world) the points go to that world frame, which must have z up. Without one the dominant
//! plane defines the table frame (`segmenter::frame`: z up on the sensor's side, the table top
//! at z = 0, the sensor on +x). The stages then run in that frame; every output says which.

use std::time::Instant;

use anyhow::{bail, Result};
use cloud::Point;
use nalgebra::{Isometry3, Point3};
use segmenter::{FrameParams, SegmenterInput, SegmenterParams, Segments};
use serde::Serialize;

/// Where the pipeline's frame came from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameSource {
    /// `--camera-pose`: the input was in the sensor's frame, the pipeline runs in the world's.
    CameraPose,
    /// The dominant plane's table frame.
    TablePlane,
}

/// The input cloud in the pipeline's frame.
pub struct FramedView {
    /// Input frame → pipeline frame.
    pub to_frame: Isometry3<f32>,
    pub source: FrameSource,
    /// Every input point, in input order, in the pipeline's frame (non-finite ones kept).
    pub points: Vec<Point>,
    /// The sensor's position in the pipeline's frame.
    pub sensor: Point,
    /// The hint in the pipeline's frame.
    pub hint: Point,
    /// Time to find the frame and move the points (ms).
    pub frame_ms: f64,
    /// What the input's coordinates cannot show, when a float resolves them coarser than the
    /// table frame's plane band ([`coarse_coordinates`]): for the caller to warn of.
    pub coarse: Option<String>,
}

/// Brings `points` (input frame) and `hint` (input frame) into the pipeline's frame: the given
/// camera pose (sensor → world), else the table frame of the dominant plane.
pub fn frame_view(
    points: &[Point],
    hint: Point,
    camera_pose: Option<Isometry3<f32>>,
    params: &FrameParams,
) -> Result<FramedView> {
    let start = Instant::now();
    let (finite, reach) = finite_reach(points);
    let coarse = coarse_coordinates(reach, params.threshold);
    if points.is_empty() {
        bail!("the cloud has no points");
    }
    if finite == 0 {
        bail!(
            "none of the cloud's {} points is finite (all NaN or infinite)",
            points.len()
        );
    }
    if !hint.is_finite() {
        bail!("the hint is not a finite point");
    }
    let (to_frame, source) = match camera_pose {
        Some(pose) => (pose, FrameSource::CameraPose),
        None => {
            let (iso, _share) = segmenter::table_frame(points, params).map_err(|e| {
                let note = coarse.as_ref().map(|c| format!("; note: {c}"));
                anyhow::anyhow!(
                    "finding the table plane without a camera pose: {e}{}",
                    note.unwrap_or_default()
                )
            })?;
            (iso, FrameSource::TablePlane)
        }
    };
    let mut view = FramedView {
        to_frame,
        source,
        points: segmenter::transform_points(points, &to_frame),
        sensor: Point::default(),
        hint,
        frame_ms: 0.0,
        coarse,
    };
    view.sensor = view.at(Point::new(0.0, 0.0, 0.0));
    view.hint = view.at(hint);
    view.frame_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(view)
}

impl FramedView {
    /// A point of the input frame in the pipeline's frame.
    pub fn at(&self, p: Point) -> Point {
        Point::from(
            self.to_frame
                .transform_point(&Point3::from(p.to_vector()))
                .coords,
        )
    }
}

/// How far the hint may be from every point of the cloud before it is a user's mistake (m):
/// a wrong frame or unit, not a target partly out of view.
pub const HINT_REACH: f32 = 0.25;

/// Nearest finite point to the hint, and its distance.
pub fn nearest_to(points: &[Point], hint: &Point) -> Option<(usize, f32)> {
    points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_finite())
        .map(|(i, p)| (i, p.distance(hint)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Segments a framed view; an error names what the user can change.
pub fn segment_view(view: &FramedView, params: &SegmenterParams) -> Result<(Segments, f64)> {
    let start = Instant::now();
    let segments = segmenter::segment(
        &SegmenterInput {
            points: &view.points,
            sensor: view.sensor,
            hint: view.hint,
        },
        params,
    )?;
    Ok((segments, start.elapsed().as_secs_f64() * 1e3))
}

/// How many of `points` are finite, and the largest magnitude of their coordinates.
fn finite_reach(points: &[Point]) -> (usize, f32) {
    points
        .iter()
        .filter(|p| p.is_finite())
        .fold((0, 0.0f32), |(n, reach), p| {
            (n + 1, reach.max(p.x.abs().max(p.y.abs()).max(p.z.abs())))
        })
}

/// What coordinates reaching `reach` (m) from their origin cannot show: stored as 32-bit
/// floats far out (a map frame's UTM offset: a float at 5·10⁶ m resolves 0.5 m), points are
/// resolved more coarsely than a plane band `band` (m) thick. `None` when a float there
/// resolves a quarter of the band or finer; else a sentence saying so.
fn coarse_coordinates(reach: f32, band: f32) -> Option<String> {
    // The gap to the next float above the largest magnitude: the coarsest step of any point.
    let step = f32::from_bits(reach.to_bits() + 1) - reach;
    (step > band / 4.0).then(|| {
        format!(
            "the cloud's coordinates reach {reach:.0} m from its origin, where a 32-bit float \
             resolves only {:.0} mm, coarser than the {:.0} mm plane band: if it shows a table \
             top, give it in a frame near the sensor (a map frame's offset subtracted before the \
             file was written)",
            step * 1e3,
            band * 1e3
        )
    })
}

/// The label of DESIGN §4's `segments.pcd` for each input point: 0 nothing (NaN, off the
/// table), 1 table (the plane's band within its extent), 2 target, 3 + k obstacle k.
pub fn point_labels(
    n: usize,
    view: &FramedView,
    segments: &Segments,
    params: &SegmenterParams,
) -> Vec<u32> {
    let mut labels: Vec<u32> = view
        .points
        .iter()
        .map(|p| {
            u32::from(
                p.is_finite()
                    && segments.table.height_of(p).abs() <= params.plane_threshold
                    && segments
                        .table_hull
                        .contains([p.x, p.y], params.table_margin),
            )
        })
        .collect();
    debug_assert_eq!(labels.len(), n);
    for (k, o) in segments.obstacles.iter().enumerate() {
        for &i in &o.indices {
            labels[i] = 3 + k as u32;
        }
    }
    for &i in &segments.target {
        labels[i] = 2;
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 m square table top 1 m in front of a camera looking down at it, shifted by `offset`.
    fn table_seen_from_above(offset: Point) -> Vec<Point> {
        let mut points = Vec::new();
        for i in 0..100 {
            for j in 0..100 {
                let (x, y) = (i as f32 * 0.01 - 0.5, j as f32 * 0.01 - 0.5);
                points.push(Point::new(x + offset.x, y + offset.y, 1.0 + offset.z));
            }
        }
        points
    }

    /// Pseudo-random points filling a 20 m cube at `offset`: no plane holds a tenth of them,
    /// even where floats step by 0.5 m (40 levels a side).
    fn scatter_at(offset: Point) -> Vec<Point> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut next = || rng.random::<f32>();
        (0..3000)
            .map(|_| {
                Point::new(
                    20.0 * next() + offset.x,
                    20.0 * next() + offset.y,
                    20.0 * next() + offset.z,
                )
            })
            .collect()
    }

    #[test]
    fn coordinates_too_far_out_for_a_float_to_show_a_table_are_named() {
        let params = FrameParams::default();
        let view = |points: &[Point], at: Point| {
            frame_view(points, Point::new(at.x, at.y, at.z + 0.9), None, &params)
        };
        // Near the origin, and a few kilometres out: a float resolves far under a millimetre.
        for offset in [Point::new(0.0, 0.0, 0.0), Point::new(3000.0, -2000.0, 0.0)] {
            let found = view(&table_seen_from_above(offset), offset).expect("a table");
            assert_eq!(found.coarse, None);
        }
        // In a UTM frame stored as floats (as PCL's terrain scans are): 0.5 m steps. A level
        // table is still found (z near 300 m is fine), and the view says what it cannot show.
        let utm = Point::new(512_000.0, 5_403_000.0, 300.0);
        let found = view(&table_seen_from_above(utm), utm).expect("a level table");
        let note = found.coarse.expect("too coarse");
        assert!(
            note.contains("reach 5403000 m") && note.contains("resolves only 500 mm"),
            "{note}"
        );
        // Where no plane is found there, the error carries it; near the origin it does not.
        let error = format!("{:#}", view(&scatter_at(utm), utm).err().expect("no plane"));
        assert!(
            error.contains("; note: the cloud's coordinates reach"),
            "{error}"
        );
        let origin = Point::new(0.0, 0.0, 0.0);
        let error = format!(
            "{:#}",
            view(&scatter_at(origin), origin).err().expect("no plane")
        );
        assert!(!error.contains("note:"), "{error}");
        // NaN and infinite points (an organised cloud's holes) are not coordinates.
        let mut holes = table_seen_from_above(origin);
        holes.push(Point::new(f32::NAN, f32::INFINITY, 0.0));
        assert_eq!(finite_reach(&holes), (10_000, 1.0));
    }
}
