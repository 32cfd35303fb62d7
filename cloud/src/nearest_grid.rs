//! Nearest-point queries in near-constant time for a fixed point set that is queried very
//! often (a model's surface): grids of nodes over its bounds, each node holding its exact
//! nearest point — a fine grid close to the points (only its nodes within a band of them are
//! filled) and a coarse one out to where queries stop mattering.
//!
//! A query whose cell in some grid has all eight corners in the band returns the closest of the
//! corners' points, with its exact distance: the true nearest point whenever it is some
//! corner's nearest, which for nodes closer together than the points are is almost always, and
//! otherwise a point a little farther (never nearer). `tests::agrees_with_the_tree` measures
//! how often and by how much. Any other query is answered by a KD-tree, exactly.

use std::sync::OnceLock;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{bounds, KdTree, Point};

/// Past this many nodes a grid's cell grows: memory stays bounded (4 bytes a node) for any
/// model.
const MAX_NODES: usize = 1 << 23;

/// A node farther than the band from every point.
const NONE: u32 = u32::MAX;

/// The fine grid's band, in its cells; the coarse grid's cell, in the fine one's. Splatting
/// each point into the nodes of a ball of 6 cells' radius costs about 900 node updates; the
/// coarse grid is splatted 2 of its cells out and propagated from there.
const FINE_BAND_CELLS: f32 = 6.0;
const COARSE_CELL_FACTOR: f32 = 3.0;

/// Serialised without its tree (a cache holds the grids): the tree is built again on the first
/// query that needs it, which is rare (see the module's note).
#[derive(Serialize, Deserialize)]
#[serde(try_from = "Stored")]
pub struct NearestGrid {
    #[serde(with = "crate::bulk::points")]
    points: Vec<Point>,
    #[serde(skip)]
    tree: OnceLock<KdTree>,
    /// Finest first.
    levels: Vec<Level>,
    /// The points' bounds and the largest grid's margin: a query outside them grown by it is
    /// farther than it from every point.
    outer: Option<((Point, Point), f32)>,
}

/// Which nodes of a grid get their nearest point.
#[derive(Clone, Copy)]
enum Fill {
    /// Those within the grid's margin of some point, by splatting the points.
    Band,
    /// All: splatted out to two cells, then passed on from node to node (see
    /// [`Level::propagate`]). Each node's point is then near but not always exactly its nearest.
    Propagate,
}

/// One grid of nodes.
#[derive(Serialize, Deserialize)]
struct Level {
    origin: [f32; 3],
    cell: f32,
    inv_cell: f32,
    /// Nodes per axis, each at least 2.
    dims: [usize; 3],
    /// Per node (x fastest), its nearest point, or `NONE`.
    #[serde(with = "crate::bulk::u32s")]
    nodes: Vec<u32>,
}

impl NearestGrid {
    /// Grids for points sampled from a surface, answering queries up to `reach` from them:
    /// a fine grid with nodes as far apart as the points' median distance to their nearest
    /// neighbour (about half their spacing, for points placed at random) out to six of its
    /// cells, and a grid three times coarser out to `reach`. The fine grid is almost always
    /// exact whatever the sampling density; the coarse one is there for the far queries a wrong
    /// hypothesis asks, which would cost a KD-tree search each.
    pub fn for_surface(points: &[Point], reach: f32) -> Self {
        Self::for_surface_scaled(points, reach, 1.0)
    }

