//! Crashes, through `vantage run` as a user starts it: a stage killed with SIGKILL in the middle
//! of a run is restarted by the launcher, the scan it lost is sent again, and the run ends in the
//! same correct grasp as a run without the crash — no orphan process, no stale iceoryx2 node
//! afterwards. A launcher killed with SIGKILL takes its children with it.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::binary;
use launcher::episode::{run_episode, StageParams, Stages};
use launcher::summary::{ActionRecord, Summary};
use planner::Policy;
use wire::messages::CommandHeader;
use wire::services::COMMAND;
use wire::stage::ChildGuard;
use wire::{Inbox, Services};
use world::{builtin_scene, Database};

/// The processes whose command line mentions `needle` (a run's own prefix), as (pid, cmdline).
fn processes_with(needle: &str) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&raw).replace('\0', " ");
        if cmd.contains(needle) && pid != std::process::id() {
            found.push((pid, cmd));
        }
    }
    found
}

fn start_run(
    prefix: &str,
    summary: &std::path::Path,
    graph: &std::path::Path,
    record: Option<&std::path::Path>,
) -> ChildGuard {
    let mut cmd = Command::new(binary("vantage"));
    // Scene 4 when recording: five observations leave time to kill the recorder mid-run.
    let scene = if record.is_some() { "scene4" } else { "scene1" };
    cmd.args(["run", "--scene", scene, "--prefix", prefix]);
    match record {
        Some(r) => cmd.arg("--record").arg(r),
        None => cmd.arg("--no-record"),
    };
    ChildGuard(
        cmd.arg("--summary")
            .arg(summary)
            .arg("--graph")
            .arg(graph)
            .stdin(Stdio::null())
            .spawn()
            .unwrap(),
    )
}

/// Waits for the planner's first command of a run on `prefix`.
fn first_command(commands: &Inbox<u8, CommandHeader>) {
    let deadline = Instant::now() + Duration::from_secs(240);
    loop {
        assert!(Instant::now() < deadline, "no command within 4 minutes");
        if commands.next(Duration::from_millis(500)).unwrap().is_some() {
            return;
        }
    }
}

