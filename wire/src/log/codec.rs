//! The log's side of every channel (DESIGN §5), dispatched to each channel's module: a received sample, owned
//! ([`LogMessage`]), becomes CDR records on its channels; the records of one sample decode to
//! the same header and payload.

use serde::{Deserialize, Serialize};

use super::ros::{self, Header, PointCloud2, PointField, Pose, Quaternion, Time, Vec3};
use crate::channels::belief::{self, BELIEF_MARKERS, BELIEF_TOPIC};
use crate::channels::command::{self, COMMAND_TOPIC, GRASP};
use crate::channels::registrations::{self, REGISTRATIONS_TOPIC};
use crate::channels::scan::{self, SCAN_CLOUD, SCAN_INFO, TF};
use crate::channels::segments::{self, SEGMENTS_CLOUD, SEGMENTS_INFO, SEGMENTS_MARKERS};
use crate::messages::{
    BeliefHeader, CommandHeader, HypothesisRecord, LabelledPoint, Registration,
    RegistrationsHeader, ScanHeader, SegmentsHeader, Stamp, Transform, WirePoint,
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

impl Topic {
    pub const fn new(name: &'static str, ty: &'static str) -> Self {
        Self { name, ty }
    }
}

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
pub(crate) struct RosStamp {
    pub(crate) seq: u64,
    pub(crate) stamp_ns: u64,
    pub(crate) publish_ns: u64,
    pub(crate) schema_version: u32,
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

/// A pose as ROS 2 has it (`geometry_msgs/Pose`).
pub fn pose_of(t: &Transform) -> Pose {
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
pub(crate) fn transform_of(p: &Pose) -> Transform {
    let (t, q) = (p.position, p.orientation);
    Transform {
        translation: [t.x as f32, t.y as f32, t.z as f32],
        rotation_xyzw: [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
    }
}

pub(crate) fn header(stamp: &Stamp) -> Header {
    Header {
        stamp: Time::from_ns(stamp.stamp_ns),
        frame_id: WORLD_FRAME.into(),
    }
}

pub(crate) fn field(name: &str, offset: u32, datatype: u8) -> PointField {
    PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    }
}

pub(crate) fn xyz_fields() -> Vec<PointField> {
    vec![
        field("x", 0, ros::FLOAT32),
        field("y", 4, ros::FLOAT32),
        field("z", 8, ros::FLOAT32),
    ]
}

pub(crate) fn cloud(
    stamp: &Stamp,
    fields: Vec<PointField>,
    point_step: u32,
    data: Vec<u8>,
) -> PointCloud2 {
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

pub(crate) fn point_bytes(p: &Point, out: &mut Vec<u8>) {
    for v in [p.x, p.y, p.z] {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

pub(crate) fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

pub(crate) fn u32_at(b: &[u8], at: usize) -> u32 {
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

pub(crate) fn decode<T: serde::de::DeserializeOwned>(
    topic: &Topic,
    bytes: &[u8],
) -> Result<T, DecodeError> {
    ros::decode(bytes).map_err(|source| DecodeError::Cdr {
        topic: topic.name.into(),
        ty: topic.ty,
        cause: source,
    })
}

/// The points of a PointCloud2 as written here: little endian, x y z float32 at 0, 4, 8 (and a
/// uint32 `label` at 12 when `labelled`), dense.
pub(crate) fn cloud_points(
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
    pub(crate) table_z: f32,
}

impl Encoder {
    pub fn new(class_names: Vec<String>) -> Self {
        Self {
            class_names,
            table_z: 0.0,
        }
    }

    pub(crate) fn name(&self, class_index: u32) -> String {
        if class_index == crate::channels::command::NO_CLASS {
            return String::new();
        }
        self.class_names
            .get(class_index as usize)
            .cloned()
            .unwrap_or_else(|| format!("class {class_index}"))
    }

    /// The records of one message: (topic, CDR bytes), the service's main channel first.
    pub fn encode(&mut self, msg: &LogMessage) -> Vec<(Topic, Vec<u8>)> {
        match msg {
            LogMessage::Scan(m) => scan::encode(m),
            LogMessage::Segments(m) => segments::encode(self, m),
            LogMessage::Registrations(m) => registrations::encode(self, m),
            LogMessage::Belief(m) => belief::encode(self, m),
            LogMessage::Command(m) => command::encode(self, m),
        }
    }
}

pub(crate) fn delete_all(stamp: &Stamp) -> ros::Marker {
    ros::Marker {
        header: header(stamp),
        action: ros::DELETEALL,
        ..Default::default()
    }
}

/// Puts the records of the log back together into messages: a scan or segments message is
/// its cloud and its info record (same seq); the other services are one record each.
#[derive(Default)]
pub struct Assembler {
    scans: Halves<ScanHeader, WirePoint>,
    segments: Halves<SegmentsHeader, LabelledPoint>,
}

/// A message the log keeps as two records — its points and its info (the header) — put back
/// together by seq, whichever comes first.
pub(crate) struct Halves<H, T> {
    clouds: Vec<(u64, Vec<T>)>,
    infos: Vec<H>,
}

impl<H, T> Default for Halves<H, T> {
    fn default() -> Self {
        Self {
            clouds: Vec::new(),
            infos: Vec::new(),
        }
    }
}

impl<H: crate::Stamped, T> Halves<H, T> {
    /// The points of `seq`; the whole message once its info came too.
    fn cloud(&mut self, seq: u64, points: Vec<T>) -> Option<Owned<H, T>> {
        self.clouds.push((seq, points));
        self.complete(seq)
    }

    /// The info (header) of a message; the whole message once its points came too.
    fn info(&mut self, header: H) -> Option<Owned<H, T>> {
        let seq = header.stamp().seq;
        self.infos.push(header);
        self.complete(seq)
    }

    fn complete(&mut self, seq: u64) -> Option<Owned<H, T>> {
        let i = self.infos.iter().position(|h| h.stamp().seq == seq)?;
        let c = self.clouds.iter().position(|(s, _)| *s == seq)?;
        Some(Owned {
            header: self.infos.swap_remove(i),
            payload: self.clouds.swap_remove(c).1,
        })
    }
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
        match topic {
            t if t == scan::SCAN_CLOUD.name => {
                let points = scan::decode_cloud(bytes)?;
                Ok(self.scans.cloud(seq, points).map(LogMessage::Scan))
            }
            t if t == scan::SCAN_INFO.name => {
                let header = scan::decode_info(bytes)?;
                Ok(self.scans.info(header).map(LogMessage::Scan))
            }
            t if t == segments::SEGMENTS_CLOUD.name => {
                let points = segments::decode_cloud(bytes)?;
                Ok(self.segments.cloud(seq, points).map(LogMessage::Segments))
            }
            t if t == segments::SEGMENTS_INFO.name => {
                let header = segments::decode_info(topic, bytes)?;
                Ok(self.segments.info(header).map(LogMessage::Segments))
            }
            t if t == registrations::REGISTRATIONS_TOPIC.name => {
                registrations::decode_record(bytes)
            }
            t if t == belief::BELIEF_TOPIC.name => belief::decode_record(bytes),
            t if t == command::COMMAND_TOPIC.name => command::decode_record(bytes),
            _ => Ok(None),
        }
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
        "vantage_msgs/ScanInfo" => decode::<scan::ScanInfo>(t, bytes).map(drop),
        "vantage_msgs/SegmentsInfo" => decode::<segments::SegmentsInfo>(t, bytes).map(drop),
        "vantage_msgs/Registrations" => {
            decode::<registrations::RosRegistrations>(t, bytes).map(drop)
        }
        // Either layout a log may hold (see `belief::decode_record`).
        "vantage_msgs/Belief" => belief::decode_record(bytes).map(drop),
        "vantage_msgs/Command" => decode::<command::RosCommand>(t, bytes).map(drop),
        other => Err(DecodeError::Layout {
            topic: topic.into(),
            what: format!("no decoder for {other}"),
        }),
    }
}
