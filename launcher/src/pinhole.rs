//! A pinhole camera fitted to an organised cloud, whose every point knows its pixel: where
//! perceive draws outlines over the image, and where a composite puts a donor's points.

use cloud::Point;

/// u = fx·x/z + cx, v = fy·y/z + cy.
#[derive(Clone, Copy, Debug)]
pub struct Pinhole {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Pinhole {
    /// Least squares over every `stride`-th finite point in front of the camera of an image
    /// `width` wide; `None` for too few points (or none spread across the image).
    pub fn fit(points: &[Point], width: usize, stride: usize) -> Option<Self> {
        if width == 0 {
            return None;
        }
        let line = |axis: fn(&Point) -> f32, pixel: &dyn Fn(usize) -> f64| {
            let (mut n, mut sa, mut sb, mut saa, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let in_front = points
                .iter()
                .enumerate()
                .filter(|(_, p)| p.is_finite() && p.z > 0.0)
                .step_by(stride.max(1));
            for (i, p) in in_front {
                let a = f64::from(axis(p)) / f64::from(p.z);
                let b = pixel(i);
                n += 1.0;
                sa += a;
                sb += b;
                saa += a * a;
                sab += a * b;
            }
            let det = n * saa - sa * sa;
            (n > 100.0 && det.abs() > 1e-12).then(|| {
                let f = (n * sab - sa * sb) / det;
                (f, (sb - f * sa) / n)
            })
        };
        let (fx, cx) = line(|p| p.x, &|i| (i % width) as f64)?;
        let (fy, cy) = line(|p| p.y, &|i| (i / width) as f64)?;
        Some(Self { fx, fy, cx, cy })
    }

    /// The farthest any finite point lies from its own pixel (pixels): under half a pixel, the
    /// cloud is this camera's image.
    pub fn worst_residual(&self, points: &[Point], width: usize) -> f64 {
        points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.is_finite() && p.z > 0.0)
            .map(|(i, p)| {
                let (u, v) = self.project(p);
                (u - (i % width) as f64)
                    .abs()
                    .max((v - (i / width) as f64).abs())
            })
            .fold(0.0, f64::max)
    }

    /// Where `p` falls on the image plane (pixels, not rounded).
    pub fn project(&self, p: &Point) -> (f64, f64) {
        let z = f64::from(p.z);
        (
            self.fx * f64::from(p.x) / z + self.cx,
            self.fy * f64::from(p.y) / z + self.cy,
        )
    }

    /// The pixel of a point at least 5 cm in front of the camera.
    pub fn pixel(&self, p: &nalgebra::Point3<f32>) -> Option<(i32, i32)> {
        (p.z > 0.05).then(|| {
            let (u, v) = self.project(&Point::new(p.x, p.y, p.z));
            (u as i32, v as i32)
        })
    }
}
