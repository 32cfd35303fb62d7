//! Surface points sampled uniformly over a mesh's area at a fixed density, deterministically:
//! all of them, or those a camera could see.

use cloud::Point;
use nalgebra::Vector3;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::mesh::{triangle_area, Mesh};

/// Directions tried from each point by [`seen_from_outside`]: spread evenly enough (about 18°
/// apart) that a point at the bottom of a cup sees out through its opening along one of them.
const OUTSIDE_DIRECTIONS: usize = 128;

/// `round(area / spacing²)` points, uniform over the surface (area-weighted triangle choice,
/// uniform barycentric position). The same mesh, spacing and seed give the same points.
pub fn sample_surface(mesh: &Mesh, spacing: f32, seed: u64) -> Vec<Point> {
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for t in &mesh.triangles {
        total += triangle_area(&mesh.triangle(t)) as f64;
        cumulative.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    let n = (total / (spacing as f64 * spacing as f64)).round().max(1.0) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let pick = rng.random::<f64>() * total;
            let i = cumulative
                .partition_point(|&c| c < pick)
                .min(cumulative.len() - 1);
            let [a, b, c] = mesh.triangle(&mesh.triangles[i]);
            let (mut u, mut v): (f32, f32) = (rng.random(), rng.random());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            Point::from(a + (b - a) * u + (c - a) * v)
        })
        .collect()
}

/// [`sample_surface`] without the points that no line from outside the mesh reaches: faces
/// inside it, as where the overlapping closed pieces of a convex decomposition (V-HACD) cross,
/// or the inner wall of a closed double shell. No camera ever sees them, so a model that keeps
/// them has registration snap to them and the belief expect them in view. A mesh with holes
/// keeps what shows through its holes. The outer surface keeps its density. `shape` is the
/// mesh as parry's triangle mesh, the rays' target.
pub fn sample_outer_surface(mesh: &Mesh, shape: &TriMesh, spacing: f32, seed: u64) -> Vec<Point> {
    let points = sample_surface(mesh, spacing, seed);
    let outside = seen_from_outside(shape, &points);
    points
        .into_iter()
        .zip(outside)
        .filter_map(|(p, seen)| seen.then_some(p))
        .collect()
}

/// For each point on the surface of `shape`: does a ray from it along one of
/// [`OUTSIDE_DIRECTIONS`] directions leave without meeting the mesh again?
fn seen_from_outside(shape: &TriMesh, points: &[Point]) -> Vec<bool> {
    let aabb = shape.local_aabb();
    let reach = 2.0 * (aabb.maxs - aabb.mins).norm() + 1.0;
    // Far enough off the surface that a ray does not meet the point's own triangle again, and
    // small beside any part a camera resolves.
    let lift = 1e-5 * (aabb.maxs - aabb.mins).norm().max(1e-3);
    let directions = outside_directions();
    points
        .par_iter()
        .map(|p| {
            directions.iter().any(|d| {
                let ray = Ray::new(p.to_point3() + d * lift, *d);
                shape.cast_local_ray(&ray, reach, false).is_none()
            })
        })
        .collect()
}

