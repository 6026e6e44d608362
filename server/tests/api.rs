//! The API in-process on 127.0.0.1:0 against the fake fleet (tests/common/fake_fleet.rs).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use common::fake_fleet::{self, Ctl};
use common::test_app::{HOME, TOKEN, TestApp, config, metric, mission_body, tmp_db, wait_status};
use futures_util::StreamExt;
use serde_json::{Value, json};
use skimmer_proto::sea::Environment;
use skimmer_server::app::AppConfig;
use tokio_tungstenite::tungstenite::Message;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mission_reaches_done_and_websocket_follows() {
    // 30 m/s: 0.3 m between the fake's states (every 10 ms)
    let mut fake = fake_fleet::start(3, HOME, 30.0, true);
    let c = config("done");

    let t = TestApp::start(c, &mut fake).await;
    let (mut ws, _) = tokio_tungstenite::connect_async(t.ws("?hz=20"))
        .await
        .unwrap();
    let t0 = Instant::now();
    let (s, created) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201, "{created}");
    let id = created["id"].as_u64().unwrap();
    assert!(created["plan"]["totals"]["run_count"].as_u64().unwrap() >= 1);
    let m = wait_status(&t, id, "done", Duration::from_secs(30)).await;
    let took = t0.elapsed();
    let planned = m["planned_trash_kg"].as_f64().unwrap();
    let collected = m["trash_collected_kg"].as_f64().unwrap();
    assert!(collected >= 0.95 * planned, "{collected} of {planned} kg");
    assert!(m["covered_fraction"].as_f64().unwrap() >= 0.9, "{m:#}");
    assert!(
        m["runs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["status"] == "finished")
    );
    let remaining = m["trash"]["remaining_kg"].as_f64().unwrap();
    assert!(
        remaining < 0.1 * m["trash"]["initial_kg"].as_f64().unwrap(),
        "{m:#}"
    );
    eprintln!(
        "mission done in {took:?}: {collected:.2} of {planned:.2} kg, remaining {remaining:.3} kg"
    );

    // the raster and the tracks
    let (s, tr) = t.get(&format!("/missions/{id}/trash")).await;
    assert_eq!(s, 200);
    let cells = tr["cells_kg"].as_array().unwrap().len() as u64;
    assert_eq!(
        cells,
        tr["nx"].as_u64().unwrap() * tr["ny"].as_u64().unwrap()
    );
    tokio::time::sleep(Duration::from_millis(1200)).await; // tracks are flushed once a second
    let (s, tk) = t.get(&format!("/missions/{id}/tracks")).await;
    assert_eq!(s, 200);
    assert!(!tk["tracks"].as_array().unwrap().is_empty(), "{tk}");

    // the WebSocket saw state frames of all robots and the mission's events
    let (mut states, mut kinds) = (0, BTreeSet::new());
    let deadline = Instant::now() + Duration::from_secs(5);
    let want = ["run_started", "run_finished", "mission_status"];
    while Instant::now() < deadline && (states < 5 || !want.iter().all(|k| kinds.contains(*k))) {
        let Ok(Some(Ok(Message::Text(txt)))) =
            tokio::time::timeout(Duration::from_secs(2), ws.next()).await
        else {
            break;
        };
        let f: Value = serde_json::from_str(&txt).unwrap();
        match f["type"].as_str() {
            Some("state") => {
                assert_eq!(f["robots"].as_array().unwrap().len(), 3);
                states += 1;
            }
            Some("event") => {
                kinds.insert(f["event"]["kind"].as_str().unwrap().to_string());
            }
            other => panic!("unknown frame type {other:?}"),
        }
    }
    assert!(states >= 5, "{states} state frames");
    for k in want {
        assert!(kinds.contains(k), "no {k} event among {kinds:?}");
    }
    assert_eq!(metric(&t, "skimmer_missions{status=\"done\"}").await, 1.0);
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn writes_need_the_token_and_change_nothing_without_it() {
    let mut fake = fake_fleet::start(3, HOME, 100.0, true);
    let t = TestApp::start(config("auth"), &mut fake).await;
    let body = mission_body().to_string().into_bytes();
    for token in [None, Some("wrong"), Some("test-token-12"), Some("")] {
        let (s, e) = t.post_raw("/missions", token, body.clone()).await;
        assert_eq!(s, 401, "{token:?}: {e}");
        assert_eq!(e["error"]["code"], "unauthorized");
        assert!(!e.to_string().contains(TOKEN));
    }
    for p in [
        "/missions/1/cancel",
        "/robots/r1/pause",
        "/robots/r1/resume",
        "/robots/r1/return",
    ] {
        let (s, _) = t.post_raw(p, None, vec![]).await;
        assert_eq!(s, 401, "{p}");
    }
    let (_, list) = t.get("/missions").await;
    assert_eq!(list, json!([]));
    assert_eq!(
        t.app.as_ref().unwrap().store.counts().await.unwrap()[..2],
        [0, 0],
        "no mission or run stored"
    );
    // the right token works, and reads are open
    let (s, _) = t.post_raw("/robots/r1/pause", Some(TOKEN), vec![]).await;
    assert_eq!(s, 202);
    let (s, r) = t.get("/robots/r1").await;
    assert_eq!(s, 200, "{r}");
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_a_4xx_json_error_and_changes_nothing() {
    let mut fake = fake_fleet::start(3, HOME, 100.0, true);
    let mut c = config("bad");
    c.body_limit_bytes = 64 * 1024;
    let t = TestApp::start(c, &mut fake).await;
    let good = mission_body();
    let mut unknown = good.clone();
    unknown["colour"] = json!("red");
    let mut unknown_inner = good.clone();
    unknown_inner["map"]["regions"][0]["colour"] = json!("red");
    let mut wrong_type = good.clone();
    wrong_type["map"]["regions"][0]["density_kg_per_m2"] = json!("lots");
    let mut negative = good.clone();
    negative["map"]["regions"][0]["density_kg_per_m2"] = json!(-1.0);
    let mut bad_params = good.clone();
    bad_params["params"] = json!({"l_min_m": 9.0, "l_max_m": 8.0});
    let mut bad_fleet = good.clone();
    bad_fleet["fleet"] = json!(["r9"]);
    let mut zero_cap = good.clone();
    zero_cap["fleet"] = json!([{"id": "r1", "capacity_kg": 0}]);
    let big = format!("{{\"map\": \"{}\"}}", "x".repeat(100 * 1024));
    let cases: Vec<(&str, Vec<u8>, u16, &str)> = vec![
        ("syntax", b"{\"map\": ".to_vec(), 400, "bad_json"),
        ("not json", b"hello".to_vec(), 400, "bad_json"),
        ("empty", vec![], 400, "bad_json"),
        (
            "huge number",
            br#"{"map": {"frame": "local", "mothership": [1e400, 0], "regions": []}}"#.to_vec(),
            400,
            "bad_json",
        ),
        (
            "unknown field",
            unknown.to_string().into_bytes(),
            422,
            "invalid_body",
        ),
        (
            "unknown inner field",
            unknown_inner.to_string().into_bytes(),
            422,
            "invalid_body",
        ),
        (
            "wrong type",
            wrong_type.to_string().into_bytes(),
            422,
            "invalid_body",
        ),
        ("missing map", b"{}".to_vec(), 422, "invalid_body"),
        ("array body", b"[]".to_vec(), 422, "invalid_body"),
        (
            "negative density",
            negative.to_string().into_bytes(),
            422,
            "invalid_input",
        ),
        (
            "l_min > l_max",
            bad_params.to_string().into_bytes(),
            422,
            "invalid_input",
        ),
        (
            "unknown robot",
            bad_fleet.to_string().into_bytes(),
            422,
            "invalid_input",
        ),
        (
            "zero capacity",
            zero_cap.to_string().into_bytes(),
            422,
            "invalid_input",
        ),
        ("too large", big.into_bytes(), 413, "payload_too_large"),
    ];
    for path in ["/missions", "/plan"] {
        for (what, body, status, code) in &cases {
            let (s, e) = t.post_raw(path, Some(TOKEN), body.clone()).await;
            assert_eq!(s, *status, "{path} {what}: {e}");
            assert_eq!(e["error"]["code"], *code, "{path} {what}: {e}");
            assert!(
                e["error"]["message"]
                    .as_str()
                    .is_some_and(|m| !m.is_empty())
            );
        }
    }
    for (p, status) in [
        ("/missions/999", 404),
        ("/missions/abc", 404),
        ("/missions/-1/trash", 404),
        ("/missions/999/tracks", 404),
        ("/robots/r99", 404),
        ("/nope", 404),
    ] {
        let (s, e) = t.get(p).await;
        assert_eq!(s, status, "{p}: {e}");
        assert!(e["error"]["code"].is_string(), "{p}: {e}");
    }
    let (s, e) = t.post("/missions/999/cancel", &json!({})).await;
    assert_eq!((s, e["error"]["code"].as_str()), (404, Some("not_found")));
    let (s, e) = t.post("/robots/r99/pause", &json!({})).await;
    assert_eq!((s, e["error"]["code"].as_str()), (404, Some("not_found")));
    let r = t.http.delete(t.url("/missions")).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 405);
    let (_, list) = t.get("/missions").await;
    assert_eq!(list, json!([]));
    assert_eq!(
        t.app.as_ref().unwrap().store.counts().await.unwrap()[..2],
        [0, 0],
        "no mission or run stored"
    );
    // a good one still goes through, and its bad tracks query is a 400
    let (s, m) = t.post("/plan", &good).await;
    assert_eq!(s, 200, "{m}");
    let (s, m) = t.post("/missions", &good).await;
    assert_eq!(s, 201, "{m}");
    let id = m["id"].as_u64().unwrap();
    for q in ["?limit=0", "?limit=x", "?other=1"] {
        let (s, e) = t.get(&format!("/missions/{id}/tracks{q}")).await;
        assert_eq!(s, 400, "{q}: {e}");
    }
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_lists_exactly_the_routes_that_exist() {
    let mut fake = fake_fleet::start(3, HOME, 100.0, true);
    let t = TestApp::start(config("openapi"), &mut fake).await;
    let (s, doc) = t.get("/openapi.json").await;
    assert_eq!(s, 200);
    assert!(
        doc["openapi"].as_str().unwrap().starts_with("3.1"),
        "{}",
        doc["openapi"]
    );
    let mut documented = BTreeSet::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for m in ["get", "post", "put", "delete", "patch"] {
            if item.get(m).is_some() {
                documented.insert((m.to_string(), path.clone()));
            }
        }
    }
    let listed: BTreeSet<(String, String)> = skimmer_server::api::ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(documented, listed);
    // every documented operation is routed (not the router's 404 / 405)
    for (m, p) in &documented {
        if p.ends_with("/telemetry") {
            continue; // needs an upgrade; covered by the WebSocket tests
        }
        let url = format!(
            "http://{}{}",
            t.base
                .trim_start_matches("http://")
                .split('/')
                .next()
                .unwrap(),
            p.replace("{id}", "1")
        );
        let r = match m.as_str() {
            "get" => t.http.get(&url),
            "put" => t.http.put(&url),
            _ => t.http.post(&url),
        }
        .send()
        .await
        .unwrap();
        let status = r.status().as_u16();
        let body = r.text().await.unwrap();
        assert_ne!(status, 405, "{m} {p}");
        assert!(!body.contains("no such route"), "{m} {p}: {body}");
    }
    t.stop().await;
}

/// Every rule of the bodies and queries that JSON Schema can state is in the served document, so
/// a schema-valid request is one the server takes, but for the rules no schema can state
/// (scripts/schemathesis.toml lists them); next to each, a request the server rejects for it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_states_the_rules_the_server_enforces() {
    let mut fake = fake_fleet::start(3, HOME, 100.0, true);
    let t = TestApp::start(config("openapi-rules"), &mut fake).await;
    let (_, doc) = t.get("/openapi.json").await;
    let s = &doc["components"]["schemas"];
    let ids = json!(["r1", "r2", "r3"]);
    let max = skimmer_server::plan::validate::MAX_COORD_M;
    // the document says it ...
    assert_eq!(s["MissionRequest"]["properties"]["fleet"]["minItems"], 1);
    let by_id = s["FleetEntry"]["oneOf"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["type"] == "string")
        .unwrap();
    assert_eq!(by_id["enum"], ids);
    assert_eq!(s["RobotSpec"]["properties"]["id"]["enum"], ids);
    for f in ["capacity_kg", "intake_width_m", "v_d"] {
        assert_eq!(
            s["RobotSpec"]["properties"][f]["exclusiveMinimum"], 0,
            "{f}"
        );
    }
    for f in ["l_min_m", "l_max_m"] {
        assert_eq!(
            s["PlannerParams"]["properties"][f]["exclusiveMinimum"], 0,
            "{f}"
        );
    }
    assert_eq!(
        s["Point"]["items"]["minimum"].as_f64(),
        Some(-max),
        "{}",
        s["Point"]
    );
    assert_eq!(s["Point"]["items"]["maximum"].as_f64(), Some(max));
    assert_eq!(
        (&s["Point"]["minItems"], &s["Point"]["maxItems"]),
        (&json!(2), &json!(2))
    );
    assert_eq!(
        s["TrashMap"]["properties"]["mothership"]["$ref"],
        "#/components/schemas/Point"
    );
    assert_eq!(s["Ring"]["minItems"], 3);
    assert_eq!(
        s["Region"]["properties"]["polygon"]["$ref"],
        "#/components/schemas/Ring"
    );
    assert_eq!(
        s["Region"]["properties"]["holes"]["items"]["$ref"],
        "#/components/schemas/Ring"
    );
    assert_eq!(s["Region"]["properties"]["density_kg_per_m2"]["minimum"], 0);
    assert_eq!(
        s["TrashMap"]["required"],
        json!(["frame", "mothership", "regions"])
    );
    assert_eq!(
        s["Region"]["required"],
        json!(["polygon", "density_kg_per_m2"])
    );
    let query = |path: &str, method: &str, name: &str| {
        doc["paths"][path][method]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()["schema"]
            .clone()
    };
    let hz = query("/api/v1/telemetry", "get", "hz");
    let max_hz = skimmer_server::api::telemetry::MAX_HZ;
    assert_eq!(
        (&hz["minimum"], &hz["maximum"]),
        (&json!(1), &json!(max_hz))
    );
    let robots = query("/api/v1/telemetry", "get", "robots");
    assert_eq!(robots["pattern"], "^(r1|r2|r3)(,(r1|r2|r3))*$");
    assert_eq!(robots["minLength"], 1);
    for op in ["pause", "resume", "return"] {
        let id = query(&format!("/api/v1/robots/{{id}}/{op}"), "post", "id");
        assert_eq!(id["enum"], ids, "{op}");
    }
    assert_eq!(query("/api/v1/robots/{id}", "get", "id")["enum"], ids);
    // ... and the server enforces it
    let with = |f: &dyn Fn(&mut Value)| {
        let mut b = mission_body();
        f(&mut b);
        b
    };
    for (what, body) in [
        ("empty fleet", with(&|b| b["fleet"] = json!([]))),
        ("unknown id", with(&|b| b["fleet"] = json!(["r4"]))),
        (
            "unknown spec",
            with(&|b| b["fleet"] = json!([{"id": "r4"}])),
        ),
        (
            "zero speed",
            with(&|b| b["fleet"] = json!([{"id": "r1", "v_d": 0}])),
        ),
        ("zero l_max", with(&|b| b["params"] = json!({"l_max_m": 0}))),
        (
            "far point",
            with(&|b| b["map"]["mothership"] = json!([2e8, 0])),
        ),
        (
            "two-point ring",
            with(&|b| b["map"]["regions"][0]["polygon"] = json!([[0, 0], [1, 1]])),
        ),
    ] {
        let (st, e) = t.post("/plan", &body).await;
        assert_eq!(st, 422, "{what}: {e}");
    }
    for q in ["?robots=", "?robots=r1,", "?robots=r4", "?hz=0", "?hz=101"] {
        match tokio_tungstenite::connect_async(t.ws(q)).await {
            Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
                assert_eq!(r.status().as_u16(), 400, "{q}");
            }
            other => panic!("{q}: {:?}", other.map(|_| ())),
        }
    }
    // the sea state: each field's range is in the document, and the server takes its bounds
    // and refuses just past them (the rules across fields are in the descriptions: the tide's
    // period and the gusts' time constant are given where they must be positive); past a cap
    // on a sum, the error names the speed
    let sea = [
        (
            "Current",
            "current",
            "speed_mps",
            Some(3.0),
            "current.speed_mps",
        ),
        (
            "Current",
            "current",
            "tidal_amplitude_mps",
            Some(3.0),
            "current.speed_mps",
        ),
        ("Current", "current", "tidal_period_s", None, ""),
        ("Wind", "wind", "speed_mps", Some(40.0), "wind.speed_mps"),
        (
            "Wind",
            "wind",
            "gust_std_mps",
            Some(40.0 / 3.0),
            "wind.speed_mps",
        ),
        ("Wind", "wind", "gust_tau_s", None, ""),
        ("Environment", "", "leeway", Some(0.1), "leeway"),
    ];
    assert_eq!(
        s["Environment"]["additionalProperties"], false,
        "{}",
        s["Environment"]
    );
    assert!(
        s["Environment"]["required"].is_null(),
        "every field has a default"
    );
    let seed = &s["Wind"]["properties"]["seed"];
    assert_eq!(
        (&seed["minimum"], &seed["maximum"]),
        (&json!(0), &json!(u64::MAX)),
        "{seed}"
    );
    for (schema, _, f, max, _) in sea {
        let p = &s[schema]["properties"][f];
        assert_eq!(p["minimum"], 0, "{schema}.{f}: {p}");
        assert_eq!(p["maximum"].as_f64(), max, "{schema}.{f}: {p}");
    }
    for schema in ["Current", "Wind"] {
        let d = s[schema]["description"].as_str().unwrap_or_default();
        assert!(d.contains("≤") && d.contains("> 0 when"), "{schema}: {d}");
    }
    let body = |obj: &str, f: &str, v: f64| {
        let mut b = json!({"current": {"tidal_period_s": 1.0}, "wind": {"gust_tau_s": 1.0}});
        if obj.is_empty() {
            b[f] = json!(v);
        } else {
            b[obj][f] = json!(v);
        }
        b
    };
    for (_, obj, f, max, over) in sea {
        let name = if obj.is_empty() {
            f.to_string()
        } else {
            format!("{obj}.{f}")
        };
        let (st, e) = put(&t, Some(TOKEN), &body(obj, f, max.unwrap_or(1e6))).await;
        assert_eq!(st, 200, "{name} at its bound: {e}");
        let mut bad = vec![(-1e-3, name.as_str())];
        if let Some(m) = max {
            bad.push((m + 1e-3, over));
        }
        for (v, named) in bad {
            let (st, e) = put(&t, Some(TOKEN), &body(obj, f, v)).await;
            assert_eq!(
                (st, &e["error"]["code"]),
                (422, &json!("invalid_input")),
                "{name} {v}"
            );
            let m = e["error"]["message"].as_str().unwrap();
            assert!(m.starts_with(&format!("{named}: ")), "{name} {v}: {m}");
        }
    }
    let (st, e) = put(&t, Some(TOKEN), &json!({"wind": {"seed": u64::MAX}})).await;
    assert_eq!(st, 200, "{e}");
    let (st, e) = put(&t, Some(TOKEN), &json!({"wind": {"seed": -1}})).await;
    assert_eq!(
        (st, &e["error"]["code"]),
        (422, &json!("invalid_body")),
        "{e}"
    );
    t.stop().await;
}

