//! The virtual observation (paper §V-E, Algorithm 1 line 31): which of a hypothesis's model
//! points a camera would see — in view, not hidden by the object itself, not behind an
//! obstacle primitive.
//!
//! Self-occlusion is the costly part (a ray cast against the class's mesh per point, for every
//! action and hypothesis). It depends only on the direction to the sensor in the object's own
//! frame, so it is computed once per class and direction bin, on first use, and kept: the
//! hypotheses of a class at any pose, and every later planning step, share it. The camera is
//! about a metre away from objects of 10–30 cm, so the direction is taken per point (the
//! perspective is kept); within one bin the rays are parallel.
//!
//! [`ClassView::fill`] casts every bin at once, for the cache of derived data: a planner over
//! views read back from it never casts (no cold first plan).

use std::f32::consts::PI;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::OnceLock;

const UNKNOWN: u8 = 0;
const SEEN: u8 = 1;
const HIDDEN: u8 = 2;
/// More direction bins than bins of half a degree (`ClassView::new`'s finest) is no view.
const MAX_BINS: usize = 1 << 20;

use belief::{Camera, ClassModel};
use cloud::{Occluders, Point, Pose2, Primitive};
use nalgebra::{Point3, Vector3};
use parry3d::query::Ray;
use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A class as the planner samples it, with its self-occlusion table.
pub struct ClassView {
    /// Model points (object frame), drawn evenly from each part as the belief's visibility
    /// prior draws them (`ClassModel::part_samples`).
    pub samples: Vec<Point>,
    /// The part (index into the class's parts) of each sample.
    pub part: Vec<usize>,
    /// The symmetry label of each part.
    pub part_label: Vec<u8>,
    /// How many model points each sample stands for: a fitness error over the samples
    /// weighted by it is the mean over the surface, as the belief's over a scan.
    pub area: Vec<f32>,
    pub parts: usize,
    az_bins: usize,
    el_bins: usize,
    /// Per direction bin: which samples the class itself hides from that direction.
    hidden: Vec<OnceLock<Vec<AtomicU8>>>,
}

impl ClassView {
    pub fn new(model: &ClassModel, samples: usize, bin_deg: f32) -> Self {
        let parts = model.part_samples(samples);
        let mut sampled = ClassSamples::default();
        for (k, (label, indices)) in parts.iter().enumerate() {
            let size = model.labels.iter().filter(|&&l| l == *label).count();
            for &i in indices {
                sampled.points.push(model.points[i]);
                sampled.part.push(k);
                sampled.area.push(size as f32 / indices.len() as f32);
            }
        }
        // Bins about `bin_deg` wide: the pseudo-angle and the sine of the elevation are within
        // a factor 1.5 of uniform in angle over the elevations a camera sees a table from.
        let bin = bin_deg.clamp(0.5, 45.0).to_radians();
        let az_bins = (2.0 * PI / bin).ceil() as usize;
        let el_bins = (2.0 / bin).ceil() as usize;
        Self {
            hidden: (0..az_bins * el_bins).map(|_| OnceLock::new()).collect(),
            samples: sampled.points,
            part: sampled.part,
            part_label: parts.iter().map(|(l, _)| *l).collect(),
            area: sampled.area,
            parts: parts.len(),
            az_bins,
            el_bins,
        }
    }

    /// The bin of a unit direction: azimuth by a pseudo-angle (monotonic in the angle, no
    /// trigonometry: this runs for every sample of every prediction), elevation by its sine.
    fn bin_of(&self, d: &Vector3<f32>) -> usize {
        let a =
            ((pseudo_angle(d.x, d.y) / 4.0 * self.az_bins as f32) as usize).min(self.az_bins - 1);
        let e = (((d.z.clamp(-1.0, 1.0) + 1.0) / 2.0 * self.el_bins as f32) as usize)
            .min(self.el_bins - 1);
        e * self.az_bins + a
    }

    /// Casts every sample from every direction bin (in parallel), as planning would on demand.
    pub fn fill(&self, model: &ClassModel, margin: f32) {
        (0..self.hidden.len()).into_par_iter().for_each(|bin| {
            for i in 0..self.samples.len() {
                self.hidden(model, bin, i, margin);
            }
        });
    }

