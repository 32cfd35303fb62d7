//! What the belief needs of each database class: its surface points for the fit, its convex
//! hull for collisions, its mesh for self-occlusion, its footprint, axis and grasps.

use std::sync::OnceLock;

use cloud::planar::{convex_hull, ConvexPolygon};
use cloud::{NearestGrid, Point, Pose2};
use nalgebra::{Point3, Vector3};
use parry3d::partitioning::TraversalAction;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{ConvexPolyhedron, TriMesh};
use world::grasp::Grasp;
use world::symmetry::{ASYMMETRIC, REVOLVE};
use world::Database;

/// Serialised for the cache of derived data without its mesh, which [`ClassModel::with_mesh`]
/// gives back (parry's BVH is rebuilt in a millisecond or two, and is nothing to trust a file
/// with).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct ClassModel {
    pub name: String,
    /// Surface points in the object frame (z above the table top).
    pub points: Vec<Point>,
    /// Each point's symmetry label (`world::symmetry`).
    pub labels: Vec<u8>,
    /// Nearest-point lookups on `points` (a grid: the fit asks hundreds of thousands of them
    /// per update).
    pub surface: NearestGrid,
    /// For a class with a handle: its symmetric body's points and its handle's, apart. Turned
    /// about the axis the body stays where it is, so a rotation search measures each observed
    /// point's distance to the body once and only the handle's per rotation.
    pub parts: Option<Parts>,
    /// The volume for the collision prior: the convex hull of the symmetric part and that of
    /// the rest (a pan's body and its handle), so that the space between a handle and its body
    /// does not count as the object's.
    pub hulls: Vec<HalfSpaces>,
    #[serde(skip)]
    pub mesh: Option<TriMesh>,
    /// Per surface point, the outward normals of the faces of the mesh's convex hull that it
    /// lies on (none for a point inside the hull, such as a pan's inner wall): see
    /// [`ClassModel::clear_towards`].
    pub hull_faces: Vec<Vec<Vector3<f32>>>,
    /// Bounding cylinder about the object frame's z axis: radius and height (m).
    pub radius: f32,
    pub height: f32,
    /// Footprint (object frame), counter-clockwise.
    pub footprint: ConvexPolygon,
    /// Revolve axis, if any, and whether every surface point is symmetric about it.
    pub axis: Option<[f32; 2]>,
    pub symmetric_whole: bool,
    pub grasps: Vec<Grasp>,
    /// The indices of the points of each label present, symmetric first, made on first use:
    /// [`ClassModel::part_samples`] runs for every hypothesis at every update and plan.
    #[serde(skip)]
    parts_by_label: OnceLock<Vec<(u8, Vec<usize>)>>,
}

/// How far from a model's surface its nearest-point grids reach (m): the default fitness cap,
/// beyond which no distance counts. Past it a query goes to a KD-tree (exact, slower).
const GRID_REACH: f32 = 0.05;

/// A class's symmetric body and its asymmetric part (a handle), apart.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Parts {
    pub body: NearestGrid,
    pub handle: NearestGrid,
    /// The handle's bounds (object frame): a point farther than d from them is farther than d
    /// from the handle, with no lookup.
    pub handle_bounds: (Point, Point),
    /// The handle's extent about the class's axis: radius from it and height, each [min, max].
    /// A point turned about the axis keeps its radius and height, so one farther than d from
    /// this band is farther than d from the handle at every rotation.
    pub handle_band: [[f32; 2]; 2],
}

impl Parts {
    /// Whether `q` (object frame) is at least `limit` from the handle at every rotation about
    /// `axis` (see `handle_band`).
    pub fn handle_beyond_at_any_turn(&self, q: &Point, axis: [f32; 2], limit: f32) -> bool {
        let r = (q.x - axis[0]).hypot(q.y - axis[1]);
        let [[r_lo, r_hi], [z_lo, z_hi]] = self.handle_band;
        gap(r, r_lo, r_hi).hypot(gap(q.z, z_lo, z_hi)) >= limit
    }

    /// Distance from `q` to the handle if it is below `limit`.
    pub fn handle_within(&self, q: &Point, limit: f32) -> Option<f32> {
        let (lo, hi) = &self.handle_bounds;
        let outside = gap(q.x, lo.x, hi.x).powi(2)
            + gap(q.y, lo.y, hi.y).powi(2)
            + gap(q.z, lo.z, hi.z).powi(2);
        if outside >= limit * limit {
            return None;
        }
        self.handle
            .nearest_within(q, limit)
            .map(|(_, d)| d)
            .filter(|&d| d < limit)
    }

    /// Distance from `q` to the whole surface, given its distance to the body (capped).
    pub fn surface_distance(&self, q: &Point, to_body: f32) -> f32 {
        self.handle_within(q, to_body).unwrap_or(to_body)
    }
}

