//! Obstacle primitives by RANSAC: sphere, else vertical cylinder (with normals), else the
//! minimum-area oriented box of the footprint. Sphere and cylinder are bounded by the table and
//! the highest point seen; where asked, neither is kept where the sensor saw the table through
//! it.

use cloud::planar::min_area_rect;
use cloud::sight::SightIndex;
use cloud::{Occluders, Point, Primitive};
use nalgebra::{Matrix3, Matrix4, Vector2, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::params::PrimitiveParams;
use crate::ransac::count_beating;
use crate::table::TablePlane;

/// What the sensor saw of the table (points on it, a cell each) and from where: the free space
/// a fitted shape must not fill.
pub struct SeenTable<'a> {
    pub points: &'a [Point],
    pub sensor: Point,
    /// The points by their direction from the sensor, built once shapes keep being tested
    /// against many points (a cluttered frame over a floor: hundreds of shapes, 100k cells).
    sight: std::sync::OnceLock<SightIndex>,
    tested: std::sync::atomic::AtomicUsize,
}

impl<'a> SeenTable<'a> {
    pub fn new(points: &'a [Point], sensor: Point) -> Self {
        Self {
            points,
            sensor,
            sight: std::sync::OnceLock::new(),
            tested: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    /// Every point whose line of sight may pass through the ball (a superset, any order): all
    /// of them for the first few shapes, then those the index offers (building it costs about
    /// what testing every point against a handful of shapes does).
    fn behind_ball(&self, centre: Point, radius: f32) -> Option<Vec<usize>> {
        use std::sync::atomic::Ordering;
        let tested = self.tested.fetch_add(1, Ordering::Relaxed);
        (self.points.len() >= SIGHT_INDEX_POINTS && tested >= SIGHT_INDEX_AFTER).then(|| {
            self.sight
                .get_or_init(|| SightIndex::new(self.points, self.sensor))
                .behind_ball(centre, radius)
        })
    }
}

/// A table seen as this many cells or more, tested against more than this many shapes, is
/// indexed by direction. Indexing a cell (an arcsine and an arctangent) costs about what
/// testing it against ten shapes does; below, every cell is tested, as on a table top with a
/// few dozen obstacles (OSD's frames), so that only a cluttered frame pays for the index.
const SIGHT_INDEX_POINTS: usize = 4096;
const SIGHT_INDEX_AFTER: usize = 32;

/// How far inside a shape's surface (m) a line of sight must pass to count as seen through it:
/// well above the range noise (`inlier_distance`, 4 mm), so that the table seen just past a
/// real object's rim, or at its base, does not count.
const SEEN_THROUGH_DEPTH: f32 = 0.01;

/// Table cells seen through a shape before it is refused: more than one or two stray cells (a
/// mislabelled point), fewer than any phantom worth refusing covers (a 1 cm cell each).
const SEEN_THROUGH_CELLS: usize = 3;

/// Whether the sensor saw at least `SEEN_THROUGH_CELLS` of the table through the shape's core
/// (the shape less `SEEN_THROUGH_DEPTH` on every side). A few points of a rim or a corner fit
/// an arc of a circle or sphere whose centre lies beside them, in space the sensor saw empty;
/// the shape it stands for is not there, and as an occluder it would hide views for nothing.
pub fn seen_through(primitive: &Primitive, seen: &SeenTable) -> bool {
    if matches!(primitive, Primitive::Box { .. }) {
        // A box encloses the points' own footprint: it is the last resort, kept as it is.
        return false;
    }
    let core = primitive.inflated(-SEEN_THROUGH_DEPTH);
    let (centre, radius) = core.bounding_sphere();
    if radius <= 0.0 {
        return false;
    }
    // Occluders tests exactly only the lines of sight that pass near the core's bounding ball;
    // an index offers only those (any order: the count is what matters).
    let occluders = Occluders::new([&core]);
    let seen_past = |cells: &mut dyn Iterator<Item = &Point>| {
        cells
            .filter(|p| occluders.block(p, &seen.sensor, 0.0))
            .take(SEEN_THROUGH_CELLS)
            .count()
            >= SEEN_THROUGH_CELLS
    };
    match seen.behind_ball(centre, radius) {
        Some(near) => seen_past(&mut near.iter().map(|&i| &seen.points[i])),
        None => seen_past(&mut seen.points.iter()),
    }
}

/// The primitive for an obstacle's points (`normals` gives theirs, asked for only when a
/// cylinder is tried), and the share of inliers of the shape that was kept (1 for a box, which
/// encloses every point). With `seen`, a sphere or cylinder that fits but that the sensor saw
/// the table through ([`seen_through`]) gives way to the next shape.
pub fn fit_primitive(
    points: &[Point],
    normals: impl FnOnce() -> Vec<Vector3<f32>>,
    table: &TablePlane,
    seen: Option<&SeenTable>,
    params: &PrimitiveParams,
    seed: u64,
) -> (Primitive, f32) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let top = points.iter().map(|p| p.z).fold(f32::NEG_INFINITY, f32::max);
    if let Some((center, radius, share)) = fit_sphere(points, params, &mut rng) {
        let sphere = Primitive::Sphere {
            center: center.into(),
            radius,
            z_min: table.z_at(center.x, center.y),
            z_max: top,
        };
        if share >= params.min_inlier_share && !seen.is_some_and(|s| seen_through(&sphere, s)) {
            return (sphere, share);
        }
    }
    if let Some((center, radius, share)) = fit_cylinder(points, &normals(), params, &mut rng) {
        let cylinder = Primitive::Cylinder {
            center,
            radius,
            z_min: table.z_at(center[0], center[1]),
            z_max: top,
        };
        if share >= params.min_inlier_share && !seen.is_some_and(|s| seen_through(&cylinder, s)) {
            return (cylinder, share);
        }
    }
    let rect = robust_footprint(points);
    let z_min = table.z_at(rect.center[0], rect.center[1]);
    (
        Primitive::Box {
            center: rect.center,
            half_extents: rect.half_extents,
            yaw: rect.yaw,
            z_min,
            z_max: top,
        },
        1.0,
    )
}

/// Share of the points, at each end of each axis, left out of the box's extent: range noise
/// on the faces seen edge-on would otherwise widen a thin box by millimetres a side.
const FOOTPRINT_TRIM: f32 = 0.01;

/// The footprint rectangle: the orientation of the minimum-area rectangle, the extent of the
/// points along its axes between the `FOOTPRINT_TRIM` quantiles.
fn robust_footprint(points: &[Point]) -> cloud::planar::Rect {
    let xy: Vec<[f32; 2]> = points.iter().map(|p| [p.x, p.y]).collect();
    let Some(rect) = min_area_rect(&xy) else {
        return cloud::planar::Rect {
            center: [0.0, 0.0],
            half_extents: [0.0, 0.0],
            yaw: 0.0,
        };
    };
    let (s, c) = rect.yaw.sin_cos();
    let mut u: Vec<f32> = xy.iter().map(|q| c * q[0] + s * q[1]).collect();
    let mut v: Vec<f32> = xy.iter().map(|q| -s * q[0] + c * q[1]).collect();
    let range = |w: &mut Vec<f32>| {
        w.sort_by(f32::total_cmp);
        let k = ((w.len() as f32 * FOOTPRINT_TRIM) as usize).min(w.len() / 2);
        (w[k], w[w.len() - 1 - k])
    };
    let ((u0, u1), (v0, v1)) = (range(&mut u), range(&mut v));
    let (mu, mv) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    cloud::planar::Rect {
        center: [c * mu - s * mv, s * mu + c * mv],
        half_extents: [(u1 - u0) / 2.0, (v1 - v0) / 2.0],
        yaw: rect.yaw,
    }
}

fn sphere_through(p: [&Point; 4]) -> Option<(Vector3<f32>, f32)> {
    let v: Vec<Vector3<f64>> = p
        .iter()
        .map(|q| Vector3::new(q.x as f64, q.y as f64, q.z as f64))
        .collect();
    let a = Matrix3::from_rows(&[
        (2.0 * (v[1] - v[0])).transpose(),
        (2.0 * (v[2] - v[0])).transpose(),
        (2.0 * (v[3] - v[0])).transpose(),
    ]);
    let b = Vector3::new(
        v[1].norm_squared() - v[0].norm_squared(),
        v[2].norm_squared() - v[0].norm_squared(),
        v[3].norm_squared() - v[0].norm_squared(),
    );
    let c = a.lu().solve(&b)?;
    let r = (v[0] - c).norm();
    Some((Vector3::new(c.x as f32, c.y as f32, c.z as f32), r as f32))
}

/// Algebraic least-squares sphere: |p|² = 2c·p + k, with r² = k + |c|².
fn refine_sphere(points: &[Point], inliers: &[usize]) -> Option<(Vector3<f32>, f32)> {
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    for &i in inliers {
        let p = points[i];
        let row = Vector4::new(2.0 * p.x as f64, 2.0 * p.y as f64, 2.0 * p.z as f64, 1.0);
        ata += row * row.transpose();
        atb += row * (p.to_vector().cast::<f64>().norm_squared());
    }
    let x = ata.lu().solve(&atb)?;
    let c = Vector3::new(x[0], x[1], x[2]);
    let r2 = x[3] + c.norm_squared();
    (r2 > 0.0).then(|| (c.cast::<f32>(), r2.sqrt() as f32))
}

fn fit_sphere(
    points: &[Point],
    params: &PrimitiveParams,
    rng: &mut ChaCha8Rng,
) -> Option<(Vector3<f32>, f32, f32)> {
    if points.len() < 8 {
        return None;
    }
    let plausible = |r: f32| r >= params.min_radius && r <= params.max_radius;
    let inlier = |i: usize, c: &Vector3<f32>, r: f32| {
        ((points[i].to_vector() - c).norm() - r).abs() <= params.inlier_distance
    };
    let inliers_of = |c: &Vector3<f32>, r: f32| -> Vec<usize> {
        (0..points.len()).filter(|&i| inlier(i, c, r)).collect()
    };
    let mut best: Option<(Vector3<f32>, f32, usize)> = None;
    for _ in 0..params.iterations {
        let mut pick = || &points[rng.random_range(0..points.len())];
        let Some((c, r)) = sphere_through([pick(), pick(), pick(), pick()]) else {
            continue;
        };
        if !plausible(r) {
            continue;
        }
        let Some(n) = count_beating(points.len(), best.map(|b| b.2), |i| inlier(i, &c, r)) else {
            continue;
        };
        best = Some((c, r, n));
        if n as f32 >= params.good_enough_share * points.len() as f32 {
            break;
        }
    }
    let (c, r, _) = best?;
    let (c, r) = refine_sphere(points, &inliers_of(&c, r))
        .filter(|(_, r)| plausible(*r))
        .unwrap_or((c, r));
    let share = inliers_of(&c, r).len() as f32 / points.len() as f32;
    Some((c, r, share))
}

/// Kåsa circle fit in the plane: x² + y² = 2a·x + 2b·y + k.
fn refine_circle(points: &[Point], inliers: &[usize]) -> Option<([f32; 2], f32)> {
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for &i in inliers {
        let (x, y) = (points[i].x as f64, points[i].y as f64);
        let row = Vector3::new(2.0 * x, 2.0 * y, 1.0);
        ata += row * row.transpose();
        atb += row * (x * x + y * y);
    }
    let s = ata.lu().solve(&atb)?;
    let r2 = s[2] + s[0] * s[0] + s[1] * s[1];
    (r2 > 0.0).then(|| ([s[0] as f32, s[1] as f32], r2.sqrt() as f32))
}

/// Normals steeper than this (|n_z| above) belong to a cap or a top face, not a side.
const SIDE_MAX_NZ: f32 = 0.7;

fn fit_cylinder(
    points: &[Point],
    normals: &[Vector3<f32>],
    params: &PrimitiveParams,
    rng: &mut ChaCha8Rng,
) -> Option<([f32; 2], f32, f32)> {
    let side: Vec<usize> = (0..points.len())
        .filter(|&i| normals[i].z.abs() < SIDE_MAX_NZ)
        .collect();
    if side.len() < 10 {
        return None;
    }
    let min_axis_z = params.cylinder_max_tilt_deg.to_radians().cos();
    let min_normal_cos = params.normal_tolerance_deg.to_radians().cos();
    let plausible = |r: f32| r >= params.min_radius && r <= params.max_radius;
    let inlier = |i: usize, c: [f32; 2], r: f32| {
        let p = points[i];
        let radial = Vector2::new(p.x - c[0], p.y - c[1]);
        let d = radial.norm();
        let n = Vector2::new(normals[i].x, normals[i].y);
        let aligned = n.norm() > 1e-6
            && d > 1e-6
            && (n.dot(&radial) / (n.norm() * d)).abs() >= min_normal_cos;
        (d - r).abs() <= params.inlier_distance && aligned
    };
    let inliers_of = |c: [f32; 2], r: f32| -> Vec<usize> {
        side.iter().copied().filter(|&i| inlier(i, c, r)).collect()
    };
    let mut best: Option<([f32; 2], f32, usize)> = None;
    for _ in 0..params.iterations {
        let i = side[rng.random_range(0..side.len())];
        let j = side[rng.random_range(0..side.len())];
        let axis = normals[i].cross(&normals[j]);
        if i == j || axis.norm() < 0.2 || (axis.z / axis.norm()).abs() < min_axis_z {
            continue;
        }
        // The axis meets both normal lines: intersect them in the horizontal plane.
        let (p, q) = (points[i], points[j]);
        let (n1, n2) = (
            Vector2::new(normals[i].x, normals[i].y),
            Vector2::new(normals[j].x, normals[j].y),
        );
        let m = nalgebra::Matrix2::from_columns(&[n1, -n2]);
        let Some(st) = m.lu().solve(&Vector2::new(q.x - p.x, q.y - p.y)) else {
            continue;
        };
        let c = [p.x + st[0] * n1.x, p.y + st[0] * n1.y];
        let r = ((p.x - c[0]).hypot(p.y - c[1]) + (q.x - c[0]).hypot(q.y - c[1])) / 2.0;
        if !plausible(r) {
            continue;
        }
        let Some(n) = count_beating(side.len(), best.map(|b| b.2), |k| inlier(side[k], c, r))
        else {
            continue;
        };
        best = Some((c, r, n));
        if n as f32 >= params.good_enough_share * side.len() as f32 {
            break;
        }
    }
    let (c, r, _) = best?;
    let (c, r) = refine_circle(points, &inliers_of(c, r))
        .filter(|(_, r)| plausible(*r))
        .unwrap_or((c, r));
    // Points of a cap must lie within the circle, or this is not a cylinder.
    let caps: Vec<&Point> = (0..points.len())
        .filter(|&i| normals[i].z.abs() >= SIDE_MAX_NZ)
        .map(|i| &points[i])
        .collect();
    let outside = caps
        .iter()
        .filter(|p| (p.x - c[0]).hypot(p.y - c[1]) > r + params.inlier_distance)
        .count();
    if outside as f32 > 0.1 * caps.len() as f32 {
        return Some((c, r, 0.0));
    }
    let share = inliers_of(c, r).len() as f32 / side.len() as f32;
    Some((c, r, share))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quarter of a can's wall (radius 5 cm, 2–14 cm high: no sphere fits it) facing a sensor in front and
    /// above, with normals pointing outward.
    fn quarter_wall() -> (Vec<Point>, Vec<Vector3<f32>>) {
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in 0..30 {
            let a = -std::f32::consts::FRAC_PI_4 + i as f32 * std::f32::consts::FRAC_PI_2 / 29.0;
            for j in 0..20 {
                let z = 0.02 + j as f32 * 0.006;
                points.push(Point::new(0.05 * a.cos(), 0.05 * a.sin(), z));
                normals.push(Vector3::new(a.cos(), a.sin(), 0.0));
            }
        }
        (points, normals)
    }

    fn fit(points: &[Point], normals: &[Vector3<f32>], seen: &[Point]) -> Primitive {
        let table = TablePlane {
            normal: Vector3::z(),
            d: 0.0,
        };
        let seen = SeenTable::new(seen, Point::new(1.0, 0.0, 0.6));
        let params = PrimitiveParams::default();
        fit_primitive(points, || normals.to_vec(), &table, Some(&seen), &params, 7).0
    }

    #[test]
    fn a_table_indexed_by_direction_says_what_testing_every_cell_says() {
        // A 1 cm grid of table cells under a sensor, and shapes over it, some in the sensor's
        // sight lines to the table and some not: once the index takes over (after
        // SIGHT_INDEX_AFTER shapes), each verdict must be the one a fresh table, testing every
        // cell, gives.
        let cells: Vec<Point> = (0..120)
            .flat_map(|i| {
                (0..100).map(move |j| Point::new(i as f32 * 0.01, j as f32 * 0.01 - 0.5, 0.0))
            })
            .collect();
        assert!(cells.len() >= SIGHT_INDEX_POINTS);
        let sensor = Point::new(1.6, 0.0, 0.9);
        let shared = SeenTable::new(&cells, sensor);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut through, mut not) = (0, 0);
        for k in 0..4 * SIGHT_INDEX_AFTER {
            let (x, y, z) = (
                rng.random_range(-0.2..1.8),
                rng.random_range(-0.7..0.7),
                rng.random_range(0.02..0.6),
            );
            let radius = rng.random_range(0.02..0.12);
            let shape = if k % 2 == 0 {
                Primitive::Sphere {
                    center: [x, y, z],
                    radius,
                    z_min: 0.0,
                    z_max: z + radius,
                }
            } else {
                Primitive::Cylinder {
                    center: [x, y],
                    radius,
                    z_min: 0.0,
                    z_max: z,
                }
            };
            let fresh = SeenTable::new(&cells, sensor);
            let expected = seen_through(&shape, &fresh);
            assert_eq!(
                seen_through(&shape, &shared),
                expected,
                "shape {k}: {shape:?}"
            );
            if expected {
                through += 1;
            } else {
                not += 1;
            }
        }
        // Both verdicts came up, so the comparison meant something.
        assert!(through > 5 && not > 5, "{through} seen through, {not} not");
    }

