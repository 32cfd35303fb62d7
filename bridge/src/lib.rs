//! The graph seen from outside while it runs: every channel of the MCAP log (the same topics,
//! `ros2msg` schemas and CDR encodings, `/tf` included) served live over the Foxglove WebSocket
//! protocol ([`Live`]), so that Foxglove shows a live run as it shows its log, and published as
//! ROS 2 topics over DDS ([`ros2::Ros2Out`]).
//!
//! A slow client never slows the pipeline: the process copies each sample out of shared memory
//! into a bounded queue (full: dropped and counted, `wire::tap::relay`) — for the live view
//! alone, once the observation's command is out (`Tap::holding_until_command`), and a cloud's
//! points only while a client is subscribed to it (`Tap::copying_clouds_while`); the WebSocket server
//! keeps a bounded backlog per client, dropping the oldest message when it is full; a DDS write
//! that a slow reliable reader holds up is dropped after a few milliseconds and counted.

pub mod ros2;

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use foxglove::websocket::ServerListener;
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use wire::channels::scan::SCAN_CLOUD;
use wire::channels::segments::SEGMENTS_CLOUD;
use wire::log::codec::{Encoder, Topic, TOPICS};
use wire::log::ros::{schema, schema_name};
use wire::log::LogMessage;
use wire::ChannelId;

/// Messages a client may have queued before its oldest are dropped: a few seconds of a run
/// (each observation is about a dozen messages).
pub const CLIENT_BACKLOG: usize = 256;

/// The live server and one channel per log topic.
pub struct Live {
    server: WebSocketServerHandle,
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    _context: Arc<Context>,
}

impl Live {
    /// Serves on `host:port` (port 0: any free one) the log's topics.
    pub fn start(host: &str, port: u16) -> anyhow::Result<Self> {
        let context = Context::new();
        let mut channels = BTreeMap::new();
        for topic in TOPICS {
            let channel = context
                .channel_builder(topic.name)
                .message_encoding("cdr")
                .schema(Schema::new(
                    schema_name(topic.ty),
                    "ros2msg",
                    schema(topic.ty).into_bytes(),
                ))
                .build_raw()
                .map_err(|e| anyhow::anyhow!("channel {}: {e}", topic.name))?;
            channels.insert(topic.name, channel);
        }
        let server = WebSocketServer::new()
            .name("vantage")
            .bind(host, port)
            .context(&context)
            .message_backlog_size(CLIENT_BACKLOG)
            .listener(Arc::new(Quiet))
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("serving the live view on {host}:{port}: {e}"))?;
        Ok(Self {
            server,
            channels,
            _context: context,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.server.port()
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.client_count()
    }

    /// Whether any client subscribed to any topic.
    pub fn wanted(&self) -> bool {
        self.channels.values().any(|c| c.has_sinks())
    }

    /// For [`wire::Tap::copying_clouds_while`], asked from the tap's thread: whether some
    /// client is subscribed to the cloud a scan or segments sample carries (its other records,
    /// `/tf` and the markers among them, come from its header). Every other channel is wanted.
    pub fn clouds_wanted(&self) -> impl Fn(ChannelId) -> bool + Send + Sync + 'static {
        let scan = self.channels.get(SCAN_CLOUD.name).cloned();
        let segments = self.channels.get(SEGMENTS_CLOUD.name).cloned();
        move |c| {
            let cloud = match c {
                ChannelId::Scan => &scan,
                ChannelId::Segments => &segments,
                _ => return true,
            };
            cloud.as_ref().is_some_and(|c| c.has_sinks())
        }
    }

    /// Sends one record to every client subscribed to its topic; it never waits for a client.
    pub fn publish(&self, topic: &Topic, cdr: &[u8], log_time_ns: u64) {
        if let Some(c) = self.channels.get(topic.name) {
            c.log_with_meta(
                cdr,
                PartialMetadata {
                    log_time: Some(log_time_ns),
                },
            );
        }
    }

    /// Stops serving (clients are told).
    pub fn stop(self) {
        drop(self.server.stop());
    }
}

/// The server's events are not the pipeline's business.
struct Quiet;
impl ServerListener for Quiet {}

