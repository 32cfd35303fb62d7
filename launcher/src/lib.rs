//! The launcher's library: the in-process closed loop and the summary it writes, the graph
//! file, the supervisor of its processes and the live run, shared by the `vantage` command and
//! the end-to-end tests.

pub mod bench;
pub mod diff;
pub mod episode;
pub mod eval;
pub mod graph;
pub mod live;
pub mod open;
pub mod osd;
pub mod osd_compose;
pub mod perceive;
pub mod pinhole;
pub mod progress;
pub mod real_view;
pub mod recorded_run;
pub mod replay;
pub mod report;
pub mod soak;
pub mod summary;
pub mod supervisor;
pub mod watch;
