//! The HTML pages: the batch page (policies side by side) and a scene's page (its runs, their steps).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plots::{BarChart, Distribution};
use world::Database;

use crate::summary::{ActionRecord, Outcome, StepRecord, Summary};

use super::charts::{probability_chart, utility_chart};
use super::map::scene_map;
use super::{folder_name, policies};

pub(super) fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub(super) fn batch_page(
    out: &Path,
    runs: &[Summary],
    scene_links: &[(String, String, PathBuf)],
    images: &mut Vec<(PathBuf, (u32, u32))>,
) -> Result<PathBuf> {
    let names = policies(runs);
    fn of<'a>(runs: &'a [Summary], p: &'a str) -> impl Iterator<Item = &'a Summary> + 'a {
        runs.iter().filter(move |r| r.policy == p)
    }
    let success: Vec<(String, f64, String)> = names
        .iter()
        .map(|p| {
            let n = of(runs, p).count();
            let ok = of(runs, p).filter(|r| r.correct == Some(true)).count();
            let pct = 100.0 * ok as f64 / n.max(1) as f64;
            (p.clone(), pct, format!("{ok}/{n}"))
        })
        .collect();
    let success_png = out.join("success.png");
    plots::bar_chart(
        &success_png,
        &BarChart {
            title: "Right decisions per policy".into(),
            y_label: "episodes decided right (%)".into(),
            bars: success,
            y_range: Some(0.0..110.0),
        },
    )?;
    let mean_cost: Vec<(String, f64, String)> = names
        .iter()
        .map(|p| {
            let c: Vec<f64> = of(runs, p).map(|r| r.total_cost as f64).collect();
            let mean = c.iter().sum::<f64>() / c.len().max(1) as f64;
            (p.clone(), mean, format!("{mean:.1} s"))
        })
        .collect();
    let cost_png = out.join("cost.png");
    plots::bar_chart(
        &cost_png,
        &BarChart {
            title: "Mean cost per policy (motion and observation time)".into(),
            y_label: "mean total cost (s)".into(),
            bars: mean_cost,
            y_range: None,
        },
    )?;
    let dist_png = out.join("cost-distribution.png");
    plots::distribution(
        &dist_png,
        &Distribution {
            title: "Cost of each episode, per policy (box: quartiles, line: median)".into(),
            y_label: "total cost (s)".into(),
            groups: names
                .iter()
                .map(|p| {
                    (
                        p.clone(),
                        of(runs, p).map(|r| r.total_cost as f64).collect(),
                    )
                })
                .collect(),
        },
    )?;
    images.extend([success_png, cost_png, dist_png].map(|p| (p, plots::CHART_SIZE)));

    let stats = crate::eval::stats_by_name(runs, &names);
    let calibration = crate::eval::calibration(runs, &names);
    let mut html = page_head("Vantage: evaluation");
    let _ = write!(
        html,
        "<h1>Evaluation: {} scenes, {} episodes</h1>\n<pre>{}</pre>\n<pre>{}</pre>\n",
        scene_links.len(),
        runs.len(),
        html_escape(&crate::eval::table(&stats)),
        html_escape(&crate::eval::calibration_table(&calibration))
    );
    html += "<img src=\"success.png\"><img src=\"cost.png\"><img src=\"cost-distribution.png\">\n";
    html += "<h2>Episodes</h2>\n<table>\n<tr><th>scene</th><th>policy</th><th>outcome</th>\
             <th>right</th><th>observations</th><th>cost (s)</th><th>decision</th></tr>\n";
    for (scene, link, _) in scene_links {
        for r in runs.iter().filter(|r| &r.scene == scene) {
            let _ = writeln!(
                html,
                "<tr><td><a href=\"{}\">{}</a></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
                 <td>{:.1}</td><td>{}</td></tr>",
                html_escape(link),
                html_escape(scene),
                html_escape(&r.policy),
                outcome_text(r),
                right_text(r),
                r.observations,
                r.total_cost,
                html_escape(&decision_text(r))
            );
        }
    }
    html += "</table>\n</body></html>\n";
    let index = out.join("index.html");
    std::fs::write(&index, html).with_context(|| format!("writing {}", index.display()))?;
    Ok(index)
}

pub(super) fn page_head(title: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{}</title>\n<style>\
         body{{font-family:sans-serif;margin:2em;max-width:1900px}} \
         table{{border-collapse:collapse;margin:1em 0}} \
         td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}} \
         img{{max-width:940px;margin:4px;border:1px solid #ddd}} pre{{background:#f6f6f6;padding:8px}}\
         </style></head><body>\n",
        html_escape(title)
    )
}

pub(super) fn outcome_text(r: &Summary) -> String {
    match r.outcome {
        Outcome::Grasp => "grasp".into(),
        Outcome::Unknown => "unknown".into(),
        Outcome::GaveUp => "gave up".into(),
    }
}

pub(super) fn right_text(r: &Summary) -> &'static str {
    match r.correct {
        Some(true) => "yes",
        Some(false) => "no",
        None => "-",
    }
}

pub(super) fn decision_text(r: &Summary) -> String {
    match &r.decision {
        Some(d) => format!(
            "{} at ({:.3}, {:.3}), yaw {:.1}°, confidence {:.3}",
            d.class,
            d.x,
            d.y,
            d.yaw.to_degrees(),
            d.confidence
        ),
        None => r.why.clone().unwrap_or_default(),
    }
}

