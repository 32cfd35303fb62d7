//! The graph's channels as ROS 2 topics over DDS, with RustDDS (no ROS installation to build or
//! run): each log topic — `/vantage/scan` as DDS topic `rt/vantage/scan` of type
//! `sensor_msgs::msg::dds_::PointCloud2_`, and likewise every other — in the CDR the log holds,
//! on the domain `ROS_DOMAIN_ID` names (default 0), reliable, keep last, volatile: what a
//! default ROS 2 subscriber (rclcpp, rclpy: reliable, keep last 10, volatile) matches.

use std::collections::BTreeMap;
use std::convert::Infallible;

use anyhow::{bail, Context as _, Result};
use rustdds::bytes::Bytes;
use rustdds::no_key::{self, DataWriter, SerializerAdapter};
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

/// Whether discovery stays on this host, as ROS 2 decides it: `ROS_AUTOMATIC_DISCOVERY_RANGE`
/// (Jazzy on) `LOCALHOST`, or the older `ROS_LOCALHOST_ONLY=1` (Humble, Iron); `SUBNET`, unset
/// or empty means the network. `OFF` (no discovery even on this host) is refused, not guessed.
pub fn localhost_only(range: Option<&str>, localhost_only: Option<&str>) -> Result<bool> {
    match range.map(str::trim).filter(|r| !r.is_empty()) {
        Some(r) if r.eq_ignore_ascii_case("LOCALHOST") => Ok(true),
        Some(r) if r.eq_ignore_ascii_case("SUBNET") || r.eq_ignore_ascii_case("SYSTEM_DEFAULT") => {
            Ok(false)
        }
        Some(r) if r.eq_ignore_ascii_case("OFF") => bail!(
            "ROS_AUTOMATIC_DISCOVERY_RANGE OFF (no discovery at all) is not supported: \
             use LOCALHOST to stay on this machine, or SUBNET"
        ),
        Some(r) => bail!(
            "ROS_AUTOMATIC_DISCOVERY_RANGE {r:?}: expected LOCALHOST, SUBNET or SYSTEM_DEFAULT"
        ),
        None => Ok(localhost_only.map(str::trim) == Some("1")),
    }
}

/// [`localhost_only`] of this process's environment.
pub fn localhost_only_from_env() -> Result<bool> {
    localhost_only(
        std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .ok()
            .as_deref(),
        std::env::var("ROS_LOCALHOST_ONLY").ok().as_deref(),
    )
}

/// A participant on `domain`; with discovery on this host only (see [`localhost_only`]) it
/// advertises the loopback address alone, which also lets a writer send a large sample in
/// datagrams of the loopback's size instead of an Ethernet MTU's (a 300k-point scan in
/// ~60 datagrams instead of ~2500).
pub fn participant(domain: u16) -> Result<DomainParticipant> {
    let local = localhost_only_from_env()?;
    let mut builder = DomainParticipantBuilder::new(domain);
    if local {
        builder = builder.with_only_networks([std::net::Ipv4Addr::LOCALHOST]);
    }
    builder
        .build()
        .map_err(|e| anyhow::anyhow!("DDS domain {domain}: {e:?}"))
}

impl Ros2Out {
    /// Every log topic on `domain`.
    pub fn start(domain: u16) -> Result<Self> {
        Self::start_topics(domain, TOPICS)
    }

