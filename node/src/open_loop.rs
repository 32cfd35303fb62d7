//! The open loop of a source of real clouds (recorded files and bags, a ROS 2 topic): one view
//! at a time sent on `vantage/scan` in the pipeline's frame, and the planner's command for it
//! awaited; nothing moves. The `source` process and the bridge's `ros2source` share it.

use std::borrow::Cow;
use std::time::{Duration, Instant};

use anyhow::Result;
use cloud::Point;
use nalgebra::{Isometry3, Point3};
use pipeline::Scan;
use planner::Command;
use wire::messages::Stamp;
use wire::Services;
use world::{Rig, RobotPose};

use crate::channels::command::decision;
use crate::channels::{self, ScanChannel};
use crate::robot::RobotPorts;

/// What the planner said to a view.
pub enum Answer {
    /// It would move (said as a line); the next view comes.
    Move { line: String, command: Command },
    /// A grasp or a give-up: the run is decided.
    Ended { line: String, command: Command },
    /// Nothing within the wait.
    None,
    /// The graph is stopping.
    Stopped,
}

/// The scan port, the command port, and what every scan carries.
pub struct OpenLoop {
    services: Services,
    ports: RobotPorts,
    /// The target hint, in the pipeline's frame.
    hint: Point,
    /// The planner's rig: the robot pose in each scan is the sensor's place on it.
    rig: Option<Rig>,
    answer_within: Duration,
    /// Views sent so far (the next scan's sequence number is one more).
    pub sent: u64,
}

impl OpenLoop {
    /// Opens the ports of `prefix`'s graph and waits at most `wait_s` for a reader of the scans.
    pub fn open(
        prefix: &str,
        hint: Point,
        rig: Option<Rig>,
        wait_s: f64,
        answer_within_s: f64,
    ) -> Result<Self> {
        let answer_within = crate::flags::seconds(answer_within_s, "--answer-within")?;
        let services = Services::new(prefix)?;
        let ports = RobotPorts::open(&services, wait_s)?;
        Ok(Self {
            services,
            ports,
            hint,
            rig,
            answer_within,
            sent: 0,
        })
    }

    /// Whether the graph asked this process to stop.
    pub fn stopping(&self) -> bool {
        self.services.node.wait(Duration::ZERO).is_err()
    }

    /// The robot pose a sensor at `to_frame` is said to have: its bearing and height on the rig.
    pub fn robot_at(&self, to_frame: &Isometry3<f32>) -> RobotPose {
        let sensor = to_frame.transform_point(&Point3::origin());
        RobotPose {
            theta: sensor.y.atan2(sensor.x),
            torso: self.rig.map_or(0.0, |r| sensor.z - r.head_height),
        }
        .within_travel()
    }

    /// Sends one view — `points` in the sensor's frame, `to_frame` sensor → pipeline frame —
    /// and waits for the planner's command for it.
    pub fn offer(&mut self, points: &[Point], to_frame: Isometry3<f32>) -> Result<Answer> {
        let scan = Scan {
            points: Cow::Owned(segmenter::transform_points(points, &to_frame)),
            sensor_pose: to_frame,
            robot: self.robot_at(&to_frame),
            hint: self.hint,
        };
        self.sent += 1;
        channels::send::<ScanChannel>(
            &self.ports.scans,
            &scan,
            Stamp::new(self.sent, wire::services::monotonic_ns()),
        )?;
        self.answer(self.sent)
    }

    /// Waits for the command of scan `seq` (commands of earlier scans are passed over).
    fn answer(&self, seq: u64) -> Result<Answer> {
        let until = Instant::now() + self.answer_within;
        while Instant::now() < until {
            if self.stopping() {
                return Ok(Answer::Stopped);
            }
            let Some(c) = self.ports.commands.next(Duration::from_millis(200))? else {
                continue;
            };
            let h = *c.user_header();
            let decided = decision(&h, c.payload());
            drop(c);
            let Some(d) = decided.filter(|_| h.stamp.seq == seq) else {
                continue;
            };
            let line = match &d.command {
                Command::Move { to, cost, .. } => format!(
                    "would move to θ {:+.2}, torso {:.3} (cost {cost:.1} s)",
                    to.theta, to.torso
                ),
                Command::Grasp {
                    class_index,
                    pose,
                    confidence,
                    ..
                } => format!(
                    "grasp class {class_index} at ({:.3}, {:.3}, {:+.2}), confidence {confidence:.2}",
                    pose.x, pose.y, pose.yaw
                ),
                Command::GiveUp { why } => format!("gives up: {why}"),
            };
            let command = d.command;
            return Ok(match command {
                Command::Move { .. } => Answer::Move { line, command },
                _ => Answer::Ended { line, command },
            });
        }
        Ok(Answer::None)
    }
}
