//! Robots on other hosts end to end (issue 14): a mothership with one local robot and two remote
//! workers, each remote worker in an iceoryx2 instance of its own (nothing shared in memory),
//! joining over Zenoh on 127.0.0.1 through a fault-injecting relay of its own
//! (`skimmer_tests::relay`). Time scale 4 (a cut of 5 s of sim time is 1.25 s of wall time:
//! more than the worker's 0.5 s of wall-clock silence before it holds), 8 for the long cut.
//! Figures print with `--nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::{Value, json};
use skimmer_tests::relay::{Faults, Relay};
use skimmer_tests::remote::{Keys, RemoteWorker, free_port, mothership_args};
use skimmer_tests::{Mothership, Options, Telemetry, num, small_map};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// A fleet of r1 (local) and r2, r3 (remote, each through its relay).
struct Fleet {
    m: Mothership,
    relays: Vec<Relay>,
    workers: Vec<RemoteWorker>,
    tel: Telemetry,
    keys: Keys,
    scale: f64,
}

impl Fleet {
    /// Wall time for `s` seconds of sim time.
    fn sim(&self, s: f64) -> Duration {
        Duration::from_secs_f64(s / self.scale)
    }
}

async fn fleet(lost_after_s: f64, tag: &str, scale: f64) -> Fleet {
    let port = free_port().unwrap();
    let keys = Keys::make(tag, &["r2", "r3"]).unwrap();
    let m = Mothership::start(Options {
        robots: 1,
        time_scale: scale,
        extra: mothership_args(
            port,
            &[("r2", 1), ("r3", 1)],
            &keys.mothership,
            lost_after_s,
        ),
        ..Options::default()
    })
    .unwrap();
    let hub: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let mut relays = Vec::new();
    let mut workers = Vec::new();
    for id in ["r2", "r3"] {
        let relay = Relay::start(hub).await.unwrap();
        let endpoint = format!("tcp/{}", relay.addr());
        workers.push(RemoteWorker::spawn(id, 1, &endpoint, &keys.dir, &[], None).unwrap());
        relays.push(relay);
    }
    wait_up(&m, &["r1", "r2", "r3"], Duration::from_secs(60)).await;
    let tel = Telemetry::connect(&m, 20).await.unwrap();
    Fleet {
        m,
        relays,
        workers,
        tel,
        keys,
        scale,
    }
}

async fn robots(m: &Mothership) -> Vec<Value> {
    m.get("/api/v1/robots")
        .await
        .unwrap()
        .as_array()
        .cloned()
        .unwrap_or_default()
}