    /// `topics` only on `domain`.
    pub fn start_topics(domain: u16, topics: &[Topic]) -> Result<Self> {
        let participant = participant(domain)?;
        let qos = ros2_qos();
        let publisher = participant
            .create_publisher(&qos)
            .map_err(|e| anyhow::anyhow!("a DDS publisher: {e:?}"))?;
        let mut writers = BTreeMap::new();
        for &Topic { name, ty } in topics {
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

/// One sample as it came: its CDR with the 4-byte encapsulation header put back (the decoders
/// of the log read it so), whatever type it claims to be.
pub struct RawSample(pub Vec<u8>);

/// Takes a sample's bytes as they are; deciding what they hold is `wire::log::ros_in`'s job,
/// where every length is checked.
pub struct RawCdrIn;

#[derive(Clone)]
pub struct RawDecoder;

impl<'de> no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawSample, Infallible> {
        // Little endian is the only one read; a big-endian sample keeps its header so that the
        // decoder says so.
        let head = if encoding == RepresentationIdentifier::CDR_LE {
            [0, 1, 0, 0]
        } else {
            [0, 0, 0, 0]
        };
        let mut bytes = Vec::with_capacity(4 + input.len());
        bytes.extend_from_slice(&head);
        bytes.extend_from_slice(input);
        Ok(RawSample(bytes))
    }
}

impl no_key::DeserializerAdapter<RawSample> for RawCdrIn {
    type Error = Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl no_key::DefaultDecoder<RawSample> for RawCdrIn {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// How many clouds and transforms a reader holds before the oldest go: a pipeline slower than
/// the camera wants the newest cloud, not a backlog.
const CLOUD_DEPTH: i32 = 2;
const TF_DEPTH: i32 = 100;

/// A PointCloud2 topic and the transform tree (`/tf`, `/tf_static`) read off DDS.
///
/// QoS: clouds and `/tf` best effort (it matches a reliable writer and a camera driver's best
/// effort one alike), keep last; `/tf_static` reliable and transient local, as tf2's static
/// broadcaster latches it, so that transforms sent before this reader existed still come.
pub struct Ros2In {
    _participant: DomainParticipant,
    clouds: no_key::DataReader<RawSample, RawCdrIn>,
    tf: no_key::DataReader<RawSample, RawCdrIn>,
    tf_static: no_key::DataReader<RawSample, RawCdrIn>,
    pub topic: String,
    pub domain: u16,
    /// Reads that failed inside DDS (the sample never reached us).
    pub failed: u64,
}

impl Ros2In {
    /// Subscribes to `topic` (a ROS 2 name, `/camera/depth/points`) and the transforms.
    pub fn open(domain: u16, topic: &str) -> Result<Self> {
        if !topic.starts_with('/') || topic.len() < 2 || topic.contains(char::is_whitespace) {
            bail!("ROS 2 topic {topic:?}: expected an absolute name such as /camera/depth/points");
        }
        let participant = participant(domain)?;
        let keep = |depth| {
            QosPolicyBuilder::new()
                .reliability(Reliability::BestEffort)
                .history(History::KeepLast { depth })
                .durability(Durability::Volatile)
                .build()
        };
        let latched = QosPolicyBuilder::new()
            .reliability(Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(MAX_BLOCKING_MS as i64),
            })
            .history(History::KeepLast { depth: TF_DEPTH })
            .durability(Durability::TransientLocal)
            .build();
        let subscriber = participant
            .create_subscriber(&keep(CLOUD_DEPTH))
            .map_err(|e| anyhow::anyhow!("a DDS subscriber: {e:?}"))?;
        let reader = |name: &str, ty: &str, qos: QosPolicies| {
            let t = participant
                .create_topic(dds_topic(name), dds_type(ty), &qos, TopicKind::NoKey)
                .map_err(|e| anyhow::anyhow!("DDS topic {}: {e:?}", dds_topic(name)))?;
            subscriber
                .create_datareader_no_key::<RawSample, RawCdrIn>(&t, Some(qos))
                .map_err(|e| anyhow::anyhow!("a DDS reader on {}: {e:?}", dds_topic(name)))
        };
        let clouds = reader(topic, "sensor_msgs/PointCloud2", keep(CLOUD_DEPTH))?;
        let tf = reader("/tf", "tf2_msgs/TFMessage", keep(TF_DEPTH))?;
        let tf_static = reader("/tf_static", "tf2_msgs/TFMessage", latched)?;
        Ok(Self {
            _participant: participant,
            clouds,
            tf,
            tf_static,
            topic: topic.into(),
            domain,
            failed: 0,
        })
    }

    /// The newest cloud waiting, and how many older ones it replaces.
    pub fn newest_cloud(&mut self) -> (Option<RawSample>, u64) {
        let (mut newest, mut passed) = (None, 0);
        while let Some(s) = take(&mut self.clouds, &mut self.failed) {
            passed += u64::from(newest.is_some());
            newest = Some(s);
        }
        (newest, passed)
    }

    /// The transforms that came since the last call, each with whether it is static.
    pub fn transforms(&mut self) -> Vec<(RawSample, bool)> {
        let mut out = Vec::new();
        while let Some(s) = take(&mut self.tf_static, &mut self.failed) {
            out.push((s, true));
        }
        while let Some(s) = take(&mut self.tf, &mut self.failed) {
            out.push((s, false));
        }
        out
    }
}

fn take(
    reader: &mut no_key::DataReader<RawSample, RawCdrIn>,
    failed: &mut u64,
) -> Option<RawSample> {
    match reader.take_next_sample() {
        Ok(s) => s.map(|s| s.into_value()),
        Err(_) => {
            // Counted; the next call tries again (a persistent error must not spin here).
            *failed += 1;
            None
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

    #[test]
    fn discovery_range_is_read_as_ros2_reads_it() {
        assert!(!localhost_only(None, None).unwrap());
        assert!(localhost_only(Some("LOCALHOST"), None).unwrap());
        assert!(!localhost_only(Some("SUBNET"), Some("1")).unwrap());
        assert!(localhost_only(Some(""), Some("1")).unwrap());
        assert!(!localhost_only(None, Some("0")).unwrap());
        let off = localhost_only(Some("OFF"), None).unwrap_err().to_string();
        assert!(off.contains("OFF"), "{off}");
        assert!(localhost_only(Some("everywhere"), None).is_err());
    }
}