/// How far `v` lies outside [lo, hi] (0 inside).
fn gap(v: f32, lo: f32, hi: f32) -> f32 {
    (lo - v).max(v - hi).max(0.0)
}

pub fn class_models(db: &Database) -> Vec<ClassModel> {
    db.objects
        .iter()
        .map(|o| ClassModel {
            name: o.name.clone(),
            surface: NearestGrid::for_surface(&o.points, GRID_REACH),
            points: o.points.clone(),
            labels: o.labels.clone(),
            parts: split_parts(o),
            hulls: part_hulls(&o.points, &o.labels),
            mesh: o.mesh.to_trimesh(),
            hull_faces: hull_faces(&o.mesh.vertices, &o.points),
            radius: o.footprint_radius(),
            height: o.height(),
            footprint: ConvexPolygon::new(&convex_hull(
                &o.mesh
                    .vertices
                    .iter()
                    .map(|v| [v.x, v.y])
                    .collect::<Vec<_>>(),
            )),
            axis: o.axis,
            symmetric_whole: o.symmetric_whole(),
            grasps: o.grasps.clone(),
            parts_by_label: OnceLock::new(),
        })
        .collect()
}

impl ClassModel {
    /// The model with the mesh of `object` (its class), as read back from a cache; an error
    /// when it is not that class's or its parts disagree in size (nothing may index past them).
    pub fn with_mesh(mut self, object: &world::ObjectModel) -> Result<Self, String> {
        let n = self.points.len();
        let sizes = [self.labels.len(), self.surface.len(), self.hull_faces.len()];
        if self.name != object.name {
            return Err(format!(
                "a model of {} for the class {}",
                self.name, object.name
            ));
        }
        if sizes.iter().any(|&m| m != n) {
            return Err(format!(
                "{}: labels, grid and hull faces of {sizes:?} points for {n}",
                self.name
            ));
        }
        self.mesh = object.mesh.to_trimesh();
        Ok(self)
    }

    /// The model's parts — the points of each symmetry label present (a pan's body, its
    /// handle) — each with its label, as up to `samples` evenly drawn point indices. A small part gets as many
    /// samples as a large one: the handle is what tells rotations apart.
    pub fn part_samples(&self, samples: usize) -> Vec<(u8, Vec<usize>)> {
        let parts = self.parts_by_label.get_or_init(|| {
            [REVOLVE, ASYMMETRIC]
                .iter()
                .map(|&l| {
                    let part = (0..self.points.len()).filter(|&i| self.labels[i] == l);
                    (l, part.collect::<Vec<_>>())
                })
                .filter(|(_, p)| !p.is_empty())
                .collect()
        });
        parts
            .iter()
            .map(|(l, part)| {
                let stride = (part.len() / samples.max(1)).max(1);
                (*l, part.iter().copied().step_by(stride).collect())
            })
            .collect()
    }

    /// A ball (centre, radius; world frame) holding the whole class at `pose` on a table top at
    /// `table_z`: its bounding cylinder's. [`crate::Camera::ball_in_view`] of it answers for
    /// every model point at once.
    pub fn bounding_ball(&self, pose: &Pose2, table_z: f32) -> (Point, f32) {
        let half = self.height / 2.0;
        (
            Point::new(pose.x, pose.y, table_z + half),
            self.radius.hypot(half),
        )
    }

    /// Whether nothing of the class can stand between surface point `i` and a point `margin` or
    /// more along `dir` (a unit vector, object frame) from it, and beyond: the point lies on a
    /// face of the convex hull whose outward normal has `dir` leaving it. A ray leaving a convex
    /// body's face never enters the body again, and the mesh is inside its hull; so this is an
    /// exact shortcut past the ray cast, not an approximation. False when it cannot tell.
    pub fn clear_towards(&self, i: usize, dir: &Vector3<f32>, margin: f32) -> bool {
        self.hull_faces
            .get(i)
            .is_some_and(|faces| faces.iter().any(|n| n.dot(dir) * margin > 2.0 * ON_HULL))
    }

    /// Whether the ray (object frame) meets the class's mesh within `max_toi`; false without a
    /// mesh. The first triangle hit ends the search: an occlusion test needs no nearest hit,
    /// which is what parry's ray cast looks for (best first, with a heap).
    pub fn blocks(&self, ray: &Ray, max_toi: f32) -> bool {
        let Some(mesh) = &self.mesh else {
            return false;
        };
        let inv_dir = ray.dir.map(|d| 1.0 / d);
        let mut hit = false;
        mesh.bvh().traverse(|node| {
            if !slab_hit(&node.mins(), &node.maxs(), ray, &inv_dir, max_toi) {
                return TraversalAction::Prune;
            }
            match node.leaf_data() {
                Some(i) if mesh.triangle(i).intersects_local_ray(ray, max_toi) => {
                    hit = true;
                    TraversalAction::EarlyExit
                }
                _ => TraversalAction::Continue,
            }
        });
        hit
    }

