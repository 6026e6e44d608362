//! Issue 6's fault-injection tests: real mothership and sim-worker processes, each test in its own
//! iceoryx2 instance, temp dir and port (see `skimmer_tests::Mothership`). Figures are printed
//! with `--nocapture` (RELIABILITY.md quotes them):
//! `cargo test -p skimmer-tests --test faults -- --nocapture --test-threads 1`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::{Value, json};
use skimmer_tests::{Mothership, Options, Telemetry, signal, small_map};
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

/// Checks a finished mission: trash ≥ 99 % of planned and never more (counted once), and no run
/// lost: every run finished, or lost with a finished remainder (possibly via further remainders).
fn check_outcome(mission: &Value) -> (f64, f64) {
    assert_eq!(mission["status"], "done", "{mission:#}");
    let planned = mission["plan"]["totals"]["planned_trash_kg"]
        .as_f64()
        .unwrap();
    let collected = mission["trash_collected_kg"].as_f64().unwrap();
    assert!(
        collected >= 0.99 * planned,
        "collected {collected} kg of {planned} kg\n{}\n{mission:#}",
        run_summary(mission)
    );
    assert!(
        collected <= planned * 1.001,
        "collected {collected} kg, more than the {planned} kg planned"
    );
    let runs = mission["runs"].as_array().unwrap();
    let by_id: BTreeMap<u64, &Value> = runs
        .iter()
        .map(|r| (r["id"].as_u64().unwrap(), r))
        .collect();
    let finished = |id: u64| -> bool {
        // follow the chain of remainders until a finished one
        let mut frontier = vec![id];
        let mut seen = BTreeSet::new();
        while let Some(i) = frontier.pop() {
            if !seen.insert(i) {
                continue;
            }
            let r = by_id[&i];
            match r["status"].as_str().unwrap() {
                "finished" => return true,
                "lost" => frontier.extend(
                    runs.iter()
                        .filter(|c| c["parent_run"].as_u64() == Some(i))
                        .map(|c| c["id"].as_u64().unwrap()),
                ),
                _ => {}
            }
        }
        false
    };
    for r in runs {
        let id = r["id"].as_u64().unwrap();
        assert!(
            finished(id),
            "run {id} neither finished nor has a finished remainder: {r}; {mission:#}"
        );
    }
    (collected, planned)
}

/// One line per run (id, robot, status, parent, waypoints reached, trash) and the trash field's
/// counts: a CI log cuts the whole mission short before its runs.
fn run_summary(mission: &Value) -> String {
    let mut out = format!("trash: {}\nruns:", mission["trash"]);
    for r in mission["runs"].as_array().into_iter().flatten() {
        out += &format!(
            "\n  run {} robot {} (planned {}) {} parent {} waypoint {}/{} trash {} kg",
            r["id"],
            r["robot_id"],
            r["planned_robot"],
            r["status"],
            r["parent_run"],
            r["last_waypoint"],
            r["waypoint_count"],
            r["trash_kg"]
        );
    }
    out
}

