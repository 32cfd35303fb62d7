//! The stages of the method as one `step` each, the plain messages between them, every stage's
//! parameters, and the closed loop in one process that calls the same steps in the same order as
//! the graph of processes does (so the two cannot decide differently).

pub mod channels;
pub mod cycle;
pub mod derived;
pub mod params;
pub mod stage;
pub mod stages;

pub use channels::{Decision, Labelled, Scan, SegmentStatus, Segments, SegmentsInfo};
pub use cycle::{Cycle, CycleStates, Pipeline};
pub use derived::{Derived, Parts};
pub use params::{load_stage_params, StageParams, Tolerance};
pub use stage::Stage;
pub use stages::{planner, BeliefStage, PlanStage, PlanState, RegisterStage, SegmentStage};