    /// Whether the class is told apart from its own rotations by an asymmetric part (a
    /// handle): it has a revolve axis but is not symmetric as a whole.
    pub fn has_handle(&self) -> bool {
        self.axis.is_some() && !self.symmetric_whole
    }
}

fn split_parts(o: &world::ObjectModel) -> Option<Parts> {
    if o.axis.is_none() || o.symmetric_whole() {
        return None;
    }
    let of = |label: u8| -> Vec<Point> {
        o.points
            .iter()
            .zip(&o.labels)
            .filter(|(_, &l)| l == label)
            .map(|(p, _)| *p)
            .collect()
    };
    let (body, handle) = (of(REVOLVE), of(ASYMMETRIC));
    let handle_bounds = cloud::bounds(&handle)?;
    let axis = o.axis?;
    let span = |f: &dyn Fn(&Point) -> f32| {
        handle
            .iter()
            .map(f)
            .fold([f32::INFINITY, f32::NEG_INFINITY], |[lo, hi], v| {
                [lo.min(v), hi.max(v)]
            })
    };
    let handle_band = [
        span(&|p| (p.x - axis[0]).hypot(p.y - axis[1])),
        span(&|p| p.z),
    ];
    (!body.is_empty()).then(|| Parts {
        handle_band,
        body: NearestGrid::for_surface(&body, GRID_REACH),
        handle: NearestGrid::for_surface(&handle, GRID_REACH),
        handle_bounds,
    })
}

/// A convex volume as the intersection of half-spaces n·q ≤ d: the depth of an inside point
/// is then min(d − n·q), exact and cheap (no GJK per point).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct HalfSpaces {
    pub planes: Vec<(Vector3<f32>, f32)>,
}

impl HalfSpaces {
    /// The convex hull of `points`, checked: parry's hull can come out wrong on thousands of
    /// near-coplanar points (parry issue #311; a frying pan's body left 6,128 of its 6,197
    /// points outside it, and no obstacle ever collided with it). A hull that leaves a point
    /// outside by more than [`ON_HULL`] is built again from the points nudged by micrometres,
    /// and failing that their bounding box stands in: it holds them all, and a point on one of
    /// its faces sees out through it as through a hull face. None for fewer than 4 points or
    /// no extent.
    pub fn enclosing(points: &[Point3<f32>]) -> Option<Self> {
        if points.len() < 4 {
            return None;
        }
        for attempt in 0..HULL_ATTEMPTS {
            let nudged: Vec<Point3<f32>> = points
                .iter()
                .enumerate()
                .map(|(i, p)| p + nudge(i, attempt))
                .collect();
            let hull = ConvexPolyhedron::from_convex_hull(&nudged).map(|h| Self::of(&h));
            if let Some(hull) = hull.filter(|h| h.holds(points, ON_HULL)) {
                return Some(hull);
            }
        }
        Self::bounding_box(points)
    }

    /// Whether every point is inside or within `tolerance` of the surface.
    fn holds(&self, points: &[Point3<f32>], tolerance: f32) -> bool {
        points.iter().all(|p| {
            self.planes
                .iter()
                .all(|(n, d)| n.dot(&p.coords) - d <= tolerance)
        })
    }

