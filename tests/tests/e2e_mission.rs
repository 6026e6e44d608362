//! Issue 4's end-to-end test: a real mothership with three real sim-worker processes; a mission
//! submitted over HTTP, followed over the WebSocket, every run finished with the trash collected
//! and the robots back at the mothership.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use futures_util::StreamExt;
use serde_json::{Value, json};
use skimmer_tests::{Mothership, Options, from_parking_spot, small_map};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mission_over_http_followed_over_websocket() {
    let m = Mothership::start(Options::default()).unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();

    // the WebSocket first, so that no event of the mission is missed
    let ws_url = format!("ws://127.0.0.1:{}/api/v1/telemetry?hz=50", m.port());
    let (mut ws, _) = tokio_tungstenite::connect_async(&ws_url).await.unwrap();

    // small hoppers, so that the mission needs several runs per robot
    let fleet: Vec<Value> = (1..=3)
        .map(|i| json!({"id": format!("r{i}"), "capacity_kg": 60.0}))
        .collect();
    let (status, created) = m
        .post(
            "/api/v1/missions",
            &json!({"map": small_map(), "fleet": fleet}),
        )
        .await
        .unwrap();
    assert_eq!(status, 201, "{created}");
    let id = created["id"].as_u64().unwrap();
    let planned_kg = created["plan"]["totals"]["planned_trash_kg"]
        .as_f64()
        .unwrap();
    let runs = created["plan"]["totals"]["run_count"].as_u64().unwrap();
    assert!(runs >= 6, "{runs} runs");

    // follow the mission on the WebSocket until every run has finished
    let deadline = Instant::now() + Duration::from_secs(180);
    let mut finished_runs = BTreeSet::new();
    let mut state_frames = 0usize;
    let mut robots_seen = BTreeSet::new();
    let mut moved = false;
    let mut first_pos: Option<(f64, f64)> = None;
    while (finished_runs.len() as u64) < runs {
        let left = deadline.saturating_duration_since(Instant::now());
        let msg = tokio::time::timeout(left, ws.next())
            .await
            .expect("mission did not finish in time")
            .expect("websocket closed")
            .unwrap();
        let Ok(text) = msg.to_text() else { continue };
        let Ok(v) = serde_json::from_str::<Value>(text) else {
            continue;
        };
        match v["type"].as_str() {
            Some("state") => {
                state_frames += 1;
                for r in v["robots"].as_array().unwrap() {
                    robots_seen.insert(r["robot_id"].as_str().unwrap().to_string());
                    if r["robot_id"] == "r1" {
                        let p = (r["x"].as_f64().unwrap(), r["y"].as_f64().unwrap());
                        match first_pos {
                            None => first_pos = Some(p),
                            Some(q) => moved |= (p.0 - q.0).hypot(p.1 - q.1) > 5.0,
                        }
                    }
                }
            }
            Some("event") => {
                let e = &v["event"];
                if e["kind"] == "run_finished" {
                    finished_runs.insert(e["run_id"].as_u64().unwrap());
                }
            }
            _ => {}
        }
    }
    assert!(state_frames > 10, "{state_frames} state frames");
    assert_eq!(robots_seen.len(), 3);
    assert!(moved, "r1 was seen moving on the WebSocket");

    let mission = m
        .wait_mission(id, "done", Duration::from_secs(30))
        .await
        .unwrap();
    let collected = mission["trash_collected_kg"].as_f64().unwrap();
    assert!(
        collected >= 0.99 * planned_kg,
        "collected {collected} kg of {planned_kg} kg"
    );
    assert!(
        collected <= planned_kg * 1.001,
        "never more than the map holds: {collected}"
    );
    for r in mission["runs"].as_array().unwrap() {
        assert_eq!(r["status"], "finished", "{r}");
    }

    // every robot back at its parking spot by the mothership, idle and empty (the snapshot
    // may trail the last run_finished event by a few milliseconds, and a robot is idle on its
    // way from the berth to its spot)
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let robots = m.get("/api/v1/robots").await.unwrap();
        let settled = robots.as_array().unwrap().iter().enumerate().all(|(i, r)| {
            let s = &r["state"];
            s["mode"] == "idle"
                && s["trash_on_board_kg"].as_f64() == Some(0.0)
                && from_parking_spot(s, i) < 3.0
        });
        if settled {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "robots not idle, empty and parked: {robots}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_and_metrics_are_served_by_the_real_server() {
    let m = Mothership::start(Options {
        robots: 2,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let doc = m.get("/api/v1/openapi.json").await.unwrap();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"));
    assert!(doc["paths"]["/api/v1/missions"].is_object());
    let text = reqwest::get(format!("{}/api/v1/metrics", m.base))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(text.contains("robots_up"), "{text}");
    // the dashboard is embedded
    let page = reqwest::get(format!("{}/", m.base))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(page.contains("<html"), "{page}");
}

/// Regression: at time scale 20 the 100 ms heartbeat was 2 s of simulated silence, and the
/// workers declared their link lost (1.5 s) between every two heartbeats.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_no_link_loss_between_heartbeats_at_time_scale_20() {
    let m = Mothership::start(Options {
        robots: 2,
        time_scale: 20.0,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let ws_url = format!("ws://127.0.0.1:{}/api/v1/telemetry?hz=10", m.port());
    let (mut ws, _) = tokio_tungstenite::connect_async(&ws_url).await.unwrap();
    let map = json!({"frame": "local", "mothership": [0.0, 0.0],
        "regions": [{"polygon": [[8, 8], [28, 8], [28, 14], [8, 14]], "density_kg_per_m2": 0.1}]});
    let (status, created) = m
        .post("/api/v1/missions", &json!({"map": map}))
        .await
        .unwrap();
    assert_eq!(status, 201, "{created}");
    let id = created["id"].as_u64().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut link_events = Vec::new();
    loop {
        let v = m.get(&format!("/api/v1/missions/{id}")).await.unwrap();
        if v["status"] == "done" {
            break;
        }
        assert!(Instant::now() < deadline, "mission not done: {v}");
        // drain what the WebSocket has
        while let Ok(Some(Ok(msg))) =
            tokio::time::timeout(Duration::from_millis(50), ws.next()).await
        {
            if let Ok(text) = msg.to_text()
                && let Ok(v) = serde_json::from_str::<Value>(text)
                && v["type"] == "event"
                && matches!(
                    v["event"]["kind"].as_str(),
                    Some("link_lost" | "link_restored")
                )
            {
                link_events.push(v["event"].clone());
            }
        }
    }
    assert!(link_events.is_empty(), "{link_events:?}");
}