/// One scene's page: its runs' table, per run the probabilities and the map, the utility of
/// every run on one chart (per observation and per cost).
pub(super) fn scene_page(
    dir: &Path,
    scene: &str,
    runs: &[&Summary],
    db: Option<&Database>,
    images: &mut Vec<(PathBuf, (u32, u32))>,
    up: Option<&str>,
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut html = page_head(&format!("Vantage: {scene}"));
    if let Some(up) = up {
        let _ = writeln!(html, "<p><a href=\"{up}\">← all scenes</a></p>");
    }
    let _ = writeln!(html, "<h1>{}</h1>", html_escape(scene));
    html += "<table>\n<tr><th>policy</th><th>seed</th><th>outcome</th><th>right</th>\
             <th>observations</th><th>cost (s)</th><th>decision</th><th>truth</th></tr>\n";
    for r in runs {
        let truth = r.truth.as_ref().map_or(String::new(), |t| {
            format!(
                "{} at ({:.3}, {:.3}), yaw {:.1}°",
                t.class,
                t.x,
                t.y,
                t.yaw.to_degrees()
            )
        });
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{}</td>\
             <td>{}</td></tr>",
            html_escape(&r.policy),
            r.seed,
            outcome_text(r),
            right_text(r),
            r.observations,
            r.total_cost,
            html_escape(&decision_text(r)),
            html_escape(&truth)
        );
    }
    html += "</table>\n";

    let with_steps: Vec<&Summary> = runs
        .iter()
        .copied()
        .filter(|r| !r.steps.is_empty())
        .collect();
    if !with_steps.is_empty() {
        let utility = dir.join("utility.png");
        plots::line_chart(&utility, &utility_chart(&with_steps, false))?;
        let by_cost = dir.join("utility-cost.png");
        plots::line_chart(&by_cost, &utility_chart(&with_steps, true))?;
        html += "<h2>Utility</h2>\n<img src=\"utility.png\"><img src=\"utility-cost.png\">\n";
        images.extend([utility, by_cost].map(|p| (p, plots::CHART_SIZE)));
    }
    for (i, r) in runs.iter().enumerate() {
        // Two runs of one policy (two seeds) must not overwrite each other's plots.
        let tag = if runs.iter().filter(|o| o.policy == r.policy).count() > 1 {
            format!("{}-{}", folder_name(&r.policy), i + 1)
        } else {
            folder_name(&r.policy)
        };
        let _ = writeln!(
            html,
            "<h2>{} (seed {})</h2>",
            html_escape(&r.policy),
            r.seed
        );
        if !r.steps.is_empty() {
            let png = dir.join(format!("probabilities-{tag}.png"));
            plots::line_chart(&png, &probability_chart(r))?;
            let _ = write!(html, "<img src=\"probabilities-{tag}.png\">");
            images.push((png, plots::CHART_SIZE));
        }
        if let (Some(layout), Some(db)) = (&r.layout, db) {
            let png = dir.join(format!("map-{tag}.png"));
            let size = plots::map(&png, &scene_map(r, layout, db))?;
            let _ = write!(html, "<img src=\"map-{tag}.png\">");
            images.push((png, size));
        }
        html += "\n";
        html += &steps_table(&r.steps);
    }
    html += "</body></html>\n";
    let index = dir.join("index.html");
    std::fs::write(&index, html).with_context(|| format!("writing {}", index.display()))?;
    Ok(index)
}

pub(super) fn steps_table(steps: &[StepRecord]) -> String {
    let mut html = String::from(
        "<table>\n<tr><th>observation</th><th>θ (rad)</th><th>torso (m)</th><th>hypotheses</th>\
         <th>f</th><th>best</th><th>then</th><th>cost (s)</th><th>stages (ms)</th></tr>\n",
    );
    for (k, s) in steps.iter().enumerate() {
        let mass: f64 = s.hypotheses.iter().map(|h| h.p).sum();
        let best = s
            .hypotheses
            .iter()
            .max_by(|a, b| a.p.total_cmp(&b.p))
            .map_or("-".into(), |h| {
                format!(
                    "{} at ({:.3}, {:.3}), yaw {:.0}°, p {:.3}",
                    h.class,
                    h.x,
                    h.y,
                    h.yaw.to_degrees(),
                    h.p / mass.max(f64::MIN_POSITIVE)
                )
            });
        let then = match &s.action {
            ActionRecord::Move {
                theta,
                torso,
                expected_gain,
            } => format!("move to θ {theta:+.2}, torso {torso:.3} (Δ {expected_gain:.3})"),
            ActionRecord::Grasp { .. } => "grasp".into(),
            ActionRecord::GiveUp { why } => format!("give up: {why}"),
        };
        let l = &s.latency;
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{:+.2}</td><td>{:.3}</td><td>{}</td><td>{:.3}</td><td>{}</td>\
             <td>{}</td><td>{:.1}</td><td>{:.0} / {:.0} / {:.0} / {:.0}</td></tr>",
            k + 1,
            s.robot.theta,
            s.robot.torso,
            s.hypotheses.len(),
            s.utility,
            html_escape(&best),
            html_escape(&then),
            s.cost,
            l.segment_ms,
            l.register_ms,
            l.belief_ms,
            l.plan_ms
        );
    }
    html += "</table>\n<p>stages: segment / register / belief / plan.</p>\n";
    html
}
