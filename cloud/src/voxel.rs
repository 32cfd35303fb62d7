//! Voxel-grid downsampling: one point per occupied cube of a given edge length.

use rustc_hash::FxHashMap;

use crate::{floor_i32, Point};

/// What stands for the points of one voxel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VoxelMode {
    /// Their centroid (PCL's VoxelGrid): smooths noise, may lie off a curved surface.
    Centroid,
    /// The input point nearest that centroid: always an original sample, so it stays on the
    /// surface it came from.
    NearestToCentroid,
}

/// Marks a point that belongs to no voxel (it is not finite).
pub const NO_VOXEL: u32 = u32::MAX;

/// The occupied voxels of a cloud: each voxel's centroid and point count, and for each input
/// point the voxel it fell in. Voxels are numbered in the order they are first met, so the
/// grid is deterministic.
pub struct VoxelGrid {
    pub centroids: Vec<Point>,
    pub counts: Vec<u32>,
    /// Per input point: its voxel, or [`NO_VOXEL`].
    pub voxel_of: Vec<u32>,
}

impl VoxelGrid {
    pub fn new(points: &[Point], leaf: f32) -> Self {
        assert!(
            leaf > 0.0 && leaf.is_finite(),
            "voxel leaf must be positive, got {leaf}"
        );
        let inv = 1.0 / leaf;
        // Fx hashing: integer keys, no adversary; SipHash would cost more than the rest.
        let mut slot_of: FxHashMap<(i32, i32, i32), u32> = FxHashMap::default();
        slot_of.reserve(points.len() / 4);
        let mut sums: Vec<[f64; 3]> = Vec::new();
        let mut counts: Vec<u32> = Vec::new();
        let mut voxel_of = Vec::with_capacity(points.len());
        for p in points {
            if !p.is_finite() {
                voxel_of.push(NO_VOXEL);
                continue;
            }
            let key = (
                floor_i32(p.x * inv),
                floor_i32(p.y * inv),
                floor_i32(p.z * inv),
            );
            let slot = *slot_of.entry(key).or_insert_with(|| {
                sums.push([0.0; 3]);
                counts.push(0);
                (sums.len() - 1) as u32
            });
            let s = &mut sums[slot as usize];
            s[0] += p.x as f64;
            s[1] += p.y as f64;
            s[2] += p.z as f64;
            counts[slot as usize] += 1;
            voxel_of.push(slot);
        }
        let centroids = sums
            .iter()
            .zip(&counts)
            .map(|(s, &n)| {
                let n = n as f64;
                Point::new((s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32)
            })
            .collect();
        Self {
            centroids,
            counts,
            voxel_of,
        }
    }

    pub fn len(&self) -> usize {
        self.centroids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.centroids.is_empty()
    }
}

/// Downsamples to one point per voxel of edge `leaf` metres. Non-finite points are dropped.
/// The output order is the order in which voxels are first met in the input. Also returns, per
/// output point, the index of an input point in its voxel (the chosen point for
/// `NearestToCentroid`, the first one for `Centroid`).
pub fn voxel_downsample(points: &[Point], leaf: f32, mode: VoxelMode) -> (Vec<Point>, Vec<usize>) {
    let grid = VoxelGrid::new(points, leaf);
    // Per voxel: the representative index and, for NearestToCentroid, its squared distance.
    let mut best: Vec<(usize, f32)> = vec![(usize::MAX, f32::INFINITY); grid.len()];
    for (i, &v) in grid.voxel_of.iter().enumerate() {
        if v == NO_VOXEL {
            continue;
        }
        let slot = &mut best[v as usize];
        let d = match mode {
            VoxelMode::Centroid => 0.0,
            VoxelMode::NearestToCentroid => points[i].distance_squared(&grid.centroids[v as usize]),
        };
        // Strictly smaller: ties keep the first point, as Centroid mode does.
        if slot.0 == usize::MAX || d < slot.1 {
            *slot = (i, d);
        }
    }
    let index: Vec<usize> = best.iter().map(|b| b.0).collect();
    let out = match mode {
        VoxelMode::Centroid => grid.centroids,
        VoxelMode::NearestToCentroid => index.iter().map(|&i| points[i]).collect(),
    };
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
