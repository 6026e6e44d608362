//! A short run of the load-test harness (issue 7) with tiny numbers and relaxed targets, so that
//! the harness keeps working; the real figures are in BENCHMARKS.md.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use clap::Parser;
use skimmer_tests::loadtest::{self, LoadConfig, Quiet};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn loadtest_harness_runs_and_checks_its_targets() {
    // debug binaries on a shared machine: the latency targets are relaxed, the plumbing is not
    let cfg = LoadConfig::parse_from([
        "loadtest",
        "--robots",
        "6",
        "--procs",
        "2",
        "--clients",
        "1",
        "--hz",
        "20",
        "--duration",
        "4",
        "--warmup",
        "1",
        "--time-scale",
        "1",
        "--mission-robots",
        "3",
        "--map-side-m",
        "60",
        "--max-miss-pct",
        "100",
        "--max-server-p99-ms",
        "1000",
        "--ws-slack-ms",
        "1000",
    ]);
    let report = loadtest::run(&cfg, &Quiet).await.unwrap();
    assert!(report.failures.is_empty(), "{}", report.text());
    assert_eq!(report.robots_per_worker, 3);
    assert_eq!(report.workers.processes, 2);
    assert_eq!(report.missions, 2);
    assert!(report.steps > 0, "{}", report.text());
    assert!(report.worker_to_server.n > 0 && report.worker_to_ws.n > 0);
    assert!(report.ws_frames_per_s > 10.0, "{}", report.text());
    assert!(report.server.cpu_pct > 0.0 && report.server.rss_mib > 0.0);
    // one miss count per second of the window, adding up; the probe ran all along
    let secs = report.misses_per_second.len() as f64;
    assert!((secs - report.window_s).abs() <= 1.5, "{}", report.text());
    assert!(report.misses_per_second.iter().sum::<u64>() <= report.deadline_misses);
    assert!(
        report.stall_probe.worst_gap_ms >= 1.0,
        "{:?}",
        report.stall_probe
    );
    // sim time follows wall time at time scale 1
    assert!(
        (0.7..1.3).contains(&report.sim_to_wall),
        "{}",
        report.text()
    );

    // the same report against the real targets, with a latency made too large
    let mut bad = report.clone();
    bad.worker_to_server.p99_ms = 5.0;
    bad.deadline_miss_pct = 1.0;
    let strict = LoadConfig::default();
    let f = bad.check(&strict);
    assert!(f.iter().any(|m| m.contains("worker → server")), "{f:?}");
    assert!(f.iter().any(|m| m.contains("deadline misses")), "{f:?}");
    // and the JSON form reads back (floats to their last digit aside)
    let json = serde_json::to_string(&report).unwrap();
    let back: loadtest::Report = serde_json::from_str(&json).unwrap();
    assert_eq!(back.steps, report.steps);
    assert_eq!(back.worker_to_ws.n, report.worker_to_ws.n);
    assert!((back.worker_to_ws.p99_ms - report.worker_to_ws.p99_ms).abs() < 1e-9);
}
