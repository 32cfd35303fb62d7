//! Every message that crosses a process boundary, and the iceoryx2 services that carry them.
//!
//! Messages are `#[repr(C)]` + `ZeroCopySend`: a user header of fixed size and a slice payload,
//! written once into shared memory by the publisher and read in place by every subscriber.
//! Stage libraries never see this crate; the thin binaries convert at the edge.

pub mod channels;
pub mod log;
pub mod messages;
pub mod port;
pub mod services;
pub mod stage;
pub mod tap;

pub use channels::{ChannelId, Edge, EDGES};
/// The bound of every shared-memory type, for code that is generic over them.
pub use iceoryx2::prelude::ZeroCopySend;
pub use messages::*;
pub use port::{Inbox, Outbox, Stamped};
pub use services::{ServiceSpec, Services};
pub use tap::Tap;
