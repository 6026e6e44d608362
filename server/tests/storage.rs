//! A store that cannot write (a full disk, simulated by capping SQLite's page count): the failure
//! is reported, durable writes are refused and change nothing, the robots fly on, and once space
//! returns the backlog is written and the database agrees with what the API said.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::time::Duration;

use common::fake_fleet;
use common::test_app::{HOME, TestApp, config, metric, mission_body, wait_field, wait_status};
use serde_json::{Value, json};

async fn wait_health(t: &TestApp, want: &str, limit: Duration) -> Value {
    wait_field(t, "/healthz", want, limit).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_store_refuses_durable_writes_and_writes_its_backlog_when_space_returns() {
    // 8 m/s: a run takes seconds, so the mission runs while the store is full
    let mut fake = fake_fleet::start(3, HOME, 8.0, true);
    let c = config("full");

    let db = c.db_path.clone();
    let t = TestApp::start(c, &mut fake).await;
    let (s, a) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201, "{a}");
    let (s, b) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201, "{b}");
    let (a, b) = (a["id"].as_u64().unwrap(), b["id"].as_u64().unwrap());
    wait_status(&t, a, "running", Duration::from_secs(10)).await;
    assert_eq!(t.get("/healthz").await.1["status"], "ok");

    let store = t.app.as_ref().unwrap().store.clone();
    store
        .limit_pages(Some(store.page_count().await.unwrap()))
        .await
        .unwrap();
    // the disk fills: three robots' tracks (one sample per 2 s of sim time) would take their
    // time to spill out of the last pages, so a busier fleet's worth of samples of mission b
    // comes too (far from its map; nothing below looks at them)
    let rows = (0..2000)
        .map(|i| skimmer_server::store::TrackRow {
            robot_id: "r1".into(),
            mission_id: b,
            t_unix_ms: i,
            t_sim_s: i as f64,
            x: 1.0e4,
            y: i as f64,
            mode: "transiting".into(),
            ..Default::default()
        })
        .collect();
    store.add_tracks(rows);
    let h = wait_health(&t, "degraded", Duration::from_secs(15)).await;
    assert!(
        h["reason"].as_str().unwrap().contains("full"),
        "the reason names the cause: {h}"
    );
    eprintln!("FIGURE full store: healthz {h}");

    // durable writes are refused and change nothing
    let (s, e) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 503, "{e}");
    assert_eq!(e["error"]["code"], "storage_unavailable", "{e}");
    let (s, e) = t.post(&format!("/missions/{b}/cancel"), &json!({})).await;
    assert_eq!(s, 503, "{e}");
    assert_eq!(e["error"]["code"], "storage_unavailable", "{e}");
    let (_, list) = t.get("/missions").await;
    assert_eq!(list.as_array().unwrap().len(), 2, "{list}");
    assert_ne!(
        t.get(&format!("/missions/{b}")).await.1["status"],
        "cancelled"
    );
    assert!(metric(&t, "skimmer_store_failures_total").await >= 1.0);
    assert!(metric(&t, "skimmer_store_backlog_rows").await >= 1.0);

    // the robots fly on: mission a finishes while nothing can be written
    let served = wait_status(&t, a, "done", Duration::from_secs(90)).await;
    assert_eq!(t.get("/healthz").await.1["status"], "degraded");

    // space returns: the backlog is written
    store.limit_pages(None).await.unwrap();
    let h = wait_health(&t, "ok", Duration::from_secs(10)).await;
    assert_eq!(h["store_backlog_rows"], 0, "{h}");
    assert_eq!(metric(&t, "skimmer_store_dropped_rows_total").await, 0.0);

    // the database agrees with what the API said about mission a
    let conn = skimmer_server::store::open_connection(&db).unwrap();
    let status: String = conn
        .query_row("SELECT status FROM missions WHERE id=?1", [a as i64], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(status, "done");
    let runs = served["runs"].as_array().unwrap();
    assert!(!runs.is_empty());
    for r in runs {
        let (st, last, kg): (String, u32, f64) = conn
            .query_row(
                "SELECT status, last_waypoint, trash_kg FROM runs WHERE id=?1",
                [r["id"].as_i64().unwrap()],
                |q| Ok((q.get(0)?, q.get(1)?, q.get(2)?)),
            )
            .unwrap();
        assert_eq!(st, r["status"].as_str().unwrap(), "{r}");
        assert_eq!(u64::from(last), r["last_waypoint"].as_u64().unwrap(), "{r}");
        assert_eq!(kg, r["trash_kg"].as_f64().unwrap(), "{r}");
    }
    let done_events: i64 = conn
        .query_row(
            "SELECT COUNT(*) FROM events WHERE mission_id=?1 AND kind='mission_status' \
             AND body_json LIKE '%\"done\"%'",
            [a as i64],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(done_events, 1, "the mission's done event was written");
    // and a new mission is taken again
    let (s, e) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201, "{e}");
    t.stop().await;
}
