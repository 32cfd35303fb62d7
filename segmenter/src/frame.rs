//! The table frame of a cloud in the sensor frame: the dominant plane, z up on the sensor's side.
//!
//! A real camera's cloud comes in its own frame (PCL's convention: z forward, y down), and often
//! nobody knows where the camera stood. The segmenter wants z up with the table below the
//! objects, so without a camera pose the largest plane in view defines the frame: its normal,
//! turned towards the sensor, is z; the origin is the plane's inliers' centroid projected onto
//! it (the table top is z = 0); x points from there to the point under the sensor, so the sensor
//! stands at angle 0 of the base circle, as the simulated robot does at its start.

use cloud::normals::plane_normal;
use cloud::Point;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::ransac::count_beating;
use crate::SegmentError;

/// How the dominant plane is searched.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameParams {
    /// Points drawn evenly through the cloud for the RANSAC: as for the table.
    pub samples: usize,
    /// RANSAC draws: with the table holding ≥ 25 % of a frame (OSD's hold 40–80 %), 300 draws
    /// of 3 all miss it with probability (1 − 0.25³)³⁰⁰ ≈ 0.9 %; most frames need far fewer.
    pub iterations: usize,
    /// Inlier band (m): a Kinect's noise at 1.5 m is σ ≈ 4 mm along the ray.
    pub threshold: f32,
    /// Least share of the sampled points on the plane; below it there is no table to speak of.
    pub min_share: f32,
    pub seed: u64,
}

impl Default for FrameParams {
    fn default() -> Self {
        Self {
            samples: 3000,
            iterations: 300,
            threshold: 0.01,
            min_share: 0.1,
            seed: 0,
        }
    }
}

/// The transform from the sensor frame to the table frame of the dominant plane (see the module
/// doc), with the plane's share of the sampled points.
pub fn table_frame(
    points: &[Point],
    params: &FrameParams,
) -> Result<(Isometry3<f32>, f32), SegmentError> {
    let finite = points.iter().filter(|p| p.is_finite()).count();
    if points.is_empty() {
        return Err(SegmentError::EmptyScan);
    }
    if finite == 0 {
        return Err(SegmentError::NoFinitePoints(points.len()));
    }
    let samples = crate::finite_samples(points, finite, params.samples);
    let no_plane = |inliers: usize| SegmentError::NoTable {
        inliers,
        samples: samples.len(),
    };
    if samples.len() < 3 {
        return Err(no_plane(0));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut best: Option<(Vector3<f32>, f32, usize)> = None;
    for _ in 0..params.iterations {
        let mut pick = || samples[rng.random_range(0..samples.len())].to_vector();
        let (a, b, c) = (pick(), pick(), pick());
        let Some(n) = (b - a).cross(&(c - a)).try_normalize(1e-9) else {
            continue;
        };
        let d = -n.dot(&a);
        let Some(inliers) = count_beating(samples.len(), best.map(|(_, _, m)| m), |i| {
            (n.dot(&samples[i].to_vector()) + d).abs() <= params.threshold
        }) else {
            continue;
        };
        best = Some((n, d, inliers));
    }
    let (n, d, count) = best.ok_or_else(|| no_plane(0))?;
    let share = count as f32 / samples.len() as f32;
    if share < params.min_share {
        return Err(no_plane(count));
    }
    // Least squares on the inliers, then the normal turned towards the sensor (the origin).
    let inliers: Vec<usize> = (0..samples.len())
        .filter(|&i| (n.dot(&samples[i].to_vector()) + d).abs() <= params.threshold)
        .collect();
    let inlier_points: Vec<Point> = inliers.iter().map(|&i| samples[i]).collect();
    let centre = cloud::centroid(&inlier_points)
        .ok_or_else(|| no_plane(0))?
        .to_vector();
    let mut z = plane_normal(&samples, &inliers).unwrap_or(n);
    if z.dot(&-centre) < 0.0 {
        z = -z;
    }
    // x: from the centre towards the sensor's foot on the plane; the sensor's own x when it
    // looks straight down.
    let to_sensor = -centre;
    let along = to_sensor - z * z.dot(&to_sensor);
    let x = along
        .try_normalize(1e-3)
        .or_else(|| {
            let sx = Vector3::x();
            (sx - z * z.dot(&sx)).try_normalize(1e-3)
        })
        .unwrap_or_else(|| z.cross(&Vector3::y()).normalize());
    let y = z.cross(&x);
    // Rows are the table axes in sensor coordinates: p_table = R (p_sensor − centre).
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
        x.transpose(),
        y.transpose(),
        z.transpose(),
    ]));
    let rotation = UnitQuaternion::from_rotation_matrix(&rotation);
    let translation = Translation3::from(-(rotation * centre));
    Ok((Isometry3::from_parts(translation, rotation), share))
}

/// `iso` applied to every point; non-finite points stay non-finite (organised clouds keep
/// their holes).
pub fn transform_points(points: &[Point], iso: &Isometry3<f32>) -> Vec<Point> {
    points
        .iter()
        .map(|p| {
            if p.is_finite() {
                Point::from(
                    iso.transform_point(&nalgebra::Point3::from(p.to_vector()))
                        .coords,
                )
            } else {
                *p
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tilted_table_seen_from_a_camera_becomes_z_up() {
        // A camera 1 m above a table, looking along +y and 45° down, in PCL's frame (x right,
        // y down, z forward): a grid of table points and a box standing on it.
        let (c, s) = (
            std::f32::consts::FRAC_1_SQRT_2,
            std::f32::consts::FRAC_1_SQRT_2,
        );
        let forward = Vector3::new(0.0, c, -s);
        let down = Vector3::new(0.0, -s, -c);
        let right = down.cross(&forward);
        let camera = Vector3::new(0.0, 0.0, 1.0);
        let mut world = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                world.push(Vector3::new(
                    i as f32 * 0.01 - 0.3,
                    j as f32 * 0.01 + 0.7,
                    0.0,
                ));
            }
        }
        for i in 0..10 {
            for k in 0..10 {
                world.push(Vector3::new(i as f32 * 0.01, 0.9, k as f32 * 0.01 + 0.005));
            }
        }
        let sensor: Vec<Point> = world
            .iter()
            .map(|w| {
                let rel = w - camera;
                Point::new(rel.dot(&right), rel.dot(&down), rel.dot(&forward))
            })
            .collect();
        let (iso, share) = table_frame(&sensor, &FrameParams::default()).unwrap();
        assert!(share > 0.9, "{share}");
        let table = transform_points(&sensor, &iso);
        // The table's points at z = 0, the box above it, the sensor above the table on +x.
        for p in &table[..3600] {
            assert!(p.z.abs() < 1e-3, "{p:?}");
        }
        assert!(table[3600..].iter().all(|p| p.z > 0.004));
        let cam = iso.transform_point(&nalgebra::Point3::origin());
        assert!((cam.z - 1.0).abs() < 1e-3, "{cam:?}");
        assert!(cam.x > 0.5 && cam.y.abs() < 1e-3, "{cam:?}");
    }

    #[test]
    fn no_plane_and_no_points_are_errors() {
        assert!(matches!(
            table_frame(&[Point::new(f32::NAN, 0.0, 0.0)], &FrameParams::default()),
            Err(SegmentError::NoFinitePoints(1))
        ));
        // Points scattered in a ball: no plane holds a tenth of them.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let ball: Vec<Point> = (0..5000)
            .map(|_| {
                Point::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect();
        assert!(matches!(
            table_frame(&ball, &FrameParams::default()),
            Err(SegmentError::NoTable { .. })
        ));
    }
}
