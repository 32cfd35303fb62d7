//! `vantage eval`: many scenes in closed loop, the policies side by side, rayon across
//! episodes, the table of success, observations and cost per policy, and the calibration of
//! the grasps' confidence (how often a grasp said at 0.9 is right).

use std::path::Path;

use planner::Policy;
use rayon::prelude::*;
use world::random_scene::family_scene;
use world::{builtin_scene, Database, Scene, WorldError, BUILTIN_SCENES};

use crate::episode::{run_episode, Stages};
use crate::summary::{Outcome, Summary};

/// `paper` (the built-in scenes), `FAMILY:N` (N scenes of one of the seeded families,
/// [`world::random_scene::FAMILIES`], from `seed` on), or a folder of scene TOMLs.
pub fn load_scenes(spec: &str, db: &Database, seed: u64) -> Result<Vec<Scene>, WorldError> {
    if spec == "paper" {
        return Ok(BUILTIN_SCENES
            .iter()
            .filter_map(|name| builtin_scene(name))
            .collect());
    }
    let family = spec.split_once(':').filter(|_| !Path::new(spec).is_dir());
    if let Some((family, n)) = family {
        let n: u64 = n.parse().map_err(|_| {
            WorldError::invalid(
                spec,
                format!("{family}:N needs a whole number of scenes, e.g. {family}:100"),
            )
        })?;
        return (0..n)
            .into_par_iter()
            .map(|i| family_scene(db, family, seed.wrapping_add(i)))
            .collect();
    }
    let dir = Path::new(spec);
    if !dir.is_dir() {
        return Err(WorldError::invalid(
            spec,
            "--scenes takes `paper`, `random:N`, `behind:N` or a folder of scene TOML files",
        ));
    }
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| WorldError::invalid(spec, format!("cannot read the folder: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(WorldError::invalid(spec, "no .toml scene in this folder"));
    }
    files.iter().map(|f| Scene::load(f, db)).collect()
}

/// Every scene under every policy; in scene order, then policy order, whatever the threads.
/// Scene i's noise is seeded `seed + i` for every policy, so they all start from the same scan.
pub fn evaluate(
    stages: &Stages,
    scenes: &[Scene],
    policies: &[Policy],
    seed: u64,
    progress: bool,
) -> Result<Vec<Summary>, WorldError> {
    let planners: Vec<_> = policies.iter().map(|&p| stages.planner(p)).collect();
    let jobs: Vec<(usize, usize)> = (0..scenes.len())
        .flat_map(|s| (0..planners.len()).map(move |p| (s, p)))
        .collect();
    let bar = crate::progress::counting(jobs.len() as u64, "episodes", progress);
    let out = jobs
        .par_iter()
        .map(|&(s, p)| {
            let r = run_episode(
                stages,
                &planners[p],
                &scenes[s],
                seed.wrapping_add(s as u64),
            );
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    out
}

/// Per policy: episodes, right decisions, mean observations, mean total cost.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PolicyStats {
    pub policy: String,
    pub episodes: usize,
    pub correct: usize,
    /// Grasps that were not right: of another class, or of the right class too far off.
    pub wrong: usize,
    /// Of those, the grasps of another class than the target's (a wrong object in the hand).
    pub wrong_class: usize,
    pub gave_up: usize,
    /// Episodes whose target the first scan did not show at all (simulator's truth), and how
    /// many of them were decided right: found by looking, then grasped as what it is.
    pub hidden_at_start: usize,
    pub hidden_right: usize,
    pub mean_observations: f64,
    pub mean_cost: f64,
}

pub fn stats(summaries: &[Summary], policies: &[Policy]) -> Vec<PolicyStats> {
    let names: Vec<String> = policies.iter().map(|p| p.name().to_string()).collect();
    stats_by_name(summaries, &names)
}

/// [`stats`] for policies named as the summaries name them.
pub fn stats_by_name(summaries: &[Summary], policies: &[String]) -> Vec<PolicyStats> {
    policies
        .iter()
        .map(|p| {
            let mine: Vec<&Summary> = summaries.iter().filter(|s| &s.policy == p).collect();
            let n = mine.len().max(1) as f64;
            let hidden: Vec<&&Summary> = mine
                .iter()
                .filter(|s| s.target_points_at_start == Some(0))
                .collect();
            PolicyStats {
                policy: p.clone(),
                episodes: mine.len(),
                correct: mine.iter().filter(|s| s.correct == Some(true)).count(),
                wrong: mine
                    .iter()
                    .filter(|s| s.outcome == Outcome::Grasp && s.correct != Some(true))
                    .count(),
                wrong_class: mine.iter().filter(|s| grasped_another_class(s)).count(),
                gave_up: mine.iter().filter(|s| s.outcome != Outcome::Grasp).count(),
                hidden_at_start: hidden.len(),
                hidden_right: hidden.iter().filter(|s| s.correct == Some(true)).count(),
                mean_observations: mine.iter().map(|s| s.observations as f64).sum::<f64>() / n,
                mean_cost: mine.iter().map(|s| s.total_cost as f64).sum::<f64>() / n,
            }
        })
        .collect()
}

/// A grasp of another class than the simulated target's.
fn grasped_another_class(s: &Summary) -> bool {
    s.outcome == Outcome::Grasp
        && matches!((&s.decision, &s.truth), (Some(d), Some(t)) if d.class != t.class)
}

/// The confidence buckets of the calibration, [from, to) each, the last closed at 1.
pub const CONFIDENCE_BUCKETS: [(f64, f64); 5] =
    [(0.0, 0.5), (0.5, 0.8), (0.8, 0.9), (0.9, 0.95), (0.95, 1.0)];

/// The grasps of one policy whose confidence fell in [from, to), and how many were right.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CalibrationRow {
    pub policy: String,
    pub from: f64,
    pub to: f64,
    pub grasps: usize,
    pub right: usize,
    /// Grasps of another class than the target's (the rest of the wrong ones were of its class,
    /// too far off).
    pub wrong_class: usize,
}

/// Per policy and [`CONFIDENCE_BUCKETS`] bucket: the grasps decided with that confidence and
/// the share right. A well calibrated belief is right in about the share its confidence says;
/// a wrong grasp in the top bucket is the failure that matters most.
pub fn calibration(summaries: &[Summary], policies: &[String]) -> Vec<CalibrationRow> {
    policies
        .iter()
        .flat_map(|p| {
            CONFIDENCE_BUCKETS
                .iter()
                .enumerate()
                .map(move |(k, &(from, to))| {
                    let grasps: Vec<&Summary> = summaries
                        .iter()
                        .filter(|s| &s.policy == p && s.outcome == Outcome::Grasp)
                        .filter(|s| {
                            s.decision
                                .as_ref()
                                .is_some_and(|d| bucket_of(d.confidence) == Some(k))
                        })
                        .collect();
                    CalibrationRow {
                        policy: p.clone(),
                        from,
                        to,
                        grasps: grasps.len(),
                        right: grasps.iter().filter(|s| s.correct == Some(true)).count(),
                        wrong_class: grasps.iter().filter(|s| grasped_another_class(s)).count(),
                    }
                })
        })
        .collect()
}

/// The bucket of [`CONFIDENCE_BUCKETS`] a confidence falls in (none outside [0, 1]).
pub fn bucket_of(confidence: f64) -> Option<usize> {
    let last = CONFIDENCE_BUCKETS.len() - 1;
    CONFIDENCE_BUCKETS
        .iter()
        .position(|&(from, to)| confidence >= from && confidence < to)
        .or((confidence == CONFIDENCE_BUCKETS[last].1).then_some(last))
}

/// The calibration as `vantage eval` prints it.
pub fn calibration_table(rows: &[CalibrationRow]) -> String {
    let mut out = format!(
        "grasps by confidence
{:<8} {:>11} {:>7} {:>6} {:>12} {:>12}
",
        "policy", "confidence", "grasps", "right", "share right", "wrong class"
    );
    for r in rows {
        let share = if r.grasps == 0 {
            "-".to_string()
        } else {
            format!("{:.1}%", 100.0 * r.right as f64 / r.grasps as f64)
        };
        out += &format!(
            "{:<8} {:>11} {:>7} {:>6} {:>12} {:>12}
",
            r.policy,
            format!("{:.2}–{:.2}", r.from, r.to),
            r.grasps,
            r.right,
            share,
            r.wrong_class
        );
    }
    out
}

/// What `vantage eval --json` writes: every run's summary, and the two tables.
#[derive(serde::Serialize)]
pub struct EvalFile<'a> {
    pub runs: &'a [Summary],
    pub stats: Vec<PolicyStats>,
    pub calibration: Vec<CalibrationRow>,
}

