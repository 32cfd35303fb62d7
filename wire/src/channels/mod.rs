//! The graph's channels, one module each (its shared-memory header and payload, its log topics,
//! its ROS 2 records and the way back from them), and who reads and writes each, declared once
//! here: the recorder, the tap, the launcher's start-up check, replay, bench and soak take
//! their lists from here, and the stage processes' typed declarations (`node::Wired`) are
//! tested against [`EDGES`].

pub mod belief;
pub mod command;
pub mod registrations;
pub mod scan;
pub mod segments;

use crate::messages::{
    BeliefHeader, CommandHeader, HypothesisRecord, LabelledPoint, Registration,
    RegistrationsHeader, ScanHeader, SegmentsHeader, WirePoint,
};
use crate::services::{
    ServiceError, ServiceSpec, Services, BELIEF, COMMAND, REGISTRATIONS, SCAN, SEGMENTS,
};

/// One channel of the graph (an iceoryx2 service and its log topics).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ChannelId {
    Scan,
    Segments,
    Registrations,
    Belief,
    Command,
}

impl ChannelId {
    /// In pipeline order.
    pub const ALL: [ChannelId; 5] = [
        ChannelId::Scan,
        ChannelId::Segments,
        ChannelId::Registrations,
        ChannelId::Belief,
        ChannelId::Command,
    ];

    pub const fn spec(self) -> &'static ServiceSpec {
        match self {
            ChannelId::Scan => &SCAN,
            ChannelId::Segments => &SEGMENTS,
            ChannelId::Registrations => &REGISTRATIONS,
            ChannelId::Belief => &BELIEF,
            ChannelId::Command => &COMMAND,
        }
    }

    /// The service's name below the prefix (`scan`, `segments`, …).
    pub const fn name(self) -> &'static str {
        self.spec().name
    }

    /// Its place in [`ChannelId::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// How many subscribers its service has now.
    pub fn subscribers(self, services: &Services) -> Result<usize, ServiceError> {
        let spec = self.spec();
        match self {
            ChannelId::Scan => services.subscriber_count::<WirePoint, ScanHeader>(spec),
            ChannelId::Segments => services.subscriber_count::<LabelledPoint, SegmentsHeader>(spec),
            ChannelId::Registrations => {
                services.subscriber_count::<Registration, RegistrationsHeader>(spec)
            }
            ChannelId::Belief => services.subscriber_count::<HypothesisRecord, BeliefHeader>(spec),
            ChannelId::Command => services.subscriber_count::<u8, CommandHeader>(spec),
        }
    }
}

/// A node of the graph: the channels it reads (the first one's every message is a step; a
/// second is paired with it by seq) and the one it writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Edge {
    pub node: &'static str,
    pub reads: &'static [ChannelId],
    pub writes: ChannelId,
}

/// The closed loop's edges. The recorder reads every channel and writes none.
pub const EDGES: [Edge; 5] = [
    Edge {
        node: "pr2sim",
        reads: &[ChannelId::Command],
        writes: ChannelId::Scan,
    },
    Edge {
        node: "segmenter",
        reads: &[ChannelId::Scan],
        writes: ChannelId::Segments,
    },
    Edge {
        node: "registrar",
        reads: &[ChannelId::Segments],
        writes: ChannelId::Registrations,
    },
    Edge {
        node: "belief",
        reads: &[ChannelId::Registrations, ChannelId::Segments],
        writes: ChannelId::Belief,
    },
    Edge {
        node: "planner",
        reads: &[ChannelId::Belief, ChannelId::Segments],
        writes: ChannelId::Command,
    },
];

/// The edge of the node named `node` (`segmenter`, …).
pub fn edge(node: &str) -> Option<&'static Edge> {
    EDGES.iter().find(|e| e.node == node)
}

/// The nodes that read `channel`, the recorder left out.
pub fn readers(channel: ChannelId) -> impl Iterator<Item = &'static str> {
    EDGES
        .iter()
        .filter(move |e| e.reads.contains(&channel))
        .map(|e| e.node)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_channel_has_one_writer_and_a_reader() {
        for c in ChannelId::ALL {
            assert_eq!(ChannelId::ALL[c.index()], c);
            assert_eq!(EDGES.iter().filter(|e| e.writes == c).count(), 1, "{c:?}");
            assert!(readers(c).count() >= 1, "{c:?}");
            // Its readers, the recorder, the bridge and the launcher fit in the service.
            assert!(readers(c).count() + 3 <= c.spec().max_subscribers, "{c:?}");
        }
    }
}
