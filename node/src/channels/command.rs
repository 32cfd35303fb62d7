//! `command`: the planner's decision — a move (with the state the next scan's hint aims at), a
//! grasp, or giving up (with why in the payload, as UTF-8).

use nalgebra::Isometry3;
use pipeline::Decision;
use planner::Command;
use wire::messages::{CommandHeader, CommandKind, Stamp, Transform, WirePose2, NO_CLASS};
use world::RobotPose;

use super::{Channel, Input, Output};

pub struct CommandChannel;

impl Channel for CommandChannel {
    const ID: Option<wire::ChannelId> = Some(wire::ChannelId::Command);
    type Payload = u8;
    type Header = CommandHeader;
}

fn why(d: &Decision) -> &[u8] {
    match &d.command {
        Command::GiveUp { why } => why.as_bytes(),
        _ => &[],
    }
}

impl Output for CommandChannel {
    type Plain<'a> = Decision;

    fn header(d: &Decision, stamp: Stamp) -> CommandHeader {
        let mut h = CommandHeader {
            stamp,
            ..Default::default()
        };
        match &d.command {
            Command::Move {
                to,
                expected_gain,
                cost,
            } => {
                h.kind = CommandKind::Move as u32;
                h.class_index = NO_CLASS;
                (h.theta, h.torso) = (to.theta, to.torso);
                h.expected_gain = *expected_gain as f32;
                h.cost = *cost;
            }
            Command::Grasp {
                class_index,
                pose,
                grasp,
                confidence,
                from,
                cost,
            } => {
                h.kind = CommandKind::Grasp as u32;
                (h.theta, h.torso) = (from.theta, from.torso);
                h.cost = *cost;
                h.class_index = *class_index as u32;
                h.pose = WirePose2::from(*pose);
                h.grasp_pose = Transform::from(*grasp);
                h.confidence = *confidence as f32;
            }
            Command::GiveUp { .. } => {
                h.kind = if d.unknown {
                    CommandKind::Unknown
                } else {
                    CommandKind::GiveUp
                } as u32;
            }
        }
        if let (Command::Move { .. }, Some((class_index, pose))) = (&d.command, d.believed) {
            h.class_index = class_index as u32;
            h.pose = WirePose2::from(pose);
        }
        h
    }

    fn len(d: &Decision) -> usize {
        why(d).len()
    }

    fn element(d: &Decision, i: usize) -> u8 {
        why(d)[i]
    }
}

impl Input for CommandChannel {
    type Plain<'a> = Decision;

    /// A command of a kind this build does not know is a give-up that says so.
    fn decode(h: &CommandHeader, payload: &[u8]) -> Decision {
        let why = String::from_utf8_lossy(payload).into_owned();
        let at = RobotPose {
            theta: h.theta,
            torso: h.torso,
        };
        let (command, unknown, believed) = match h.kind {
            k if k == CommandKind::Move as u32 => (
                Command::Move {
                    to: at,
                    expected_gain: h.expected_gain as f64,
                    cost: h.cost,
                },
                false,
                (h.class_index != NO_CLASS).then(|| (h.class_index as usize, h.pose.into())),
            ),
            k if k == CommandKind::Grasp as u32 => (
                Command::Grasp {
                    class_index: h.class_index as usize,
                    pose: h.pose.into(),
                    grasp: Isometry3::from(h.grasp_pose),
                    confidence: h.confidence as f64,
                    from: at,
                    cost: h.cost,
                },
                false,
                None,
            ),
            k if k == CommandKind::GiveUp as u32 => (Command::GiveUp { why }, false, None),
            k if k == CommandKind::Unknown as u32 => (Command::GiveUp { why }, true, None),
            k => (
                Command::GiveUp {
                    why: format!("a command of unknown kind {k}"),
                },
                false,
                None,
            ),
        };
        Decision {
            command,
            unknown,
            believed,
        }
    }

    fn into_owned(d: Decision) -> Decision {
        d
    }
}

/// A command as a robot takes it: decoded when it has this build's schema, `None` otherwise.
pub fn decision(h: &CommandHeader, payload: &[u8]) -> Option<Decision> {
    (h.stamp.schema_version == wire::messages::SCHEMA_VERSION)
        .then(|| CommandChannel::decode(h, payload))
}
