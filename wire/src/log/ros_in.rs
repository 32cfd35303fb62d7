//! ROS 2 messages that came over the network (`vantage run --source ros2:TOPIC`): a
//! `sensor_msgs/PointCloud2` or a `tf2_msgs/TFMessage` sample taken apart with every length
//! checked, and what cannot be used said and counted by kind — never a panic, never a guess.

use super::ros::{self, PointCloud2, TfMessage};

/// The largest sample taken (bytes of CDR): a 1920 × 1080 cloud of 32-byte points is 66 MB;
/// anything above this is more likely a wrong topic or a hostile sender than a camera.
pub const MAX_SAMPLE_BYTES: usize = 128 << 20;

/// Why a sample was not used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Rejected {
    #[error("{bytes} bytes, more than the {MAX_SAMPLE_BYTES} taken")]
    Oversized { bytes: usize },
    /// It does not decode as the type (cut short, lengths that do not fit, another type).
    #[error("does not decode as {ty}: {why}")]
    Malformed { ty: &'static str, why: String },
    /// It decodes but cannot be used (a cloud without float x, y, z; data shorter than its
    /// rows).
    #[error("{0}")]
    Unusable(String),
}

/// A cloud sample: the message (its header, layout and data) and its points, in its frame.
pub struct CloudSample {
    pub message: PointCloud2,
    pub points: Vec<cloud::Point>,
}

impl CloudSample {
    /// Its frame (`header.frame_id`, a leading slash dropped as tf2 does).
    pub fn frame(&self) -> &str {
        self.message.header.frame_id.trim_start_matches('/')
    }
}

fn checked(cdr: &[u8]) -> Result<(), Rejected> {
    if cdr.len() > MAX_SAMPLE_BYTES {
        return Err(Rejected::Oversized { bytes: cdr.len() });
    }
    Ok(())
}

/// A `sensor_msgs/PointCloud2` sample (CDR with its 4-byte encapsulation header).
pub fn cloud_sample(cdr: &[u8]) -> Result<CloudSample, Rejected> {
    checked(cdr)?;
    let message = ros::decode::<PointCloud2>(cdr).map_err(|e| Rejected::Malformed {
        ty: "sensor_msgs/PointCloud2",
        why: e.to_string(),
    })?;
    let points = message.xyz().map_err(Rejected::Unusable)?;
    if points.is_empty() {
        return Err(Rejected::Unusable("a cloud of no points".into()));
    }
    Ok(CloudSample { message, points })
}

/// A `tf2_msgs/TFMessage` sample (CDR with its 4-byte encapsulation header).
pub fn tf_sample(cdr: &[u8]) -> Result<TfMessage, Rejected> {
    checked(cdr)?;
    ros::decode::<TfMessage>(cdr).map_err(|e| Rejected::Malformed {
        ty: "tf2_msgs/TFMessage",
        why: e.to_string(),
    })
}

/// Samples taken and dropped, by kind, and the last reason of each kind (said once in a while,
/// not once a sample: a camera at 30 Hz on a wrong topic would flood the terminal).
#[derive(Clone, Debug, Default)]
pub struct Intake {
    pub used: u64,
    pub oversized: u64,
    pub malformed: u64,
    pub unusable: u64,
    pub last_rejection: Option<String>,
}

impl Intake {
    pub fn reject(&mut self, r: &Rejected) {
        match r {
            Rejected::Oversized { .. } => self.oversized += 1,
            Rejected::Malformed { .. } => self.malformed += 1,
            Rejected::Unusable(_) => self.unusable += 1,
        }
        self.last_rejection = Some(r.to_string());
    }

    pub fn dropped(&self) -> u64 {
        self.oversized + self.malformed + self.unusable
    }

    /// `12 used, 3 dropped (1 oversized, 2 malformed, 0 unusable; last: …)`.
    pub fn line(&self) -> String {
        let mut s = format!("{} used, {} dropped", self.used, self.dropped());
        if self.dropped() > 0 {
            s += &format!(
                " ({} oversized, {} malformed, {} unusable; last: {})",
                self.oversized,
                self.malformed,
                self.unusable,
                self.last_rejection.as_deref().unwrap_or("")
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::{encode, Header, PointField, Time, FLOAT32};

    fn cloud(n: usize) -> PointCloud2 {
        let fields = ["x", "y", "z"]
            .iter()
            .enumerate()
            .map(|(i, name)| PointField {
                name: name.to_string(),
                offset: 4 * i as u32,
                datatype: FLOAT32,
                count: 1,
            })
            .collect();
        let data = (0..n * 3).flat_map(|i| (i as f32).to_le_bytes()).collect();
        PointCloud2 {
            header: Header {
                stamp: Time::from_ns(5),
                frame_id: "/camera".into(),
            },
            height: 1,
            width: n as u32,
            fields,
            is_bigendian: false,
            point_step: 12,
            row_step: 12 * n as u32,
            data,
            is_dense: true,
        }
    }

    #[test]
    fn a_cloud_decodes_with_its_points_and_frame() {
        let s = cloud_sample(&encode(&cloud(4))).unwrap();
        assert_eq!(s.points.len(), 4);
        assert_eq!(s.points[1], cloud::Point::new(3.0, 4.0, 5.0));
        assert_eq!(s.frame(), "camera");
    }

    #[test]
    fn every_kind_of_bad_sample_is_named_and_counted() {
        let mut intake = Intake::default();
        let good = encode(&cloud(4));
        // Cut short anywhere, or another type entirely: malformed.
        for cut in [0, 3, 4, 20, good.len() - 1] {
            let r = cloud_sample(&good[..cut]).err().unwrap();
            assert!(matches!(r, Rejected::Malformed { .. }), "{cut}: {r}");
            intake.reject(&r);
        }
        let tf = encode(&TfMessage::default());
        assert!(matches!(
            cloud_sample(&tf).err().unwrap(),
            Rejected::Malformed { .. }
        ));
        // Big-endian CDR is not read (said, not guessed).
        let mut be = good.clone();
        be[1] = 0;
        assert!(cloud_sample(&be)
            .err()
            .unwrap()
            .to_string()
            .contains("little endian"));
        // Decodes, but no z / no points.
        let mut no_z = cloud(4);
        no_z.fields.pop();
        let r = cloud_sample(&encode(&no_z)).err().unwrap();
        assert!(
            matches!(r, Rejected::Unusable(ref w) if w.contains("`z`")),
            "{r}"
        );
        intake.reject(&r);
        assert!(matches!(
            cloud_sample(&encode(&cloud(0))).err().unwrap(),
            Rejected::Unusable(_)
        ));
        let huge = vec![0u8; MAX_SAMPLE_BYTES + 1];
        let r = cloud_sample(&huge).err().unwrap();
        assert_eq!(r, Rejected::Oversized { bytes: huge.len() });
        intake.reject(&r);
        assert_eq!(
            (intake.malformed, intake.unusable, intake.oversized),
            (5, 1, 1)
        );
        assert!(
            intake.line().starts_with("0 used, 7 dropped"),
            "{}",
            intake.line()
        );
        assert!(tf_sample(&good[..6]).is_err());
        assert_eq!(tf_sample(&tf).unwrap(), TfMessage::default());
    }
}
