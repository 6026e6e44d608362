//! The `sim-worker` command line: its JSON contract and its errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn sim(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-worker"))
        .args(args)
        .output()
        .expect("run sim-worker");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> serde_json::Value {
    let (ok, out, err) = sim(args);
    assert!(ok, "{args:?} failed: {err}");
    serde_json::from_str(&out).expect("valid JSON")
}

fn scenario(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("skimmer-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn step_response_json_contract() {
    let v = json(&["experiment", "step-response", "--json"]);
    assert!(v["settling_time_s"].as_f64().unwrap() < 0.2);
    assert!(v["overshoot_pct"].as_f64().unwrap() < 0.5);
}

#[test]
fn table2_json_contract() {
    let v = json(&["experiment", "table2", "--json"]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 5);
    for (r, l) in rows.iter().zip([0.1, 0.5, 1.0, 1.5, 2.0]) {
        assert_eq!(r["l_min"].as_f64().unwrap(), l);
        for k in ["mae", "sse", "max"] {
            assert!(r[k].as_f64().unwrap() > 0.0, "{k}");
        }
    }
}

#[test]
fn simulate_json_contract() {
    let f = scenario(
        "ok.json",
        r#"{"start": {"x": 0, "y": 0, "theta": 0}, "waypoints": [[10, 0], [10, 5]],
            "algorithm": "improved", "v_d": 2.0, "l_min": 1.0, "l_max": 6.0, "epsilon": 0.0,
            "duration_s": 60}"#,
    );
    let v = json(&["simulate", "--scenario", &f, "--json"]);
    let samples = v["samples"].as_array().unwrap();
    let first = &samples[0];
    for k in [
        "t",
        "x",
        "y",
        "theta",
        "v_x",
        "v_y",
        "omega",
        "l_d",
        "v_ref",
        "omega_ref",
        "u_left",
        "u_right",
        "target",
    ] {
        assert!(first.get(k).is_some(), "sample field {k}");
    }
    // every 5 ms step is sampled
    let dt = samples[1]["t"].as_f64().unwrap() - samples[0]["t"].as_f64().unwrap();
    assert!((dt - 0.005).abs() < 1e-12);
    let arrivals = v["arrivals"].as_array().unwrap();
    assert_eq!(arrivals.len(), 2);
    assert_eq!(arrivals[0]["waypoint"], 1);
    // the effective configuration, defaults included
    let c = &v["config"]["robot"];
    assert_eq!(c["guidance"]["l_max_m"], 6.0);
    assert_eq!(c["vessel"]["m11_kg"], 210.0);
    assert_eq!(c["speed_control"]["error_gain_pct_per_mps"], 400.0);
    assert_eq!(c["control_period_s"], 0.005);
}

#[test]
fn bad_input_gets_a_one_line_error_naming_the_field() {
    let cases = [
        ("missing.json", None, "cannot read scenario"),
        (
            "malformed.json",
            Some(r#"{"waypoints": [[1, 2]"#),
            "waypoints",
        ),
        (
            "nan.json",
            Some(r#"{"waypoints": [[1, NaN]]}"#),
            "waypoints[0][1]",
        ),
        (
            "inf.json",
            Some(r#"{"waypoints": [[1, 2]], "v_d": 1e400}"#),
            "v_d",
        ),
        ("empty.json", Some(r#"{"waypoints": []}"#), "waypoints"),
        (
            "neg.json",
            Some(r#"{"waypoints": [[1, 2]], "l_min": -0.5}"#),
            "l_min",
        ),
        (
            "order.json",
            Some(r#"{"waypoints": [[1, 2]], "l_min": 3, "l_max": 2}"#),
            "l_min",
        ),
        (
            "unknown.json",
            Some(r#"{"waypoints": [[1, 2]], "speed": 3}"#),
            "unknown field `speed`",
        ),
    ];
    for (name, text, needle) in cases {
        let path = match text {
            Some(t) => scenario(name, t),
            None => "/nonexistent/scenario.json".to_string(),
        };
        let (ok, _out, err) = sim(&["simulate", "--scenario", &path]);
        assert!(!ok, "{name} accepted");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
    }
}

#[test]
fn a_bad_current_grid_is_one_line_naming_the_file_and_the_field() {
    let f = scenario(
        "grid.json",
        r#"{"origin_m": [0, 0], "cell_m": -5, "nx": 1, "ny": 1, "east_mps": [0], "north_mps": [0]}"#,
    );
    let (ok, _, err) = sim(&[
        "run",
        "--robot-id",
        "r1",
        "--instance",
        "grid-cli-test",
        "--current-grid",
        &f,
    ]);
    assert!(!ok);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("--current-grid:") && err.contains("current_grid.cell_m: must be positive"),
        "{err}"
    );
}

#[test]
fn bad_vessel_toml_names_the_field() {
    let f = scenario("vessel.toml", "m11_kg = -1.0\n");
    let (ok, _, err) = sim(&["experiment", "step-response", "--vessel", &f]);
    assert!(!ok);
    assert!(err.contains("vessel.m11_kg: must be positive"), "{err}");
    let f = scenario("vessel-nan.toml", "d1 = nan\n");
    let (ok, _, err) = sim(&["experiment", "step-response", "--vessel", &f]);
    assert!(!ok);
    assert!(err.contains("vessel.d1: must be a finite number"), "{err}");
}

#[test]
fn bench_reports_steps_per_second() {
    let v = json(&["bench", "--steps", "1000000", "--json"]);
    assert!(v["steps_per_second"].as_f64().unwrap() > 0.0);
    assert_eq!(v["steps"], 1_000_000);
}

#[test]
fn plots_are_written() {
    let dir = std::env::temp_dir().join(format!("skimmer-plot-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for e in ["fig6", "fig7a", "step-response"] {
        let f = dir.join(format!("{e}.svg"));
        let (ok, _, err) = sim(&["experiment", e, "--plot", f.to_str().unwrap()]);
        assert!(ok, "{e}: {err}");
        let svg = std::fs::read_to_string(&f).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<polyline"), "{e}");
    }
}
