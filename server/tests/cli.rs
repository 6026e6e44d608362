//! The `mothership` binary: the paper's §4.5 example, errors, the missing server.
#![allow(clippy::unwrap_used)]

use std::process::Command;

fn repo(p: &str) -> String {
    format!("{}/../{p}", env!("CARGO_MANIFEST_DIR"))
}

fn mothership(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mothership"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn paper_4_5_example_is_one_run_of_ten_lanes() {
    let out = mothership(&[
        "plan",
        "--map",
        &repo("examples/maps/paper-4.5.json"),
        "--fleet",
        &repo("examples/fleets/one-robot.json"),
        "--json",
        // the paper's layout: lanes exactly one intake apart, ending at the region's edge
        "--lane-overlap",
        "0",
        "--lane-extension",
        "0",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan: skimmer_proto::Plan = serde_json::from_slice(&out.stdout).unwrap();
    let runs = &plan.robots[0].runs;
    assert_eq!(runs.len(), 1);
    let run = &runs[0];
    // lanes along the 70 m side (fewest turns), first from the corner nearest the mothership
    assert_eq!(run.lane_count, 10);
    assert_eq!(run.waypoints[0], [-40.0, 0.0]);
    assert_eq!(run.waypoints[1], [-40.0, 11.0]);
    assert_eq!(run.waypoints[2], [30.0, 11.0]);
    assert!((run.trash_kg - 70.0).abs() < 1e-9);
    assert_eq!(plan.totals.covered_fraction, 1.0);
}

#[test]
fn bad_input_is_one_line_and_non_zero() {
    let dir = std::env::temp_dir().join(format!("mothership-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.json");
    std::fs::write(&f, r#"{"frame": "local", "mothership": [0, 0], "regions": [{"polygon": [[0,0],[1,1],[1,0],[0,1]], "density_kg_per_m2": 1}]}"#).unwrap();
    let out = mothership(&["plan", "--map", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("regions[0]: is self-intersecting"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_subcommand_is_the_server_and_its_bad_options_fail_before_it_starts() {
    // (the server itself is started by the end-to-end tests; a bad option must stop it before it
    // binds a port or spawns a worker)
    let out = mothership(&["--port", "0", "--time-scale", "inf"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--time-scale: must be a finite number"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&out.stdout).is_empty());
    // the plan cap is at least 1
    let out = mothership(&["--port", "0", "--max-concurrent-plans", "0"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--max-concurrent-plans"), "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).is_empty());
}

#[test]
fn the_sea_state_flags_are_documented_and_out_of_range_is_one_line_naming_the_field() {
    let help = mothership(&["--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    for want in [
        "--current <SPEED_MPS@TO_DEG>",
        "--tide <AMPLITUDE_MPS@PERIOD_S>",
        "--wind <SPEED_MPS@FROM_DEG>",
        "--gusts <STD_MPS@TAU_S>",
        "--wind-seed <N>",
        "--leeway <FRACTION>",
        "where it flows TO",
        "where it comes FROM",
        "clockwise from north",
    ] {
        assert!(help.contains(want), "{want}: {help}");
    }
    // (before it binds a port or spawns a worker)
    let out = mothership(&["--port", "0", "--current", "4@90"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("--current: environment.current.speed_mps: with the tide must not exceed 3"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&out.stdout).is_empty());
    // a grid file that does not hold: one line naming the file and the field
    let dir = std::env::temp_dir().join(format!("skimmer-grid-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("grid.json");
    std::fs::write(
        &bad,
        r#"{"origin_m": [0, 0], "cell_m": 50, "nx": 2, "ny": 2, "east_mps": [0, 0, 0], "north_mps": [0, 0, 0, 0]}"#,
    )
    .unwrap();
    let out = mothership(&["--port", "0", "--current-grid", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("--current-grid:") && err.contains("current_grid.east_mps: has 3 values"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn backup_copies_a_database_checks_it_and_never_overwrites() {
    let dir = std::env::temp_dir().join(format!("skimmer-cli-backup-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let db = dir.join("m.db");
    let c = skimmer_server::store::open_connection(&db).unwrap();
    c.execute(
        "INSERT INTO events (t_unix_ms, kind, body_json) VALUES (1, 'robot_up', '{}')",
        [],
    )
    .unwrap();
    let out = dir.join("copy.db");
    let (db_s, out_s) = (db.to_str().unwrap(), out.to_str().unwrap());
    let r = mothership(&["backup", "--db", db_s, out_s]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let said = String::from_utf8_lossy(&r.stdout);
    assert!(said.contains("integrity ok"), "{said}");
    let copy = rusqlite::Connection::open(&out).unwrap();
    let n: i64 = copy
        .query_row("SELECT COUNT(*) FROM events", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 1);
    // an existing file is refused, on one line, with status 1
    let again = mothership(&["backup", "--db", db_s, out_s]);
    assert_eq!(again.status.code(), Some(1));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("never overwrites"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
