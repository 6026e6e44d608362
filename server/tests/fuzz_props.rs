//! Property fuzzing of the mission request parser and the planner: random JSON, random bytes and
//! random mutations of a good request never panic; what is rejected gets a clean 4xx error with a
//! message, and what is accepted plans without panicking (a clean `PlanError` otherwise).
//! (The HTTP surface is fuzzed by schemathesis: scripts/fuzz-api.sh.)
#![allow(clippy::unwrap_used, clippy::expect_used)]

use axum::response::IntoResponse;
use proptest::prelude::*;
use serde_json::{Value, json};
use skimmer_proto::{Fleet, PlanRequest, PlannerParams, RobotSpec};
use skimmer_server::api::error::parse_json;
use skimmer_server::api::missions::MissionRequest;
use skimmer_server::plan;

fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|i| json!(i)),
        prop_oneof![
            Just(0.0),
            Just(-1.0),
            Just(1e-12),
            Just(1e12),
            Just(f64::MAX),
            Just(-f64::MAX),
            -1e4..1e4f64,
        ]
        .prop_map(|f| json!(f)),
        "[a-z_]{0,12}".prop_map(Value::String),
    ]
}

fn any_json() -> impl Strategy<Value = Value> {
    leaf().prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::btree_map(
                prop_oneof![
                    Just("map".to_string()),
                    Just("fleet".to_string()),
                    Just("params".to_string()),
                    Just("regions".to_string()),
                    Just("polygon".to_string()),
                    Just("mothership".to_string()),
                    "[a-z_]{1,8}"
                ],
                inner,
                0..5
            )
            .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

fn good() -> Value {
    json!({"map": {"frame": "local", "mothership": [0.0, 0.0],
        "regions": [{"polygon": [[10, 10], [30, 10], [30, 20], [10, 20]],
                     "holes": [[[15, 12], [18, 12], [18, 15], [15, 15]]],
                     "density_kg_per_m2": 0.2}]},
        "fleet": [{"id": "r1", "capacity_kg": 40.0}, "r2"],
        "params": {"l_min_m": 1.5, "l_max_m": 8.0}})
}

/// Every leaf and container of `v`, by path, so a mutation can pick one.
fn paths(v: &Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    out.push(at.clone());
    match v {
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(i.to_string());
                paths(x, at, out);
                at.pop();
            }
        }
        Value::Object(m) => {
            for (k, x) in m {
                at.push(k.clone());
                paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn replace(v: &mut Value, path: &[String], with: Value) {
    match path.split_first() {
        None => *v = with,
        Some((k, rest)) => match v {
            Value::Array(a) => {
                if let Ok(i) = k.parse::<usize>()
                    && let Some(x) = a.get_mut(i)
                {
                    replace(x, rest, with);
                }
            }
            Value::Object(m) => {
                if let Some(x) = m.get_mut(k) {
                    replace(x, rest, with);
                }
            }
            _ => {}
        },
    }
}

/// What the mission and plan routes do with a body: parse strictly, load the map, plan.
fn handle(bytes: &[u8]) {
    match parse_json::<MissionRequest>(bytes) {
        Err(e) => {
            let r = e.into_response();
            assert!(r.status().is_client_error(), "{}", r.status());
        }
        Ok(req) => {
            let text = req.map.to_string();
            let Ok(loaded) = plan::load::map_from_str(&text) else {
                return;
            };
            let robots = match req.fleet {
                Some(list) if !list.is_empty() => (1..=list.len())
                    .map(|i| RobotSpec {
                        id: format!("r{i}"),
                        capacity_kg: 40.0,
                        ..RobotSpec::default()
                    })
                    .collect(),
                _ => Fleet::default().robots,
            };
            let pr = PlanRequest {
                map: loaded.map,
                fleet: Fleet { robots },
                params: req.params.unwrap_or_default(),
            };
            match plan::plan(&pr) {
                // an accepted map has finite figures (JSON has no NaN: they would be null)
                Ok(p) => {
                    let t = &p.totals;
                    for v in [
                        t.area_m2,
                        t.trash_kg,
                        t.planned_trash_kg,
                        t.total_length_m,
                        t.makespan_s,
                    ] {
                        assert!(v.is_finite(), "{t:?}");
                    }
                }
                Err(e) => assert!(!e.to_string().is_empty()),
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_json_never_panics(v in any_json()) {
        handle(v.to_string().as_bytes());
        handle(json!({"map": v}).to_string().as_bytes());
    }

    #[test]
    fn random_bytes_never_panic(b in prop::collection::vec(any::<u8>(), 0..256)) {
        handle(&b);
    }

    #[test]
    fn mutated_good_requests_never_panic(pick in any::<prop::sample::Index>(), with in any_json()) {
        let mut v = good();
        let mut all = Vec::new();
        paths(&v, &mut Vec::new(), &mut all);
        let path = pick.get(&all).clone();
        replace(&mut v, &path, with);
        handle(v.to_string().as_bytes());
    }

    #[test]
    fn random_planner_params_give_a_plan_or_a_clean_error(
        l_min in prop_oneof![Just(0.0), Just(-1.0), Just(f64::NAN), Just(f64::INFINITY), 0.0..20.0f64],
        l_max in prop_oneof![Just(0.0), Just(f64::NAN), 0.0..20.0f64],
        cap in prop_oneof![Just(0.0), Just(-5.0), Just(f64::INFINITY), Just(1e-6), 0.1..500.0f64],
        width in prop_oneof![Just(0.0), Just(f64::NAN), Just(1e-3), 0.1..10.0f64],
        v_d in prop_oneof![Just(0.0), Just(-1.0), 0.1..10.0f64],
    ) {
        let loaded = plan::load::map_from_str(&good()["map"].to_string()).unwrap();
        let pr = PlanRequest {
            map: loaded.map,
            fleet: Fleet { robots: vec![RobotSpec { id: "r1".into(), capacity_kg: cap, intake_width_m: width, v_d }] },
            params: PlannerParams { l_min_m: l_min, l_max_m: l_max, ..PlannerParams::default() },
        };
        match plan::plan(&pr) {
            Ok(p) => prop_assert!(p.totals.planned_trash_kg.is_finite()),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}

#[test]
fn coordinates_beyond_1e8_m_are_rejected() {
    for (poly, ms) in [
        (
            json!([[0, 0], [1e300, 0], [1e300, 1e300], [0, 1e300]]),
            json!([0, 0]),
        ),
        (
            json!([[0, 0], [10, 0], [10, 10], [0, 10]]),
            json!([-1.7e308, 0]),
        ),
    ] {
        let m = json!({"frame": "local", "mothership": ms,
            "regions": [{"polygon": poly, "density_kg_per_m2": 0.1}]});
        let loaded = plan::load::map_from_str(&m.to_string()).unwrap();
        let pr = PlanRequest {
            map: loaded.map,
            fleet: Fleet::default(),
            params: PlannerParams::default(),
        };
        let e = plan::plan(&pr).unwrap_err().to_string();
        assert!(e.contains("1e8 m"), "{e}");
    }
}

#[test]
fn a_tiny_hold_is_a_clean_error_not_millions_of_runs() {
    let loaded = plan::load::map_from_str(&good()["map"].to_string()).unwrap();
    let pr = PlanRequest {
        map: loaded.map,
        fleet: Fleet {
            robots: vec![RobotSpec {
                id: "r1".into(),
                capacity_kg: 1e-6,
                ..RobotSpec::default()
            }],
        },
        params: PlannerParams::default(),
    };
    let t = std::time::Instant::now();
    let e = plan::plan(&pr).unwrap_err().to_string();
    assert!(e.contains("runs"), "{e}");
    assert!(t.elapsed().as_secs() < 5);
}

#[test]
fn the_good_request_plans() {
    let b = good().to_string();
    let req = parse_json::<MissionRequest>(b.as_bytes()).unwrap();
    let loaded = plan::load::map_from_str(&req.map.to_string()).unwrap();
    let pr = PlanRequest {
        map: loaded.map,
        fleet: Fleet::default(),
        params: PlannerParams::default(),
    };
    assert!(plan::plan(&pr).unwrap().totals.run_count > 0);
}
