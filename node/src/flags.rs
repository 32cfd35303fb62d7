//! Flags that name a point or a pose (`--hint x,y,z`, `--camera-pose x,y,z,qx,qy,qz,qw`), read
//! one way for every command and process that takes them.

use anyhow::{bail, Context as _, Result};
use cloud::Point;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// `N` comma-separated finite numbers; the error names the flag and the text.
pub fn floats<const N: usize>(text: &str, flag: &str) -> Result<[f32; N]> {
    let values: Vec<f32> = text
        .split(',')
        .map(|v| v.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{flag} {text:?}: expected {N} comma-separated numbers"))?;
    let arr: [f32; N] = values.try_into().map_err(|v: Vec<f32>| {
        anyhow::anyhow!("{flag} {text:?}: {} numbers, expected {N}", v.len())
    })?;
    if arr.iter().any(|v| !v.is_finite()) {
        bail!("{flag} {text:?}: every number must be finite");
    }
    Ok(arr)
}

/// A span of time given in seconds: finite and not negative, at most a day.
pub fn seconds(value: f64, flag: &str) -> Result<std::time::Duration> {
    if !value.is_finite() || !(0.0..=86_400.0).contains(&value) {
        bail!("{flag} {value}: expected seconds, 0 … 86400");
    }
    Ok(std::time::Duration::from_secs_f64(value))
}

/// `x,y,z`.
pub fn point(text: &str, flag: &str) -> Result<Point> {
    Ok(Point::from(floats::<3>(text, flag)?))
}

/// `x,y,z,qx,qy,qz,qw` as an isometry (the quaternion normalised; a zero one is an error).
pub fn pose(text: &str, flag: &str) -> Result<Isometry3<f32>> {
    let [x, y, z, qx, qy, qz, qw] = floats::<7>(text, flag)?;
    let q = Quaternion::new(qw, qx, qy, qz);
    if q.norm() < 1e-6 {
        bail!("{flag} {text:?}: the quaternion is zero");
    }
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// The text [`pose`] reads back to the same isometry (shortest round-trip digits).
pub fn pose_text(p: &Isometry3<f32>) -> String {
    let (t, q) = (p.translation.vector, p.rotation.quaternion());
    format!("{},{},{},{},{},{},{}", t.x, t.y, t.z, q.i, q.j, q.k, q.w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_and_poses_read_back_and_bad_text_says_why() {
        let p = pose("0.1,-2,3,0,0,0.3826834,0.9238795", "--p").unwrap();
        assert_eq!(pose(&pose_text(&p), "--p").unwrap(), p);
        assert_eq!(
            point("1, 2,3", "--hint").unwrap(),
            Point::new(1.0, 2.0, 3.0)
        );
        let e = point("1,2", "--hint").unwrap_err().to_string();
        assert!(e.contains("--hint") && e.contains("2 numbers"), "{e}");
        assert!(point("1,2,nan", "--hint").is_err());
        assert!(point("a,b,c", "--hint").is_err());
        let e = pose("0,0,0,0,0,0,0", "--p").unwrap_err().to_string();
        assert!(e.contains("zero"), "{e}");
        assert!(seconds(f64::INFINITY, "--wait").is_err() && seconds(-1.0, "--wait").is_err());
        assert_eq!(seconds(1.5, "--wait").unwrap().as_millis(), 1500);
    }
}
