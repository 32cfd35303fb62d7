//! `vantage report` and `vantage eval --report`: PNG plots of runs in the manner of the paper's
//! Fig. 6–8 (each hypothesis's probability per observation, the utility against its goal, the
//! policies side by side), a top-down map of the scene, and an index.html with the tables.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cloud::planar::convex_hull;
use cloud::Primitive;
use plots::{
    BarChart, Color, Distribution, LineChart, Map, RGBAColor, RGBColor, Series, Shape, BLACK,
};
use world::{Database, Scene};

use crate::episode::Tolerance;
use crate::live::RunInfo;
use crate::summary::{ActionRecord, Outcome, StepRecord, Summary};
use crate::watch::{RunContext, Watch};

/// The runs a file holds: a summary (`vantage run --summary`), an array of them (`vantage eval
/// --json`), or an MCAP log that `vantage run` recorded.
pub fn load_runs(path: &Path) -> Result<Vec<Summary>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if wire::log::is_mcap(&bytes) {
        return Ok(vec![summary_of_log(path)?]);
    }
    let value: serde_json::Value = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: neither an MCAP log nor a summary JSON", path.display()))?;
    let runs = if value.is_array() {
        serde_json::from_value(value)
    } else {
        serde_json::from_value(value).map(|s| vec![s])
    }
    .with_context(|| {
        format!(
            "{}: not a run summary (vantage run --summary)",
            path.display()
        )
    })?;
    Ok(runs)
}

/// The run a log recorded, as `vantage run` would have summed it up: the messages in order, the
/// scene and database from its `run` metadata (the map and the check need them; without them
/// the report has no map), Q from the belief's parameters.
pub fn summary_of_log(path: &Path) -> Result<Summary> {
    let log = wire::log::read_log(path)?;
    if let Some(why) = &log.cut_short {
        eprintln!(
            "{}: cut short ({why}); reporting what was read",
            path.display()
        );
    }
    let info = RunInfo::of_log(&log, path)?;
    let params: Option<crate::episode::StageParams> = crate::graph::params_of_log(&log)
        .map(|t| toml::from_str(&t))
        .transpose()
        .with_context(|| format!("{}: the `params` metadata", path.display()))?;
    let policy = params
        .as_ref()
        .map_or("?", |p| p.planner.policy.name())
        .to_string();
    let belief = params.map(|p| p.belief).unwrap_or_default();
    let world = Database::load(&info.db).and_then(|db| {
        let scene = Scene::resolve(&info.scene, &db)?;
        Ok((db, scene))
    });
    if let Err(e) = &world {
        eprintln!(
            "{}: the scene {} (database {}) does not load, so the report has no map: {e}",
            path.display(),
            info.scene,
            info.db
        );
    }
    let classes = match &world {
        Ok((db, _)) => db.objects.iter().map(|o| o.name.clone()).collect(),
        Err(_) => Vec::new(),
    };
    let mut watch = Watch::new(classes);
    for (_, m) in log.messages {
        watch.take(m);
    }
    Ok(watch.summary(&RunContext {
        scene_name: world
            .as_ref()
            .map_or_else(|_| info.scene.clone(), |(_, s)| s.name.clone()),
        policy,
        seed: info.seed,
        truth: world.as_ref().ok().map(|(db, s)| (s, db)),
        tolerance: Tolerance::default(),
        q: belief.q,
    }))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A folder name for a scene: its name with anything but letters, digits, `-` and `_` as `_`.
fn folder_name(scene: &str) -> String {
    let s: String = scene
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "scene".into()
    } else {
        s
    }
}

/// What a report wrote: the page, and each image with its pixel size.
#[derive(Debug, Default)]
pub struct Written {
    pub index: PathBuf,
    pub images: Vec<(PathBuf, (u32, u32))>,
}

/// Writes the report of `runs` into `out`: for one scene its page; for several, a batch page
/// (success and cost per policy, the cost distributions) linking a page per scene. `db` draws
/// the objects on the maps (runs without a layout get none).
pub fn write_report(
    out: &Path,
    runs: &[Summary],
    db: Option<&Database>,
    progress: bool,
) -> Result<Written> {
    anyhow::ensure!(!runs.is_empty(), "no run to report");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut scenes: BTreeMap<&str, Vec<&Summary>> = BTreeMap::new();
    for r in runs {
        scenes.entry(r.scene.as_str()).or_default().push(r);
    }
    let mut written = Written::default();
    if scenes.len() == 1 {
        let (name, runs) = scenes.into_iter().next().expect("one scene");
        written.index = scene_page(out, name, &runs, db, &mut written.images, None)?;
        return Ok(written);
    }
    let bar = crate::progress::counting(scenes.len() as u64, "scene pages", progress);
    let mut links = Vec::new();
    for (name, runs) in &scenes {
        let folder = folder_name(name);
        let page = scene_page(
            &out.join(&folder),
            name,
            runs,
            db,
            &mut written.images,
            Some("../index.html"),
        )?;
        links.push((name.to_string(), format!("{folder}/index.html"), page));
        bar.inc(1);
    }
    bar.finish_and_clear();
    written.index = batch_page(out, runs, &links, &mut written.images)?;
    Ok(written)
}

