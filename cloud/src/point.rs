//! The point type shared by every stage and every message, and small helpers over slices of it.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// A point in metres. `#[repr(C)]` so that a slice of points is the payload of a message as is.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

impl Point {
    pub const fn new(x: f32, y: f32, z: f32) -> Self {
        Self { x, y, z }
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    pub fn to_array(self) -> [f32; 3] {
        [self.x, self.y, self.z]
    }

    pub fn to_vector(self) -> Vector3<f32> {
        Vector3::new(self.x, self.y, self.z)
    }

    pub fn to_point3(self) -> Point3<f32> {
        Point3::new(self.x, self.y, self.z)
    }

    pub fn distance_squared(&self, other: &Point) -> f32 {
        (self.to_vector() - other.to_vector()).norm_squared()
    }

    pub fn distance(&self, other: &Point) -> f32 {
        self.distance_squared(other).sqrt()
    }
}

impl From<Vector3<f32>> for Point {
    fn from(v: Vector3<f32>) -> Self {
        Self::new(v.x, v.y, v.z)
    }
}

impl From<Point3<f32>> for Point {
    fn from(p: Point3<f32>) -> Self {
        Self::new(p.x, p.y, p.z)
    }
}

impl From<[f32; 3]> for Point {
    fn from(a: [f32; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
}

/// Mean of the points, accumulated in f64 so that large clouds do not lose precision.
/// `None` for an empty slice.
pub fn centroid(points: &[Point]) -> Option<Point> {
    if points.is_empty() {
        return None;
    }
    let mut sum = Vector3::<f64>::zeros();
    for p in points {
        sum += Vector3::new(p.x as f64, p.y as f64, p.z as f64);
    }
    let mean = sum / points.len() as f64;
    Some(Point::new(mean.x as f32, mean.y as f32, mean.z as f32))
}

/// Axis-aligned bounds (min, max) of the finite points; `None` when there is none.
pub fn bounds(points: &[Point]) -> Option<(Point, Point)> {
    let mut finite = points.iter().filter(|p| p.is_finite());
    let first = *finite.next()?;
    Some(finite.fold((first, first), |(lo, hi), p| {
        (
            Point::new(lo.x.min(p.x), lo.y.min(p.y), lo.z.min(p.z)),
            Point::new(hi.x.max(p.x), hi.y.max(p.y), hi.z.max(p.z)),
        )
    }))
}

/// `v.floor() as i32`, without the libm call that `floor` is on a baseline x86-64 target (no
/// SSE4.1): the same value for every `f32`, saturating, NaN to 0. A voxel or cell key per point
/// is most of what some passes do.
#[inline]
pub fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    // Truncation rounds toward zero: one too high for a negative value with a fraction.
    t.saturating_sub(((t as f32) > v) as i32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_is_three_packed_floats() {
        assert_eq!(std::mem::size_of::<Point>(), 12);
        assert_eq!(std::mem::align_of::<Point>(), 4);
    }

    #[test]
    fn floor_i32_is_floor_cast_for_every_kind_of_float() {
        let edges = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            -1e-30,
            1.0,
            -1.0,
            -1.5,
            2147483520.0,
            2147483648.0,
            -2147483648.0,
            -2147483904.0,
            3e9,
            -3e9,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
        ];
        // Every 4099th bit pattern besides: both signs, every exponent, subnormals, NaNs.
        let spread = (0..u32::MAX / 4099).map(|k| f32::from_bits(k * 4099));
        for v in edges.into_iter().chain(spread) {
            assert_eq!(floor_i32(v), v.floor() as i32, "{v:e} ({:#x})", v.to_bits());
        }
    }

    #[test]
    fn centroid_and_bounds() {
        let pts = [Point::new(0.0, 0.0, 0.0), Point::new(2.0, 4.0, -2.0)];
        assert_eq!(centroid(&pts), Some(Point::new(1.0, 2.0, -1.0)));
        let (lo, hi) = bounds(&pts).unwrap();
        assert_eq!(lo, Point::new(0.0, 0.0, -2.0));
        assert_eq!(hi, Point::new(2.0, 4.0, 0.0));
        assert_eq!(centroid(&[]), None);
        assert_eq!(bounds(&[Point::new(f32::NAN, 0.0, 0.0)]), None);
    }
}
