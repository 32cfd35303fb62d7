//! Fast Point Feature Histograms (Rusu, Blodow & Beetz 2009): 33 bins, three angle
//! histograms of 11 bins over each point's radius neighbourhood, reweighted by the neighbours'
//! own histograms.

use cloud::{Point, RadiusGrid};
use nalgebra::Vector3;
use rayon::prelude::*;

pub const BINS: usize = 11;
pub const FPFH_LEN: usize = 3 * BINS;
pub type Fpfh = [f32; FPFH_LEN];

fn bin(value: f32, lo: f32, hi: f32) -> usize {
    // Truncation, not `floor`: the two differ only below 0, which the clamp takes to bin 0
    // either way (NaN casts to 0 too), and `floor` is a libm call here.
    (((value - lo) / (hi - lo) * BINS as f32) as isize).clamp(0, BINS as isize - 1) as usize
}

/// The three Darboux-frame angles of a pair, with the source chosen as in PCL (the point
/// whose normal makes the smaller angle with the line between them).
fn pair_features(
    p: &Vector3<f32>,
    np: &Vector3<f32>,
    q: &Vector3<f32>,
    nq: &Vector3<f32>,
) -> Option<(f32, f32, f32)> {
    let mut d = q - p;
    let len = d.norm();
    if len < 1e-9 {
        return None;
    }
    d /= len;
    let (ns, nt, dir) = if np.dot(&d).abs() >= nq.dot(&d).abs() {
        (np, nq, d)
    } else {
        (nq, np, -d)
    };
    let u = *ns;
    let v = u.cross(&dir);
    let vn = v.norm();
    if vn < 1e-9 {
        return None;
    }
    let v = v / vn;
    let w = u.cross(&v);
    let alpha = v.dot(nt);
    let phi = u.dot(&dir);
    let theta = w.dot(nt).atan2(u.dot(nt));
    Some((alpha, phi, theta))
}

/// FPFH of every point. Each sub-histogram sums to 100 (PCL's scale), so features of views
/// with different densities compare.
pub fn fpfh(points: &[Point], normals: &[Vector3<f32>], radius: f32) -> Vec<Fpfh> {
    let every: Vec<usize> = (0..points.len()).collect();
    fpfh_at(points, normals, radius, &every)
}

/// FPFH of the points `at` (indices into `points`), in their order, each exactly as [`fpfh`]
/// gives it: only their own and their neighbours' simple histograms are made (a target's
/// SAC-IA reads a hundred keypoints' features of a thousand or more points).
pub fn fpfh_at(points: &[Point], normals: &[Vector3<f32>], radius: f32, at: &[usize]) -> Vec<Fpfh> {
    // Every neighbourhood has the one radius: a grid of cells that wide answers in a few reads.
    let grid = RadiusGrid::new(points, radius);
    // The points whose simple histograms the features read: `at` and their neighbours, in
    // index order; `slot[i]` is point i's place among them.
    let mut slot = vec![u32::MAX; points.len()];
    let at_neighbours: Vec<Vec<u32>> = at.par_iter().map(|&i| grid.within(&points[i])).collect();
    for (&i, list) in at.iter().zip(&at_neighbours) {
        slot[i] = 0;
        list.iter().for_each(|&j| slot[j as usize] = 0);
    }
    let support: Vec<usize> = (0..points.len()).filter(|&i| slot[i] == 0).collect();
    for (k, &i) in support.iter().enumerate() {
        slot[i] = k as u32;
    }
    let spfh = simple_histograms(points, normals, &grid, &support, &slot);
    at.par_iter()
        .zip(&at_neighbours)
        .map(|(&i, neighbours)| {
            let mut h = spfh[slot[i] as usize];
            let mut acc = [0.0f32; FPFH_LEN];
            let mut wsum = 0.0f32;
            for j in neighbours.iter().map(|&j| j as usize) {
                if j == i {
                    continue;
                }
                let d = points[i].distance(&points[j]).max(1e-6);
                let w = 1.0 / d;
                let sj = &spfh[slot[j] as usize];
                for k in 0..FPFH_LEN {
                    acc[k] += w * sj[k];
                }
                wsum += w;
            }
            if wsum > 0.0 {
                for k in 0..FPFH_LEN {
                    h[k] += acc[k] / wsum;
                }
            }
            // Renormalise each sub-histogram to 100.
            for b in 0..3 {
                let s: f32 = h[b * BINS..(b + 1) * BINS].iter().sum();
                if s > 0.0 {
                    h[b * BINS..(b + 1) * BINS]
                        .iter_mut()
                        .for_each(|x| *x *= 100.0 / s);
                }
            }
            h
        })
        .collect()
}

