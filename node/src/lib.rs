//! The stages as processes: the wire adapters of every channel, one runner that every stage
//! binary (and nothing else) uses, and the stages' `Wired` declarations: which channels each
//! reads and writes. The stage libraries and `pipeline` never see the wire; this crate is
//! where the two meet.

pub mod channels;
pub mod flags;
pub mod memory;
pub mod open_loop;
pub mod pairing;
pub mod recorded;
pub mod robot;
pub mod runner;
pub mod wired;

pub use runner::{main, serve, Context, NodeArgs, Wired};