/// A Fibonacci lattice on the unit sphere, each direction followed by its opposite: a point on
/// an open face usually escapes by the first or second.
fn outside_directions() -> Vec<Vector3<f32>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let half = OUTSIDE_DIRECTIONS / 2;
    (0..half)
        .flat_map(|i| {
            let z = 1.0 - (i as f64 + 0.5) / half as f64;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            let d = Vector3::new((r * a.cos()) as f32, (r * a.sin()) as f32, z as f32);
            [d, -d]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::cuboid;

    #[test]
    fn density_and_determinism() {
        let m = cuboid([0.1, 0.1, 0.1]); // 0.06 m²
        let pts = sample_surface(&m, 0.005, 7);
        assert_eq!(pts.len(), 2400);
        assert_eq!(pts, sample_surface(&m, 0.005, 7));
        // Every point is on the box surface.
        for p in &pts {
            let on_face = (p.x.abs() - 0.05).abs() < 1e-5
                || (p.y.abs() - 0.05).abs() < 1e-5
                || p.z.abs() < 1e-5
                || (p.z - 0.1).abs() < 1e-5;
            assert!(on_face, "{p:?}");
        }
        // Roughly uniform: the top face holds about a sixth.
        let top = pts.iter().filter(|p| (p.z - 0.1).abs() < 1e-5).count();
        assert!((300..500).contains(&top), "{top}");
    }
}

#[cfg(test)]
mod outer_surface_tests {
    use nalgebra::Isometry3;

    use super::*;
    use crate::mesh::{cuboid, revolve, sphere};

    fn shifted(mesh: &Mesh, x: f32) -> Mesh {
        mesh.transformed(&Isometry3::translation(x, 0.0, 0.0))
    }

    /// Two closed boxes that overlap, as a convex decomposition's pieces do: what lies inside
    /// the other box goes, everything else stays.
    #[test]
    fn faces_inside_another_piece_are_dropped() {
        let mut mesh = cuboid([0.1, 0.1, 0.1]);
        mesh.append(&shifted(&cuboid([0.1, 0.1, 0.1]), 0.05));
        let all = sample_surface(&mesh, 0.004, 3);
        let shape = mesh.to_trimesh().unwrap();
        let seen = seen_from_outside(&shape, &all);
        // Inside either box by more than `m` (negative: or within `-m` of its faces).
        let inside = |p: &Point, m: f32| {
            [0.0, 0.05].iter().any(|x0| {
                (p.x - x0).abs() < 0.05 - m && p.y.abs() < 0.05 - m && p.z > m && p.z < 0.1 - m
            })
        };
        let hidden = all.iter().filter(|p| inside(p, 1e-4)).count();
        assert!(hidden > all.len() / 10, "the test needs hidden faces");
        for (p, &seen) in all.iter().zip(&seen) {
            if inside(p, 1e-4) {
                assert!(!seen, "{p:?} is inside a box");
            } else if !inside(p, -1e-4) {
                assert!(seen, "{p:?} is on the outside");
            }
        }
        let kept: Vec<Point> = all
            .iter()
            .zip(&seen)
            .filter(|(_, &s)| s)
            .map(|(p, _)| *p)
            .collect();
        assert_eq!(sample_outer_surface(&mesh, &shape, 0.004, 3), kept);
    }

    /// A cup's cavity is seen through its opening, down to the bottom and into the corner.
    #[test]
    fn a_cavity_open_to_the_outside_is_kept() {
        let (r, t, h) = (0.04, 0.005, 0.1);
        let cup = revolve(
            &[
                (0.0, 0.0),
                (r, 0.0),
                (r, h),
                (r - t, h),
                (r - t, t),
                (0.0, t),
            ],
            32,
        );
        let all = sample_surface(&cup, 0.003, 5);
        let shape = cup.to_trimesh().unwrap();
        assert_eq!(sample_outer_surface(&cup, &shape, 0.003, 5), all);
    }

    /// A shell wholly inside another is never seen.
    #[test]
    fn a_shell_inside_a_shell_is_dropped() {
        let mut mesh = sphere(0.06, 24);
        let inner = sphere(0.03, 24).transformed(&Isometry3::translation(0.0, 0.0, 0.03));
        mesh.append(&inner);
        let centre = Point::new(0.0, 0.0, 0.06);
        let all = sample_surface(&mesh, 0.004, 9);
        let expected: Vec<Point> = all
            .iter()
            .copied()
            .filter(|p| p.distance(&centre) > 0.045)
            .collect();
        assert!(expected.len() < all.len());
        let shape = mesh.to_trimesh().unwrap();
        assert_eq!(sample_outer_surface(&mesh, &shape, 0.004, 9), expected);
    }
}
