//! The live view holds an observation's messages until its command is out (or
//! `LIVE_HOLD_AT_MOST`), in their order: checked with a plain WebSocket client speaking the
//! Foxglove protocol to the bridge's server.

use std::net::TcpStream;
use std::time::{Duration, Instant};

use bridge::{Bridge, Live, LIVE_HOLD_AT_MOST};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use wire::channels::command::CommandHeader;
use wire::channels::scan::ScanHeader;
use wire::log::codec::{LogMessage, Owned};
use wire::{Stamp, WirePoint};

type Client = WebSocket<MaybeTlsStream<TcpStream>>;

/// Connects, subscribes to every advertised channel; the topic of each subscription id.
fn subscribe_all(port: u16) -> (Client, Vec<String>) {
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(request).expect("the live server accepts");
    let topics = loop {
        let Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if v["op"] == "advertise" {
            break v["channels"].as_array().unwrap().clone();
        }
    };
    let subscriptions: Vec<serde_json::Value> = topics
        .iter()
        .enumerate()
        .map(|(k, c)| serde_json::json!({"id": k, "channelId": c["id"]}))
        .collect();
    ws.send(Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": subscriptions}).to_string(),
    ))
    .unwrap();
    let names = topics
        .iter()
        .map(|c| c["topic"].as_str().unwrap().to_owned())
        .collect();
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    }
    (ws, names)
}

/// The topics of the message data frames that come within `wait`.
fn received(ws: &mut Client, topics: &[String], wait: Duration) -> Vec<String> {
    let end = Instant::now() + wait;
    let mut got = Vec::new();
    while Instant::now() < end {
        match ws.read() {
            Ok(Message::Binary(b)) if b.first() == Some(&1) => {
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                got.push(topics[id as usize].clone());
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("the live connection failed: {e}"),
        }
    }
    got
}

fn scan(seq: u64) -> LogMessage {
    LogMessage::Scan(Owned {
        header: ScanHeader {
            stamp: Stamp::new(seq, seq * 1_000_000),
            ..Default::default()
        },
        payload: vec![WirePoint::default(); 10],
    })
}

fn command(seq: u64) -> LogMessage {
    LogMessage::Command(Owned {
        header: CommandHeader {
            stamp: Stamp::new(seq, seq * 1_000_000),
            ..Default::default()
        },
        payload: Vec::new(),
    })
}

/// Publishes like the bridge's loop: waits as told, flushing what is due.
fn idle(bridge: &mut Bridge, ws: &mut Client, topics: &[String], wait: Duration) -> Vec<String> {
    let end = Instant::now() + wait;
    let mut got = Vec::new();
    while Instant::now() < end {
        got.extend(received(
            ws,
            topics,
            bridge.wait_at_most(Duration::from_millis(20)),
        ));
        bridge.flush_if_due();
    }
    got
}

#[test]
fn an_observation_reaches_the_live_view_with_its_command_or_after_the_hold() {
    let live = Live::start("127.0.0.1", 0).unwrap();
    let port = live.port();
    let mut bridge = Bridge::new(vec![], Some(live), None);
    let (mut ws, topics) = subscribe_all(port);
    // The server registers the subscription on its own thread.
    let start = Instant::now();
    while !bridge.live.as_ref().unwrap().wanted() {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "the subscription never arrived"
        );
        std::thread::sleep(Duration::from_millis(10));
    }

    bridge.publish(scan(1), 1);
    let before = received(&mut ws, &topics, Duration::from_millis(100));
    assert!(before.is_empty(), "sent before its command: {before:?}");
    bridge.publish(command(1), 2);
    let with = received(&mut ws, &topics, Duration::from_millis(300));
    let at = |t: &str| with.iter().position(|x| x == t);
    assert!(
        at("/vantage/scan").is_some() && at("/vantage/scan") < at("/vantage/command"),
        "the scan, then its command: {with:?}"
    );

    // A cycle that never ends: the scan comes after the hold, not never.
    bridge.publish(scan(2), 3);
    let sent = Instant::now();
    let early = idle(&mut bridge, &mut ws, &topics, LIVE_HOLD_AT_MOST / 2);
    assert!(!early.contains(&"/vantage/scan".to_owned()), "{early:?}");
    let late = idle(&mut bridge, &mut ws, &topics, LIVE_HOLD_AT_MOST * 2);
    assert!(
        late.contains(&"/vantage/scan".to_owned()),
        "held for good: {late:?}"
    );
    assert!(sent.elapsed() >= LIVE_HOLD_AT_MOST);
}
