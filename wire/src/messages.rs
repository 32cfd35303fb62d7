//! The message types of DESIGN §3: one user header per service, slices of records as payload.

use cloud::{Point, Pose2};
use iceoryx2::prelude::*;

/// Bumped whenever a message layout changes; a receiver rejects any other version.
pub const SCHEMA_VERSION: u32 = 5;

/// The fields every header starts with.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Stamp")]
pub struct Stamp {
    pub seq: u64,
    /// Sensor time of the scan this message derives from (ns).
    pub stamp_ns: u64,
    /// Monotonic clock just before send (ns); hand-off latency = receive time − this.
    pub publish_ns: u64,
    pub schema_version: u32,
    pub _pad: u32,
}

impl Stamp {
    pub fn new(seq: u64, stamp_ns: u64) -> Self {
        Self {
            seq,
            stamp_ns,
            publish_ns: 0,
            schema_version: SCHEMA_VERSION,
            _pad: 0,
        }
    }
}

/// A point on the wire: the cloud crate's point, unchanged. `repr(transparent)` makes a slice of
/// these and a slice of [`Point`] the same bytes, so payloads convert without a copy.
#[repr(transparent)]
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct WirePoint(pub Point);

// SAFETY: `Point` is `#[repr(C)]` of three f32: self-contained, no pointers, no Drop.
unsafe impl ZeroCopySend for WirePoint {
    unsafe fn type_name() -> &'static str {
        "vantage::Point"
    }
}

/// Views wire points as cloud points, in place.
pub fn as_points(wire: &[WirePoint]) -> &[Point] {
    // SAFETY: WirePoint is repr(transparent) over Point: same size, alignment and validity.
    unsafe { std::slice::from_raw_parts(wire.as_ptr().cast::<Point>(), wire.len()) }
}

/// A rigid transform: translation (m) and unit quaternion (x, y, z, w).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Transform")]
pub struct Transform {
    pub translation: [f32; 3],
    pub rotation_xyzw: [f32; 4],
}

impl From<nalgebra::Isometry3<f32>> for Transform {
    fn from(t: nalgebra::Isometry3<f32>) -> Self {
        let v = t.translation.vector;
        let q = t.rotation.quaternion();
        Self {
            translation: [v.x, v.y, v.z],
            rotation_xyzw: [q.i, q.j, q.k, q.w],
        }
    }
}

impl From<Transform> for nalgebra::Isometry3<f32> {
    fn from(t: Transform) -> Self {
        let [x, y, z] = t.translation;
        let [i, j, k, w] = t.rotation_xyzw;
        let q = nalgebra::Quaternion::new(w, i, j, k);
        // A unit quaternion sent by a process comes back bit for bit (normalising it again would
        // move its last bits, and the belief's camera with them); anything else is normalised.
        let rotation = if (q.norm() - 1.0).abs() < 1e-5 {
            nalgebra::UnitQuaternion::new_unchecked(q)
        } else {
            nalgebra::UnitQuaternion::from_quaternion(q)
        };
        nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(x, y, z), rotation)
    }
}

/// A planar pose on the wire.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Pose2")]
pub struct WirePose2 {
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
}

impl From<Pose2> for WirePose2 {
    fn from(p: Pose2) -> Self {
        Self {
            x: p.x,
            y: p.y,
            yaw: p.yaw,
        }
    }
}

impl From<WirePose2> for Pose2 {
    fn from(p: WirePose2) -> Self {
        Pose2::new(p.x, p.y, p.yaw)
    }
}

// Each channel's own header and payload live in its module (`crate::channels`); they are
// re-exported here, with the types every header shares, as the one list of what crosses a
// process boundary.
pub use crate::channels::belief::{BeliefHeader, HypothesisRecord};
pub use crate::channels::command::{CommandHeader, CommandKind, NO_CLASS};
pub use crate::channels::registrations::{Registration, RegistrationsHeader};
pub use crate::channels::scan::ScanHeader;
pub use crate::channels::segments::{
    LabelledPoint, Primitive, PrimitiveKind, SegmentStatus, SegmentsHeader, LABEL_OBSTACLE_BASE,
    LABEL_TABLE, LABEL_TARGET, MAX_PRIMITIVES,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_round_trip() {
        for p in [
            cloud::Primitive::Sphere {
                center: [0.1, 0.2, 0.8],
                radius: 0.05,
                z_min: 0.75,
                z_max: 0.85,
            },
            cloud::Primitive::Cylinder {
                center: [0.1, 0.2],
                radius: 0.03,
                z_min: 0.75,
                z_max: 0.9,
            },
            cloud::Primitive::Box {
                center: [0.1, 0.2],
                half_extents: [0.05, 0.02],
                yaw: 0.3,
                z_min: 0.75,
                z_max: 1.0,
            },
        ] {
            assert_eq!(Primitive::from(p).to_cloud(), Some(p));
        }
        assert_eq!(Primitive::default().to_cloud(), None);
    }

    #[test]
    fn layouts_are_fixed() {
        assert_eq!(std::mem::size_of::<WirePoint>(), 12);
        assert_eq!(std::mem::size_of::<Stamp>(), 32);
        assert_eq!(std::mem::size_of::<LabelledPoint>(), 16);
        assert_eq!(std::mem::size_of::<Primitive>(), 44);
        let pts = [WirePoint(Point::new(1.0, 2.0, 3.0))];
        assert_eq!(as_points(&pts)[0], Point::new(1.0, 2.0, 3.0));
    }
}