    #[test]
    fn a_shape_the_sensor_saw_the_table_through_gives_way_to_a_box() {
        let (points, normals) = quarter_wall();
        // Nothing seen of the table: the arc is a cylinder.
        let free = fit(&points, &normals, &[]);
        assert!(
            matches!(free, Primitive::Cylinder { radius, .. } if (radius - 0.05).abs() < 0.005),
            "{free:?}"
        );
        // The table seen in 1 cm cells behind the wall, where the cylinder's far half would
        // stand (a rim of a flat object, or a sliver of something else): not a cylinder.
        let behind: Vec<Point> = (0..6)
            .flat_map(|i| (0..6).map(move |j| (i, j)))
            .map(|(i, j)| Point::new(-0.03 + i as f32 * 0.01, -0.03 + j as f32 * 0.01, 0.0))
            .collect();
        let refused = fit(&points, &normals, &behind);
        assert!(matches!(refused, Primitive::Box { .. }), "{refused:?}");
        // Table seen only in front of the wall, where a real can leaves it visible: kept.
        let in_front: Vec<Point> = (0..6)
            .map(|i| Point::new(0.08 + i as f32 * 0.01, 0.0, 0.0))
            .collect();
        assert!(matches!(
            fit(&points, &normals, &in_front),
            Primitive::Cylinder { .. }
        ));
    }
}
