//! The built-in kitchen objects, made procedurally at real sizes as closed triangle meshes.
//!
//! Pairs that look alike while the handle is hidden — frying pan and bowl, mug and drinking
//! glass — are the ambiguity the whole system exists to resolve.

use nalgebra::Point3;

use crate::mesh::{revolve, sweep, Mesh};

/// Segments around the axis: fine enough that faceting (r·(1 − cos(π/n)) < 0.4 mm at the
/// largest radius) stays far below the sensor noise.
const SEGMENTS: usize = 64;

/// Names of the built-in objects, in database order.
pub const BUILTIN_NAMES: [&str; 6] = [
    "frying_pan",
    "saucepan",
    "bowl",
    "mug",
    "drinking_glass",
    "plate",
];

pub fn builtin_mesh(name: &str) -> Option<Mesh> {
    Some(match name {
        "frying_pan" => frying_pan(),
        "saucepan" => saucepan(),
        "bowl" => bowl(),
        "mug" => mug(),
        "drinking_glass" => drinking_glass(),
        "plate" => plate(),
        _ => return None,
    })
}

/// Profile of an open vessel with a flat bottom: outer wall from (r_bottom, 0) up to
/// (r_top, height) along `wall`, inner wall offset by `thickness`. The wall shape is
/// r(s) = r_bottom + (r_top − r_bottom)·wall(s) for s in 0…1.
fn vessel(
    r_bottom: f32,
    r_top: f32,
    height: f32,
    thickness: f32,
    bottom: f32,
    wall: fn(f32) -> f32,
) -> Mesh {
    const STEPS: usize = 12;
    let r_at = |s: f32| r_bottom + (r_top - r_bottom) * wall(s);
    let mut profile = vec![(0.0, 0.0)];
    for i in 0..=STEPS {
        let s = i as f32 / STEPS as f32;
        profile.push((r_at(s), height * s));
    }
    // Down the inside, from the rim to the inner bottom.
    for i in (0..=STEPS).rev() {
        let s = i as f32 / STEPS as f32;
        let z = bottom + (height - bottom) * s;
        profile.push((r_at(z / height) - thickness, z));
    }
    profile.push((0.0, bottom));
    revolve(&profile, SEGMENTS)
}

/// A straight bar handle along +x (object frame), from radius `from` to `from + length`,
/// starting at height `z` and rising at `rise` radians; `width` × `thickness` section.
fn bar_handle(from: f32, length: f32, z: f32, rise: f32, width: f32, thickness: f32) -> Mesh {
    let (w, t) = (width / 2.0, thickness / 2.0);
    let section = [(-w, -t), (w, -t), (w, t), (-w, t)];
    let end = Point3::new(from + length * rise.cos(), 0.0, z + length * rise.sin());
    sweep(&section, &[Point3::new(from, 0.0, z), end])
}

fn frying_pan() -> Mesh {
    // 26 cm pan, 5 cm deep, 19 cm handle.
    let (r_top, height, thickness) = (0.13, 0.05, 0.004);
    let mut m = vessel(0.11, r_top, height, thickness, thickness, |s| s);
    m.append(&bar_handle(
        r_top - thickness / 2.0,
        0.19,
        height - 0.012,
        0.17,
        0.028,
        0.014,
    ));
    m
}

fn saucepan() -> Mesh {
    // 18 cm pot, 10 cm deep, 16 cm handle.
    let (r, height, thickness) = (0.09, 0.10, 0.003);
    let mut m = vessel(r, r, height, thickness, thickness, |s| s);
    m.append(&bar_handle(
        r - thickness / 2.0,
        0.16,
        height - 0.015,
        0.12,
        0.026,
        0.012,
    ));
    m
}

fn bowl() -> Mesh {
    // 23 cm bowl, 7.5 cm deep, rounded wall.
    vessel(0.05, 0.115, 0.075, 0.004, 0.006, |s| s.sqrt())
}

fn mug() -> Mesh {
    // 8.2 cm × 9.5 cm mug with a C-shaped loop handle in the xz-plane.
    let (r, height, thickness) = (0.041, 0.095, 0.004);
    let mut m = vessel(r, r, height, thickness, 0.006, |s| s);
    let (zc, reach, half_height) = (0.05, 0.03, 0.03);
    let path: Vec<Point3<f32>> = (0..=16)
        .map(|i| {
            let phi = -std::f32::consts::FRAC_PI_2 + std::f32::consts::PI * i as f32 / 16.0;
            Point3::new(
                r - thickness / 2.0 + reach * phi.cos(),
                0.0,
                zc + half_height * phi.sin(),
            )
        })
        .collect();
    let section = [
        (-0.006, -0.004),
        (0.006, -0.004),
        (0.006, 0.004),
        (-0.006, 0.004),
    ];
    m.append(&sweep(&section, &path));
    m
}

fn drinking_glass() -> Mesh {
    // 7 cm × 12 cm tumbler, slightly flared, thick base.
    vessel(0.03, 0.036, 0.12, 0.0025, 0.012, |s| s)
}

fn plate() -> Mesh {
    // 25 cm plate, 2 cm high, on a 14 cm foot.
    vessel(0.07, 0.125, 0.02, 0.004, 0.004, |s| s * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_rests_on_the_table_at_real_size() {
        for name in BUILTIN_NAMES {
            let m = builtin_mesh(name).unwrap();
            let (lo, hi) = m.bounds().unwrap();
            assert!(lo.z.abs() < 1e-6, "{name} rests on z = 0");
            let extent = (hi - lo).norm();
            assert!((0.08..0.6).contains(&extent), "{name}: {extent} m across");
            assert!(m.to_trimesh().is_some(), "{name} is a valid TriMesh");
        }
        // The handle sticks out on +x only.
        let (lo, hi) = builtin_mesh("frying_pan").unwrap().bounds().unwrap();
        assert!(hi.x > 0.3 && lo.x > -0.131);
    }
}
