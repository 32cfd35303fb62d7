//! Step 2 of DESIGN §1: every database class registered to the target segment in
//! (x, y, yaw) — FPFH, SAC-IA and ICP at the first view, ICP from the previous pose after.
//!
//! [`template`] describes each class as the sensor samples it, [`fpfh`] the features,
//! [`align`] the estimate, SAC-IA, ICP and the fitness error e.
//!
//! # How it works
//!
//! Step 2. `params.rs`; `template.rs` renders each class alone from 8 azimuths × 2 torso heights
//! with the simulated camera and describes each view on its own (`describe`: voxel, normals, FPFH),
//! then keeps one described point per voxel of the merged views (a target segment gets features at
//! SAC-IA's keypoints only, `describe_target`); scores and ICP use a dense (2 mm)
//! resampling of the mesh, SAC-IA's many scores the database's 5 mm points, each looked up in a
//! `NearestGrid` built with the template; `feature_index.rs` finds SAC-IA's nearest template
//! features exactly, skipping most on a bound from their principal components. `fpfh.rs` is Rusu's
//! 33-bin FPFH. `align.rs`: the closed-form two-point estimate, SAC-IA in (x, y, yaw) with
//! correspondences filtered by height above the table before the draw, ICP, and the fitness e.
//! `lib.rs::Registrar`: `register` (first view: SAC-IA, then for a class with a handle ICP from
//! each of the three best of 72 rotations about its axis, the lowest e kept; for a class with no
//! axis from eight well-scored turns 45° apart, each distinct fit a record of its own; else ICP;
//! then a class with a handle, its body most of it, that a round class out-fits is fitted again
//! with its body's axis on that class's, the better fit kept: a hidden handle leaves a round
//! body), `refine` (later views: ICP from each record's previous pose) and `follow` (`refine`,
//! and `register` again when no record fits the view).
//!
//! *Invariant*: each class runs alone on its own seeded RNG, so rayon's scheduling never changes
//! a fit (the second fit of a class with a handle starts from the other classes' first fits,
//! which are fixed by then, and draws nothing); every nearest-neighbour query is bounded (a far
//! query would walk the whole tree).

pub mod align;
pub mod feature_index;
pub mod fpfh;
pub mod params;
pub mod template;

use cloud::{Point, Pose2};
use rayon::prelude::*;
use world::Database;

pub use align::Fitness;
pub use params::RegistrarParams;
use template::{describe_target, Template, YawSearch};

/// One class's registration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassFit {
    pub class_index: usize,
    pub pose: Pose2,
    pub fitness: Fitness,
}

/// What the registrar needs of a segmentation.
pub struct Target<'a> {
    /// The target segment's points, world frame.
    pub points: &'a [Point],
    pub sensor: Point,
    /// Height of the table top under the target (m).
    pub table_z: f32,
}

pub struct Registrar {
    pub params: RegistrarParams,
    pub templates: Vec<Template>,
}

impl Registrar {
    /// Builds every class's template (virtual scans and features), in parallel.
    pub fn new(db: &Database, params: RegistrarParams) -> Self {
        let templates = (0..db.objects.len())
            .into_par_iter()
            .map(|i| Template::build(db, i, &params))
            .collect();
        Self { params, templates }
    }

    /// The registrar over templates built before (read from the cache of derived data, which
    /// keys them by `params`); prepares them for their first registration.
    pub fn with_templates(params: RegistrarParams, templates: Vec<Template>) -> Self {
        templates.par_iter().for_each(Template::prepare);
        Self { params, templates }
    }

    fn seed_of(&self, class: usize) -> u64 {
        self.params.seed ^ (class as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15)
    }

    /// First view: SAC-IA then ICP for every class: one record per class, or for a class
    /// with no revolve axis each distinct fit ([`YawSearch::Footprint`]), best first. A class
    /// that finds no pose gets an infinite error. The same seed gives the same fits on any
    /// number of threads.
    pub fn register(&self, target: &Target) -> Vec<ClassFit> {
        let described = describe_target(target.points, &target.sensor, &self.params);
        let per_class: Vec<Vec<ClassFit>> = self
            .templates
            .par_iter()
            .map(|tmpl| self.register_class(tmpl, &described, target))
            .collect();
        let round = (self.params.round_body_below > 0.0)
            .then(|| self.best_round_axis(&per_class))
            .flatten();
        let per_class: Vec<Vec<ClassFit>> = match round {
            Some(round) => per_class
                .into_par_iter()
                .zip(&self.templates)
                .map(|(fits, tmpl)| {
                    self.handle_at_round_axis(tmpl, fits, round, &described.points, target)
                })
                .collect(),
            None => per_class,
        };
        per_class.into_iter().flatten().collect()
    }

