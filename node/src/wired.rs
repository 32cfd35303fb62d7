//! Which channels each stage reads and writes: the graph's edges, declared once.

use belief::Belief;
use pipeline::stages::{Believed, Segmented};
use pipeline::{BeliefStage, Decision, PlanStage, RegisterStage, Scan, SegmentStage, Segments};
use registrar::ClassFit;

use crate::channels::{
    BeliefChannel, CommandChannel, NoInput, RegistrationsChannel, ScanChannel, SegmentsChannel,
};
use crate::runner::Wired;

/// `scan` → `segments`.
impl Wired for SegmentStage {
    type First = ScanChannel;
    type Second = NoInput;
    type Out = SegmentsChannel;

    fn input<'a, 'b: 'a>(scan: &'a Scan<'b>, _: &'a ()) -> &'a Scan<'a> {
        scan
    }

    fn output(out: &Segmented) -> &Segments<'_> {
        &out.segments
    }
}

/// `segments` → `registrations`.
impl Wired for RegisterStage {
    type First = SegmentsChannel;
    type Second = NoInput;
    type Out = RegistrationsChannel;

    fn input<'a, 'b: 'a>(segments: &'a Segments<'b>, _: &'a ()) -> &'a Segments<'a> {
        segments
    }

    fn output(fits: &Vec<ClassFit>) -> &Vec<ClassFit> {
        fits
    }
}

/// `registrations` and the `segments` of the same seq → `belief`.
impl Wired for BeliefStage<'_> {
    type First = RegistrationsChannel;
    type Second = SegmentsChannel;
    type Out = BeliefChannel;

    fn input<'a, 'b: 'a>(
        fits: &'a Vec<ClassFit>,
        segments: &'a Segments<'static>,
    ) -> (&'a [ClassFit], &'a Segments<'a>) {
        (fits, segments)
    }

    fn output(out: &Believed) -> &Belief {
        &out.belief
    }
}

/// `belief` and the `segments` of the same seq → `command`.
impl Wired for PlanStage<'_, '_> {
    type First = BeliefChannel;
    type Second = SegmentsChannel;
    type Out = CommandChannel;

    fn input<'a, 'b: 'a>(
        belief: &'a Belief,
        segments: &'a Segments<'static>,
    ) -> (&'a Belief, &'a Segments<'a>) {
        (belief, segments)
    }

    fn output(decision: &Decision) -> &Decision {
        decision
    }
}

/// What `S` declares it reads and writes, as the graph's edge lists it.
pub fn edge_of<S: Wired>() -> (Vec<wire::ChannelId>, Option<wire::ChannelId>) {
    use crate::channels::Channel;
    let reads = [<S::First as Channel>::ID, <S::Second as Channel>::ID];
    (
        reads.into_iter().flatten().collect(),
        <S::Out as Channel>::ID,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn declared_as_in_the_graph<S: Wired>() {
        let edge = wire::channels::edge(S::NAME).expect("every stage is a node of the graph");
        assert_eq!(
            edge_of::<S>(),
            (edge.reads.to_vec(), Some(edge.writes)),
            "{}",
            S::NAME
        );
    }

    #[test]
    fn every_stage_reads_and_writes_what_the_graph_declares() {
        declared_as_in_the_graph::<SegmentStage>();
        declared_as_in_the_graph::<RegisterStage>();
        declared_as_in_the_graph::<BeliefStage<'static>>();
        declared_as_in_the_graph::<PlanStage<'static, 'static>>();
    }
}