/// `records` of `m` without its cloud when `m` came without points: the live view's tap copies
/// a cloud's points only while some client is subscribed to it, and one that subscribed since
/// must not be sent an empty cloud. (An empty scan is not sent live either: the two look alike.)
fn without_uncopied_cloud(m: &LogMessage, records: Vec<(Topic, Vec<u8>)>) -> Vec<(Topic, Vec<u8>)> {
    let uncopied = match m {
        LogMessage::Scan(s) if s.payload.is_empty() => Some(SCAN_CLOUD.name),
        LogMessage::Segments(s) if s.payload.is_empty() => Some(SEGMENTS_CLOUD.name),
        _ => None,
    };
    records
        .into_iter()
        .filter(|(topic, _)| Some(topic.name) != uncopied)
        .collect()
}

/// The longest a message waits for its observation's command before the live view gets it
/// anyway: a cycle that stalls (a stage restarting, a slow first view) still shows within a
/// quarter of a second.
pub const LIVE_HOLD_AT_MOST: Duration = Duration::from_millis(250);

/// The graph's messages, encoded once as the log's records, to the live view and to DDS.
///
/// The live view gets an observation's messages once its command is out (or after
/// [`LIVE_HOLD_AT_MOST`]): sending a cloud of megabytes, and the client's reading it, then
/// overlap the robot's motion instead of the decision cycle, whose two cores they would
/// otherwise share. A viewer sees each observation whole, one cycle (tens of milliseconds)
/// late. DDS gets each message at once: other ROS 2 nodes may act on a scan.
pub struct Bridge {
    encoder: Encoder,
    pub live: Option<Live>,
    pub ros2: Option<ros2::Ros2Out>,
    /// Messages waiting for their observation's command, in arrival order, with log times.
    held: Vec<(u64, Held)>,
    /// When the oldest held message came.
    held_since: Option<Instant>,
}

/// A message held for the live view: encoded already when DDS took it, else encoded when sent
/// (in arrival order, as the encoder's memory of the table height needs).
enum Held {
    // Boxed: a segments message's header is large, and a held one is moved around.
    Message(Box<LogMessage>),
    Records(Vec<(Topic, Vec<u8>)>),
}

impl Bridge {
    /// `class_names` name classes in the markers.
    pub fn new(class_names: Vec<String>, live: Option<Live>, ros2: Option<ros2::Ros2Out>) -> Self {
        Self {
            encoder: Encoder::new(class_names),
            live,
            ros2,
            held: Vec::new(),
            held_since: None,
        }
    }

    /// Publishes one message of the graph on every sink: on DDS now, to the live view with its
    /// observation's command. With no live client subscribed and no DDS, nothing is encoded (a
    /// cloud's CDR is megabytes); the encoder's one memory, the table height for the
    /// hypothesis markers, is then a cycle late at most for a client that comes.
    pub fn publish(&mut self, m: LogMessage, log_time_ns: u64) {
        let live = self.live.as_ref().is_some_and(Live::wanted);
        if !live && self.ros2.is_none() {
            return;
        }
        let ends_cycle = matches!(m, LogMessage::Command(_));
        let held = match self.ros2.as_mut() {
            Some(r) => {
                let records = self.encoder.encode(&m);
                for (topic, cdr) in &records {
                    r.publish(topic, cdr);
                }
                Held::Records(records)
            }
            None => Held::Message(Box::new(m)),
        };
        if live {
            self.held.push((log_time_ns, held));
            self.held_since.get_or_insert_with(Instant::now);
        }
        if ends_cycle {
            self.flush();
        }
    }

    /// How long the caller may wait for the next message before [`Self::flush_if_due`] must
    /// run, at most `idle`.
    pub fn wait_at_most(&self, idle: Duration) -> Duration {
        self.held_since.map_or(idle, |since| {
            (since + LIVE_HOLD_AT_MOST)
                .saturating_duration_since(Instant::now())
                .min(idle)
        })
    }

    /// Sends the held messages if the oldest has waited [`LIVE_HOLD_AT_MOST`].
    pub fn flush_if_due(&mut self) {
        if self
            .held_since
            .is_some_and(|since| since.elapsed() >= LIVE_HOLD_AT_MOST)
        {
            self.flush();
        }
    }

    /// Sends every held message to the live view, in arrival order.
    pub fn flush(&mut self) {
        self.held_since = None;
        for (log_time_ns, held) in std::mem::take(&mut self.held) {
            let records = match held {
                Held::Records(r) => r,
                Held::Message(m) => without_uncopied_cloud(&m, self.encoder.encode(&m)),
            };
            if let Some(l) = self.live.as_ref() {
                for (topic, cdr) in &records {
                    l.publish(topic, cdr, log_time_ns);
                }
            }
        }
    }
}
