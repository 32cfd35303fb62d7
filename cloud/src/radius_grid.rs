//! Which points, or whether some point, lie within a fixed radius of a query, exactly, in a few
//! memory reads: the points bucketed in a dense grid of cells at least one radius across, so
//! that a query looks at its own cell and the 26 around it (and, asked whether any is, stops at
//! the first point near enough).

use crate::{bounds, Point};

/// Past this many cells the cell grows (still exact: a cell only needs to be as wide as the
/// radius): memory stays bounded (4 bytes a cell) for points spread far apart.
const MAX_CELLS: usize = 1 << 22;

/// A fixed point set and radius; built in one counting sort, for a set queried many times.
pub struct RadiusGrid {
    radius2: f32,
    origin: Point,
    inv_cell: f32,
    dims: [usize; 3],
    /// `points[starts[c]..starts[c + 1]]` lie in cell c (x fastest).
    starts: Vec<u32>,
    points: Vec<Point>,
    /// Each of `points`' index in the slice the grid was built from.
    index: Vec<u32>,
}

impl RadiusGrid {
    /// The finite ones of `points`, for queries of `radius` (m); an empty grid answers false.
    pub fn new(points: &[Point], radius: f32) -> Self {
        let (finite, original): (Vec<Point>, Vec<u32>) = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.is_finite())
            .map(|(i, p)| (*p, i as u32))
            .unzip();
        let radius = if radius.is_finite() {
            radius.max(0.0)
        } else {
            0.0
        };
        let Some((lo, hi)) = bounds(&finite) else {
            return Self {
                radius2: radius * radius,
                origin: Point::new(0.0, 0.0, 0.0),
                inv_cell: 0.0,
                dims: [0; 3],
                starts: Vec::new(),
                points: Vec::new(),
                index: Vec::new(),
            };
        };
        let extent = [hi.x - lo.x, hi.y - lo.y, hi.z - lo.z];
        let volume: f64 = extent.iter().map(|&e| f64::from(e).max(1e-9)).product();
        let mut cell = radius
            .max((volume / MAX_CELLS as f64).cbrt() as f32)
            .max(1e-6);
        let dims_of = |cell: f32| extent.map(|e| (e / cell).floor() as usize + 1);
        // Each axis's rounding up can take the count past the bound: grow until it fits.
        while dims_of(cell).iter().product::<usize>() > MAX_CELLS {
            cell *= 1.25;
        }
        let dims = dims_of(cell);
        let cells = dims[0] * dims[1] * dims[2];
        let inv_cell = 1.0 / cell;
        // The same arithmetic as a query's, so that a point and a query within one cell of
        // each other never land two cells apart.
        let index = |p: &Point| {
            let at = |v: f32, o: f32, n: usize| (((v - o) * inv_cell).floor() as usize).min(n - 1);
            at(p.x, lo.x, dims[0])
                + dims[0] * (at(p.y, lo.y, dims[1]) + dims[1] * at(p.z, lo.z, dims[2]))
        };
        let mut starts = vec![0u32; cells + 1];
        let keys: Vec<usize> = finite.iter().map(index).collect();
        for &k in &keys {
            starts[k + 1] += 1;
        }
        for c in 0..cells {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut sorted = vec![Point::new(0.0, 0.0, 0.0); finite.len()];
        let mut index = vec![0u32; finite.len()];
        for ((p, &k), &i) in finite.iter().zip(&keys).zip(&original) {
            sorted[fill[k] as usize] = *p;
            index[fill[k] as usize] = i;
            fill[k] += 1;
        }
        Self {
            radius2: radius * radius,
            origin: lo,
            inv_cell,
            dims,
            starts,
            points: sorted,
            index,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Whether some point lies within the radius of `q` (inclusive).
    pub fn any_within(&self, q: &Point) -> bool {
        self.visit_within(q, |_, _| true)
    }

    /// The index (in the slice the grid was built from) of every point within the radius of
    /// `q` (inclusive), in increasing order.
    pub fn within(&self, q: &Point) -> Vec<u32> {
        let mut out = Vec::new();
        self.for_each_within(q, |i| out.push(i));
        out.sort_unstable();
        out
    }

    /// Calls `visit` with the index of every point within the radius of `q` (inclusive), in
    /// the grid's order (by cell), without collecting them: for sums over a neighbourhood.
    pub fn for_each_within(&self, q: &Point, mut visit: impl FnMut(u32)) {
        self.visit_within(q, |i, _| {
            visit(i);
            false
        });
    }

    /// Calls `visit` with every point within the radius of `q` (inclusive), in the grid's order,
    /// read from the grid's own copy: a sum over a neighbourhood without a gather through the
    /// indices.
    pub fn for_each_point_within(&self, q: &Point, mut visit: impl FnMut(&Point)) {
        self.visit_within(q, |_, p| {
            visit(p);
            false
        });
    }

    /// Calls `found` with each point's index and the point within the radius of `q` until it
    /// returns true; whether it did. Generic, so that the caller's closure is inlined into the
    /// scan of the cells (a sum over neighbourhoods is most of what the grid serves).
    fn visit_within(&self, q: &Point, mut found: impl FnMut(u32, &Point) -> bool) -> bool {
        if self.points.is_empty() || !q.is_finite() {
            return false;
        }
        // The query's cell, which may lie one outside the grid (its neighbours inside).
        let cell_of = |v: f32, o: f32| ((v - o) * self.inv_cell).floor();
        let c = [
            cell_of(q.x, self.origin.x),
            cell_of(q.y, self.origin.y),
            cell_of(q.z, self.origin.z),
        ];
        let range = |c: f32, n: usize| -> Option<(usize, usize)> {
            let (lo, hi) = (c - 1.0, c + 1.0);
            if hi < 0.0 || lo > (n - 1) as f32 {
                return None;
            }
            Some((lo.max(0.0) as usize, (hi as usize).min(n - 1)))
        };
        let (Some(xs), Some(ys), Some(zs)) = (
            range(c[0], self.dims[0]),
            range(c[1], self.dims[1]),
            range(c[2], self.dims[2]),
        ) else {
            return false;
        };
        for z in zs.0..=zs.1 {
            for y in ys.0..=ys.1 {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (a, b) = (
                    self.starts[row + xs.0] as usize,
                    self.starts[row + xs.1 + 1] as usize,
                );
                for (p, &i) in self.points[a..b].iter().zip(&self.index[a..b]) {
                    if p.distance_squared(q) <= self.radius2 && found(i, p) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KdTree;

    /// Pseudo-random points in a box, without a crate: a fixed LCG.
    fn points(n: usize, seed: u64, scale: f32) -> Vec<Point> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * scale
        };
        (0..n).map(|_| Point::new(next(), next(), next())).collect()
    }

    #[test]
    fn agrees_with_the_tree_on_every_query() {
        let cloud = points(3000, 1, 0.3);
        let tree = KdTree::new(&cloud);
        for radius in [0.004, 0.01, 0.05] {
            let grid = RadiusGrid::new(&cloud, radius);
            // Queries inside and around the cloud's box.
            let queries: Vec<Point> = points(5000, 2, 0.5)
                .into_iter()
                .map(|q| Point::new(q.x - 0.1, q.y - 0.1, q.z - 0.1))
                .collect();
            let mut hits = 0;
            for q in &queries {
                let expected = tree.nearest_within(q, radius).is_some();
                assert_eq!(grid.any_within(q), expected, "{q:?} at radius {radius}");
                hits += usize::from(expected);
                let mut all: Vec<u32> = tree
                    .within(q, radius)
                    .into_iter()
                    .map(|i| i as u32)
                    .collect();
                all.sort_unstable();
                assert_eq!(grid.within(q), all, "{q:?} at radius {radius}");
                // The grid's own copies are the points those indices name, in the same order.
                let mut visited = Vec::new();
                grid.for_each_point_within(q, |p| visited.push(*p));
                let mut named = Vec::new();
                grid.for_each_within(q, |i| named.push(cloud[i as usize]));
                assert_eq!(visited, named, "{q:?} at radius {radius}");
            }
            // Both answers occur, so the agreement says something.
            assert!(hits > 0 && hits < queries.len(), "{hits} hits at {radius}");
        }
    }

    #[test]
    fn empty_far_and_non_finite_queries_answer_false() {
        assert!(!RadiusGrid::new(&[], 0.01).any_within(&Point::new(0.0, 0.0, 0.0)));
        let grid = RadiusGrid::new(
            &[Point::new(0.0, 0.0, 0.0), Point::new(f32::NAN, 0.0, 0.0)],
            0.01,
        );
        assert_eq!(grid.len(), 1);
        assert!(grid.any_within(&Point::new(0.005, 0.0, 0.0)));
        assert!(!grid.any_within(&Point::new(0.02, 0.0, 0.0)));
        assert!(!grid.any_within(&Point::new(f32::NAN, 0.0, 0.0)));
        assert!(!grid.any_within(&Point::new(1e30, -1e30, 0.0)));
    }

    #[test]
    fn points_far_apart_keep_the_grid_small_and_exact() {
        let cloud = vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1000.0, 1000.0, 1000.0),
        ];
        let grid = RadiusGrid::new(&cloud, 0.001);
        assert!(grid.starts.len() <= MAX_CELLS + 2);
        assert!(grid.any_within(&Point::new(1000.0, 1000.0, 1000.0005)));
        assert!(!grid.any_within(&Point::new(500.0, 500.0, 500.0)));
    }
}
