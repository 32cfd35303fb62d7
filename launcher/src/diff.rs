//! What differs between a recorded message and a replayed one, said as a person would check
//! it: counts, poses, probabilities, decisions. `publish_ns` is a send time and never counts.

use wire::log::LogMessage;
use wire::messages::{
    CommandHeader, HypothesisRecord, LabelledPoint, Primitive, Registration, SegmentsHeader,
    LABEL_OBSTACLE_BASE, LABEL_TABLE, LABEL_TARGET,
};

fn labels(points: &[LabelledPoint]) -> (usize, usize, usize) {
    let n = |f: &dyn Fn(u32) -> bool| points.iter().filter(|p| f(p.label)).count();
    (
        n(&|l| l == LABEL_TARGET),
        n(&|l| l == LABEL_TABLE),
        n(&|l| l >= LABEL_OBSTACLE_BASE),
    )
}

fn segments(
    a: &SegmentsHeader,
    pa: &[LabelledPoint],
    b: &SegmentsHeader,
    pb: &[LabelledPoint],
    out: &mut Vec<String>,
) {
    if a.status != b.status {
        out.push(format!("status {} → {}", a.status, b.status));
    }
    let (la, lb) = (labels(pa), labels(pb));
    if la != lb {
        out.push(format!(
            "points target/table/obstacles {}/{}/{} → {}/{}/{}",
            la.0, la.1, la.2, lb.0, lb.1, lb.2
        ));
    } else if pa != pb {
        let moved = pa.iter().zip(pb).filter(|(x, y)| x != y).count();
        out.push(format!("{moved} points differ (same counts per label)"));
    }
    if a.table_plane != b.table_plane {
        out.push(format!(
            "table plane {:?} → {:?}",
            a.table_plane, b.table_plane
        ));
    }
    let prims = |h: &SegmentsHeader| -> Vec<Primitive> {
        h.primitives[..(h.primitive_count as usize).min(h.primitives.len())].to_vec()
    };
    let (qa, qb) = (prims(a), prims(b));
    if qa.len() != qb.len() {
        out.push(format!("{} primitives → {}", qa.len(), qb.len()));
    }
    for (k, (x, y)) in qa.iter().zip(&qb).enumerate() {
        if x != y {
            out.push(format!(
                "primitive {k}: kind {} centre {:?} r {:.4} → kind {} centre {:?} r {:.4}",
                x.kind, x.center, x.radius, y.kind, y.center, y.radius
            ));
        }
    }
    if a.sensor_pose != b.sensor_pose
        || (a.robot_theta, a.robot_torso) != (b.robot_theta, b.robot_torso)
    {
        out.push("sensor or robot pose carried differently".into());
    }
}

fn registrations(a: &[Registration], b: &[Registration], out: &mut Vec<String>) {
    if a.len() != b.len() {
        out.push(format!("{} classes → {}", a.len(), b.len()));
    }
    for (x, y) in a.iter().zip(b) {
        if x != y {
            out.push(format!(
                "class {}: ({:.4}, {:.4}, {:+.3}) e {:.5} n {} labels {:#b} → class {}: ({:.4}, {:.4}, {:+.3}) e {:.5} n {} labels {:#b}",
                x.class_index, x.pose.x, x.pose.y, x.pose.yaw, x.fitness, x.correspondences, x.symmetry_labels,
                y.class_index, y.pose.x, y.pose.y, y.pose.yaw, y.fitness, y.correspondences, y.symmetry_labels,
            ));
        }
    }
}

fn hypotheses(a: &[HypothesisRecord], b: &[HypothesisRecord], out: &mut Vec<String>) {
    if a.len() != b.len() {
        out.push(format!("{} hypotheses → {}", a.len(), b.len()));
    }
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        if x != y {
            out.push(format!(
                "hypothesis {k}: class {} ({:.4}, {:.4}, {:+.3}) p {:.6e} flags {:#b} → class {} ({:.4}, {:.4}, {:+.3}) p {:.6e} flags {:#b}",
                x.class_index, x.pose.x, x.pose.y, x.pose.yaw, x.probability, x.prior_flags,
                y.class_index, y.pose.x, y.pose.y, y.pose.yaw, y.probability, y.prior_flags,
            ));
        }
    }
}

fn command(a: &CommandHeader, wa: &[u8], b: &CommandHeader, wb: &[u8], out: &mut Vec<String>) {
    let mut a = *a;
    a.stamp.publish_ns = b.stamp.publish_ns;
    if a != *b {
        out.push(format!(
            "kind {} to θ {:+.3} torso {:.3} class {} ({:.4}, {:.4}, {:+.3}) Δ {:.5} c {:.2} conf {:.3} → kind {} to θ {:+.3} torso {:.3} class {} ({:.4}, {:.4}, {:+.3}) Δ {:.5} c {:.2} conf {:.3}",
            a.kind, a.theta, a.torso, a.class_index, a.pose.x, a.pose.y, a.pose.yaw, a.expected_gain, a.cost, a.confidence,
            b.kind, b.theta, b.torso, b.class_index, b.pose.x, b.pose.y, b.pose.yaw, b.expected_gain, b.cost, b.confidence,
        ));
    }
    if wa != wb {
        out.push(format!(
            "why {:?} → {:?}",
            String::from_utf8_lossy(wa),
            String::from_utf8_lossy(wb)
        ));
    }
}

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
        (LogMessage::Segments(a), LogMessage::Segments(b)) => {
            segments(&a.header, &a.payload, &b.header, &b.payload, &mut out)
        }
        (LogMessage::Registrations(a), LogMessage::Registrations(b)) => {
            registrations(&a.payload, &b.payload, &mut out)
        }
        (LogMessage::Belief(a), LogMessage::Belief(b)) => {
            let (x, y) = (&a.header, &b.header);
            if (x.mass, x.utility, x.step, x.initial_count)
                != (y.mass, y.utility, y.step, y.initial_count)
            {
                out.push(format!(
                    "mass {:.6} f {:.6} step {} N {} → mass {:.6} f {:.6} step {} N {}",
                    x.mass,
                    x.utility,
                    x.step,
                    x.initial_count,
                    y.mass,
                    y.utility,
                    y.step,
                    y.initial_count
                ));
            }
            hypotheses(&a.payload, &b.payload, &mut out)
        }
        (LogMessage::Command(a), LogMessage::Command(b)) => {
            command(&a.header, &a.payload, &b.header, &b.payload, &mut out)
        }
        (LogMessage::Scan(a), LogMessage::Scan(b)) => {
            if a.payload != b.payload {
                out.push(format!("{} points → {}", a.payload.len(), b.payload.len()));
            }
        }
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
    use wire::messages::{BeliefHeader, Stamp, WirePose2};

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
