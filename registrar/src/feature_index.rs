//! A template's features laid out for SAC-IA's look-ups: the k nearest by an exact search that
//! skips most candidates on a lower bound from their principal components.
//!
//! Brute force over a few thousand 33-bin histograms is what a KD-tree cannot beat in 33
//! dimensions (kiddo's took 40 % of a first registration), but most of it is wasted: the 24
//! nearest of 2,700 lie in the first percent. FPFH bins are strongly correlated (each group of
//! eleven sums to 100), so a few principal axes carry most of a histogram's spread. The
//! features are sorted along the first axis and kept, eight at a time, with their coordinates
//! on the first [`AXES`]. The distance along a subset of orthonormal axes never exceeds the whole
//! distance, so a candidate whose projected distance already exceeds the worst kept neighbour's
//! cannot be among the nearest; the scan goes outward from the query's place on the first axis
//! and stops in each direction once that axis alone rules everything beyond out. The survivors'
//! distances are computed in the original bins, exactly as a plain scan computes them, so the
//! neighbours are the same, to the bit.
//!
//! The projections are rounded (f32), so a candidate is only turned away when its bound exceeds
//! the worst kept by a margin far above that rounding ([`skip_above`]); a borderline one is
//! simply measured.

use std::cmp::Ordering;

use nalgebra::{SMatrix, SVector};

use crate::fpfh::{Fpfh, BINS, FPFH_LEN};

/// Principal axes whose coordinates are kept for the bound. Most of the pruning comes from the
/// first few: 4, 8 and 16 measured within noise of each other in `cargo bench -p tests --bench
/// first_view` (the look-ups 3.9–9.5 ms a view with any), 8 a little ahead.
pub const AXES: usize = 8;

const LANES: usize = 8;

/// Dimensions summed between two checks against the worst kept neighbour: one sub-histogram.
const PARTIAL_DIMS: usize = BINS;

/// Eight features: their bins dimension by dimension (`values[d][lane]`), their principal
/// coordinates (`coords[a][lane]`) and their indices in the template.
struct Block {
    values: [[f32; LANES]; FPFH_LEN],
    coords: [[f32; LANES]; AXES],
    index: [u32; LANES],
}

/// A template's features, sorted along their first principal axis in blocks of eight.
pub struct FeatureIndex {
    mean: [f64; FPFH_LEN],
    axes: [[f64; FPFH_LEN]; AXES],
    blocks: Vec<Block>,
    /// Each block's least and greatest coordinate on the first axis.
    spans: Vec<(f32, f32)>,
    /// Features laid out (the blocks' lanes past it are padding).
    len: usize,
}

impl FeatureIndex {
    pub fn new(features: &[Fpfh]) -> Self {
        let (mean, axes) = principal_axes(features);
        let project = |f: &Fpfh, a: usize| -> f32 { project(&mean, &axes[a], f) as f32 };
        // Sorted by the first coordinate; a feature that is not a number goes last (it is
        // never a neighbour, and its bound is never below anything).
        let first: Vec<f32> = features.iter().map(|f| project(f, 0)).collect();
        let mut order: Vec<u32> = (0..features.len() as u32).collect();
        order.sort_by(|&a, &b| {
            let (x, y) = (first[a as usize], first[b as usize]);
            match (x.is_nan(), y.is_nan()) {
                (false, false) => x.total_cmp(&y),
                (a_nan, b_nan) => a_nan.cmp(&b_nan),
            }
            .then(a.cmp(&b))
        });
        let mut blocks = Vec::with_capacity(order.len().div_ceil(LANES));
        let mut spans = Vec::with_capacity(blocks.capacity());
        for chunk in order.chunks(LANES) {
            // Padding lanes lie at no finite distance: never kept, never read back.
            let mut block = Block {
                values: [[f32::NAN; LANES]; FPFH_LEN],
                coords: [[f32::INFINITY; LANES]; AXES],
                index: [u32::MAX; LANES],
            };
            for (lane, &i) in chunk.iter().enumerate() {
                let f = &features[i as usize];
                for (d, v) in f.iter().enumerate() {
                    block.values[d][lane] = *v;
                }
                for a in 0..AXES {
                    block.coords[a][lane] = project(f, a);
                }
                block.index[lane] = i;
            }
            // A block with no finite coordinate (features that are not numbers) spans +∞, so
            // that the spans stay sorted.
            let firsts = chunk
                .iter()
                .map(|&i| first[i as usize])
                .filter(|c| !c.is_nan());
            let lo = firsts.clone().fold(f32::INFINITY, f32::min);
            spans.push((lo, firsts.fold(lo, f32::max)));
            blocks.push(block);
        }
        Self {
            mean,
            axes,
            blocks,
            spans,
            len: features.len(),
        }
    }

