//! A database manifest's text (its meshes need not exist): an error, never a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("vantage-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("manifest.toml");
    if std::fs::write(&path, data).is_ok() {
        let _ = world::Database::from_manifest(&path, &world::DatabaseParams::default());
    }
});
