//! Surface normals by PCA over a radius neighbourhood, oriented toward a viewpoint; the
//! moments of a point set and the closed-form eigen-decomposition of their covariance.
//!
//! A normal is asked for at every point of a target and of every obstacle sample, each from
//! its own neighbourhood: the sums are taken as a radius grid visits the neighbours (nothing
//! is collected) and the 3 × 3 eigenproblem is solved in closed form (Eberly, "A Robust
//! Eigensolver for 3 × 3 Symmetric Matrices", 2014), several times faster than an iterative
//! solver.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::{Point, RadiusGrid};

/// Normal of every point: the eigenvector of the smallest eigenvalue of the covariance of its
/// neighbours within `radius`, flipped to face `viewpoint`. A point with fewer than three
/// neighbours has no defined plane; it gets the unit vector toward the viewpoint so that
/// downstream code always sees a unit normal.
pub fn estimate_normals(points: &[Point], radius: f32, viewpoint: &Point) -> Vec<Vector3<f32>> {
    // A grid of cells one radius wide visits a 2 cm neighbourhood several times faster than
    // the KD-tree's radius query.
    let grid = RadiusGrid::new(points, radius);
    points
        .par_iter()
        .map(|p| {
            let to_view = (viewpoint.to_vector() - p.to_vector())
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::z);
            let mut moments = Moments::about(p);
            grid.for_each_point_within(p, |q| moments.add(q));
            match moments.plane() {
                Some(plane) if plane.normal.dot(&to_view) < 0.0 => -plane.normal,
                Some(plane) => plane.normal,
                None => to_view,
            }
        })
        .collect()
}

/// Least-variance direction of the given points, `None` with fewer than three.
pub fn plane_normal(points: &[Point], indices: &[usize]) -> Option<Vector3<f32>> {
    let first = points[*indices.first()?];
    let mut moments = Moments::about(&first);
    for &i in indices {
        moments.add(&points[i]);
    }
    moments.plane().map(|plane| plane.normal)
}

/// The count, sum and sum of outer products of points taken about an origin near them: each
/// difference from the origin in f32 (as the points are), the sums in f64, so that a 2 cm
/// neighbourhood a metre from the sensor keeps its covariance.
#[derive(Clone, Copy, Debug)]
pub struct Moments {
    origin: Point,
    count: u32,
    sum: [f64; 3],
    /// The upper triangle of Σ d dᵀ: xx, xy, xz, yy, yz, zz.
    outer: [f64; 6],
}

/// The plane of a point set: its least-variance direction (unit, either sign) and the
/// covariance's eigenvalues, smallest first.
#[derive(Clone, Copy, Debug)]
pub struct PlaneFit {
    pub normal: Vector3<f32>,
    pub eigenvalues: [f64; 3],
}

impl PlaneFit {
    /// The smallest eigenvalue's share of their sum (PCL's surface variation: 0 on a plane,
    /// 1/3 for points scattered evenly); `None` when every point coincides.
    pub fn curvature(&self) -> Option<f64> {
        let total: f64 = self.eigenvalues.iter().sum();
        (total > 0.0).then(|| self.eigenvalues[0] / total)
    }
}

impl Moments {
    /// No points yet, about `origin` (any point near those to come).
    pub fn about(origin: &Point) -> Self {
        Self {
            origin: *origin,
            count: 0,
            sum: [0.0; 3],
            outer: [0.0; 6],
        }
    }

    pub fn add(&mut self, p: &Point) {
        let (x, y, z) = (
            (p.x - self.origin.x) as f64,
            (p.y - self.origin.y) as f64,
            (p.z - self.origin.z) as f64,
        );
        self.count += 1;
        self.sum[0] += x;
        self.sum[1] += y;
        self.sum[2] += z;
        let o = &mut self.outer;
        o[0] += x * x;
        o[1] += x * y;
        o[2] += x * z;
        o[3] += y * y;
        o[4] += y * z;
        o[5] += z * z;
    }

    pub fn count(&self) -> usize {
        self.count as usize
    }