fn wait_exit(child: &mut Child, within: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < deadline, "vantage run did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The robot's moves (θ, torso) and the decision's class and pose.
type Course = (Vec<(f32, f32)>, Option<(String, f32, f32, f32)>);

fn moves_and_decision(s: &Summary) -> Course {
    let moves = s
        .steps
        .iter()
        .filter_map(|st| match st.action {
            ActionRecord::Move { theta, torso, .. } => Some((theta, torso)),
            _ => None,
        })
        .collect();
    let d = s
        .decision
        .as_ref()
        .map(|d| (d.class.clone(), d.x, d.y, d.yaw));
    (moves, d)
}

/// The built-in graph, pr2sim scanning again after 3 s of silence (not 10) and the recorder
/// flushing every 100 ms (not 1 s), to keep this short.
fn graph_file(dir: &std::path::Path) -> PathBuf {
    let text = launcher::graph::BUILTIN
        .replace(
            "role = \"pr2sim\"\nrestart = \"never\"",
            "role = \"pr2sim\"\nrestart = \"never\"\nargs = [\"--resend-after\", \"3\"]",
        )
        .replace(
            "role = \"recorder\"\nrestart = \"on-failure\"",
            "role = \"recorder\"\nrestart = \"on-failure\"\nargs = [\"--flush-ms\", \"100\"]",
        );
    assert_ne!(text, launcher::graph::BUILTIN);
    let path = dir.join("graph.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_stage_killed_mid_run_is_restarted_and_the_run_ends_in_the_same_grasp_and_a_killed_launcher_leaves_no_orphan(
) {
    let db = Database::builtin();
    let stages = Stages::new(&db, StageParams::default());
    let planner = stages.planner(Policy::Greedy);
    let expected = run_episode(&stages, &planner, &builtin_scene("scene1").unwrap(), 0).unwrap();
    assert_eq!(expected.correct, Some(true));
    let dir = tempfile::tempdir().unwrap();
    let graph = graph_file(dir.path());
    // One after another: each case looks for orphans and stale nodes of its own run.
    for stage in ["segmenter", "registrar", "belief", "planner"] {
        let prefix = format!("vantage-crash-{stage}-{}", std::process::id());
        let services = Services::new(&prefix).unwrap();
        let commands = Inbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
        let summary = dir.path().join(format!("{stage}.json"));
        let mut run = start_run(&prefix, &summary, &graph, None);
        first_command(&commands);
        let victims: Vec<(u32, String)> = processes_with(&prefix)
            .into_iter()
            .filter(|(_, cmd)| cmd.contains(&format!("/{stage} ")))
            .collect();
        assert_eq!(victims.len(), 1, "one {stage} process: {victims:?}");
        // SAFETY: kill(2) on a pid just read from /proc, a child of the run under test.
        unsafe { libc::kill(victims[0].0 as i32, libc::SIGKILL) };

        let status = wait_exit(&mut run.0, Duration::from_secs(300));
        assert!(status.success(), "the run with {stage} killed failed");
        let s: Summary = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        assert_eq!(s.correct, Some(true), "{stage} killed: the grasp is wrong");
        assert_eq!(
            moves_and_decision(&s),
            moves_and_decision(&expected),
            "{stage} killed: the run went another way"
        );
        let left = processes_with(&prefix);
        assert!(left.is_empty(), "{stage} killed: orphans {left:?}");
        drop(commands);
        drop(services);
        assert_eq!(
            wire::services::remove_stale_resources().unwrap(),
            0,
            "{stage} killed: the launcher left a dead node's resources behind"
        );
    }
    a_killed_recorder_does_not_stop_the_run_and_its_log_recovers(&graph);
    // Last (its children die by SIGKILL and leave dead nodes for the next launcher to clean).
    a_launcher_killed_outright_takes_its_children_with_it(&graph);
}

fn a_killed_recorder_does_not_stop_the_run_and_its_log_recovers(graph: &std::path::Path) {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("vantage-crash-recorder-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let commands = Inbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let log = dir.path().join("run.mcap");
    let summary = dir.path().join("s.json");
    let mut run = start_run(&prefix, &summary, graph, Some(&log));
    first_command(&commands);
    let victim: Vec<(u32, String)> = processes_with(&prefix)
        .into_iter()
        .filter(|(_, cmd)| cmd.contains("/recorder "))
        .collect();
    assert_eq!(victim.len(), 1, "{victim:?}");
    // SAFETY: kill(2) on a pid just read from /proc, a child of the run under test.
    unsafe { libc::kill(victim[0].0 as i32, libc::SIGKILL) };
    let status = wait_exit(&mut run.0, Duration::from_secs(300));
    assert!(status.success(), "a killed recorder stopped the run");
    let s: Summary = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s.correct, Some(true));

    // The cut log reads up to its last flushed chunk (the metadata, written and flushed at
    // the start, at least) and recovers into a whole file.
    let cut = wire::log::read_log(&log).unwrap();
    assert!(
        cut.cut_short.is_some(),
        "the killed recorder's log is cut short"
    );
    assert!(cut.metadata.contains_key("graph"));
    let fixed = dir.path().join("fixed.mcap");
    wire::log::recover(&log, &fixed).unwrap();
    let fixed = wire::log::read_log(&fixed).unwrap();
    assert!(fixed.cut_short.is_none());
    assert_eq!(fixed.messages, cut.messages);
    // A restarted recorder never overwrites the log: what it wrote is beside it, whole.
    let rest = dir.path().join("run.1.mcap");
    if rest.exists() {
        assert!(wire::log::read_log(&rest).unwrap().cut_short.is_none());
    }
}

fn a_launcher_killed_outright_takes_its_children_with_it(graph: &std::path::Path) {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("vantage-crash-launcher-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let commands = Inbox::<u8, CommandHeader>::open(&services, &COMMAND).unwrap();
    let mut run = start_run(&prefix, &dir.path().join("s.json"), graph, None);
    first_command(&commands);
    let children = processes_with(&prefix);
    assert!(children.len() >= 5, "the graph runs: {children:?}");
    run.0.kill().unwrap();
    run.0.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let left = processes_with(&prefix);
        if left.is_empty() {
            break;
        }
        assert!(Instant::now() < deadline, "orphans: {left:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_stage_that_dies_while_the_graph_starts_is_restarted_and_the_run_still_grasps() {
    // The belief's binary is a wrapper that fails the first time it is started, as a stage that
    // crashes on start-up would, and is the real belief after that.
    let dir = tempfile::tempdir().unwrap();
    let marker = dir.path().join("crashed-once");
    let wrapper = dir.path().join("flaky-belief.sh");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\nif [ ! -e '{m}' ]; then touch '{m}'; echo 'flaky belief: dying at start' >&2; exit 3; fi\nexec '{b}' \"$@\"\n",
            m = marker.display(),
            b = binary("belief").display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(
        &wrapper,
        std::os::unix::fs::PermissionsExt::from_mode(0o755),
    )
    .unwrap();
    let graph = dir.path().join("graph.toml");
    std::fs::write(
        &graph,
        format!(
            "[[node]]\nrole = \"segmenter\"\nrestart = \"on-failure\"\n\
             [[node]]\nrole = \"registrar\"\nrestart = \"on-failure\"\n\
             [[node]]\nrole = \"belief\"\nbinary = \"{}\"\nrestart = \"on-failure\"\n\
             [[node]]\nrole = \"planner\"\nrestart = \"on-failure\"\n\
             [[node]]\nrole = \"pr2sim\"\nrestart = \"never\"\n",
            wrapper.display()
        ),
    )
    .unwrap();
    let summary = dir.path().join("summary.json");
    let prefix = format!("vantage-startup-crash-{}", std::process::id());
    let out = Command::new(binary("vantage"))
        .args(["run", "--no-record", "--prefix", &prefix, "--graph"])
        .arg(&graph)
        .arg("--summary")
        .arg(&summary)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(marker.exists(), "the wrapper ran and failed once");
    assert!(
        err.contains("ended while starting") && err.contains("restarting"),
        "{err}"
    );
    let s: Summary = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s.correct, Some(true), "{s:?}");
    assert!(
        processes_with(&prefix).is_empty(),
        "no process of the run left"
    );
}
