//! The graph of processes and the closed loop in one process decide alike, step for step,
//! because they run the same stage `step`s from the same parameters: off the defaults (a
//! smaller camera, another e_T, another grid of views), and on a scene where a later view loses
//! the target segment. Compared through `vantage run` and `vantage run --in-process`, as a user
//! would.

use std::path::Path;
use std::process::Command;

mod common;

use common::binary;
use launcher::summary::{ActionRecord, Summary};

/// `vantage run` with `extra` arguments, in the graph or in one process; its summary (a run
/// that ends without a grasp exits 1, and still writes it).
fn run(dir: &Path, name: &str, in_process: bool, extra: &[&str]) -> Summary {
    let summary = dir.join(format!("{name}-{in_process}.json"));
    let prefix = format!("vantage-modes-{name}-{}", std::process::id());
    let mut args = vec![
        "run",
        "--no-record",
        "--prefix",
        &prefix,
        "--summary",
        summary.to_str().unwrap(),
    ];
    if in_process {
        args.push("--in-process");
    }
    args.extend(extra);
    let out = Command::new(binary("vantage"))
        .args(&args)
        .output()
        .unwrap();
    let text = std::fs::read_to_string(&summary).unwrap_or_else(|e| {
        panic!(
            "vantage {} wrote no summary ({e}):\n{}{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    serde_json::from_str(&text).unwrap()
}

/// Per observation: where the robot was, what it did, every hypothesis (class, pose,
/// probability) — and the decision; at the precision the wire carries (a command's expected
/// gain and confidence are f32 there, the grasp pose a quaternion of f32).
fn decisions(s: &Summary) -> String {
    let mut text = String::new();
    for st in &s.steps {
        let action = match &st.action {
            ActionRecord::Move {
                theta,
                torso,
                expected_gain,
            } => format!("move {theta} {torso} {}", *expected_gain as f32),
            other => format!("{other:?}"),
        };
        text += &format!("{} {}: {action}\n", st.robot.theta, st.robot.torso);
        for h in &st.hypotheses {
            text += &format!("  {} {} {} {} {}\n", h.class, h.x, h.y, h.yaw, h.p);
        }
    }
    let decision = s.decision.as_ref().map(|d| {
        let grasp: Vec<String> = d
            .grasp_pose
            .iter()
            .flatten()
            .map(|v| format!("{v:.4}"))
            .collect();
        format!(
            "{} {} {} {} {} {grasp:?}",
            d.class, d.x, d.y, d.yaw, d.confidence as f32
        )
    });
    text + &format!("{:?} {decision:?}", s.outcome)
}

fn agree(dir: &Path, name: &str, extra: &[&str]) -> Summary {
    let graph = run(dir, name, false, extra);
    let one = run(dir, name, true, extra);
    assert_eq!(
        decisions(&graph),
        decisions(&one),
        "{name}: the graph and the closed loop in one process differ"
    );
    one
}

/// `vantage scene random ARGS --out DIR/NAME`: the scene file it wrote.
fn random_scene(dir: &Path, name: &str, args: &[&str]) -> std::path::PathBuf {
    let scene = dir.join(name);
    let out = Command::new(binary("vantage"))
        .args(["scene", "random"])
        .args(args)
        .arg("--out")
        .arg(&scene)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    scene
}

/// Whether some view's note says `what`.
fn some_note(s: &Summary, what: &str) -> bool {
    s.steps
        .iter()
        .any(|st| st.note.as_deref().is_some_and(|n| n.contains(what)))
}

#[test]
fn off_the_defaults_the_graph_decides_as_one_process_does() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("params.toml");
    std::fs::write(
        &params,
        "[pr2.camera]\nwidth = 320\nheight = 240\nhfov_deg = 30\nvfov_deg = 22\n\n\
         [belief]\ne_t = 0.012\n\n[planner.actions]\ntheta_step = 0.3\n",
    )
    .unwrap();
    let s = agree(
        dir.path(),
        "camera",
        &["--scene", "scene1", "--params", params.to_str().unwrap()],
    );
    assert!(s.steps.len() > 1, "scene 1 takes more than one view: {s:?}");
}

#[test]
fn a_view_that_loses_the_target_is_planned_from_alike() {
    let dir = tempfile::tempdir().unwrap();
    let scene = random_scene(dir.path(), "random-9.toml", &["--seed", "9"]);
    // With bfs this scene has views where no cluster is near the hint.
    let s = agree(
        dir.path(),
        "lost",
        &[
            "--scene",
            scene.to_str().unwrap(),
            "--policy",
            "bfs",
            "--seed",
            "9",
        ],
    );
    assert!(
        some_note(&s, "segmentation"),
        "some view lost the target segment: {s:?}"
    );
}

/// Behind a tall box the target is wholly hidden from the start (`behind` scene 3, built-in
/// objects): the first view finds no target, the planner looks for it with views that carry no
/// belief, and the graph must keep the hint where the user put it as the loop in one process
/// does (a move that believes nothing once sent class 0 at the origin over the wire).
#[test]
fn a_target_hidden_at_the_start_is_looked_for_alike() {
    let dir = tempfile::tempdir().unwrap();
    let scene = random_scene(
        dir.path(),
        "behind-3.toml",
        &["--family", "behind", "--seed", "3"],
    );
    let s = agree(dir.path(), "hidden", &["--scene", scene.to_str().unwrap()]);
    let first = &s.steps[0];
    assert!(
        first.hypotheses.is_empty(),
        "nothing seen at the first view: {s:?}"
    );
    assert!(
        matches!(first.action, ActionRecord::Move { .. }),
        "a look for the target, not a give-up: {s:?}"
    );
    assert!(
        matches!(s.outcome, launcher::summary::Outcome::Grasp) && s.correct == Some(true),
        "found and grasped: {s:?}"
    );
}

/// The bunny of `data/thirdparty` behind a tall box (`behind` scene 105): several records of
/// a class with no axis, a later view registered afresh and the belief started again from it —
/// state the registrar and the belief keep per seq, which the graph must carry as one process
/// does.
#[test]
fn a_belief_started_again_from_a_later_view_is_started_alike() {
    let dir = tempfile::tempdir().unwrap();
    let db = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/thirdparty/manifest.toml"
    );
    let scene = random_scene(
        dir.path(),
        "behind-105.toml",
        &["--family", "behind", "--seed", "105", "--db", db],
    );
    let s = agree(
        dir.path(),
        "restart",
        &[
            "--scene",
            scene.to_str().unwrap(),
            "--db",
            db,
            "--seed",
            "105",
        ],
    );
    assert!(some_note(&s, "started again"), "a fresh start: {s:?}");
    assert!(
        matches!(s.outcome, launcher::summary::Outcome::Grasp) && s.correct == Some(true),
        "grasped right: {s:?}"
    );
}
