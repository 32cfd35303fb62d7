//! `scan`: the robot's points in the world frame, its pose, the sensor's pose and the target hint;
//! in the log a `PointCloud2`, a `vantage_msgs/ScanInfo` and `/tf`.

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use crate::log::codec::{
    cloud, cloud_points, decode, header, point_bytes, pose_of, transform_of, xyz_fields,
    DecodeError, Owned, RosStamp, Topic, SENSOR_FRAME,
};
use crate::log::ros::{self, PointCloud2, Pose, Vec3};
use crate::messages::{Stamp, Transform, WirePoint};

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

// The log (DESIGN §5): its topics, its ROS 2 records, and the way back.

pub const SCAN_CLOUD: Topic = Topic::new("/vantage/scan", "sensor_msgs/PointCloud2");
pub const SCAN_INFO: Topic = Topic::new("/vantage/scan/info", "vantage_msgs/ScanInfo");
pub const TF: Topic = Topic::new("/tf", "tf2_msgs/TFMessage");

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct ScanInfo {
    stamp: RosStamp,
    robot_theta: f32,
    robot_torso: f32,
    sensor_pose: Pose,
    target_hint: Vec3,
}

/// The records of one scan: the cloud, its info, the sensor's pose on /tf.
pub(crate) fn encode(m: &Owned<ScanHeader, WirePoint>) -> Vec<(Topic, Vec<u8>)> {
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

/// The points of a scan's cloud record.
pub(crate) fn decode_cloud(bytes: &[u8]) -> Result<Vec<WirePoint>, DecodeError> {
    let c: PointCloud2 = decode(&SCAN_CLOUD, bytes)?;
    let pts = cloud_points(&SCAN_CLOUD, &c, false)?;
    Ok(pts.into_iter().map(|(p, _)| WirePoint(p)).collect())
}

/// The header of a scan's info record.
pub(crate) fn decode_info(bytes: &[u8]) -> Result<ScanHeader, DecodeError> {
    let i: ScanInfo = decode(&SCAN_INFO, bytes)?;
    let h = &i.target_hint;
    Ok(ScanHeader {
        stamp: i.stamp.into(),
        robot_theta: i.robot_theta,
        robot_torso: i.robot_torso,
        sensor_pose: transform_of(&i.sensor_pose),
        target_hint: [h.x as f32, h.y as f32, h.z as f32],
    })
}

// What differs between two messages of the channel (a replay against its log), said as a
// person would check it; `publish_ns` is a send time and never counts.

/// The points.
pub fn differences(
    a: &Owned<ScanHeader, WirePoint>,
    b: &Owned<ScanHeader, WirePoint>,
    out: &mut Vec<String>,
) {
    if a.payload != b.payload {
        out.push(format!("{} points → {}", a.payload.len(), b.payload.len()));
    }
}
