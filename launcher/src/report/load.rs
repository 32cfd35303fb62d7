//! Loading what a report draws: a run's summary, a batch of them, or a log summed up.

use std::path::Path;

use anyhow::{Context, Result};
use world::{Database, Scene};

use crate::episode::Tolerance;
use crate::live::RunInfo;
use crate::summary::Summary;
use crate::watch::{RunContext, Watch};

/// The runs a file holds: a summary (`vantage run --summary`), `vantage eval --json`'s file (its
/// `runs`; an array of summaries, as older builds wrote it), or an MCAP log that `vantage run`
/// recorded.
pub fn load_runs(path: &Path) -> Result<Vec<Summary>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if wire::log::is_mcap(&bytes) {
        return Ok(vec![summary_of_log(path)?]);
    }
    let value: serde_json::Value = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: neither an MCAP log nor a summary JSON", path.display()))?;
    let value = match value {
        serde_json::Value::Object(mut o) if o.contains_key("runs") => {
            o.remove("runs").unwrap_or_default()
        }
        v => v,
    };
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
