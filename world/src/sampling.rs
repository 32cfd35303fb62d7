//! Surface points sampled uniformly over a mesh's area at a fixed density, deterministically.

use cloud::Point;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::mesh::{triangle_area, Mesh};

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