/// `PUT /environment` with `body` and, if given, the bearer token.
async fn put(t: &TestApp, token: Option<&str>, body: &Value) -> (u16, Value) {
    let body = body.to_string().into_bytes();
    t.request(reqwest::Method::PUT, "/environment", token, body)
        .await
}

/// The sea states the fake fleet was given, once it has taken in at least `n` (at most 5 s).
async fn sea_sent(fake: &fake_fleet::Fake, n: usize) -> Vec<Environment> {
    let start = Instant::now();
    loop {
        let sent = fake.sea_commands.lock().unwrap().clone();
        if sent.len() >= n || start.elapsed() > Duration::from_secs(5) {
            return sent;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_sea_state_is_read_by_anyone_and_changed_only_with_the_token() {
    let mut fake = fake_fleet::start(2, HOME, 100.0, true);
    let mut c = config("environment");
    // as `mothership --current 0.3@60 --wind 6@200` starts it
    c.environment =
        Environment::from_flags(Some((0.3, 60.0)), None, Some((6.0, 200.0)), None, 1, 0.03)
            .unwrap();
    let at_start = c.environment;
    let t = TestApp::start(c, &mut fake).await;
    let start = json!({
        "current": {"speed_mps": 0.3, "to_deg": 60.0, "tidal_amplitude_mps": 0.0,
            "tidal_period_s": 0.0},
        "wind": {"speed_mps": 6.0, "from_deg": 200.0, "gust_std_mps": 0.0, "gust_tau_s": 0.0,
            "seed": 1},
        "leeway": 0.03
    });
    let (s, env) = t.get("/environment").await;
    assert_eq!((s, &env), (200, &start));
    // the fleet was put in it as the app started (the fake takes it in on its own task)
    assert_eq!(sea_sent(&fake, 1).await, vec![at_start]);

    let east = json!({"current": {"speed_mps": 0.5, "to_deg": 90}});
    // without the token, or with a wrong one: 401, nothing changed, nothing sent
    for token in [None, Some("wrong")] {
        let (s, e) = put(&t, token, &east).await;
        assert_eq!(
            (s, &e["error"]["code"]),
            (401, &json!("unauthorized")),
            "{e}"
        );
    }
    // out of range, alone or across fields, or of the wrong shape: 422 naming the field
    for (body, code, field) in [
        (
            json!({"current": {"speed_mps": -1}}),
            "invalid_input",
            "current.speed_mps",
        ),
        (
            json!({"current": {"speed_mps": 2.5, "tidal_amplitude_mps": 1, "tidal_period_s": 600}}),
            "invalid_input",
            "current.speed_mps",
        ),
        (
            json!({"current": {"tidal_amplitude_mps": 0.2}}),
            "invalid_input",
            "current.tidal_period_s",
        ),
        (
            json!({"wind": {"speed_mps": 30, "gust_std_mps": 4, "gust_tau_s": 3}}),
            "invalid_input",
            "wind.speed_mps",
        ),
        (
            json!({"wind": {"gust_std_mps": 1}}),
            "invalid_input",
            "wind.gust_tau_s",
        ),
        (json!({"leeway": 0.5}), "invalid_input", "leeway"),
        (json!({"current": {"speed": 1}}), "invalid_body", "current"),
        (json!({"tide": {}}), "invalid_body", "tide"),
        (
            json!({"wind": {"speed_mps": "6"}}),
            "invalid_body",
            "wind.speed_mps",
        ),
        // an array of the fields, which serde's structs would take (schemathesis: `[]` set
        // the calm sea)
        (json!([]), "invalid_body", "expected an object"),
        (json!({"current": [0.5, 90]}), "invalid_body", "current"),
        (json!({"wind": []}), "invalid_body", "wind"),
    ] {
        let (s, e) = put(&t, Some(TOKEN), &body).await;
        assert_eq!((s, &e["error"]["code"]), (422, &json!(code)), "{body}: {e}");
        let m = e["error"]["message"].as_str().unwrap();
        assert!(m.contains(field), "{body}: {m}");
    }
    let (_, env) = t.get("/environment").await;
    assert_eq!(env, start, "unchanged");
    assert_eq!(fake.sea_commands.lock().unwrap().len(), 1, "nothing sent");

    // a good one: fields left out take their defaults (calm, the default leeway)
    let (s, set) = put(&t, Some(TOKEN), &east).await;
    assert_eq!(s, 200, "{set}");
    let want = json!({
        "current": {"speed_mps": 0.5, "to_deg": 90.0, "tidal_amplitude_mps": 0.0,
            "tidal_period_s": 0.0},
        "wind": {"speed_mps": 0.0, "from_deg": 0.0, "gust_std_mps": 0.0, "gust_tau_s": 0.0,
            "seed": 0},
        "leeway": 0.03
    });
    assert_eq!(set, want);
    let (_, env) = t.get("/environment").await;
    assert_eq!(env, want);
    // the fleet was given it (once): a real one sends each worker a SetEnvironment
    let sent = sea_sent(&fake, 2).await;
    assert_eq!(sent.len(), 2, "{sent:?}");
    assert_eq!(serde_json::to_value(sent[1]).unwrap(), want);
    // the same again: 200, and nothing to send
    let (s, _) = put(&t, Some(TOKEN), &east).await;
    assert_eq!(s, 200);
    // the robots' estimates of the current (the fake's robots know it exactly)
    let start = Instant::now();
    loop {
        let (_, r) = t.get("/robots/r1").await;
        let est = &r["state"]["current_estimate"];
        if est["east_mps"] == json!(0.5) {
            assert!(est["north_mps"].as_f64().unwrap().abs() < 1e-12, "{est}");
            assert!(
                (est["speed_mps"].as_f64().unwrap() - 0.5).abs() < 1e-12,
                "{est}"
            );
            assert!(
                (est["to_deg"].as_f64().unwrap() - 90.0).abs() < 1e-9,
                "{est}"
            );
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "{r:#}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(fake.sea_commands.lock().unwrap().len(), 2);
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn missions_survive_a_restart_and_finish() {
    let db = tmp_db("restart");
    let mut c = AppConfig::new(TOKEN, &db);
    c.mission.dispatch_grace = Duration::from_millis(500);
    // 1: robots fly slowly; stop the app while a run is in flight
    let mut fake = fake_fleet::start(3, HOME, 10.0, true);
    let t = TestApp::start(c.clone(), &mut fake).await;
    let (s, m) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201);
    let id = m["id"].as_u64().unwrap();
    let m = wait_status(&t, id, "running", Duration::from_secs(10)).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    t.stop().await;
    drop(fake);
    // a second mission accepted by an app whose robots never come up: queued only
    let mut fake = fake_fleet::start(3, HOME, 10.0, false);
    let t = TestApp::start(c.clone(), &mut fake).await;
    let (s, m2) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201);
    let id2 = m2["id"].as_u64().unwrap();
    assert_ne!(id, id2);
    let (_, got) = t.get(&format!("/missions/{id}")).await;
    assert_eq!(got["status"], "running", "{got:#}");
    t.stop().await;
    drop(fake);
    // 3: fresh robots, same database: both missions finish
    let mut fake = fake_fleet::start(3, HOME, 100.0, true);
    let t = TestApp::start(c, &mut fake).await;
    let d1 = wait_status(&t, id, "done", Duration::from_secs(30)).await;
    let d2 = wait_status(&t, id2, "done", Duration::from_secs(30)).await;
    for d in [&d1, &d2] {
        let planned = d["planned_trash_kg"].as_f64().unwrap();
        let got = d["trash_collected_kg"].as_f64().unwrap();
        assert!(
            got >= 0.95 * planned && got <= 1.05 * planned,
            "{got} of {planned}: {d:#}"
        );
    }
    let lost = d1["runs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["status"] == "lost")
        .count();
    eprintln!(
        "before restart: {}; after: {lost} runs taken back",
        m["status"]
    );
    assert!(lost >= 1, "{d1:#}");
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lost_robots_remainder_is_swept_and_counted_once() {
    let mut fake = fake_fleet::start(1, HOME, 20.0, true);
    let t = TestApp::start(config("lost"), &mut fake).await;
    let (s, m) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201);
    let id = m["id"].as_u64().unwrap();
    // wait until r1 is sweeping, then kill it
    let start = Instant::now();
    loop {
        let (_, r) = t.get("/robots/r1").await;
        if r["state"]["mode"] == "sweeping" && r["state"]["waypoint_index"].as_u64() >= Some(3) {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "{r:#}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    fake.ctl.send(Ctl::Lose("r1".into())).unwrap();
    let d = wait_status(&t, id, "done", Duration::from_secs(30)).await;
    let runs = d["runs"].as_array().unwrap();
    assert!(runs.iter().any(|r| r["status"] == "lost"), "{d:#}");
    assert!(
        runs.iter()
            .any(|r| r["parent_run"].is_u64() && r["status"] == "finished"),
        "{d:#}"
    );
    let planned = d["planned_trash_kg"].as_f64().unwrap();
    let got = d["trash_collected_kg"].as_f64().unwrap();
    assert!(
        got >= 0.95 * planned && got <= 1.05 * planned,
        "{got} of {planned}"
    );
    assert!(d["covered_fraction"].as_f64().unwrap() >= 0.9, "{d:#}");
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_drops_runs_and_sends_robots_home() {
    let mut fake = fake_fleet::start(3, HOME, 5.0, true);
    let t = TestApp::start(config("cancel"), &mut fake).await;
    let (_, m) = t.post("/missions", &mission_body()).await;
    let id = m["id"].as_u64().unwrap();
    wait_status(&t, id, "running", Duration::from_secs(10)).await;
    let (s, c) = t.post(&format!("/missions/{id}/cancel"), &json!({})).await;
    assert_eq!(s, 200, "{c}");
    assert_eq!(c["status"], "cancelled");
    let (s, e) = t.post(&format!("/missions/{id}/cancel"), &json!({})).await;
    assert_eq!((s, e["error"]["code"].as_str()), (409, Some("conflict")));
    let start = Instant::now();
    loop {
        let (_, rs) = t.get("/robots").await;
        if rs
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["state"]["mode"] == "idle")
        {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "{rs:#}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (_, d) = t.get(&format!("/missions/{id}")).await;
    assert!(
        d["runs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["status"] == "cancelled" || r["status"] == "finished"),
        "{d:#}"
    );
    t.stop().await;
}

async fn count_frames(url: &str, for_: Duration) -> (usize, Vec<Value>) {
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let end = Instant::now() + for_;
    let mut frames = vec![];
    while let Ok(Some(Ok(msg))) = tokio::time::timeout_at(end.into(), ws.next()).await {
        if let Message::Text(t) = msg {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["type"] == "state" {
                frames.push(v);
            }
        }
    }
    (frames.len(), frames)
}

/// The telemetry query `q` is a 400 before the WebSocket upgrade.
async fn assert_refused_before_upgrade(t: &TestApp, q: &str) {
    match tokio_tungstenite::connect_async(t.ws(q)).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
            assert_eq!(r.status().as_u16(), 400, "{q}");
        }
        other => panic!("{q}: {:?}", other.map(|_| ())),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websocket_rate_filter_and_bad_queries() {
    let mut fake = fake_fleet::start(3, HOME, 100.0, true);
    let t = TestApp::start(config("ws"), &mut fake).await;
    for q in [
        "?hz=0",
        "?hz=101",
        "?hz=abc",
        "?hz=2.5",
        "?robots=r9",
        "?robots=",
        "?colour=red",
        "?hz=5&hz=6",
    ] {
        assert_refused_before_upgrade(&t, q).await;
    }
    // a plain GET (no upgrade) is a 400 JSON error, not a panic
    let (s, e) = t.get("/telemetry").await;
    assert_eq!(s, 400, "{e}");
    let (n10, _) = count_frames(&t.ws("?hz=10"), Duration::from_secs(2)).await;
    // the upper bound is the rate limit; the lower one leaves room for a loaded machine
    assert!((8..=24).contains(&n10), "{n10} frames in 2 s at 10 Hz");
    let (n50, frames) = count_frames(&t.ws("?hz=50&robots=r2,r3"), Duration::from_secs(1)).await;
    assert!((20..=60).contains(&n50), "{n50} frames in 1 s at 50 Hz");
    for f in frames {
        let ids: Vec<&str> = f["robots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["robot_id"].as_str().unwrap())
            .collect();
        assert_eq!(ids, ["r2", "r3"]);
    }
    eprintln!("10 Hz: {n10} frames in 2 s; 50 Hz filtered: {n50} in 1 s");
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn binary_and_field_picked_state_frames_carry_what_json_does() {
    let mut fake = fake_fleet::start(3, HOME, 1.0, true);
    let t = TestApp::start(config("binframe"), &mut fake).await;
    for q in [
        "?format=cbor",
        "?fields=x,speed",
        "?fields=",
        "?format=binary&format=json",
    ] {
        assert_refused_before_upgrade(&t, q).await;
    }
    // JSON with fields: the id and those fields only
    let (_, frames) =
        count_frames(&t.ws("?fields=x,mode,drift_m"), Duration::from_millis(500)).await;
    let r = &frames.last().unwrap()["robots"][0];
    let mut keys: Vec<&str> = r.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(keys, ["drift_m", "mode", "robot_id", "x"], "{r}");

    // binary: one binary message per state frame, events stay JSON text; the robots and their
    // positions are the JSON frame's
    let (mut ws, _) = tokio_tungstenite::connect_async(t.ws("?format=binary&fields=x,y,mode"))
        .await
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let bin = loop {
        assert!(Instant::now() < deadline, "no binary frame in 5 s");
        match tokio::time::timeout(Duration::from_secs(2), ws.next()).await {
            Ok(Some(Ok(Message::Binary(b)))) => break b,
            Ok(Some(Ok(Message::Text(txt)))) => {
                let f: Value = serde_json::from_str(&txt).unwrap();
                assert_eq!(f["type"], "event", "{f}");
            }
            other => panic!("{other:?}"),
        }
    };
    let (_, json) = count_frames(&t.ws("?fields=x,y"), Duration::from_millis(300)).await;
    assert_eq!(&bin[0..4], b"SKTS");
    assert_eq!(u16::from_le_bytes([bin[4], bin[5]]), 1);
    let cols = u16::from_le_bytes([bin[6], bin[7]]) as usize;
    let n = u32::from_le_bytes(bin[8..12].try_into().unwrap()) as usize;
    assert_eq!(n, 3);
    // health is not asked for: mode (u8), x, y (f64), then the id
    assert_eq!(&bin[32..32 + cols], [2, 3, 4, 31]);
    let x0 = 40 + 8; // after the header, the codes (8) and the mode column (3 bytes, padded to 8)
    let xs: Vec<f64> = (0..n)
        .map(|k| f64::from_le_bytes(bin[x0 + 8 * k..x0 + 8 * k + 8].try_into().unwrap()))
        .collect();
    let mut ids = vec![];
    let mut o = x0 + 2 * 8 * n; // past x and y (each 24 bytes, a multiple of 8)
    for _ in 0..n {
        let len = u16::from_le_bytes([bin[o], bin[o + 1]]) as usize;
        ids.push(String::from_utf8(bin[o + 2..o + 2 + len].to_vec()).unwrap());
        o += 2 + len;
    }
    assert_eq!(ids, ["r1", "r2", "r3"]);
    // the fake fleet's robots stand still at their start (speed 1 m/s, no mission)
    let jx: Vec<f64> = json.last().unwrap()["robots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["x"].as_f64().unwrap())
        .collect();
    assert_eq!(xs, jx);
    eprintln!("binary frame of 3 robots (x, y, mode): {} bytes", bin.len());
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_client_skips_frames_never_blocks_others_and_is_closed() {
    // 300 robots make frames of ~200 kB: a client that does not read fills its buffers quickly
    let mut fake = fake_fleet::start(300, HOME, 100.0, true);
    let mut c = config("slow");
    c.ws_send_timeout = Duration::from_secs(1);
    let t = TestApp::start(c, &mut fake).await;
    let (slow, _) = tokio_tungstenite::connect_async(t.ws("?hz=100"))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let (n, _) = count_frames(&t.ws("?hz=20"), Duration::from_secs(2)).await;
    // a blocked client would get next to nothing; on a loaded 2-core machine in a debug build
    // the 300-robot frames themselves cost time, so ask for half the nominal 40
    assert!(n >= 20, "the reading client got {n} frames in 2 s at 20 Hz");
    let start = Instant::now();
    while metric(&t, "skimmer_ws_clients_stalled_total").await < 1.0 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the stalled client was not closed"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    eprintln!(
        "reading client: {n} frames in 2 s; stalled client closed after {:?} more",
        start.elapsed()
    );
    drop(slow);
    t.stop().await;
}

/// serde's derived structs also take an array of their fields in order; the document says
/// objects (schemathesis found `"params": []` accepted).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arrays_where_objects_belong_are_refused() {
    let mut fake = fake_fleet::start(2, HOME, 100.0, true);
    let t = TestApp::start(config("arrays"), &mut fake).await;
    let map = json!({"frame": "local", "mothership": [0.0, 0.0], "regions": []});
    for (body, what) in [
        (
            json!({"map": map, "params": []}),
            "params: expected an object, not an array",
        ),
        (
            json!({"map": [], "fleet": ["r1"]}),
            "map: expected an object",
        ),
        (json!({"map": map, "fleet": [["r1"]]}), "fleet[0]"),
    ] {
        let (s, e) = t.post("/missions", &body).await;
        assert_eq!(s, 422, "{body}: {e}");
        let m = e["error"]["message"].as_str().unwrap();
        assert!(m.contains(what), "{body}: {m}");
    }
    for body in [
        json!({"map": map, "params": {}}),
        json!({"map": map, "params": null}),
        json!({"map": map, "fleet": [{"id": "r1"}]}),
    ] {
        let (s, e) = t.post("/missions", &body).await;
        assert_eq!(s, 201, "{body}: {e}");
    }
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plans_past_the_cap_get_503_busy_with_retry_after() {
    let mut fake = fake_fleet::start(2, HOME, 100.0, true);
    let mut c = config("busy");
    c.max_concurrent_plans = 1;
    let t = TestApp::start(c, &mut fake).await;
    let busy = |r: &reqwest::Response| {
        r.headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
    };
    // the one slot taken (a plan in progress): both planning routes are busy, nothing is stored
    let slots = t.app.as_ref().unwrap().state.plan_slots.clone();
    let held = slots.clone().try_acquire_owned().unwrap();
    for (route, token) in [("/plan", None), ("/missions", Some(TOKEN))] {
        let mut rq = t.http.post(t.url(route)).json(&mission_body());
        if let Some(tk) = token {
            rq = rq.bearer_auth(tk);
        }
        let r = rq.send().await.unwrap();
        assert_eq!(r.status().as_u16(), 503, "{route}");
        assert_eq!(busy(&r).as_deref(), Some("1"), "{route}");
        let e: Value = r.json().await.unwrap();
        assert_eq!(e["error"]["code"], "busy", "{e}");
    }
    assert_eq!(t.get("/missions").await.1, json!([]));
    drop(held);
    let (s, p) = t
        .post_raw("/plan", None, mission_body().to_string().into_bytes())
        .await;
    assert_eq!(s, 200, "{p}");
    assert_eq!(slots.available_permits(), 1, "the slot is given back");

    // K + 1 = 2 slow plans (a jagged 3 000-vertex outline: about 1 s in a debug build): the
    // second, sent while the first holds the slot, is refused at once; the first is planned
    let mut rng = skimmer_server::plan::scenes::Rng(7);
    let star = skimmer_server::plan::scenes::star(&mut rng, [0.0, 0.0], 3000, 165.0, 300.0);
    let slow = json!({"map": {"frame": "local", "mothership": [-350, 0],
        "regions": [{"polygon": star, "density_kg_per_m2": 0.05}]}});
    let send = || t.http.post(t.url("/plan")).json(&slow).send();
    let t0 = Instant::now();
    let first = tokio::spawn(send());
    while slots.available_permits() > 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the first plan never started"
        );
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let second = send().await.unwrap();
    assert_eq!(second.status().as_u16(), 503);
    assert_eq!(busy(&second).as_deref(), Some("1"));
    let refused_after = t0.elapsed();
    let first = first.await.unwrap().unwrap();
    assert_eq!(first.status().as_u16(), 200);
    eprintln!(
        "FIGURE busy answer after {refused_after:?}, the slow plan after {:?}",
        t0.elapsed()
    );
    assert_eq!(slots.available_permits(), 1);
    t.stop().await;
}

/// A raw TCP connection that has sent `bytes`.
async fn raw(addr: std::net::SocketAddr, bytes: &[u8]) -> tokio::net::TcpStream {
    use tokio::io::AsyncWriteExt;
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(bytes).await.unwrap();
    s
}

/// Reads until the server closes the connection (EOF or reset) or `limit` passes: what it
/// sent, or `None` if the connection was still open.
async fn closed_within(mut s: tokio::net::TcpStream, limit: Duration) -> Option<Vec<u8>> {
    use tokio::io::AsyncReadExt;
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + limit;
    loop {
        match tokio::time::timeout_at(deadline, s.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0) | Err(_)) => return Some(got),
            Ok(Ok(n)) => got.extend_from_slice(&buf[..n]),
        }
    }
}

/// One GET on a raw keep-alive connection: the status line's code, within 5 s.
async fn raw_get(s: &mut tokio::net::TcpStream, path: &str) -> Option<u16> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let req = format!("GET {path} HTTP/1.1\r\nhost: x\r\n\r\n");
    s.write_all(req.as_bytes()).await.ok()?;
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    // the head, then Content-Length bytes of body
    loop {
        let n = tokio::time::timeout_at(deadline, s.read(&mut buf))
            .await
            .ok()?
            .ok()?;
        if n == 0 {
            return None;
        }
        got.extend_from_slice(&buf[..n]);
        let text = String::from_utf8_lossy(&got);
        if let Some(end) = text.find("\r\n\r\n") {
            let len: usize = text[..end]
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    k.eq_ignore_ascii_case("content-length")
                        .then(|| v.trim().parse().ok())?
                })
                .unwrap_or(0);
            if got.len() >= end + 4 + len {
                return text.get(9..12)?.parse().ok();
            }
        }
    }
}

fn slow_limits() -> skimmer_server::http::HttpLimits {
    skimmer_server::http::HttpLimits {
        header_read_timeout: Duration::from_millis(1500),
        body_read_timeout: Duration::from_millis(1000),
        idle_timeout: Duration::from_millis(1000),
        max_connections: 64,
        max_ws_clients: 64,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_clients_are_closed_within_the_timeouts() {
    let mut fake = fake_fleet::start(3, HOME, 30.0, true);
    let mut c = config("slowloris");
    c.http = slow_limits();
    let t = TestApp::start(c, &mut fake).await;
    let t0 = Instant::now();
    // 20 request heads promising 100 kB and sending nothing of it, on an open and a token route
    let mut promised = Vec::new();
    for i in 0..20 {
        let head = if i % 2 == 0 {
            "POST /api/v1/plan HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\n\
             content-length: 100000\r\n\r\n"
                .to_string()
        } else {
            format!(
                "POST /api/v1/missions HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\n\
                 authorization: Bearer {TOKEN}\r\ncontent-length: 100000\r\n\r\n{{\"map\": "
            )
        };
        promised.push(raw(t.addr, head.as_bytes()).await);
    }
    // 10 half request heads, then nothing
    let mut half = Vec::new();
    for _ in 0..10 {
        half.push(raw(t.addr, b"GET /api/v1/robots HTTP/1.1\r\nhost: x\r\n").await);
    }
    // one head trickled a byte every 200 ms: never idle, never complete
    let mut trickle = raw(t.addr, b"GET /api/v1/robots HTTP/1.1\r\nx-slow: ").await;
    let trickler = tokio::spawn(async move {
        use tokio::io::AsyncWriteExt;
        let start = Instant::now();
        for _ in 0..50 {
            tokio::time::sleep(Duration::from_millis(200)).await;
            if trickle.write_all(b"a").await.is_err() {
                return Some(start.elapsed());
            }
        }
        None
    });
    // the server keeps serving meanwhile
    let (s, _) = t.get("/robots").await;
    assert_eq!(s, 200);

    let limit = Duration::from_secs(6);
    let waits = promised
        .into_iter()
        .map(|s| tokio::spawn(closed_within(s, limit)));
    for (i, w) in waits.enumerate() {
        let got = w.await.unwrap();
        let got = got.unwrap_or_else(|| panic!("promised body {i}: still open after {limit:?}"));
        let text = String::from_utf8_lossy(&got);
        assert!(
            text.starts_with("HTTP/1.1 408"),
            "promised body {i}: {text}"
        );
        assert!(text.contains("request_timeout"), "{text}");
    }
    let promised_closed = t0.elapsed();
    for (i, s) in half.into_iter().enumerate() {
        let got = closed_within(s, limit).await;
        assert!(got.is_some(), "half head {i}: still open after {limit:?}");
    }
    let trickled = trickler.await.unwrap();
    let trickled = trickled.expect("the trickled head was still open after 10 s");
    assert!(
        trickled < Duration::from_secs(6),
        "trickle closed after {trickled:?}"
    );
    assert!(metric(&t, "skimmer_http_body_timeouts_total").await >= 20.0);
    assert!(metric(&t, "skimmer_http_connections_timed_out_total").await >= 11.0);
    eprintln!(
        "FIGURE 20 promised bodies answered 408 and closed {promised_closed:?} after opening \
         (body timeout 1 s); 10 half heads closed (idle 1 s); trickled head closed after \
         {trickled:?} (header timeout 1.5 s)"
    );
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn past_the_connection_limit_new_connections_are_closed_at_once() {
    let mut fake = fake_fleet::start(3, HOME, 30.0, true);
    let mut c = config("connlimit");
    c.http = skimmer_server::http::HttpLimits {
        header_read_timeout: Duration::from_secs(30),
        idle_timeout: Duration::from_secs(30),
        max_connections: 8,
        ..slow_limits()
    };
    let t = TestApp::start(c, &mut fake).await;
    // one served keep-alive connection and 7 silent ones: the limit
    let mut served = raw(t.addr, b"").await;
    assert_eq!(raw_get(&mut served, "/api/v1/robots").await, Some(200));
    let mut silent = Vec::new();
    for _ in 0..7 {
        silent.push(raw(t.addr, b"").await);
    }
    tokio::time::sleep(Duration::from_millis(200)).await; // all accepted
    // past the limit: closed at once (with a 503 when it gets there first)
    for i in 0..5 {
        let start = Instant::now();
        let s = raw(t.addr, b"GET /api/v1/robots HTTP/1.1\r\nhost: x\r\n\r\n").await;
        let got = closed_within(s, Duration::from_secs(2))
            .await
            .unwrap_or_else(|| panic!("connection {i} past the limit still open after 2 s"));
        let text = String::from_utf8_lossy(&got);
        assert!(
            text.is_empty() || text.starts_with("HTTP/1.1 503"),
            "past the limit: {text}"
        );
        eprintln!("past the limit {i}: closed after {:?}", start.elapsed());
    }
    // the existing connection is still served
    assert_eq!(raw_get(&mut served, "/api/v1/robots").await, Some(200));
    // two silent ones leave: new connections are served again
    drop(silent.drain(..2));
    let start = Instant::now();
    loop {
        let mut s = raw(t.addr, b"").await;
        if raw_get(&mut s, "/api/v1/robots").await == Some(200) {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no slot freed 5 s after two clients left"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    drop(silent);
    drop(served);
    // the server frees their slots when it reads their FINs; until then a new connection may
    // still be refused (its request unread, so the close is a reset that can cut the 503 short)
    let start = Instant::now();
    let refused = loop {
        match t.http.get(t.url("/metrics")).send().await {
            Ok(r) if r.status() == 200 => match r.text().await {
                Ok(text) => break text,
                Err(e) => eprintln!("metrics body cut: {e}"),
            },
            Ok(r) => eprintln!("metrics: {}", r.status()),
            Err(e) => eprintln!("metrics: {e}"),
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no slot for /metrics 5 s after every client left"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let refused: f64 = refused
        .lines()
        .find_map(|l| l.strip_prefix("skimmer_http_connections_refused_total"))
        .and_then(|v| v.trim().parse().ok())
        .expect("skimmer_http_connections_refused_total in /metrics");
    assert!(refused >= 5.0, "{refused} connections counted as refused");
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn past_the_websocket_limit_a_client_gets_503_before_the_upgrade() {
    let mut fake = fake_fleet::start(3, HOME, 30.0, true);
    let mut c = config("wslimit");
    c.http.max_ws_clients = 3;
    let t = TestApp::start(c, &mut fake).await;
    let mut clients = Vec::new();
    for _ in 0..3 {
        let (ws, _) = tokio_tungstenite::connect_async(t.ws("?hz=5"))
            .await
            .unwrap();
        clients.push(ws);
    }
    match tokio_tungstenite::connect_async(t.ws("?hz=5")).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
            assert_eq!(r.status().as_u16(), 503);
            assert_eq!(r.headers()["retry-after"], "1");
            let body: Value = serde_json::from_slice(r.body().as_deref().unwrap()).unwrap();
            assert_eq!(body["error"]["code"], "unavailable", "{body}");
        }
        other => panic!("the 4th client: {:?}", other.map(|_| ())),
    }
    assert_eq!(metric(&t, "skimmer_ws_clients_refused_total").await, 1.0);
    // the three still get frames
    for ws in &mut clients {
        let got = tokio::time::timeout(Duration::from_secs(5), ws.next()).await;
        assert!(matches!(got, Ok(Some(Ok(Message::Text(_))))), "{got:?}");
    }
    // one leaves: a new client is served
    let mut gone = clients.pop().unwrap();
    gone.close(None).await.unwrap();
    drop(gone);
    let start = Instant::now();
    loop {
        if let Ok((ws, _)) = tokio_tungstenite::connect_async(t.ws("?hz=5")).await {
            clients.push(ws);
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no WebSocket slot freed 5 s after a client left"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    drop(clients);
    t.stop().await;
}