    /// Where the best-fitting wholly round class ([`YawSearch::None`]) has its axis in the
    /// world, and its error; the first of equals. Such a class's surface samples are centred
    /// on its axis.
    fn best_round_axis(&self, per_class: &[Vec<ClassFit>]) -> Option<([f32; 2], f32)> {
        let mut best: Option<(&ClassFit, &Template)> = None;
        for (fits, tmpl) in per_class.iter().zip(&self.templates) {
            if tmpl.yaw_search != YawSearch::None {
                continue;
            }
            for fit in fits.iter().filter(|f| f.fitness.error.is_finite()) {
                if best.is_none_or(|(b, _)| fit.fitness.error < b.fitness.error) {
                    best = Some((fit, tmpl));
                }
            }
        }
        let (fit, tmpl) = best?;
        let c = cloud::centroid(&tmpl.model_points)?;
        let axis = fit.pose.transform_point(&Point::new(c.x, c.y, 0.0));
        Some(([axis.x, axis.y], fit.fitness.error))
    }

    /// A class with a handle fitted again with its body's axis at `round`'s (a round class's
    /// axis and error, [`Self::best_round_axis`]) when that class fits the view better than
    /// these `fits` do and they are under `round_body_below`; the new fit replaces them if its
    /// error is lower (`RegistrarParams::round_body_below`).
    fn handle_at_round_axis(
        &self,
        tmpl: &Template,
        fits: Vec<ClassFit>,
        (round_axis, round_error): ([f32; 2], f32),
        points: &[Point],
        target: &Target,
    ) -> Vec<ClassFit> {
        // A class with a handle has one record, its lowest error ([`Self::records`]).
        let (YawSearch::Handle(axis), Some(held)) = (tmpl.yaw_search, fits.first()) else {
            return fits;
        };
        let own = held.fitness.error;
        if !(round_error < own && own < self.params.round_body_below && mostly_body(tmpl)) {
            return fits;
        }
        let start = placed_at(axis, round_axis, held.pose.yaw);
        let table_z = target.table_z;
        // From the best-scored rotation alone: this is a second opinion, not a search.
        let mut starts = self.best_rotations(points, table_z, tmpl, start, axis);
        starts.truncate(1);
        let again = self.icp_from(tmpl, points, table_z, starts, self.params.icp_iterations);
        match again.first() {
            Some(fit) if fit.fitness.error < own => again,
            _ => fits,
        }
    }

    /// One class's records of a first view: SAC-IA, then ICP as [`Self::finish`] does, or
    /// from behind the segment when SAC-IA finds no pose.
    fn register_class(
        &self,
        tmpl: &Template,
        described: &template::Described,
        target: &Target,
    ) -> Vec<ClassFit> {
        let start = align::sac_ia(
            described,
            target.table_z,
            tmpl,
            &self.params,
            self.seed_of(tmpl.class_index),
        );
        match start {
            Some((pose, _)) => self.finish(
                tmpl,
                &described.points,
                target.table_z,
                Some(pose),
                true,
                self.params.icp_iterations,
            ),
            None => self.behind_segment(tmpl, &described.points, target),
        }
    }

    /// Later views: ICP from each record's previous pose (the world frame does not move), one
    /// record out per record in. No rotation search: the belief holds one hypothesis per
    /// rotation of an unresolved class, and one per record of a class with no axis.
    pub fn refine(&self, target: &Target, previous: &[ClassFit]) -> Vec<ClassFit> {
        self.refine_voxels(&self.voxels(target), target.table_z, previous)
    }

    /// The target as ICP and the fitness take it.
    fn voxels(&self, target: &Target) -> Vec<Point> {
        cloud::voxel_downsample(target.points, self.params.voxel, cloud::VoxelMode::Centroid).0
    }

