//! The world end to end: the same mission over a map that is none of the repo's examples (two
//! regions, one with a hole) flown headless (time scale 0) and at time scale 20 by real
//! `sim-worker` processes gives the same figures, measured from what the robots did.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::{Value, json};
use skimmer_tests::{Mothership, Options, num as f, two_region_fleet, two_region_map};
use std::time::Duration;

/// The two-region map with a hole, 3 robots whose hoppers need several runs each.
fn mission() -> Value {
    json!({"map": two_region_map(), "fleet": two_region_fleet()})
}

/// Flies [`mission`] at `time_scale` on a fresh mothership — with `crash`, `kill -9`s the
/// mothership once that fraction of the trash is collected and restarts it on its database —
/// and returns the mission, its report, its GeoJSON report and its track count.
async fn fly(time_scale: f64, crash: Option<f64>) -> (Value, Value, Value, usize) {
    let mut m = Mothership::start(Options {
        time_scale,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let (s, created) = m.post("/api/v1/missions", &mission()).await.unwrap();
    assert_eq!(s, 201, "{created}");
    let id = created["id"].as_u64().unwrap();
    if let Some(at) = crash {
        let deadline = std::time::Instant::now() + Duration::from_secs(120);
        loop {
            let v = m.get(&format!("/api/v1/missions/{id}")).await.unwrap();
            if f(&v, "covered_fraction") >= at {
                break;
            }
            assert!(std::time::Instant::now() < deadline, "{v}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let before = m.get(&format!("/api/v1/missions/{id}")).await.unwrap();
        m.kill9().unwrap();
        m.spawn(0).unwrap();
        m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
        let after = m
            .get(&format!("/api/v1/missions/{id}/report"))
            .await
            .unwrap();
        eprintln!(
            "crash at covered {:.4}; restarted with {:.4} (the world as its stored tracks left \
             it), conservation error {:.2e} kg",
            f(&before, "covered_fraction"),
            f(&after, "covered_fraction"),
            f(&after, "conservation_error_kg")
        );
        assert!(f(&after, "conservation_error_kg").abs() < 1e-6, "{after}");
    }
    let (done, report) = m.finish(id, Duration::from_secs(240)).await.unwrap();
    let geo = m
        .get(&format!("/api/v1/missions/{id}/report.geojson"))
        .await
        .unwrap();
    let tracks = m
        .get(&format!("/api/v1/missions/{id}/tracks"))
        .await
        .unwrap();
    let n = tracks["tracks"].as_array().unwrap().len();
    (done, report, geo, n)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_same_mission_gives_the_same_figures_headless_at_time_scale_20_and_through_a_crash() {
    let (m0, r0, g0, n0) = fly(0.0, None).await;
    let (m20, r20, _, n20) = fly(20.0, None).await;
    let (mk, rk, _, _) = fly(20.0, Some(0.4)).await;
    for (label, m, r) in [
        ("scale 0", &m0, &r0),
        ("scale 20", &m20, &r20),
        ("scale 20, mothership killed and restarted", &mk, &rk),
    ] {
        let initial = f(r, "initial_kg");
        let covered = f(m, "covered_fraction");
        let collected = f(m, "trash_collected_kg");
        eprintln!(
            "{label}: covered {covered:.4} by mass, {:.4} by area; collected {collected:.3} of \
             {initial:.3} kg; overlap planned {:.3} achieved {:.3}; distance {:.0} m, {:.0} s sim, \
             {:.0} kJ; {} runs; separation {}",
            f(r, "covered_area_fraction"),
            f(r, "planned_overlap_fraction"),
            f(r, "achieved_overlap_fraction"),
            f(&r["total"], "distance_m"),
            f(&r["total"], "sim_time_s"),
            f(&r["total"], "energy_j") / 1e3,
            m["run_count"],
            r["separation"],
        );
        assert!(covered >= 0.995, "{label}: covered {covered}: {r}");
        assert!(
            (collected - covered * initial).abs() <= 0.005 * initial,
            "{label}: {collected} kg vs {covered} × {initial}"
        );
        assert!((collected - f(r, "collected_kg")).abs() < 1e-6);
        assert!(f(r, "conservation_error_kg").abs() < 1e-6, "{label}: {r}");
        assert!(
            f(r, "on_board_kg").abs() < 1e-9,
            "{label}: all unloaded: {r}"
        );
        let robots = r["robots"].as_array().unwrap();
        assert_eq!(robots.len(), 3, "{label}: {r}");
        for b in robots {
            assert!(f(b, "distance_m") > 50.0 && f(b, "energy_j") > 0.0, "{b}");
        }
    }
    let (c0, c20) = (f(&m0, "covered_fraction"), f(&m20, "covered_fraction"));
    assert!((c0 - c20).abs() <= 0.005, "{c0} vs {c20}");
    // the world survives the mothership: the same figures as without the crash
    let ck = f(&mk, "covered_fraction");
    assert!((ck - c20).abs() <= 0.005, "crash {ck} vs {c20}");
    let (kk, k20) = (f(&mk, "trash_collected_kg"), f(&m20, "trash_collected_kg"));
    assert!((kk - k20).abs() <= 0.005 * k20, "crash {kk} kg vs {k20} kg");
    // tracks at a fixed sim-time resolution: as many headless as at 20×
    let ratio = n0 as f64 / n20 as f64;
    assert!((0.9..1.1).contains(&ratio), "{n0} vs {n20} track samples");
    // the GeoJSON: one track per robot, in the local frame (a local map)
    assert_eq!(g0["type"], "FeatureCollection");
    assert_eq!(g0["frame"], "local");
    let feats = g0["features"].as_array().unwrap();
    let tracks = feats
        .iter()
        .filter(|x| x["properties"]["kind"] == "track")
        .count();
    assert_eq!(tracks, 3, "{g0}");
    let left: f64 = feats
        .iter()
        .filter(|x| x["properties"]["kind"] == "trash_left")
        .map(|x| x["properties"]["kg"].as_f64().unwrap())
        .sum();
    assert!(
        (left - f(&r0, "remaining_kg")).abs() < 1e-3,
        "{left} vs {r0}"
    );
}

/// `examples/missions/two-region-3-robots.json`, which README's figures of this mission are flown
/// with (`scripts/traffic-mission.sh`), is this test's mission.
#[test]
fn the_example_mission_file_is_this_test_s_mission() {
    let file: Value = serde_json::from_str(include_str!(
        "../../examples/missions/two-region-3-robots.json"
    ))
    .unwrap();
    assert_eq!(file, mission());
}