    fn bounding_box(points: &[Point3<f32>]) -> Option<Self> {
        let (lo, hi) = points.iter().fold(
            (
                Vector3::repeat(f32::INFINITY),
                Vector3::repeat(f32::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
        );
        if !(lo.iter().chain(hi.iter()).all(|v| v.is_finite())) {
            return None;
        }
        let planes = (0..3)
            .flat_map(|axis| {
                let n = Vector3::ith(axis, 1.0f32);
                [(n, hi[axis]), (-n, -lo[axis])]
            })
            .collect();
        Some(Self { planes })
    }

    fn of(hull: &ConvexPolyhedron) -> Self {
        let planes = hull
            .faces()
            .iter()
            .map(|f| {
                let v = hull.points()
                    [hull.vertices_adj_to_face()[f.first_vertex_or_edge as usize] as usize];
                (f.normal.into_inner(), f.normal.dot(&v.coords))
            })
            .collect();
        Self { planes }
    }

    /// Whether `q` is at least `depth` inside: the first plane it is not that deep behind ends
    /// the test (most points are outside, and a hull has hundreds of planes).
    pub fn deeper_than(&self, q: &Point3<f32>, depth: f32) -> bool {
        self.planes
            .iter()
            .all(|(n, d)| d - n.dot(&q.coords) >= depth)
    }
}

/// Whether the ray meets the box within `max_toi` (the slab test, with the direction's
/// inverse computed once per ray: the BVH asks it of every node it passes).
fn slab_hit(
    mins: &Point3<f32>,
    maxs: &Point3<f32>,
    ray: &Ray,
    inv_dir: &Vector3<f32>,
    max_toi: f32,
) -> bool {
    let (mut enter, mut leave) = (0.0f32, max_toi);
    for axis in 0..3 {
        let a = (mins[axis] - ray.origin[axis]) * inv_dir[axis];
        let b = (maxs[axis] - ray.origin[axis]) * inv_dir[axis];
        // `max`/`min` pass over the NaN of a ray lying in a slab's plane (0 · ∞).
        enter = enter.max(a.min(b));
        leave = leave.min(a.max(b));
    }
    enter <= leave
}

/// Hulls tried by [`HalfSpaces::enclosing`] before the bounding box: as given, then nudged.
const HULL_ATTEMPTS: u32 = 3;

/// A displacement of a few micrometres, different for each point and attempt (none at the
/// first): enough to break the exact coplanarity a hull algorithm trips on, far under
/// [`ON_HULL`].
fn nudge(i: usize, attempt: u32) -> Vector3<f32> {
    if attempt == 0 {
        return Vector3::zeros();
    }
    let h = (i as u64 ^ (attempt as u64) << 32).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let unit = |shift: u32| ((h >> shift) & 0xffff) as f32 / 65535.0 - 0.5;
    Vector3::new(unit(0), unit(16), unit(32)) * 4e-6
}

/// A point this close (m) to a face of the hull lies on it: sample points lie on the mesh's
/// triangles, those of a hull face within rounding.
const ON_HULL: f32 = 5e-4;

/// Per point, the outward normals of the hull faces (the hull of `vertices`) it lies on.
fn hull_faces(vertices: &[Point3<f32>], points: &[Point]) -> Vec<Vec<Vector3<f32>>> {
    let Some(HalfSpaces { planes }) = HalfSpaces::enclosing(vertices) else {
        return vec![Vec::new(); points.len()];
    };
    points
        .iter()
        .map(|p| {
            let q = p.to_point3();
            planes
                .iter()
                .filter(|(n, d)| n.norm() > 0.5 && (d - n.dot(&q.coords)).abs() <= ON_HULL)
                .map(|(n, _)| *n)
                .collect()
        })
        .collect()
}

/// One convex hull per symmetry label present (see `ClassModel::hulls`).
fn part_hulls(points: &[Point], labels: &[u8]) -> Vec<HalfSpaces> {
    [REVOLVE, ASYMMETRIC]
        .iter()
        .filter_map(|&l| {
            let part: Vec<Point3<f32>> = points
                .iter()
                .zip(labels)
                .filter(|(_, &x)| x == l)
                .map(|(p, _)| p.to_point3())
                .collect();
            if part.len() < 4 {
                None
            } else {
                HalfSpaces::enclosing(&part)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part_points(model: &ClassModel, label: u8) -> Vec<Point3<f32>> {
        model
            .points
            .iter()
            .zip(&model.labels)
            .filter(|(_, &l)| l == label)
            .map(|(p, _)| p.to_point3())
            .collect()
    }

    /// Every part hull holds its part's points, and its centre lies inside: the built-in frying
    /// pan's body and the third-party plate are where parry's own hull came out wrong.
    #[test]
    fn every_part_hull_holds_its_points() {
        let manifest = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/thirdparty/manifest.toml"
        );
        let thirdparty = Database::load(manifest).unwrap();
        for db in [Database::builtin(), thirdparty] {
            for model in class_models(&db) {
                let parts = [REVOLVE, ASYMMETRIC].map(|l| part_points(&model, l));
                let mut hulls = model.hulls.iter();
                for part in parts.iter().filter(|p| p.len() >= 4) {
                    let hull = hulls.next().expect("a hull per part");
                    assert!(hull.holds(part, ON_HULL), "{}: a point outside", model.name);
                    let c =
                        part.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / part.len() as f32;
                    assert!(
                        hull.deeper_than(&Point3::from(c), 0.0),
                        "{}: centre outside",
                        model.name
                    );
                }
            }
        }
    }

    #[test]
    fn a_box_of_coplanar_points_is_held() {
        // A 10 × 10 grid on each of two faces of a slab: exactly coplanar clusters.
        let mut points = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                for z in [0.0, 0.01] {
                    points.push(Point3::new(i as f32 * 0.01, j as f32 * 0.01, z));
                }
            }
        }
        let hull = HalfSpaces::enclosing(&points).unwrap();
        assert!(hull.holds(&points, ON_HULL));
        assert!(hull.deeper_than(&Point3::new(0.045, 0.045, 0.005), 0.004));
        assert!(!hull.deeper_than(&Point3::new(0.2, 0.045, 0.005), 0.0));
        assert!(HalfSpaces::enclosing(&points[..3]).is_none());
    }
}
