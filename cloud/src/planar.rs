//! Planar geometry on the table top: convex hulls of footprints, point-in-polygon, and the
//! minimum-area enclosing rectangle.

/// Convex hull (Andrew's monotone chain), counter-clockwise, without collinear points.
/// Fewer than three distinct points give what there is.
pub fn convex_hull(points: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut p: Vec<[f32; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f32; 2], a: [f32; 2], b: [f32; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f32; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f32; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop(); // the last point of each chain starts the other
    }
    hull
}

/// Whether `q` lies inside the counter-clockwise convex polygon (such as [`convex_hull`]
/// gives), or within `margin` outside every one of its edges' lines. For many points against
/// one polygon, make a [`ConvexPolygon`].
pub fn inside_convex(poly: &[[f32; 2]], q: [f32; 2], margin: f32) -> bool {
    ConvexPolygon::new(poly).contains(q, margin)
}

/// A counter-clockwise convex polygon (such as [`convex_hull`] gives) with each edge's inward
/// unit normal worked out once. Edges of zero length (a repeated vertex) are left out.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvexPolygon {
    vertices: Vec<[f32; 2]>,
    /// Per edge of non-zero length: its first vertex and its inward unit normal.
    edges: Vec<([f32; 2], [f32; 2])>,
}

impl ConvexPolygon {
    pub fn new(ccw: &[[f32; 2]]) -> Self {
        let n = ccw.len();
        let edges = (0..n)
            .filter_map(|i| {
                let (a, b) = (ccw[i], ccw[(i + 1) % n]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let len = (ex * ex + ey * ey).sqrt();
                (len > 1e-12).then(|| (a, [-ey / len, ex / len]))
            })
            .collect();
        Self {
            vertices: ccw.to_vec(),
            edges,
        }
    }

    pub fn vertices(&self) -> &[[f32; 2]] {
        &self.vertices
    }

    /// Whether `q` lies inside, or within `margin` outside every edge's line (a negative
    /// margin shrinks the polygon). A polygon of fewer than three edges holds nothing.
    pub fn contains(&self, q: [f32; 2], margin: f32) -> bool {
        self.edges.len() >= 3
            && self
                .edges
                .iter()
                .all(|(a, n)| n[0] * (q[0] - a[0]) + n[1] * (q[1] - a[1]) >= -margin)
    }
}

/// Area of a simple polygon (positive when counter-clockwise).
pub fn polygon_area(poly: &[[f32; 2]]) -> f32 {
    let n = poly.len();
    (0..n)
        .map(|i| poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1])
        .sum::<f32>()
        / 2.0
}

/// A rectangle on the table: centre, half extents along its own axes, and the yaw of its first
/// axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub center: [f32; 2],
    pub half_extents: [f32; 2],
    pub yaw: f32,
}

impl Rect {
    pub fn contains(&self, q: [f32; 2]) -> bool {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (q[0] - self.center[0], q[1] - self.center[1]);
        (c * dx + s * dy).abs() <= self.half_extents[0]
            && (-s * dx + c * dy).abs() <= self.half_extents[1]
    }
}