    fn refine_voxels(
        &self,
        points: &[Point],
        table_z: f32,
        previous: &[ClassFit],
    ) -> Vec<ClassFit> {
        previous
            .par_iter()
            .map(|prev| {
                let tmpl = &self.templates[prev.class_index];
                let start = prev.fitness.error.is_finite().then_some(prev.pose);
                self.fit_from(tmpl, points, table_z, start, self.params.refine_iterations)
            })
            .collect()
    }

    /// A later view: [`Self::refine`], and also [`Self::register`] afresh, keeping whichever
    /// set fits this view better (the lower best e; the refined on a tie), when no record then
    /// fits it within `reregister_above` (a first view of a sliver can leave every record of the
    /// true class far off, and ICP from there never reaches the truth) or when the target has
    /// grown `reregister_growth` times past what any record matched before (ICP from a sliver's
    /// fit stops in its local minimum).
    pub fn follow(&self, target: &Target, previous: &[ClassFit]) -> Vec<ClassFit> {
        let points = self.voxels(target);
        let refined = self.refine_voxels(&points, target.table_z, previous);
        let best = |fits: &[ClassFit]| {
            fits.iter()
                .map(|f| f.fitness.error)
                .fold(f32::INFINITY, f32::min)
        };
        let support = previous
            .iter()
            .map(|f| f.fitness.correspondences)
            .max()
            .unwrap_or(0);
        let grown = points.len() as f32 >= self.params.reregister_growth * support as f32;
        if best(&refined) <= self.params.reregister_above && !grown {
            return refined;
        }
        let fresh = self.register(target);
        if best(&fresh) < best(&refined) {
            fresh
        } else {
            refined
        }
    }

    /// When SAC-IA finds no pose (a sliver past an occluder leaves its features little to
    /// match): ICP from the class standing just behind the segment — its centre the class's
    /// mean radius beyond the segment's centroid, away from the sensor — turned in
    /// `fallback_turns` even steps; kept as [`Self::records`] keeps them. A class is then
    /// judged by how it fits, not left out because a random draw found no pair.
    fn behind_segment(&self, tmpl: &Template, points: &[Point], target: &Target) -> Vec<ClassFit> {
        let (Some(c), Some(m)) = (cloud::centroid(points), cloud::centroid(&tmpl.model_points))
        else {
            return vec![self.fit_from(tmpl, points, target.table_z, None, 0)];
        };
        let radius = tmpl
            .model_points
            .iter()
            .map(|p| (p.x - m.x).hypot(p.y - m.y))
            .sum::<f32>()
            / tmpl.model_points.len().max(1) as f32;
        let away = nalgebra::Vector2::new(c.x - target.sensor.x, c.y - target.sensor.y)
            .try_normalize(1e-6)
            .unwrap_or_else(nalgebra::Vector2::x);
        let centre = nalgebra::Vector2::new(c.x, c.y) + away * radius;
        let turns = self.params.fallback_turns.max(1);
        let fits: Vec<ClassFit> = (0..turns)
            .into_par_iter()
            .map(|k| {
                let yaw = std::f32::consts::TAU * k as f32 / turns as f32;
                let start = placed_at([m.x, m.y], [centre.x, centre.y], yaw);
                self.fit_from(
                    tmpl,
                    points,
                    target.table_z,
                    Some(start),
                    self.params.icp_iterations,
                )
            })
            .collect();
        self.records(tmpl, fits)
    }

    /// ICP from `start` for up to `iterations`, and the fitness there; no start (or no
    /// points) is no fit, an infinite error.
    fn fit_from(
        &self,
        tmpl: &Template,
        points: &[Point],
        table_z: f32,
        start: Option<Pose2>,
        iterations: usize,
    ) -> ClassFit {
        let (Some(start), false) = (start, points.is_empty()) else {
            return ClassFit {
                class_index: tmpl.class_index,
                pose: Pose2::IDENTITY,
                fitness: Fitness {
                    error: f32::INFINITY,
                    correspondences: 0,
                    symmetry_labels: 0,
                },
            };
        };
        let pose = align::icp(points, table_z, tmpl, start, iterations, &self.params);
        ClassFit {
            class_index: tmpl.class_index,
            pose,
            fitness: align::fitness(points, table_z, tmpl, &pose, &self.params),
        }
    }

