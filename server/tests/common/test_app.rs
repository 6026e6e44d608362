//! The mothership's API in-process on 127.0.0.1:0 against the fake fleet, and its helpers.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use skimmer_server::app::{self, App, AppConfig};

use super::fake_fleet::Fake;

pub const TOKEN: &str = "test-token-123";
pub const HOME: [f64; 2] = [-5.0, 0.0];

pub struct TestApp {
    pub addr: std::net::SocketAddr,
    pub base: String,
    pub app: Option<App>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    server: tokio::task::JoinHandle<anyhow::Result<()>>,
    pub http: reqwest::Client,
}

impl TestApp {
    pub async fn start(config: AppConfig, fake: &mut Fake) -> TestApp {
        let events = fake.mission_events.take().unwrap();
        let (router, app) = app::build(config, fake.handle.clone(), events)
            .await
            .unwrap();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(app::serve(listener, router, app.serving(), async {
            let _ = rx.await;
        }));
        TestApp {
            addr,
            base: format!("http://{addr}/api/v1"),
            app: Some(app),
            stop: Some(tx),
            server,
            http: reqwest::Client::new(),
        }
    }

    pub async fn stop(mut self) {
        let _ = self.stop.take().unwrap().send(());
        let _ = tokio::time::timeout(Duration::from_secs(5), &mut self.server).await;
        self.server.abort();
        self.app.take().unwrap().shutdown().await;
    }

    pub fn url(&self, p: &str) -> String {
        format!("{}{p}", self.base)
    }

    pub async fn get(&self, p: &str) -> (u16, Value) {
        answer(self.http.get(self.url(p)).send().await.unwrap()).await
    }

    pub async fn post_raw(&self, p: &str, token: Option<&str>, body: Vec<u8>) -> (u16, Value) {
        self.request(reqwest::Method::POST, p, token, body).await
    }

    /// `method p` with a JSON `body` and, if given, the bearer token.
    pub async fn request(
        &self,
        method: reqwest::Method,
        p: &str,
        token: Option<&str>,
        body: Vec<u8>,
    ) -> (u16, Value) {
        let mut rq = self
            .http
            .request(method, self.url(p))
            .header("content-type", "application/json")
            .body(body);
        if let Some(t) = token {
            rq = rq.header("authorization", format!("Bearer {t}"));
        }
        answer(rq.send().await.unwrap()).await
    }

    pub async fn post(&self, p: &str, body: &Value) -> (u16, Value) {
        self.post_raw(p, Some(TOKEN), body.to_string().into_bytes())
            .await
    }

    pub fn ws(&self, q: &str) -> String {
        format!("{}/telemetry{q}", self.base.replace("http://", "ws://"))
    }
}

/// A response's status and its body as JSON (or as a JSON string when it is not JSON).
async fn answer(r: reqwest::Response) -> (u16, Value) {
    let s = r.status().as_u16();
    let text = r.text().await.unwrap();
    (
        s,
        serde_json::from_str(&text).unwrap_or(Value::String(text)),
    )
}

pub fn tmp_db(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("skimmer-api-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("m.db")
}

pub fn config(name: &str) -> AppConfig {
    let mut c = AppConfig::new(TOKEN, tmp_db(name));
    c.mission.dispatch_grace = Duration::from_millis(500);
    c
}

/// 20 m × 10 m of 0.05 kg/m² (10 kg), mothership 5 m west.
pub fn mission_body() -> Value {
    json!({"map": {"frame": "local", "mothership": HOME,
        "regions": [{"polygon": [[0, 0], [20, 0], [20, 10], [0, 10]], "density_kg_per_m2": 0.05}]}})
}

/// Polls `GET path` until its `status` field is `want` (at most `limit`); returns the body.
pub async fn wait_field(t: &TestApp, path: &str, want: &str, limit: Duration) -> Value {
    let start = Instant::now();
    loop {
        let (s, v) = t.get(path).await;
        assert_eq!(s, 200, "{v}");
        if v["status"] == want {
            return v;
        }
        assert!(
            start.elapsed() < limit,
            "{path} not {want} after {limit:?}: {v:#}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Polls mission `id` until its status is `want`.
pub async fn wait_status(t: &TestApp, id: u64, want: &str, limit: Duration) -> Value {
    wait_field(t, &format!("/missions/{id}"), want, limit).await
}

pub async fn metric(t: &TestApp, name: &str) -> f64 {
    let r = t.http.get(t.url("/metrics")).send().await.unwrap();
    let text = r.text().await.unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(name).and_then(|v| v.trim().parse().ok()))
        .unwrap_or(f64::NAN)
}