/// The three bins of a pair's features.
type PairBins = [u8; 3];

/// A support point's pairs: its own bins, and what its pairs with later support points give
/// those (their place among the support, the bins).
type PointPairs = (Vec<PairBins>, Vec<(u32, PairBins)>);

fn pair_bins(p: &Point, np: &Vector3<f32>, q: &Point, nq: &Vector3<f32>) -> Option<PairBins> {
    let (a, f, t) = pair_features(&p.to_vector(), np, &q.to_vector(), nq)?;
    Some([
        bin(a, -1.0, 1.0) as u8,
        (BINS + bin(f, -1.0, 1.0)) as u8,
        (2 * BINS + bin(t, -std::f32::consts::PI, std::f32::consts::PI)) as u8,
    ])
}

/// The simple histogram (SPFH) of each of `support` (sorted; `slot[i]` is point i's place
/// among them): its pairs with every neighbour within the grid's radius, binned and scaled to
/// 100 per sub-histogram.
///
/// A pair's features do not depend on which end asks (the source is the end whose normal
/// makes the smaller angle with the line between them, and swapping the ends negates the line
/// exactly), so a pair of two support points is computed once, for both; only on an exact
/// tie of the two angles does each end take itself as the source, and both are computed.
fn simple_histograms(
    points: &[Point],
    normals: &[Vector3<f32>],
    grid: &RadiusGrid,
    support: &[usize],
    slot: &[u32],
) -> Vec<Fpfh> {
    let in_support = |j: usize| slot[j] != u32::MAX;
    let per_point: Vec<PointPairs> = support
        .par_iter()
        .map(|&i| {
            let mut own = Vec::new();
            let mut theirs = Vec::new();
            grid.for_each_within(&points[i], |j| {
                let j = j as usize;
                let shared = in_support(j);
                if j == i || (shared && j < i) {
                    return;
                }
                let Some(bins) = pair_bins(&points[i], &normals[i], &points[j], &normals[j]) else {
                    return;
                };
                own.push(bins);
                if shared {
                    // The line as `pair_features` normalises it, so that a tie is its tie.
                    let mut d = points[j].to_vector() - points[i].to_vector();
                    d /= d.norm();
                    let tie = normals[i].dot(&d).abs() == normals[j].dot(&d).abs();
                    let back = if tie {
                        pair_bins(&points[j], &normals[j], &points[i], &normals[i])
                    } else {
                        Some(bins)
                    };
                    if let Some(back) = back {
                        theirs.push((slot[j], back));
                    }
                }
            });
            (own, theirs)
        })
        .collect();
    let mut counts = vec![([0u32; FPFH_LEN], 0u32); support.len()];
    for (k, (own, theirs)) in per_point.iter().enumerate() {
        for bins in own {
            bins.iter().for_each(|&b| counts[k].0[b as usize] += 1);
            counts[k].1 += 1;
        }
        for (to, bins) in theirs {
            let c = &mut counts[*to as usize];
            bins.iter().for_each(|&b| c.0[b as usize] += 1);
            c.1 += 1;
        }
    }
    counts
        .into_iter()
        .map(|(count, n)| {
            // Counts as f32 are exact; scaled as a sum of ones would be.
            let s = if n > 0 { 100.0 / n as f32 } else { 1.0 };
            count.map(|c| c as f32 * s)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bin_is_the_floor_of_its_place_clamped() {
        let by_floor = |v: f32, lo: f32, hi: f32| {
            (((v - lo) / (hi - lo) * BINS as f32).floor() as isize).clamp(0, BINS as isize - 1)
                as usize
        };
        let mut values: Vec<f32> = (-3000..=3000).map(|k| k as f32 * 1e-3).collect();
        values.extend([
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0 - f32::EPSILON,
            1.0 + f32::EPSILON,
            -0.0,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
        ]);
        for v in values {
            for (lo, hi) in [(-1.0, 1.0), (-std::f32::consts::PI, std::f32::consts::PI)] {
                assert_eq!(bin(v, lo, hi), by_floor(v, lo, hi), "{v} in [{lo}, {hi}]");
            }
        }
    }

    /// An n × n grid `spacing` apart, bumped by 1 cm sines except its first `flat` rows.
    fn bumpy_patch(n: usize, spacing: f32, flat: usize) -> Vec<Point> {
        (0..n)
            .flat_map(|i| {
                (0..n).map(move |j| {
                    let (x, y) = (i as f32 * spacing, j as f32 * spacing);
                    let z = if i < flat {
                        0.0
                    } else {
                        0.01 * (40.0 * x).sin() * (25.0 * y).cos()
                    };
                    Point::new(x, y, z)
                })
            })
            .collect()
    }

    #[test]
    fn simple_histograms_shared_by_pairs_are_those_of_each_point_alone() {
        // A bumpy patch with a flat strip, where normals repeat and ties between the ends'
        // angles happen.
        let points = bumpy_patch(25, 0.006, 5);
        let normals = cloud::estimate_normals(&points, 0.015, &Point::new(0.1, 0.1, 1.0));
        let radius = 0.02;
        let grid = RadiusGrid::new(&points, radius);
        // Every third point is a support point, the rest only neighbours.
        let support: Vec<usize> = (0..points.len()).step_by(3).collect();
        let mut slot = vec![u32::MAX; points.len()];
        support
            .iter()
            .enumerate()
            .for_each(|(k, &i)| slot[i] = k as u32);
        let shared = simple_histograms(&points, &normals, &grid, &support, &slot);
        for (k, &i) in support.iter().enumerate() {
            // Each point's own pairs, one by one, as the histogram is defined.
            let mut h = [0.0f32; FPFH_LEN];
            let mut n = 0;
            for j in grid.within(&points[i]).into_iter().map(|j| j as usize) {
                if j == i {
                    continue;
                }
                if let Some(bins) = pair_bins(&points[i], &normals[i], &points[j], &normals[j]) {
                    bins.iter().for_each(|&b| h[b as usize] += 1.0);
                    n += 1;
                }
            }
            if n > 0 {
                h.iter_mut().for_each(|x| *x *= 100.0 / n as f32);
            }
            assert_eq!(shared[k], h, "point {i}");
        }
        // An exact tie of the two ends' angles with the line: each end is its own pair's
        // source, and the two histograms differ.
        let pair = [Point::new(0.0, 0.0, 0.0), Point::new(0.01, 0.0, 0.0)];
        let tied = [Vector3::new(0.6, 0.0, 0.8), Vector3::new(0.6, 0.8, 0.0)];
        let forth = pair_bins(&pair[0], &tied[0], &pair[1], &tied[1]);
        let back = pair_bins(&pair[1], &tied[1], &pair[0], &tied[0]);
        assert_ne!(forth, back);
        let grid = RadiusGrid::new(&pair, radius);
        let both = simple_histograms(&pair, &tied, &grid, &[0, 1], &[0, 1]);
        let alone = |bins: Option<PairBins>| {
            let mut h = [0.0f32; FPFH_LEN];
            bins.unwrap().iter().for_each(|&b| h[b as usize] = 100.0);
            h
        };
        assert_eq!(both, vec![alone(forth), alone(back)]);
    }

    #[test]
    fn the_features_of_some_points_are_those_of_every_point_at_them() {
        // A bumpy patch, so that the histograms differ from point to point.
        let points = bumpy_patch(30, 0.007, 0);
        let normals = cloud::estimate_normals(&points, 0.02, &Point::new(0.1, 0.1, 1.0));
        let every = fpfh(&points, &normals, 0.03);
        let at = [0, 17, 450, 451, 899, 17];
        let some = fpfh_at(&points, &normals, 0.03, &at);
        assert_eq!(some.len(), at.len());
        for (k, &i) in at.iter().enumerate() {
            assert_eq!(some[k], every[i], "point {i}");
        }
        assert_ne!(
            every[0], every[450],
            "the patch's features must differ for the check to tell"
        );
        assert!(fpfh_at(&points, &normals, 0.03, &[]).is_empty());
    }
}
