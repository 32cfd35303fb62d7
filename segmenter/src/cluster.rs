//! Euclidean clustering of voxel centroids over a KD-tree: connected components of the graph
//! that links centroids closer than the tolerance.

use cloud::{KdTree, Point};
use rayon::prelude::*;

/// Components of at least `min_size` members, each a sorted list of indices into `points`.
/// Components are ordered by their smallest member, so the result does not depend on threads.
pub fn euclidean_clusters(points: &[Point], tolerance: f32, min_size: usize) -> Vec<Vec<u32>> {
    let tree = KdTree::new(points);
    let neighbours: Vec<Vec<usize>> = points
        .par_iter()
        .map(|p| tree.within(p, tolerance))
        .collect();
    let mut parent: Vec<u32> = (0..points.len() as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    for (i, ns) in neighbours.iter().enumerate() {
        for &j in ns {
            let (a, b) = (root(&mut parent, i as u32), root(&mut parent, j as u32));
            if a != b {
                // The smaller index becomes the root: components are named by their first member.
                let (lo, hi) = (a.min(b), a.max(b));
                parent[hi as usize] = lo;
            }
        }
    }
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); points.len()];
    for i in 0..points.len() as u32 {
        let r = root(&mut parent, i);
        members[r as usize].push(i);
    }
    members
        .into_iter()
        .filter(|m| m.len() >= min_size.max(1))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_blobs_and_noise() {
        let mut pts = Vec::new();
        for i in 0..30 {
            pts.push(Point::new(i as f32 * 0.005, 0.0, 0.0));
            pts.push(Point::new(1.0 + i as f32 * 0.005, 0.0, 0.0));
        }
        pts.push(Point::new(0.5, 0.5, 0.5));
        let c = euclidean_clusters(&pts, 0.01, 5);
        assert_eq!(c.len(), 2);
        assert!(c.iter().all(|m| m.len() == 30));
        assert_eq!(c[0][0], 0);
        assert!(c[0].iter().all(|&i| pts[i as usize].x < 0.5));
    }
}