    /// Whether sample `i` is hidden by the class itself from the direction of `bin`: cast on
    /// first asking and kept (a sample and bin pair is asked for again and again; most pairs
    /// never are). Two threads may cast the same pair at once; they agree.
    fn hidden(&self, model: &ClassModel, bin: usize, i: usize, margin: f32) -> bool {
        let states = self.hidden[bin].get_or_init(|| {
            (0..self.samples.len())
                .map(|_| AtomicU8::new(UNKNOWN))
                .collect()
        });
        match states[i].load(Ordering::Relaxed) {
            HIDDEN => return true,
            SEEN => return false,
            _ => {}
        }
        if model.mesh.is_none() {
            return false;
        }
        let (e, a) = (bin / self.az_bins, bin % self.az_bins);
        let [x, y] = from_pseudo_angle((a as f32 + 0.5) / self.az_bins as f32 * 4.0);
        let z = (e as f32 + 0.5) / self.el_bins as f32 * 2.0 - 1.0;
        let dir = Vector3::new(x, y, 0.0).normalize() * (1.0 - z * z).max(0.0).sqrt()
            + Vector3::new(0.0, 0.0, z);
        let start = Point3::from(self.samples[i].to_vector() + dir * margin);
        let hidden = model.blocks(&Ray::new(start, dir), f32::MAX);
        states[i].store(if hidden { HIDDEN } else { SEEN }, Ordering::Relaxed);
        hidden
    }
}

/// A class view as the cache holds it: the self-occlusion table flat, bin after bin, one state
/// (unknown, seen, hidden) per sample.
#[derive(Serialize, Deserialize)]
struct Stored {
    #[serde(with = "cloud::bulk::points")]
    samples: Vec<Point>,
    part: Vec<usize>,
    part_label: Vec<u8>,
    #[serde(with = "cloud::bulk::f32s")]
    area: Vec<f32>,
    parts: usize,
    az_bins: usize,
    el_bins: usize,
    hidden: Vec<u8>,
}

impl Serialize for ClassView {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let n = self.samples.len();
        let hidden = self
            .hidden
            .iter()
            .flat_map(|bin| match bin.get() {
                Some(states) => states.iter().map(|a| a.load(Ordering::Relaxed)).collect(),
                None => vec![UNKNOWN; n],
            })
            .collect();
        Stored {
            samples: self.samples.clone(),
            part: self.part.clone(),
            part_label: self.part_label.clone(),
            area: self.area.clone(),
            parts: self.parts,
            az_bins: self.az_bins,
            el_bins: self.el_bins,
            hidden,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for ClassView {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = Stored::deserialize(d)?;
        let n = s.samples.len();
        let bins = s.az_bins.saturating_mul(s.el_bins);
        let consistent = s.part.len() == n
            && s.area.len() == n
            && s.part_label.len() == s.parts
            && s.part.iter().all(|&k| k < s.parts)
            && s.az_bins > 0
            && s.el_bins > 0
            && bins <= MAX_BINS
            && bins.checked_mul(n) == Some(s.hidden.len())
            && s.hidden.iter().all(|&h| h <= HIDDEN);
        if !consistent {
            return Err(serde::de::Error::custom(
                "a class view whose samples, parts and self-occlusion table disagree in size",
            ));
        }
        let hidden = (0..bins)
            .map(|b| {
                let states = &s.hidden[b * n..(b + 1) * n];
                if states.iter().all(|&h| h == UNKNOWN) {
                    OnceLock::new()
                } else {
                    OnceLock::from(states.iter().map(|&h| AtomicU8::new(h)).collect::<Vec<_>>())
                }
            })
            .collect();
        Ok(Self {
            samples: s.samples,
            part: s.part,
            part_label: s.part_label,
            area: s.area,
            parts: s.parts,
            az_bins: s.az_bins,
            el_bins: s.el_bins,
            hidden,
        })
    }
}

#[derive(Default)]
struct ClassSamples {
    points: Vec<Point>,
    part: Vec<usize>,
    area: Vec<f32>,
}

/// Where the hypothesis is and what may hide it.
#[derive(Clone)]
pub struct Placed<'a> {
    pub model: &'a ClassModel,
    pub view: &'a ClassView,
    pub pose: Pose2,
    pub table_z: f32,
    /// Each sample in the world frame, worked out once: every camera of a prediction asks for
    /// all of them.
    world: Vec<Point>,
}

