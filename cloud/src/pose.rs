//! Table-frame poses: (x, y, yaw) on the table top, since every object rests upright on it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

use crate::Point;

/// A planar pose: translation (x, y) in metres and rotation `yaw` in radians about +z.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
}

/// Wraps an angle into (−π, π].
pub fn wrap_angle(a: f32) -> f32 {
    let mut w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

/// A [`Pose2`] transform and a lift, ready to apply (see [`Pose2::lifted`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lifted {
    cos: f32,
    sin: f32,
    x: f32,
    y: f32,
    z: f32,
}

impl Lifted {
    pub fn apply(&self, p: &Point) -> Point {
        Point::new(
            self.x + self.cos * p.x - self.sin * p.y,
            self.y + self.sin * p.x + self.cos * p.y,
            p.z + self.z,
        )
    }
}

impl Pose2 {
    /// The planar rigid transform taking object-frame xy `p` onto world xy `q` in the least-squares
    /// sense (DESIGN §6): θ = atan2(Σ(pₓq_y − p_yqₓ), Σ(pₓqₓ + p_yq_y)) on centred xy,
    /// t = q̄ − R(θ)p̄. `None` for fewer than two pairs.
    pub fn from_pairs(pairs: &[([f32; 2], [f32; 2])]) -> Option<Self> {
        if pairs.len() < 2 {
            return None;
        }
        let n = pairs.len() as f64;
        let (mut pm, mut qm) = ([0.0f64; 2], [0.0f64; 2]);
        for (p, q) in pairs {
            pm[0] += p[0] as f64 / n;
            pm[1] += p[1] as f64 / n;
            qm[0] += q[0] as f64 / n;
            qm[1] += q[1] as f64 / n;
        }
        let (mut sin, mut cos) = (0.0f64, 0.0f64);
        for (p, q) in pairs {
            let (px, py) = (p[0] as f64 - pm[0], p[1] as f64 - pm[1]);
            let (qx, qy) = (q[0] as f64 - qm[0], q[1] as f64 - qm[1]);
            sin += px * qy - py * qx;
            cos += px * qx + py * qy;
        }
        if sin == 0.0 && cos == 0.0 {
            return None;
        }
        let yaw = sin.atan2(cos);
        let (s, c) = yaw.sin_cos();
        let t = [
            qm[0] - (c * pm[0] - s * pm[1]),
            qm[1] - (s * pm[0] + c * pm[1]),
        ];
        Some(Self::new(t[0] as f32, t[1] as f32, yaw as f32))
    }

    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };

    pub const fn new(x: f32, y: f32, yaw: f32) -> Self {
        Self { x, y, yaw }
    }

    /// `self ∘ other`: first apply `other`, then `self` (as with transform matrices).
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2 {
            x: self.x + c * other.x - s * other.y,
            y: self.y + s * other.x + c * other.y,
            yaw: wrap_angle(self.yaw + other.yaw),
        }
    }

    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2 {
            x: -(c * self.x + s * self.y),
            y: s * self.x - c * self.y,
            yaw: wrap_angle(-self.yaw),
        }
    }

    /// Rotates the point about +z by `yaw`, then translates it by (x, y); z is unchanged.
    pub fn transform_point(&self, p: &Point) -> Point {
        let (s, c) = self.yaw.sin_cos();
        Point::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y, p.z)
    }

    /// This transform followed by a lift of `z`, its sine and cosine worked out once: for
    /// transforming many points by one pose.
    pub fn lifted(&self, z: f32) -> Lifted {
        let (sin, cos) = self.yaw.sin_cos();
        Lifted {
            cos,
            sin,
            x: self.x,
            y: self.y,
            z,
        }
    }

    pub fn transform_points(&self, points: &[Point]) -> Vec<Point> {
        points.iter().map(|p| self.transform_point(p)).collect()
    }

    /// Rotates a direction (no translation).
    pub fn rotate_vector(&self, v: &Vector3<f32>) -> Vector3<f32> {
        let (s, c) = self.yaw.sin_cos();
        Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// The 3-D rigid transform of this pose lifted by `z` (e.g. the table height).
    pub fn to_isometry(&self, z: f32) -> Isometry3<f32> {
        Isometry3::from_parts(
            Translation3::new(self.x, self.y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw),
        )
    }

    /// This pose with the object turned by `angle` about its own vertical axis through `axis`
    /// (a point of the object frame): self ∘ T(axis) ∘ R(angle) ∘ T(−axis).
    pub fn rotated_about(&self, axis: [f32; 2], angle: f32) -> Pose2 {
        let to_axis = Pose2::new(axis[0], axis[1], 0.0);
        self.compose(&to_axis)
            .compose(&Pose2::new(0.0, 0.0, angle))
            .compose(&to_axis.inverse())
    }

    /// This pose turned about `axis` by each of `n` equal steps of the full turn, the first
    /// step 0 (this pose itself).
    pub fn turns_about(&self, axis: [f32; 2], n: usize) -> Vec<Pose2> {
        let n = n.max(1);
        (0..n)
            .map(|k| self.rotated_about(axis, std::f32::consts::TAU * k as f32 / n as f32))
            .collect()
    }

    /// Distance in the plane and absolute yaw difference (wrapped), for comparing poses.
    pub fn error_to(&self, other: &Pose2) -> (f32, f32) {
        let d = ((self.x - other.x).powi(2) + (self.y - other.y).powi(2)).sqrt();
        (d, wrap_angle(self.yaw - other.yaw).abs())
    }

    /// [`error_to`](Self::error_to) for an object whose every rotation about the vertical
    /// axis through `axis` (object frame) is the same state: the distance between the two
    /// placements of that axis, and no yaw difference. Without an axis, `error_to`.
    pub fn error_modulo(&self, other: &Pose2, axis: Option<[f32; 2]>) -> (f32, f32) {
        match axis {
            Some([ax, ay]) => {
                let at = Point::new(ax, ay, 0.0);
                let (a, b) = (self.transform_point(&at), other.transform_point(&at));
                ((a.x - b.x).hypot(a.y - b.y), 0.0)
            }
            None => self.error_to(other),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_point_estimate_is_exact() {
        let truth = Pose2::new(0.3, -0.1, 2.2);
        let p = [[0.1f32, 0.0], [-0.05, 0.07], [0.02, -0.03]];
        let pairs: Vec<_> = p
            .iter()
            .map(|a| {
                let q = truth.transform_point(&Point::new(a[0], a[1], 0.0));
                (*a, [q.x, q.y])
            })
            .collect();
        for k in [2, 3] {
            let est = Pose2::from_pairs(&pairs[..k]).unwrap();
            let (d, dy) = est.error_to(&truth);
            assert!(d < 1e-5 && dy < 1e-5, "{est:?}");
        }
        assert!(Pose2::from_pairs(&pairs[..1]).is_none());
    }

    fn close(a: &Pose2, b: &Pose2) -> bool {
        let (d, dy) = a.error_to(b);
        d < 1e-5 && dy < 1e-5
    }

    #[test]
    fn compose_with_inverse_is_identity() {
        let p = Pose2::new(0.3, -0.2, 2.5);
        assert!(close(&p.compose(&p.inverse()), &Pose2::IDENTITY));
        assert!(close(&p.inverse().compose(&p), &Pose2::IDENTITY));
    }

    #[test]
    fn compose_matches_point_transforms() {
        let a = Pose2::new(0.3, -0.2, 2.5);
        let b = Pose2::new(-1.0, 0.5, -0.7);
        let q = Point::new(0.1, 0.2, 0.3);
        let via_compose = a.compose(&b).transform_point(&q);
        let step_by_step = a.transform_point(&b.transform_point(&q));
        assert!(via_compose.distance(&step_by_step) < 1e-6);
        let iso = a.to_isometry(0.0) * q.to_point3();
        assert!(Point::from(iso).distance(&a.transform_point(&q)) < 1e-6);
    }

    #[test]
    fn rotation_about_an_axis_keeps_the_axis_in_place() {
        let p = Pose2::new(0.2, -0.1, 0.7);
        let axis = [0.03, -0.02];
        let turned = p.rotated_about(axis, 1.1);
        let a = Point::new(axis[0], axis[1], 0.0);
        assert!(p.transform_point(&a).distance(&turned.transform_point(&a)) < 1e-6);
        assert!((wrap_angle(turned.yaw - p.yaw) - 1.1).abs() < 1e-6);
    }

    #[test]
    fn wrap_angle_range() {
        for a in [-10.0f32, -PI, 0.0, PI, 7.0, 3.0 * PI] {
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-6 && w <= PI + 1e-6, "{a} -> {w}");
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-4
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-4
            );
        }
    }
}
