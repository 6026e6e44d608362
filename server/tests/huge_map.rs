//! The open `/plan` route against the issue's huge map, in a test binary of its own: its 2 s bound
//! is on the wall clock, and in `api.rs` it shared two cores with 16 other tests (RELIABILITY.md
//! row 8).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::time::{Duration, Instant};

use common::fake_fleet;
use common::test_app::{HOME, TOKEN, TestApp, config};
use serde_json::json;

/// A map of one regular polygon of `n` vertices, radius 300 m, coordinates to the millimetre.
fn polygon_body(n: usize) -> Vec<u8> {
    let pts: Vec<String> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            format!("[{:.3},{:.3}]", 300.0 * a.cos(), 300.0 * a.sin())
        })
        .collect();
    format!(
        r#"{{"map": {{"frame": "local", "mothership": [-350, 0], "regions": [{{"polygon": [{}], "density_kg_per_m2": 0.05}}]}}}}"#,
        pts.join(",")
    )
    .into_bytes()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_200000_vertex_polygon_on_the_open_plan_route_is_refused_within_2_s() {
    // the issue's request: one 200 000-vertex polygon under the body limit took 4 min 22 s
    let mut fake = fake_fleet::start(1, HOME, 100.0, true);
    let t = TestApp::start(config("huge"), &mut fake).await;
    let body = polygon_body(200_000);
    assert!(body.len() < 8 * 1024 * 1024, "{} bytes", body.len());
    let t0 = Instant::now();
    let answer = tokio::time::timeout(
        Duration::from_secs(20),
        t.post_raw("/plan", None, body.clone()),
    )
    .await;
    let took = t0.elapsed();
    let (s, e) = answer.expect("no answer within 20 s");
    assert!(took < Duration::from_secs(2), "answered after {took:?}");
    assert_eq!(s, 422, "{e}");
    assert_eq!(e["error"]["code"], "invalid_input", "{e}");
    let m = e["error"]["message"].as_str().unwrap();
    let limit = skimmer_server::plan::validate::MAX_MAP_VERTICES;
    assert!(
        m.contains("200000 vertices") && m.contains(&format!("limit of {limit} per map")),
        "{m}"
    );
    // the same through the mission route, which stores nothing
    let (s, e) = t.post_raw("/missions", Some(TOKEN), body).await;
    assert_eq!(s, 422, "{e}");
    assert_eq!(t.get("/missions").await.1, json!([]));
    // at the per-ring limit a polygon is planned
    let (s, p) = t
        .post_raw(
            "/plan",
            None,
            polygon_body(skimmer_server::plan::validate::MAX_RING_VERTICES),
        )
        .await;
    assert_eq!(s, 200, "{p}");
    assert!(p["totals"]["run_count"].as_u64().unwrap() >= 1);
    // the OpenAPI document states the per-ring limit
    let (_, doc) = t.get("/openapi.json").await;
    assert_eq!(
        doc["components"]["schemas"]["Ring"]["maxItems"],
        json!(skimmer_server::plan::validate::MAX_RING_VERTICES)
    );
    eprintln!("FIGURE 200 000-vertex polygon on /plan refused after {took:?}");
    t.stop().await;
}