async fn wait_up(m: &Mothership, ids: &[&str], timeout: Duration) {
    let deadline = Instant::now() + timeout;
    loop {
        let rs = robots(m).await;
        if ids
            .iter()
            .all(|id| rs.iter().any(|r| r["id"] == *id && r["health"] == "up"))
        {
            for r in &rs {
                let want = if r["id"] == "r1" { "local" } else { "remote" };
                assert_eq!(r["link"], want, "{r}");
            }
            return;
        }
        assert!(Instant::now() < deadline, "not all of {ids:?} up: {rs:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn submit(m: &Mothership) -> u64 {
    let fleet: Vec<Value> = ["r1", "r2", "r3"]
        .iter()
        .map(|id| json!({"id": id, "capacity_kg": 60.0}))
        .collect();
    let (s, created) = m
        .post(
            "/api/v1/missions",
            &json!({"map": small_map(), "fleet": fleet}),
        )
        .await
        .unwrap();
    assert_eq!(s, 201, "{created}");
    created["id"].as_u64().unwrap()
}

fn is(e: &Value, kind: &str, robot: &str) -> bool {
    e["kind"] == kind && e["robot_id"] == robot
}

/// Waits until each of `ids` is sweeping (past its first lane's start: waypoint ≥ 3).
async fn all_sweeping(tel: &Telemetry, ids: &[&str]) {
    for id in ids {
        tel.wait_event(
            0,
            |e| is(e, "waypoint_reached", id) && e["waypoint"].as_u64() >= Some(3),
            Duration::from_secs(120),
        )
        .await
        .unwrap();
    }
}

/// Every run `robot` flew, from the events: each waypoint once, in order, from its first to
/// its last, and the run started and finished (or lost) once.
fn check_events(events: &[Value], robot: &str, mission: &Value) {
    let mine: Vec<&Value> = events.iter().filter(|e| e["robot_id"] == robot).collect();
    let mut waypoints: BTreeMap<u64, Vec<u64>> = BTreeMap::new();
    for e in &mine {
        if e["kind"] == "waypoint_reached" {
            waypoints
                .entry(e["run_id"].as_u64().unwrap())
                .or_default()
                .push(e["waypoint"].as_u64().unwrap());
        }
    }
    let runs = mission["runs"].as_array().unwrap();
    for r in runs.iter().filter(|r| r["robot_id"] == robot) {
        let id = r["id"].as_u64().unwrap();
        let count = |kind: &str| {
            mine.iter()
                .filter(|e| e["kind"] == kind && e["run_id"].as_u64() == Some(id))
                .count()
        };
        assert_eq!(count("run_started"), 1, "{robot} run {id}: {r}");
        if r["status"] == "finished" {
            assert_eq!(count("run_finished"), 1, "{robot} run {id}: {r}");
            let w = &waypoints[&id];
            let first = w[0];
            let want: Vec<u64> = (first..first + w.len() as u64).collect();
            assert_eq!(w, &want, "{robot} run {id}: a waypoint event lost or twice");
        }
    }
}

fn stats(metrics: &str, name: &str) -> f64 {
    metrics
        .lines()
        .filter(|l| l.starts_with(name))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        .sum()
}

async fn metrics(m: &Mothership) -> String {
    reqwest::get(format!("{}/api/v1/metrics", m.base))
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_on_a_local_and_two_remote_robots_rides_out_a_5_s_cut_and_a_stall_with_nothing_lost()
 {
    let f = fleet(32.0, "cut5", 4.0).await;
    // a slow radio all along: 20 ms each way, 100 kB/s each direction
    let slow = Faults {
        delay: Duration::from_millis(20),
        bytes_per_s: Some(100_000),
        ..Faults::default()
    };
    for r in &f.relays {
        r.set(slow);
    }
    let id = submit(&f.m).await;
    all_sweeping(&f.tel, &["r2", "r3"]).await;
    // a cut of 5 s, then (once both are back) a stalled but open link for 5 s
    for (what, fault) in [
        ("cut", Faults { cut: true, ..slow }),
        (
            "stall",
            Faults {
                stall: true,
                ..slow
            },
        ),
    ] {
        let from = f.tel.len();
        for r in &f.relays {
            r.set(fault);
        }
        tokio::time::sleep(f.sim(5.0)).await;
        // meanwhile the remote robots hold; their link_lost events arrive once the link is back
        for r in &f.relays {
            r.set(slow);
        }
        let over = Instant::now();
        for id in ["r2", "r3"] {
            f.tel
                .wait_event(from, |e| is(e, "link_lost", id), Duration::from_secs(20))
                .await
                .unwrap();
            let (t, _) = f
                .tel
                .wait_event(
                    from,
                    |e| is(e, "link_restored", id),
                    Duration::from_secs(20),
                )
                .await
                .unwrap();
            eprintln!(
                "FIGURE remote {id}: link_restored {:.2} s (wall) after the {what} ended",
                t.duration_since(over).as_secs_f64()
            );
        }
    }
    let (done, report) = f.m.finish(id, Duration::from_secs(300)).await.unwrap();
    let events: Vec<Value> = f.tel.events().into_iter().map(|(_, e)| e).collect();
    assert!(
        !events.iter().any(|e| e["kind"] == "robot_lost"),
        "a 5 s cut is ridden out: {events:?}"
    );
    let runs = done["runs"].as_array().unwrap();
    assert!(
        runs.iter().all(|r| r["status"] == "finished"),
        "0 runs lost: {done:#}"
    );
    for robot in ["r1", "r2", "r3"] {
        check_events(&events, robot, &done);
        assert!(
            runs.iter().any(|r| r["robot_id"] == robot),
            "{robot} flew: {done:#}"
        );
    }
    let covered = num(&done, "covered_fraction");
    eprintln!(
        "FIGURE remote mission with a 5 s cut: covered {covered:.4}, collected {:.2} kg, \
         conservation error {:.1e} kg, {} runs",
        num(&done, "trash_collected_kg"),
        num(&report, "conservation_error_kg"),
        runs.len()
    );
    assert!(covered >= 0.99, "{report}");
    assert!(
        num(&report, "conservation_error_kg").abs() < 1e-6,
        "{report}"
    );
    let text = metrics(&f.m).await;
    eprintln!(
        "FIGURE remote link: {} frames in, {} dropped, {} events replayed, {} commands resent",
        stats(&text, "skimmer_remote_frames_received_total"),
        stats(&text, "skimmer_remote_frames_dropped_total"),
        stats(&text, "skimmer_remote_events_replayed_total"),
        stats(&text, "skimmer_remote_commands_resent_total"),
    );
    assert_eq!(stats(&text, "skimmer_remote_frames_dropped_total"), 0.0);
    assert_eq!(
        stats(&text, "skimmer_remote_joins_total"),
        2.0,
        "no restart"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_40_s_cut_sends_a_remote_robot_home_and_a_killed_one_s_remainder_goes_to_the_others() {
    let mut f = fleet(32.0, "cut40", 8.0).await;
    let id = submit(&f.m).await;
    all_sweeping(&f.tel, &["r2", "r3"]).await;
    let from = f.tel.len();
    // r2's link is cut for 40 s; r3's worker is killed
    f.relays[0].set(Faults {
        cut: true,
        ..Faults::default()
    });
    f.workers[1].kill9();
    let t0 = Instant::now();
    let (_, lost3) = f
        .tel
        .wait_event(from, |e| is(e, "robot_lost", "r3"), f.sim(60.0))
        .await
        .unwrap();
    let (_, lost2) = f
        .tel
        .wait_event(from, |e| is(e, "robot_lost", "r2"), f.sim(60.0))
        .await
        .unwrap();
    eprintln!(
        "FIGURE remote loss: r3 (killed) and r2 (cut) lost after {:.1} s of sim time: {lost3} {lost2}",
        t0.elapsed().as_secs_f64() * f.scale
    );
    tokio::time::sleep(f.sim(40.0).saturating_sub(t0.elapsed())).await;
    f.relays[0].set(Faults::default());
    // r2 is back: it was heading home by itself (link failsafe), and is taken in again
    f.tel
        .wait_event(from, |e| is(e, "robot_up", "r2"), Duration::from_secs(20))
        .await
        .unwrap();
    // what it did meanwhile comes after it (its events were kept): it held when its link went
    f.tel
        .wait_event(from, |e| is(e, "link_lost", "r2"), Duration::from_secs(5))
        .await
        .unwrap();
    let r2 = robots(&f.m)
        .await
        .into_iter()
        .find(|r| r["id"] == "r2")
        .unwrap();
    let mode = r2["state"]["mode"].as_str().unwrap().to_string();
    eprintln!("r2 back in mode {mode}: {}", r2["state"]);
    assert!(
        ["returning", "waiting", "unloading", "idle"].contains(&mode.as_str()),
        "a 40 s cut sends it home: {r2}"
    );
    let (done, report) = f.m.finish(id, Duration::from_secs(400)).await.unwrap();
    let runs = done["runs"].as_array().unwrap();
    for lost in [&lost2, &lost3] {
        let run = lost["run_id"].as_u64().unwrap();
        let r = runs.iter().find(|r| r["id"] == run).unwrap();
        assert_eq!(r["status"], "lost", "{r}");
    }
    // r3 was killed sweeping: what it left went to another robot (r2 may have been lost on its
    // way home, its lanes swept: then nothing remained)
    let run3 = lost3["run_id"].as_u64().unwrap();
    let remainder = runs
        .iter()
        .find(|c| c["parent_run"] == run3)
        .unwrap_or_else(|| panic!("a remainder of r3's run {run3}: {done:#}"));
    assert_eq!(remainder["status"], "finished", "{remainder}");
    assert_ne!(remainder["robot_id"], "r3", "{remainder}");
    let covered = num(&done, "covered_fraction");
    eprintln!(
        "FIGURE remote mission, r2 cut 40 s and r3 killed: covered {covered:.4}, collected {:.2} kg",
        num(&done, "trash_collected_kg")
    );
    assert!(covered >= 0.99, "{report}");
    assert!(
        num(&report, "conservation_error_kg").abs() < 1e-6,
        "{report}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_remote_worker_restarted_at_once_is_a_loss_and_a_return_not_a_hung_run() {
    let mut f = fleet(32.0, "restart", 8.0).await;
    let id = submit(&f.m).await;
    all_sweeping(&f.tel, &["r3"]).await;
    let from = f.tel.len();
    // r3's process dies and a new one joins at once: well within the loss allowance (32 s of
    // sim time, 4 s of wall time here), so only the new process tells of the loss
    f.workers[1].kill9();
    let t0 = Instant::now();
    let endpoint = format!("tcp/{}", f.relays[1].addr());
    f.workers[1] = RemoteWorker::spawn("r3", 1, &endpoint, &f.keys.dir, &[], None).unwrap();
    let (seen, lost) = f
        .tel
        .wait_event(from, |e| is(e, "robot_lost", "r3"), Duration::from_secs(20))
        .await
        .unwrap();
    let after = seen.duration_since(t0);
    eprintln!(
        "FIGURE remote restart: robot_lost {:.2} s (wall) after the kill, by the new process: {lost}",
        after.as_secs_f64()
    );
    assert!(
        after < f.sim(32.0),
        "lost by the restart, not by silence: {after:?}"
    );
    f.tel
        .wait_event(from, |e| is(e, "robot_up", "r3"), Duration::from_secs(20))
        .await
        .unwrap();
    let (done, report) = f.m.finish(id, Duration::from_secs(300)).await.unwrap();
    let run = lost["run_id"].as_u64().unwrap();
    let runs = done["runs"].as_array().unwrap();
    assert!(
        runs.iter()
            .any(|c| c["parent_run"] == run && c["status"] == "finished"),
        "the remainder of r3's run {run} was swept: {done:#}"
    );
    assert!(num(&done, "covered_fraction") >= 0.99, "{report}");
    assert!(
        num(&report, "conservation_error_kg").abs() < 1e-6,
        "{report}"
    );
}

/// A Zenoh session of the test's own, as `user` with `password`, to the hub at `port`.
fn session(port: u16, user: &str, password: &str) -> zenoh::Session {
    use zenoh::Wait;
    let cfg =
        skimmer_proto::remote::worker_config(&format!("tcp/127.0.0.1:{port}"), user, password)
            .unwrap();
    zenoh::open(cfg).wait().unwrap()
}

fn key_of(dir: &Path, id: &str) -> String {
    let (_, pw) =
        skimmer_proto::remote::read_keys(&dir.join(format!("{id}.key"))).unwrap()[0].clone();
    pw
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_peer_without_credentials_or_with_another_s_is_refused_and_garbage_leaves_it_serving() {
    use zenoh::Wait;
    let port = free_port().unwrap();
    let keys = Keys::make("auth", &["r2", "r3"]).unwrap();
    let keys_dir = &keys.dir;
    let m = Mothership::start(Options {
        robots: 1,
        time_scale: 4.0,
        extra: mothership_args(port, &[("r2", 1), ("r3", 1)], &keys.mothership, 32.0),
        ..Options::default()
    })
    .unwrap();
    wait_up(&m, &["r1"], Duration::from_secs(60)).await;
    // 1. a worker with a wrong password, and a session with no credentials at all: no frame
    //    of theirs reaches the mothership, and r2 stays `starting`
    let wrong = keys_dir.join("wrong");
    std::fs::create_dir_all(&wrong).unwrap();
    std::fs::write(wrong.join("r2.key"), "r2:not-the-password\n").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _impostor = RemoteWorker::spawn("r2", 1, &endpoint, &wrong, &[], None).unwrap();
    let mut anon = zenoh::Config::default();
    for (k, v) in [
        ("mode", r#""peer""#.to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("listen/endpoints", "[]".into()),
        ("connect/endpoints", format!(r#"["{endpoint}"]"#)),
    ] {
        anon.insert_json5(k, &v).unwrap();
    }
    let anon = zenoh::open(anon).wait().unwrap();
    let anon_down = anon
        .declare_subscriber(skimmer_proto::wire::down_key("r2"))
        .wait()
        .unwrap();
    // 2. r3, authenticated, tries to speak for r2 and to hear r2's commands
    let r3 = session(port, "r3", &key_of(keys_dir, "r3"));
    let r3_as_r2 = r3
        .declare_publisher(skimmer_proto::wire::up_key("r2"))
        .wait()
        .unwrap();
    let r3_hears_r2 = r3
        .declare_subscriber(skimmer_proto::wire::down_key("r2"))
        .wait()
        .unwrap();
    let mut hello = Vec::new();
    skimmer_proto::wire::encode(
        1,
        0,
        &skimmer_proto::wire::Body::Hello(skimmer_proto::wire::Hello {
            robots: 1,
            pid: 1,
            state_hz: 20.0,
        }),
        &mut hello,
    );
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        let _ = r3_as_r2.put(hello.clone()).wait();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let text = metrics(&m).await;
    assert_eq!(
        stats(&text, "skimmer_remote_frames_received_total"),
        0.0,
        "nothing from a peer without r2's key reaches the mothership:\n{text}"
    );
    assert_eq!(stats(&text, "skimmer_remote_joins_total"), 0.0);
    // the mothership heartbeats r2 all along (it waits for it): neither may hear them
    assert!(
        anon_down.try_recv().unwrap().is_none(),
        "no credentials, yet heard r2's downlink"
    );
    assert!(
        r3_hears_r2.try_recv().unwrap().is_none(),
        "r3 heard r2's downlink"
    );
    let r2 = robots(&m)
        .await
        .into_iter()
        .find(|r| r["id"] == "r2")
        .unwrap();
    assert_eq!(r2["health"], "starting", "{r2}");

    // 3. r3 itself, with its key, sends garbage: random bytes, and valid frames cut, flipped, of
    //    a newer version, or for the wrong robot count; the mothership drops and counts them
    let r3_up = r3
        .declare_publisher(skimmer_proto::wire::up_key("r3"))
        .wait()
        .unwrap();
    let r3_down = r3
        .declare_subscriber(skimmer_proto::wire::down_key("r3"))
        .wait()
        .unwrap();
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let mut state = Vec::new();
    skimmer_proto::wire::encode(
        9,
        0,
        &skimmer_proto::wire::Body::State(
            skimmer_proto::shm::BatchHeader::default(),
            vec![skimmer_proto::shm::RobotState::default(); 2], // r3 has 1 robot
        ),
        &mut state,
    );
    let sent = 2000;
    for i in 0..sent {
        let mut b = if i % 2 == 0 {
            state.clone()
        } else {
            hello.clone()
        };
        match i % 5 {
            0 => b = (0..(next() % 512)).map(|_| next() as u8).collect(),
            1 => b.truncate((next() as usize) % b.len()),
            2 => {
                for _ in 0..4 {
                    let at = (next() as usize) % b.len();
                    b[at] ^= next() as u8 | 1;
                }
            }
            3 => b[4..6].copy_from_slice(&(skimmer_proto::wire::VERSION + 1).to_le_bytes()),
            _ => {} // a 2-robot state for a 1-robot worker; or a hello (answered)
        }
        let _ = r3_up.put(b).wait();
        if i % 100 == 0 {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let text = metrics(&m).await;
    let (got, dropped) = (
        stats(&text, "skimmer_remote_frames_received_total"),
        stats(&text, "skimmer_remote_frames_dropped_total"),
    );
    eprintln!("FIGURE fuzzed uplink: {sent} sent, {got} received, {dropped} dropped");
    assert!(got >= 0.9 * f64::from(sent), "{got} of {sent}");
    assert!(dropped >= 0.5 * got, "{dropped} of {got} dropped:\n{text}");
    assert!(
        stats(
            &text,
            "skimmer_remote_frames_dropped_total{reason=\"too_new\"}"
        ) > 0.0,
        "{text}"
    );
    // still serving: the API, and the link (its valid hellos were answered)
    let h = m.get("/api/v1/healthz").await.unwrap();
    assert!(h.is_object(), "{h}");
    let welcomed = std::iter::from_fn(|| r3_down.try_recv().ok().flatten())
        .filter_map(|s| skimmer_proto::wire::decode(&s.payload().to_bytes()).ok())
        .any(|(_, b)| b.kind() == skimmer_proto::wire::Kind::Welcome);
    assert!(welcomed, "the link still answers a valid hello");
}
