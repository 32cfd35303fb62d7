//! `belief`: the hypotheses with their probabilities, and the counts the stop rule needs; in the
//! log a `vantage_msgs/Belief` and the hypotheses as markers.

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use crate::log::codec::{
    decode, delete_all, header, DecodeError, Encoder, LogMessage, Owned, RosStamp, Topic,
};
use crate::log::ros::{self, Pose, Quaternion, Vec3};
use crate::messages::{Stamp, WirePose2};

/// `vantage/belief`: the hypotheses and the utility.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::BeliefHeader")]
pub struct BeliefHeader {
    pub stamp: Stamp,
    pub mass: f32,
    pub utility: f32,
    pub step: u32,
    /// N: hypotheses at the first view (the stop rule scales Q by it).
    pub initial_count: u32,
}

#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("vantage::Hypothesis")]
pub struct HypothesisRecord {
    pub class_index: u32,
    pub pose: WirePose2,
    /// Unnormalised probability p(φ), in full: the planner's choices and the stop rule must
    /// be the same as the belief's own.
    pub probability: f64,
    pub last_weight: f32,
    /// Bit 0 collision, 1 visibility, 2 table occlusion, 3 unexplained points: the priors
    /// violated last step.
    pub prior_flags: u32,
    /// Non-zero when some view showed the asymmetric part where this hypothesis puts it.
    pub asymmetric_seen: u32,
    /// Non-zero when the last view moved it farther than the belief's `same_state` or started
    /// it afresh (`belief::Hypothesis::moved`): not a state to grasp yet.
    pub moved: u32,
    /// The pose it was spawned at, the centre of its sector of rotations
    /// (`belief::Hypothesis::anchor`): the planner tells by it a rotation held at its sector's
    /// edge, one state with the neighbour past that edge. The pose itself when it has no sector.
    pub anchor: WirePose2,
    /// The views (bit 0 the latest, the last 32) it fitted within the belief's
    /// `accept_error`, and those it fitted clearly worse (`belief::Hypothesis::fitted`,
    /// `misfitted`): the planner reckons confidence from them as the belief does.
    pub fitted: u32,
    pub misfitted: u32,
}

// The log (DESIGN §5): its topics, its ROS 2 records, and the way back.

pub const BELIEF_TOPIC: Topic = Topic::new("/vantage/belief", "vantage_msgs/Belief");
pub const BELIEF_MARKERS: Topic =
    Topic::new("/vantage/belief/markers", "visualization_msgs/MarkerArray");

/// A `vantage_msgs/Hypothesis`, the fields before `moved` (all that logs written before
/// commit 9125093 hold), before the anchor and before the fit histories apart: CDR nests a
/// struct without padding of its own, so they are one layout on the wire.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RosHypothesis {
    before_fits: RosHypothesisAnchored,
    fitted: u32,
    misfitted: u32,
}

/// A `vantage_msgs/Hypothesis` as logs held it before the fit histories (schema version 4).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosHypothesisAnchored {
    before_anchor: RosHypothesisMoved,
    anchor_x: f32,
    anchor_y: f32,
    anchor_yaw: f32,
}

/// A `vantage_msgs/Hypothesis` as logs held it before the anchor (schema version 3).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosHypothesisMoved {
    fields: RosHypothesisFields,
    moved: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct RosHypothesisFields {
    class_index: u32,
    class_name: String,
    x: f32,
    y: f32,
    yaw: f32,
    probability: f64,
    last_weight: f32,
    prior_flags: u32,
    asymmetric_seen: bool,
}

/// A `vantage_msgs/Belief`; of hypotheses `H`, [`RosHypothesisFields`] in an older log.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RosBelief<H = RosHypothesis> {
    stamp: RosStamp,
    mass: f32,
    utility: f32,
    step: u32,
    initial_count: u32,
    hypotheses: Vec<H>,
}