    /// [`NearestGrid::for_surface`] with the fine grid's nodes `scale` times farther apart:
    /// for densely sampled surfaces, whose fine grid would otherwise take tens of MiB. Memory
    /// falls with the cube of `scale` (down to a grid of a few nodes); a query's answer is then
    /// a little more often a point slightly farther than the nearest (measured in the tests).
    /// A `scale` that is not a positive number is taken as 1.
    pub fn for_surface_scaled(points: &[Point], reach: f32, scale: f32) -> Self {
        let scale = if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        };
        let tree = KdTree::new(points);
        let stride = (points.len() / 500).max(1);
        let mut gaps: Vec<f32> = points
            .iter()
            .step_by(stride)
            .filter_map(|p| tree.nearest_k(p, 2).get(1).map(|&(_, d)| d))
            .filter(|d| *d > 0.0)
            .collect();
        gaps.sort_by(f32::total_cmp);
        let Some(fine) = gaps.get(gaps.len() / 2).map(|g| g * scale) else {
            return Self::with_tree(points, tree, &[(Fill::Propagate, reach, 1e-3)]);
        };
        let fine_band = (FINE_BAND_CELLS * fine).min(reach);
        let mut levels = vec![(Fill::Band, fine_band, fine)];
        if reach > fine_band {
            levels.push((Fill::Propagate, reach, COARSE_CELL_FACTOR * fine));
        }
        Self::with_tree(points, tree, &levels)
    }

    /// One grid over `points`' bounds grown by `band`, nodes `cell` apart (more if that would
    /// exceed [`MAX_NODES`]).
    pub fn new(points: &[Point], band: f32, cell: f32) -> Self {
        Self::with_tree(points, KdTree::new(points), &[(Fill::Band, band, cell)])
    }

    /// Grids of these (fill, margin, cell), finest first.
    fn with_tree(points: &[Point], tree: KdTree, levels: &[(Fill, f32, f32)]) -> Self {
        let outer = bounds(points).map(|b| {
            let margin = levels.iter().map(|l| l.1.max(0.0)).fold(0.0, f32::max);
            (b, margin)
        });
        let levels = match outer {
            Some((bounds, _)) => levels
                .iter()
                .map(|&(fill, margin, cell)| {
                    Level::new(points, bounds, fill, margin.max(0.0), cell)
                })
                .collect(),
            None => Vec::new(),
        };
        Self {
            points: points.to_vec(),
            tree: OnceLock::from(tree),
            levels,
            outer,
        }
    }

    fn tree(&self) -> &KdTree {
        self.tree.get_or_init(|| KdTree::new(&self.points))
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Grid nodes over all levels (4 bytes each): what the grids cost in memory.
    pub fn node_count(&self) -> usize {
        self.levels.iter().map(|l| l.nodes.len()).sum()
    }

    /// Index of and distance to the nearest point (see the module's note on "nearest").
    pub fn nearest(&self, q: &Point) -> Option<(usize, f32)> {
        if !q.is_finite() {
            return None;
        }
        self.lookup_grids(q).or_else(|| self.tree().nearest(q))
    }

    /// The nearest point if it lies within `radius`.
    pub fn nearest_within(&self, q: &Point, radius: f32) -> Option<(usize, f32)> {
        if !q.is_finite() {
            return None;
        }
        if let Some(hit) = self.lookup_grids(q) {
            return Some(hit).filter(|&(_, d)| d <= radius);
        }
        match self.outer {
            Some(((lo, hi), margin)) if radius <= margin => {
                let gap = |v: f32, lo: f32, hi: f32| (lo - v).max(v - hi);
                let beyond = gap(q.x, lo.x, hi.x)
                    .max(gap(q.y, lo.y, hi.y))
                    .max(gap(q.z, lo.z, hi.z));
                if beyond > margin {
                    None
                } else {
                    self.tree().nearest_within(q, radius)
                }
            }
            _ => self.tree().nearest_within(q, radius),
        }
    }

    fn lookup_grids(&self, q: &Point) -> Option<(usize, f32)> {
        self.levels.iter().find_map(|l| l.lookup(&self.points, q))
    }
}

/// A grid as read back, checked before it answers a query: a node naming a point that is not
/// there, or a grid whose nodes do not fill its dimensions, would index out of bounds.
#[derive(Deserialize)]
struct Stored {
    #[serde(with = "crate::bulk::points")]
    points: Vec<Point>,
    levels: Vec<Level>,
    outer: Option<((Point, Point), f32)>,
}

impl TryFrom<Stored> for NearestGrid {
    type Error = String;

    fn try_from(s: Stored) -> Result<Self, String> {
        for (k, l) in s.levels.iter().enumerate() {
            let count = l.dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
            if count != Some(l.nodes.len()) || l.dims.iter().any(|&d| d < 2) {
                return Err(format!(
                    "grid {k}: {} nodes for dimensions {:?}",
                    l.nodes.len(),
                    l.dims
                ));
            }
            if !(l.cell.is_finite() && l.cell > 0.0 && l.inv_cell.is_finite()) {
                return Err(format!("grid {k}: cell {}", l.cell));
            }
            if let Some(bad) = l
                .nodes
                .iter()
                .find(|&&j| j != NONE && j as usize >= s.points.len())
            {
                return Err(format!(
                    "grid {k}: a node names point {bad} of {}",
                    s.points.len()
                ));
            }
        }
        Ok(Self {
            points: s.points,
            tree: OnceLock::new(),
            levels: s.levels,
            outer: s.outer,
        })
    }
}

