//! The process graph end to end, through `vantage run` as a user starts it: pr2sim, the four
//! stages and the recorder as their own processes. A built-in scene ends in the correct grasp
//! with the same moves and decision as the closed loop in one process (`vantage eval`'s); the
//! MCAP it writes reads back with every channel decodable; each stage replayed alone on the log
//! reproduces its recorded outputs; a log cut short recovers.
//!
//! The binaries are looked up beside this test's own (target/<profile>/), where
//! `cargo test --workspace` builds them.

use std::path::Path;
use std::process::Command;

mod common;

use common::{binary, check_png, vantage};
use launcher::episode::{run_episode, StageParams, Stages};
use launcher::summary::{ActionRecord, Summary};
use planner::Policy;
use wire::log::codec::TOPICS;
use world::{builtin_scene, Database};

fn moves(s: &Summary) -> Vec<(f32, f32)> {
    s.steps
        .iter()
        .filter_map(|st| match st.action {
            ActionRecord::Move { theta, torso, .. } => Some((theta, torso)),
            _ => None,
        })
        .collect()
}

/// `vantage run` on a built-in scene; returns its summary.
fn run_graph(name: &str, dir: &Path, record: Option<&Path>) -> Summary {
    let prefix = format!("vantage-graph-test-{name}-{}", std::process::id());
    let summary = dir.join("summary.json");
    let mut args = vec![
        "run".to_string(),
        "--scene".into(),
        name.into(),
        "--prefix".into(),
        prefix,
        "--summary".into(),
        summary.display().to_string(),
    ];
    match record {
        Some(r) => args.extend(["--record".into(), r.display().to_string()]),
        None => args.push("--no-record".into()),
    }
    let out = vantage(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "vantage run failed");
    serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap()
}

