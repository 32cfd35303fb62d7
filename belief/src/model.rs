//! What the belief needs of each database class: its surface points for the fit, its convex
//! hull for collisions, its mesh for self-occlusion, its footprint, axis and grasps.

use cloud::planar::convex_hull;
use cloud::{KdTree, Point};
use nalgebra::Point3;
use parry3d::shape::{ConvexPolyhedron, TriMesh};
use world::grasp::Grasp;
use world::symmetry::{ASYMMETRIC, REVOLVE};
use world::Database;

pub struct ClassModel {
    pub name: String,
    /// Surface points in the object frame (z above the table top).
    pub points: Vec<Point>,
    pub tree: KdTree,
    /// The volume for the collision prior: the convex hull of the symmetric part and that of
    /// the rest (a pan's body and its handle), so that the space between a handle and its body
    /// does not count as the object's.
    pub hulls: Vec<ConvexPolyhedron>,
    pub mesh: Option<TriMesh>,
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
            hulls: part_hulls(&o.points, &o.labels),
            mesh: o.mesh.to_trimesh(),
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

/// One convex hull per symmetry label present (see `ClassModel::hulls`).
fn part_hulls(points: &[Point], labels: &[u8]) -> Vec<ConvexPolyhedron> {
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
                ConvexPolyhedron::from_convex_hull(&part)
            }
        })
        .collect()
}
