//! The weight of an observation (eq. 13) and the priors (eq. 14), as pure functions: the
//! planner calls them on predicted observations.

use cloud::pose::Lifted;
use cloud::{Point, Pose2};
use nalgebra::Point3;
use parry3d::query::Ray;

use crate::model::ClassModel;
use crate::observation::{Evidence, Observation};
use crate::params::{BeliefParams, UnexplainedParams, VisibilityParams};
use world::symmetry::ASYMMETRIC;

/// Bits of `prior_flags`.
pub const PRIOR_COLLISION: u32 = 1;
pub const PRIOR_VISIBILITY: u32 = 2;
pub const PRIOR_TABLE: u32 = 4;
pub const PRIOR_UNEXPLAINED: u32 = 8;

/// World frame to the hypothesis's object frame (z from the table top).
fn object_frame(pose: &Pose2, table_z: f32) -> Lifted {
    pose.inverse().lifted(-table_z)
}

/// The hypothesis's object frame to the world frame.
fn world_frame(pose: &Pose2, table_z: f32) -> Lifted {
    pose.lifted(table_z)
}

/// e(o, o_φ): mean distance from each observed target point to the hypothesis's surface, each
/// capped at `cap`. Infinite for an empty observation.
pub fn fitness_error(
    observed: &[Point],
    model: &ClassModel,
    pose: &Pose2,
    table_z: f32,
    cap: f32,
) -> f32 {
    fit(observed, model, pose, table_z, cap, cap).0
}

/// The fitness error and how many observed points lie `far` or farther from the surface.
fn fit(
    observed: &[Point],
    model: &ClassModel,
    pose: &Pose2,
    table_z: f32,
    cap: f32,
    far: f32,
) -> (f32, usize) {
    let to_object = object_frame(pose, table_z);
    mean_and_far(
        observed.iter().map(|p| {
            model
                .surface
                .nearest_within(&to_object.apply(p), cap)
                .map_or(cap, |(_, d)| d)
        }),
        far,
    )
}

/// [`fit`] for a class with a symmetric body and a handle, given each observed point's
/// distance to the body (capped at `cap`): only the handle is looked up. The body's distances
/// are the same at every rotation about the axis, so they are worked out once for all the
/// rotation hypotheses of a registration. Falls back to [`fit`] when they do not match.
fn fit_with_body(
    observed: &[Point],
    model: &ClassModel,
    pose: &Pose2,
    table_z: f32,
    cap: f32,
    far: f32,
    body: &[f32],
) -> (f32, usize) {
    let Some(parts) = model
        .parts
        .as_ref()
        .filter(|_| body.len() == observed.len())
    else {
        return fit(observed, model, pose, table_z, cap, far);
    };
    let to_object = object_frame(pose, table_z);
    mean_and_far(
        observed
            .iter()
            .zip(body)
            .map(|(p, &to_body)| parts.surface_distance(&to_object.apply(p), to_body)),
        far,
    )
}

/// The mean of the distances (infinite for none) and how many are `far` or farther.
fn mean_and_far(distances: impl Iterator<Item = f32>, far: f32) -> (f32, usize) {
    let (sum, n, n_far) = distances.fold((0.0f64, 0usize, 0usize), |(s, n, k), d| {
        (s + d as f64, n + 1, k + (d >= far) as usize)
    });
    if n == 0 {
        return (f32::INFINITY, 0);
    }
    ((sum / n as f64) as f32, n_far)
}

/// Unexplained-observation prior, the dual of the visibility prior: enough of the observed
/// target lies off the hypothesis's surface (a handle seen where a glass has none) — at least
/// `min_points` and more than `max_share` of the points. The mean error alone barely notices a
/// handle: it is a tenth of a mug's surface.
pub fn too_many_unexplained(far: usize, observed: usize, u: &UnexplainedParams) -> bool {
    far >= u.min_points && far as f32 > u.max_share * observed as f32
}

/// w = 1 − min(e/e_T, 1).
pub fn weight_of_error(e: f32, e_t: f32) -> f32 {
    1.0 - (e / e_t).min(1.0)
}

/// Collision prior: observed obstacle points deep inside the hypothesis's volume (the convex
/// hulls of its parts; the observed points, not the primitives, as the paper asks).
pub fn collides(
    obs: &Observation,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
) -> bool {
    let to_object = object_frame(pose, obs.table_z);
    let deep = obs
        .obstacle_points
        .iter()
        .filter(|p| {
            // Outside the bounding cylinder nothing can collide: skip the hull tests.
            let r2 = (p.x - pose.x).powi(2) + (p.y - pose.y).powi(2);
            if r2 > model.radius * model.radius || p.z > obs.table_z + model.height {
                return false;
            }
            let q = to_object.apply(p).to_point3();
            model
                .hulls
                .iter()
                .any(|hull| hull.deeper_than(&q, params.collision.depth))
        })
        .count();
    deep >= params.collision.min_points
}

