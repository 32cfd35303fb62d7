//! `vantage report` and `vantage eval --report` as a user runs them: every plot a PNG of the
//! size the report says, decodable and not blank; the pages link what was drawn; bad input is
//! a clear error.

use std::process::Command;

mod common;

use common::{binary, check_png};
use launcher::episode::{run_episode, StageParams, Stages};
use launcher::report::{load_runs, write_report};
use planner::Policy;
use world::{builtin_scene, Database};

#[test]
fn a_scene_run_by_two_policies_gets_its_plots_side_by_side() {
    let db = Database::builtin();
    let stages = Stages::new(&db, StageParams::default());
    let scene = builtin_scene("scene1").unwrap();
    let runs: Vec<_> = [Policy::Greedy, Policy::Bfs]
        .iter()
        .map(|&p| run_episode(&stages, &stages.planner(p), &scene, 0).unwrap())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let w = write_report(dir.path(), &runs, Some(&db), false).unwrap();
    let names: Vec<String> = w
        .images
        .iter()
        .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for expected in [
        "utility.png",
        "utility-cost.png",
        "probabilities-greedy.png",
        "probabilities-bfs.png",
        "map-greedy.png",
        "map-bfs.png",
    ] {
        assert!(
            names.iter().any(|n| n == expected),
            "{expected} in {names:?}"
        );
    }
    for (path, size) in &w.images {
        check_png(path, *size);
    }
    let html = std::fs::read_to_string(&w.index).unwrap();
    for n in &names {
        assert!(
            html.contains(&format!("src=\"{n}\"")),
            "index.html shows {n}"
        );
    }
    // The summary table: both policies, the truth and the decision.
    assert!(html.contains("<td>greedy</td>") && html.contains("<td>bfs</td>"));
    assert!(
        html.contains("frying_pan at (0.000, 0.000), yaw 90.0°"),
        "the truth"
    );

    // The same runs read back from the JSON `vantage eval --json` writes.
    let json = dir.path().join("runs.json");
    std::fs::write(&json, serde_json::to_string(&runs).unwrap()).unwrap();
    assert_eq!(load_runs(&json).unwrap(), runs);
}

#[test]
fn eval_report_writes_the_batch_charts_and_a_page_per_scene() {
    let dir = tempfile::tempdir().unwrap();
    let scenes = dir.path().join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    for seed in [3, 4] {
        let out = Command::new(binary("vantage"))
            .args(["scene", "random", "--seed", &seed.to_string(), "--out"])
            .arg(scenes.join(format!("s{seed}.toml")))
            .output()
            .unwrap();
        assert!(out.status.success());
    }
    let report = dir.path().join("report");
    let out = Command::new(binary("vantage"))
        .args(["eval", "--policy", "greedy,random", "--scenes"])
        .arg(&scenes)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for chart in ["success.png", "cost.png", "cost-distribution.png"] {
        check_png(&report.join(chart), plots::CHART_SIZE);
    }
    let index = std::fs::read_to_string(report.join("index.html")).unwrap();
    // A scene file names its scene (`vantage scene random` writes random-N).
    for scene in ["random-3", "random-4"] {
        assert!(
            index.contains(&format!("href=\"{scene}/index.html\"")),
            "links {scene}"
        );
        let page = report.join(scene);
        check_png(&page.join("utility.png"), plots::CHART_SIZE);
        check_png(&page.join("probabilities-greedy.png"), plots::CHART_SIZE);
        assert!(page.join("map-random.png").exists());
    }
}

#[test]
fn report_says_what_is_wrong_with_its_input() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"scene\": 3}").unwrap();
    let out = Command::new(binary("vantage"))
        .args(["report"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("r"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.json") && err.contains("not a run summary"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn the_optimal_policy_table_covers_fifty_small_instances() {
    let out = Command::new(binary("vantage"))
        .args(["optimal", "--instances", "50"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(|c: char| c.is_whitespace() || c == '|')
                .filter(|t| !t.is_empty())
                .map(|t| t.parse().unwrap())
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 50, "{text}");
    for r in &rows {
        // seed N K goal | greedy E, optimal E, ratio | greedy W, optimal W, ratio | bound
        assert!(r[1] <= 8.0 && r[2] <= 12.0, "small: {r:?}");
        assert!(
            r[5] <= r[4] + 1e-6,
            "the optimum costs no more than greedy: {r:?}"
        );
        assert!(r[8] <= r[7] + 1e-6, "in the worst case too: {r:?}");
    }
    assert!(text.contains("50 instances."), "{text}");
}
