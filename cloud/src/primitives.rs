//! Obstacle primitives — sphere, vertical cylinder, box — each bounded by a horizontal slab,
//! with exact ray intersection (parry's GJK cylinder cast gives false hits: DESIGN §6).

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::Point;

/// A shape that stands on the table. Sphere and cylinder occupy their solid intersected with
/// the slab `z_min ≤ z ≤ z_max` (the table and the highest point seen); a box is its own slab.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Primitive {
    Sphere {
        center: [f32; 3],
        radius: f32,
        z_min: f32,
        z_max: f32,
    },
    /// Vertical axis through (center_x, center_y).
    Cylinder {
        center: [f32; 2],
        radius: f32,
        z_min: f32,
        z_max: f32,
    },
    /// Centre of the footprint at (x, y), `half_extents` along its own axes after `yaw`,
    /// from `z_min` to `z_max`.
    Box {
        center: [f32; 2],
        half_extents: [f32; 2],
        yaw: f32,
        z_min: f32,
        z_max: f32,
    },
}

impl Primitive {
    /// The primitive grown by `margin` (m) on every side: radius or half extents, and both
    /// ends of its height.
    pub fn inflated(&self, margin: f32) -> Primitive {
        let mut grown = *self;
        match &mut grown {
            Primitive::Sphere {
                radius,
                z_min,
                z_max,
                ..
            }
            | Primitive::Cylinder {
                radius,
                z_min,
                z_max,
                ..
            } => {
                *radius += margin;
                *z_min -= margin;
                *z_max += margin;
            }
            Primitive::Box {
                half_extents,
                z_min,
                z_max,
                ..
            } => {
                half_extents[0] += margin;
                half_extents[1] += margin;
                *z_min -= margin;
                *z_max += margin;
            }
        }
        grown
    }

    /// A sphere holding it: centre and radius.
    pub fn bounding_sphere(&self) -> (Point, f32) {
        match *self {
            Primitive::Sphere { center, radius, .. } => (Point::from(center), radius),
            Primitive::Cylinder {
                center,
                radius,
                z_min,
                z_max,
            } => {
                let half = (z_max - z_min).max(0.0) / 2.0;
                (
                    Point::new(center[0], center[1], z_min + half),
                    radius.hypot(half),
                )
            }
            Primitive::Box {
                center,
                half_extents,
                z_min,
                z_max,
                ..
            } => {
                let half = (z_max - z_min).max(0.0) / 2.0;
                (
                    Point::new(center[0], center[1], z_min + half),
                    half_extents[0].hypot(half_extents[1]).hypot(half),
                )
            }
        }
    }

    /// The corners of a box footprint (counter-clockwise), from its centre, half extents and yaw.
    pub fn box_corners(center: [f32; 2], half_extents: [f32; 2], yaw: f32) -> [[f32; 2]; 4] {
        let (s, c) = yaw.sin_cos();
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(u, v)| {
            let (dx, dy) = (u * half_extents[0], v * half_extents[1]);
            [center[0] + c * dx - s * dy, center[1] + s * dx + c * dy]
        })
    }

    /// How far (m) the point (x, y) lies outside its footprint on the table; 0 inside.
    pub fn footprint_distance(&self, xy: [f32; 2]) -> f32 {
        match *self {
            Primitive::Sphere { center, radius, .. } => {
                ((xy[0] - center[0]).hypot(xy[1] - center[1]) - radius).max(0.0)
            }
            Primitive::Cylinder { center, radius, .. } => {
                ((xy[0] - center[0]).hypot(xy[1] - center[1]) - radius).max(0.0)
            }
            Primitive::Box {
                center,
                half_extents,
                yaw,
                ..
            } => {
                let [u, v] = to_box_frame(yaw, [xy[0] - center[0], xy[1] - center[1]]);
                let du = (u.abs() - half_extents[0]).max(0.0);
                let dv = (v.abs() - half_extents[1]).max(0.0);
                du.hypot(dv)
            }
        }
    }

    /// The centre of its footprint on the table.
    pub fn footprint_center(&self) -> [f32; 2] {
        match *self {
            Primitive::Sphere { center, .. } => [center[0], center[1]],
            Primitive::Cylinder { center, .. } | Primitive::Box { center, .. } => center,
        }
    }
}

/// An xy offset from a box's footprint centre (or a direction) in the box's own axes: rotated
/// by −yaw.
fn to_box_frame(yaw: f32, v: [f32; 2]) -> [f32; 2] {
    rotate_to_box(yaw.sin_cos(), v)
}

