//! The top-down map of a run: the table, the bodies, the fitted primitives, the viewpoints, the decision.

use cloud::planar::convex_hull;
use cloud::Primitive;
use plots::{Color, Map, RGBAColor, RGBColor, Shape, BLACK};
use world::{Database, Scene};

use crate::summary::Summary;

pub(super) fn rgba(c: RGBColor, alpha: f64) -> RGBAColor {
    c.mix(alpha)
}

const TABLE: RGBColor = RGBColor(205, 170, 125);
const TARGET: RGBColor = RGBColor(214, 39, 40);
const OBJECT: RGBColor = RGBColor(120, 120, 120);
const FITTED: RGBColor = RGBColor(255, 127, 14);
const ROBOT: RGBColor = RGBColor(31, 119, 180);
const DECIDED: RGBColor = RGBColor(44, 160, 44);

pub(super) fn hull_of(points: impl Iterator<Item = [f32; 2]>) -> Vec<(f64, f64)> {
    let pts: Vec<[f32; 2]> = points.collect();
    convex_hull(&pts)
        .into_iter()
        .map(|p| (p[0] as f64, p[1] as f64))
        .collect()
}

pub(super) fn primitive_outline(p: &Primitive) -> Shape {
    let stroke = Some(rgba(FITTED, 1.0));
    match *p {
        // From above, a sphere and a vertical cylinder are both discs.
        Primitive::Sphere {
            center: [x, y, _],
            radius,
            ..
        }
        | Primitive::Cylinder {
            center: [x, y],
            radius,
            ..
        } => Shape::Disc {
            centre: (x as f64, y as f64),
            radius: radius as f64,
            fill: None,
            stroke,
        },
        Primitive::Box {
            center,
            half_extents,
            yaw,
            ..
        } => {
            let points = Primitive::box_corners(center, half_extents, yaw)
                .iter()
                .map(|q| (q[0] as f64, q[1] as f64))
                .collect();
            Shape::Polygon {
                points,
                fill: None,
                stroke,
            }
        }
    }
}

/// The scene from above: the table, every body (the target red), the primitives fitted at the
/// last observation, the robot's viewpoints in order, the decided pose and its grasp.
pub(super) fn scene_map(r: &Summary, layout: &Scene, db: &Database) -> Map {
    let mut shapes = Vec::new();
    let [w, d] = layout.table.size.map(|v| v as f64 / 2.0);
    shapes.push(Shape::Polygon {
        points: vec![(-w, -d), (w, -d), (w, d), (-w, d)],
        fill: Some(rgba(TABLE, 0.35)),
        stroke: Some(rgba(TABLE, 1.0)),
    });
    // Bodies that do not load (a scene edited since) are left out, not fatal to the report.
    if let Ok(meshes) = world::sim::scene_meshes(layout, db) {
        let target = layout.objects.iter().position(|o| o.target);
        for (i, (name, mesh)) in meshes.iter().enumerate() {
            let colour = if Some(i) == target { TARGET } else { OBJECT };
            let outline = hull_of(mesh.vertices.iter().map(|v| [v.x, v.y]));
            let centre = outline
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
            let k = outline.len().max(1) as f64;
            shapes.push(Shape::Polygon {
                points: outline.clone(),
                fill: Some(rgba(colour, 0.45)),
                stroke: Some(rgba(colour, 0.9)),
            });
            if i < layout.objects.len() {
                shapes.push(Shape::Label {
                    at: (centre.0 / k, centre.1 / k),
                    text: name.clone(),
                    colour: rgba(BLACK, 0.8),
                });
            }
        }
    }
    if let Some(last) = r.steps.last() {
        shapes.extend(last.obstacles.iter().map(primitive_outline));
    }
    if let Some(dec) = &r.decision {
        if let Some(model) = db.get(&dec.class) {
            let pose = cloud::Pose2::new(dec.x, dec.y, dec.yaw);
            let iso = pose.to_isometry(layout.table.height);
            shapes.push(Shape::Polygon {
                points: hull_of(model.mesh.vertices.iter().map(|v| {
                    let p = iso.transform_point(v);
                    [p.x, p.y]
                })),
                fill: None,
                stroke: Some(rgba(DECIDED, 1.0)),
            });
        }
        let m = dec.grasp_pose;
        let at = (m[0][3] as f64, m[1][3] as f64);
        // The gripper frame: x the approach, y the fingers' closing direction. The closing line
        // shows a grasp from above; an approach from the side also gets its arrow.
        let (cx, cy) = (m[0][1] as f64 * 0.04, m[1][1] as f64 * 0.04);
        shapes.push(Shape::Line {
            from: (at.0 - cx, at.1 - cy),
            to: (at.0 + cx, at.1 + cy),
            colour: rgba(DECIDED, 1.0),
        });
        let (ax, ay) = (m[0][0] as f64, m[1][0] as f64);
        let horizontal = ax.hypot(ay);
        if horizontal > 0.3 {
            let back = 0.15 / horizontal;
            shapes.push(Shape::Arrow {
                from: (at.0 - ax * back, at.1 - ay * back),
                to: at,
                colour: rgba(DECIDED, 1.0),
            });
        }
    }
    let radius = layout.robot.radius as f64;
    let bases: Vec<(f64, f64)> = r
        .steps
        .iter()
        .filter(|s| s.robot.theta.is_finite())
        .map(|s| {
            let t = s.robot.theta as f64;
            (radius * t.cos(), radius * t.sin())
        })
        .collect();
    for pair in bases.windows(2) {
        if pair[0] != pair[1] {
            shapes.push(Shape::Arrow {
                from: pair[0],
                to: pair[1],
                colour: rgba(ROBOT, 0.6),
            });
        }
    }
    for (k, &b) in bases.iter().enumerate() {
        shapes.push(Shape::Dot {
            at: b,
            pixels: 7,
            colour: rgba(ROBOT, 1.0),
        });
        // Labels of viewpoints that coincide are stacked, not drawn over each other.
        let same_before = bases[..k].iter().filter(|&&o| o == b).count() as f64;
        shapes.push(Shape::Label {
            at: (b.0 * 1.06, b.1 * 1.06 - 0.05 * same_before),
            text: format!("{}", k + 1),
            colour: rgba(BLACK, 1.0),
        });
    }
    Map {
        title: format!(
            "{}, {}: the scene from above, viewpoints in order",
            r.scene, r.policy
        ),
        shapes,
        legend: vec![
            ("table".into(), rgba(TABLE, 0.6)),
            ("target (truth)".into(), rgba(TARGET, 0.6)),
            ("other bodies (truth)".into(), rgba(OBJECT, 0.6)),
            ("obstacle primitives, last view".into(), rgba(FITTED, 1.0)),
            ("viewpoints 1, 2, …".into(), rgba(ROBOT, 1.0)),
            (
                "decided pose, grasp (fingers' line)".into(),
                rgba(DECIDED, 1.0),
            ),
        ],
    }
}
