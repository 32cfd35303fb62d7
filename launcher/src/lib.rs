//! The launcher's library: the in-process closed loop and the summary it writes, shared by
//! the `vantage` command and the end-to-end tests.

pub mod episode;
pub mod eval;
pub mod summary;