impl<'a> Placed<'a> {
    pub fn new(model: &'a ClassModel, view: &'a ClassView, pose: Pose2, table_z: f32) -> Self {
        let world = view
            .samples
            .iter()
            .map(|s| {
                let mut p = pose.transform_point(s);
                p.z += table_z;
                p
            })
            .collect();
        Self {
            model,
            view,
            pose,
            table_z,
            world,
        }
    }

    /// The sample `i` in the world frame.
    pub fn world(&self, i: usize) -> Point {
        self.world[i]
    }

    /// Which samples any of `cameras` would see (the views taken so far).
    pub fn visible_from_any(
        &self,
        cameras: &[Camera],
        primitives: &[Primitive],
        margin: f32,
    ) -> Vec<bool> {
        let mut seen = vec![false; self.view.samples.len()];
        for cam in cameras {
            for (s, v) in seen.iter_mut().zip(self.visible(cam, primitives, margin)) {
                *s |= v;
            }
        }
        seen
    }

    /// Which samples `camera` would see. `margin` (m): the first stretch of each line of sight
    /// that is not tested, so that a surface point does not hide itself.
    pub fn visible(&self, camera: &Camera, primitives: &[Primitive], margin: f32) -> Vec<bool> {
        let sensor = camera.position();
        let mut sensor_obj = self.pose.inverse().transform_point(&sensor);
        sensor_obj.z -= self.table_z;
        // Only primitives near the lines of sight to this hypothesis can hide any of it.
        let (centre, reach) = self.model.bounding_ball(&self.pose, self.table_z);
        let in_view = camera.ball_in_view(&centre, reach);
        if in_view == Some(false) {
            return vec![false; self.view.samples.len()];
        }
        let occluders = Occluders::new(primitives.iter().filter(|p| {
            let (c, r) = p.bounding_sphere();
            distance_to_segment(&c, &sensor, &centre) <= r + reach
        }));
        (0..self.view.samples.len())
            .map(|i| {
                let w = self.world(i);
                if in_view.is_none() && !camera.in_view(&w) {
                    return false;
                }
                let m = self.view.samples[i];
                let Some(d) = (sensor_obj.to_vector() - m.to_vector()).try_normalize(1e-9) else {
                    return false;
                };
                if self
                    .view
                    .hidden(self.model, self.view.bin_of(&d), i, margin)
                {
                    return false;
                }
                !occluders.block(&w, &sensor, margin)
            })
            .collect()
    }
}

fn distance_to_segment(p: &Point, a: &Point, b: &Point) -> f32 {
    let ab = b.to_vector() - a.to_vector();
    let t =
        ((p.to_vector() - a.to_vector()).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    (a.to_vector() + ab * t - p.to_vector()).norm()
}

/// A direction in the plane as a number in [0, 4), increasing with its angle (the "diamond
/// angle": the position along the diamond |x| + |y| = 1).
fn pseudo_angle(x: f32, y: f32) -> f32 {
    let s = x.abs() + y.abs();
    if s <= 0.0 {
        return 0.0;
    }
    let (x, y) = (x / s, y / s);
    if y >= 0.0 {
        if x >= 0.0 {
            y
        } else {
            1.0 - x
        }
    } else if x < 0.0 {
        2.0 - y
    } else {
        3.0 + x
    }
}

/// The point of the diamond |x| + |y| = 1 at pseudo-angle `t` (inverse of `pseudo_angle`).
fn from_pseudo_angle(t: f32) -> [f32; 2] {
    match t {
        t if t < 1.0 => [1.0 - t, t],
        t if t < 2.0 => [1.0 - t, 2.0 - t],
        t if t < 3.0 => [t - 3.0, 2.0 - t],
        t => [t - 3.0, t - 4.0],
    }
}
