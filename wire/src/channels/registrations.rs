//! `registrations`: every class's fit to the target, one record per class (several for a
//! class with no revolve axis); in the log a
//! `vantage_msgs/Registrations`.

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use crate::log::codec::{decode, DecodeError, Encoder, LogMessage, Owned, RosStamp, Topic};
use crate::log::ros::{self};
use crate::messages::{Stamp, WirePose2};

/// `vantage/registrations`: one record per database class, several for a class with no revolve
/// axis (each distinct fit of the first view).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::RegistrationsHeader")]
pub struct RegistrationsHeader {
    pub stamp: Stamp,
}

#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Registration")]
pub struct Registration {
    /// Index of the class in the database both ends loaded.
    pub class_index: u32,
    pub pose: WirePose2,
    /// Mean Euclidean distance of corresponding points (m).
    pub fitness: f32,
    pub correspondences: u32,
    /// Bit k set when some matched template point carries symmetry label k.
    pub symmetry_labels: u32,
}

// The log (DESIGN §5): its topics, its ROS 2 records, and the way back.

pub const REGISTRATIONS_TOPIC: Topic =
    Topic::new("/vantage/registrations", "vantage_msgs/Registrations");

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RosRegistration {
    class_index: u32,
    class_name: String,
    x: f32,
    y: f32,
    yaw: f32,
    fitness: f32,
    correspondences: u32,
    symmetry_labels: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RosRegistrations {
    stamp: RosStamp,
    registrations: Vec<RosRegistration>,
}

/// The record of one registration: every class's fit.
pub(crate) fn encode(
    enc: &mut Encoder,
    m: &Owned<RegistrationsHeader, Registration>,
) -> Vec<(Topic, Vec<u8>)> {
    let r = RosRegistrations {
        stamp: m.header.stamp.into(),
        registrations: m
            .payload
            .iter()
            .map(|r| RosRegistration {
                class_index: r.class_index,
                class_name: enc.name(r.class_index),
                x: r.pose.x,
                y: r.pose.y,
                yaw: r.pose.yaw,
                fitness: r.fitness,
                correspondences: r.correspondences,
                symmetry_labels: r.symmetry_labels,
            })
            .collect(),
    };
    vec![(REGISTRATIONS_TOPIC, ros::encode(&r))]
}

pub(crate) fn decode_record(bytes: &[u8]) -> Result<Option<LogMessage>, DecodeError> {
    let r: RosRegistrations = decode(&REGISTRATIONS_TOPIC, bytes)?;
    Ok(Some(LogMessage::Registrations(Owned {
        header: RegistrationsHeader {
            stamp: r.stamp.into(),
        },
        payload: r
            .registrations
            .iter()
            .map(|x| Registration {
                class_index: x.class_index,
                pose: WirePose2 {
                    x: x.x,
                    y: x.y,
                    yaw: x.yaw,
                },
                fitness: x.fitness,
                correspondences: x.correspondences,
                symmetry_labels: x.symmetry_labels,
            })
            .collect(),
    })))
}

// What differs between two messages of the channel (a replay against its log), said as a
// person would check it; `publish_ns` is a send time and never counts.

/// Per class: pose, fitness, correspondences and symmetry labels.
pub fn differences(
    a: &Owned<RegistrationsHeader, Registration>,
    b: &Owned<RegistrationsHeader, Registration>,
    out: &mut Vec<String>,
) {
    let (a, b) = (&a.payload, &b.payload);
    if a.len() != b.len() {
        out.push(format!("{} classes → {}", a.len(), b.len()));
    }
    for (x, y) in a.iter().zip(b) {
        if x != y {
            out.push(format!(
                "class {}: ({:.4}, {:.4}, {:+.3}) e {:.5} n {} labels {:#b} → class {}: ({:.4}, {:.4}, {:+.3}) e {:.5} n {} labels {:#b}",
                x.class_index, x.pose.x, x.pose.y, x.pose.yaw, x.fitness, x.correspondences, x.symmetry_labels,
                y.class_index, y.pose.x, y.pose.y, y.pose.yaw, y.fitness, y.correspondences, y.symmetry_labels,
            ));
        }
    }
}
