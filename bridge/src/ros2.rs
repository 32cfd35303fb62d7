//! The graph's channels as ROS 2 topics over DDS, with RustDDS (no ROS installation to build or
//! run): each log topic — `/vantage/scan` as DDS topic `rt/vantage/scan` of type
//! `sensor_msgs::msg::dds_::PointCloud2_`, and likewise every other — in the CDR the log holds,
//! on the domain `ROS_DOMAIN_ID` names (default 0), reliable, keep last, volatile: what a
//! default ROS 2 subscriber (rclcpp, rclpy: reliable, keep last 10, volatile) matches.

use std::collections::BTreeMap;
use std::convert::Infallible;

use anyhow::{bail, Context as _, Result};
use rustdds::bytes::Bytes;
use rustdds::no_key::{DataWriter, SerializerAdapter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder,
    RepresentationIdentifier, TopicKind,
};
use wire::log::codec::{Topic, TOPICS};

/// One message's CDR body: the log's record without its 4-byte encapsulation header, which
/// RustDDS writes itself from [`RawCdr::output_encoding`].
pub struct Cdr(pub Bytes);

/// Hands RustDDS bytes already in CDR (the log's encoder made them).
pub struct RawCdr;

impl SerializerAdapter<Cdr> for RawCdr {
    type Error = Infallible;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &Cdr) -> Result<Bytes, Infallible> {
        Ok(value.0.clone())
    }
}

/// A ROS 2 type's DDS name: `sensor_msgs/PointCloud2` → `sensor_msgs::msg::dds_::PointCloud2_`.
pub fn dds_type(ty: &str) -> String {
    let (pkg, name) = ty.split_once('/').unwrap_or(("", ty));
    format!("{pkg}::msg::dds_::{name}_")
}

/// A ROS 2 topic's DDS name: `/vantage/scan` → `rt/vantage/scan`.
pub fn dds_topic(topic: &str) -> String {
    format!("rt/{}", topic.trim_start_matches('/'))
}

/// The domain `ROS_DOMAIN_ID` names (0 when unset), checked as ROS 2 checks it.
pub fn domain_from_env() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => {
            let id: u16 =
                (v.trim().parse()).with_context(|| format!("ROS_DOMAIN_ID {v:?}: not a number"))?;
            if id > 232 {
                bail!("ROS_DOMAIN_ID {id}: DDS over UDP allows 0 … 232");
            }
            Ok(id)
        }
    }
}

/// A DDS participant with one writer per log topic.
pub struct Ros2Out {
    _participant: DomainParticipant,
    writers: BTreeMap<&'static str, DataWriter<Cdr, RawCdr>>,
    pub domain: u16,
    /// Writes that failed (a reliable reader that does not keep up makes a write wait and then
    /// fail): dropped and counted, never retried.
    pub failed: u64,
}

/// How long a write may wait for a slow reliable reader before it is dropped. The bridge's
/// own queue is in front of it: the pipeline never waits on this.
const MAX_BLOCKING_MS: u64 = 20;

/// The QoS of every topic: what a default ROS 2 subscriber matches.
pub fn ros2_qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(MAX_BLOCKING_MS as i64),
        })
        .history(History::KeepLast { depth: 10 })
        .durability(Durability::Volatile)
        .build()
}

impl Ros2Out {
    pub fn start(domain: u16) -> Result<Self> {
        let participant = DomainParticipantBuilder::new(domain)
            .build()
            .map_err(|e| anyhow::anyhow!("DDS domain {domain}: {e:?}"))?;
        let qos = ros2_qos();
        let publisher = participant
            .create_publisher(&qos)
            .map_err(|e| anyhow::anyhow!("a DDS publisher: {e:?}"))?;
        let mut writers = BTreeMap::new();
        for &Topic { name, ty } in TOPICS {
            let topic = participant
                .create_topic(dds_topic(name), dds_type(ty), &qos, TopicKind::NoKey)
                .map_err(|e| anyhow::anyhow!("DDS topic {}: {e:?}", dds_topic(name)))?;
            let writer = publisher
                .create_datawriter_no_key::<Cdr, RawCdr>(&topic, None)
                .map_err(|e| anyhow::anyhow!("a DDS writer on {}: {e:?}", dds_topic(name)))?;
            writers.insert(name, writer);
        }
        Ok(Self {
            _participant: participant,
            writers,
            domain,
            failed: 0,
        })
    }

    /// Publishes one log record (its CDR with the encapsulation header) on its topic.
    pub fn publish(&mut self, topic: &Topic, cdr: &[u8]) {
        let (Some(w), Some(body)) = (self.writers.get(topic.name), cdr.get(4..)) else {
            return;
        };
        if w.write(Cdr(Bytes::copy_from_slice(body)), None).is_err() {
            self.failed += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_ones_ros2_gives_dds() {
        assert_eq!(
            dds_type("sensor_msgs/PointCloud2"),
            "sensor_msgs::msg::dds_::PointCloud2_"
        );
        assert_eq!(dds_topic("/vantage/scan"), "rt/vantage/scan");
        assert_eq!(dds_topic("/tf"), "rt/tf");
    }
}