    /// What is kept of a class's fits from several starts (in a fixed order): for a class with
    /// no revolve axis, every fit that is not the same pose as a better one
    /// (`distinct_pose`), lowest e first, at most `pose_records`; for any other the lowest e
    /// alone, the first of equals.
    fn records(&self, tmpl: &Template, mut fits: Vec<ClassFit>) -> Vec<ClassFit> {
        if !matches!(tmpl.yaw_search, YawSearch::Footprint(_)) {
            return lowest_error(fits).into_iter().collect();
        }
        // A stable sort: the first of equal errors stays first.
        fits.sort_by(|a, b| a.fitness.error.total_cmp(&b.fitness.error));
        let [distance, degrees] = self.params.distinct_pose;
        let mut kept: Vec<ClassFit> = Vec::new();
        for fit in fits {
            let same_as_kept = kept.iter().any(|k| {
                let (d, yaw) = k.pose.error_modulo(&fit.pose, None);
                (d <= distance && yaw <= degrees.to_radians())
                    || self.same_surface(tmpl, &k.pose, &fit.pose)
            });
            if !same_as_kept && kept.len() < self.params.pose_records.max(1) {
                kept.push(fit);
            }
        }
        kept
    }

    /// Whether the class at `a` and at `b` covers the same surface (the mean distance of
    /// the model's points placed at `b` to the model at `a`, over a few hundred of them, within
    /// `same_surface`): a box with no revolve axis turned by a half-turn is the same state, and
    /// as two records its mass would be split between them for ever.
    fn same_surface(&self, tmpl: &Template, a: &Pose2, b: &Pose2) -> bool {
        let cap = self.params.fitness_cap;
        let b_in_a = a.inverse().compose(b);
        let step = (tmpl.model_points.len() / SURFACE_PROBE).max(1);
        let (sum, n) = tmpl
            .model_points
            .iter()
            .step_by(step)
            .map(|p| {
                let q = b_in_a.transform_point(p);
                tmpl.model_surface
                    .nearest_within(&q, cap)
                    .map_or(cap, |(_, d)| d)
            })
            .fold((0.0f32, 0usize), |(s, n), d| (s + d, n + 1));
        n > 0 && sum / n as f32 <= self.params.same_surface
    }

    /// ICP from `start` for up to `iterations`; when `search_rotation`, from each of the best
    /// rotations about the yaw search's axis instead, kept as [`Self::records`] keeps them.
    fn finish(
        &self,
        tmpl: &Template,
        points: &[Point],
        table_z: f32,
        start: Option<Pose2>,
        search_rotation: bool,
        iterations: usize,
    ) -> Vec<ClassFit> {
        let (Some(init), false) = (start, points.is_empty()) else {
            return vec![self.fit_from(tmpl, points, table_z, None, 0)];
        };
        let starts = match tmpl.yaw_search.axis().filter(|_| search_rotation) {
            Some(axis) => self.best_rotations(points, table_z, tmpl, init, axis),
            None => vec![init],
        };
        self.icp_from(tmpl, points, table_z, starts, iterations)
    }

    /// ICP from each start, kept as [`Self::records`] keeps them. The starts run in parallel
    /// (a class with a handle has several, and is most of a first view), each fit in order.
    fn icp_from(
        &self,
        tmpl: &Template,
        points: &[Point],
        table_z: f32,
        starts: Vec<Pose2>,
        iterations: usize,
    ) -> Vec<ClassFit> {
        let fits: Vec<ClassFit> = starts
            .into_par_iter()
            .map(|start| self.fit_from(tmpl, points, table_z, Some(start), iterations))
            .collect();
        self.records(tmpl, fits)
    }

