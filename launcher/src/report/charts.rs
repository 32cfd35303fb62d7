//! The charts of a report: the utility per observation or cost, each hypothesis's probability.

use plots::{LineChart, Series};

use crate::summary::Summary;

/// f per observation (or per cumulative cost) of every run, with the stop line.
pub(super) fn utility_chart(runs: &[&Summary], by_cost: bool) -> LineChart {
    let series = runs
        .iter()
        .map(|r| {
            let mut spent = 0.0f64;
            let points = r
                .steps
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let x = if by_cost { spent } else { (k + 1) as f64 };
                    spent += s.cost as f64;
                    (x, s.utility)
                })
                .collect();
            Series {
                label: format!("{} (seed {})", r.policy, r.seed),
                points,
                faint: false,
            }
        })
        .collect();
    let mut thresholds = Vec::new();
    for r in runs {
        if let Some(q) = r.stop_utility {
            if !thresholds
                .iter()
                .any(|(t, _): &(f64, String)| (t - q).abs() < 1e-9)
            {
                thresholds.push((q, format!("stop at f = {q:.3}")));
            }
        }
    }
    LineChart {
        title: if by_cost {
            "Utility f = 1 − M against the cost spent before each observation".into()
        } else {
            "Utility f = 1 − M per observation".into()
        },
        x_label: if by_cost {
            "cost spent before the observation (s)".into()
        } else {
            "observation".into()
        },
        y_label: "f".into(),
        series,
        thresholds,
        y_range: Some(0.0..1.0),
        integer_x: !by_cost,
    }
}

/// Each hypothesis's unnormalised p(φ) per observation, from the prior 1/N at observation 0.
/// The hypotheses are spawned at the first view and keep their order, hypothesis i the i-th
/// record of every step, until the belief starts again from a later view (its note says so):
/// from there index i is a hypothesis of the fresh start.
pub(super) fn probability_chart(r: &Summary) -> LineChart {
    let n = r
        .steps
        .iter()
        .map(|s| s.hypotheses.len())
        .max()
        .unwrap_or(0);
    let prior = 1.0 / r.steps.first().map_or(1, |s| s.hypotheses.len().max(1)) as f64;
    let last = r
        .steps
        .last()
        .map(|s| s.hypotheses.as_slice())
        .unwrap_or(&[]);
    let top = last.iter().map(|h| h.p).fold(0.0, f64::max);
    let series =
        (0..n)
            .map(|i| {
                let first = r.steps.iter().find_map(|s| s.hypotheses.get(i));
                let label = first.map_or(format!("hypothesis {i}"), |h| {
                    format!("{} {:.0}°", h.class, h.yaw.to_degrees())
                });
                let points =
                    std::iter::once((0.0, prior))
                        .chain(r.steps.iter().enumerate().filter_map(|(k, s)| {
                            s.hypotheses.get(i).map(|h| ((k + 1) as f64, h.p))
                        }))
                        .collect();
                // The ones left with little mass are drawn faint so the survivors stand out.
                let faint = last.get(i).is_none_or(|h| h.p < 0.5 * top);
                Series {
                    label,
                    points,
                    faint,
                }
            })
            .collect();
    LineChart {
        title: format!(
            "{}, {}: each hypothesis's p(φ) per observation",
            r.scene, r.policy
        ),
        x_label: "observation (0: the prior 1/N)".into(),
        y_label: "p(φ), unnormalised".into(),
        series,
        thresholds: Vec::new(),
        y_range: Some(0.0..prior * 1.1),
        integer_x: true,
    }
}