/// A part's sample points that pass the cheap tests of [`visibility`] — in view, neither
/// behind an obstacle primitive nor behind observed obstacle points — split by whether an
/// observed target point lies near them; self-occlusion (a ray cast each) is left to
/// [`SelfOcclusion`], asked only as far as the verdict needs.
struct PartCandidates {
    unseen: Vec<usize>,
    seen: Vec<usize>,
}

/// The hypothesis's own mesh as an occluder of its model points, seen from the sensor.
struct SelfOcclusion<'a> {
    model: &'a ClassModel,
    sensor_obj: Point,
    margin: f32,
}

impl SelfOcclusion<'_> {
    /// Whether model point `i` is hidden by the object itself: a ray from just off the point
    /// toward the sensor, object frame (the convex-hull shortcut first).
    fn hides(&self, i: usize) -> bool {
        let m = &self.model.points[i];
        let d = self.sensor_obj.to_vector() - m.to_vector();
        let len = d.norm();
        let dir = d / len.max(1e-9);
        let start = Point3::from(m.to_vector() + dir * self.margin);
        !self.model.clear_towards(i, &dir, self.margin)
            && self.model.blocks(&Ray::new(start, dir), len - self.margin)
    }
}

fn part_candidates(
    evidence: &Evidence,
    model: &ClassModel,
    pose: &Pose2,
    indices: &[usize],
    v: &VisibilityParams,
) -> PartCandidates {
    let obs = &evidence.obs;
    let sensor = obs.camera.position();
    let to_world = world_frame(pose, obs.table_z);
    let mut out = PartCandidates {
        unseen: Vec::new(),
        seen: Vec::new(),
    };
    // The whole class in view (or out of it) answers for each of its points.
    let (centre, reach) = model.bounding_ball(pose, obs.table_z);
    let all_in_view = obs.camera.ball_in_view(&centre, reach);
    if all_in_view == Some(false) {
        return out;
    }
    for &i in indices {
        let w = to_world.apply(&model.points[i]);
        if (all_in_view.is_none() && !obs.camera.in_view(&w))
            || evidence.occluders.block(&w, &sensor, v.self_margin)
            || evidence.obstacle_depth.hides(&w, v.depth_margin)
        {
            continue;
        }
        if evidence.target_near.any_within(&w) {
            out.seen.push(i);
        } else {
            out.unseen.push(i);
        }
    }
    out
}

/// Whether a part's unseen points violate the visibility prior: at least `min_points` of
/// them, and more than `max_unseen_share` of the part's points that should be visible.
pub fn too_many_unseen(unseen: usize, expected: usize, v: &VisibilityParams) -> bool {
    unseen >= v.min_points && unseen as f32 > v.max_unseen_share * expected as f32
}

/// What the visibility prior found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Visibility {
    /// In some part too many of the points that should be visible were not seen.
    pub violated: bool,
    /// The asymmetric part (a handle) should have been visible — at least `min_points` of it
    /// — and was seen: where the hypothesis puts it, there it is.
    pub asymmetric_seen: bool,
}

/// Whether the visibility prior is violated in some part (see [`visibility`]); cheaper than
/// it, since it stops at the first violated part.
pub fn unseen_violation(
    evidence: &Evidence,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
) -> bool {
    visibility_of(evidence, model, pose, params, true).violated
}

/// Visibility prior: in some part of the hypothesis (its symmetric body, its handle), too many
/// of the points that should be visible — in view, not self-occluded, neither behind an
/// obstacle primitive nor behind observed obstacle points — were not seen. Judged per part, because a mug's
/// handle is a twentieth of its surface: a rotation that puts the handle where none was seen
/// must fail although the body, the same for every rotation, is seen in full.
pub fn visibility(
    evidence: &Evidence,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
) -> Visibility {
    visibility_of(evidence, model, pose, params, false)
}

/// [`visibility`]; with `violation_only`, `asymmetric_seen` is not worked out and the first
/// violated part ends it.
///
/// The rays are cast lazily and the verdict is exact. [`too_many_unseen`] only turns true as
/// the unseen count u grows and only turns false as the expected count (u and the visible seen
/// candidates) grows: the unseen candidates' rays stop once u is too many even if every seen
/// candidate were visible; then the seen candidates' rays only until their visible ones end the
/// violation (and, for the asymmetric part, until `min_points` are expected).
fn visibility_of(
    evidence: &Evidence,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
    violation_only: bool,
) -> Visibility {
    let v = &params.visibility;
    let occlusion = SelfOcclusion {
        model,
        sensor_obj: object_frame(pose, evidence.obs.table_z).apply(&evidence.obs.camera.position()),
        margin: v.self_margin,
    };
    let mut out = Visibility::default();
    let mut parts = model.part_samples(v.samples);
    // The handle first: it is what a turned hypothesis fails on.
    parts.sort_by_key(|(label, _)| *label != ASYMMETRIC);
    for (label, part) in parts {
        let c = part_candidates(evidence, model, pose, &part, v);
        // The unseen count only grows the violation, and every seen candidate counted as
        // expected bounds it from below: once that bound is violated, so is the part.
        let mut unseen = 0;
        let mut certain = false;
        for &i in &c.unseen {
            if !occlusion.hides(i) {
                unseen += 1;
                if too_many_unseen(unseen, unseen + c.seen.len(), v) {
                    certain = true;
                    break;
                }
            }
        }
        if certain {
            out.violated = true;
            if violation_only {
                break;
            }
            continue;
        }
        let need_expected = if label == ASYMMETRIC && !violation_only {
            v.min_points
        } else {
            0
        };
        let mut seen_visible = 0;
        let mut seen_left = c.seen.iter();
        // Each visible seen candidate adds to the expected count, which can only end a
        // violation; stop once it is ended and enough are expected.
        while too_many_unseen(unseen, unseen + seen_visible, v)
            || unseen + seen_visible < need_expected
        {
            let Some(&i) = seen_left.next() else { break };
            if !occlusion.hides(i) {
                seen_visible += 1;
            }
        }
        let expected = unseen + seen_visible;
        let violated = too_many_unseen(unseen, expected, v);
        out.violated |= violated;
        if violated && violation_only {
            break;
        }
        if label == ASYMMETRIC && !violated && expected >= v.min_points {
            out.asymmetric_seen = true;
        }
    }
    out
}

