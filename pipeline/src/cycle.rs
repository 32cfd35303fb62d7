//! One decision cycle in one process: a scan through the four stages' `step`s, in the order
//! and with the pairing the graph of processes has (`vantage eval`, `run --in-process`).

use std::time::Instant;

use belief::Belief;
use registrar::ClassFit;

use crate::channels::{Decision, Scan};
use crate::stage::Stage;
use crate::stages::{BeliefStage, PlanStage, PlanState, RegisterStage, SegmentStage};

/// The four stages of one loop.
pub struct Pipeline<'s, 'm> {
    pub segment: &'s SegmentStage,
    pub register: &'s RegisterStage,
    pub belief: &'s BeliefStage<'m>,
    pub plan: &'s PlanStage<'s, 'm>,
}

/// Each stage's state after the last cycle (the processes keep the same per seq).
#[derive(Default)]
pub struct CycleStates {
    pub fits: Option<Vec<ClassFit>>,
    pub belief: Option<Belief>,
    pub plan: Option<PlanState>,
}

/// What one cycle decided, the belief it decided from, with each stage's time (ms).
pub struct Cycle {
    /// As the belief channel carries it.
    pub belief: Belief,
    pub decision: Decision,
    /// What the stages said (a failed segmentation, a view not applied), in stage order.
    pub notes: Vec<String>,
    pub segment_ms: f64,
    pub register_ms: f64,
    pub belief_ms: f64,
    pub plan_ms: f64,
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let out = f();
    (out, t.elapsed().as_secs_f64() * 1e3)
}

impl Pipeline<'_, '_> {
    /// Scan `seq` through every stage, from the states after the cycle before.
    pub fn cycle(&self, seq: u64, scan: Scan<'_>, states: &mut CycleStates) -> Cycle {
        let mut notes = Vec::new();
        let ((segmented, ()), segment_ms) = timed(|| self.segment.step(seq, &scan, None));
        notes.extend(SegmentStage::note(&segmented));
        let segments = segmented.segments;
        let ((fits, fits_after), register_ms) =
            timed(|| self.register.step(seq, &segments, states.fits.as_ref()));
        states.fits = Some(fits_after);
        let ((believed, belief_after), belief_ms) = timed(|| {
            self.belief
                .step(seq, (&fits, &segments), states.belief.as_ref())
        });
        notes.extend(BeliefStage::note(&believed));
        states.belief = Some(belief_after);
        let ((decision, plan_after), plan_ms) = timed(|| {
            self.plan
                .step(seq, (&believed.belief, &segments), states.plan.as_ref())
        });
        states.plan = Some(plan_after);
        Cycle {
            belief: believed.belief,
            decision,
            notes,
            segment_ms,
            register_ms,
            belief_ms,
            plan_ms,
        }
    }
}
