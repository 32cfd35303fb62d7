//! `scan`: the robot's points in the world frame, its pose and the target hint.

use std::borrow::Cow;

use nalgebra::Isometry3;
use pipeline::Scan;
use wire::messages::{as_points, ScanHeader, Stamp, Transform, WirePoint};
use world::RobotPose;

use super::{Channel, Input, Output};

pub struct ScanChannel;

impl Channel for ScanChannel {
    const ID: Option<wire::ChannelId> = Some(wire::ChannelId::Scan);
    type Payload = WirePoint;
    type Header = ScanHeader;
}

impl Input for ScanChannel {
    type Plain<'a> = Scan<'a>;

    fn decode<'a>(h: &ScanHeader, payload: &'a [WirePoint]) -> Scan<'a> {
        Scan {
            points: Cow::Borrowed(as_points(payload)),
            sensor_pose: Isometry3::from(h.sensor_pose),
            robot: RobotPose {
                theta: h.robot_theta,
                torso: h.robot_torso,
            },
            hint: cloud::Point::from(h.target_hint),
        }
    }

    fn into_owned(scan: Scan<'_>) -> Scan<'static> {
        scan.into_owned()
    }
}

impl Output for ScanChannel {
    type Plain<'a> = Scan<'a>;

    fn header(s: &Scan<'_>, stamp: Stamp) -> ScanHeader {
        ScanHeader {
            stamp,
            robot_theta: s.robot.theta,
            robot_torso: s.robot.torso,
            sensor_pose: Transform::from(s.sensor_pose),
            target_hint: [s.hint.x, s.hint.y, s.hint.z],
        }
    }

    fn len(s: &Scan<'_>) -> usize {
        s.points.len()
    }

    fn element(s: &Scan<'_>, i: usize) -> WirePoint {
        WirePoint(s.points[i])
    }
}