/// The enclosing rectangle of least area (rotating calipers: one side lies on a hull edge).
pub fn min_area_rect(points: &[[f32; 2]]) -> Option<Rect> {
    let hull = convex_hull(points);
    if hull.is_empty() {
        return None;
    }
    if hull.len() < 3 {
        let (a, b) = (hull[0], *hull.last().unwrap_or(&hull[0]));
        let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
        let half = ((b[0] - a[0]).hypot(b[1] - a[1])) / 2.0;
        return Some(Rect {
            center: [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0],
            half_extents: [half, 0.0],
            yaw,
        });
    }
    let mut best: Option<(f32, Rect)> = None;
    for i in 0..hull.len() {
        let a = hull[i];
        let b = hull[(i + 1) % hull.len()];
        let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
        let (s, c) = yaw.sin_cos();
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for q in &hull {
            let u = [c * q[0] + s * q[1], -s * q[0] + c * q[1]];
            for k in 0..2 {
                lo[k] = lo[k].min(u[k]);
                hi[k] = hi[k].max(u[k]);
            }
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        if best.as_ref().is_none_or(|(a, _)| area < *a) {
            let (mu, mv) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
            let center = [c * mu - s * mv, s * mu + c * mv];
            best = Some((
                area,
                Rect {
                    center,
                    half_extents: [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0],
                    yaw,
                },
            ));
        }
    }
    best.map(|(_, r)| r)
}

/// Axis-aligned boxes (`[x_min, y_min, x_max, y_max]`) indexed by a coarse grid, for asking of
/// many points which boxes may hold each: [`BoxGrid::candidates`] gives, in increasing order,
/// every box whose extent reaches the point's cell — a superset of those that hold it — so that
/// "the first box that holds q" is found among a few instead of all. Boxes that are not finite
/// are never candidates.
pub struct BoxGrid {
    origin: [f32; 2],
    inv_cell: f32,
    dims: [usize; 2],
    /// Per cell (x fastest), the boxes reaching it, in increasing order.
    cells: Vec<Vec<u32>>,
}

/// Cells per axis at most: a few thousand lists whatever the boxes.
const BOX_GRID_MAX_CELLS: usize = 64;

impl BoxGrid {
    pub fn new(boxes: &[[f32; 4]]) -> Self {
        let finite = |b: &[f32; 4]| b.iter().all(|v| v.is_finite()) && b[0] <= b[2] && b[1] <= b[3];
        let (lo, hi) = boxes.iter().filter(|b| finite(b)).fold(
            ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]),
            |(lo, hi), b| {
                (
                    [lo[0].min(b[0]), lo[1].min(b[1])],
                    [hi[0].max(b[2]), hi[1].max(b[3])],
                )
            },
        );
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        if !extent.is_finite() {
            return Self {
                origin: [0.0; 2],
                inv_cell: 0.0,
                dims: [0, 0],
                cells: Vec::new(),
            };
        }
        let cell = (extent / BOX_GRID_MAX_CELLS as f32).max(1e-6);
        let inv_cell = 1.0 / cell;
        let count = |a: usize| (((hi[a] - lo[a]) * inv_cell) as usize + 1).min(BOX_GRID_MAX_CELLS);
        let dims = [count(0), count(1)];
        let mut cells = vec![Vec::new(); dims[0] * dims[1]];
        let at = |v: f32, a: usize| (((v - lo[a]) * inv_cell) as usize).min(dims[a] - 1);
        for (k, b) in boxes.iter().enumerate().filter(|(_, b)| finite(b)) {
            for y in at(b[1], 1)..=at(b[3], 1) {
                for x in at(b[0], 0)..=at(b[2], 0) {
                    cells[y * dims[0] + x].push(k as u32);
                }
            }
        }
        Self {
            origin: lo,
            inv_cell,
            dims,
            cells,
        }
    }

    /// The boxes that may hold `q`, in increasing order; none when `q` lies outside them all.
    pub fn candidates(&self, q: [f32; 2]) -> impl Iterator<Item = usize> + '_ {
        // Past the far edges, the last cells (a superset still); before the near ones, and for
        // NaN, nothing.
        let cell = |a: usize| {
            let f = (q[a] - self.origin[a]) * self.inv_cell;
            (f >= 0.0 && self.dims[a] > 0).then(|| (f as usize).min(self.dims[a] - 1))
        };
        let list = match (cell(0), cell(1)) {
            (Some(x), Some(y)) => &self.cells[y * self.dims[0] + x][..],
            _ => &[],
        };
        list.iter().map(|&k| k as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let mut pts = vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [0.2, 0.7],
            [0.5, 0.0],
        ];
        pts.reverse();
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!(
            (polygon_area(&h) - 1.0).abs() < 1e-6,
            "counter-clockwise, area 1"
        );
        assert!(inside_convex(&h, [0.5, 0.5], 0.0));
        assert!(!inside_convex(&h, [1.1, 0.5], 0.05));
        assert!(inside_convex(&h, [1.04, 0.5], 0.05));
    }

    #[test]
    fn min_area_rect_recovers_a_rotated_box() {
        let (yaw, hx, hy, cx, cy) = (0.6f32, 0.1f32, 0.04f32, 0.3f32, -0.2f32);
        let (s, c) = yaw.sin_cos();
        let mut pts = Vec::new();
        for i in 0..=20 {
            for j in 0..=20 {
                let (u, v) = (
                    -hx + 2.0 * hx * i as f32 / 20.0,
                    -hy + 2.0 * hy * j as f32 / 20.0,
                );
                pts.push([cx + c * u - s * v, cy + s * u + c * v]);
            }
        }
        let r = min_area_rect(&pts).unwrap();
        assert!(
            (r.center[0] - cx).abs() < 1e-4 && (r.center[1] - cy).abs() < 1e-4,
            "{r:?}"
        );
        let mut he = r.half_extents;
        if he[0] < he[1] {
            he.swap(0, 1);
        }
        assert!(
            (he[0] - hx).abs() < 1e-4 && (he[1] - hy).abs() < 1e-4,
            "{r:?}"
        );
        assert!(r.contains([cx, cy]) && !r.contains([cx + 0.2, cy]));
    }

    #[test]
    fn a_box_grid_offers_every_box_that_holds_a_point_in_order() {
        let mut rng = 17u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        let boxes: Vec<[f32; 4]> = (0..300)
            .map(|_| {
                let (x, y, w, h) = (
                    next() * 2.0 - 1.0,
                    next() * 2.0 - 1.0,
                    next() * 0.2,
                    next() * 0.2,
                );
                [x, y, x + w, y + h]
            })
            .chain([[f32::NAN, 0.0, 1.0, 1.0], [0.5, 0.5, 0.4, 0.6]])
            .collect();
        let grid = BoxGrid::new(&boxes);
        let holds = |b: &[f32; 4], q: [f32; 2]| {
            q[0] >= b[0] && q[0] <= b[2] && q[1] >= b[1] && q[1] <= b[3]
        };
        for _ in 0..20_000 {
            let q = [next() * 2.6 - 1.3, next() * 2.6 - 1.3];
            let offered: Vec<usize> = grid.candidates(q).collect();
            assert!(offered.windows(2).all(|w| w[0] < w[1]));
            let holding: Vec<usize> = (0..boxes.len()).filter(|&k| holds(&boxes[k], q)).collect();
            assert!(holding.iter().all(|k| offered.contains(k)), "{q:?}");
        }
        // A box's own corners and edges are offered it.
        for (k, b) in boxes.iter().enumerate().take(300) {
            for q in [[b[0], b[1]], [b[2], b[3]], [b[0], b[3]], [b[2], b[1]]] {
                assert!(grid.candidates(q).any(|j| j == k), "box {k} at {q:?}");
            }
        }
        assert_eq!(grid.candidates([f32::NAN, 0.0]).count(), 0);
        assert_eq!(BoxGrid::new(&[]).candidates([0.0, 0.0]).count(), 0);
    }
}