/// [`to_box_frame`] with the yaw's (sine, cosine) worked out already: a ray test turns two
/// vectors by the same yaw.
fn rotate_to_box((s, c): (f32, f32), v: [f32; 2]) -> [f32; 2] {
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}

/// The straight line from a point to a sensor, less its first `end_margin` at the point (so
/// that a surface point lying on a primitive's boundary does not occlude itself): what
/// [`Occluders::block`] tests, worked out once for every primitive.
struct SightLine {
    start: Point3<f32>,
    dir: Vector3<f32>,
    length: f32,
}

impl SightLine {
    /// `None` when the point is within `end_margin` of the sensor: nothing can block it.
    fn new(point: &Point, sensor: &Point, end_margin: f32) -> Option<Self> {
        let from = point.to_point3();
        let d = sensor.to_point3() - from;
        let len = d.norm();
        if len <= end_margin {
            return None;
        }
        let dir = d / len;
        Some(Self {
            start: from + dir * end_margin,
            dir,
            length: len - end_margin,
        })
    }
}

/// Primitives made ready for many sight lines ([`Primitive::occludes`] for each, the same
/// verdicts): a box's yaw turned into its sine and cosine once, and each shape's bounding ball,
/// which a line that passes wide of it (most lines, past most obstacles) is not tested against.
pub struct Occluders {
    items: Vec<Occluder>,
}

struct Occluder {
    primitive: Primitive,
    turn: Option<(f32, f32)>,
    centre: Vector3<f32>,
    /// The bounding ball's radius with room for rounding (infinite for a shape that is not
    /// finite: always tested).
    reach: f32,
}

/// Room (relative, and absolute in m) past a bounding ball within which a line is still tested
/// exactly: far above the rounding of a ray test at a metre, so that the ball never culls a
/// line the shape blocks.
const BALL_SLACK: (f32, f32) = (1e-4, 1e-4);

impl Occluders {
    pub fn new<'a>(primitives: impl IntoIterator<Item = &'a Primitive>) -> Self {
        let items = primitives
            .into_iter()
            .map(|p| {
                let (c, r) = p.bounding_sphere();
                let finite = c.is_finite() && r.is_finite();
                Occluder {
                    primitive: *p,
                    turn: match *p {
                        Primitive::Box { yaw, .. } => Some(yaw.sin_cos()),
                        _ => None,
                    },
                    centre: c.to_vector(),
                    reach: if finite {
                        r.abs() * (1.0 + BALL_SLACK.0) + BALL_SLACK.1
                    } else {
                        f32::INFINITY
                    },
                }
            })
            .collect();
        Self { items }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Whether any of them blocks the straight line from `point` to `sensor`, its first
    /// `end_margin` at the point not tested ([`Primitive::occludes`]).
    pub fn block(&self, point: &Point, sensor: &Point, end_margin: f32) -> bool {
        if self.items.is_empty() {
            return false;
        }
        let Some(line) = SightLine::new(point, sensor, end_margin) else {
            return false;
        };
        self.items.iter().any(|o| {
            o.near(&line)
                && (o.primitive)
                    .ray_hit_turned(&line.start, &line.dir, line.length, o.turn)
                    .is_some()
        })
    }
}

impl Occluder {
    /// Whether the line passes within the bounding ball (and its slack).
    fn near(&self, line: &SightLine) -> bool {
        if self.reach == f32::INFINITY {
            return true;
        }
        let oc = self.centre - line.start.coords;
        let t = oc.dot(&line.dir).clamp(0.0, line.length);
        (oc - line.dir * t).norm_squared() <= self.reach * self.reach
    }
}

/// The part of a ray `origin + t·dir` inside an interval of t, intersected with another.
fn intersect(a: (f32, f32), b: (f32, f32)) -> Option<(f32, f32)> {
    let lo = a.0.max(b.0);
    let hi = a.1.min(b.1);
    (lo <= hi).then_some((lo, hi))
}

/// t-interval in which the ray's z lies within [z_min, z_max].
fn slab_interval(o: f32, d: f32, min: f32, max: f32) -> Option<(f32, f32)> {
    if d.abs() < 1e-12 {
        return (o >= min && o <= max).then_some((f32::NEG_INFINITY, f32::INFINITY));
    }
    let (t0, t1) = ((min - o) / d, (max - o) / d);
    Some((t0.min(t1), t0.max(t1)))
}

