//! The one way to open what a command names: the database and the graph file, with errors
//! that say which.

use std::path::Path;

use anyhow::{Context, Result};
use world::Database;

use crate::graph::Graph;

/// `builtin` or a database manifest.
pub fn database(name: &str) -> Result<Database> {
    Database::load(name).with_context(|| format!("loading the database {name}"))
}

/// The graph file at `path`, or the built-in closed loop.
pub fn graph(path: Option<&Path>) -> Result<Graph> {
    Ok(match path {
        Some(p) => Graph::load(p)?,
        None => Graph::builtin(),
    })
}