    /// Indices of the `k` features nearest `f` (squared Euclidean distance, nearest first, the
    /// lower index first among equals; a feature at no finite distance is none).
    pub fn nearest(&self, f: &Fpfh, k: usize) -> Vec<usize> {
        if k == 0 || self.blocks.is_empty() {
            return Vec::new();
        }
        let mut q = [0.0f32; AXES];
        for (a, c) in q.iter_mut().enumerate() {
            *c = project(&self.mean, &self.axes[a], f) as f32;
        }
        let mut best = Nearest::new(k);
        // Outward from the query's place on the first axis, both ways.
        let start = self.spans.partition_point(|&(_, hi)| hi < q[0]);
        let (mut up, mut down) = (start, start);
        let (mut up_open, mut down_open) = (true, start > 0);
        while up_open || down_open {
            if up_open {
                if up >= self.blocks.len() {
                    up_open = false;
                } else {
                    // Everything from here up lies at least this far along the first axis.
                    let gap = (self.spans[up].0 - q[0]).max(0.0);
                    if gap * gap > best.skip_above() {
                        up_open = false;
                    } else {
                        self.visit(up, f, &q, &mut best);
                        up += 1;
                    }
                }
            }
            if down_open {
                let b = down - 1;
                let gap = (q[0] - self.spans[b].1).max(0.0);
                if gap * gap > best.skip_above() {
                    down_open = false;
                } else {
                    self.visit(b, f, &q, &mut best);
                    down = b;
                    down_open = b > 0;
                }
            }
        }
        best.kept.into_iter().map(|(_, i)| i as usize).collect()
    }

    fn visit(&self, b: usize, f: &Fpfh, q: &[f32; AXES], best: &mut Nearest) {
        let block = &self.blocks[b];
        let skip = best.skip_above();
        // The bound, axis by axis; the block is left once no lane can be among the nearest.
        let mut bound = [0.0f32; LANES];
        for (coords, &c) in block.coords.iter().zip(q) {
            for (acc, &v) in bound.iter_mut().zip(coords) {
                let d = v - c;
                *acc += d * d;
            }
        }
        // A NaN bound (a feature or query that is not a number) is never above: measured.
        if bound.iter().all(|&d| d > skip) {
            return;
        }
        let worst = best.worst();
        let Some(acc) = block_distances(block, f, |a| a > worst) else {
            return;
        };
        let first = b * LANES;
        for (lane, &d) in acc.iter().enumerate().take(self.len.saturating_sub(first)) {
            // As kiddo: no neighbour at an infinite or undefined distance.
            if d.is_finite() {
                best.offer(d, block.index[lane]);
            }
        }
    }
}

/// The k nearest so far, sorted by (distance, index).
struct Nearest {
    k: usize,
    kept: Vec<(f32, u32)>,
}

impl Nearest {
    fn new(k: usize) -> Self {
        Self {
            k,
            kept: Vec::with_capacity(k + 1),
        }
    }

    /// The worst distance kept once k are; infinite before.
    fn worst(&self) -> f32 {
        if self.kept.len() == self.k {
            self.kept[self.k - 1].0
        } else {
            f32::INFINITY
        }
    }

    /// A bound above which a candidate is surely farther than the worst kept: (√worst + 10⁻³)²
    /// and a relative 10⁻⁴. The bound's rounding is about 10⁻⁵ in √ (coordinates of at most a
    /// few hundred, in f32), the exact distance's about 10⁻⁶ relative.
    fn skip_above(&self) -> f32 {
        let worst = self.worst();
        if !worst.is_finite() {
            return f32::INFINITY;
        }
        let r = worst.sqrt() * (1.0 + 1e-4) + 1e-3;
        r * r
    }

    fn offer(&mut self, d: f32, i: u32) {
        let before = |&(e, j): &(f32, u32)| e.total_cmp(&d).then(j.cmp(&i)) == Ordering::Less;
        // k kept and the worst of them before (d, i): not among the k nearest.
        if self.kept.len() == self.k && self.kept.last().is_some_and(before) {
            return;
        }
        let at = self.kept.partition_point(before);
        self.kept.insert(at, (d, i));
        self.kept.truncate(self.k);
    }
}

