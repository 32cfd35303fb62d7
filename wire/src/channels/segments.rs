//! `segments`: the scan's points labelled table, target or obstacle k, the table plane and the
//! obstacle primitives; in the log a labelled `PointCloud2`, a `vantage_msgs/SegmentsInfo` and the
//! primitives as markers.

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use crate::log::codec::{
    cloud, cloud_points, decode, delete_all, field, header, point_bytes, pose_of, transform_of,
    xyz_fields, DecodeError, Encoder, Owned, RosStamp, Topic,
};
use crate::log::ros::{self, PointCloud2, Pose, Quaternion, Vec3};
use crate::messages::{Stamp, Transform, WirePoint};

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
    /// The scan's target hint (world frame), carried through for the planner: where to look
    /// for a target no view has shown yet.
    pub hint: [f32; 3],
}

impl SegmentsHeader {
    /// The table plane's height at (x, y); `None` for a plane that is not a table (vertical,
    /// or the zeros of a status-only message).
    pub fn table_z_at(&self, x: f32, y: f32) -> Option<f32> {
        let [a, b, c, d] = self.table_plane;
        (c.abs() > 1e-6).then(|| -(a * x + b * y + d) / c)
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

// The log (DESIGN §5): its topics, its ROS 2 records, and the way back.

pub const SEGMENTS_CLOUD: Topic = Topic::new("/vantage/segments", "sensor_msgs/PointCloud2");
pub const SEGMENTS_INFO: Topic = Topic::new("/vantage/segments/info", "vantage_msgs/SegmentsInfo");
pub const SEGMENTS_MARKERS: Topic = Topic::new(
    "/vantage/segments/markers",
    "visualization_msgs/MarkerArray",
);

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RosPrimitive {
    kind: u32,
    center: [f32; 3],
    radius: f32,
    half_extents: [f32; 3],
    yaw: f32,
    z_min: f32,
    z_max: f32,
}

/// The info record: version 2's fields, then the hint. CDR lays a nested struct's fields out
/// in order, as if they were this struct's own, so this is `vantage_msgs/SegmentsInfo` as its
/// schema text reads.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct SegmentsInfo {
    base: SegmentsInfoV2,
    /// Last, so that a log written before it had one still reads (as [`SegmentsInfoV2`]).
    hint: [f32; 3],
}

/// The info record of schema version 2 and before, without the hint: read back with a NaN
/// hint (the planner then has no place to look for a target no view showed).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct SegmentsInfoV2 {
    stamp: RosStamp,
    sensor_pose: Pose,
    table_plane: [f32; 4],
    robot_theta: f32,
    robot_torso: f32,
    status: u32,
    primitives: Vec<RosPrimitive>,
}

/// The records of one segmentation: the labelled cloud, its info, the primitives as markers.
pub(crate) fn encode(
    enc: &mut Encoder,
    m: &Owned<SegmentsHeader, LabelledPoint>,
) -> Vec<(Topic, Vec<u8>)> {
    let h = &m.header;
    let mut data = Vec::with_capacity(m.payload.len() * 16);
    for p in &m.payload {
        point_bytes(&p.point.0, &mut data);
        data.extend_from_slice(&p.label.to_le_bytes());
    }
    let mut fields = xyz_fields();
    fields.push(field("label", 12, ros::UINT32));
    let n = (h.primitive_count as usize).min(MAX_PRIMITIVES);
    let base = SegmentsInfoV2 {
        stamp: h.stamp.into(),
        sensor_pose: pose_of(&h.sensor_pose),
        table_plane: h.table_plane,
        robot_theta: h.robot_theta,
        robot_torso: h.robot_torso,
        status: h.status,
        primitives: h.primitives[..n]
            .iter()
            .map(|p| RosPrimitive {
                kind: p.kind,
                center: p.center,
                radius: p.radius,
                half_extents: p.half_extents,
                yaw: p.yaw,
                z_min: p.z_min,
                z_max: p.z_max,
            })
            .collect(),
    };
    let info = SegmentsInfo { base, hint: h.hint };
    if h.status == 0 {
        // The plane's height over the world origin: the table is level.
        if let Some(z) = h.table_z_at(0.0, 0.0) {
            enc.table_z = z;
        }
    }
    vec![
        (
            SEGMENTS_CLOUD,
            ros::encode(&cloud(&h.stamp, fields, 16, data)),
        ),
        (SEGMENTS_INFO, ros::encode(&info)),
        (
            SEGMENTS_MARKERS,
            ros::encode(&primitive_markers(&h.stamp, &h.primitives[..n])),
        ),
    ]
}