impl<H> RosBelief<H> {
    fn map_hypotheses<G>(self, f: impl FnMut(H) -> G) -> RosBelief<G> {
        RosBelief {
            stamp: self.stamp,
            mass: self.mass,
            utility: self.utility,
            step: self.step,
            initial_count: self.initial_count,
            hypotheses: self.hypotheses.into_iter().map(f).collect(),
        }
    }
}

/// The records of one belief: the hypotheses, and as markers where each puts the object.
pub(crate) fn encode(
    enc: &mut Encoder,
    m: &Owned<BeliefHeader, HypothesisRecord>,
) -> Vec<(Topic, Vec<u8>)> {
    let h = &m.header;
    let b = RosBelief {
        stamp: h.stamp.into(),
        mass: h.mass,
        utility: h.utility,
        step: h.step,
        initial_count: h.initial_count,
        hypotheses: m
            .payload
            .iter()
            .map(|x| RosHypothesis {
                before_fits: RosHypothesisAnchored {
                    before_anchor: RosHypothesisMoved {
                        fields: RosHypothesisFields {
                            class_index: x.class_index,
                            class_name: enc.name(x.class_index),
                            x: x.pose.x,
                            y: x.pose.y,
                            yaw: x.pose.yaw,
                            probability: x.probability,
                            last_weight: x.last_weight,
                            prior_flags: x.prior_flags,
                            asymmetric_seen: x.asymmetric_seen != 0,
                        },
                        moved: x.moved != 0,
                    },
                    anchor_x: x.anchor.x,
                    anchor_y: x.anchor.y,
                    anchor_yaw: x.anchor.yaw,
                },
                fitted: x.fitted,
                misfitted: x.misfitted,
            })
            .collect(),
    };
    let markers = hypothesis_markers(enc, &h.stamp, &m.payload);
    vec![
        (BELIEF_TOPIC, ros::encode(&b)),
        (BELIEF_MARKERS, ros::encode(&markers)),
    ]
}

pub(crate) fn decode_record(bytes: &[u8]) -> Result<Option<LogMessage>, DecodeError> {
    // The current layout first, then the older ones: a record of an older one is always too
    // short for a newer (bytes more per hypothesis, at its end), while a newer record read an
    // older way would leave bytes over unread. In a record from before `moved` every
    // hypothesis is at rest; in one from before the anchor each is its own anchor (what the
    // planner was handed then); in one from before the fit histories none has any (the
    // planner then reckoned every hypothesis's mass, as an empty history does).
    let anchored = |before_anchor: RosHypothesisMoved| {
        let f = &before_anchor.fields;
        let (anchor_x, anchor_y, anchor_yaw) = (f.x, f.y, f.yaw);
        RosHypothesisAnchored {
            before_anchor,
            anchor_x,
            anchor_y,
            anchor_yaw,
        }
    };
    let without_fits = |before_fits: RosHypothesisAnchored| RosHypothesis {
        before_fits,
        fitted: 0,
        misfitted: 0,
    };
    let b: RosBelief = decode(&BELIEF_TOPIC, bytes).or_else(|current| {
        decode::<RosBelief<RosHypothesisAnchored>>(&BELIEF_TOPIC, bytes)
            .map(|old| old.map_hypotheses(without_fits))
            .or_else(|_| {
                decode::<RosBelief<RosHypothesisMoved>>(&BELIEF_TOPIC, bytes)
                    .map(|old| old.map_hypotheses(|h| without_fits(anchored(h))))
            })
            .or_else(|_| {
                decode::<RosBelief<RosHypothesisFields>>(&BELIEF_TOPIC, bytes).map(|old| {
                    old.map_hypotheses(|fields| {
                        without_fits(anchored(RosHypothesisMoved {
                            fields,
                            moved: false,
                        }))
                    })
                })
            })
            .map_err(|_| current)
    })?;
    Ok(Some(LogMessage::Belief(Owned {
        header: BeliefHeader {
            stamp: b.stamp.into(),
            mass: b.mass,
            utility: b.utility,
            step: b.step,
            initial_count: b.initial_count,
        },
        payload: b
            .hypotheses
            .iter()
            .map(|h| {
                let a = &h.before_fits;
                let x = &a.before_anchor.fields;
                HypothesisRecord {
                    class_index: x.class_index,
                    pose: WirePose2 {
                        x: x.x,
                        y: x.y,
                        yaw: x.yaw,
                    },
                    probability: x.probability,
                    last_weight: x.last_weight,
                    prior_flags: x.prior_flags,
                    asymmetric_seen: x.asymmetric_seen as u32,
                    moved: a.before_anchor.moved as u32,
                    anchor: WirePose2 {
                        x: a.anchor_x,
                        y: a.anchor_y,
                        yaw: a.anchor_yaw,
                    },
                    fitted: h.fitted,
                    misfitted: h.misfitted,
                }
            })
            .collect(),
    })))
}