/// The squared distances of a block's eight features to `f`, dimension by dimension from the
/// first (as a KD-tree's leaf scan adds them); `None` as soon as every lane's partial sum is
/// `turned_away`. A partial sum of squares is never more than the whole (adding a
/// non-negative number never lowers a float), so a test that holds for the part holds for the
/// whole; a lane that is not a number is never turned away, and keeps the block.
fn block_distances(
    block: &Block,
    f: &Fpfh,
    turned_away: impl Fn(f32) -> bool,
) -> Option<[f32; LANES]> {
    let mut acc = [0.0f32; LANES];
    let parts = FPFH_LEN.div_ceil(PARTIAL_DIMS);
    for (part, (rows, qs)) in block
        .values
        .chunks(PARTIAL_DIMS)
        .zip(f.chunks(PARTIAL_DIMS))
        .enumerate()
    {
        for (row, q) in rows.iter().zip(qs) {
            for (a, v) in acc.iter_mut().zip(row) {
                let d = v - q;
                *a += d * d;
            }
        }
        if part + 1 < parts && acc.iter().all(|&a| turned_away(a)) {
            return None;
        }
    }
    Some(acc)
}

/// `(f − mean)·axis`, in f64.
fn project(mean: &[f64; FPFH_LEN], axis: &[f64; FPFH_LEN], f: &Fpfh) -> f64 {
    f.iter()
        .zip(mean)
        .zip(axis)
        .map(|((&v, m), a)| (v as f64 - m) * a)
        .sum()
}

/// The finite features' mean and their first [`AXES`] principal axes (unit, orthogonal,
/// by decreasing variance). Any orthonormal set gives an exact bound; these give a tight one.
fn principal_axes(features: &[Fpfh]) -> ([f64; FPFH_LEN], [[f64; FPFH_LEN]; AXES]) {
    let finite: Vec<&Fpfh> = features
        .iter()
        .filter(|f| f.iter().all(|v| v.is_finite()))
        .collect();
    let mut mean = [0.0f64; FPFH_LEN];
    for f in &finite {
        for (m, &v) in mean.iter_mut().zip(f.iter()) {
            *m += v as f64;
        }
    }
    for m in &mut mean {
        *m /= finite.len().max(1) as f64;
    }
    let mut cov = SMatrix::<f64, FPFH_LEN, FPFH_LEN>::zeros();
    for f in &finite {
        let d = SVector::<f64, FPFH_LEN>::from_fn(|i, _| f[i] as f64 - mean[i]);
        cov += d * d.transpose();
    }
    let eigen = cov.symmetric_eigen();
    let mut by_variance: Vec<usize> = (0..FPFH_LEN).collect();
    by_variance.sort_by(|&a, &b| {
        eigen.eigenvalues[b]
            .total_cmp(&eigen.eigenvalues[a])
            .then(a.cmp(&b))
    });
    let mut axes = [[0.0f64; FPFH_LEN]; AXES];
    for (axis, &col) in axes.iter_mut().zip(&by_variance) {
        let v = eigen.eigenvectors.column(col);
        // A degenerate covariance (no finite feature, or all alike) leaves any unit axes.
        let norm = v.norm();
        for (a, x) in axis.iter_mut().zip(v.iter()) {
            *a = if norm > 0.0 { x / norm } else { 0.0 };
        }
    }
    (mean, axes)
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// Every finite feature by (squared distance as a plain scan adds it, index).
    fn plain(features: &[Fpfh], f: &Fpfh, k: usize) -> Vec<usize> {
        let mut all: Vec<(f32, usize)> = features
            .iter()
            .enumerate()
            .map(|(i, g)| (g.iter().zip(f).map(|(a, b)| (a - b) * (a - b)).sum(), i))
            .filter(|(d, _): &(f32, usize)| d.is_finite())
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().take(k).map(|(_, i)| i).collect()
    }

    /// Clustered, correlated histograms as real views give (most of a template's features are
    /// near a few surface kinds), with exact duplicates at scattered indices: the search must
    /// prune, and its ties must still go by index.
    #[test]
    fn the_pruned_search_is_a_plain_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let centres: Vec<Fpfh> = (0..6)
            .map(|_| std::array::from_fn(|_| rng.random::<f32>() * 30.0))
            .collect();
        let mut features: Vec<Fpfh> = (0..3000)
            .map(|i| {
                let c = &centres[i % centres.len()];
                let s = rng.random::<f32>();
                std::array::from_fn(|d| (c[d] * (0.5 + s) + rng.random::<f32>()).max(0.0))
            })
            .collect();
        for i in (0..3000).step_by(97) {
            features[(i * 31) % 3000] = features[i];
        }
        features[1234][5] = f32::NAN;
        let index = FeatureIndex::new(&features);
        let mut queries: Vec<Fpfh> = (0..60).map(|i| features[(i * 53) % 3000]).collect();
        queries.extend((0..20).map(|_| std::array::from_fn(|_| rng.random::<f32>() * 40.0)));
        for q in &queries {
            for k in [1, 8, 24, 5000] {
                assert_eq!(index.nearest(q, k), plain(&features, q, k), "k {k}");
            }
        }
        assert!(index.nearest(&[f32::NAN; FPFH_LEN], 3).is_empty());
    }
}
