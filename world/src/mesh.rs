//! Closed triangle meshes and the procedural builders the built-in objects are made of.

use nalgebra::{Isometry3, Point3, Vector3};
use std::f32::consts::TAU;

/// A triangle mesh in metres. The built-in builders make closed shells; a mesh may hold several.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mesh {
    pub vertices: Vec<Point3<f32>>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Adds another mesh's shells to this one.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }

    pub fn transformed(&self, iso: &Isometry3<f32>) -> Mesh {
        Mesh {
            vertices: self.vertices.iter().map(|v| iso * v).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Axis-aligned bounds (min, max); `None` for a mesh without vertices.
    pub fn bounds(&self) -> Option<(Point3<f32>, Point3<f32>)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), v| (lo.inf(v), hi.sup(v))),
        )
    }

    pub fn triangle(&self, t: &[u32; 3]) -> [Point3<f32>; 3] {
        [
            self.vertices[t[0] as usize],
            self.vertices[t[1] as usize],
            self.vertices[t[2] as usize],
        ]
    }

    /// Total surface area in m².
    pub fn area(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| triangle_area(&self.triangle(t)))
            .sum()
    }

    /// parry's triangle mesh (with its BVH) for ray casts and point projections.
    pub fn to_trimesh(&self) -> Option<parry3d::shape::TriMesh> {
        parry3d::shape::TriMesh::new(self.vertices.clone(), self.triangles.clone()).ok()
    }
}

pub fn triangle_area(t: &[Point3<f32>; 3]) -> f32 {
    0.5 * (t[1] - t[0]).cross(&(t[2] - t[0])).norm()
}

/// Pushes triangle (a, b, c) unless two of its corners are the same vertex (a collapsed pole).
fn push_triangle(tris: &mut Vec<[u32; 3]>, a: u32, b: u32, c: u32) {
    if a != b && b != c && a != c {
        tris.push([a, b, c]);
    }
}

/// Solid of revolution about +z: the closed profile polygon (r, z) — listed counter-clockwise
/// in the (r, z) half-plane — swept through a full turn in `segments` steps. Profile vertices
/// with r = 0 become single poles, so the result is a closed shell.
pub fn revolve(profile: &[(f32, f32)], segments: usize) -> Mesh {
    assert!(
        profile.len() >= 3 && segments >= 3,
        "revolve needs a polygon and at least 3 segments"
    );
    let mut mesh = Mesh::default();
    let mut ring_start = Vec::with_capacity(profile.len());
    for &(r, z) in profile {
        ring_start.push(mesh.vertices.len() as u32);
        if r <= 0.0 {
            mesh.vertices.push(Point3::new(0.0, 0.0, z));
        } else {
            for k in 0..segments {
                let a = TAU * k as f32 / segments as f32;
                mesh.vertices.push(Point3::new(r * a.cos(), r * a.sin(), z));
            }
        }
    }
    let vid = |j: usize, k: usize| -> u32 {
        if profile[j].0 <= 0.0 {
            ring_start[j]
        } else {
            ring_start[j] + (k % segments) as u32
        }
    };
    for j in 0..profile.len() {
        let jn = (j + 1) % profile.len();
        for k in 0..segments {
            let (a, b, c, d) = (vid(j, k), vid(j, k + 1), vid(jn, k + 1), vid(jn, k));
            push_triangle(&mut mesh.triangles, a, b, c);
            push_triangle(&mut mesh.triangles, a, c, d);
        }
    }
    mesh
}