/// For a mission that fell short: the cells still holding trash, and the track samples the
/// mothership stored for it (what a restarted world was rebuilt from).
async fn where_trash_was_left(m: &Mothership, id: u64) -> String {
    let mut out = format!("mission {id}: cells left:");
    if let Ok(t) = m.get(&format!("/api/v1/missions/{id}/trash")).await {
        let (o, c) = (&t["origin"], t["cell_m"].as_f64().unwrap_or(1.0));
        let nx = t["nx"].as_u64().unwrap_or(1).max(1) as usize;
        for (i, kg) in t["cells_kg"].as_array().into_iter().flatten().enumerate() {
            if kg.as_f64().is_some_and(|k| k > 0.0) {
                let x = o[0].as_f64().unwrap_or(0.0) + ((i % nx) as f64 + 0.5) * c;
                let y = o[1].as_f64().unwrap_or(0.0) + ((i / nx) as f64 + 0.5) * c;
                out += &format!(" ({x}, {y}) {kg} kg;");
            }
        }
    }
    out += "\ntrack samples (robot run waypoint mode t_sim x y):";
    if let Ok(t) = m.get(&format!("/api/v1/missions/{id}/tracks")).await {
        for r in t["tracks"].as_array().into_iter().flatten() {
            out += &format!(
                "\n  {} {} {} {} {:.2} {:.2} {:.2}",
                r["robot_id"],
                r["run_id"],
                r["waypoint"],
                r["mode"],
                r["t_sim_s"].as_f64().unwrap_or(f64::NAN),
                r["x"].as_f64().unwrap_or(f64::NAN),
                r["y"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    out
}

/// Small hoppers: several runs per robot.
fn fleet(ids: &[&str], capacity_kg: f64) -> Vec<Value> {
    ids.iter()
        .map(|id| json!({"id": id, "capacity_kg": capacity_kg}))
        .collect()
}

async fn submit(m: &Mothership, body: &Value) -> u64 {
    let (status, created) = m.post("/api/v1/missions", body).await.unwrap();
    assert_eq!(status, 201, "{created}");
    created["id"].as_u64().unwrap()
}

fn robot_is(e: &Value, kind: &str, robot: &str) -> bool {
    e["kind"] == kind && e["robot_id"] == robot
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_worker_is_noticed_within_500ms_restarted_and_its_remainder_swept() {
    let m = Mothership::start(Options {
        robots: 2,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let tel = Telemetry::connect(&m, 50).await.unwrap();
    let id = submit(
        &m,
        &json!({"map": small_map(), "fleet": fleet(&["r1", "r2"], 60.0)}),
    )
    .await;
    // mid-run: r1 sweeping (past its first lane's start)
    tel.wait_event(
        0,
        |e| robot_is(e, "waypoint_reached", "r1") && e["waypoint"].as_u64() >= Some(3),
        Duration::from_secs(60),
    )
    .await
    .unwrap();
    let pid = m.worker_pid("r1").expect("r1's worker");
    let from = tel.len();
    let killed = Instant::now();
    signal(pid, "KILL").unwrap();
    let (seen, lost) = tel
        .wait_event(
            from,
            |e| robot_is(e, "robot_lost", "r1"),
            Duration::from_secs(5),
        )
        .await
        .unwrap();
    let wall_ms = seen.duration_since(killed).as_secs_f64() * 1e3;
    let detected_ms = lost["detected_after_ms"].as_f64().unwrap();
    eprintln!(
        "FIGURE worker kill -9 → robot_lost on the WebSocket: {wall_ms:.1} ms; detected_after_ms (since its last state) {detected_ms:.1} ms; {lost}"
    );
    assert!(wall_ms < 500.0, "robot_lost after {wall_ms} ms");
    assert!(detected_ms < 500.0, "{lost}");
    assert!(lost["run_id"].is_u64(), "killed mid-run: {lost}");
    let lost_run = lost["run_id"].as_u64().unwrap();
    // REST agrees with the event: r1 is no longer "up" there, unless its new worker already is
    let robots = m.get("/api/v1/robots").await.unwrap();
    let r1 = robots
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["id"] == "r1")
        .unwrap();
    assert!(
        r1["health"] != "up" || m.worker_pid("r1").is_some_and(|p| p != pid),
        "REST says r1 is up after robot_lost, with no new worker: {r1}"
    );

    // restarted: a new process, up again
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let new_pid = m.worker_pid("r1").expect("r1 restarted");
    assert_ne!(new_pid, pid);

    let mission = m
        .wait_mission(id, "done", Duration::from_secs(120))
        .await
        .unwrap();
    let (collected, planned) = check_outcome(&mission);
    let runs = mission["runs"].as_array().unwrap();
    let lost_view = runs.iter().find(|r| r["id"] == lost_run).unwrap();
    assert_eq!(lost_view["status"], "lost", "{lost_view}");
    assert!(
        runs.iter().any(|r| r["parent_run"] == lost_run),
        "a remainder of run {lost_run} was queued: {mission:#}"
    );
    eprintln!(
        "FIGURE worker kill: collected {collected:.2} of {planned:.2} kg ({:.2} %)",
        100.0 * collected / planned
    );
}

/// Polls until `worker_id`'s worker process is one not in `old`.
async fn new_worker_pid(m: &Mothership, worker_id: &str, old: &[u32], timeout: Duration) -> u32 {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(p) = m.worker_pid(worker_id).filter(|p| !old.contains(p)) {
            return p;
        }
        assert!(Instant::now() < deadline, "no new worker for {worker_id}");
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
}

/// A worker killed again while it is being restarted (before its first state) is restarted
/// again (before the fix it stayed down for good), and its loss is not reported twice for one
/// outage.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_killed_during_its_restart_is_restarted_again() {
    let m = Mothership::start(Options {
        robots: 1,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let tel = Telemetry::connect(&m, 50).await.unwrap();
    let first = m.worker_pid("r1").expect("r1's worker");
    signal(first, "KILL").unwrap();
    // not waiting for the event: the respawned worker is caught as soon as it exists
    let second = new_worker_pid(&m, "r1", &[first], Duration::from_secs(10)).await;
    let killed_second = Instant::now();
    signal(second, "KILL").unwrap();
    let third = new_worker_pid(&m, "r1", &[first, second], Duration::from_secs(15)).await;
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    eprintln!(
        "FIGURE worker killed during its restart: up again {:.0} ms after the second kill",
        killed_second.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(m.worker_pid("r1"), Some(third));
    let losses = tel
        .events()
        .iter()
        .filter(|(_, e)| robot_is(e, "robot_lost", "r1"))
        .count();
    eprintln!("FIGURE worker killed during its restart: {losses} robot_lost event(s)");
    // the second worker may have sent its first state before the kill: then its loss is news too
    assert!((1..=2).contains(&losses), "{losses} robot_lost events");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_mothership_restarts_on_its_database_reattaches_and_finishes() {
    let mut m = Mothership::start(Options::default()).unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let tel = Telemetry::connect(&m, 50).await.unwrap();
    let body = json!({"map": small_map(), "fleet": fleet(&["r1", "r2", "r3"], 60.0)});
    let id = submit(&m, &body).await;
    let id2 = submit(&m, &body).await;
    tel.wait_event(0, |e| e["kind"] == "run_finished", Duration::from_secs(60))
        .await
        .unwrap();
    let mut pids = m.worker_pids();
    pids.sort_unstable();
    assert_eq!(pids.len(), 3);
    let before = m.get(&format!("/api/v1/missions/{id}")).await.unwrap();
    // progress reaches the store asynchronously (one commit per change, fsynced): what was
    // served 300 ms before the crash must have survived it
    tokio::time::sleep(Duration::from_millis(300)).await;
    m.kill9().unwrap();
    drop(tel);
    let restart = Instant::now();
    m.spawn(0).unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    eprintln!(
        "FIGURE mothership kill -9 → restarted with all robots up: {:.0} ms",
        restart.elapsed().as_secs_f64() * 1e3
    );
    let mut after_pids = m.worker_pids();
    after_pids.sort_unstable();
    assert_eq!(after_pids, pids, "the surviving workers were re-attached");

    let after = m.get(&format!("/api/v1/missions/{id}")).await.unwrap();
    assert_eq!(after["plan"], before["plan"]);
    let after_runs: BTreeMap<u64, &Value> = after["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["id"].as_u64().unwrap(), r))
        .collect();
    for r in before["runs"].as_array().unwrap() {
        let a = after_runs
            .get(&r["id"].as_u64().unwrap())
            .unwrap_or_else(|| panic!("run {r} kept"));
        if r["status"] == "finished" {
            assert_eq!(a["status"], "finished", "{a}");
            assert_eq!(a["trash_kg"], r["trash_kg"], "{a}");
        }
    }
    assert!(m.get(&format!("/api/v1/missions/{id2}")).await.is_ok());
    for mid in [id, id2] {
        let mission = m
            .wait_mission(mid, "done", Duration::from_secs(120))
            .await
            .unwrap();
        check_outcome(&mission);
    }
    // the same processes did the work
    let mut end_pids = m.worker_pids();
    end_pids.sort_unstable();
    assert_eq!(end_pids, pids);
}

/// A worker the restarted mothership re-attached to (not its child) that then hangs is killed
/// and replaced: before, the restart failed for good while the hung process held its node.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hung_reattached_worker_is_killed_and_replaced() {
    let mut m = Mothership::start(Options {
        robots: 2,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let hung = m.worker_pid("r1").expect("r1's worker");
    let other = m.worker_pid("r2").expect("r2's worker");
    m.kill9().unwrap();
    m.spawn(0).unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    assert_eq!(m.worker_pid("r1"), Some(hung), "re-attached, not restarted");
    let tel = Telemetry::connect(&m, 50).await.unwrap();
    let stopped = Instant::now();
    signal(hung, "STOP").unwrap();
    tel.wait_event(
        0,
        |e| robot_is(e, "robot_lost", "r1"),
        Duration::from_secs(5),
    )
    .await
    .unwrap();
    let replacement = new_worker_pid(&m, "r1", &[hung], Duration::from_secs(10)).await;
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    eprintln!(
        "FIGURE hung re-attached worker: replaced and up {:.0} ms after SIGSTOP",
        stopped.elapsed().as_secs_f64() * 1e3
    );
    assert_ne!(replacement, hung);
    assert_eq!(m.worker_pid("r1"), Some(replacement));
    assert_eq!(
        m.worker_pid("r2"),
        Some(other),
        "the healthy worker was left alone"
    );
    // the hung process is gone (or a zombie awaiting its reaper), not left stopped
    let state = std::fs::read_to_string(format!("/proc/{hung}/stat")).unwrap_or_default();
    let state = state.rsplit(") ").next().unwrap_or("").chars().next();
    assert!(
        matches!(state, None | Some('Z' | 'X')),
        "hung worker state {state:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stopped_mothership_makes_the_robots_hold_then_resume() {
    // time scale 5: the 3 s stop is 15 s of sim time (> the 1.5 s link timeout), while
    // heartbeats 100 ms apart stay 0.5 s of sim time apart
    let mut m = Mothership::start(Options {
        robots: 2,
        time_scale: 5.0,
        extra: vec!["--worker-arg=--link-return-after-s=600".into()],
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let tel = Telemetry::connect(&m, 50).await.unwrap();
    let map = json!({"frame": "local", "mothership": [0.0, 0.0],
        "regions": [{"polygon": [[10, 10], [30, 10], [30, 18], [10, 18]], "density_kg_per_m2": 0.2}]});
    let id = submit(&m, &json!({"map": map, "fleet": ["r1", "r2"]})).await;
    for r in ["r1", "r2"] {
        tel.wait_event(
            0,
            |e| robot_is(e, "waypoint_reached", r) && e["waypoint"].as_u64() >= Some(2),
            Duration::from_secs(60),
        )
        .await
        .unwrap();
    }
    let pid = m.pid().unwrap();
    let pos = |s: &Value| [s["x"].as_f64().unwrap(), s["y"].as_f64().unwrap()];
    let held: Vec<[f64; 2]> = ["r1", "r2"]
        .iter()
        .map(|r| pos(&tel.last_state(r).unwrap()))
        .collect();
    let worker_pids = {
        let mut p = m.worker_pids();
        p.sort_unstable();
        p
    };
    signal(pid, "STOP").unwrap();
    tokio::time::sleep(Duration::from_secs(3)).await;
    let from = tel.len();
    signal(pid, "CONT").unwrap();
    for r in ["r1", "r2"] {
        let (t_lost, _) = tel
            .wait_event(
                from,
                |e| robot_is(e, "link_lost", r),
                Duration::from_secs(5),
            )
            .await
            .unwrap();
        let (t_back, _) = tel
            .wait_event(
                from,
                |e| robot_is(e, "link_restored", r),
                Duration::from_secs(5),
            )
            .await
            .unwrap();
        assert!(t_lost <= t_back, "{r}: link_lost before link_restored");
    }
    // the first states after CONT: near where the robots were when the mothership stopped
    tokio::time::sleep(Duration::from_millis(100)).await;
    for (r, h) in ["r1", "r2"].iter().zip(&held) {
        let s = tel.last_state(r).unwrap();
        let p = pos(&s);
        let d = (p[0] - h[0]).hypot(p[1] - h[1]);
        eprintln!(
            "FIGURE link loss: {r} {d:.2} m from where it was when the mothership stopped (mode now {})",
            s["mode"]
        );
        // 1.5 s of sim time at ≤ 2 m/s before the hold, then station keeping
        assert!(d < 5.0, "{r} moved {d} m: {s}");
    }
    assert!(
        !tel.events().iter().any(|(_, e)| e["kind"] == "robot_lost"),
        "no robot was declared lost"
    );
    let mut after = m.worker_pids();
    after.sort_unstable();
    assert_eq!(after, worker_pids, "no worker was restarted");
    let mission = m
        .wait_mission(id, "done", Duration::from_secs(120))
        .await
        .unwrap();
    check_outcome(&mission);
    m.stop().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stale_shared_memory_of_a_crashed_fleet_does_not_stop_a_fresh_start() {
    let mut m = Mothership::start(Options {
        robots: 2,
        ..Options::default()
    })
    .unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let tel = Telemetry::connect(&m, 50).await.unwrap();
    let body = json!({"map": small_map(), "fleet": fleet(&["r1", "r2"], 60.0)});
    submit(&m, &body).await;
    tel.wait_event(
        0,
        |e| e["kind"] == "waypoint_reached",
        Duration::from_secs(60),
    )
    .await
    .unwrap();
    drop(tel);
    // the whole fleet crashes: mothership and every worker, kill -9
    let old = m.worker_pids();
    assert_eq!(old.len(), 2);
    m.kill9().unwrap();
    for &p in &old {
        signal(p, "KILL").unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    while old
        .iter()
        .any(|p| std::path::Path::new(&format!("/proc/{p}")).exists() && !zombie(*p))
    {
        assert!(Instant::now() < deadline, "workers still alive");
        std::thread::sleep(Duration::from_millis(10));
    }
    // the instance's shared-memory files are still there
    let stale = stale_files(&m.instance);
    assert!(stale > 0, "a crash leaves iceoryx2 files behind");
    // a fresh database on the same instance
    m.db = m.dir.join("fresh.db");
    let t = Instant::now();
    m.spawn(0).unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    eprintln!(
        "FIGURE fresh start over {stale} stale iceoryx2 files: robots up after {:.0} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let new = m.worker_pids();
    assert_eq!(new.len(), 2);
    assert!(new.iter().all(|p| !old.contains(p)), "new workers");
    let id = submit(&m, &body).await;
    let mission = m
        .wait_mission(id, "done", Duration::from_secs(120))
        .await
        .unwrap();
    check_outcome(&mission);
}

fn zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.split(") ").nth(1).is_some_and(|r| r.starts_with('Z')))
        .unwrap_or(true)
}

/// Files under the iceoryx2 roots and /dev/shm naming `instance`.
fn stale_files(instance: &str) -> usize {
    fn walk(dir: &std::path::Path, needle: &str, n: &mut usize) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.to_string_lossy().contains(needle) {
                *n += 1;
            }
            if p.is_dir() {
                walk(&p, needle, n);
            }
        }
    }
    let mut n = 0;
    for d in ["/tmp/skimmer-iox", "/tmp/iceoryx2", "/dev/shm"] {
        walk(std::path::Path::new(d), instance, &mut n);
    }
    n
}

/// splitmix64: a seeded, reproducible sequence of random points.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn crash_consistency_at_20_random_points() {
    let seed: u64 = std::env::var("FAULTS_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    // lanes 0.9 m into each other's swath (default 0.3 m): after the turn at the end of a
    // transit onto a lane that runs back the way it came, the follower swings up to 0.3 m off
    // the lane for some 15 m, and on this 16 m × 8 m patch the two to four cells that leaves
    // between lanes are 1–3 % of the trash, more than `check_outcome` allows (README, "Planning
    // for the follower"). What this test measures is that the kills lose nothing.
    let overlap_m: f64 = std::env::var("FAULTS_LANE_OVERLAP_M")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.9);
    let mut rng = Rng(seed);
    let started = Instant::now();
    let mut m = Mothership::start(Options::default()).unwrap();
    m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
    let map = json!({"frame": "local", "mothership": [0.0, 0.0],
        "regions": [{"polygon": [[10, 10], [26, 10], [26, 18], [10, 18]], "density_kg_per_m2": 0.2}]});
    // id → the plan as acknowledged
    let mut acked: BTreeMap<u64, Value> = BTreeMap::new();
    let mut kinds = BTreeMap::new();
    let mut restarts_ms = Vec::new();
    for point in 0..20 {
        let kind = ["after_201", "during_dispatch", "mid_run"][rng.below(3) as usize];
        *kinds.entry(kind).or_insert(0) += 1;
        let ids: Vec<&str> = ["r1", "r2", "r3"]
            .into_iter()
            .filter(|_| rng.below(2) == 0)
            .collect();
        let ids = if ids.is_empty() { vec!["r1"] } else { ids };
        let body = json!({"map": map, "fleet": fleet(&ids, 8.0 + rng.below(20) as f64),
            "params": {"lane_overlap_m": overlap_m}});
        let (status, created) = m.post("/api/v1/missions", &body).await.unwrap();
        assert_eq!(status, 201, "{created}");
        acked.insert(created["id"].as_u64().unwrap(), created["plan"].clone());
        match kind {
            "after_201" => {}
            "during_dispatch" => {
                tokio::time::sleep(Duration::from_millis(rng.below(30))).await;
            }
            _ => {
                tokio::time::sleep(Duration::from_millis(100 + rng.below(600))).await;
            }
        }
        m.kill9().unwrap();
        let t = Instant::now();
        m.spawn(0).unwrap();
        m.wait_robots_up(Duration::from_secs(30)).await.unwrap();
        restarts_ms.push(t.elapsed().as_secs_f64() * 1e3);
        for (id, plan) in &acked {
            let got = m
                .get(&format!("/api/v1/missions/{id}"))
                .await
                .unwrap_or_else(|e| panic!("point {point} ({kind}): mission {id} lost: {e}"));
            assert_eq!(&got["plan"], plan, "point {point}: mission {id}'s plan");
            let runs = got["runs"].as_array().unwrap();
            let planned_runs = plan["totals"]["run_count"].as_u64().unwrap() as usize;
            assert!(
                runs.len() >= planned_runs,
                "point {point}: mission {id} has {} runs of {planned_runs}",
                runs.len()
            );
        }
    }
    for id in acked.keys() {
        let mission = m
            .wait_mission(*id, "done", Duration::from_secs(120))
            .await
            .unwrap();
        let planned = mission["plan"]["totals"]["planned_trash_kg"].as_f64();
        if mission["trash_collected_kg"].as_f64() < planned.map(|p| 0.99 * p) {
            eprintln!("{}", where_trash_was_left(&m, *id).await);
        }
        check_outcome(&mission);
    }
    restarts_ms.sort_by(f64::total_cmp);
    eprintln!(
        "FIGURE crash consistency: seed {seed}, 20 kill -9 points {kinds:?}, {} missions acknowledged, all intact and done; restart to robots up median {:.0} ms, max {:.0} ms; {:.1} s in all",
        acked.len(),
        restarts_ms[restarts_ms.len() / 2],
        restarts_ms[restarts_ms.len() - 1],
        started.elapsed().as_secs_f64()
    );
}
