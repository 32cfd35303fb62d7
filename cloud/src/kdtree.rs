//! A 3-D KD-tree over a point slice (kiddo's immutable tree), with distances in metres.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZeroUsize;

use crate::Point;

/// Nearest-neighbour and radius queries over a fixed set of points. Indices refer to the slice
/// the tree was built from. Distances returned are Euclidean (not squared).
pub struct KdTree {
    tree: Option<ImmutableKdTree<f32, 3>>,
    len: usize,
}

impl KdTree {
    /// Builds the tree. Non-finite points must be removed first: they would poison the splits.
    pub fn new(points: &[Point]) -> Self {
        let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        // An empty slice has no tree; every query then answers "nothing".
        let tree = if coords.is_empty() {
            None
        } else {
            ImmutableKdTree::new_from_slice(&coords).ok()
        };
        Self {
            tree,
            len: points.len(),
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Index of and distance to the nearest point.
    pub fn nearest(&self, q: &Point) -> Option<(usize, f32)> {
        let tree = self.tree.as_ref()?;
        let r = tree
            .query(&q.to_array())
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        Some((r.item as usize, r.distance.sqrt()))
    }

    /// The nearest point if one lies within `radius`. Much cheaper than [`nearest`](Self::nearest)
    /// for a query far from every point: the search never leaves the radius.
    pub fn nearest_within(&self, q: &Point, radius: f32) -> Option<(usize, f32)> {
        let tree = self.tree.as_ref()?;
        tree.query(&q.to_array())
            .nearest_n::<SquaredEuclidean<f32>>(NonZeroUsize::MIN)
            .within(radius * radius)
            .execute()
            .into_iter()
            .next()
            .map(|r| (r.item as usize, r.distance.sqrt()))
    }

    /// The `k` nearest points, nearest first.
    pub fn nearest_k(&self, q: &Point, k: usize) -> Vec<(usize, f32)> {
        let (Some(tree), Some(k)) = (self.tree.as_ref(), NonZeroUsize::new(k)) else {
            return Vec::new();
        };
        tree.query(&q.to_array())
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|r| (r.item as usize, r.distance.sqrt()))
            .collect()
    }

    /// Every point within `radius` (inclusive), in no particular order.
    pub fn within(&self, q: &Point, radius: f32) -> Vec<usize> {
        let Some(tree) = self.tree.as_ref() else {
            return Vec::new();
        };
        tree.query(&q.to_array())
            .within::<SquaredEuclidean<f32>>(radius * radius)
            .unsorted()
            .execute()
            .into_iter()
            .map(|r| r.item as usize)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<Point> {
        let mut v = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                v.push(Point::new(i as f32 * 0.1, j as f32 * 0.1, 0.0));
            }
        }
        v
    }

    #[test]
    fn queries_agree_with_brute_force() {
        let pts = grid();
        let tree = KdTree::new(&pts);
        let q = Point::new(0.33, 0.47, 0.05);
        let brute = pts
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.distance(&q).total_cmp(&b.1.distance(&q)))
            .unwrap();
        let (i, d) = tree.nearest(&q).unwrap();
        assert_eq!(i, brute.0);
        assert!((d - brute.1.distance(&q)).abs() < 1e-6);

        let mut within = tree.within(&q, 0.15);
        within.sort();
        let mut expect: Vec<usize> = (0..pts.len())
            .filter(|&k| pts[k].distance(&q) <= 0.15)
            .collect();
        expect.sort();
        assert_eq!(within, expect);

        assert_eq!(tree.nearest_within(&q, 0.2), Some((i, d)));
        assert_eq!(tree.nearest_within(&Point::new(5.0, 5.0, 5.0), 0.2), None);
        let k3 = tree.nearest_k(&q, 3);
        assert_eq!(k3.len(), 3);
        assert!(k3[0].1 <= k3[1].1 && k3[1].1 <= k3[2].1);
    }

    #[test]
    fn many_identical_points_and_empty() {
        let pts = vec![Point::new(1.0, 1.0, 1.0); 5000];
        let tree = KdTree::new(&pts);
        assert_eq!(tree.within(&Point::new(1.0, 1.0, 1.0), 0.01).len(), 5000);
        let empty = KdTree::new(&[]);
        assert!(empty.nearest(&Point::default()).is_none());
        assert!(empty.within(&Point::default(), 1.0).is_empty());
    }
}