/// A closed convex cross-section (a, b) swept along an open polyline, with both ends capped.
/// The section's a axis stays as horizontal as the path allows, b completes the frame.
pub fn sweep(section: &[(f32, f32)], path: &[Point3<f32>]) -> Mesh {
    assert!(
        section.len() >= 3 && path.len() >= 2,
        "sweep needs a polygon and a path"
    );
    let n = section.len();
    let mut mesh = Mesh::default();
    for i in 0..path.len() {
        let prev = path[i.saturating_sub(1)];
        let next = path[(i + 1).min(path.len() - 1)];
        let tangent = (next - prev).normalize();
        let reference = if tangent.z.abs() < 0.9 {
            Vector3::z()
        } else {
            Vector3::x()
        };
        // side is horizontal when the reference is +z: the b axis then points up-ish.
        let side = tangent.cross(&reference).normalize();
        let up = side.cross(&tangent);
        for &(a, b) in section {
            mesh.vertices.push(path[i] + side * a + up * b);
        }
    }
    for i in 0..path.len() - 1 {
        for k in 0..n {
            let a = (i * n + k) as u32;
            let b = (i * n + (k + 1) % n) as u32;
            let c = b + n as u32;
            let d = a + n as u32;
            push_triangle(&mut mesh.triangles, a, b, c);
            push_triangle(&mut mesh.triangles, a, c, d);
        }
    }
    let last = ((path.len() - 1) * n) as u32;
    for k in 1..n as u32 - 1 {
        push_triangle(&mut mesh.triangles, 0, k + 1, k);
        push_triangle(&mut mesh.triangles, last, last + k, last + k + 1);
    }
    mesh
}

/// A box of full extents `size`, its base centred on the origin (it rests on z = 0).
pub fn cuboid(size: [f32; 3]) -> Mesh {
    let [hx, hy] = [size[0] / 2.0, size[1] / 2.0];
    let mut vertices = Vec::with_capacity(8);
    for &z in &[0.0, size[2]] {
        for &(x, y) in &[(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)] {
            vertices.push(Point3::new(x, y, z));
        }
    }
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2], // bottom
        [4, 5, 6],
        [4, 6, 7], // top
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    Mesh {
        vertices,
        triangles,
    }
}

/// Upright cylinder of the given radius and height, resting on z = 0.
pub fn cylinder(radius: f32, height: f32, segments: usize) -> Mesh {
    revolve(
        &[(0.0, 0.0), (radius, 0.0), (radius, height), (0.0, height)],
        segments,
    )
}

/// Sphere resting on z = 0 (centre at z = radius).
pub fn sphere(radius: f32, segments: usize) -> Mesh {
    let rings = segments / 2;
    let profile: Vec<(f32, f32)> = (0..=rings)
        .map(|i| {
            let phi = std::f32::consts::PI * i as f32 / rings as f32; // 0 at the bottom
            (radius * phi.sin(), radius - radius * phi.cos())
        })
        .collect();
    revolve(&profile, segments)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Closed, consistently oriented shell: every edge is shared by exactly two triangles,
    /// once in each direction.
    fn assert_closed(mesh: &Mesh) {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        for (e, balance) in edges {
            assert_eq!(
                balance, 0,
                "edge {e:?} is not shared by two opposite half-edges"
            );
        }
    }

    #[test]
    fn builders_make_closed_shells_of_the_right_size() {
        let cyl = cylinder(0.05, 0.2, 48);
        assert_closed(&cyl);
        let exact = std::f32::consts::TAU * 0.05 * 0.2 + 2.0 * std::f32::consts::PI * 0.05 * 0.05;
        assert!(
            (cyl.area() - exact).abs() / exact < 0.01,
            "{} vs {exact}",
            cyl.area()
        );
        let ball = sphere(0.1, 48);
        assert_closed(&ball);
        let exact = 4.0 * std::f32::consts::PI * 0.01;
        assert!((ball.area() - exact).abs() / exact < 0.01);
        let b = cuboid([0.1, 0.2, 0.3]);
        assert_closed(&b);
        assert!((b.area() - 2.0 * (0.02 + 0.03 + 0.06)).abs() < 1e-5);
        let bar = sweep(
            &[
                (-0.01, -0.005),
                (0.01, -0.005),
                (0.01, 0.005),
                (-0.01, 0.005),
            ],
            &[
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(0.1, 0.0, 0.02),
                Point3::new(0.2, 0.0, 0.0),
            ],
        );
        assert_closed(&bar);
    }
}