    /// The covariance (normalised by the count), `None` without points.
    pub fn covariance(&self) -> Option<Matrix3<f64>> {
        (self.count > 0).then(|| {
            let n = self.count as f64;
            let m = self.sum.map(|s| s / n);
            let o = self.outer.map(|o| o / n);
            let (xy, xz, yz) = (o[1] - m[0] * m[1], o[2] - m[0] * m[2], o[4] - m[1] * m[2]);
            Matrix3::new(
                o[0] - m[0] * m[0],
                xy,
                xz,
                xy,
                o[3] - m[1] * m[1],
                yz,
                xz,
                yz,
                o[5] - m[2] * m[2],
            )
        })
    }

    /// The plane through the points, `None` with fewer than three or when they do not span
    /// one (all at one place, or not finite).
    pub fn plane(&self) -> Option<PlaneFit> {
        if self.count < 3 {
            return None;
        }
        let (eigenvalues, normal) = smallest_eigenvector(&self.covariance()?)?;
        let normal = normal.cast::<f32>().try_normalize(1e-12)?;
        Some(PlaneFit {
            normal,
            eigenvalues,
        })
    }
}

/// The eigenvalues of a symmetric 3 × 3 matrix, smallest first, and a unit eigenvector of the
/// smallest, in closed form. When the smallest eigenvalue is nearly double (points along a
/// line), its vector is found in the plane orthogonal to the largest's, where it is
/// well-conditioned. The eigenvalues are within about 1e-9 of the largest (the trigonometric
/// form near a double root), ample for a normal. `None` for a matrix that is not finite or is
/// zero.
pub fn smallest_eigenvector(a: &Matrix3<f64>) -> Option<([f64; 3], Vector3<f64>)> {
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if !scale.is_finite() || scale == 0.0 {
        return None;
    }
    let a = a / scale;
    let (a00, a01, a02) = (a[(0, 0)], a[(0, 1)], a[(0, 2)]);
    let (a11, a12, a22) = (a[(1, 1)], a[(1, 2)], a[(2, 2)]);
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    if off == 0.0 {
        // Diagonal: the axes are the eigenvectors.
        let mut d = [(a00, 0), (a11, 1), (a22, 2)];
        d.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut v = Vector3::zeros();
        v[d[0].1] = 1.0;
        return Some(([d[0].0 * scale, d[1].0 * scale, d[2].0 * scale], v));
    }
    let q = (a00 + a11 + a22) / 3.0;
    let (b00, b11, b22) = (a00 - q, a11 - q, a22 - q);
    let p = ((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0).sqrt();
    let c00 = b11 * b22 - a12 * a12;
    let c01 = a01 * b22 - a12 * a02;
    let c02 = a01 * a12 - b11 * a02;
    let det = (b00 * c00 - a01 * c01 + a02 * c02) / (p * p * p);
    let half_det = (0.5 * det).clamp(-1.0, 1.0);
    let angle = half_det.acos() / 3.0;
    const TWO_THIRDS_PI: f64 = 2.0 * std::f64::consts::FRAC_PI_3;
    let beta2 = 2.0 * angle.cos();
    let beta0 = 2.0 * (angle + TWO_THIRDS_PI).cos();
    let beta1 = -(beta0 + beta2);
    let eval = [q + p * beta0, q + p * beta1, q + p * beta2];
    let vector = if half_det >= 0.0 {
        // The largest stands apart: its vector first, then the middle one's orthogonal to
        // it; the smallest is orthogonal to both.
        let v2 = vector_of_simple(&a, eval[2]);
        let v1 = vector_in_complement(&a, &v2, eval[1]);
        v1.cross(&v2)
    } else {
        vector_of_simple(&a, eval[0])
    };
    Some((eval.map(|e| e * scale), vector))
}

/// A unit eigenvector of `a` for `lambda`, an eigenvalue of multiplicity one: the longest
/// cross product of two rows of a − λI.
fn vector_of_simple(a: &Matrix3<f64>, lambda: f64) -> Vector3<f64> {
    let m = a - Matrix3::identity() * lambda;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = candidates
        .iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))
        .copied()
        .unwrap_or_else(Vector3::z);
    best.try_normalize(0.0).unwrap_or_else(Vector3::z)
}