/// The table `vantage eval` prints; costs also as a ratio to BFS's when BFS ran; "hidden
/// right": of the targets the first scan did not show, how many were decided right.
pub fn table(stats: &[PolicyStats]) -> String {
    let bfs = stats
        .iter()
        .find(|s| s.policy == "bfs")
        .map(|s| s.mean_cost);
    let mut out = format!(
        "{:<8} {:>8} {:>9} {:>6} {:>12} {:>8} {:>13} {:>13} {:>10} {:>8}\n",
        "policy",
        "scenes",
        "success",
        "wrong",
        "wrong class",
        "gave up",
        "hidden right",
        "observations",
        "cost (s)",
        "vs bfs"
    );
    for s in stats {
        let ratio = bfs
            .filter(|&b| b > 0.0)
            .map_or("-".to_string(), |b| format!("{:.2}", s.mean_cost / b));
        out += &format!(
            "{:<8} {:>8} {:>8.1}% {:>6} {:>12} {:>8} {:>13} {:>13.2} {:>10.2} {:>8}\n",
            s.policy,
            s.episodes,
            100.0 * s.correct as f64 / s.episodes.max(1) as f64,
            s.wrong,
            s.wrong_class,
            s.gave_up,
            format!("{}/{}", s.hidden_right, s.hidden_at_start),
            s.mean_observations,
            s.mean_cost,
            ratio
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::{DecisionRecord, ObjectPose};

    /// A grasp of `class` at `confidence` of a mug target, right or not.
    fn grasp(class: &str, confidence: f64, correct: bool) -> Summary {
        let pose = |class: &str| ObjectPose {
            class: class.into(),
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        };
        Summary {
            scene: "s".into(),
            policy: "greedy".into(),
            seed: 0,
            outcome: Outcome::Grasp,
            why: None,
            truth: Some(pose("mug")),
            decision: Some(DecisionRecord {
                class: class.into(),
                x: 0.0,
                y: 0.0,
                yaw: 0.0,
                grasp_pose: [[0.0; 4]; 4],
                confidence,
            }),
            correct: Some(correct),
            steps: Vec::new(),
            stop_utility: None,
            layout: None,
            total_cost: 0.0,
            observations: 1,
            target_points_at_start: None,
            processes: Vec::new(),
        }
    }

    #[test]
    fn only_targets_the_first_scan_did_not_show_count_as_hidden() {
        let shown = |n, correct| Summary {
            target_points_at_start: Some(n),
            ..grasp("mug", 0.97, correct)
        };
        let runs = [
            shown(0, true),
            shown(0, false),
            shown(1, false),
            grasp("mug", 0.97, true),
        ];
        let stats = stats_by_name(&runs, &["greedy".to_string()]);
        assert_eq!((stats[0].hidden_right, stats[0].hidden_at_start), (1, 2));
        assert!(table(&stats).contains("1/2"), "{}", table(&stats));
    }

    #[test]
    fn a_wrong_grasp_of_the_targets_class_is_not_counted_as_another_class() {
        let runs = [
            grasp("mug", 0.97, true),
            grasp("mug", 0.96, false),
            grasp("tumbler", 0.98, false),
            grasp("tumbler", 0.85, false),
        ];
        let stats = stats_by_name(&runs, &["greedy".to_string()]);
        assert_eq!((stats[0].wrong, stats[0].wrong_class), (3, 2));
        let rows = calibration(&runs, &["greedy".to_string()]);
        let top = rows.iter().find(|r| r.from == 0.95).unwrap();
        assert_eq!((top.grasps, top.right, top.wrong_class), (3, 1, 1));
        assert!(calibration_table(&rows).contains("wrong class"));
    }

    #[test]
    fn each_confidence_falls_in_one_bucket() {
        assert_eq!(bucket_of(0.3), Some(0));
        assert_eq!(bucket_of(0.5), Some(1));
        assert_eq!(bucket_of(0.8999), Some(2));
        assert_eq!(bucket_of(0.9), Some(3));
        assert_eq!(bucket_of(0.95), Some(4));
        assert_eq!(bucket_of(1.0), Some(4));
        assert_eq!(bucket_of(1.2), None);
        assert_eq!(bucket_of(f64::NAN), None);
    }
}
