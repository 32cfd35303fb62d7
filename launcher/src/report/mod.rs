//! `vantage report` and `vantage eval --report`: PNG plots of runs in the manner of the paper's
//! Fig. 6–8 (each hypothesis's probability per observation, the utility against its goal, the
//! policies side by side), a top-down map of the scene, and an index.html with the tables.

mod charts;
mod load;
mod map;
mod pages;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use world::Database;

use crate::summary::Summary;

pub use load::{load_runs, summary_of_log};
use pages::{batch_page, scene_page};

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

#[cfg(test)]
mod tests {
    use super::pages::html_escape;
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
