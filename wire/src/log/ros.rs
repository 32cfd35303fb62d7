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

    /// Nanoseconds since the epoch; a time before it is 0.
    pub fn ns(&self) -> u64 {
        u64::try_from(self.sec).unwrap_or(0) * 1_000_000_000 + u64::from(self.nanosec)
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
pub const FLOAT64: u8 = 8;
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

impl PointCloud2 {
    /// The x, y and z of every point, row after row (`width × height` of them), from any layout
    /// a driver writes: float32 or float64 fields at any offset, padding within a point or a
    /// row, either byte order. An error says what about the layout is unusable.
    pub fn xyz(&self) -> Result<Vec<cloud::Point>, String> {
        let find = |name: &str| -> Result<(usize, u8), String> {
            let f = self
                .fields
                .iter()
                .find(|f| f.name == name)
                .ok_or_else(|| format!("no `{name}` field (fields: {})", self.field_names()))?;
            match f.datatype {
                FLOAT32 | FLOAT64 => Ok((f.offset as usize, f.datatype)),
                other => Err(format!(
                    "field `{name}` has datatype {other}; x, y and z must be float32 (7) or float64 (8)"
                )),
            }
        };
        let axes = [find("x")?, find("y")?, find("z")?];
        let (width, height) = (self.width as usize, self.height as usize);
        let step = self.point_step as usize;
        for (offset, ty) in axes {
            let size = if ty == FLOAT32 { 4 } else { 8 };
            if offset + size > step {
                return Err(format!(
                    "a field at byte {offset} of {size} bytes runs past point_step {step}"
                ));
            }
        }
        let row_len = width
            .checked_mul(step)
            .ok_or("width × point_step overflows")?;
        if height > 1 && (self.row_step as usize) < row_len {
            return Err(format!(
                "row_step {} is shorter than width {width} × point_step {step}",
                self.row_step
            ));
        }
        let need = match height {
            0 => 0,
            h => (h - 1)
                .checked_mul(self.row_step as usize)
                .and_then(|n| n.checked_add(row_len))
                .ok_or("height × row_step overflows")?,
        };
        if width == 0 || height == 0 {
            return Ok(Vec::new());
        }
        if self.data.len() < need {
            return Err(format!(
                "{} bytes of data for {height} rows of {width} points ({need} bytes needed)",
                self.data.len()
            ));
        }
        let big = self.is_bigendian;
        let value = |b: &[u8], (offset, ty): (usize, u8)| -> f32 {
            if ty == FLOAT32 {
                let a: [u8; 4] = b[offset..offset + 4].try_into().expect("4 bytes");
                if big {
                    f32::from_be_bytes(a)
                } else {
                    f32::from_le_bytes(a)
                }
            } else {
                let a: [u8; 8] = b[offset..offset + 8].try_into().expect("8 bytes");
                (if big {
                    f64::from_be_bytes(a)
                } else {
                    f64::from_le_bytes(a)
                }) as f32
            }
        };
        let mut points = Vec::with_capacity(width * height);
        for r in 0..height {
            let row = &self.data[r * self.row_step as usize..][..row_len];
            points.extend(row.chunks_exact(step).map(|b| {
                cloud::Point::new(value(b, axes[0]), value(b, axes[1]), value(b, axes[2]))
            }));
        }
        Ok(points)
    }

    fn field_names(&self) -> String {
        let names: Vec<&str> = self.fields.iter().map(|f| f.name.as_str()).collect();
        if names.is_empty() {
            "none".into()
        } else {
            names.join(" ")
        }
    }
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
         float32 robot_torso\nuint32 status\nvantage_msgs/Primitive[] primitives\n\
         # the scan's target hint (world frame), where the planner looks for a target not yet seen\n\
         float32[3] hint\n",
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
         float64 probability\nfloat32 last_weight\nuint32 prior_flags\nbool asymmetric_seen\nbool moved\n\
         # the pose it was spawned at: the centre of its sector of rotations\n\
         float32 anchor_x\nfloat32 anchor_y\nfloat32 anchor_yaw\n\
         # the views (bit 0 the latest) it fitted within accept_error, and clearly worse\n\
         uint32 fitted\nuint32 misfitted\n",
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

    /// A driver's layout: x y z float32, 4 bytes of padding, rgb, in rows with 8 bytes of
    /// padding at their end; the same points as float64 big endian.
    #[test]
    fn a_cloud_of_any_layout_gives_its_points() {
        let pts = [
            [1.0f32, 2.0, 3.0],
            [f32::NAN, 0.5, -0.25],
            [4.0, 5.0, 6.0],
            [7.0, 8.0, 9.0],
        ];
        let field = |name: &str, offset, datatype| PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        };
        let mut data = Vec::new();
        for row in pts.chunks(2) {
            for p in row {
                for v in p {
                    data.extend_from_slice(&v.to_le_bytes());
                }
                data.extend_from_slice(&[0; 4]);
                data.extend_from_slice(&0x00ff8040u32.to_le_bytes());
            }
            data.extend_from_slice(&[0xee; 8]);
        }
        let c = PointCloud2 {
            height: 2,
            width: 2,
            fields: vec![
                field("x", 0, FLOAT32),
                field("y", 4, FLOAT32),
                field("z", 8, FLOAT32),
                field("rgb", 16, FLOAT32),
            ],
            point_step: 20,
            row_step: 48,
            data,
            ..Default::default()
        };
        let got = c.xyz().unwrap();
        let same = |a: &[cloud::Point]| {
            a.len() == 4
                && a.iter().zip(&pts).all(|(p, q)| {
                    [p.x, p.y, p.z]
                        .iter()
                        .zip(q)
                        .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()))
                })
        };
        assert!(same(&got), "{got:?}");

        let mut data = Vec::new();
        for p in &pts {
            for v in [p[2], p[0], p[1]] {
                data.extend_from_slice(&f64::from(v).to_be_bytes());
            }
        }
        let c64 = PointCloud2 {
            height: 1,
            width: 4,
            fields: vec![
                field("z", 0, FLOAT64),
                field("x", 8, FLOAT64),
                field("y", 16, FLOAT64),
            ],
            is_bigendian: true,
            point_step: 24,
            row_step: 96,
            data,
            ..Default::default()
        };
        assert!(same(&c64.xyz().unwrap()));

        // What is wrong is said, never a panic.
        let short = PointCloud2 {
            data: c.data[..80].to_vec(),
            ..c.clone()
        };
        assert!(short.xyz().unwrap_err().contains("80 bytes"));
        let no_z = PointCloud2 {
            fields: c.fields[..2].to_vec(),
            ..c.clone()
        };
        assert!(no_z.xyz().unwrap_err().contains("no `z` field"));
        let ints = PointCloud2 {
            fields: vec![
                field("x", 0, UINT32),
                field("y", 4, FLOAT32),
                field("z", 8, FLOAT32),
            ],
            ..c.clone()
        };
        assert!(ints.xyz().unwrap_err().contains("datatype 6"));
        let zero_step = PointCloud2 {
            point_step: 0,
            ..c.clone()
        };
        assert!(zero_step.xyz().unwrap_err().contains("point_step 0"));
        let huge = PointCloud2 {
            width: u32::MAX,
            height: u32::MAX,
            row_step: u32::MAX,
            ..c
        };
        assert!(huge.xyz().is_err());
    }
}
