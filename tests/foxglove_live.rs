//! The live view: `quadswarm run --foxglove 127.0.0.1:0 --realtime` serves the run over the
//! Foxglove WebSocket protocol. A client on loopback reads the advertised channels, subscribes,
//! receives messages (decoded with the advertised protobuf schemas, the static scene included
//! although it subscribed after it was first logged), and the server stops by itself when the
//! run ends. Everything is bounded in time and count.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use base64::Engine;
use prost_reflect::{DescriptorPool, DynamicMessage, Value};
use serde_json::json;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml");
const DEADLINE: Duration = Duration::from_secs(60);

/// Starts a paced run with a live view on a free port; returns the child and the address it
/// printed.
fn start_live_run(duration_s: &str) -> (Child, String, mpsc::Receiver<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadswarm"))
        .args(["run", PAPER, "--duration-s", duration_s, "--quiet"])
        .args(["--foxglove", "127.0.0.1:0", "--realtime"])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("quadswarm runs");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let line = rx
        .recv_timeout(DEADLINE)
        .expect("the run prints the live view's address");
    let addr = line
        .split("ws://")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no ws:// address in {line:?}"))
        .to_string();
    (child, addr, rx)
}

fn connect(addr: &str) -> WebSocket<TcpStream> {
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let stream = TcpStream::connect(addr).expect("the server accepts a connection");
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let (ws, resp) = tungstenite::client(req, stream).expect("handshake");
    let proto = resp.headers().get("Sec-WebSocket-Protocol").unwrap();
    assert_eq!(proto, "foxglove.sdk.v1");
    ws
}

struct Channel {
    id: u64,
    topic: String,
    schema_name: String,
    pool: DescriptorPool,
}

/// Reads text messages until every topic in `want` is advertised.
fn advertised(ws: &mut WebSocket<TcpStream>, want: &[&str]) -> Vec<Channel> {
    let mut channels: Vec<Channel> = Vec::new();
    let started = Instant::now();
    while !want.iter().all(|w| channels.iter().any(|c| c.topic == *w)) {
        assert!(started.elapsed() < DEADLINE, "channels not advertised");
        let Message::Text(text) = ws.read().expect("server message") else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if v["op"] != "advertise" {
            continue;
        }
        for c in v["channels"].as_array().unwrap() {
            assert_eq!(c["encoding"], "protobuf", "{c}");
            assert_eq!(c["schemaEncoding"], "protobuf", "{c}");
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(c["schema"].as_str().unwrap())
                .expect("schema is base64");
            channels.push(Channel {
                id: c["id"].as_u64().unwrap(),
                topic: c["topic"].as_str().unwrap().to_string(),
                schema_name: c["schemaName"].as_str().unwrap().to_string(),
                pool: DescriptorPool::decode(bytes.as_slice()).expect("a FileDescriptorSet"),
            });
        }
    }
    channels
}

fn field(m: &DynamicMessage, name: &str) -> Value {
    m.get_field_by_name(name).unwrap().into_owned()
}

