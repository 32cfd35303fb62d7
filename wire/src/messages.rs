//! The message types of DESIGN §3: one user header per service, slices of records as payload.

use cloud::{Point, Pose2};
use iceoryx2::prelude::*;

/// Bumped whenever a message layout changes; a receiver rejects any other version.
pub const SCHEMA_VERSION: u32 = 2;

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
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(x, y, z),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, i, j, k)),
        )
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

/// `vantage/scan`: points in the world frame.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::ScanHeader")]
pub struct ScanHeader {
    pub stamp: Stamp,
    /// Robot base angle on its circle (rad) and torso height (m).
    pub robot_theta: f32,
    pub robot_torso: f32,
    /// Camera to world, optical frame.
    pub sensor_pose: Transform,
    /// A point on or near the target (world frame), as the user pointed at it.
    pub target_hint: [f32; 3],
}

/// Most obstacle primitives a segments message carries.
pub const MAX_PRIMITIVES: usize = 16;

#[repr(u32)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub enum PrimitiveKind {
    #[default]
    None = 0,
    Sphere = 1,
    Cylinder = 2,
    Box = 3,
}

/// An obstacle primitive. Sphere: `center`, `radius`; cylinder: vertical axis through
/// `center` (x, y), `radius`; box: `center`, `half_extents`, `yaw`. Every kind is bounded by
/// the slab `z_min … z_max`.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Primitive")]
pub struct Primitive {
    /// A [`PrimitiveKind`] as u32.
    pub kind: u32,
    pub center: [f32; 3],
    pub radius: f32,
    pub half_extents: [f32; 3],
    pub yaw: f32,
    pub z_min: f32,
    pub z_max: f32,
}

impl From<cloud::Primitive> for Primitive {
    fn from(p: cloud::Primitive) -> Self {
        let mut w = Primitive::default();
        match p {
            cloud::Primitive::Sphere {
                center,
                radius,
                z_min,
                z_max,
            } => {
                w.kind = PrimitiveKind::Sphere as u32;
                (w.center, w.radius) = (center, radius);
                (w.z_min, w.z_max) = (z_min, z_max);
            }
            cloud::Primitive::Cylinder {
                center,
                radius,
                z_min,
                z_max,
            } => {
                w.kind = PrimitiveKind::Cylinder as u32;
                (w.center, w.radius) = ([center[0], center[1], (z_min + z_max) / 2.0], radius);
                (w.z_min, w.z_max) = (z_min, z_max);
            }
            cloud::Primitive::Box {
                center,
                half_extents,
                yaw,
                z_min,
                z_max,
            } => {
                w.kind = PrimitiveKind::Box as u32;
                w.center = [center[0], center[1], (z_min + z_max) / 2.0];
                w.half_extents = [half_extents[0], half_extents[1], (z_max - z_min) / 2.0];
                (w.yaw, w.z_min, w.z_max) = (yaw, z_min, z_max);
            }
        }
        w
    }
}

impl Primitive {
    /// The primitive back in the cloud crate's terms; `None` for an unknown kind (a message of
    /// another version, or an empty slot).
    pub fn to_cloud(&self) -> Option<cloud::Primitive> {
        let (center, radius, z_min, z_max) = (self.center, self.radius, self.z_min, self.z_max);
        Some(match self.kind {
            k if k == PrimitiveKind::Sphere as u32 => cloud::Primitive::Sphere {
                center,
                radius,
                z_min,
                z_max,
            },
            k if k == PrimitiveKind::Cylinder as u32 => cloud::Primitive::Cylinder {
                center: [center[0], center[1]],
                radius,
                z_min,
                z_max,
            },
            k if k == PrimitiveKind::Box as u32 => cloud::Primitive::Box {
                center: [center[0], center[1]],
                half_extents: [self.half_extents[0], self.half_extents[1]],
                yaw: self.yaw,
                z_min,
                z_max,
            },
            _ => return None,
        })
    }
}

/// `vantage/segments`: labelled points of the scan.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::SegmentsHeader")]
pub struct SegmentsHeader {
    pub stamp: Stamp,
    /// The scan's sensor pose, carried through for the stages that orient normals.
    pub sensor_pose: Transform,
    /// Table plane a·x + b·y + c·z + d = 0.
    pub table_plane: [f32; 4],
    /// The robot pose of the scan, carried through for the planner (θ rad, torso m).
    pub robot_theta: f32,
    pub robot_torso: f32,
    pub primitive_count: u32,
    /// A [`SegmentStatus`] as u32: non-zero when the segmenter found no target.
    pub status: u32,
    pub primitives: [Primitive; MAX_PRIMITIVES],
}

