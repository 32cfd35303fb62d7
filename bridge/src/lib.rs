//! The graph seen from outside while it runs: every channel of the MCAP log (the same topics,
//! `ros2msg` schemas and CDR encodings, `/tf` included) served live over the Foxglove WebSocket
//! protocol, so that Foxglove shows a live run as it shows its log.
//!
//! A slow client never slows the pipeline: the process copies each sample out of shared memory
//! into a bounded queue (full: dropped and counted, `wire::tap::relay`), and the server keeps a
//! bounded backlog per client, dropping the oldest message when it is full.

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::websocket::ServerListener;
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use wire::log::codec::{Encoder, TOPICS};
use wire::log::ros::{schema, schema_name};
use wire::log::LogMessage;

/// Messages a client may have queued before its oldest are dropped: a few seconds of a run
/// (each observation is about a dozen messages).
pub const CLIENT_BACKLOG: usize = 256;

/// The live server and one channel per log topic.
pub struct Live {
    server: WebSocketServerHandle,
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    encoder: Encoder,
    _context: Arc<Context>,
}

impl Live {
    /// Serves on `host:port` (port 0: any free one) the log's topics, naming classes with
    /// `class_names`.
    pub fn start(host: &str, port: u16, class_names: Vec<String>) -> anyhow::Result<Self> {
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
            encoder: Encoder::new(class_names),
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

    /// Sends one message of the graph to every client subscribed to its topics; it never
    /// waits for a client.
    pub fn publish(&mut self, m: &LogMessage, log_time_ns: u64) {
        // Nobody subscribed: nothing to encode (a cloud's CDR is megabytes). The encoder's one
        // memory, the table height for the hypothesis markers, is then a cycle late at most
        // for a client that comes.
        if !self.channels.values().any(|c| c.has_sinks()) {
            return;
        }
        for (topic, bytes) in self.encoder.encode(m) {
            if let Some(c) = self.channels.get(topic.name) {
                c.log_with_meta(
                    &bytes,
                    PartialMetadata {
                        log_time: Some(log_time_ns),
                    },
                );
            }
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
