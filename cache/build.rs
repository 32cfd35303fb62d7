//! The code that derives the cached data, as one hash: a cache built by other code (a change to
//! the templates, the symmetry labels, the grids, a dependency's version) is stale even when
//! the database and the parameters are the same.

use std::path::{Path, PathBuf};

/// The sources whose code shapes what the cache holds.
const SOURCES: &[&str] = &[
    "../cloud/src",
    "../world/src",
    "../belief/src",
    "../registrar/src",
    "../planner/src",
    "../pipeline/src/derived.rs",
    "src",
    "../Cargo.lock",
    // Features and profiles change what a dependency computes (parry's ray casts).
    "../Cargo.toml",
    "../cloud/Cargo.toml",
    "../world/Cargo.toml",
    "../belief/Cargo.toml",
    "../registrar/Cargo.toml",
    "../planner/Cargo.toml",
    "../pipeline/Cargo.toml",
    "Cargo.toml",
];

fn files(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(path)
            .expect("a source folder")
            .map(|e| e.expect("a folder entry").path())
            .collect();
        entries.sort();
        for e in entries {
            files(&e, out);
        }
    } else if path.is_file() {
        out.push(path.to_path_buf());
    }
}

fn main() {
    let mut all = Vec::new();
    for s in SOURCES {
        println!("cargo:rerun-if-changed={s}");
        files(Path::new(s), &mut all);
    }
    // FNV-1a: no dependency for a build script, and fast enough for a few hundred kB.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for f in &all {
        let name = f.to_string_lossy();
        let content = std::fs::read(f).expect("a source file");
        for &b in name.as_bytes().iter().chain(&[0]).chain(&content) {
            h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    println!("cargo:rustc-env=VANTAGE_DERIVATION_CODE={h:016x}");
}
