//! The plain messages between the stages, one per channel of the graph (scan, segments,
//! registrations, belief, command): what a step reads and writes, with no wire types. The
//! processes convert them to and from shared memory at the edge (`node`); the closed loop in
//! one process hands them on as they are.

use std::borrow::Cow;

use cloud::{Point, Pose2, Primitive};
use nalgebra::Isometry3;
use planner::Command;
use world::RobotPose;

/// One scan: world-frame points (NaN where there is no return), where the sensor was, the
/// robot's pose, and the point the target is believed to be at.
#[derive(Clone, Debug)]
pub struct Scan<'a> {
    /// Borrowed from shared memory in a process.
    pub points: Cow<'a, [Point]>,
    pub sensor_pose: Isometry3<f32>,
    pub robot: RobotPose,
    pub hint: Point,
}

/// A point with its segment label ([`Labelled::TARGET`], [`Labelled::TABLE`], or obstacle k at
/// [`Labelled::OBSTACLE_BASE`] + k). `repr(C)`: the wire's labelled point has this layout, so
/// a process reads a payload in place as `&[Labelled]`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Labelled {
    pub point: Point,
    pub label: u32,
}

impl Labelled {
    pub const TARGET: u32 = 0;
    pub const TABLE: u32 = 1;
    pub const OBSTACLE_BASE: u32 = 2;
}

/// Why a segments message has no target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SegmentStatus {
    #[default]
    Ok,
    EmptyScan,
    NoFinitePoints,
    BadHint,
    NoTable,
    NothingOnTable,
    TargetNotFound,
}

impl SegmentStatus {
    pub fn describe(self) -> &'static str {
        match self {
            SegmentStatus::Ok => "segmented",
            SegmentStatus::EmptyScan => "the scan is empty",
            SegmentStatus::NoFinitePoints => "no point of the scan is finite",
            SegmentStatus::BadHint => "the target hint is not a finite point",
            SegmentStatus::NoTable => "no table plane found",
            SegmentStatus::NothingOnTable => "nothing stands on the table",
            SegmentStatus::TargetNotFound => "no segment at the target hint",
        }
    }
}

/// Obstacle primitives one segments message carries at most (the wire's header holds this
/// many); the step keeps the first ones in both modes, so the two see the same obstacles.
pub const MAX_PRIMITIVES: usize = 16;

/// What a segmentation says besides its points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SegmentsInfo {
    pub status: SegmentStatus,
    /// The scan's sensor pose and robot pose, carried through for the stages after.
    pub sensor_pose: Isometry3<f32>,
    pub robot: RobotPose,
    /// Table plane a·x + b·y + c·z + d = 0 (zeros when there is none).
    pub table_plane: [f32; 4],
    /// At most [`MAX_PRIMITIVES`], obstacle k's at index k.
    pub primitives: Vec<Primitive>,
    /// The scan's target hint, carried through for the planner: where to look for a target
    /// no view has shown yet (NaN when a log from before it was kept says nothing).
    pub hint: Point,
}

impl SegmentsInfo {
    /// The table plane's height at (x, y); `None` for a plane that is not a table (vertical,
    /// or the zeros of a failed segmentation).
    pub fn table_z_at(&self, x: f32, y: f32) -> Option<f32> {
        let [a, b, c, d] = self.table_plane;
        (c.abs() > 1e-6).then(|| -(a * x + b * y + d) / c)
    }

    /// The table's height under `target` (at its centroid), as every stage takes it; the
    /// centroid's own height when there is no plane.
    pub fn table_z_under(&self, target: &[Point]) -> f32 {
        let c = cloud::centroid(target).unwrap_or_default();
        self.table_z_at(c.x, c.y).unwrap_or(c.z)
    }
}

/// One segmentation: borrowed from shared memory in a process, owned in the closed loop.
#[derive(Clone, Debug, Default)]
pub struct Segments<'a> {
    pub info: SegmentsInfo,
    pub points: Cow<'a, [Labelled]>,
}

impl Segments<'_> {
    pub fn ok(&self) -> bool {
        self.info.status == SegmentStatus::Ok
    }

    fn with_label(&self, keep: impl Fn(u32) -> bool) -> Vec<Point> {
        self.points
            .iter()
            .filter(|l| keep(l.label))
            .map(|l| l.point)
            .collect()
    }

    pub fn target(&self) -> Vec<Point> {
        self.with_label(|l| l == Labelled::TARGET)
    }

    pub fn table(&self) -> Vec<Point> {
        self.with_label(|l| l == Labelled::TABLE)
    }

    pub fn obstacles(&self) -> Vec<Point> {
        self.with_label(|l| l >= Labelled::OBSTACLE_BASE)
    }

    /// The same segmentation, owned (a second input held until its pair comes).
    pub fn into_owned(self) -> Segments<'static> {
        Segments {
            info: self.info,
            points: Cow::Owned(self.points.into_owned()),
        }
    }
}

impl Scan<'_> {
    pub fn into_owned(self) -> Scan<'static> {
        Scan {
            points: Cow::Owned(self.points.into_owned()),
            ..self
        }
    }
}

/// The planner's answer to one seq.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    pub command: Command,
    /// A give-up because nothing in the database fits the target (or it was never seen): the
    /// outcome is "unknown", not a failed search.
    pub unknown: bool,
    /// The most probable state (class, pose), with a move: the robot aims the next scan's hint
    /// at its centre.
    pub believed: Option<(usize, Pose2)>,
}
