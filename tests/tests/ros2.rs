//! `vantage soak --ros2`: every channel as ROS 2 topics over DDS, received by a subscriber no
//! one here wrote the DDS of — Eclipse Cyclone DDS's Python binding (the DDS inside
//! rmw_cyclonedds), in `scripts/ros2_listener.py`, with a default ROS 2 subscriber's QoS.

use std::path::Path;
use std::process::{Command, Stdio};

mod common;

use common::binary;

#[test]
fn a_cyclone_dds_subscriber_takes_the_clouds_of_a_soak() {
    // A domain of its own (ROS 2 allows 0 … 101 for most hosts): tests on one network do not
    // hear each other.
    let domain = (std::process::id() % 90 + 10).to_string();
    let soak = Command::new(binary("vantage"))
        .args([
            "soak",
            "--ros2",
            "--duration",
            "25",
            "--rate",
            "2",
            "--window",
            "25",
        ])
        .env("ROS_DOMAIN_ID", &domain)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/ros2_listener.py");
    let heard = Command::new("python3")
        .arg(&script)
        .args([
            "--seconds",
            "60",
            "--count",
            "2",
            "/vantage/scan",
            "/vantage/segments",
        ])
        .env("ROS_DOMAIN_ID", &domain)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&heard.stdout);
    eprintln!(
        "listener:\n{out}\n{}",
        String::from_utf8_lossy(&heard.stderr)
    );
    let soaked = soak.wait_with_output().unwrap();
    eprintln!(
        "soak:\n{}\n{}",
        String::from_utf8_lossy(&soaked.stdout),
        String::from_utf8_lossy(&soaked.stderr)
    );
    assert!(
        heard.status.success(),
        "the Cyclone DDS subscriber took nothing (`python3 -m pip install cyclonedds`, as scripts/setup.sh does)"
    );
    assert!(soaked.status.success());
    let got: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(got["domain"].as_u64().unwrap().to_string(), domain);
    for (topic, step, fields) in [
        (
            "/vantage/scan",
            12,
            serde_json::json!([["x", 0, 7, 1], ["y", 4, 7, 1], ["z", 8, 7, 1]]),
        ),
        (
            "/vantage/segments",
            16,
            serde_json::json!([
                ["x", 0, 7, 1],
                ["y", 4, 7, 1],
                ["z", 8, 7, 1],
                ["label", 12, 6, 1]
            ]),
        ),
    ] {
        let t = &got["topics"][topic];
        assert!(t["taken"].as_u64().unwrap() >= 2, "{topic}: {t}");
        let first = &t["first"];
        let n = first["width"].as_u64().unwrap() * first["height"].as_u64().unwrap();
        assert!(n > 1000, "{topic}: {first}");
        assert_eq!(first["point_step"], step, "{topic}");
        assert_eq!(
            first["row_step"].as_u64().unwrap(),
            first["width"].as_u64().unwrap() * step
        );
        assert_eq!(first["data_bytes"].as_u64().unwrap(), n * step, "{topic}");
        assert_eq!(first["fields"], fields, "{topic}");
        assert_eq!(first["frame_id"], "world", "{topic}");
    }
}
