//! Fast Point Feature Histograms (Rusu, Blodow & Beetz 2009): 33 bins, three angle
//! histograms of 11 bins over each point's radius neighbourhood, reweighted by the neighbours'
//! own histograms.

use cloud::{KdTree, Point};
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
pub fn fpfh(points: &[Point], normals: &[Vector3<f32>], tree: &KdTree, radius: f32) -> Vec<Fpfh> {
    let neighbours: Vec<Vec<usize>> = points.par_iter().map(|p| tree.within(p, radius)).collect();
    let spfh: Vec<Fpfh> = (0..points.len())
        .into_par_iter()
        .map(|i| {
            let mut h = [0.0f32; FPFH_LEN];
            let p = points[i].to_vector();
            let mut n = 0usize;
            for &j in &neighbours[i] {
                if j == i {
                    continue;
                }
                if let Some((a, f, t)) =
                    pair_features(&p, &normals[i], &points[j].to_vector(), &normals[j])
                {
                    h[bin(a, -1.0, 1.0)] += 1.0;
                    h[BINS + bin(f, -1.0, 1.0)] += 1.0;
                    h[2 * BINS + bin(t, -std::f32::consts::PI, std::f32::consts::PI)] += 1.0;
                    n += 1;
                }
            }
            if n > 0 {
                let s = 100.0 / n as f32;
                h.iter_mut().for_each(|x| *x *= s);
            }
            h
        })
        .collect();
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let mut h = spfh[i];
            let mut acc = [0.0f32; FPFH_LEN];
            let mut wsum = 0.0f32;
            for &j in &neighbours[i] {
                if j == i {
                    continue;
                }
                let d = points[i].distance(&points[j]).max(1e-6);
                let w = 1.0 / d;
                for k in 0..FPFH_LEN {
                    acc[k] += w * spfh[j][k];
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
}