fn hypothesis_markers(enc: &Encoder, stamp: &Stamp, hyps: &[HypothesisRecord]) -> ros::MarkerArray {
    let total: f64 = hyps.iter().map(|h| h.probability).sum();
    let mut markers = vec![delete_all(stamp)];
    for (i, h) in hyps.iter().enumerate() {
        let share = if total > 0.0 {
            h.probability / total
        } else {
            0.0
        };
        let (s, c) = (h.pose.yaw / 2.0).sin_cos();
        let pose = Pose {
            position: Vec3 {
                x: h.pose.x.into(),
                y: h.pose.y.into(),
                z: f64::from(enc.table_z) + 0.01,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: s.into(),
                w: c.into(),
            },
        };
        // An arrow along the hypothesis's yaw, as opaque as it is probable.
        let color = ros::ColorRgba {
            r: 0.1,
            g: 0.4 + 0.6 * share as f32,
            b: 1.0 - share as f32,
            a: (0.15 + 0.85 * share) as f32,
        };
        markers.push(ros::Marker {
            header: header(stamp),
            ns: "hypotheses".into(),
            id: 2 * i as i32,
            kind: ros::ARROW,
            action: ros::ADD,
            pose,
            scale: Vec3 {
                x: 0.12,
                y: 0.01,
                z: 0.01,
            },
            color,
            ..Default::default()
        });
        let mut label_pose = pose;
        label_pose.position.z += 0.05 + 0.03 * i as f64 % 0.3;
        markers.push(ros::Marker {
            header: header(stamp),
            ns: "hypothesis_labels".into(),
            id: 2 * i as i32 + 1,
            kind: ros::TEXT_VIEW_FACING,
            action: ros::ADD,
            pose: label_pose,
            scale: Vec3 {
                x: 0.0,
                y: 0.0,
                z: 0.02,
            },
            color: ros::ColorRgba { a: 1.0, ..color },
            text: format!("{} {:.2}", enc.name(h.class_index), share),
            ..Default::default()
        });
    }
    ros::MarkerArray { markers }
}

// What differs between two messages of the channel (a replay against its log), said as a
// person would check it; `publish_ns` is a send time and never counts.

/// The mass, utility and counts, then per hypothesis its class, pose, probability and flags.
pub fn differences(
    a: &Owned<BeliefHeader, HypothesisRecord>,
    b: &Owned<BeliefHeader, HypothesisRecord>,
    out: &mut Vec<String>,
) {
    let (x, y) = (&a.header, &b.header);
    if (x.mass, x.utility, x.step, x.initial_count) != (y.mass, y.utility, y.step, y.initial_count)
    {
        out.push(format!(
            "mass {:.6} f {:.6} step {} N {} → mass {:.6} f {:.6} step {} N {}",
            x.mass, x.utility, x.step, x.initial_count, y.mass, y.utility, y.step, y.initial_count
        ));
    }
    hypotheses(&a.payload, &b.payload, out)
}