/// The graph's run equals the in-process loop's: same moves, same decision, correct.
fn agrees_with_the_closed_loop(name: &str, graph: &Summary) {
    let db = Database::builtin();
    let stages = Stages::new(&db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    let s = run_episode(&stages, &planner, &builtin_scene(name).unwrap(), 0).unwrap();
    assert_eq!(moves(graph), moves(&s), "the same moves");
    let (a, b) = (
        graph.decision.as_ref().unwrap(),
        s.decision.as_ref().unwrap(),
    );
    assert_eq!(
        (&a.class, a.x, a.y, a.yaw),
        (&b.class, b.x, b.y, b.yaw),
        "the same decision"
    );
    assert_eq!(graph.outcome, s.outcome);
    assert_eq!(graph.observations, s.observations);
    assert_eq!(graph.correct, Some(true), "the simulator's truth agrees");
    // The same hypotheses and probabilities at every step.
    for (x, y) in graph.steps.iter().zip(&s.steps) {
        let p = |st: &launcher::summary::StepRecord| -> Vec<(String, f32, f64)> {
            st.hypotheses
                .iter()
                .map(|h| (h.class.clone(), h.yaw, h.p))
                .collect()
        };
        assert_eq!(p(x), p(y));
        assert_eq!(x.obstacles, y.obstacles, "the same obstacle primitives");
    }
    assert_eq!(graph.stop_utility, s.stop_utility);
    assert_eq!(graph.layout, s.layout);
}

#[test]
fn the_graph_grasps_scene1_records_it_and_each_stage_replays_identically() {
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("run.mcap");
    let s = run_graph("scene1", dir.path(), Some(&log_path));
    agrees_with_the_closed_loop("scene1", &s);

    // The log: whole, every channel present and decoded, the run's files as metadata, no drops.
    let log = wire::log::read_log(&log_path).unwrap();
    assert!(log.cut_short.is_none());
    for t in TOPICS {
        if t.name != "/vantage/grasp" {
            assert_eq!(
                log.records.get(t.name),
                Some(&s.observations),
                "{} has one record per observation",
                t.name
            );
        }
    }
    assert_eq!(log.records["/vantage/grasp"], 1);
    for key in ["graph", "run", "params", "recorder"] {
        assert!(log.metadata.contains_key(key), "metadata {key}");
    }
    // Every process read the one parameters file, the scene's rig in it.
    let params: launcher::episode::StageParams =
        toml::from_str(&launcher::graph::params_of_log(&log).unwrap()).unwrap();
    assert_eq!(
        params.rig,
        Some(world::Rig::of(
            &builtin_scene("scene1").unwrap(),
            &params.pr2
        ))
    );
    for (k, v) in &log.metadata["recorder"] {
        if k.ends_with(".dropped") || k.ends_with(".missed") {
            assert_eq!(v, "0", "{k}");
        }
    }

    // The log alone tells the run as the launcher summed it up (what `vantage report LOG`
    // draws), and its report draws.
    let from_log = launcher::report::summary_of_log(&log_path).unwrap();
    assert_eq!(moves(&from_log), moves(&s));
    assert_eq!(from_log.decision, s.decision);
    assert_eq!(from_log.correct, Some(true));
    assert_eq!(from_log.stop_utility, s.stop_utility);
    assert_eq!(from_log.layout, s.layout);
    assert_eq!(from_log.policy, "greedy");
    for (a, b) in from_log.steps.iter().zip(&s.steps) {
        assert_eq!(
            (&a.hypotheses, &a.obstacles, a.utility),
            (&b.hypotheses, &b.obstacles, b.utility)
        );
    }
    let report = dir.path().join("report");
    let w = launcher::report::write_report(&report, &[from_log], Some(&Database::builtin()), false)
        .unwrap();
    assert_eq!(w.images.len(), 4, "utility ×2, probabilities, map");
    for (path, size) in &w.images {
        check_png(path, *size);
    }

    // Each stage alone reproduces what it published in the run.
    for stage in ["segmenter", "registrar", "belief", "planner"] {
        let out = vantage(&[
            "replay",
            log_path.to_str().unwrap(),
            "--stage",
            stage,
            "--diff",
        ]);
        assert!(out.status.success(), "replay of {stage} differs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            text.matches(": same").count(),
            s.observations,
            "every output of {stage} compared"
        );
    }

    // A changed stage is told apart: other belief parameters change the probabilities.
    let changed = dir.path().join("belief.toml");
    std::fs::write(&changed, "[belief]\nepsilon_p = 0.5\n").unwrap();
    let out = vantage(&[
        "replay",
        log_path.to_str().unwrap(),
        "--stage",
        "belief",
        "--diff",
        "--params",
        changed.to_str().unwrap(),
    ]);
    assert!(!out.status.success(), "a changed belief must not pass");
    assert!(String::from_utf8_lossy(&out.stdout).contains("DIFFERS"));

    // The log names its database by absolute path and content: a replay from another folder
    // finds it, and one pointed at another database is refused, saying why.
    let elsewhere = tempfile::tempdir().unwrap();
    let out = Command::new(binary("vantage"))
        .current_dir(elsewhere.path())
        .args(["replay", log_path.to_str().unwrap(), "--stage", "registrar"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "a replay from another folder: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(
        elsewhere.path().join("cube.obj"),
        "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let manifest = elsewhere.path().join("other.toml");
    std::fs::write(
        &manifest,
        "[[object]]\nname = \"cube\"\nmesh = \"cube.obj\"\n",
    )
    .unwrap();
    let out = vantage(&[
        "replay",
        log_path.to_str().unwrap(),
        "--stage",
        "belief",
        "--db",
        manifest.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("not the one the log was recorded with"),
        "a database of other content is refused"
    );

    // Cut short as a crash would leave it: reads up to the damage, and recovers whole.
    let bytes = std::fs::read(&log_path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let partial = wire::log::read_log(&cut).unwrap();
    assert!(partial.cut_short.is_some());
    assert!(!partial.messages.is_empty() && partial.messages.len() < log.messages.len());
    let fixed = dir.path().join("fixed.mcap");
    let out = vantage(&[
        "mcap",
        "recover",
        cut.to_str().unwrap(),
        "--out",
        fixed.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let again = wire::log::read_log(&fixed).unwrap();
    assert!(again.cut_short.is_none());
    assert_eq!(again.messages, partial.messages);
}

#[test]
fn the_graph_grasps_scene4_as_the_closed_loop_does() {
    // Five observations, the torso raised on the way.
    let dir = tempfile::tempdir().unwrap();
    let s = run_graph("scene4", dir.path(), None);
    agrees_with_the_closed_loop("scene4", &s);
}

#[test]
fn a_short_soak_counts_every_stage_and_keeps_memory_per_process() {
    // pr2sim free-running: the windows see scans through to commands, per process memory.
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("soak.json");
    let out = vantage(&[
        "soak",
        "--rate",
        "5",
        "--duration",
        "8",
        "--window",
        "4",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let windows = doc["windows"].as_array().unwrap();
    assert!(windows.len() >= 2, "{doc}");
    let total = |service: &str| -> u64 {
        windows
            .iter()
            .map(|w| w["messages"][service].as_u64().unwrap_or(0))
            .sum()
    };
    let (scans, commands) = (total("scan"), total("command"));
    assert!(scans >= 20, "about 5 scans a second for 8 s: {scans}");
    assert!(commands >= 1 && commands <= scans, "{commands} of {scans}");
    for process in [
        "segmenter",
        "registrar",
        "belief",
        "planner",
        "pr2sim",
        "launcher",
    ] {
        assert!(
            windows[0]["rss_mib"][process].as_f64().unwrap() > 1.0,
            "{process} in {}",
            windows[0]
        );
    }
    assert!(String::from_utf8_lossy(&out.stdout).contains("scans never answered"));
}
