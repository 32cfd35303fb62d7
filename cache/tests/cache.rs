//! The cache of derived data: what it reads back is what was built, bit for bit; a file that is
//! corrupt, cut short, foreign or not a cache at all is rebuilt, never trusted; the key follows
//! the mesh files and the shaping parameters and nothing else; a folder that cannot be written
//! is built around; old files are pruned.

use std::path::{Path, PathBuf};

use cache::{Key, Location, Parts, Provenance};
use pipeline::{Derived, StageParams};
use world::Database;

/// A one-class database from a manifest: the built-in mug as an OBJ file (a small class, so
/// that each build takes well under a second).
fn mug_manifest(dir: &Path) -> PathBuf {
    let mug = world::builtin::builtin_mesh("mug").unwrap();
    let mut obj = String::new();
    for v in &mug.vertices {
        obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
    }
    for t in &mug.triangles {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    std::fs::write(dir.join("mug.obj"), obj).unwrap();
    let manifest = dir.join("db.toml");
    std::fs::write(
        &manifest,
        "[[object]]\nname = \"mug\"\nmesh = \"mug.obj\"\nup = \"z\"\n",
    )
    .unwrap();
    manifest
}

fn open(location: &Location, spec: &Path, params: &StageParams, parts: Parts) -> cache::Opened {
    cache::open(location, spec.to_str().unwrap(), params, parts, &mut |_| {}).unwrap()
}

fn bytes<T: serde::Serialize + ?Sized>(v: &T) -> Vec<u8> {
    postcard::to_stdvec(v).unwrap()
}

fn why_rebuilt(p: &Provenance) -> String {
    match p {
        Provenance::Built { why, .. } => why.clone(),
        Provenance::Loaded { path, .. } => {
            panic!("read from {} instead of rebuilt", path.display())
        }
    }
}

#[test]
fn what_is_read_back_is_what_was_built() {
    let dir = tempfile::tempdir().unwrap();
    let spec = mug_manifest(dir.path());
    let location = Location::Dir(dir.path().join("cache"));
    let params = StageParams::default();
    let first = open(&location, &spec, &params, Parts::ALL);
    assert!(matches!(
        first.provenance,
        Provenance::Built { path: Some(_), .. }
    ));
    let again = open(&location, &spec, &params, Parts::ALL);
    assert!(
        matches!(again.provenance, Provenance::Loaded { .. }),
        "{}",
        again.provenance
    );
    let db = Database::load(spec.to_str().unwrap()).unwrap();
    let here = Derived::build_to_keep(&db, &params, &mut |_, _| {});
    assert_eq!(bytes(&again.db), bytes(&db));
    assert_eq!(bytes(&again.derived.models), bytes(&here.models));
    assert_eq!(bytes(&again.derived.templates), bytes(&here.templates));
    assert_eq!(bytes(&*again.derived.views), bytes(&*here.views));
    assert!(
        again.derived.models[0].mesh.is_some(),
        "the mesh is given back"
    );
    // Each process reads only its parts.
    let registrar = open(&location, &spec, &params, Parts::REGISTRAR);
    assert_eq!(registrar.derived.templates.len(), 1);
    assert!(registrar.derived.models.is_empty() && registrar.derived.views.is_empty());
}

#[test]
fn a_corrupt_cut_foreign_or_alien_file_is_rebuilt_never_trusted() {
    let dir = tempfile::tempdir().unwrap();
    let spec = mug_manifest(dir.path());
    let folder = dir.path().join("cache");
    let location = Location::Dir(folder.clone());
    let params = StageParams::default();
    open(&location, &spec, &params, Parts::ALL);
    let key = Key::of(spec.to_str().unwrap(), &params).unwrap();
    let file = folder.join(key.file_name());
    let sound = std::fs::read(&file).unwrap();

    // One bit flipped in each third of the file: the header or a section no longer matches
    // its hash.
    for at in [sound.len() / 3, sound.len() / 2, sound.len() - 10] {
        let mut bad = sound.clone();
        bad[at] ^= 0x10;
        std::fs::write(&file, &bad).unwrap();
        let why = why_rebuilt(&open(&location, &spec, &params, Parts::ALL).provenance);
        assert!(why.contains("corrupt"), "byte {at}: {why}");
        assert_eq!(
            std::fs::read(&file).unwrap().len(),
            sound.len(),
            "rewritten"
        );
    }
    // Cut short.
    std::fs::write(&file, &sound[..sound.len() / 2]).unwrap();
    let why = why_rebuilt(&open(&location, &spec, &params, Parts::ALL).provenance);
    assert!(
        why.contains("cut short") || why.contains("corrupt"),
        "{why}"
    );
    // Not a cache at all.
    std::fs::write(&file, b"hello").unwrap();
    let why = why_rebuilt(&open(&location, &spec, &params, Parts::ALL).provenance);
    assert!(
        why.contains("corrupt") || why.contains("not a Vantage cache"),
        "{why}"
    );
    std::fs::write(&file, vec![b'x'; 4096]).unwrap();
    let why = why_rebuilt(&open(&location, &spec, &params, Parts::ALL).provenance);
    assert!(why.contains("not a Vantage cache"), "{why}");
    // Other shaping parameters: a file of its own, and the reason says what the folder holds.
    let mut voxel = params.clone();
    voxel.registrar.template_voxel *= 1.25;
    let why = why_rebuilt(&open(&location, &spec, &voxel, Parts::NONE).provenance);
    assert!(why.contains("built with other parameters"), "{why}");
    // Another key's file under this key's name.
    let mut other = params.clone();
    other.registrar.voxel *= 1.5;
    let other_key = Key::of(spec.to_str().unwrap(), &other).unwrap();
    std::fs::copy(&file, folder.join(other_key.file_name())).unwrap();
    let why = why_rebuilt(&open(&location, &spec, &other, Parts::ALL).provenance);
    assert!(why.contains("foreign"), "{why}");
    // And after all that, the sound file is read.
    let last = open(&location, &spec, &params, Parts::ALL);
    assert!(matches!(last.provenance, Provenance::Loaded { .. }));
}

#[test]
fn the_key_follows_the_meshes_and_the_shaping_parameters_only() {
    let dir = tempfile::tempdir().unwrap();
    let spec = mug_manifest(dir.path());
    let spec = spec.to_str().unwrap();
    let params = StageParams::default();
    let key = Key::of(spec, &params).unwrap();
    assert_eq!(Key::of(spec, &params).unwrap(), key);

    let mut policy = params.clone();
    policy.planner.policy = planner::Policy::Random;
    policy.belief.accept_error *= 2.0;
    policy.segmenter = Default::default();
    policy.registrar.sac_iterations += 1;
    policy.registrar.seed += 1;
    assert_eq!(
        Key::of(spec, &policy).unwrap(),
        key,
        "not shaping the parts"
    );

    let mut samples = params.clone();
    samples.planner.samples += 1;
    let mut margin = params.clone();
    margin.belief.visibility.self_margin *= 2.0;
    let mut voxel = params.clone();
    voxel.registrar.voxel *= 2.0;
    for changed in [samples, margin, voxel] {
        assert_ne!(Key::of(spec, &changed).unwrap(), key);
    }
    // The mesh file edited (one vertex moved) under the same manifest.
    let obj = dir.path().join("mug.obj");
    let text = std::fs::read_to_string(&obj)
        .unwrap()
        .replacen("v ", "v 0.0001", 1);
    std::fs::write(&obj, text).unwrap();
    assert_ne!(Key::of(spec, &params).unwrap(), key, "a changed mesh file");
    assert_ne!(Key::of("builtin", &params).unwrap(), key);
}

#[test]
fn a_folder_that_cannot_be_written_is_built_around_and_the_cache_can_be_off() {
    let dir = tempfile::tempdir().unwrap();
    let spec = mug_manifest(dir.path());
    let params = StageParams::default();
    // A file where the folder would be.
    let blocked = dir.path().join("blocked");
    std::fs::write(&blocked, b"").unwrap();
    let opened = open(&Location::Dir(blocked), &spec, &params, Parts::BELIEF);
    assert!(matches!(
        opened.provenance,
        Provenance::Built { path: None, .. }
    ));
    assert!(why_rebuilt(&opened.provenance).contains("cannot be written"));
    // Only the parts asked for: nothing else could be kept.
    assert_eq!(opened.derived.models.len(), 1);
    assert!(opened.derived.templates.is_empty() && opened.derived.views.is_empty());
    let off = open(&Location::Off, &spec, &params, Parts::PLANNER);
    assert!(why_rebuilt(&off.provenance).contains("off"));
    assert_eq!(off.derived.views.len(), 1);
}

#[test]
fn old_files_are_pruned() {
    let dir = tempfile::tempdir().unwrap();
    let spec = mug_manifest(dir.path());
    let folder = dir.path().join("cache");
    std::fs::create_dir_all(&folder).unwrap();
    for k in 0..6 {
        std::fs::write(folder.join(format!("{k:016x}.derived")), b"old").unwrap();
    }
    std::fs::write(folder.join("notes.txt"), b"not ours").unwrap();
    open(
        &Location::Dir(folder.clone()),
        &spec,
        &StageParams::default(),
        Parts::NONE,
    );
    let names: Vec<String> = std::fs::read_dir(&folder)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let ours = names.iter().filter(|n| n.ends_with(".derived")).count();
    assert_eq!(ours, cache::KEEP, "{names:?}");
    assert!(names.iter().any(|n| n == "notes.txt"), "{names:?}");
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
}