    /// The starts of a yaw search: turns of `init` about `axis` (`axis_rotations` of them)
    /// ranked by the truncated score on a few target points, best first (ties: the smaller
    /// turn). For a handle the `rotation_starts` best; for a class with no axis the best
    /// `pose_records` at least `record_turn_gap` apart, so that each can reach a fit of its own.
    fn best_rotations(
        &self,
        points: &[Point],
        table_z: f32,
        tmpl: &Template,
        init: Pose2,
        axis: [f32; 2],
    ) -> Vec<Pose2> {
        let step = (points.len() / self.params.score_points.max(1)).max(1);
        let probe: Vec<Point> = points.iter().step_by(step).copied().collect();
        let turns = self.params.axis_rotations.max(1);
        let mut scored: Vec<(f32, usize, Pose2)> = (0..turns)
            .into_par_iter()
            .map(|k| {
                // The first is SAC-IA's pose itself, not turned by 0 (which rounds).
                let turned = match k {
                    0 => init,
                    _ => init.rotated_about(axis, std::f32::consts::TAU * k as f32 / turns as f32),
                };
                let score = align::truncated_score(&probe, table_z, tmpl, &turned, &self.params);
                // A score that is not a number never comes first.
                let score = if score.is_nan() { f32::INFINITY } else { score };
                (score, k, turned)
            })
            .collect();
        // A stable sort keeps the smaller turn first among equal scores.
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !matches!(tmpl.yaw_search, YawSearch::Footprint(_)) {
            return scored
                .into_iter()
                .take(self.params.rotation_starts.max(1))
                .map(|(_, _, pose)| pose)
                .collect();
        }
        // Apart in whole steps of the turn: angles in f32 would let some pairs exactly the gap
        // apart count as nearer.
        let step_deg = 360.0 / turns as f32;
        let gap = (self.params.record_turn_gap / step_deg).round() as usize;
        let mut taken: Vec<(usize, Pose2)> = Vec::new();
        for (_, k, pose) in scored {
            let apart = |a: &(usize, Pose2)| {
                let d = k.abs_diff(a.0);
                d.min(turns - d) >= gap
            };
            if taken.len() < self.params.pose_records.max(1) && taken.iter().all(apart) {
                taken.push((k, pose));
            }
        }
        taken.into_iter().map(|(_, pose)| pose).collect()
    }
}

/// Whether most of a class's surface is its round body (a mug, a pan: 91–95 % of their samples
/// are symmetric), so that with the asymmetric part hidden it looks like a round class; a
/// duck's roundish body is 39 % of it, and the rest shows from most sides.
fn mostly_body(tmpl: &Template) -> bool {
    let symmetric = (tmpl.model_labels.iter())
        .filter(|&&l| l != world::symmetry::ASYMMETRIC)
        .count();
    2 * symmetric > tmpl.model_labels.len()
}

/// The pose of yaw `yaw` that puts the object-frame point `at` on the world point `on`.
fn placed_at(at: [f32; 2], on: [f32; 2], yaw: f32) -> Pose2 {
    let (s, c) = yaw.sin_cos();
    Pose2 {
        x: on[0] - (c * at[0] - s * at[1]),
        y: on[1] - (s * at[0] + c * at[1]),
        yaw,
    }
}

/// Model points compared by [`Registrar::same_surface`].
const SURFACE_PROBE: usize = 300;

/// The fit with the lowest e; among equals the first (the starts' order is fixed).
fn lowest_error(fits: Vec<ClassFit>) -> Option<ClassFit> {
    fits.into_iter().reduce(|best, fit| {
        if fit.fitness.error < best.fitness.error {
            fit
        } else {
            best
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{mesh::cuboid, Database, DatabaseParams, ObjectModel};

    /// A carton: no revolve axis, the same surface after a half-turn about its centre.
    fn carton_registrar() -> Registrar {
        let mesh = cuboid([0.16, 0.06, 0.2]);
        let params = DatabaseParams::default();
        let model =
            ObjectModel::from_mesh("carton", mesh, Some(None), Vec::new(), &params).unwrap();
        let db = Database {
            objects: vec![model],
            origin: "test".into(),
        };
        Registrar::new(&db, RegistrarParams::default())
    }

    #[test]
    fn a_half_turned_carton_is_one_record_and_a_quarter_turned_one_is_not() {
        let reg = carton_registrar();
        let tmpl = &reg.templates[0];
        assert!(matches!(tmpl.yaw_search, YawSearch::Footprint(_)));
        let at = Pose2::new(0.1, -0.05, 0.3);
        let half = Pose2::new(0.1, -0.05, 0.3 + std::f32::consts::PI);
        let quarter = Pose2::new(0.1, -0.05, 0.3 + std::f32::consts::FRAC_PI_2);
        assert!(reg.same_surface(tmpl, &at, &half));
        assert!(!reg.same_surface(tmpl, &at, &quarter));
        let fit = |pose| ClassFit {
            class_index: 0,
            pose,
            fitness: Fitness {
                error: 0.002,
                correspondences: 100,
                symmetry_labels: 0,
            },
        };
        let kept = reg.records(tmpl, vec![fit(at), fit(half), fit(quarter)]);
        assert_eq!(kept.len(), 2, "{kept:?}");
    }
}
