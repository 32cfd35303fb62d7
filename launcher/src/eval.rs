//! `vantage eval`: many scenes in closed loop, the policies side by side, rayon across
//! episodes, and the table of success, observations and cost per policy.

use std::path::Path;

use planner::Policy;
use rayon::prelude::*;
use world::random_scene::{random_scene, RandomSceneParams};
use world::{builtin_scene, Database, Scene, WorldError, BUILTIN_SCENES};

use crate::episode::{run_episode, Stages};
use crate::summary::{Outcome, Summary};

/// `paper` (the built-in scenes), `random:N` (seeded from `seed`), or a folder of scene TOMLs.
pub fn load_scenes(spec: &str, db: &Database, seed: u64) -> Result<Vec<Scene>, WorldError> {
    if spec == "paper" {
        return Ok(BUILTIN_SCENES
            .iter()
            .filter_map(|name| builtin_scene(name))
            .collect());
    }
    if let Some(n) = spec.strip_prefix("random:") {
        let n: u64 = n.parse().map_err(|_| {
            WorldError::invalid(
                spec,
                "random:N needs a whole number of scenes, e.g. random:100",
            )
        })?;
        return (0..n)
            .into_par_iter()
            .map(|i| random_scene(db, seed.wrapping_add(i), &RandomSceneParams::default()))
            .collect();
    }
    let dir = Path::new(spec);
    if !dir.is_dir() {
        return Err(WorldError::invalid(
            spec,
            "--scenes takes `paper`, `random:N` or a folder of scene TOML files",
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
pub struct PolicyStats {
    pub policy: String,
    pub episodes: usize,
    pub correct: usize,
    pub wrong: usize,
    pub gave_up: usize,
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
            PolicyStats {
                policy: p.clone(),
                episodes: mine.len(),
                correct: mine.iter().filter(|s| s.correct == Some(true)).count(),
                wrong: mine
                    .iter()
                    .filter(|s| s.outcome == Outcome::Grasp && s.correct != Some(true))
                    .count(),
                gave_up: mine.iter().filter(|s| s.outcome != Outcome::Grasp).count(),
                mean_observations: mine.iter().map(|s| s.observations as f64).sum::<f64>() / n,
                mean_cost: mine.iter().map(|s| s.total_cost as f64).sum::<f64>() / n,
            }
        })
        .collect()
}

/// The table `vantage eval` prints; costs also as a ratio to BFS's when BFS ran.
pub fn table(stats: &[PolicyStats]) -> String {
    let bfs = stats
        .iter()
        .find(|s| s.policy == "bfs")
        .map(|s| s.mean_cost);
    let mut out = format!(
        "{:<8} {:>8} {:>9} {:>6} {:>8} {:>13} {:>10} {:>8}\n",
        "policy", "scenes", "success", "wrong", "gave up", "observations", "cost (s)", "vs bfs"
    );
    for s in stats {
        let ratio = bfs
            .filter(|&b| b > 0.0)
            .map_or("-".to_string(), |b| format!("{:.2}", s.mean_cost / b));
        out += &format!(
            "{:<8} {:>8} {:>8.1}% {:>6} {:>8} {:>13.2} {:>10.2} {:>8}\n",
            s.policy,
            s.episodes,
            100.0 * s.correct as f64 / s.episodes.max(1) as f64,
            s.wrong,
            s.gave_up,
            s.mean_observations,
            s.mean_cost,
            ratio
        );
    }
    out
}