impl Level {
    /// A grid over the points' bounds grown by `margin`.
    fn new(points: &[Point], (lo, hi): (Point, Point), fill: Fill, margin: f32, cell: f32) -> Self {
        let extent = [hi.x - lo.x, hi.y - lo.y, hi.z - lo.z].map(|e| e + 2.0 * margin);
        let count = |cell: f32| extent.map(|e| ((e / cell).ceil() as usize).saturating_add(2));
        let total = |dims: [usize; 3]| dims.iter().fold(1usize, |n, &d| n.saturating_mul(d));
        let mut cell = cell.max(1e-4);
        while total(count(cell)) > MAX_NODES {
            cell *= 1.25;
        }
        let mut level = Self {
            origin: [lo.x - margin, lo.y - margin, lo.z - margin],
            cell,
            inv_cell: 1.0 / cell,
            dims: count(cell),
            nodes: Vec::new(),
        };
        level.nodes = match fill {
            Fill::Band => level.splat(points, margin),
            Fill::Propagate => {
                let mut nodes = level.splat(points, 2.0 * level.cell);
                level.propagate(points, &mut nodes);
                nodes
            }
        };
        level
    }

    fn node(&self, x: usize, y: usize, z: usize) -> Point {
        Point::new(
            self.origin[0] + x as f32 * self.cell,
            self.origin[1] + y as f32 * self.cell,
            self.origin[2] + z as f32 * self.cell,
        )
    }

