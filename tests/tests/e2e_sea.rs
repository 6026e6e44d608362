//! The fleet at sea end to end: the two-region mission under a 0.3 m/s current to 60° and a
//! 6 m/s wind from 200° (the trash drifts 0.45 m/s: the current and 3 % of the wind), flown by
//! real `sim-worker` processes headless and at time scale 20. The lanes are flown in the frame
//! that drifts with the trash, so the drifting patch is swept as if it were still: covered by
//! mass (measured in the world, from what the robots did) ≥ 99 %, every run finished, no robot
//! lost, every robot back at the mothership.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::{Value, json};
use skimmer_tests::{
    Mothership, Options, from_parking_spot, num as f, two_region_fleet, two_region_map,
};
use std::time::Duration;

const SEA: [&str; 4] = ["--current", "0.3@60", "--wind", "6@200"];

/// Flies the mission at `time_scale` in [`SEA`]; returns the finished mission, its report and
/// the robots as they ended.
async fn fly(time_scale: f64) -> (Value, Value, Value) {
    let m = Mothership::start(Options {
        time_scale,
        extra: SEA.iter().map(|s| s.to_string()).collect(),
        ..Options::default()
    })
    .unwrap();
    // the sea state as the flags set it
    let sea = m.get("/api/v1/environment").await.unwrap();
    assert_eq!(f(&sea["current"], "speed_mps"), 0.3, "{sea}");
    assert_eq!(f(&sea["current"], "to_deg"), 60.0, "{sea}");
    assert_eq!(f(&sea["wind"], "speed_mps"), 6.0, "{sea}");
    assert_eq!(f(&sea["wind"], "from_deg"), 200.0, "{sea}");
    fly_on(m).await
}

async fn fly_on(m: Mothership) -> (Value, Value, Value) {
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let body = json!({"map": two_region_map(), "fleet": two_region_fleet()});
    let (s, created) = m.post("/api/v1/missions", &body).await.unwrap();
    assert_eq!(s, 201, "{created}");
    let id = created["id"].as_u64().unwrap();
    let (done, report) = m.finish(id, Duration::from_secs(400)).await.unwrap();
    // the robots' last states: back at the mothership, idle
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    let robots = loop {
        let r = m.get("/api/v1/robots").await.unwrap();
        let home = r.as_array().unwrap().iter().enumerate().all(|(i, b)| {
            let s = &b["state"];
            s["mode"] == "idle" && from_parking_spot(s, i) < 3.0
        });
        if home || std::time::Instant::now() > deadline {
            break r;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    // a finished mission's trash is no one's to follow: its drift stays where its robots left it
    let later = m.get(&format!("/api/v1/missions/{id}")).await.unwrap();
    assert_eq!(later["drift_m"], done["drift_m"], "{later}");
    (done, report, robots)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_in_a_current_and_wind_covers_the_drifting_trash_and_brings_every_robot_home() {
    let mut covered = Vec::new();
    for time_scale in [0.0, 20.0] {
        let (m, r, robots) = fly(time_scale).await;
        let label = format!("time scale {time_scale}");
        let c = f(&m, "covered_fraction");
        let drift = m["drift_m"].as_array().unwrap();
        let (dx, dy) = (drift[0].as_f64().unwrap(), drift[1].as_f64().unwrap());
        eprintln!(
            "FIGURE sea {label}: covered {c:.4} by mass, {:.4} by area; collected {:.3} of \
             {:.3} kg; trash drifted ({dx:.0}, {dy:.0}) m; distance {:.0} m, {:.0} s sim, {:.0} kJ; \
             {} runs",
            f(&r, "covered_area_fraction"),
            f(&m, "trash_collected_kg"),
            f(&r, "initial_kg"),
            f(&r["total"], "distance_m"),
            f(&r["total"], "sim_time_s"),
            f(&r["total"], "energy_j") / 1e3,
            m["run_count"],
        );
        assert!(c >= 0.99, "{label}: covered {c}: {r}");
        assert!(f(&r, "conservation_error_kg").abs() < 1e-6, "{label}: {r}");
        assert!(
            f(&r, "on_board_kg").abs() < 1e-9,
            "{label}: all unloaded: {r}"
        );
        // the trash did drift: north-east, at 0.45 m/s for most of the mission
        assert!(dx > 50.0 && dy > 50.0, "{label}: drift ({dx}, {dy})");
        // no run lost (a lost robot's run is requeued as a remainder), every run flown
        let runs = m["runs"].as_array().unwrap();
        assert!(
            runs.iter().all(|x| x["status"] == "finished"),
            "{label}: {runs:?}"
        );
        for (i, b) in robots.as_array().unwrap().iter().enumerate() {
            let s = &b["state"];
            assert_eq!(b["health"], "up", "{label}: {b}");
            assert_eq!(s["mode"], "idle", "{label}: {b}");
            let home = from_parking_spot(s, i);
            assert!(home < 3.0, "{label}: {} left {home} m from home", b["id"]);
            // each robot's estimate of the current, from its own motion
            let est = &s["current_estimate"];
            assert!((f(est, "speed_mps") - 0.3).abs() < 0.05, "{label}: {b}");
            assert!((f(est, "to_deg") - 60.0).abs() < 10.0, "{label}: {b}");
        }
        covered.push(c);
    }
    assert!(
        (covered[0] - covered[1]).abs() <= 0.005,
        "headless {} vs 20× {}",
        covered[0],
        covered[1]
    );
}

/// A current that varies in space (`--current-grid`): 0.1 m/s east along the south of the map,
/// 0.3 m/s along the north (the two-region map spans y 0–40), 0.1 m/s north everywhere.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_in_a_current_that_varies_in_space_covers_its_trash() {
    let dir = std::env::temp_dir().join(skimmer_tests::unique("grid"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("grid.json");
    let grid = json!({
        "origin_m": [-50.0, -50.0], "cell_m": 100.0, "nx": 3, "ny": 2,
        "east_mps": [0.1, 0.1, 0.1, 0.3, 0.3, 0.3],
        "north_mps": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    });
    std::fs::write(&file, grid.to_string()).unwrap();
    let m = Mothership::start(Options {
        extra: vec![format!("--current-grid={}", file.display())],
        ..Options::default()
    })
    .unwrap();
    let (done, r, robots) = fly_on(m).await;
    std::fs::remove_dir_all(&dir).unwrap();
    let c = f(&done, "covered_fraction");
    let drift = done["drift_m"].as_array().unwrap();
    eprintln!(
        "FIGURE grid: covered {c:.4} by mass; collected {:.3} of {:.3} kg; trash drifted ({:.0}, \
         {:.0}) m; {:.0} s sim",
        f(&done, "trash_collected_kg"),
        f(&r, "initial_kg"),
        drift[0].as_f64().unwrap(),
        drift[1].as_f64().unwrap(),
        f(&r["total"], "sim_time_s"),
    );
    assert!(c >= 0.99, "covered {c}: {r}");
    assert!(f(&r, "conservation_error_kg").abs() < 1e-6, "{r}");
    assert!(drift[1].as_f64().unwrap() > 20.0, "{done}");
    for b in robots.as_array().unwrap() {
        let s = &b["state"];
        assert_eq!(s["mode"], "idle", "{b}");
        // home at (0, 0): 0.1 + (50/100)·0.2 = 0.2 m/s east there, 0.1 north
        let est = &s["current_estimate"];
        assert!((f(est, "east_mps") - 0.2).abs() < 0.03, "{b}");
        assert!((f(est, "north_mps") - 0.1).abs() < 0.03, "{b}");
    }
}
