//! What the belief needs of each database class: its surface points for the fit, its convex
//! hull for collisions, its mesh for self-occlusion, its footprint, axis and grasps.

use cloud::planar::convex_hull;
use cloud::{KdTree, Point};
use nalgebra::{Point3, Vector3};
use parry3d::shape::{ConvexPolyhedron, TriMesh};
use world::grasp::Grasp;
use world::symmetry::{ASYMMETRIC, REVOLVE};
use world::Database;

pub struct ClassModel {
    pub name: String,
    /// Surface points in the object frame (z above the table top).
    pub points: Vec<Point>,
    /// Each point's symmetry label (`world::symmetry`).
    pub labels: Vec<u8>,
    pub tree: KdTree,
    /// For a class with a handle: its symmetric body's points and its handle's, apart. Turned
    /// about the axis the body stays where it is, so a rotation search measures each observed
    /// point's distance to the body once and only the handle's per rotation.
    pub parts: Option<(KdTree, KdTree)>,
    /// The volume for the collision prior: the convex hull of the symmetric part and that of
    /// the rest (a pan's body and its handle), so that the space between a handle and its body
    /// does not count as the object's.
    pub hulls: Vec<HalfSpaces>,
    pub mesh: Option<TriMesh>,
    /// Bounding cylinder about the object frame's z axis: radius and height (m).
    pub radius: f32,
    pub height: f32,
    /// Footprint (object frame), counter-clockwise.
    pub footprint: Vec<[f32; 2]>,
    /// Revolve axis, if any, and whether every surface point is symmetric about it.
    pub axis: Option<[f32; 2]>,
    pub symmetric_whole: bool,
    pub grasps: Vec<Grasp>,
}

pub fn class_models(db: &Database) -> Vec<ClassModel> {
    db.objects
        .iter()
        .map(|o| ClassModel {
            name: o.name.clone(),
            tree: KdTree::new(&o.points),
            points: o.points.clone(),
            labels: o.labels.clone(),
            parts: split_parts(o),
            hulls: part_hulls(&o.points, &o.labels),
            mesh: o.mesh.to_trimesh(),
            radius: o.footprint_radius(),
            height: o.height(),
            footprint: convex_hull(
                &o.mesh
                    .vertices
                    .iter()
                    .map(|v| [v.x, v.y])
                    .collect::<Vec<_>>(),
            ),
            axis: o.axis,
            symmetric_whole: o.symmetric_whole(),
            grasps: o.grasps.clone(),
        })
        .collect()
}

impl ClassModel {
    /// The model's parts — the points of each symmetry label present (a pan's body, its
    /// handle) — each with its label, as up to `samples` evenly drawn point indices. A small part gets as many
    /// samples as a large one: the handle is what tells rotations apart.
    pub fn part_samples(&self, samples: usize) -> Vec<(u8, Vec<usize>)> {
        [REVOLVE, ASYMMETRIC]
            .iter()
            .map(|&l| {
                let part: Vec<usize> = (0..self.points.len())
                    .filter(|&i| self.labels[i] == l)
                    .collect();
                let stride = (part.len() / samples.max(1)).max(1);
                (l, part.into_iter().step_by(stride).collect::<Vec<_>>())
            })
            .filter(|(_, p)| !p.is_empty())
            .collect()
    }

    /// Whether the class is told apart from its own rotations by an asymmetric part (a
    /// handle): it has a revolve axis but is not symmetric as a whole.
    pub fn has_handle(&self) -> bool {
        self.axis.is_some() && !self.symmetric_whole
    }
}

fn split_parts(o: &world::ObjectModel) -> Option<(KdTree, KdTree)> {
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
    (!body.is_empty() && !handle.is_empty()).then(|| (KdTree::new(&body), KdTree::new(&handle)))
}

/// A convex volume as the intersection of half-spaces n·q ≤ d: the depth of an inside point
/// is then min(d − n·q), exact and cheap (no GJK per point).
pub struct HalfSpaces {
    pub planes: Vec<(Vector3<f32>, f32)>,
}

impl HalfSpaces {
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

    /// Distance inside the volume (negative outside).
    pub fn depth(&self, q: &Point3<f32>) -> f32 {
        self.planes
            .iter()
            .map(|(n, d)| d - n.dot(&q.coords))
            .fold(f32::INFINITY, f32::min)
    }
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
                ConvexPolyhedron::from_convex_hull(&part).map(|h| HalfSpaces::of(&h))
            }
        })
        .collect()
}