/// A unit eigenvector of `a` for `lambda` orthogonal to the unit eigenvector `w`: the null
/// vector of the 2 × 2 restriction of a − λI to w's orthogonal complement.
fn vector_in_complement(a: &Matrix3<f64>, w: &Vector3<f64>, lambda: f64) -> Vector3<f64> {
    let u = if w.x.abs() > w.y.abs() {
        Vector3::new(-w.z, 0.0, w.x) / (w.x * w.x + w.z * w.z).sqrt()
    } else {
        Vector3::new(0.0, w.z, -w.y) / (w.y * w.y + w.z * w.z).sqrt()
    };
    let v = w.cross(&u);
    let (au, av) = (a * u, a * v);
    let (m00, m01, m11) = (u.dot(&au) - lambda, u.dot(&av), v.dot(&av) - lambda);
    // The null vector of the 2 × 2 matrix: orthogonal to its row with the larger entries.
    let row = if m00.abs() >= m11.abs() {
        [m00, m01]
    } else {
        [m01, m11]
    };
    let len = row[0].hypot(row[1]);
    if len == 0.0 {
        return u;
    }
    u * (row[1] / len) - v * (row[0] / len)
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
        let below = estimate_normals(&pts, 0.025, &Point::new(0.1, 0.1, -1.0));
        for n in &below {
            assert!((n.z + 1.0).abs() < 1e-4, "{n:?}");
        }
        let above = estimate_normals(&pts, 0.025, &Point::new(0.1, 0.1, 1.0));
        assert!(above.iter().all(|n| (n.z - 1.0).abs() < 1e-4));
    }

    /// Checks `smallest_eigenvector` against nalgebra's iterative solver: the same
    /// eigenvalues, and a unit vector that `a` scales by the smallest.
    fn agrees_with_the_iterative_solver(a: &Matrix3<f64>) {
        let (values, v) = smallest_eigenvector(a).expect("a nonzero finite matrix");
        let mut expect: Vec<f64> = nalgebra::SymmetricEigen::new(*a)
            .eigenvalues
            .iter()
            .copied()
            .collect();
        expect.sort_by(f64::total_cmp);
        let scale = expect[2].abs().max(expect[0].abs());
        for (got, want) in values.iter().zip(&expect) {
            assert!(
                (got - want).abs() <= 1e-8 * scale,
                "{values:?} {expect:?} of {a}"
            );
        }
        assert!((v.norm() - 1.0).abs() < 1e-9, "{v}");
        let residual = (a * v - v * values[0]).norm();
        assert!(
            residual <= 1e-7 * scale,
            "residual {residual} of {v} for {a}"
        );
    }

    #[test]
    fn the_closed_form_eigensolver_agrees_with_the_iterative_one() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // Covariances of random point sets: flat, round, along a line, a metre away.
        for (spread, n) in [
            ([0.02, 0.02, 1e-4], 50),
            ([0.01; 3], 20),
            ([0.03, 1e-5, 1e-5], 40),
        ] {
            for _ in 0..200 {
                let centre = Point::new(rng.random(), rng.random(), 1.0);
                let pts: Vec<Point> = (0..n)
                    .map(|_| {
                        let d = [0, 1, 2].map(|k| rng.random_range(-1.0..1.0) * spread[k]);
                        Point::new(centre.x + d[0], centre.y + d[1], centre.z + d[2])
                    })
                    .collect();
                // Turned about a random axis, so that the matrix is not diagonal.
                let turn = nalgebra::Rotation3::from_scaled_axis(Vector3::new(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                ));
                let mut m = Moments::about(&pts[0]);
                for p in &pts {
                    m.add(&Point::from(turn * p.to_vector()));
                }
                agrees_with_the_iterative_solver(&m.covariance().unwrap());
            }
        }
        // Exactly degenerate: diagonal, double and triple eigenvalues, rank one.
        agrees_with_the_iterative_solver(&Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 2.0)));
        agrees_with_the_iterative_solver(&Matrix3::identity());
        let line = Vector3::new(1.0, 2.0, -0.5);
        agrees_with_the_iterative_solver(&(line * line.transpose()));
        let disc = Matrix3::identity() - line * line.transpose() / line.norm_squared();
        agrees_with_the_iterative_solver(&disc);
        assert!(smallest_eigenvector(&Matrix3::zeros()).is_none());
        assert!(smallest_eigenvector(&Matrix3::from_element(f64::NAN)).is_none());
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
        // Viewpoint at the centre: every normal must point inward, i.e. along −p.
        let normals = estimate_normals(&pts, 0.03, &Point::default());
        for (p, n) in pts.iter().zip(&normals) {
            let radial = -p.to_vector().normalize();
            assert!(n.dot(&radial) > 0.98, "{p:?} {n:?}");
        }
    }
}