impl SegmentsHeader {
    /// The table plane's height at (x, y); `None` for a plane that is not a table (vertical,
    /// or the zeros of a status-only message).
    pub fn table_z_at(&self, x: f32, y: f32) -> Option<f32> {
        let [a, b, c, d] = self.table_plane;
        (c.abs() > 1e-6).then(|| -(a * x + b * y + d) / c)
    }

    /// The table's height under the target segment (at its centroid), as every stage takes
    /// it; the centroid's own height when there is no plane.
    pub fn table_z_under(&self, target: &[cloud::Point]) -> f32 {
        let c = cloud::centroid(target).unwrap_or_default();
        self.table_z_at(c.x, c.y).unwrap_or(c.z)
    }

    /// The obstacle primitives it carries.
    pub fn cloud_primitives(&self) -> Vec<cloud::Primitive> {
        let n = (self.primitive_count as usize).min(self.primitives.len());
        self.primitives[..n]
            .iter()
            .filter_map(|p| p.to_cloud())
            .collect()
    }
}

/// Why a segments message has no target (`SegmentsHeader::status`).
#[repr(u32)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub enum SegmentStatus {
    #[default]
    Ok = 0,
    EmptyScan = 1,
    NoFinitePoints = 2,
    BadHint = 3,
    NoTable = 4,
    NothingOnTable = 5,
    TargetNotFound = 6,
    /// The scan's schema version is not this build's.
    SchemaMismatch = 7,
}

/// Segment label of a point: target, table, or obstacle k (k from 0).
pub const LABEL_TARGET: u32 = 0;
pub const LABEL_TABLE: u32 = 1;
pub const LABEL_OBSTACLE_BASE: u32 = 2;

#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::LabelledPoint")]
pub struct LabelledPoint {
    pub point: WirePoint,
    pub label: u32,
}

/// `vantage/registrations`: one record per database class.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::RegistrationsHeader")]
pub struct RegistrationsHeader {
    pub stamp: Stamp,
}

#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Registration")]
pub struct Registration {
    /// Index of the class in the database both ends loaded.
    pub class_index: u32,
    pub pose: WirePose2,
    /// Mean Euclidean distance of corresponding points (m).
    pub fitness: f32,
    pub correspondences: u32,
    /// Bit k set when some matched template point carries symmetry label k.
    pub symmetry_labels: u32,
}

/// `vantage/belief`: the hypotheses and the utility.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::BeliefHeader")]
pub struct BeliefHeader {
    pub stamp: Stamp,
    pub mass: f32,
    pub utility: f32,
    pub step: u32,
    /// N: hypotheses at the first view (the stop rule scales Q by it).
    pub initial_count: u32,
}

#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Hypothesis")]
pub struct HypothesisRecord {
    pub class_index: u32,
    pub pose: WirePose2,
    /// Unnormalised probability p(φ), in full: the planner's choices and the stop rule must
    /// be the same as the belief's own.
    pub probability: f64,
    pub last_weight: f32,
    /// Bit 0 collision, 1 visibility, 2 table occlusion, 3 unexplained points: the priors
    /// violated last step.
    pub prior_flags: u32,
    /// Non-zero when some view showed the asymmetric part where this hypothesis puts it.
    pub asymmetric_seen: u32,
    pub _pad: u32,
}

#[repr(u32)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub enum CommandKind {
    #[default]
    Move = 0,
    Grasp = 1,
    GiveUp = 2,
    /// Given up because no database class fits the target (the outcome "unknown").
    Unknown = 3,
}

/// `vantage/command`; the payload is UTF-8 text: why, for a give-up, empty otherwise.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::CommandHeader")]
pub struct CommandHeader {
    pub stamp: Stamp,
    /// A [`CommandKind`] as u32.
    pub kind: u32,
    /// Move: target base angle (rad) and torso height (m), expected gain Δ(a) and cost c(a).
    /// Grasp: where to stand to grasp, and the cost of getting there.
    pub theta: f32,
    pub torso: f32,
    pub expected_gain: f32,
    pub cost: f32,
    /// Grasp: class, object pose, gripper pose in the world frame, confidence. Move: the class
    /// and pose of the most probable state (the next scan's target hint).
    pub class_index: u32,
    pub pose: WirePose2,
    pub grasp_pose: Transform,
    pub confidence: f32,
}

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
