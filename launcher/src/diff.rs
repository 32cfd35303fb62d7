//! What differs between a recorded message and a replayed one: the stamps here, the rest by
//! each channel's own `differences` (`wire::channels`), said as a person would check it.

use wire::channels::{belief, command, registrations, scan, segments};
use wire::log::LogMessage;

/// The differences from `recorded` to `replayed`; empty when they are the same message.
pub fn differences(recorded: &LogMessage, replayed: &LogMessage) -> Vec<String> {
    let mut out = Vec::new();
    let (sa, sb) = (recorded.stamp(), replayed.stamp());
    if (sa.seq, sa.stamp_ns, sa.schema_version) != (sb.seq, sb.stamp_ns, sb.schema_version) {
        out.push(format!(
            "stamp seq {} stamp_ns {} schema {} → seq {} stamp_ns {} schema {}",
            sa.seq, sa.stamp_ns, sa.schema_version, sb.seq, sb.stamp_ns, sb.schema_version
        ));
    }
    match (recorded, replayed) {
        (LogMessage::Scan(a), LogMessage::Scan(b)) => scan::differences(a, b, &mut out),
        (LogMessage::Segments(a), LogMessage::Segments(b)) => segments::differences(a, b, &mut out),
        (LogMessage::Registrations(a), LogMessage::Registrations(b)) => {
            registrations::differences(a, b, &mut out)
        }
        (LogMessage::Belief(a), LogMessage::Belief(b)) => belief::differences(a, b, &mut out),
        (LogMessage::Command(a), LogMessage::Command(b)) => command::differences(a, b, &mut out),
        (a, b) => out.push(format!(
            "a {} message → a {} message",
            a.service(),
            b.service()
        )),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::log::Owned;
    use wire::messages::{BeliefHeader, HypothesisRecord, Stamp, WirePose2};

    fn belief(p: f64) -> LogMessage {
        LogMessage::Belief(Owned {
            header: BeliefHeader {
                stamp: Stamp::new(3, 7),
                mass: 0.5,
                utility: 0.5,
                step: 2,
                initial_count: 2,
            },
            payload: vec![HypothesisRecord {
                class_index: 1,
                pose: WirePose2 {
                    x: 0.1,
                    y: 0.2,
                    yaw: 0.3,
                },
                probability: p,
                ..Default::default()
            }],
        })
    }

    #[test]
    fn the_same_message_has_no_differences_whatever_its_send_time() {
        let a = belief(0.25);
        let mut b = a.clone();
        if let LogMessage::Belief(m) = &mut b {
            m.header.stamp.publish_ns = 99;
        }
        assert!(differences(&a, &b).is_empty());
    }

    #[test]
    fn a_changed_probability_is_reported_with_both_values() {
        let d = differences(&belief(0.25), &belief(0.5));
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(
            d[0].contains("2.500000e-1") && d[0].contains("5.000000e-1"),
            "{d:?}"
        );
    }
}
