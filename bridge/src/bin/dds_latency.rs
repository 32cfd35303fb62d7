//! How long a 300k-point scan takes from the bridge's DDS writer to a DDS subscriber in another
//! process on this machine: the writer is the bridge's (`bridge::ros2`, the log's CDR of a
//! `sensor_msgs/PointCloud2`, reliable, keep last 10), the reader RustDDS's own in a child
//! process; latency = receive time − the header's stamp (both CLOCK_MONOTONIC).
//!
//! With `--raw` the reader is `ros2source`'s instead: the sample's bytes as they came, then
//! decoded and its points taken out by `wire::log::ros_in` (what `--source ros2:` pays).
//!
//! Both ends take ROS 2's discovery range from the environment (`bridge::ros2::participant`):
//! with `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` the reader advertises loopback only and the
//! writer sends loopback-sized datagrams; otherwise Ethernet-MTU-sized ones.
//!
//! With `--json` it prints one JSON object instead (`vantage bench` reads it for its DDS rows).
//!
//!     target/release/dds_latency [--points 300000 --count 50 --raw --json]

use std::time::{Duration, Instant};

use rustdds::bytes::Bytes;
use rustdds::TopicKind;
use wire::log::ros::{self, Header, PointCloud2, PointField, Time};

const TOPIC: &str = "/vantage/bench/scan";
const TYPE: &str = "sensor_msgs/PointCloud2";

fn now_ns() -> u64 {
    wire::services::monotonic_ns()
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn domain() -> u16 {
    bridge::ros2::domain_from_env().unwrap_or(0)
}

/// A participant on the domain, the bridge's QoS, and the benchmark's topic.
fn bench_topic() -> (
    rustdds::DomainParticipant,
    rustdds::QosPolicies,
    rustdds::Topic,
) {
    let dp = bridge::ros2::participant(domain()).unwrap();
    let qos = bridge::ros2::ros2_qos();
    let topic = dp
        .create_topic(
            bridge::ros2::dds_topic(TOPIC),
            bridge::ros2::dds_type(TYPE),
            &qos,
            TopicKind::NoKey,
        )
        .unwrap();
    (dp, qos, topic)
}

fn subscribe(count: usize, raw: bool) {
    let (dp, qos, topic) = bench_topic();
    let sub = dp.create_subscriber(&qos).unwrap();
    // One reader only: a second would double what the writer sends.
    let mut next: Box<dyn FnMut() -> Option<u64>> = if raw {
        let mut reader = sub
            .create_datareader_no_key::<bridge::ros2::RawSample, bridge::ros2::RawCdrIn>(
                &topic, None,
            )
            .unwrap();
        Box::new(move || {
            let s = reader.take_next_sample().ok()??;
            let c = wire::log::ros_in::cloud_sample(&s.into_value().0).unwrap();
            assert_eq!(c.points.len(), c.message.width as usize);
            Some(c.message.header.stamp.ns())
        })
    } else {
        let mut reader = sub
            .create_datareader_no_key_cdr::<PointCloud2>(&topic, None)
            .unwrap();
        Box::new(move || {
            let m = reader.take_next_sample().ok()??.into_value();
            assert_eq!(m.data.len(), (m.width * m.point_step) as usize);
            Some(m.header.stamp.ns())
        })
    };
    let mut latencies = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(120);
    while latencies.len() < count && Instant::now() < deadline {
        match next() {
            Some(stamp) => latencies.push((now_ns().saturating_sub(stamp)) as f64 / 1e6),
            None => std::thread::sleep(Duration::from_micros(200)),
        }
    }
    let text: Vec<String> = latencies.iter().map(|l| format!("{l:.3}")).collect();
    println!("{}", text.join(" "));
}

fn main() {
    // Read once: both ends (this process and its child) build their participant from it.
    let local = match bridge::ros2::localhost_only_from_env() {
        Ok(local) => local,
        Err(e) => {
            eprintln!("dds_latency: {e:#}");
            std::process::exit(2);
        }
    };
    let points = arg("--points", 300_000);
    let count = arg("--count", 50);
    let raw = std::env::args().any(|a| a == "--raw");
    if std::env::args().any(|a| a == "--subscribe") {
        subscribe(count, raw);
        return;
    }
    let child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--subscribe", "--count", &count.to_string()])
        .args(raw.then_some("--raw"))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (dp, qos, topic) = bench_topic();
    let publisher = dp.create_publisher(&qos).unwrap();
    let writer = publisher
        .create_datawriter_no_key::<bridge::ros2::Cdr, bridge::ros2::RawCdr>(&topic, None)
        .unwrap();
    // Discovery first.
    std::thread::sleep(Duration::from_secs(3));
    let field = |name: &str, offset| PointField {
        name: name.into(),
        offset,
        datatype: ros::FLOAT32,
        count: 1,
    };
    let data: Vec<u8> = (0..points * 3)
        .flat_map(|i| (i as f32).to_le_bytes())
        .collect();
    let mut write_ms = Vec::new();
    for _ in 0..count {
        let cloud = PointCloud2 {
            header: Header {
                stamp: Time::from_ns(now_ns()),
                frame_id: "world".into(),
            },
            height: 1,
            width: points as u32,
            fields: vec![field("x", 0), field("y", 4), field("z", 8)],
            is_bigendian: false,
            point_step: 12,
            row_step: 12 * points as u32,
            data: data.clone(),
            is_dense: true,
        };
        // As the bridge does: the log's CDR, its encapsulation header left to RustDDS.
        let t = Instant::now();
        let cdr = ros::encode(&cloud);
        let _ = writer.write(bridge::ros2::Cdr(Bytes::copy_from_slice(&cdr[4..])), None);
        write_ms.push(t.elapsed().as_secs_f64() * 1e3);
        std::thread::sleep(Duration::from_millis(200));
    }
    let out = child.wait_with_output().unwrap();
    let mut lat: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .filter_map(|v| v.parse().ok())
        .collect();
    lat.sort_by(f64::total_cmp);
    write_ms.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| {
        v.get(((v.len() as f64 - 1.0) * p).round() as usize)
            .copied()
    };
    let (p50, p90) = (q(&lat, 0.5), q(&lat, 0.9));
    let max = lat.last().copied();
    let write_p50 = q(&write_ms, 0.5);
    if std::env::args().any(|a| a == "--json") {
        let num = |v: Option<f64>| v.map_or("null".to_string(), |v| format!("{v:.3}"));
        println!(
            "{{\"points\": {points}, \"sent\": {count}, \"received\": {}, \"reader\": \"{}\", \"localhost_only\": {}, \"p50_ms\": {}, \"p90_ms\": {}, \"max_ms\": {}, \"write_p50_ms\": {}}}",
            lat.len(),
            if raw { "ros2source" } else { "rustdds" },
            local,
            num(p50),
            num(p90),
            num(max),
            num(write_p50)
        );
        return;
    }
    println!(
        "{points}-point PointCloud2 ({:.1} MB), {count} sent at 5 Hz, {} received by {} in another process",
        (points * 12) as f64 / 1e6,
        lat.len(),
        if raw {
            "ros2source's reader (taken, decoded, points out)"
        } else {
            "RustDDS's typed reader"
        }
    );
    println!(
        "latency (stamp → taken): p50 {:.1} ms, p90 {:.1} ms, max {:.1} ms (goal p50 < 20 ms); encode + write p50 {:.1} ms",
        p50.unwrap_or(f64::NAN),
        p90.unwrap_or(f64::NAN),
        max.unwrap_or(f64::NAN),
        write_p50.unwrap_or(f64::NAN)
    );
}
