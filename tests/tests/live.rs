//! `vantage soak --live`: the graph served to Foxglove while it runs, checked with a client no
//! one here wrote the protocol side of — `scripts/foxglove_client.py`, the `websockets` package
//! speaking the Foxglove WebSocket protocol as documented, decoding with `mcap-ros2-support`
//! from the schemas the server advertises. A second client subscribes and then reads nothing
//! for a while (a frozen Foxglove tab): the pipeline must not slow down for it. Before them a
//! client subscribes to what comes of the clouds' headers alone (`/tf`, the scan's and the
//! segments' info): with no client on a cloud the bridge takes it without its points, and the
//! records made from its header must still come.

use std::path::Path;
use std::process::{Command, Stdio};

mod common;

use common::binary;

const WANT: &str =
    "/vantage/scan,/vantage/segments,/vantage/registrations,/vantage/belief,/vantage/command";

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// What the clouds' headers make: the live view's records of a cloud taken without its points.
const FROM_HEADERS: &str = "/tf,/vantage/scan/info,/vantage/segments/info";

fn client(url: &str, extra: &[&str]) -> std::process::Child {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/foxglove_client.py");
    Command::new("python3")
        .arg(script)
        .arg(url)
        .args(["--seconds", "90"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_foxglove_client_decodes_every_channel_of_a_live_soak() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let json = dir.path().join("soak.json");
    let soak = Command::new(binary("vantage"))
        .args(["soak", "--duration", "30", "--rate", "4", "--window", "10"])
        .arg(format!("--live=127.0.0.1:{port}"))
        .arg("--json")
        .arg(&json)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let url = format!("ws://127.0.0.1:{port}");
    let headers = client(&url, &["--only", FROM_HEADERS, "--want", FROM_HEADERS])
        .wait_with_output()
        .unwrap();
    eprintln!(
        "headers-only client:\n{}\n{}",
        String::from_utf8_lossy(&headers.stdout),
        String::from_utf8_lossy(&headers.stderr)
    );
    assert!(
        headers.status.success(),
        "with no client on the clouds, their headers' records did not all come"
    );
    let got: serde_json::Value = serde_json::from_slice(&headers.stdout).unwrap();
    assert!(got["topics"].get("/vantage/scan").is_none(), "{got}");
    // The frozen one first, so that it stalls while the other reads.
    let frozen = client(&url, &["--want", WANT, "--stall", "15"]);
    let reader = client(&url, &["--want", WANT]);
    let read = reader.wait_with_output().unwrap();
    let out = String::from_utf8_lossy(&read.stdout);
    eprintln!("client:\n{out}\n{}", String::from_utf8_lossy(&read.stderr));
    if !read.status.success() {
        // Say why: a soak that failed to start (the bridge missing, the port taken) leaves
        // the client retrying its connection to the end.
        let mut soak = soak;
        let _ = soak.kill();
        let soaked = soak.wait_with_output().unwrap();
        panic!(
            "the client did not decode every channel; the soak ({}) printed:\n{}\n{}",
            soaked.status,
            String::from_utf8_lossy(&soaked.stdout),
            String::from_utf8_lossy(&soaked.stderr)
        );
    }
    let got: serde_json::Value = serde_json::from_str(&out).unwrap();
    for topic in WANT.split(',') {
        let t = &got["topics"][topic];
        assert!(t["decoded"].as_u64().unwrap() >= 1, "{topic}: {t}");
        assert_eq!(t["encoding"], "cdr", "{topic}");
    }
    // The clouds as the log has them: every point's bytes there, x y z (and the label).
    for (topic, step, fields) in [
        ("/vantage/scan", 12, vec!["x", "y", "z"]),
        ("/vantage/segments", 16, vec!["x", "y", "z", "label"]),
    ] {
        let first = &got["topics"][topic]["first"];
        let n = first["width"].as_u64().unwrap() * first["height"].as_u64().unwrap();
        assert!(n > 1000, "{topic}: {first}");
        assert_eq!(first["point_step"], step, "{topic}");
        assert_eq!(first["data_bytes"].as_u64().unwrap(), n * step, "{topic}");
        assert_eq!(first["fields"], serde_json::json!(fields), "{topic}");
    }
    assert_eq!(got["topics"]["/tf"]["schema"], "tf2_msgs/msg/TFMessage");

    let soaked = soak.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&soaked.stderr);
    eprintln!("soak:\n{}\n{log}", String::from_utf8_lossy(&soaked.stdout));
    assert!(soaked.status.success());
    let frozen = frozen.wait_with_output().unwrap();
    eprintln!(
        "frozen client:\n{}\n{}",
        String::from_utf8_lossy(&frozen.stdout),
        String::from_utf8_lossy(&frozen.stderr)
    );
    // It did subscribe and, once it read on, got every channel: it stalled a live server.
    assert!(
        frozen.status.success(),
        "the frozen client never got every channel"
    );
    // The pipeline kept its pace with a client that read nothing for 15 s: scans answered in
    // every window as in the others.
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let windows = doc["windows"].as_array().unwrap();
    assert!(windows.len() >= 2, "{doc}");
    for w in windows {
        let (scans, commands) = (
            w["scans"].as_u64().unwrap(),
            w["commands"].as_u64().unwrap(),
        );
        assert!(
            scans >= 20 && commands + 2 >= scans,
            "a window fell behind: {w}"
        );
    }
    assert!(windows.last().unwrap()["unanswered"].as_u64().unwrap() <= 2);
}