    /// Passes each node's point on to its neighbours when it is nearer to them than theirs: a
    /// sweep forward and one back over the 26-neighbourhood (vector propagation, Danielsson
    /// 1980). Nodes without a point get one; the others may get a nearer one.
    fn propagate(&self, points: &[Point], nodes: &mut [u32]) {
        let [nx, ny, nz] = self.dims;
        let index = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
        let mut dist: Vec<f32> = (0..nodes.len())
            .map(|k| match nodes[k] {
                NONE => f32::INFINITY,
                j => points[j as usize].distance_squared(&self.node(
                    k % nx,
                    (k / nx) % ny,
                    k / (nx * ny),
                )),
            })
            .collect();
        // The 13 neighbours before a node in raster order; the sweep back takes their mirrors.
        let mut before = Vec::new();
        for dz in -1i64..=0 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dz < 0 || (dz == 0 && dy < 0) || (dz == 0 && dy == 0 && dx < 0) {
                        before.push([dx, dy, dz]);
                    }
                }
            }
        }
        let dims = [nx as i64, ny as i64, nz as i64];
        let mut visit = |x: usize, y: usize, z: usize, sign: i64| {
            let k = index(x, y, z);
            let at = self.node(x, y, z);
            for o in &before {
                let n = [
                    x as i64 + sign * o[0],
                    y as i64 + sign * o[1],
                    z as i64 + sign * o[2],
                ];
                if (0..3).any(|a| n[a] < 0 || n[a] >= dims[a]) {
                    continue;
                }
                let j = nodes[index(n[0] as usize, n[1] as usize, n[2] as usize)];
                if j == NONE {
                    continue;
                }
                let d = points[j as usize].distance_squared(&at);
                if d < dist[k] || (d == dist[k] && j < nodes[k]) {
                    dist[k] = d;
                    nodes[k] = j;
                }
            }
        };
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    visit(x, y, z, 1);
                }
            }
        }
        for z in (0..nz).rev() {
            for y in (0..ny).rev() {
                for x in (0..nx).rev() {
                    visit(x, y, z, -1);
                }
            }
        }
    }

    /// Every node within `band` of some point gets its nearest: each layer of nodes (in
    /// parallel) looks at the points within `band` of its plane, and each of those at the
    /// layer's nodes within `band` of it. Exact, and the same for any number of threads.
    fn splat(&self, points: &[Point], band: f32) -> Vec<u32> {
        let [nx, ny, nz] = self.dims;
        let mut by_z: Vec<u32> = (0..points.len() as u32)
            .filter(|&i| points[i as usize].is_finite())
            .collect();
        by_z.sort_by(|&a, &b| points[a as usize].z.total_cmp(&points[b as usize].z));
        let band2 = band * band;
        let reach = |v: f32, axis: usize, n: usize| {
            let f = (v - self.origin[axis]) / self.cell;
            let r = band / self.cell;
            let lo = (f - r).ceil().max(0.0) as usize;
            let hi = ((f + r).floor().max(0.0) as usize).min(n - 1);
            lo..=hi
        };
        let mut nodes = vec![NONE; nx * ny * nz];
        nodes
            .par_chunks_mut(nx * ny)
            .enumerate()
            .for_each(|(k, layer)| {
                let z = self.origin[2] + k as f32 * self.cell;
                let first = by_z.partition_point(|&i| points[i as usize].z < z - band);
                let mut dist = vec![f32::INFINITY; layer.len()];
                for &i in by_z[first..]
                    .iter()
                    .take_while(|&&i| points[i as usize].z <= z + band)
                {
                    let p = points[i as usize];
                    let dz2 = (p.z - z) * (p.z - z);
                    for y in reach(p.y, 1, ny) {
                        let ry = self.origin[1] + y as f32 * self.cell;
                        let dyz2 = dz2 + (p.y - ry) * (p.y - ry);
                        if dyz2 > band2 {
                            continue;
                        }
                        for x in reach(p.x, 0, nx) {
                            let rx = self.origin[0] + x as f32 * self.cell;
                            let d = dyz2 + (p.x - rx) * (p.x - rx);
                            let n = x + nx * y;
                            // The lower index among equals: points come in z order here.
                            if d <= band2 && (d < dist[n] || (d == dist[n] && i < layer[n])) {
                                dist[n] = d;
                                layer[n] = i;
                            }
                        }
                    }
                }
            });
        nodes
    }

    /// The closest of the points the corners of `q`'s cell hold, if `q` is inside the grid
    /// and all eight corners are in the band.
    fn lookup(&self, points: &[Point], q: &Point) -> Option<(usize, f32)> {
        let base = self.cell_of(q)?;
        let [nx, ny, _] = self.dims;
        let mut best = (NONE, f32::INFINITY);
        for dz in [0, nx * ny] {
            for dy in [0, nx] {
                for dx in [0, 1] {
                    let j = self.nodes[base + dz + dy + dx];
                    if j == NONE {
                        return None;
                    }
                    // Neighbouring corners mostly hold the same point: its distance is the
                    // best's already, and would change nothing.
                    if j == best.0 {
                        continue;
                    }
                    let d = points[j as usize].distance_squared(q);
                    // The lower index among equals: the same answer whatever the order.
                    if d < best.1 || (d == best.1 && j < best.0) {
                        best = (j, d);
                    }
                }
            }
        }
        Some((best.0 as usize, best.1.sqrt()))
    }

    /// The index of the cell's lowest node, when `q` is inside the grid.
    fn cell_of(&self, q: &Point) -> Option<usize> {
        let mut index = 0;
        let mut stride = 1;
        for (axis, v) in [q.x, q.y, q.z].into_iter().enumerate() {
            let f = (v - self.origin[axis]) * self.inv_cell;
            // Also false for NaN.
            if !(f >= 0.0 && f < (self.dims[axis] - 1) as f32) {
                return None;
            }
            index += (f as usize).min(self.dims[axis] - 2) * stride;
            stride *= self.dims[axis];
        }
        Some(index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Points on a bumpy half-sphere shell and a disc, 5 mm apart on average, randomly placed
    /// (as a model's surface samples are).
    fn surface(rng: &mut ChaCha8Rng) -> Vec<Point> {
        let mut v = Vec::new();
        for _ in 0..6000 {
            let (a, b): (f32, f32) = (
                rng.random_range(0.0..std::f32::consts::TAU),
                rng.random_range(0.0..std::f32::consts::FRAC_PI_2),
            );
            let r = 0.1 + 0.01 * (5.0 * a).sin();
            v.push(Point::new(
                r * b.cos() * a.cos(),
                r * b.cos() * a.sin(),
                r * b.sin(),
            ));
        }
        for _ in 0..2000 {
            let (a, r): (f32, f32) = (
                rng.random_range(0.0..std::f32::consts::TAU),
                rng.random_range(0.0f32..1.0),
            );
            let r = 0.1 * r.sqrt();
            v.push(Point::new(r * a.cos(), r * a.sin(), 0.0));
        }
        v
    }

    /// Per kind of query, [near the surface (where a good fit's points are), out to the
    /// reach and beyond]: (queries, exact, worst excess, mean excess) of the grid built with
    /// `scale` against the KD-tree, over 20 000 random queries.
    fn agreement(scale: f32) -> [(usize, usize, f32, f64); 2] {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let points = surface(&mut rng);
        let tree = KdTree::new(&points);
        let grid = NearestGrid::for_surface_scaled(&points, 0.05, scale);
        let fine_band = FINE_BAND_CELLS * grid.levels[0].cell;
        let mut stats = [(0usize, 0usize, 0.0f32, 0.0f64); 2];
        for _ in 0..20_000 {
            let p = points[rng.random_range(0..points.len())];
            let s = if rng.random_bool(0.7) { 0.005 } else { 0.08 };
            let q = Point::new(
                p.x + rng.random_range(-s..s),
                p.y + rng.random_range(-s..s),
                p.z + rng.random_range(-s..s),
            );
            let (ti, td) = tree.nearest(&q).unwrap();
            let (gi, gd) = grid.nearest(&q).unwrap();
            assert!(
                (gd - points[gi].distance(&q)).abs() < 1e-6,
                "its own distance"
            );
            assert!(gd >= td - 1e-6, "never nearer than the nearest");
            let st = &mut stats[(td > fine_band) as usize];
            st.0 += 1;
            st.1 += (gi == ti || gd == td) as usize;
            st.2 = st.2.max(gd - td);
            st.3 += (gd - td) as f64;
        }
        for (name, st) in ["near", "far"].iter().zip(&mut stats) {
            st.3 /= st.0.max(1) as f64;
            println!(
                "scale {scale}, {name}: exact {}/{}, mean excess {:.4} mm, worst {:.3} mm",
                st.1,
                st.0,
                st.3 * 1e3,
                st.2 * 1e3
            );
        }
        stats
    }

    /// Checks one kind of query's agreement: the share exact, the mean and worst excess (m).
    fn check(name: &str, (n, exact, worst, mean): (usize, usize, f32, f64), bars: (f64, f64, f32)) {
        assert!(
            n > 1000 && exact as f64 >= bars.0 * n as f64,
            "{name}: exact in {exact} of {n}"
        );
        assert!(mean < bars.1, "{name}: mean excess {mean}");
        assert!(worst < bars.2, "{name}: worst excess {worst}");
    }

    #[test]
    fn agrees_with_the_tree() {
        let [near, far] = agreement(1.0);
        // Near: almost always exact, off by a hundredth of a millimetre on average.
        check("near", near, (0.98, 1e-5, 0.002));
        // Far (a wrong hypothesis's points, capped at a few cm): within a millimetre or two.
        check("far", far, (0.6, 1e-4, 0.003));
    }

    #[test]
    fn a_coarser_grid_still_agrees_closely() {
        // Measured: near exact in 91 %, mean excess 0.03 mm, worst 2.3 mm; far exact in 48 %,
        // mean excess 0.12 mm, worst 1.3 mm. Far below the sensor's noise on average.
        let [near, far] = agreement(2.0);
        check("near", near, (0.88, 5e-5, 0.003));
        check("far", far, (0.4, 2e-4, 0.003));
    }

    #[test]
    fn outside_the_grid_and_degenerate_input() {
        let points = vec![Point::new(0.0, 0.0, 0.0), Point::new(0.01, 0.0, 0.0)];
        let grid = NearestGrid::new(&points, 0.01, 0.005);
        assert_eq!(
            grid.nearest(&Point::new(1.0, 0.0, 0.0)).map(|r| r.0),
            Some(1)
        );
        assert_eq!(grid.nearest_within(&Point::new(1.0, 0.0, 0.0), 0.5), None);
        assert_eq!(
            grid.nearest(&Point::new(0.002, 0.0, 0.0)).map(|r| r.0),
            Some(0)
        );
        assert_eq!(
            grid.nearest(&Point::new(f32::NAN, 0.0, 0.0)).map(|r| r.0),
            None
        );
        let empty = NearestGrid::new(&[], 0.05, 0.005);
        assert!(empty.nearest(&Point::default()).is_none());
        assert!(empty.nearest_within(&Point::default(), 1.0).is_none());
        // One point: a grid of one point's bounds still answers.
        let one = NearestGrid::new(&[Point::new(1.0, 2.0, 3.0)], 0.0, 0.005);
        assert_eq!(
            one.nearest(&Point::new(1.0, 2.0, 3.001)).map(|r| r.0),
            Some(0)
        );
    }

    #[test]
    fn a_huge_extent_keeps_the_node_count_bounded() {
        let points = vec![Point::new(0.0, 0.0, 0.0), Point::new(50.0, 50.0, 50.0)];
        let grid = NearestGrid::new(&points, 0.05, 0.001);
        assert!(grid.levels[0].nodes.len() <= MAX_NODES);
        assert_eq!(
            grid.nearest(&Point::new(49.0, 49.0, 49.0)).map(|r| r.0),
            Some(1)
        );
    }
}
