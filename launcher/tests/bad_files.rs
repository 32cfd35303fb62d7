//! Bad files a user or a crash can hand to `vantage`: each gives a clear error that names the
//! file (and the field, line or what is wrong), a non-zero exit, and no panic.

use std::path::Path;
use std::process::Command;

fn vantage() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vantage"))
}

/// Runs `vantage args…` in `dir`; it must fail, without a panic, saying every one of `says`.
fn fails_saying(dir: &Path, args: &[&str], says: &[&str]) {
    let o = vantage().current_dir(dir).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "vantage {args:?} succeeded: {err}");
    assert!(
        !err.contains("panicked"),
        "vantage {args:?} panicked: {err}"
    );
    for s in says {
        assert!(
            err.contains(s),
            "vantage {args:?} does not say {s:?}: {err}"
        );
    }
    // Each cause said once: a chain that repeats its innermost cause reads as two errors.
    let last = err.trim_end().rsplit(": ").next().unwrap_or_default();
    assert!(
        last.len() < 8 || err.matches(last).count() == 1,
        "vantage {args:?} says {last:?} twice: {err}"
    );
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::write(dir.join(name), bytes).unwrap();
}

#[test]
fn bad_graph_params_and_database_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "g1.toml", b"[[node]]\nrole = \"segmentr\"\n");
    fails_saying(
        d,
        &["run", "--graph", "g1.toml"],
        &["g1.toml", "line 2", "segmentr"],
    );
    write(d, "g2.toml", b"[[node]]\nrole = \"segmenter\"\n");
    fails_saying(
        d,
        &["run", "--graph", "g2.toml"],
        &["g2.toml", "no node with role"],
    );
    write(
        d,
        "g3.toml",
        b"prefix = 3\n[[node]]\nrole = \"segmenter\"\n",
    );
    fails_saying(d, &["run", "--graph", "g3.toml"], &["g3.toml", "prefix"]);

    write(d, "p.toml", b"[belief]\nbogus = 1\n");
    fails_saying(
        d,
        &["run", "--in-process", "--params", "p.toml"],
        &["p.toml", "bogus"],
    );

    write(d, "m1.toml", b"[[object]]\nname = \"thing\"\n");
    fails_saying(
        d,
        &["scene", "show", "--db", "m1.toml"],
        &["m1.toml", "mesh"],
    );
    write(d, "bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 x 0\nf 1 2 3\n");
    write(
        d,
        "m2.toml",
        b"[[object]]\nname = \"thing\"\nmesh = \"bad.obj\"\n",
    );
    fails_saying(
        d,
        &["scene", "show", "--db", "m2.toml"],
        &["bad.obj", "line 3"],
    );
    // A binary STL that says 1000 triangles and holds one.
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&1000u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 50]);
    write(d, "bad.stl", &stl);
    write(
        d,
        "m3.toml",
        b"[[object]]\nname = \"thing\"\nmesh = \"bad.stl\"\n",
    );
    fails_saying(d, &["scene", "show", "--db", "m3.toml"], &["bad.stl"]);
    write(
        d,
        "bad.ply",
        b"ply\nformat ascii 1.0\nelement vertex two\nend_header\n",
    );
    write(
        d,
        "m4.toml",
        b"[[object]]\nname = \"thing\"\nmesh = \"bad.ply\"\n",
    );
    fails_saying(d, &["scene", "show", "--db", "m4.toml"], &["bad.ply"]);
    write(
        d,
        "m5.toml",
        b"[[object]]\nname = \"thing\"\nmesh = \"nowhere.obj\"\n",
    );
    fails_saying(d, &["scene", "show", "--db", "m5.toml"], &["nowhere.obj"]);
    // A mesh in millimetres: a 95 m box. `db info` says so before any run, with the fix.
    write(
        d,
        "mm.obj",
        b"v 0 0 0\nv 80 0 0\nv 0 80 0\nv 0 0 95\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    );
    write(
        d,
        "m6.toml",
        b"[[object]]\nname = \"tin\"\nmesh = \"mm.obj\"\n",
    );
    let cache = d.join("cache");
    let o = vantage()
        .current_dir(d)
        .env("VANTAGE_CACHE", &cache)
        .args(["db", "info", "--db", "m6.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && !err.contains("panicked"), "{err}");
    assert!(
        err.contains("m6.toml") && err.contains("tin") && err.contains("millimetres"),
        "{err}"
    );
}

#[test]
fn bad_logs_are_named_and_a_cut_one_is_told_apart() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "garbage.mcap",
        b"this is not an mcap file at all, not even close",
    );
    fails_saying(d, &["mcap", "info", "garbage.mcap"], &["garbage.mcap"]);
    fails_saying(
        d,
        &["replay", "garbage.mcap", "--stage", "belief"],
        &["garbage.mcap"],
    );
    fails_saying(d, &["mcap", "recover", "garbage.mcap"], &["garbage.mcap"]);
    fails_saying(
        d,
        &["replay", "missing.mcap", "--stage", "belief"],
        &["missing.mcap"],
    );

    // A log with no `run` metadata (not written by `vantage run`), then cut short.
    let log = d.join("small.mcap");
    let mut w = wire::log::LogWriter::create(&log, vec![]).unwrap();
    w.metadata("graph", [("toml".to_string(), "x".to_string())].into())
        .unwrap();
    w.flush().unwrap();
    w.finish().unwrap();
    fails_saying(
        d,
        &["replay", "small.mcap", "--stage", "planner"],
        &["small.mcap", "run"],
    );
    fails_saying(
        d,
        &["replay", "small.mcap", "--stage", "pr2sim"],
        &["--stage", "pr2sim"],
    );
    let bytes = std::fs::read(&log).unwrap();
    std::fs::write(d.join("cut.mcap"), &bytes[..bytes.len() - 30]).unwrap();
    let o = vantage()
        .current_dir(d)
        .args(["mcap", "info", "cut.mcap"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("cut short") && out.contains("recover"),
        "{out}"
    );
}