/// Roots of a·t² + b·t + c = 0 as an interval, for a > 0; `None` when the ray misses.
fn quadratic_interval(a: f32, b: f32, c: f32) -> Option<(f32, f32)> {
    if a <= 1e-20 {
        // Ray parallel to the axis (cylinder) or zero direction: inside for all t or never.
        return (c <= 0.0).then_some((f32::NEG_INFINITY, f32::INFINITY));
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    // Numerically stable form: avoid cancelling b against s.
    let q = -0.5 * (b + b.signum() * s);
    let (r0, r1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
    Some((r0.min(r1), r0.max(r1)))
}

impl Primitive {
    /// The interval of t for which `origin + t·dir` lies inside the primitive (closed set).
    pub fn ray_interval(&self, origin: &Point3<f32>, dir: &Vector3<f32>) -> Option<(f32, f32)> {
        self.ray_interval_turned(origin, dir, None)
    }

    /// [`Self::ray_interval`], a box's yaw given as its (sine, cosine) when worked out already
    /// (the same values: the verdicts are the same bits).
    fn ray_interval_turned(
        &self,
        origin: &Point3<f32>,
        dir: &Vector3<f32>,
        turn: Option<(f32, f32)>,
    ) -> Option<(f32, f32)> {
        match *self {
            Primitive::Sphere {
                center,
                radius,
                z_min,
                z_max,
            } => {
                let oc = origin - Point3::from(center);
                let ball = quadratic_interval(
                    dir.dot(dir),
                    2.0 * oc.dot(dir),
                    oc.dot(&oc) - radius * radius,
                )?;
                intersect(ball, slab_interval(origin.z, dir.z, z_min, z_max)?)
            }
            Primitive::Cylinder {
                center,
                radius,
                z_min,
                z_max,
            } => {
                let (ox, oy) = (origin.x - center[0], origin.y - center[1]);
                let a = dir.x * dir.x + dir.y * dir.y;
                let b = 2.0 * (ox * dir.x + oy * dir.y);
                let c = ox * ox + oy * oy - radius * radius;
                let tube = quadratic_interval(a, b, c)?;
                intersect(tube, slab_interval(origin.z, dir.z, z_min, z_max)?)
            }
            Primitive::Box {
                center,
                half_extents,
                yaw,
                z_min,
                z_max,
            } => {
                // Into the box frame: rotate by −yaw about the footprint centre.
                let turn = turn.unwrap_or_else(|| yaw.sin_cos());
                let local_o = rotate_to_box(turn, [origin.x - center[0], origin.y - center[1]]);
                let local_d = rotate_to_box(turn, [dir.x, dir.y]);
                let mut iv = slab_interval(origin.z, dir.z, z_min, z_max)?;
                for k in 0..2 {
                    iv = intersect(
                        iv,
                        slab_interval(local_o[k], local_d[k], -half_extents[k], half_extents[k])?,
                    )?;
                }
                Some(iv)
            }
        }
    }

    /// First t ≥ 0 at which the ray enters (0 when it starts inside), if within `t_max`.
    pub fn ray_hit(&self, origin: &Point3<f32>, dir: &Vector3<f32>, t_max: f32) -> Option<f32> {
        self.ray_hit_turned(origin, dir, t_max, None)
    }

    fn ray_hit_turned(
        &self,
        origin: &Point3<f32>,
        dir: &Vector3<f32>,
        t_max: f32,
        turn: Option<(f32, f32)>,
    ) -> Option<f32> {
        let (t0, t1) = self.ray_interval_turned(origin, dir, turn)?;
        if t1 < 0.0 {
            return None;
        }
        let t = t0.max(0.0);
        (t <= t_max).then_some(t)
    }

    /// Whether the primitive blocks the straight line from `point` to `sensor`. The few
    /// millimetres at the point's end are not tested, so that a surface point lying on a
    /// primitive's boundary does not occlude itself.
    pub fn occludes(&self, point: &Point, sensor: &Point, end_margin: f32) -> bool {
        Occluders::new([self]).block(point, sensor, end_margin)
    }

    /// Whether any of `primitives` blocks that line ([`Self::occludes`] for each). For many
    /// lines against the same primitives, make [`Occluders`] once.
    pub fn any_occludes<'a>(
        primitives: impl IntoIterator<Item = &'a Primitive>,
        point: &Point,
        sensor: &Point,
        end_margin: f32,
    ) -> bool {
        Occluders::new(primitives).block(point, sensor, end_margin)
    }

    /// Whether the point lies inside (boundary included).
    pub fn contains(&self, p: &Point) -> bool {
        match *self {
            Primitive::Sphere {
                center,
                radius,
                z_min,
                z_max,
            } => {
                p.z >= z_min
                    && p.z <= z_max
                    && p.distance_squared(&Point::from(center)) <= radius * radius
            }
            Primitive::Cylinder {
                center,
                radius,
                z_min,
                z_max,
            } => {
                p.z >= z_min
                    && p.z <= z_max
                    && (p.x - center[0]).powi(2) + (p.y - center[1]).powi(2) <= radius * radius
            }
            Primitive::Box {
                center,
                half_extents,
                yaw,
                z_min,
                z_max,
            } => {
                let [lx, ly] = to_box_frame(yaw, [p.x - center[0], p.y - center[1]]);
                p.z >= z_min
                    && p.z <= z_max
                    && lx.abs() <= half_extents[0]
                    && ly.abs() <= half_extents[1]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn prepared_occluders_give_every_verdict_of_the_exact_ray_tests() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut r = |lo: f32, hi: f32| rng.random_range(lo..hi);
        let mut blocked = 0;
        for _ in 0..200 {
            let prims: Vec<Primitive> = (0..4)
                .map(|k| {
                    let (x, y, z0) = (r(-0.3, 0.3), r(-0.3, 0.3), r(0.7, 0.8));
                    let z1 = z0 + r(0.0, 0.3);
                    match k % 3 {
                        0 => Primitive::Sphere {
                            center: [x, y, z0 + 0.05],
                            radius: r(0.01, 0.1),
                            z_min: z0,
                            z_max: z1,
                        },
                        1 => Primitive::Cylinder {
                            center: [x, y],
                            radius: r(0.01, 0.1),
                            z_min: z0,
                            z_max: z1,
                        },
                        _ => Primitive::Box {
                            center: [x, y],
                            half_extents: [r(0.005, 0.1), r(0.005, 0.1)],
                            yaw: r(-3.2, 3.2),
                            z_min: z0,
                            z_max: z1,
                        },
                    }
                })
                .collect();
            let occluders = Occluders::new(&prims);
            for _ in 0..200 {
                let point = Point::new(r(-0.4, 0.4), r(-0.4, 0.4), r(0.7, 1.0));
                let sensor = Point::new(r(-1.5, 1.5), r(-1.5, 1.5), r(1.0, 1.6));
                let margin = r(0.0, 0.01);
                let exact = SightLine::new(&point, &sensor, margin).is_some_and(|line| {
                    prims
                        .iter()
                        .any(|p| p.ray_hit(&line.start, &line.dir, line.length).is_some())
                });
                assert_eq!(occluders.block(&point, &sensor, margin), exact);
                blocked += exact as usize;
            }
        }
        // Both verdicts are common, so the comparison says something.
        assert!(
            (2_000..38_000).contains(&blocked),
            "{blocked} of 40000 blocked"
        );
    }

    fn shapes() -> Vec<Primitive> {
        vec![
            Primitive::Sphere {
                center: [0.1, -0.05, 0.85],
                radius: 0.07,
                z_min: 0.75,
                z_max: 0.9,
            },
            Primitive::Cylinder {
                center: [0.0, 0.1],
                radius: 0.03,
                z_min: 0.75,
                z_max: 0.91,
            },
            Primitive::Box {
                center: [-0.1, 0.0],
                half_extents: [0.05, 0.12],
                yaw: 0.5,
                z_min: 0.75,
                z_max: 1.0,
            },
        ]
    }

    fn shape_center(p: &Primitive) -> Point3<f32> {
        match *p {
            Primitive::Sphere { center, .. } => Point3::from(center),
            Primitive::Cylinder {
                center,
                z_min,
                z_max,
                ..
            }
            | Primitive::Box {
                center,
                z_min,
                z_max,
                ..
            } => Point3::new(center[0], center[1], (z_min + z_max) / 2.0),
        }
    }

    /// Brute force: march along the ray in 0.2 mm steps and report the first inside sample.
    fn march(p: &Primitive, o: &Point3<f32>, d: &Vector3<f32>, t_max: f32) -> Option<f32> {
        let step = 0.0002 / d.norm();
        let mut t = 0.0;
        while t <= t_max {
            if p.contains(&Point::from(o + d * t)) {
                return Some(t);
            }
            t += step;
        }
        None
    }

    #[test]
    fn ray_hits_agree_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for shape in shapes() {
            let (mut hits, mut n) = (0, 0);
            while n < 400 {
                // Rays from a sensor-like position toward random points near the shape.
                let o = Point3::new(
                    rng.random_range(0.6..1.0),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(0.8..1.5),
                );
                let c = shape_center(&shape);
                let target = Point3::new(
                    c.x + rng.random_range(-0.1..0.1),
                    c.y + rng.random_range(-0.1..0.1),
                    c.z + rng.random_range(-0.1..0.1),
                );
                let d = (target - o).normalize();
                let exact = shape.ray_hit(&o, &d, 2.0);
                let brute = march(&shape, &o, &d, 2.0);
                match (exact, brute) {
                    (Some(a), Some(b)) => {
                        assert!((a - b).abs() < 0.0005, "{shape:?}: exact {a}, brute {b}");
                        hits += 1;
                    }
                    (None, None) => {}
                    // A grazing ray may touch within one march step only.
                    (a, b) => {
                        let t = a.or(b).unwrap();
                        let p = Point::from(o + d * t);
                        let near_edge = [0.0002f32, -0.0002].iter().any(|&e| {
                            shape.contains(&Point::from(o + d * (t + e))) != shape.contains(&p)
                        });
                        assert!(near_edge, "{shape:?}: exact {a:?}, brute {b:?}");
                    }
                }
                n += 1;
            }
            assert!(hits > 80, "{shape:?}: only {hits} of the rays hit");
        }
    }

    #[test]
    fn occlusion_ignores_the_point_itself() {
        let c = Primitive::Cylinder {
            center: [0.0, 0.0],
            radius: 0.05,
            z_min: 0.0,
            z_max: 0.2,
        };
        let sensor = Point::new(1.0, 0.0, 0.5);
        assert!(
            !c.occludes(&Point::new(0.05, 0.0, 0.1), &sensor, 0.003),
            "front surface point"
        );
        assert!(
            c.occludes(&Point::new(-0.05, 0.0, 0.1), &sensor, 0.003),
            "back surface point"
        );
        assert!(
            c.occludes(&Point::new(-0.3, 0.0, 0.05), &sensor, 0.003),
            "behind"
        );
        assert!(!c.occludes(
            &Point::new(-0.3, 0.0, 0.05),
            &Point::new(-1.0, 0.0, 0.5),
            0.003
        ));
    }

    /// Any of several is each of them in turn: none blocks when there is none, and one that
    /// blocks among others that do not is enough.
    #[test]
    fn an_inflated_primitive_holds_what_lies_within_its_margin() {
        let shapes = [
            Primitive::Sphere {
                center: [0.0, 0.0, 0.1],
                radius: 0.05,
                z_min: 0.0,
                z_max: 0.12,
            },
            Primitive::Cylinder {
                center: [0.0, 0.0],
                radius: 0.05,
                z_min: 0.0,
                z_max: 0.12,
            },
            Primitive::Box {
                center: [0.0, 0.0],
                half_extents: [0.05, 0.03],
                yaw: 0.7,
                z_min: 0.0,
                z_max: 0.12,
            },
        ];
        for shape in shapes {
            let grown = shape.inflated(0.01);
            // Just outside the side (along the box's first axis after its yaw) and the top.
            let (s, c) = 0.7f32.sin_cos();
            let side = |r: f32| match shape {
                Primitive::Box { .. } => Point::new(c * r, s * r, 0.1),
                _ => Point::new(r, 0.0, 0.1),
            };
            assert!(
                !shape.contains(&side(0.055)) && grown.contains(&side(0.055)),
                "{shape:?}"
            );
            assert!(!grown.contains(&side(0.065)), "{shape:?}");
            let top = Point::new(0.0, 0.0, 0.125);
            let above = Point::new(0.0, 0.0, 0.135);
            assert!(!shape.contains(&top) && grown.contains(&top), "{shape:?}");
            assert!(!grown.contains(&above), "{shape:?}");
        }
    }

    #[test]
    fn any_occludes_is_occludes_for_each() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let all = shapes();
        let sensor = Point::new(1.0, 0.1, 1.2);
        let mut blocked = 0;
        for _ in 0..300 {
            let p = Point::new(
                rng.random_range(-0.4..0.2),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.75..1.0),
            );
            let each = all.iter().any(|s| s.occludes(&p, &sensor, 0.003));
            assert_eq!(Primitive::any_occludes(&all, &p, &sensor, 0.003), each);
            blocked += each as usize;
        }
        assert!(blocked > 20 && blocked < 280, "{blocked} of 300 blocked");
        assert!(!Primitive::any_occludes(
            [],
            &Point::new(0.0, 0.0, 0.0),
            &sensor,
            0.0
        ));
    }
}