fn hypotheses(a: &[HypothesisRecord], b: &[HypothesisRecord], out: &mut Vec<String>) {
    if a.len() != b.len() {
        out.push(format!("{} hypotheses → {}", a.len(), b.len()));
    }
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        if x != y {
            out.push(format!(
                "hypothesis {k}: class {} ({:.4}, {:.4}, {:+.3}) p {:.6e} flags {:#b} fits {:#b}/{:#b} → class {} ({:.4}, {:.4}, {:+.3}) p {:.6e} flags {:#b} fits {:#b}/{:#b}",
                x.class_index, x.pose.x, x.pose.y, x.pose.yaw, x.probability, x.prior_flags, x.fitted, x.misfitted,
                y.class_index, y.pose.x, y.pose.y, y.pose.yaw, y.probability, y.prior_flags, y.fitted, y.misfitted,
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A belief logged before hypotheses carried `moved` still reads, every one at rest and its
    /// own anchor; so does one logged before the anchor, and one logged before the fit
    /// histories (none fitted or misfitted any view); a current one reads as it was.
    #[test]
    fn beliefs_logged_before_moved_before_the_anchor_and_before_the_fit_histories_read() {
        let fields = |k: u32| RosHypothesisFields {
            class_index: k,
            class_name: format!("class{k}"),
            x: 0.1 * k as f32,
            y: -0.2,
            yaw: 0.3,
            probability: 0.25,
            last_weight: 0.9,
            prior_flags: k % 2,
            asymmetric_seen: k == 1,
        };
        let moved = |k: u32| RosHypothesisMoved {
            fields: fields(k),
            moved: k == 2,
        };
        fn belief<H: Default>(hypotheses: Vec<H>) -> RosBelief<H> {
            RosBelief {
                step: 3,
                initial_count: 4,
                hypotheses,
                ..Default::default()
            }
        }
        let read = |bytes: Vec<u8>| match decode_record(&bytes).unwrap() {
            Some(LogMessage::Belief(m)) => m,
            _ => panic!("not a belief"),
        };
        let own_anchors = |m: &Owned<BeliefHeader, HypothesisRecord>| {
            m.payload.iter().all(|h| h.anchor == h.pose)
        };

        let oldest = read(ros::encode(&belief((0..3).map(fields).collect())));
        assert_eq!(oldest.header.step, 3);
        assert_eq!(oldest.payload.len(), 3);
        assert!(oldest.payload.iter().all(|h| h.moved == 0));
        assert_eq!(oldest.payload[1].asymmetric_seen, 1);
        assert_eq!(oldest.payload[2].pose.x, 0.2);
        assert!(own_anchors(&oldest));

        let before_anchor = read(ros::encode(&belief((0..3).map(moved).collect())));
        let moved_of = |m: &Owned<BeliefHeader, HypothesisRecord>| {
            m.payload.iter().map(|h| h.moved).collect::<Vec<_>>()
        };
        assert_eq!(moved_of(&before_anchor), [0, 0, 1]);
        assert!(own_anchors(&before_anchor));

        let anchored = |k: u32| RosHypothesisAnchored {
            before_anchor: moved(k),
            anchor_x: 1.0,
            anchor_y: 2.0,
            anchor_yaw: k as f32,
        };
        let before_fits = read(ros::encode(&belief((0..3).map(anchored).collect())));
        assert_eq!(moved_of(&before_fits), [0, 0, 1]);
        assert_eq!(
            before_fits.payload[2].anchor,
            WirePose2 {
                x: 1.0,
                y: 2.0,
                yaw: 2.0
            }
        );
        assert!(before_fits
            .payload
            .iter()
            .all(|h| (h.fitted, h.misfitted) == (0, 0)));

        let current = read(ros::encode(&belief(
            (0..3)
                .map(|k| RosHypothesis {
                    before_fits: anchored(k),
                    fitted: 0b101 << k,
                    misfitted: k,
                })
                .collect(),
        )));
        assert_eq!(moved_of(&current), [0, 0, 1]);
        assert_eq!(current.payload[2].anchor, before_fits.payload[2].anchor);
        let fits = |m: &Owned<BeliefHeader, HypothesisRecord>| {
            m.payload
                .iter()
                .map(|h| (h.fitted, h.misfitted))
                .collect::<Vec<_>>()
        };
        assert_eq!(fits(&current), [(0b101, 0), (0b1010, 1), (0b10100, 2)]);
    }
}
