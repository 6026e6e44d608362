//! A short soak (3 min of wall time at time scale 10, so 30 min of the fleet's time): missions
//! submitted without pause and WebSocket clients coming and going, the server's memory and
//! descriptors sampled every 10 s and held to their bands. The hour-long soak is the `soak`
//! command (RELIABILITY.md).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use clap::Parser;
use skimmer_tests::soak::{self, SoakConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_short_soak_keeps_memory_and_descriptors_flat() {
    let cfg = SoakConfig::parse_from([
        "soak",
        "--robots",
        "12",
        "--procs",
        "2",
        "--time-scale",
        "10",
        "--duration-min",
        "3",
        "--sample-s",
        "10",
        // four berths, so that missions end within the 3 minutes: with one, twelve robots on
        // the 60 m map spend most of the mission in the dock's queue (1065 s of sim time
        // headless for one mission), and two missions at once ran past the window (0 done)
        "--map-side-m",
        "60",
        "--berths",
        "4",
        "--clients",
        "2",
    ]);
    let report = soak::run(&cfg, |s| eprintln!("{s:?}")).await.unwrap();
    eprintln!("{}", report.text());
    assert!(report.failures.is_empty(), "{}", report.text());
    assert!(report.samples.len() >= 17, "{}", report.text());
    assert!(report.missions_done >= 1, "{}", report.text());
    assert!(
        report.samples.last().unwrap().ws_connections >= 10,
        "clients came and went: {}",
        report.text()
    );
}
