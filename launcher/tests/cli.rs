//! The `vantage` command as a user runs it: real processes, real files.

use std::process::Command;

fn vantage() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vantage"))
}

#[test]
fn random_scene_round_trips_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.toml");
    let st = vantage()
        .args(["scene", "random", "--seed", "5", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let db = world::Database::builtin();
    let scene = world::Scene::load(&out, &db).unwrap();
    let again = world::random_scene::random_scene(&db, 5, &Default::default()).unwrap();
    assert_eq!(scene.objects, again.objects);
    assert_eq!(scene.obstacles, again.obstacles);
    // The file it wrote is a scene the rest of the CLI accepts.
    let o = vantage()
        .args(["scene", "show", "--scene"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("(target)"));
}

#[test]
fn run_in_process_grasps_the_pan_of_scene1_and_writes_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.json");
    let o = vantage()
        .args(["run", "--in-process", "--summary"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(s["outcome"], "grasp");
    assert_eq!(s["decision"]["class"], "frying_pan");
    assert_eq!(s["correct"], true);
    assert!(!s["steps"].as_array().unwrap().is_empty());
}

#[test]
fn scan_writes_a_readable_cloud_of_scene1() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scan.pcd");
    let o = vantage()
        .args(["scan", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pcd = cloud::io::read_pcd(&out).unwrap();
    assert!(pcd.points.len() > 100_000, "{} points", pcd.points.len());
    assert!(pcd.points.iter().all(|p| p.is_finite()));
}

#[test]
fn eval_writes_one_summary_per_scene_and_policy() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval.json");
    let o = vantage()
        .args([
            "eval",
            "--scenes",
            "paper",
            "--policy",
            "greedy,bfs",
            "--json",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("greedy") && table.contains("bfs"), "{table}");
    assert!(table.contains("grasps by confidence"), "{table}");
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let all = file["runs"].as_array().unwrap();
    assert_eq!(all.len(), 8, "4 scenes × 2 policies");
    // The calibration counts every grasp once, in one bucket.
    let buckets = file["calibration"].as_array().unwrap();
    assert_eq!(buckets.len(), 2 * launcher::eval::CONFIDENCE_BUCKETS.len());
    let grasps = |policy: &str| {
        all.iter()
            .filter(|s| s["policy"] == policy && s["outcome"] == "grasp")
            .count() as u64
    };
    for policy in ["greedy", "bfs"] {
        let counted: u64 = buckets
            .iter()
            .filter(|b| b["policy"] == policy)
            .map(|b| b["grasps"].as_u64().unwrap())
            .sum();
        assert_eq!(counted, grasps(policy), "{policy}");
    }
    assert_eq!(file["stats"].as_array().unwrap().len(), 2);
    for s in all {
        for field in [
            "scene",
            "policy",
            "truth",
            "decision",
            "outcome",
            "steps",
            "total_cost",
        ] {
            assert!(s.get(field).is_some(), "{field} missing in {s}");
        }
    }
    let o = vantage()
        .args(["eval", "--policy", "greedy,astar"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("astar"), "{err}");
    let o = vantage()
        .args(["eval", "--scenes", "random:many"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("random:N"), "{err}");
}

#[test]
fn bad_input_gives_a_clear_error_and_nonzero_exit() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[[object]]\nname = \"teapot\"\nx = 0.0\ny = 0.0\ntarget = true\n",
    )
    .unwrap();
    let o = vantage()
        .args(["scene", "show", "--scene"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml") && err.contains("teapot"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    std::fs::write(&bad, "[table]\nsize = [1.2]\n").unwrap();
    let o = vantage()
        .args(["scene", "show", "--scene"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("size"), "{err}");

    let o = vantage()
        .args(["scan", "--torso", "0.5", "--out"])
        .arg(dir.path().join("x.pcd"))
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--torso"));
}
