//! Surface normals by PCA over a radius neighbourhood, oriented toward a viewpoint.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;

use crate::{KdTree, Point};

/// Normal of every point: the eigenvector of the smallest eigenvalue of the covariance of its
/// neighbours within `radius`, flipped to face `viewpoint`. A point with fewer than three
/// neighbours has no defined plane; it gets the unit vector toward the viewpoint so that
/// downstream code always sees a unit normal.
pub fn estimate_normals(
    points: &[Point],
    tree: &KdTree,
    radius: f32,
    viewpoint: &Point,
) -> Vec<Vector3<f32>> {
    points
        .par_iter()
        .map(|p| {
            let to_view = (viewpoint.to_vector() - p.to_vector())
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::z);
            let neighbours = tree.within(p, radius);
            match plane_normal(points, &neighbours) {
                Some(n) if n.dot(&to_view) < 0.0 => -n,
                Some(n) => n,
                None => to_view,
            }
        })
        .collect()
}

/// Least-variance direction of the given points, `None` with fewer than three.
pub fn plane_normal(points: &[Point], indices: &[usize]) -> Option<Vector3<f32>> {
    if indices.len() < 3 {
        return None;
    }
    let n = indices.len() as f64;
    let mut mean = Vector3::<f64>::zeros();
    for &i in indices {
        let p = points[i];
        mean += Vector3::new(p.x as f64, p.y as f64, p.z as f64);
    }
    mean /= n;
    let mut cov = Matrix3::<f64>::zeros();
    for &i in indices {
        let p = points[i];
        let d = Vector3::new(p.x as f64, p.y as f64, p.z as f64) - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let v = eig.eigenvectors.column(k);
    let v = Vector3::new(v[0] as f32, v[1] as f32, v[2] as f32);
    v.try_normalize(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_normals_face_the_viewpoint() {
        let mut pts = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                pts.push(Point::new(i as f32 * 0.01, j as f32 * 0.01, 0.0));
            }
        }
        let tree = KdTree::new(&pts);
        let below = estimate_normals(&pts, &tree, 0.025, &Point::new(0.1, 0.1, -1.0));
        for n in &below {
            assert!((n.z + 1.0).abs() < 1e-4, "{n:?}");
        }
        let above = estimate_normals(&pts, &tree, 0.025, &Point::new(0.1, 0.1, 1.0));
        assert!(above.iter().all(|n| (n.z - 1.0).abs() < 1e-4));
    }

    #[test]
    fn sphere_normals_are_radial() {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 1..40 {
                let th = i as f32 / 40.0 * std::f32::consts::TAU;
                let ph = j as f32 / 40.0 * std::f32::consts::PI;
                pts.push(Point::new(
                    0.1 * ph.sin() * th.cos(),
                    0.1 * ph.sin() * th.sin(),
                    0.1 * ph.cos(),
                ));
            }
        }
        let tree = KdTree::new(&pts);
        // Viewpoint at the centre: every normal must point inward, i.e. along −p.
        let normals = estimate_normals(&pts, &tree, 0.03, &Point::default());
        for (p, n) in pts.iter().zip(&normals) {
            let radial = -p.to_vector().normalize();
            assert!(n.dot(&radial) > 0.98, "{p:?} {n:?}");
        }
    }
}
