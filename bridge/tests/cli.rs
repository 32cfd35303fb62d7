//! The `bridge` binary as the launcher starts it: it serves the Foxglove WebSocket handshake on
//! the port it prints, and refuses what it cannot do with a message naming the flag.
//!
//! (Being an integration test of this crate also makes `cargo test --workspace` build the
//! `bridge` binary itself, which the graph tests in `tests/` spawn through the launcher.)

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::Duration;

use wire::stage::ChildGuard;

fn bridge(prefix: &str, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bridge"));
    cmd.args(["--prefix", prefix]).args(args);
    cmd
}

fn prefix(what: &str) -> String {
    format!("vantage-bridge-test-{what}-{}", std::process::id())
}

fn failure(prefix: &str, args: &[&str]) -> String {
    let out = bridge(prefix, args).output().unwrap();
    assert!(!out.status.success(), "bridge {args:?} should have failed");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn the_live_view_answers_a_foxglove_websocket_handshake_on_the_port_it_prints() {
    let p = prefix("live");
    let child = bridge(&p, &["--live", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = ChildGuard(child);
    let mut line = String::new();
    BufReader::new(child.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port: u16 = line
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    assert_ne!(port, 0);

    let mut tcp = TcpStream::connect(("127.0.0.1", port)).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    // RFC 6455's own sample key; the subprotocol as the Foxglove WebSocket protocol names it.
    write!(
        tcp,
        "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
    )
    .unwrap();
    let mut reply = Vec::new();
    let mut buf = [0u8; 4096];
    while !reply.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = tcp.read(&mut buf).unwrap();
        assert!(n > 0, "the server closed before answering");
        reply.extend_from_slice(&buf[..n]);
    }
    let reply = String::from_utf8_lossy(&reply).to_ascii_lowercase();
    assert!(reply.starts_with("http/1.1 101"), "{reply}");
    assert!(
        reply.contains("sec-websocket-accept: s3pplmbitxaq9kygzzhzrbk+xoo="),
        "{reply}"
    );
    assert!(
        reply.contains("sec-websocket-protocol: foxglove.sdk.v1"),
        "{reply}"
    );
    child.terminate().unwrap();
}

#[test]
fn bad_flags_are_refused_with_the_reason() {
    let p = prefix("flags");
    assert!(failure(&p, &[]).contains("nothing to bridge"));
    let err = failure(&p, &["--live", "localhost"]);
    assert!(err.contains("expected HOST:PORT"), "{err}");
    let err = failure(&p, &["--live", "127.0.0.1:99999"]);
    assert!(err.contains("expected HOST:PORT"), "{err}");
}

#[test]
fn a_port_in_use_is_an_error_naming_the_address() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let err = failure(&prefix("busy"), &["--live", &addr]);
    assert!(err.contains(&addr), "{err}");
}