/// The labelled points of a segmentation's cloud record.
pub(crate) fn decode_cloud(bytes: &[u8]) -> Result<Vec<LabelledPoint>, DecodeError> {
    let c: PointCloud2 = decode(&SEGMENTS_CLOUD, bytes)?;
    let pts = cloud_points(&SEGMENTS_CLOUD, &c, true)?;
    Ok(pts
        .into_iter()
        .map(|(p, label)| LabelledPoint {
            point: WirePoint(p),
            label,
        })
        .collect())
}

/// The header of a segmentation's info record; more primitives than a header holds is an error.
pub(crate) fn decode_info(topic: &str, bytes: &[u8]) -> Result<SegmentsHeader, DecodeError> {
    let SegmentsInfo { base: i, hint } = match decode(&SEGMENTS_INFO, bytes) {
        Ok(i) => i,
        Err(e) => match decode::<SegmentsInfoV2>(&SEGMENTS_INFO, bytes) {
            Ok(base) => SegmentsInfo {
                base,
                hint: [f32::NAN; 3],
            },
            Err(_) => return Err(e),
        },
    };
    if i.primitives.len() > MAX_PRIMITIVES {
        return Err(DecodeError::Layout {
            topic: topic.into(),
            what: format!(
                "{} primitives, a message carries at most {MAX_PRIMITIVES}",
                i.primitives.len()
            ),
        });
    }
    let mut h = SegmentsHeader {
        stamp: i.stamp.into(),
        sensor_pose: transform_of(&i.sensor_pose),
        table_plane: i.table_plane,
        robot_theta: i.robot_theta,
        robot_torso: i.robot_torso,
        primitive_count: i.primitives.len() as u32,
        status: i.status,
        hint,
        ..Default::default()
    };
    for (slot, p) in h.primitives.iter_mut().zip(&i.primitives) {
        *slot = Primitive {
            kind: p.kind,
            center: p.center,
            radius: p.radius,
            half_extents: p.half_extents,
            yaw: p.yaw,
            z_min: p.z_min,
            z_max: p.z_max,
        };
    }
    Ok(h)
}

pub(crate) fn primitive_markers(stamp: &Stamp, prims: &[Primitive]) -> ros::MarkerArray {
    let mut markers = vec![delete_all(stamp)];
    for (i, p) in prims.iter().enumerate() {
        let height = f64::from(p.z_max - p.z_min);
        let centre_z = f64::from(p.z_min + p.z_max) / 2.0;
        let r = f64::from(p.radius);
        let (kind, scale, yaw) = match p.kind {
            k if k == PrimitiveKind::Sphere as u32 => (ros::SPHERE, [2.0 * r; 3], 0.0),
            k if k == PrimitiveKind::Cylinder as u32 => {
                (ros::CYLINDER, [2.0 * r, 2.0 * r, height], 0.0)
            }
            k if k == PrimitiveKind::Box as u32 => (
                ros::CUBE,
                [
                    2.0 * f64::from(p.half_extents[0]),
                    2.0 * f64::from(p.half_extents[1]),
                    height,
                ],
                p.yaw,
            ),
            _ => continue,
        };
        let z = if kind == ros::SPHERE {
            f64::from(p.center[2])
        } else {
            centre_z
        };
        let (s, c) = (yaw / 2.0).sin_cos();
        markers.push(ros::Marker {
            header: header(stamp),
            ns: "obstacles".into(),
            id: i as i32,
            kind,
            action: ros::ADD,
            pose: Pose {
                position: Vec3 {
                    x: p.center[0].into(),
                    y: p.center[1].into(),
                    z,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: s.into(),
                    w: c.into(),
                },
            },
            scale: Vec3 {
                x: scale[0],
                y: scale[1],
                z: scale[2],
            },
            color: ros::ColorRgba {
                r: 0.9,
                g: 0.4,
                b: 0.1,
                a: 0.5,
            },
            ..Default::default()
        });
    }
    ros::MarkerArray { markers }
}

