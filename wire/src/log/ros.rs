//! ROS 2 message types as CDR sees them (serde structs in field order) and their `ros2msg`
//! schema texts, so that Foxglove, `ros2 bag`, mcap-ros2-support and rosbags read the log.
//!
//! Standard types follow ROS 2 Humble; `vantage_msgs` carries what no standard type does.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vec3,
    pub orientation: Quaternion,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    /// geometry_msgs/Transform has the layout of a Pose (translation, rotation).
    pub transform: Pose,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// sensor_msgs/PointField datatypes used here.
pub const FLOAT32: u8 = 7;
pub const UINT32: u8 = 6;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    pub is_dense: bool,
}

/// visualization_msgs/Marker types and actions used here.
pub const ARROW: i32 = 0;
pub const CUBE: i32 = 1;
pub const SPHERE: i32 = 2;
pub const CYLINDER: i32 = 3;
pub const TEXT_VIEW_FACING: i32 = 9;
pub const ADD: i32 = 0;
pub const DELETEALL: i32 = 3;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    pub kind: i32,
    pub action: i32,
    pub pose: Pose,
    pub scale: Vec3,
    pub color: ColorRgba,
    /// builtin_interfaces/Duration, the same layout as Time.
    pub lifetime: Time,
    pub frame_locked: bool,
    pub points: Vec<Vec3>,
    pub colors: Vec<ColorRgba>,
    pub text: String,
    pub mesh_resource: String,
    pub mesh_use_embedded_materials: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    pub markers: Vec<Marker>,
}

/// Message definitions by full name: standard ones as ROS 2 Humble ships them (comments cut),
/// then this project's.
const DEFINITIONS: &[(&str, &str)] = &[
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    (
        "std_msgs/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    ),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    (
        "geometry_msgs/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    ),
    (
        "geometry_msgs/PoseStamped",
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    ),
    (
        "geometry_msgs/Transform",
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    ),
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    ),
    (
        "tf2_msgs/TFMessage",
        "geometry_msgs/TransformStamped[] transforms\n",
    ),
    (
        "sensor_msgs/PointField",
        "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\n\
         uint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n",
    ),
    (
        "sensor_msgs/PointCloud2",
        "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n\
         bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
    ),
    (
        "visualization_msgs/Marker",
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
         int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
         int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\n\
         int32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\n\
         int32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\n\
         std_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n\
         geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring text\n\
         string mesh_resource\nbool mesh_use_embedded_materials\n",
    ),
    (
        "visualization_msgs/MarkerArray",
        "visualization_msgs/Marker[] markers\n",
    ),
    (
        "vantage_msgs/Stamp",
        "# The header every vantage message starts with (DESIGN §3).\nuint64 seq\nuint64 stamp_ns\n\
         uint64 publish_ns\nuint32 schema_version\n",
    ),
    (
        "vantage_msgs/ScanInfo",
        "# vantage/scan without its points (those are on /vantage/scan as PointCloud2).\n\
         vantage_msgs/Stamp stamp\nfloat32 robot_theta\nfloat32 robot_torso\n\
         geometry_msgs/Pose sensor_pose\ngeometry_msgs/Point target_hint\n",
    ),
    (
        "vantage_msgs/Primitive",
        "uint32 NONE=0\nuint32 SPHERE=1\nuint32 CYLINDER=2\nuint32 BOX=3\nuint32 kind\n\
         float32[3] center\nfloat32 radius\nfloat32[3] half_extents\nfloat32 yaw\nfloat32 z_min\n\
         float32 z_max\n",
    ),
    (
        "vantage_msgs/SegmentsInfo",
        "# vantage/segments without its points (those are on /vantage/segments as PointCloud2,\n\
         # label 0 target, 1 table, 2 + k obstacle k).\nvantage_msgs/Stamp stamp\n\
         geometry_msgs/Pose sensor_pose\nfloat32[4] table_plane\nfloat32 robot_theta\n\
         float32 robot_torso\nuint32 status\nvantage_msgs/Primitive[] primitives\n",
    ),
    (
        "vantage_msgs/Registration",
        "uint32 class_index\nstring class_name\nfloat32 x\nfloat32 y\nfloat32 yaw\nfloat32 fitness\n\
         uint32 correspondences\nuint32 symmetry_labels\n",
    ),
    (
        "vantage_msgs/Registrations",
        "vantage_msgs/Stamp stamp\nvantage_msgs/Registration[] registrations\n",
    ),
    (
        "vantage_msgs/Hypothesis",
        "uint32 class_index\nstring class_name\nfloat32 x\nfloat32 y\nfloat32 yaw\n\
         float64 probability\nfloat32 last_weight\nuint32 prior_flags\nbool asymmetric_seen\n",
    ),
    (
        "vantage_msgs/Belief",
        "vantage_msgs/Stamp stamp\nfloat32 mass\nfloat32 utility\nuint32 step\nuint32 initial_count\n\
         vantage_msgs/Hypothesis[] hypotheses\n",
    ),
    (
        "vantage_msgs/Command",
        "uint32 MOVE=0\nuint32 GRASP=1\nuint32 GIVE_UP=2\nuint32 UNKNOWN=3\n\
         vantage_msgs/Stamp stamp\nuint32 kind\nfloat32 theta\nfloat32 torso\n\
         float32 expected_gain\nfloat32 cost\nuint32 class_index\nstring class_name\nfloat32 x\n\
         float32 y\nfloat32 yaw\ngeometry_msgs/Pose grasp_pose\nfloat32 confidence\nstring why\n",
    ),
];

