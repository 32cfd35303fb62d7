//! What the belief needs of each database class: its surface points for the fit, its convex
//! hull for collisions, its mesh for self-occlusion, its footprint, axis and grasps.

use cloud::planar::convex_hull;
use cloud::{KdTree, Point};
use parry3d::shape::{ConvexPolyhedron, TriMesh};
use world::grasp::Grasp;
use world::Database;

pub struct ClassModel {
    pub name: String,
    /// Surface points in the object frame (z above the table top).
    pub points: Vec<Point>,
    pub tree: KdTree,
    pub hull: Option<ConvexPolyhedron>,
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
            hull: ConvexPolyhedron::from_convex_hull(&o.mesh.vertices),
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