// What differs between two messages of the channel (a replay against its log), said as a
// person would check it; `publish_ns` is a send time and never counts.

fn labels(points: &[LabelledPoint]) -> (usize, usize, usize) {
    let n = |f: &dyn Fn(u32) -> bool| points.iter().filter(|p| f(p.label)).count();
    (
        n(&|l| l == LABEL_TARGET),
        n(&|l| l == LABEL_TABLE),
        n(&|l| l >= LABEL_OBSTACLE_BASE),
    )
}

/// Status, label counts, points, table plane, primitives, and the poses and hint carried
/// through.
pub fn differences(
    a: &Owned<SegmentsHeader, LabelledPoint>,
    b: &Owned<SegmentsHeader, LabelledPoint>,
    out: &mut Vec<String>,
) {
    let (pa, pb) = (&a.payload, &b.payload);
    let (a, b) = (&a.header, &b.header);
    if a.status != b.status {
        out.push(format!("status {} → {}", a.status, b.status));
    }
    let (la, lb) = (labels(pa), labels(pb));
    if la != lb {
        out.push(format!(
            "points target/table/obstacles {}/{}/{} → {}/{}/{}",
            la.0, la.1, la.2, lb.0, lb.1, lb.2
        ));
    } else if pa != pb {
        let moved = pa.iter().zip(pb).filter(|(x, y)| x != y).count();
        out.push(format!("{moved} points differ (same counts per label)"));
    }
    if a.table_plane != b.table_plane {
        out.push(format!(
            "table plane {:?} → {:?}",
            a.table_plane, b.table_plane
        ));
    }
    let prims = |h: &SegmentsHeader| -> Vec<Primitive> {
        h.primitives[..(h.primitive_count as usize).min(h.primitives.len())].to_vec()
    };
    let (qa, qb) = (prims(a), prims(b));
    if qa.len() != qb.len() {
        out.push(format!("{} primitives → {}", qa.len(), qb.len()));
    }
    for (k, (x, y)) in qa.iter().zip(&qb).enumerate() {
        if x != y {
            out.push(format!(
                "primitive {k}: kind {} centre {:?} r {:.4} → kind {} centre {:?} r {:.4}",
                x.kind, x.center, x.radius, y.kind, y.center, y.radius
            ));
        }
    }
    if a.sensor_pose != b.sensor_pose
        || (a.robot_theta, a.robot_torso) != (b.robot_theta, b.robot_torso)
    {
        out.push("sensor or robot pose carried differently".into());
    }
    // Bit for bit: a log from before the hint was carried reads back NaN.
    if a.hint.map(f32::to_bits) != b.hint.map(f32::to_bits) {
        out.push(format!("hint {:?} → {:?}", a.hint, b.hint));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log written before the hint was carried (schema version 2) still reads: the same
    /// header, the hint NaN.
    #[test]
    fn an_info_record_without_the_hint_reads_back_with_a_nan_hint() {
        let old = SegmentsInfoV2 {
            table_plane: [0.0, 0.0, 1.0, -0.75],
            robot_theta: 0.4,
            status: SegmentStatus::TargetNotFound as u32,
            primitives: vec![RosPrimitive {
                kind: 1,
                radius: 0.05,
                ..Default::default()
            }],
            ..Default::default()
        };
        let h = decode_info(SEGMENTS_INFO.name, &ros::encode(&old)).unwrap();
        assert_eq!(h.table_plane, old.table_plane);
        assert_eq!((h.robot_theta, h.status, h.primitive_count), (0.4, 6, 1));
        assert!(h.hint.iter().all(|v| v.is_nan()));
        // A record of this version keeps its hint.
        let bytes = ros::encode(&SegmentsInfo {
            base: SegmentsInfoV2 {
                status: 6,
                ..Default::default()
            },
            hint: [0.1, -0.2, 0.8],
        });
        assert_eq!(
            decode_info(SEGMENTS_INFO.name, &bytes).unwrap().hint,
            [0.1, -0.2, 0.8]
        );
    }
}