fn definition(name: &str) -> &'static str {
    DEFINITIONS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, d)| *d)
        .unwrap_or_else(|| panic!("no definition of {name}: add it to DEFINITIONS"))
}

/// The complex field types a definition uses, in order of first use.
fn dependencies(def: &str) -> impl Iterator<Item = &str> {
    def.lines()
        .filter(|l| !l.starts_with('#') && !l.contains('='))
        .filter_map(|l| l.split_whitespace().next())
        .map(|t| t.split('[').next().unwrap_or(t))
        .filter(|t| t.contains('/'))
}

/// The `ros2msg` schema of `name` (`pkg/Type`): its definition, then every type it depends on,
/// each after the `====` delimiter line.
pub fn schema(name: &str) -> String {
    let mut order: Vec<&str> = Vec::new();
    let mut stack: Vec<&str> = dependencies(definition(name)).collect();
    stack.reverse();
    while let Some(dep) = stack.pop() {
        if order.contains(&dep) {
            continue;
        }
        order.push(dep);
        let mut more: Vec<&str> = dependencies(definition(dep)).collect();
        more.reverse();
        stack.extend(more);
    }
    let mut text = definition(name).to_string();
    for dep in order {
        text.push_str(&"=".repeat(80));
        text.push_str("\nMSG: ");
        text.push_str(dep);
        text.push('\n');
        text.push_str(definition(dep));
    }
    text
}

/// The `ros2msg` schema name of a type: `pkg/msg/Type`.
pub fn schema_name(name: &str) -> String {
    let (pkg, ty) = name.split_once('/').expect("pkg/Type");
    format!("{pkg}/msg/{ty}")
}

/// CDR (little endian, with the 4-byte encapsulation header ROS 2 writes).
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    cdr::serialize::<_, _, cdr::CdrLe>(value, cdr::Infinite).expect("in-memory CDR cannot fail")
}

/// Reads what [`encode`] wrote, every length checked against the input first.
pub fn decode<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
) -> Result<T, super::cdr_read::CdrError> {
    super::cdr_read::from_bytes(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_list_each_dependency_once_after_the_main_definition() {
        let s = schema("visualization_msgs/MarkerArray");
        assert!(s.starts_with("visualization_msgs/Marker[] markers\n"));
        for dep in [
            "visualization_msgs/Marker",
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/Vector3",
            "std_msgs/ColorRGBA",
            "builtin_interfaces/Duration",
        ] {
            assert_eq!(s.matches(&format!("MSG: {dep}\n")).count(), 1, "{dep}");
        }
        assert_eq!(schema_name("tf2_msgs/TFMessage"), "tf2_msgs/msg/TFMessage");
        // Every definition's dependencies are defined.
        for (name, _) in DEFINITIONS {
            schema(name);
        }
    }

    #[test]
    fn cdr_matches_the_ros2_layout() {
        // A Header: encapsulation (00 01 00 00), sec, nanosec, string length with its NUL,
        // the bytes, the NUL.
        let h = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "ab".into(),
        };
        assert_eq!(
            encode(&h),
            [0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]
        );
        // A float64 after a bool is aligned to 8 from the start of the data (after the
        // encapsulation header).
        #[derive(Serialize)]
        struct S {
            b: bool,
            f: f64,
        }
        let e = encode(&S { b: true, f: 1.0 });
        assert_eq!(e.len(), 4 + 8 + 8);
        assert_eq!(decode::<Header>(&encode(&h)).unwrap(), h);
    }
}
