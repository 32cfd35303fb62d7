//! The one way to open what a command names: the database and the graph file, with errors
//! that say which.

use std::path::Path;

use anyhow::{Context, Result};
use pipeline::{Derived, Parts, StageParams};
use world::Database;

use crate::graph::Graph;

/// `builtin` or a database manifest.
pub fn database(name: &str) -> Result<Database> {
    Database::load(name).with_context(|| format!("loading the database {name}"))
}

/// The database and the derived `parts` under `params`, from the cache (`cache` crate) or
/// built and kept there; what happened is said on stderr when it was not a plain read.
pub fn derived(name: &str, params: &StageParams, parts: Parts) -> Result<(Database, Derived)> {
    let opened = cache::open(
        &cache::Location::from_env(),
        name,
        params,
        parts,
        &mut |m| eprintln!("{m}"),
    )
    .with_context(|| format!("loading the database {name}"))?;
    if let cache::Provenance::Built { .. } = opened.provenance {
        eprintln!("{}", opened.provenance);
    }
    Ok((opened.db, opened.derived))
}

/// The graph file at `path`, or the built-in closed loop.
pub fn graph(path: Option<&Path>) -> Result<Graph> {
    Ok(match path {
        Some(p) => Graph::load(p)?,
        None => Graph::builtin(),
    })
}
