//! Points indexed by their direction from one eye, for asking which of them a ball can hide:
//! a line of sight from the eye to a point passes through a ball only if the point's direction
//! lies within the ball's angular radius of the ball's, so only the points in that cone need
//! the exact test (a floor of 100k cells against hundreds of obstacles otherwise costs them
//! all).

use crate::Point;

/// Directions binned by elevation and azimuth, each bin holding its points' indices in
/// increasing order (one flat list, offsets per bin).
pub struct SightIndex {
    eye: Point,
    offsets: Vec<u32>,
    items: Vec<u32>,
    /// Points at the eye or not finite: offered to every query.
    always: Vec<u32>,
    len: usize,
}

/// Bin size (rad) in elevation and azimuth: 1°.
const BIN: f32 = std::f32::consts::PI / 180.0;
const EL_BINS: usize = 180;
const AZ_BINS: usize = 360;

fn direction_bins(v: nalgebra::Vector3<f32>) -> Option<(usize, usize)> {
    let d = v.norm();
    if !(d > 0.0 && d.is_finite()) {
        return None;
    }
    let el = (v.z / d).clamp(-1.0, 1.0).asin();
    let az = v.y.atan2(v.x);
    let e = (((el + std::f32::consts::FRAC_PI_2) / BIN) as usize).min(EL_BINS - 1);
    let a = (((az + std::f32::consts::PI) / BIN) as usize).min(AZ_BINS - 1);
    Some((e, a))
}

impl SightIndex {
    pub fn new(points: &[Point], eye: Point) -> Self {
        let bins: Vec<Option<usize>> = points
            .iter()
            .map(|p| direction_bins(p.to_vector() - eye.to_vector()).map(|(e, a)| e * AZ_BINS + a))
            .collect();
        let mut offsets = vec![0u32; EL_BINS * AZ_BINS + 1];
        for b in bins.iter().flatten() {
            offsets[b + 1] += 1;
        }
        for k in 1..offsets.len() {
            offsets[k] += offsets[k - 1];
        }
        let mut fill = offsets.clone();
        let mut items = vec![0u32; offsets[EL_BINS * AZ_BINS] as usize];
        let mut always = Vec::new();
        for (i, b) in bins.iter().enumerate() {
            match b {
                Some(b) => {
                    items[fill[*b] as usize] = i as u32;
                    fill[*b] += 1;
                }
                None => always.push(i as u32),
            }
        }
        Self {
            eye,
            offsets,
            items,
            always,
            len: points.len(),
        }
    }

    /// Every point whose line of sight from the eye may pass through the ball (`centre`,
    /// `radius`) — a superset, in no particular order; all of them when the eye is inside it.
    pub fn behind_ball(&self, centre: Point, radius: f32) -> Vec<usize> {
        let w = centre.to_vector() - self.eye.to_vector();
        let dist = w.norm();
        let all = || (0..self.len).collect();
        if !(radius.is_finite() && dist.is_finite()) || dist <= radius {
            return all();
        }
        // The ball's angular radius, and a bin's worth of margin on every side for rounding.
        let alpha = (radius / dist).asin();
        let Some((e0, _)) = direction_bins(w) else {
            return all();
        };
        let el = (w.z / dist).clamp(-1.0, 1.0).asin();
        let reach = (alpha / BIN).ceil() as usize + 1;
        let (e_lo, e_hi) = (e0.saturating_sub(reach), (e0 + reach).min(EL_BINS - 1));
        // The widest the cap is in azimuth: at its latitude farthest from the equator.
        let widest = el.abs() + alpha + BIN;
        let span = if widest >= std::f32::consts::FRAC_PI_2 {
            None
        } else {
            let s = alpha.sin() / widest.cos();
            (s < 1.0).then(|| (s.asin() / BIN).ceil() as usize + 1)
        };
        let az0 = (((w.y.atan2(w.x)) + std::f32::consts::PI) / BIN) as usize;
        let mut out: Vec<usize> = self.always.iter().map(|&i| i as usize).collect();
        for e in e_lo..=e_hi {
            let row = e * AZ_BINS;
            let mut take = |a: usize| {
                let (s, t) = (
                    self.offsets[row + a] as usize,
                    self.offsets[row + a + 1] as usize,
                );
                out.extend(self.items[s..t].iter().map(|&i| i as usize));
            };
            match span {
                Some(span) if 2 * span + 1 < AZ_BINS => {
                    for k in 0..=2 * span {
                        take((az0 + AZ_BINS - span + k) % AZ_BINS);
                    }
                }
                _ => (0..AZ_BINS).for_each(&mut take),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Whether the segment from `eye` to `p` passes within `r` of `c`.
    fn passes(eye: Point, p: Point, c: Point, r: f32) -> bool {
        let (a, b, c) = (eye.to_vector(), p.to_vector(), c.to_vector());
        let ab = b - a;
        let t = ((c - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        (a + ab * t - c).norm() <= r
    }

    #[test]
    fn every_point_a_ball_hides_is_offered() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for eye in [Point::new(0.0, 0.0, 1.2), Point::new(0.7, -0.3, 0.4)] {
            // A table below the eye, with points above and beside it too.
            let points: Vec<Point> = (0..20_000)
                .map(|_| {
                    Point::new(
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-0.1..1.5),
                    )
                })
                .chain([eye, Point::new(f32::NAN, 0.0, 0.0)])
                .collect();
            let index = SightIndex::new(&points, eye);
            for _ in 0..300 {
                let c = Point::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-0.1..1.6),
                );
                let r = rng.random_range(0.005..0.4);
                let offered: std::collections::HashSet<usize> =
                    index.behind_ball(c, r).into_iter().collect();
                for (i, p) in points.iter().enumerate().take(20_000) {
                    if passes(eye, *p, c, r) {
                        assert!(offered.contains(&i), "point {i} {p:?} behind {c:?} r {r}");
                    }
                }
                // The ones at the eye and the NaN one always.
                assert!(offered.contains(&20_000) && offered.contains(&20_001));
                assert!(offered.len() <= points.len());
            }
            // From inside the ball, everything.
            assert_eq!(index.behind_ball(eye, 0.1).len(), points.len());
        }
    }
}