/// The policies in the order they first appear.
fn policies(runs: &[Summary]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in runs {
        if !out.contains(&r.policy) {
            out.push(r.policy.clone());
        }
    }
    out
}

fn batch_page(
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
    let mut html = page_head("Vantage: evaluation");
    let _ = write!(
        html,
        "<h1>Evaluation: {} scenes, {} episodes</h1>\n<pre>{}</pre>\n",
        scene_links.len(),
        runs.len(),
        html_escape(&crate::eval::table(&stats))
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

fn page_head(title: &str) -> String {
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

fn outcome_text(r: &Summary) -> String {
    match r.outcome {
        Outcome::Grasp => "grasp".into(),
        Outcome::Unknown => "unknown".into(),
        Outcome::GaveUp => "gave up".into(),
    }
}

fn right_text(r: &Summary) -> &'static str {
    match r.correct {
        Some(true) => "yes",
        Some(false) => "no",
        None => "-",
    }
}

fn decision_text(r: &Summary) -> String {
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
fn scene_page(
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

fn steps_table(steps: &[StepRecord]) -> String {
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

/// f per observation (or per cumulative cost) of every run, with the stop line.
fn utility_chart(runs: &[&Summary], by_cost: bool) -> LineChart {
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
/// The hypotheses are spawned once, at the first view, and keep their order: hypothesis i is
/// the i-th record of every step.
fn probability_chart(r: &Summary) -> LineChart {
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

fn rgba(c: RGBColor, alpha: f64) -> RGBAColor {
    c.mix(alpha)
}

const TABLE: RGBColor = RGBColor(205, 170, 125);
const TARGET: RGBColor = RGBColor(214, 39, 40);
const OBJECT: RGBColor = RGBColor(120, 120, 120);
const FITTED: RGBColor = RGBColor(255, 127, 14);
const ROBOT: RGBColor = RGBColor(31, 119, 180);
const DECIDED: RGBColor = RGBColor(44, 160, 44);

fn hull_of(points: impl Iterator<Item = [f32; 2]>) -> Vec<(f64, f64)> {
    let pts: Vec<[f32; 2]> = points.collect();
    convex_hull(&pts)
        .into_iter()
        .map(|p| (p[0] as f64, p[1] as f64))
        .collect()
}

fn primitive_outline(p: &Primitive) -> Shape {
    let stroke = Some(rgba(FITTED, 1.0));
    match *p {
        // From above, a sphere and a vertical cylinder are both discs.
        Primitive::Sphere {
            center: [x, y, _],
            radius,
            ..
        }
        | Primitive::Cylinder {
            center: [x, y],
            radius,
            ..
        } => Shape::Disc {
            centre: (x as f64, y as f64),
            radius: radius as f64,
            fill: None,
            stroke,
        },
        Primitive::Box {
            center,
            half_extents,
            yaw,
            ..
        } => {
            let points = Primitive::box_corners(center, half_extents, yaw)
                .iter()
                .map(|q| (q[0] as f64, q[1] as f64))
                .collect();
            Shape::Polygon {
                points,
                fill: None,
                stroke,
            }
        }
    }
}

/// The scene from above: the table, every body (the target red), the primitives fitted at the
/// last observation, the robot's viewpoints in order, the decided pose and its grasp.
fn scene_map(r: &Summary, layout: &Scene, db: &Database) -> Map {
    let mut shapes = Vec::new();
    let [w, d] = layout.table.size.map(|v| v as f64 / 2.0);
    shapes.push(Shape::Polygon {
        points: vec![(-w, -d), (w, -d), (w, d), (-w, d)],
        fill: Some(rgba(TABLE, 0.35)),
        stroke: Some(rgba(TABLE, 1.0)),
    });
    // Bodies that do not load (a scene edited since) are left out, not fatal to the report.
    if let Ok(meshes) = world::sim::scene_meshes(layout, db) {
        let target = layout.objects.iter().position(|o| o.target);
        for (i, (name, mesh)) in meshes.iter().enumerate() {
            let colour = if Some(i) == target { TARGET } else { OBJECT };
            let outline = hull_of(mesh.vertices.iter().map(|v| [v.x, v.y]));
            let centre = outline
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
            let k = outline.len().max(1) as f64;
            shapes.push(Shape::Polygon {
                points: outline.clone(),
                fill: Some(rgba(colour, 0.45)),
                stroke: Some(rgba(colour, 0.9)),
            });
            if i < layout.objects.len() {
                shapes.push(Shape::Label {
                    at: (centre.0 / k, centre.1 / k),
                    text: name.clone(),
                    colour: rgba(BLACK, 0.8),
                });
            }
        }
    }
    if let Some(last) = r.steps.last() {
        shapes.extend(last.obstacles.iter().map(primitive_outline));
    }
    if let Some(dec) = &r.decision {
        if let Some(model) = db.get(&dec.class) {
            let pose = cloud::Pose2::new(dec.x, dec.y, dec.yaw);
            let iso = pose.to_isometry(layout.table.height);
            shapes.push(Shape::Polygon {
                points: hull_of(model.mesh.vertices.iter().map(|v| {
                    let p = iso.transform_point(v);
                    [p.x, p.y]
                })),
                fill: None,
                stroke: Some(rgba(DECIDED, 1.0)),
            });
        }
        let m = dec.grasp_pose;
        let at = (m[0][3] as f64, m[1][3] as f64);
        // The gripper frame: x the approach, y the fingers' closing direction. The closing line
        // shows a grasp from above; an approach from the side also gets its arrow.
        let (cx, cy) = (m[0][1] as f64 * 0.04, m[1][1] as f64 * 0.04);
        shapes.push(Shape::Line {
            from: (at.0 - cx, at.1 - cy),
            to: (at.0 + cx, at.1 + cy),
            colour: rgba(DECIDED, 1.0),
        });
        let (ax, ay) = (m[0][0] as f64, m[1][0] as f64);
        let horizontal = ax.hypot(ay);
        if horizontal > 0.3 {
            let back = 0.15 / horizontal;
            shapes.push(Shape::Arrow {
                from: (at.0 - ax * back, at.1 - ay * back),
                to: at,
                colour: rgba(DECIDED, 1.0),
            });
        }
    }
    let radius = layout.robot.radius as f64;
    let bases: Vec<(f64, f64)> = r
        .steps
        .iter()
        .filter(|s| s.robot.theta.is_finite())
        .map(|s| {
            let t = s.robot.theta as f64;
            (radius * t.cos(), radius * t.sin())
        })
        .collect();
    for pair in bases.windows(2) {
        if pair[0] != pair[1] {
            shapes.push(Shape::Arrow {
                from: pair[0],
                to: pair[1],
                colour: rgba(ROBOT, 0.6),
            });
        }
    }
    for (k, &b) in bases.iter().enumerate() {
        shapes.push(Shape::Dot {
            at: b,
            pixels: 7,
            colour: rgba(ROBOT, 1.0),
        });
        // Labels of viewpoints that coincide are stacked, not drawn over each other.
        let same_before = bases[..k].iter().filter(|&&o| o == b).count() as f64;
        shapes.push(Shape::Label {
            at: (b.0 * 1.06, b.1 * 1.06 - 0.05 * same_before),
            text: format!("{}", k + 1),
            colour: rgba(BLACK, 1.0),
        });
    }
    Map {
        title: format!(
            "{}, {}: the scene from above, viewpoints in order",
            r.scene, r.policy
        ),
        shapes,
        legend: vec![
            ("table".into(), rgba(TABLE, 0.6)),
            ("target (truth)".into(), rgba(TARGET, 0.6)),
            ("other bodies (truth)".into(), rgba(OBJECT, 0.6)),
            ("obstacle primitives, last view".into(), rgba(FITTED, 1.0)),
            ("viewpoints 1, 2, …".into(), rgba(ROBOT, 1.0)),
            (
                "decided pose, grasp (fingers' line)".into(),
                rgba(DECIDED, 1.0),
            ),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_names_are_safe() {
        assert_eq!(folder_name("scene1"), "scene1");
        assert_eq!(folder_name("../x y"), "___x_y");
        assert_eq!(folder_name(""), "scene");
    }

    #[test]
    fn html_is_escaped() {
        assert_eq!(html_escape("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }
}
