//! `segments`: the scan's points labelled table, target or obstacle k, the table plane and the
//! obstacle primitives.

use std::borrow::Cow;

use cloud::Point;
use nalgebra::Isometry3;
use pipeline::{Labelled, SegmentStatus, Segments, SegmentsInfo};
use wire::messages::{
    LabelledPoint, SegmentStatus as WireStatus, SegmentsHeader, Stamp, Transform, WirePoint,
    LABEL_OBSTACLE_BASE, LABEL_TABLE, LABEL_TARGET, MAX_PRIMITIVES,
};
use world::RobotPose;

use super::{Channel, Input, Output};

// The plain labelled point is read in place from the wire's: the same layout, the same labels,
// the same room for primitives.
const _: () = {
    assert!(std::mem::size_of::<Labelled>() == std::mem::size_of::<LabelledPoint>());
    assert!(std::mem::align_of::<Labelled>() == std::mem::align_of::<LabelledPoint>());
    assert!(std::mem::offset_of!(Labelled, label) == std::mem::offset_of!(LabelledPoint, label));
    assert!(Labelled::TARGET == LABEL_TARGET);
    assert!(Labelled::TABLE == LABEL_TABLE);
    assert!(Labelled::OBSTACLE_BASE == LABEL_OBSTACLE_BASE);
    assert!(pipeline::channels::MAX_PRIMITIVES == MAX_PRIMITIVES);
};

/// The payload as plain labelled points, in place.
pub fn as_labelled(wire: &[LabelledPoint]) -> &[Labelled] {
    // SAFETY: both are repr(C) of a repr(transparent) `cloud::Point` and a u32, with the size,
    // alignment and field offsets asserted above; every bit pattern is valid for both.
    unsafe { std::slice::from_raw_parts(wire.as_ptr().cast::<Labelled>(), wire.len()) }
}

pub struct SegmentsChannel;

impl Channel for SegmentsChannel {
    const ID: Option<wire::ChannelId> = Some(wire::ChannelId::Segments);
    type Payload = LabelledPoint;
    type Header = SegmentsHeader;
}

fn status_from_wire(s: u32) -> SegmentStatus {
    const OK: u32 = WireStatus::Ok as u32;
    const EMPTY: u32 = WireStatus::EmptyScan as u32;
    const NON_FINITE: u32 = WireStatus::NoFinitePoints as u32;
    const BAD_HINT: u32 = WireStatus::BadHint as u32;
    const NO_TABLE: u32 = WireStatus::NoTable as u32;
    const NOTHING: u32 = WireStatus::NothingOnTable as u32;
    match s {
        OK => SegmentStatus::Ok,
        EMPTY => SegmentStatus::EmptyScan,
        NON_FINITE => SegmentStatus::NoFinitePoints,
        BAD_HINT => SegmentStatus::BadHint,
        NO_TABLE => SegmentStatus::NoTable,
        NOTHING => SegmentStatus::NothingOnTable,
        // Target not found, a schema mismatch, or a status this build does not know: no target.
        _ => SegmentStatus::TargetNotFound,
    }
}

fn status_to_wire(s: SegmentStatus) -> WireStatus {
    match s {
        SegmentStatus::Ok => WireStatus::Ok,
        SegmentStatus::EmptyScan => WireStatus::EmptyScan,
        SegmentStatus::NoFinitePoints => WireStatus::NoFinitePoints,
        SegmentStatus::BadHint => WireStatus::BadHint,
        SegmentStatus::NoTable => WireStatus::NoTable,
        SegmentStatus::NothingOnTable => WireStatus::NothingOnTable,
        SegmentStatus::TargetNotFound => WireStatus::TargetNotFound,
    }
}

impl Input for SegmentsChannel {
    type Plain<'a> = Segments<'a>;

    fn decode<'a>(h: &SegmentsHeader, payload: &'a [LabelledPoint]) -> Segments<'a> {
        Segments {
            info: SegmentsInfo {
                status: status_from_wire(h.status),
                sensor_pose: Isometry3::from(h.sensor_pose),
                robot: RobotPose {
                    theta: h.robot_theta,
                    torso: h.robot_torso,
                },
                table_plane: h.table_plane,
                primitives: h.cloud_primitives(),
                hint: Point::new(h.hint[0], h.hint[1], h.hint[2]),
            },
            points: Cow::Borrowed(as_labelled(payload)),
        }
    }

    fn into_owned(s: Segments<'_>) -> Segments<'static> {
        s.into_owned()
    }
}

impl Output for SegmentsChannel {
    type Plain<'a> = Segments<'a>;

    fn header(s: &Segments<'_>, stamp: Stamp) -> SegmentsHeader {
        let info = &s.info;
        let mut h = SegmentsHeader {
            stamp,
            sensor_pose: Transform::from(info.sensor_pose),
            table_plane: info.table_plane,
            robot_theta: info.robot.theta,
            robot_torso: info.robot.torso,
            status: status_to_wire(info.status) as u32,
            hint: [info.hint.x, info.hint.y, info.hint.z],
            ..Default::default()
        };
        for (slot, p) in h.primitives.iter_mut().zip(&info.primitives) {
            *slot = (*p).into();
        }
        h.primitive_count = info.primitives.len().min(MAX_PRIMITIVES) as u32;
        h
    }

    fn len(s: &Segments<'_>) -> usize {
        s.points.len()
    }

    fn element(s: &Segments<'_>, i: usize) -> LabelledPoint {
        let l = s.points[i];
        LabelledPoint {
            point: WirePoint(l.point),
            label: l.label,
        }
    }
}