#[test]
fn live_view_advertises_streams_and_stops_with_the_run() {
    // 12 s simulated, paced: the client needs ~1 s of it, and the rest is room for a loaded
    // machine (a 6 s run once ended, in a CI run beside two other builds, before the client
    // had what it waits for).
    let (mut child, addr, _stderr) = start_live_run("12");
    let mut ws = connect(&addr);
    let topics = [
        "/vehicles/0/state",
        "/tf",
        "/scenario",
        "/scene/obstacles",
        "/scene",
        "/summary",
    ];
    let channels = advertised(&mut ws, &topics);
    for (k, c) in channels.iter().enumerate() {
        assert!(
            c.pool.get_message_by_name(&c.schema_name).is_some(),
            "{}",
            c.topic
        );
        assert!(channels[..k].iter().all(|o| o.id != c.id), "ids are unique");
    }
    let by_topic = |t: &str| channels.iter().find(|c| c.topic == t).unwrap();
    let subscriptions: Vec<_> = topics
        .iter()
        .enumerate()
        .map(|(k, t)| json!({"id": k, "channelId": by_topic(t).id}))
        .collect();
    let subscribe = json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::text(subscribe.to_string())).unwrap();

    // Receive until 50 states have come (1 s of run at 50 Hz), with the static scene.
    let mut count = vec![0usize; topics.len()];
    let mut last_state_ns = 0u64;
    let mut vehicle_z = Vec::new();
    let started = Instant::now();
    while count[0] < 50 || count[2] == 0 || count[3] == 0 {
        assert!(
            started.elapsed() < DEADLINE,
            "messages did not come: {count:?}"
        );
        // What came so far says, on a failure, whether the statics or the states were missing.
        let read = ws.read().unwrap_or_else(|e| {
            panic!(
                "server message: {e}, after {:?} of receiving; counts {count:?}",
                started.elapsed()
            )
        });
        let Message::Binary(b) = read else {
            continue;
        };
        assert_eq!(b[0], 1, "message data opcode");
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as usize;
        let log_ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
        count[sub] += 1;
        let c = by_topic(topics[sub]);
        let desc = c.pool.get_message_by_name(&c.schema_name).unwrap();
        let msg = DynamicMessage::decode(desc, &b[13..]).expect("decodes with its schema");
        match topics[sub] {
            "/vehicles/0/state" => {
                assert!(log_ns > last_state_ns, "log times increase");
                last_state_ns = log_ns;
                assert_eq!(field(&msg, "vehicle"), Value::U32(0));
                let Value::Message(p) = field(&msg, "position_m") else {
                    panic!("position is a message")
                };
                let Value::F64(z) = field(&p, "z") else {
                    panic!("z is a double")
                };
                vehicle_z.push(z);
            }
            "/scenario" => {
                let Value::List(f) = field(&msg, "formations") else {
                    panic!("formations are repeated")
                };
                assert!(!f.is_empty());
            }
            "/scene/obstacles" => {
                let Value::List(e) = field(&msg, "entities") else {
                    panic!("entities are repeated")
                };
                assert!(!e.is_empty(), "the paper scenario has obstacles");
            }
            _ => {}
        }
    }
    assert!(count[1] > 0, "transforms came: {count:?}");
    assert!(vehicle_z.iter().all(|z| z.is_finite()));
    // Paced to real time: 50 samples at 50 Hz took about a second, not a few milliseconds.
    assert!(
        started.elapsed() > Duration::from_millis(500),
        "--realtime paces the run"
    );

    // The run ends by itself (12 s simulated) and the server with it.
    let deadline = Instant::now() + DEADLINE;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "the run did not end");
        // Keep reading so the server never waits on us.
        let _ = ws.read();
    };
    assert!(status.success(), "{status}");
    let mut closed = false;
    for _ in 0..10_000 {
        match ws.read() {
            Ok(Message::Close(_)) => continue,
            Ok(_) => continue,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                panic!("the connection is still open after the run ended")
            }
            Err(_) => {
                closed = true;
                break;
            }
        }
    }
    assert!(closed, "the server closed the connection");
}

#[test]
fn live_view_without_a_client_runs_and_a_taken_port_is_bad_input() {
    let (mut child, addr, _stderr) = start_live_run("3");
    // While it runs, a second server on the same port is refused with exit code 2.
    let out = Command::new(env!("CARGO_BIN_EXE_quadswarm"))
        .args(["run", PAPER, "--duration-s", "0.1", "--quiet", "--foxglove"])
        .arg(&addr)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("--foxglove {addr}")), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let deadline = Instant::now() + DEADLINE;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "the run did not end");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status}");
    let out = Command::new(env!("CARGO_BIN_EXE_quadswarm"))
        .args(["run", PAPER, "--quiet", "--foxglove", "not-an-address"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not-an-address"), "{err}");
}