/// Table-occlusion prior: observed table points that the hypothesis would hide — inside its
/// footprint (shrunk by `depth`, so that edge noise does not count), at least `depth` from its
/// surface, and with the lines of sight from them and from around them passing through it. (A flared bowl does not hide the table under its
/// rim from a camera that looks in under it.)
pub fn hides_seen_table(
    obs: &Observation,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
) -> bool {
    let to_object = object_frame(pose, obs.table_z);
    let sensor = to_object.apply(&obs.camera.position());
    let d_surface = params.table.depth;
    let n = obs
        .table_points
        .iter()
        .filter(|p| {
            // Outside the bounding circle nothing is hidden: skip the footprint test.
            if (p.x - pose.x).powi(2) + (p.y - pose.y).powi(2) > model.radius * model.radius {
                return false;
            }
            let q = to_object.apply(p);
            if !model.footprint.contains([q.x, q.y], -params.table.depth) {
                return false;
            }
            // A "table" point on the object's own surface (a pan's 4 mm bottom, read as table
            // through the noise) or just under it (a plate's rim) says nothing.
            if model.surface.nearest_within(&q, d_surface).is_some() {
                return false;
            }
            if model.mesh.is_none() {
                return true;
            }
            // Hidden with a margin: the rays from points `depth` around it must all hit too,
            // so that a table cell at the edge of the object's shadow does not count.
            let d = params.table.depth;
            [[0.0, 0.0], [d, 0.0], [-d, 0.0], [0.0, d], [0.0, -d]]
                .iter()
                .all(|o| {
                    let from = Point::new(q.x + o[0], q.y + o[1], q.z);
                    let dv = sensor.to_vector() - from.to_vector();
                    let len = dv.norm();
                    let dir = dv / len.max(1e-9);
                    let start =
                        Point3::from(from.to_vector() + dir * params.visibility.self_margin);
                    model.blocks(&Ray::new(start, dir), len)
                })
        })
        .count();
    n >= params.table.min_points
}

/// The outcome of weighing one hypothesis against one observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weighing {
    pub error: f32,
    /// w after the prior penalties.
    pub weight: f32,
    pub prior_flags: u32,
    /// The view showed the asymmetric part where the hypothesis puts it.
    pub asymmetric_seen: bool,
}

/// Eq. 13 and 14: the weight of the observation for the hypothesis (model at pose), with
/// every prior.
pub fn weigh(
    evidence: &Evidence,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
) -> Weighing {
    weigh_with_body(evidence, model, pose, params, None)
}

/// [`weigh`], given — when `body` is some — each observed target point's distance to the
/// class's symmetric body at this pose's axis, capped at the fitness cap (see
/// [`fit_with_body`]).
pub fn weigh_with_body(
    evidence: &Evidence,
    model: &ClassModel,
    pose: &Pose2,
    params: &BeliefParams,
    body: Option<&[f32]>,
) -> Weighing {
    let obs = &evidence.obs;
    let u = &params.unexplained;
    let (cap, table_z) = (params.fitness_cap, obs.table_z);
    let (error, far) = match body {
        Some(body) => fit_with_body(obs.target, model, pose, table_z, cap, u.distance, body),
        None => fit(obs.target, model, pose, table_z, cap, u.distance),
    };
    let mut flags = 0;
    if too_many_unexplained(far, obs.target.len(), u) {
        flags |= PRIOR_UNEXPLAINED;
    }
    if collides(obs, model, pose, params) {
        flags |= PRIOR_COLLISION;
    }
    let seen = visibility(evidence, model, pose, params);
    if seen.violated {
        flags |= PRIOR_VISIBILITY;
    }
    if hides_seen_table(obs, model, pose, params) {
        flags |= PRIOR_TABLE;
    }
    let weight =
        weight_of_error(error, params.e_t) * params.epsilon_p.powi(flags.count_ones() as i32);
    Weighing {
        error,
        weight,
        prior_flags: flags,
        asymmetric_seen: seen.asymmetric_seen,
    }
}
