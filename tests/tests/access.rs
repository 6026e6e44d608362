//! Issue 6, access and bad input against the real server: writes without the token or with a wrong
//! one are 401 and change nothing; the token never appears in the logs, even at `RUST_LOG=trace`;
//! the server says it listens on loopback only; bad path ids, robot actions and WebSocket queries
//! are 4xx JSON errors that change nothing; slow and many clients are bounded by the
//! mothership's `--body-read-timeout-s`, `--idle-timeout-s`, `--max-connections` and
//! `--max-ws-clients`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::{Value, json};
use skimmer_tests::{Mothership, Options, TOKEN, small_map};
use std::time::Duration;

const WRITES: [&str; 5] = [
    "/api/v1/missions",
    "/api/v1/missions/1/cancel",
    "/api/v1/robots/r1/pause",
    "/api/v1/robots/r1/resume",
    "/api/v1/robots/r1/return",
];

async fn post(m: &Mothership, path: &str, auth: Option<&str>, body: &Value) -> (u16, Value) {
    let mut rq = reqwest::Client::new()
        .post(format!("{}{path}", m.base))
        .json(body);
    if let Some(a) = auth {
        rq = rq.header("authorization", a);
    }
    let r = rq.send().await.unwrap();
    let s = r.status().as_u16();
    (s, r.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_is_never_logged_and_bad_tokens_change_nothing() {
    let log = std::env::temp_dir().join(format!("skimmer-access-{}.log", std::process::id()));
    let _ = std::fs::remove_file(&log);
    let mut m = Mothership::start(Options {
        robots: 2,
        stderr: Some(log.clone()),
        rust_log: Some("trace".into()),
        ..Options::default()
    })
    .unwrap();
    // loopback unless --bind says otherwise, and it says so
    assert!(
        m.listening_line
            .starts_with("mothership listening on http://127.0.0.1:")
            && m.listening_line
                .contains("(loopback only; --bind to listen elsewhere)"),
        "{}",
        m.listening_line
    );
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let body = json!({"map": small_map(), "fleet": ["r1"]});
    let wrong = "Bearer not-the-secret-42";
    let bad_auth = [
        None,
        Some(wrong),
        Some("Bearer "),
        Some("Basic ZTJlOnNlY3JldA=="),
        Some("bearer"),
    ];
    for path in WRITES {
        for a in bad_auth {
            let (s, e) = post(&m, path, a, &body).await;
            assert_eq!(s, 401, "{path} {a:?}: {e}");
            assert_eq!(e["error"]["code"], "unauthorized", "{path}: {e}");
        }
    }
    assert_eq!(m.get("/api/v1/missions").await.unwrap(), json!([]));
    let robots = m.get("/api/v1/robots").await.unwrap();
    assert!(
        robots
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["state"]["mode"] == "idle"),
        "{robots}"
    );

    // authenticated writes, which the trace log records
    let good = format!("Bearer {TOKEN}");
    let (s, created) = post(&m, "/api/v1/missions", Some(&good), &body).await;
    assert_eq!(s, 201, "{created}");
    for p in ["pause", "resume", "return", "resume"] {
        let (s, e) = post(
            &m,
            &format!("/api/v1/robots/r1/{p}"),
            Some(&good),
            &json!({}),
        )
        .await;
        assert!(s == 202 || s == 409, "{p}: {s} {e}");
    }
    let (s, e) = post(&m, "/api/v1/missions/1/cancel", Some(&good), &json!({})).await;
    assert!(s == 200 || s == 409, "cancel: {s} {e}");
    // a WebSocket client with the token in its query string is a 400 before any upgrade
    let ws = format!("ws://127.0.0.1:{}/api/v1/telemetry?token={TOKEN}", m.port());
    assert!(tokio_tungstenite::connect_async(&ws).await.is_err());
    m.stop().unwrap();

    let text = std::fs::read_to_string(&log).unwrap();
    let _ = std::fs::remove_file(&log);
    assert!(
        text.contains("/api/v1/missions") && text.lines().count() > 20,
        "the trace log was captured ({} lines)",
        text.lines().count()
    );
    let leaks: Vec<&str> = text.lines().filter(|l| l.contains(TOKEN)).collect();
    assert!(leaks.is_empty(), "the token is in the log: {leaks:#?}");
    assert!(
        !text.contains("not-the-secret-42"),
        "a wrong token is in the log"
    );
    eprintln!(
        "FIGURE token: {} lines of trace log, no token in them",
        text.lines().count()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_ids_actions_and_websocket_queries_are_4xx_and_change_nothing() {
    let m = Mothership::start(Options {
        robots: 2,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let good = format!("Bearer {TOKEN}");
    let long = "r".repeat(10_000);
    for path in [
        "/api/v1/missions/0/cancel".to_string(),
        "/api/v1/missions/-1/cancel".into(),
        "/api/v1/missions/18446744073709551616/cancel".into(),
        "/api/v1/missions/1.5/cancel".into(),
        "/api/v1/missions/%00/cancel".into(),
        "/api/v1/robots/r9/pause".into(),
        "/api/v1/robots/%20r1/resume".into(),
        "/api/v1/robots/R1/return".into(),
        format!("/api/v1/robots/{long}/pause"),
        "/api/v1/robots/r1/explode".into(),
    ] {
        let (s, e) = post(&m, &path, Some(&good), &json!({})).await;
        assert!((400..500).contains(&s), "{path}: {s} {e}");
        assert!(e["error"]["code"].is_string(), "{path}: {e}");
    }
    for path in [
        "/api/v1/missions/0",
        "/api/v1/missions/99999999999999999999",
        "/api/v1/missions/1/trash",
        "/api/v1/missions/1/tracks?limit=-1",
        "/api/v1/robots/%ff",
    ] {
        let r = reqwest::get(format!("{}{path}", m.base)).await.unwrap();
        let s = r.status().as_u16();
        let text = r.text().await.unwrap();
        let e: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("{path}: {s} {text}"));
        assert!((400..500).contains(&s), "{path}: {s} {e}");
        assert!(e["error"]["code"].is_string(), "{path}: {e}");
    }
    for q in [
        "?hz=-1",
        "?hz=1e2",
        "?hz=%00",
        "?hz=99999999999999999999",
        "?robots=r1,,r2",
        "?robots=r1,r9",
        "?robots=%ff",
        "?hz=10&robots=r1&robots=r2",
        "?=",
    ] {
        let url = format!("ws://127.0.0.1:{}/api/v1/telemetry{q}", m.port());
        match tokio_tungstenite::connect_async(&url).await {
            Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
                assert_eq!(r.status().as_u16(), 400, "{q}");
            }
            other => panic!("{q}: {:?}", other.map(|_| ())),
        }
    }
    assert_eq!(m.get("/api/v1/missions").await.unwrap(), json!([]));
    let robots = m.get("/api/v1/robots").await.unwrap();
    for r in robots.as_array().unwrap() {
        assert_eq!(r["state"]["mode"], "idle", "{r}");
        assert_eq!(r["assignment"]["held"], false, "{r}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_and_many_clients_are_closed_by_the_motherships_limits() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let m = Mothership::start(Options {
        robots: 2,
        extra: [
            "--body-read-timeout-s=1",
            "--idle-timeout-s=1",
            "--header-read-timeout-s=2",
            "--max-connections=100",
            "--max-ws-clients=2",
        ]
        .map(String::from)
        .to_vec(),
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let addr = format!("127.0.0.1:{}", m.port());
    // the issue's flood, scaled: 300 heads promising 100 kB, then nothing
    let t0 = std::time::Instant::now();
    let mut floods = Vec::new();
    for _ in 0..300 {
        let addr = addr.clone();
        floods.push(tokio::spawn(async move {
            let mut s = tokio::net::TcpStream::connect(&addr).await.ok()?;
            let head = b"POST /api/v1/plan HTTP/1.1\r\nhost: x\r\n\
                content-type: application/json\r\ncontent-length: 100000\r\n\r\n";
            let _ = s.write_all(head).await;
            let mut got = Vec::new();
            let mut buf = [0u8; 1024];
            let deadline = tokio::time::Instant::now() + Duration::from_secs(8);
            loop {
                match tokio::time::timeout_at(deadline, s.read(&mut buf)).await {
                    Err(_) => return None,
                    Ok(Ok(0) | Err(_)) => return Some(got),
                    Ok(Ok(n)) => got.extend_from_slice(&buf[..n]),
                }
            }
        }));
    }
    let (mut answered_408, mut refused) = (0, 0);
    for f in floods {
        let got = f
            .await
            .unwrap()
            .expect("a slow client still open after 8 s");
        if got.starts_with(b"HTTP/1.1 408") {
            answered_408 += 1;
        } else {
            assert!(
                got.is_empty() || got.starts_with(b"HTTP/1.1 503"),
                "{}",
                String::from_utf8_lossy(&got)
            );
            refused += 1;
        }
    }
    let all_closed = t0.elapsed();
    // slots freed by the first 408s may be taken by the last of the 300: both happen, the sum holds
    assert!(
        answered_408 >= 1 && refused >= 1,
        "{answered_408} answered 408, {refused} refused"
    );
    assert_eq!(answered_408 + refused, 300);
    // the server is served again, and its WebSocket limit holds
    m.wait_robots_up(Duration::from_secs(10)).await.unwrap();
    let url = format!("ws://127.0.0.1:{}/api/v1/telemetry?hz=5", m.port());
    let mut ws = Vec::new();
    for _ in 0..2 {
        ws.push(tokio_tungstenite::connect_async(&url).await.unwrap().0);
    }
    match tokio_tungstenite::connect_async(&url).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
            assert_eq!(r.status().as_u16(), 503);
        }
        other => panic!("the 3rd WebSocket client: {:?}", other.map(|_| ())),
    }
    drop(ws);
    eprintln!(
        "FIGURE slow clients: 300 heads promising 100 kB, limit 100: {answered_408} answered 408 \
         after the 1 s body timeout, {refused} closed at once at the limit, all closed \
         {all_closed:?} after the first opened"
    );
}
