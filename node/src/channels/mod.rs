//! Each channel of the graph as a stage reads and writes it: its service, its wire header and
//! payload, and the conversions to and from the plain message of `pipeline::channels`. Only
//! here do the wire types and the stages' types meet.

pub mod belief;
pub mod command;
pub mod registrations;
pub mod scan;
pub mod segments;

use std::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;
use wire::messages::Stamp;
use wire::{ChannelId, Stamped};

pub use belief::BeliefChannel;
pub use command::CommandChannel;
pub use registrations::RegistrationsChannel;
pub use scan::ScanChannel;
pub use segments::SegmentsChannel;

/// A channel's service and wire types.
pub trait Channel {
    /// Which channel of the graph (`None`: the missing second input of a one-input stage).
    const ID: Option<ChannelId>;
    type Payload: Debug + Copy + ZeroCopySend + 'static;
    type Header: Debug + Copy + Default + ZeroCopySend + Stamped + 'static;
}

/// A channel a stage reads: its samples as the stage's plain input.
pub trait Input: Channel {
    type Plain<'a>;
    /// Read in place where the plain type can borrow the payload (points), copied otherwise.
    /// Data from another process: never panics, whatever it holds.
    fn decode<'a>(header: &Self::Header, payload: &'a [Self::Payload]) -> Self::Plain<'a>;
    /// The same, owned: an input held until the other input of its seq comes.
    fn into_owned(plain: Self::Plain<'_>) -> Self::Plain<'static>;
}

/// A channel a stage writes: its plain output as a header and payload elements.
pub trait Output: Channel {
    type Plain<'a>;
    fn header(plain: &Self::Plain<'_>, stamp: Stamp) -> Self::Header;
    fn len(plain: &Self::Plain<'_>) -> usize;
    fn element(plain: &Self::Plain<'_>, i: usize) -> Self::Payload;
}

/// The second input of a stage that has one input only; never opened.
pub struct NoInput;

impl Channel for NoInput {
    const ID: Option<ChannelId> = None;
    type Payload = u8;
    type Header = wire::messages::CommandHeader;
}

impl Input for NoInput {
    type Plain<'a> = ();
    fn decode(_: &Self::Header, _: &[u8]) {}
    fn into_owned(_: ()) {}
}

/// Sends `plain` on `outbox`, stamped with `stamp` (its `publish_ns` set on sending).
pub fn send<O: Output>(
    outbox: &wire::Outbox<O::Payload, O::Header>,
    plain: &O::Plain<'_>,
    stamp: Stamp,
) -> Result<(), wire::services::ServiceError> {
    outbox.send(O::header(plain, stamp), O::len(plain), |i| {
        O::element(plain, i)
    })
}
