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

use std::f32::consts::{FRAC_PI_2, PI};
use std::sync::OnceLock;

use belief::{Camera, ClassModel};
use cloud::{Point, Pose2, Primitive};
use nalgebra::{Point3, Vector3};
use parry3d::query::{Ray, RayCast};

/// A class as the planner samples it, with its self-occlusion table.
pub struct ClassView {
    /// Model points (object frame), drawn evenly from each part as the belief's visibility
    /// prior draws them (`ClassModel::part_samples`).
    pub samples: Vec<Point>,
    /// The part (index into the class's parts) of each sample.
    pub part: Vec<usize>,
    /// How many model points each sample stands for: a fitness error over the samples
    /// weighted by it is the mean over the surface, as the belief's over a scan.
    pub area: Vec<f32>,
    pub parts: usize,
    az_bins: usize,
    el_bins: usize,
    bin: f32,
    /// Per direction bin: which samples the class itself hides from that direction.
    hidden: Vec<OnceLock<Vec<bool>>>,
}

impl ClassView {
    pub fn new(model: &ClassModel, samples: usize, bin_deg: f32) -> Self {
        let parts = model.part_samples(samples);
        let mut sampled = ClassSamples::default();
        for (k, indices) in parts.iter().enumerate() {
            let size = model
                .labels
                .iter()
                .filter(|&&l| l == model.labels[indices[0]])
                .count();
            for &i in indices {
                sampled.points.push(model.points[i]);
                sampled.part.push(k);
                sampled.area.push(size as f32 / indices.len() as f32);
            }
        }
        let bin = bin_deg.clamp(0.5, 45.0).to_radians();
        let az_bins = (2.0 * PI / bin).ceil() as usize;
        let el_bins = (PI / bin).ceil() as usize;
        Self {
            hidden: (0..az_bins * el_bins).map(|_| OnceLock::new()).collect(),
            samples: sampled.points,
            part: sampled.part,
            area: sampled.area,
            parts: parts.len(),
            az_bins,
            el_bins,
            bin,
        }
    }

    fn bin_of(&self, d: &Vector3<f32>) -> usize {
        let az = d.y.atan2(d.x) + PI;
        let el = d.z.clamp(-1.0, 1.0).asin() + FRAC_PI_2;
        let a = ((az / self.bin) as usize).min(self.az_bins - 1);
        let e = ((el / self.bin) as usize).min(self.el_bins - 1);
        e * self.az_bins + a
    }

    fn hidden_in(&self, model: &ClassModel, bin: usize, margin: f32) -> &[bool] {
        self.hidden[bin].get_or_init(|| {
            let (e, a) = (bin / self.az_bins, bin % self.az_bins);
            let az = (a as f32 + 0.5) * self.bin - PI;
            let el = (e as f32 + 0.5) * self.bin - FRAC_PI_2;
            let dir = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let Some(mesh) = &model.mesh else {
                return vec![false; self.samples.len()];
            };
            self.samples
                .iter()
                .map(|m| {
                    let start = Point3::from(m.to_vector() + dir * margin);
                    mesh.intersects_local_ray(&Ray::new(start, dir), f32::MAX)
                })
                .collect()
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
#[derive(Clone, Copy)]
pub struct Placed<'a> {
    pub model: &'a ClassModel,
    pub view: &'a ClassView,
    pub pose: Pose2,
    pub table_z: f32,
}

impl Placed<'_> {
    /// The sample `i` in the world frame.
    pub fn world(&self, i: usize) -> Point {
        let mut p = self.pose.transform_point(&self.view.samples[i]);
        p.z += self.table_z;
        p
    }

    /// Which samples `camera` would see. `margin` (m): the first stretch of each line of sight
    /// that is not tested, so that a surface point does not hide itself.
    pub fn visible(&self, camera: &Camera, primitives: &[Primitive], margin: f32) -> Vec<bool> {
        let sensor = camera.position();
        let mut sensor_obj = self.pose.inverse().transform_point(&sensor);
        sensor_obj.z -= self.table_z;
        (0..self.view.samples.len())
            .map(|i| {
                let w = self.world(i);
                if !camera.in_view(&w) {
                    return false;
                }
                let m = self.view.samples[i];
                let Some(d) = (sensor_obj.to_vector() - m.to_vector()).try_normalize(1e-9) else {
                    return false;
                };
                if self
                    .view
                    .hidden_in(self.model, self.view.bin_of(&d), margin)[i]
                {
                    return false;
                }
                !primitives.iter().any(|p| p.occludes(&w, &sensor, margin))
            })
            .collect()
    }
}
