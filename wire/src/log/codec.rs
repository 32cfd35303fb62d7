//! Each service's messages as MCAP channels (DESIGN §5) and back: a received sample, owned
//! ([`LogMessage`]), becomes CDR records on its channels; the records of one sample decode to
//! the same header and payload.

use serde::{Deserialize, Serialize};

use super::ros::{self, Header, PointCloud2, PointField, Pose, Quaternion, Time, Vec3};
use crate::messages::{
    BeliefHeader, CommandHeader, CommandKind, HypothesisRecord, LabelledPoint, Primitive,
    PrimitiveKind, Registration, RegistrationsHeader, ScanHeader, SegmentsHeader, Stamp, Transform,
    WirePoint, WirePose2, MAX_PRIMITIVES,
};
use cloud::Point;

/// The world frame's name in headers and /tf.
pub const WORLD_FRAME: &str = "world";
pub const SENSOR_FRAME: &str = "head_camera";

/// One service's sample, copied out of shared memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Owned<H, T> {
    pub header: H,
    pub payload: Vec<T>,
}

/// A message of any service.
// The segments header (its fixed array of primitives) makes that variant large; messages are
// few and held in place, so boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum LogMessage {
    Scan(Owned<ScanHeader, WirePoint>),
    Segments(Owned<SegmentsHeader, LabelledPoint>),
    Registrations(Owned<RegistrationsHeader, Registration>),
    Belief(Owned<BeliefHeader, HypothesisRecord>),
    /// The payload is the give-up reason, UTF-8.
    Command(Owned<CommandHeader, u8>),
}

impl LogMessage {
    pub fn stamp(&self) -> &Stamp {
        match self {
            LogMessage::Scan(m) => &m.header.stamp,
            LogMessage::Segments(m) => &m.header.stamp,
            LogMessage::Registrations(m) => &m.header.stamp,
            LogMessage::Belief(m) => &m.header.stamp,
            LogMessage::Command(m) => &m.header.stamp,
        }
    }

    /// The channel it came on.
    pub fn channel(&self) -> crate::ChannelId {
        use crate::ChannelId;
        match self {
            LogMessage::Scan(_) => ChannelId::Scan,
            LogMessage::Segments(_) => ChannelId::Segments,
            LogMessage::Registrations(_) => ChannelId::Registrations,
            LogMessage::Belief(_) => ChannelId::Belief,
            LogMessage::Command(_) => ChannelId::Command,
        }
    }

    /// The service it came on (`scan`, `segments`, …).
    pub fn service(&self) -> &'static str {
        self.channel().name()
    }
}

/// A channel of the log: its topic and its message type (`pkg/Type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topic {
    pub name: &'static str,
    pub ty: &'static str,
}

pub const SCAN_CLOUD: Topic = Topic {
    name: "/vantage/scan",
    ty: "sensor_msgs/PointCloud2",
};
pub const SCAN_INFO: Topic = Topic {
    name: "/vantage/scan/info",
    ty: "vantage_msgs/ScanInfo",
};
pub const TF: Topic = Topic {
    name: "/tf",
    ty: "tf2_msgs/TFMessage",
};
pub const SEGMENTS_CLOUD: Topic = Topic {
    name: "/vantage/segments",
    ty: "sensor_msgs/PointCloud2",
};
pub const SEGMENTS_INFO: Topic = Topic {
    name: "/vantage/segments/info",
    ty: "vantage_msgs/SegmentsInfo",
};
pub const SEGMENTS_MARKERS: Topic = Topic {
    name: "/vantage/segments/markers",
    ty: "visualization_msgs/MarkerArray",
};
pub const REGISTRATIONS_TOPIC: Topic = Topic {
    name: "/vantage/registrations",
    ty: "vantage_msgs/Registrations",
};
pub const BELIEF_TOPIC: Topic = Topic {
    name: "/vantage/belief",
    ty: "vantage_msgs/Belief",
};
pub const BELIEF_MARKERS: Topic = Topic {
    name: "/vantage/belief/markers",
    ty: "visualization_msgs/MarkerArray",
};
pub const COMMAND_TOPIC: Topic = Topic {
    name: "/vantage/command",
    ty: "vantage_msgs/Command",
};
pub const GRASP: Topic = Topic {
    name: "/vantage/grasp",
    ty: "geometry_msgs/PoseStamped",
};

