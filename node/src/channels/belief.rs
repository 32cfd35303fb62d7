//! `belief`: the hypotheses with their probabilities, and the counts the stop rule needs.

use belief::{Belief, Hypothesis};
use wire::messages::{BeliefHeader, HypothesisRecord, Stamp, WirePose2};

use super::{Channel, Input, Output};

pub struct BeliefChannel;

impl Channel for BeliefChannel {
    const ID: Option<wire::ChannelId> = Some(wire::ChannelId::Belief);
    type Payload = HypothesisRecord;
    type Header = BeliefHeader;
}

impl Input for BeliefChannel {
    type Plain<'a> = Belief;

    /// The belief as `pipeline::stages::as_sent` gives it in one process.
    fn decode(h: &BeliefHeader, payload: &[HypothesisRecord]) -> Belief {
        Belief {
            hypotheses: payload
                .iter()
                .map(|r| Hypothesis {
                    class_index: r.class_index as usize,
                    pose: r.pose.into(),
                    anchor: r.anchor.into(),
                    p: r.probability,
                    last_weight: r.last_weight,
                    last_error: 0.0,
                    prior_flags: r.prior_flags,
                    asymmetric_seen: r.asymmetric_seen != 0,
                    moved: r.moved != 0,
                    fitted: r.fitted,
                    misfitted: r.misfitted,
                })
                .collect(),
            initial_count: h.initial_count as usize,
            steps: h.step as usize,
            probes: Vec::new(),
        }
    }

    fn into_owned(b: Belief) -> Belief {
        b
    }
}

impl Output for BeliefChannel {
    type Plain<'a> = Belief;

    fn header(b: &Belief, stamp: Stamp) -> BeliefHeader {
        BeliefHeader {
            stamp,
            mass: b.mass() as f32,
            utility: b.utility() as f32,
            step: b.steps as u32,
            initial_count: b.initial_count as u32,
        }
    }

    fn len(b: &Belief) -> usize {
        b.hypotheses.len()
    }

    fn element(b: &Belief, i: usize) -> HypothesisRecord {
        let h = &b.hypotheses[i];
        HypothesisRecord {
            class_index: h.class_index as u32,
            pose: WirePose2::from(h.pose),
            probability: h.p,
            last_weight: h.last_weight,
            prior_flags: h.prior_flags,
            asymmetric_seen: h.asymmetric_seen as u32,
            moved: h.moved as u32,
            anchor: WirePose2::from(h.anchor),
            fitted: h.fitted,
            misfitted: h.misfitted,
        }
    }
}
