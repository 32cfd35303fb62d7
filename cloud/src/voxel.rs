//! Voxel-grid downsampling: one point per occupied cube of a given edge length.

use std::collections::HashMap;

use crate::Point;

/// What stands for the points of one voxel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VoxelMode {
    /// Their centroid (PCL's VoxelGrid): smooths noise, may lie off a curved surface.
    Centroid,
    /// The input point nearest that centroid: always an original sample, so it stays on the
    /// surface it came from.
    NearestToCentroid,
}

/// Downsamples to one point per voxel of edge `leaf` metres. Non-finite points are dropped.
/// The output order is the order in which voxels are first met in the input, so the result is
/// deterministic. Also returns, per output point, the index of an input point in its voxel
/// (the chosen point for `NearestToCentroid`, the first one for `Centroid`).
pub fn voxel_downsample(points: &[Point], leaf: f32, mode: VoxelMode) -> (Vec<Point>, Vec<usize>) {
    assert!(
        leaf > 0.0 && leaf.is_finite(),
        "voxel leaf must be positive, got {leaf}"
    );
    let inv = 1.0 / leaf;
    let mut slot_of: HashMap<(i32, i32, i32), usize> = HashMap::new();
    // Per voxel: sum in f64, count, member indices.
    let mut sums: Vec<([f64; 3], usize)> = Vec::new();
    let mut members: Vec<Vec<usize>> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if !p.is_finite() {
            continue;
        }
        let key = (
            (p.x * inv).floor() as i32,
            (p.y * inv).floor() as i32,
            (p.z * inv).floor() as i32,
        );
        let slot = *slot_of.entry(key).or_insert_with(|| {
            sums.push(([0.0; 3], 0));
            members.push(Vec::new());
            sums.len() - 1
        });
        let (s, n) = &mut sums[slot];
        s[0] += p.x as f64;
        s[1] += p.y as f64;
        s[2] += p.z as f64;
        *n += 1;
        members[slot].push(i);
    }
    let mut out = Vec::with_capacity(sums.len());
    let mut index = Vec::with_capacity(sums.len());
    for ((s, n), m) in sums.iter().zip(&members) {
        let c = Point::new(
            (s[0] / *n as f64) as f32,
            (s[1] / *n as f64) as f32,
            (s[2] / *n as f64) as f32,
        );
        match mode {
            VoxelMode::Centroid => {
                out.push(c);
                index.push(m[0]);
            }
            VoxelMode::NearestToCentroid => {
                let best = *m
                    .iter()
                    .min_by(|&&a, &&b| {
                        points[a]
                            .distance_squared(&c)
                            .total_cmp(&points[b].distance_squared(&c))
                    })
                    .expect("a voxel has at least one member");
                out.push(points[best]);
                index.push(best);
            }
        }
    }
    (out, index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_point_per_voxel() {
        let mut pts = Vec::new();
        for i in 0..100 {
            let t = i as f32 * 0.001; // 0 … 0.099 along x: 10 voxels of 1 cm
            pts.push(Point::new(t, 0.0005, 0.0005));
        }
        pts.push(Point::new(f32::NAN, 0.0, 0.0));
        let (c, idx) = voxel_downsample(&pts, 0.01, VoxelMode::Centroid);
        assert_eq!(c.len(), 10);
        assert_eq!(idx.len(), 10);
        assert!((c[0].x - 0.0045).abs() < 1e-5);
        let (n, idx) = voxel_downsample(&pts, 0.01, VoxelMode::NearestToCentroid);
        assert_eq!(n.len(), 10);
        for (p, i) in n.iter().zip(&idx) {
            assert_eq!(*p, pts[*i]);
        }
    }
}