/// Every channel the recorder writes, registered up front so that a log lists them all.
pub const TOPICS: &[Topic] = &[
    SCAN_CLOUD,
    SCAN_INFO,
    TF,
    SEGMENTS_CLOUD,
    SEGMENTS_INFO,
    SEGMENTS_MARKERS,
    REGISTRATIONS_TOPIC,
    BELIEF_TOPIC,
    BELIEF_MARKERS,
    COMMAND_TOPIC,
    GRASP,
];

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosStamp {
    seq: u64,
    stamp_ns: u64,
    publish_ns: u64,
    schema_version: u32,
}

impl From<Stamp> for RosStamp {
    fn from(s: Stamp) -> Self {
        Self {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            publish_ns: s.publish_ns,
            schema_version: s.schema_version,
        }
    }
}

impl From<RosStamp> for Stamp {
    fn from(s: RosStamp) -> Self {
        Stamp {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            publish_ns: s.publish_ns,
            schema_version: s.schema_version,
            _pad: 0,
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct ScanInfo {
    stamp: RosStamp,
    robot_theta: f32,
    robot_torso: f32,
    sensor_pose: Pose,
    target_hint: Vec3,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosPrimitive {
    kind: u32,
    center: [f32; 3],
    radius: f32,
    half_extents: [f32; 3],
    yaw: f32,
    z_min: f32,
    z_max: f32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct SegmentsInfo {
    stamp: RosStamp,
    sensor_pose: Pose,
    table_plane: [f32; 4],
    robot_theta: f32,
    robot_torso: f32,
    status: u32,
    primitives: Vec<RosPrimitive>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosRegistration {
    class_index: u32,
    class_name: String,
    x: f32,
    y: f32,
    yaw: f32,
    fitness: f32,
    correspondences: u32,
    symmetry_labels: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosRegistrations {
    stamp: RosStamp,
    registrations: Vec<RosRegistration>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosHypothesis {
    class_index: u32,
    class_name: String,
    x: f32,
    y: f32,
    yaw: f32,
    probability: f64,
    last_weight: f32,
    prior_flags: u32,
    asymmetric_seen: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosBelief {
    stamp: RosStamp,
    mass: f32,
    utility: f32,
    step: u32,
    initial_count: u32,
    hypotheses: Vec<RosHypothesis>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosCommand {
    stamp: RosStamp,
    kind: u32,
    theta: f32,
    torso: f32,
    expected_gain: f32,
    cost: f32,
    class_index: u32,
    class_name: String,
    x: f32,
    y: f32,
    yaw: f32,
    grasp_pose: Pose,
    confidence: f32,
    why: String,
}

fn pose_of(t: &Transform) -> Pose {
    let [x, y, z] = t.translation.map(f64::from);
    let [qx, qy, qz, qw] = t.rotation_xyzw.map(f64::from);
    Pose {
        position: Vec3 { x, y, z },
        orientation: Quaternion {
            x: qx,
            y: qy,
            z: qz,
            w: qw,
        },
    }
}

/// f32 → f64 → f32 is exact, so a decoded transform is the recorded one bit for bit.
fn transform_of(p: &Pose) -> Transform {
    let (t, q) = (p.position, p.orientation);
    Transform {
        translation: [t.x as f32, t.y as f32, t.z as f32],
        rotation_xyzw: [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
    }
}

fn header(stamp: &Stamp) -> Header {
    Header {
        stamp: Time::from_ns(stamp.stamp_ns),
        frame_id: WORLD_FRAME.into(),
    }
}

fn field(name: &str, offset: u32, datatype: u8) -> PointField {
    PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    }
}

fn xyz_fields() -> Vec<PointField> {
    vec![
        field("x", 0, ros::FLOAT32),
        field("y", 4, ros::FLOAT32),
        field("z", 8, ros::FLOAT32),
    ]
}

fn cloud(stamp: &Stamp, fields: Vec<PointField>, point_step: u32, data: Vec<u8>) -> PointCloud2 {
    let width = (data.len() / point_step as usize) as u32;
    PointCloud2 {
        header: header(stamp),
        height: 1,
        width,
        fields,
        is_bigendian: false,
        point_step,
        row_step: width * point_step,
        data,
        is_dense: true,
    }
}

fn point_bytes(p: &Point, out: &mut Vec<u8>) {
    for v in [p.x, p.y, p.z] {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Why a record could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("{topic}: not valid CDR for {ty}: {cause}")]
    Cdr {
        topic: String,
        ty: &'static str,
        cause: super::cdr_read::CdrError,
    },
    #[error("{topic}: {what}")]
    Layout { topic: String, what: String },
}

fn decode<T: serde::de::DeserializeOwned>(topic: &Topic, bytes: &[u8]) -> Result<T, DecodeError> {
    ros::decode(bytes).map_err(|source| DecodeError::Cdr {
        topic: topic.name.into(),
        ty: topic.ty,
        cause: source,
    })
}

/// The points of a PointCloud2 as written here: little endian, x y z float32 at 0, 4, 8 (and a
/// uint32 `label` at 12 when `labelled`), dense.
fn cloud_points(
    topic: &Topic,
    c: &PointCloud2,
    labelled: bool,
) -> Result<Vec<(Point, u32)>, DecodeError> {
    let layout = |what: String| DecodeError::Layout {
        topic: topic.name.into(),
        what,
    };
    let step = if labelled { 16 } else { 12 };
    let mut want = xyz_fields();
    if labelled {
        want.push(field("label", 12, ros::UINT32));
    }
    if c.is_bigendian || c.point_step != step || c.fields != want {
        return Err(layout(format!(
            "point layout not the one vantage writes (point_step {}, {} fields)",
            c.point_step,
            c.fields.len()
        )));
    }
    let n = c.width as usize * c.height as usize;
    if c.data.len() != n * step as usize {
        return Err(layout(format!(
            "{} bytes of data for {n} points of {step} bytes",
            c.data.len()
        )));
    }
    Ok(c.data
        .chunks_exact(step as usize)
        .map(|b| {
            let p = Point::new(f32_at(b, 0), f32_at(b, 4), f32_at(b, 8));
            (p, if labelled { u32_at(b, 12) } else { 0 })
        })
        .collect())
}

/// Turns messages into records; it remembers the last table height for the hypothesis markers
/// and names classes for a person reading the log.
#[derive(Clone, Debug, Default)]
pub struct Encoder {
    pub class_names: Vec<String>,
    table_z: f32,
}

impl Encoder {
    pub fn new(class_names: Vec<String>) -> Self {
        Self {
            class_names,
            table_z: 0.0,
        }
    }

    fn name(&self, class_index: u32) -> String {
        self.class_names
            .get(class_index as usize)
            .cloned()
            .unwrap_or_else(|| format!("class {class_index}"))
    }

    /// The records of one message: (topic, CDR bytes), the service's main channel first.
    pub fn encode(&mut self, msg: &LogMessage) -> Vec<(Topic, Vec<u8>)> {
        match msg {
            LogMessage::Scan(m) => {
                let h = &m.header;
                let mut data = Vec::with_capacity(m.payload.len() * 12);
                for p in &m.payload {
                    point_bytes(&p.0, &mut data);
                }
                let [hx, hy, hz] = h.target_hint.map(f64::from);
                let info = ScanInfo {
                    stamp: h.stamp.into(),
                    robot_theta: h.robot_theta,
                    robot_torso: h.robot_torso,
                    sensor_pose: pose_of(&h.sensor_pose),
                    target_hint: Vec3 {
                        x: hx,
                        y: hy,
                        z: hz,
                    },
                };
                let tf = ros::TfMessage {
                    transforms: vec![ros::TransformStamped {
                        header: header(&h.stamp),
                        child_frame_id: SENSOR_FRAME.into(),
                        transform: pose_of(&h.sensor_pose),
                    }],
                };
                vec![
                    (
                        SCAN_CLOUD,
                        ros::encode(&cloud(&h.stamp, xyz_fields(), 12, data)),
                    ),
                    (SCAN_INFO, ros::encode(&info)),
                    (TF, ros::encode(&tf)),
                ]
            }
            LogMessage::Segments(m) => {
                let h = &m.header;
                let mut data = Vec::with_capacity(m.payload.len() * 16);
                for p in &m.payload {
                    point_bytes(&p.point.0, &mut data);
                    data.extend_from_slice(&p.label.to_le_bytes());
                }
                let mut fields = xyz_fields();
                fields.push(field("label", 12, ros::UINT32));
                let n = (h.primitive_count as usize).min(MAX_PRIMITIVES);
                let info = SegmentsInfo {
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
                if h.status == 0 {
                    // The plane's height over the world origin: the table is level.
                    if let Some(z) = h.table_z_at(0.0, 0.0) {
                        self.table_z = z;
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
            LogMessage::Registrations(m) => {
                let r = RosRegistrations {
                    stamp: m.header.stamp.into(),
                    registrations: m
                        .payload
                        .iter()
                        .map(|r| RosRegistration {
                            class_index: r.class_index,
                            class_name: self.name(r.class_index),
                            x: r.pose.x,
                            y: r.pose.y,
                            yaw: r.pose.yaw,
                            fitness: r.fitness,
                            correspondences: r.correspondences,
                            symmetry_labels: r.symmetry_labels,
                        })
                        .collect(),
                };
                vec![(REGISTRATIONS_TOPIC, ros::encode(&r))]
            }
            LogMessage::Belief(m) => {
                let h = &m.header;
                let b = RosBelief {
                    stamp: h.stamp.into(),
                    mass: h.mass,
                    utility: h.utility,
                    step: h.step,
                    initial_count: h.initial_count,
                    hypotheses: m
                        .payload
                        .iter()
                        .map(|x| RosHypothesis {
                            class_index: x.class_index,
                            class_name: self.name(x.class_index),
                            x: x.pose.x,
                            y: x.pose.y,
                            yaw: x.pose.yaw,
                            probability: x.probability,
                            last_weight: x.last_weight,
                            prior_flags: x.prior_flags,
                            asymmetric_seen: x.asymmetric_seen != 0,
                        })
                        .collect(),
                };
                let markers = self.hypothesis_markers(&h.stamp, &m.payload);
                vec![
                    (BELIEF_TOPIC, ros::encode(&b)),
                    (BELIEF_MARKERS, ros::encode(&markers)),
                ]
            }
            LogMessage::Command(m) => {
                let h = &m.header;
                let c = RosCommand {
                    stamp: h.stamp.into(),
                    kind: h.kind,
                    theta: h.theta,
                    torso: h.torso,
                    expected_gain: h.expected_gain,
                    cost: h.cost,
                    class_index: h.class_index,
                    class_name: self.name(h.class_index),
                    x: h.pose.x,
                    y: h.pose.y,
                    yaw: h.pose.yaw,
                    grasp_pose: pose_of(&h.grasp_pose),
                    confidence: h.confidence,
                    why: String::from_utf8_lossy(&m.payload).into_owned(),
                };
                let mut out = vec![(COMMAND_TOPIC, ros::encode(&c))];
                if h.kind == CommandKind::Grasp as u32 {
                    let grasp = ros::PoseStamped {
                        header: header(&h.stamp),
                        pose: pose_of(&h.grasp_pose),
                    };
                    out.push((GRASP, ros::encode(&grasp)));
                }
                out
            }
        }
    }

    fn hypothesis_markers(&self, stamp: &Stamp, hyps: &[HypothesisRecord]) -> ros::MarkerArray {
        let total: f64 = hyps.iter().map(|h| h.probability).sum();
        let mut markers = vec![delete_all(stamp)];
        for (i, h) in hyps.iter().enumerate() {
            let share = if total > 0.0 {
                h.probability / total
            } else {
                0.0
            };
            let (s, c) = (h.pose.yaw / 2.0).sin_cos();
            let pose = Pose {
                position: Vec3 {
                    x: h.pose.x.into(),
                    y: h.pose.y.into(),
                    z: f64::from(self.table_z) + 0.01,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: s.into(),
                    w: c.into(),
                },
            };
            // An arrow along the hypothesis's yaw, as opaque as it is probable.
            let color = ros::ColorRgba {
                r: 0.1,
                g: 0.4 + 0.6 * share as f32,
                b: 1.0 - share as f32,
                a: (0.15 + 0.85 * share) as f32,
            };
            markers.push(ros::Marker {
                header: header(stamp),
                ns: "hypotheses".into(),
                id: 2 * i as i32,
                kind: ros::ARROW,
                action: ros::ADD,
                pose,
                scale: Vec3 {
                    x: 0.12,
                    y: 0.01,
                    z: 0.01,
                },
                color,
                ..Default::default()
            });
            let mut label_pose = pose;
            label_pose.position.z += 0.05 + 0.03 * i as f64 % 0.3;
            markers.push(ros::Marker {
                header: header(stamp),
                ns: "hypothesis_labels".into(),
                id: 2 * i as i32 + 1,
                kind: ros::TEXT_VIEW_FACING,
                action: ros::ADD,
                pose: label_pose,
                scale: Vec3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.02,
                },
                color: ros::ColorRgba { a: 1.0, ..color },
                text: format!("{} {:.2}", self.name(h.class_index), share),
                ..Default::default()
            });
        }
        ros::MarkerArray { markers }
    }
}

fn delete_all(stamp: &Stamp) -> ros::Marker {
    ros::Marker {
        header: header(stamp),
        action: ros::DELETEALL,
        ..Default::default()
    }
}

fn primitive_markers(stamp: &Stamp, prims: &[Primitive]) -> ros::MarkerArray {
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

/// Puts the records of the log back together into messages: a scan or segments message is
/// its cloud and its info record (same seq); the other services are one record each.
#[derive(Default)]
pub struct Assembler {
    scan_clouds: Vec<(u64, Vec<WirePoint>)>,
    scan_infos: Vec<ScanHeader>,
    segment_clouds: Vec<(u64, Vec<LabelledPoint>)>,
    segment_infos: Vec<SegmentsHeader>,
}

fn take<T>(v: &mut Vec<(u64, T)>, seq: u64) -> Option<T> {
    let i = v.iter().position(|(s, _)| *s == seq)?;
    Some(v.swap_remove(i).1)
}

impl Assembler {
    /// Feeds one record (its topic, the seq the recorder put in the MCAP message's sequence,
    /// its bytes); returns a message when this record completes one. Records of topics that
    /// carry nothing new (markers, /tf, grasp) are skipped.
    pub fn push(
        &mut self,
        topic: &str,
        sequence: u32,
        bytes: &[u8],
    ) -> Result<Option<LogMessage>, DecodeError> {
        let seq = u64::from(sequence);
        Ok(match topic {
            t if t == SCAN_CLOUD.name => {
                let c: PointCloud2 = decode(&SCAN_CLOUD, bytes)?;
                let pts = cloud_points(&SCAN_CLOUD, &c, false)?;
                self.scan_clouds
                    .push((seq, pts.into_iter().map(|(p, _)| WirePoint(p)).collect()));
                self.complete_scan(seq)
            }
            t if t == SCAN_INFO.name => {
                let i: ScanInfo = decode(&SCAN_INFO, bytes)?;
                let h = &i.target_hint;
                self.scan_infos.push(ScanHeader {
                    stamp: i.stamp.into(),
                    robot_theta: i.robot_theta,
                    robot_torso: i.robot_torso,
                    sensor_pose: transform_of(&i.sensor_pose),
                    target_hint: [h.x as f32, h.y as f32, h.z as f32],
                });
                self.complete_scan(i.stamp.seq)
            }
            t if t == SEGMENTS_CLOUD.name => {
                let c: PointCloud2 = decode(&SEGMENTS_CLOUD, bytes)?;
                let pts = cloud_points(&SEGMENTS_CLOUD, &c, true)?;
                self.segment_clouds.push((
                    seq,
                    pts.into_iter()
                        .map(|(p, label)| LabelledPoint {
                            point: WirePoint(p),
                            label,
                        })
                        .collect(),
                ));
                self.complete_segments(seq)
            }
            t if t == SEGMENTS_INFO.name => {
                let i: SegmentsInfo = decode(&SEGMENTS_INFO, bytes)?;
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
                self.segment_infos.push(h);
                self.complete_segments(i.stamp.seq)
            }
            t if t == REGISTRATIONS_TOPIC.name => {
                let r: RosRegistrations = decode(&REGISTRATIONS_TOPIC, bytes)?;
                Some(LogMessage::Registrations(Owned {
                    header: RegistrationsHeader {
                        stamp: r.stamp.into(),
                    },
                    payload: r
                        .registrations
                        .iter()
                        .map(|x| Registration {
                            class_index: x.class_index,
                            pose: WirePose2 {
                                x: x.x,
                                y: x.y,
                                yaw: x.yaw,
                            },
                            fitness: x.fitness,
                            correspondences: x.correspondences,
                            symmetry_labels: x.symmetry_labels,
                        })
                        .collect(),
                }))
            }
            t if t == BELIEF_TOPIC.name => {
                let b: RosBelief = decode(&BELIEF_TOPIC, bytes)?;
                Some(LogMessage::Belief(Owned {
                    header: BeliefHeader {
                        stamp: b.stamp.into(),
                        mass: b.mass,
                        utility: b.utility,
                        step: b.step,
                        initial_count: b.initial_count,
                    },
                    payload: b
                        .hypotheses
                        .iter()
                        .map(|x| HypothesisRecord {
                            class_index: x.class_index,
                            pose: WirePose2 {
                                x: x.x,
                                y: x.y,
                                yaw: x.yaw,
                            },
                            probability: x.probability,
                            last_weight: x.last_weight,
                            prior_flags: x.prior_flags,
                            asymmetric_seen: x.asymmetric_seen as u32,
                            _pad: 0,
                        })
                        .collect(),
                }))
            }
            t if t == COMMAND_TOPIC.name => {
                let c: RosCommand = decode(&COMMAND_TOPIC, bytes)?;
                Some(LogMessage::Command(Owned {
                    header: CommandHeader {
                        stamp: c.stamp.into(),
                        kind: c.kind,
                        theta: c.theta,
                        torso: c.torso,
                        expected_gain: c.expected_gain,
                        cost: c.cost,
                        class_index: c.class_index,
                        pose: WirePose2 {
                            x: c.x,
                            y: c.y,
                            yaw: c.yaw,
                        },
                        grasp_pose: transform_of(&c.grasp_pose),
                        confidence: c.confidence,
                    },
                    payload: c.why.into_bytes(),
                }))
            }
            _ => None,
        })
    }

    fn complete_scan(&mut self, seq: u64) -> Option<LogMessage> {
        let i = self.scan_infos.iter().position(|h| h.stamp.seq == seq)?;
        let points = take(&mut self.scan_clouds, seq)?;
        let header = self.scan_infos.swap_remove(i);
        Some(LogMessage::Scan(Owned {
            header,
            payload: points,
        }))
    }

    fn complete_segments(&mut self, seq: u64) -> Option<LogMessage> {
        let i = self.segment_infos.iter().position(|h| h.stamp.seq == seq)?;
        let points = take(&mut self.segment_clouds, seq)?;
        let header = self.segment_infos.swap_remove(i);
        Some(LogMessage::Segments(Owned {
            header,
            payload: points,
        }))
    }
}

/// Every record of a topic that only shows things (markers, /tf, the grasp pose) must still
/// decode: a reader checks each channel with this.
pub fn check_decodes(topic: &str, bytes: &[u8]) -> Result<(), DecodeError> {
    let t = TOPICS
        .iter()
        .find(|t| t.name == topic)
        .ok_or_else(|| DecodeError::Layout {
            topic: topic.into(),
            what: "not a vantage topic".into(),
        })?;
    match t.ty {
        "sensor_msgs/PointCloud2" => decode::<PointCloud2>(t, bytes).map(drop),
        "tf2_msgs/TFMessage" => decode::<ros::TfMessage>(t, bytes).map(drop),
        "visualization_msgs/MarkerArray" => decode::<ros::MarkerArray>(t, bytes).map(drop),
        "geometry_msgs/PoseStamped" => decode::<ros::PoseStamped>(t, bytes).map(drop),
        "vantage_msgs/ScanInfo" => decode::<ScanInfo>(t, bytes).map(drop),
        "vantage_msgs/SegmentsInfo" => decode::<SegmentsInfo>(t, bytes).map(drop),
        "vantage_msgs/Registrations" => decode::<RosRegistrations>(t, bytes).map(drop),
        "vantage_msgs/Belief" => decode::<RosBelief>(t, bytes).map(drop),
        "vantage_msgs/Command" => decode::<RosCommand>(t, bytes).map(drop),
        other => Err(DecodeError::Layout {
            topic: topic.into(),
            what: format!("no decoder for {other}"),
        }),
    }
}
