//! `command`: the planner's decision — a move, a grasp, or giving up (why in the payload, UTF-8);
//! in the log a `vantage_msgs/Command` and the grasp as a `PoseStamped`.

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use crate::log::codec::{
    decode, header, pose_of, transform_of, DecodeError, Encoder, LogMessage, Owned, RosStamp, Topic,
};
use crate::log::ros::{self, Pose};
use crate::messages::{Stamp, Transform, WirePose2};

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
    /// and pose of the most probable state (the next scan's target hint), or [`NO_CLASS`]
    /// when the planner believes no state (a search for the target, a look from a new side):
    /// then the hint stays where it was.
    pub class_index: u32,
    pub pose: WirePose2,
    pub grasp_pose: Transform,
    pub confidence: f32,
}

/// `CommandHeader::class_index` of a move that believes no state.
pub const NO_CLASS: u32 = u32::MAX;

// The log (DESIGN §5): its topics, its ROS 2 records, and the way back.

pub const COMMAND_TOPIC: Topic = Topic::new("/vantage/command", "vantage_msgs/Command");
pub const GRASP: Topic = Topic::new("/vantage/grasp", "geometry_msgs/PoseStamped");

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RosCommand {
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

/// The records of one command, and the grasp pose as a `PoseStamped`.
pub(crate) fn encode(enc: &mut Encoder, m: &Owned<CommandHeader, u8>) -> Vec<(Topic, Vec<u8>)> {
    let h = &m.header;
    let c = RosCommand {
        stamp: h.stamp.into(),
        kind: h.kind,
        theta: h.theta,
        torso: h.torso,
        expected_gain: h.expected_gain,
        cost: h.cost,
        class_index: h.class_index,
        class_name: enc.name(h.class_index),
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

pub(crate) fn decode_record(bytes: &[u8]) -> Result<Option<LogMessage>, DecodeError> {
    let c: RosCommand = decode(&COMMAND_TOPIC, bytes)?;
    Ok(Some(LogMessage::Command(Owned {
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
    })))
}

// What differs between two messages of the channel (a replay against its log), said as a
// person would check it; `publish_ns` is a send time and never counts.

/// The decision (kind, pose, gain, cost, confidence) and why.
pub fn differences(
    a: &Owned<CommandHeader, u8>,
    b: &Owned<CommandHeader, u8>,
    out: &mut Vec<String>,
) {
    let (wa, wb) = (&a.payload, &b.payload);
    let (a, b) = (&a.header, &b.header);
    let mut a = *a;
    a.stamp.publish_ns = b.stamp.publish_ns;
    if a != *b {
        out.push(format!(
            "kind {} to θ {:+.3} torso {:.3} class {} ({:.4}, {:.4}, {:+.3}) Δ {:.5} c {:.2} conf {:.3} → kind {} to θ {:+.3} torso {:.3} class {} ({:.4}, {:.4}, {:+.3}) Δ {:.5} c {:.2} conf {:.3}",
            a.kind, a.theta, a.torso, a.class_index, a.pose.x, a.pose.y, a.pose.yaw, a.expected_gain, a.cost, a.confidence,
            b.kind, b.theta, b.torso, b.class_index, b.pose.x, b.pose.y, b.pose.yaw, b.expected_gain, b.cost, b.confidence,
        ));
    }
    if wa != wb {
        out.push(format!(
            "why {:?} → {:?}",
            String::from_utf8_lossy(wa),
            String::from_utf8_lossy(wb)
        ));
    }
}
