//! The `vantage` subcommands, one module each with its own arguments (as rust-analyzer's
//! `cli/`); `shared` holds what several share.

pub mod bench;
pub mod db;
pub mod eval;
pub mod mcap;
pub mod optimal;
pub mod replay;
pub mod report;
pub mod run;
pub mod scan;
pub mod scene;
pub mod shared;
pub mod soak;
