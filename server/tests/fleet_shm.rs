//! The iceoryx2 fleet backend against real `sim-worker` processes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use skimmer_proto::RobotSpec;
use skimmer_server::fleet::shm::{self, ShmFleetConfig};
use skimmer_server::fleet::{self, FleetCommand, FleetEvent, Health, RunDispatch};
use skimmer_server::ids::{MissionId, RunId};
use skimmer_server::world::TrashField;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// `sim-worker`, built beside this test's binary (`cargo build --workspace --bins`).
fn worker_bin() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join("sim-worker");
    assert!(
        bin.is_file(),
        "{} missing: run `cargo build --workspace --bins` first",
        bin.display()
    );
    bin
}

fn robots(n: usize) -> Vec<RobotSpec> {
    (1..=n)
        .map(|i| RobotSpec {
            id: format!("r{i}"),
            ..RobotSpec::default()
        })
        .collect()
}

fn run(run_id: u64, y: f64) -> RunDispatch {
    // mothership (0,0) → lane (5,y)→(30,y) → (0,0)
    let waypoints = vec![[0.0, 0.0], [5.0, y], [30.0, y], [0.0, 0.0]];
    RunDispatch {
        run_id: RunId(run_id),
        density_kg_per_m2: vec![0.0, 0.1, 0.0, 0.0],
        waypoints,
        first_waypoint: 1,
        v_d_mps: 2.0,
        l_min_m: 1.5,
        l_max_m: 8.0,
        drift_origin_m: Some([0.0; 2]),
        drifter_m: [0.0; 2],
    }
}

struct Fixture {
    instance: String,
}

impl Drop for Fixture {
    fn drop(&mut self) {
        skimmer_proto::shm::remove_instance_files(&self.instance);
    }
}

/// Waits until every robot of the snapshot is up (has reported a state), each change within
/// `per_change`.
async fn wait_all_up(
    snap: &mut tokio::sync::watch::Receiver<std::sync::Arc<fleet::FleetSnapshot>>,
    per_change: Duration,
) {
    while !snap.borrow().robots.iter().all(|r| r.health == Health::Up) {
        tokio::time::timeout(per_change, snap.changed())
            .await
            .unwrap()
            .unwrap();
    }
}

async fn next_event(
    rx: &mut tokio::sync::mpsc::UnboundedReceiver<FleetEvent>,
    deadline: Instant,
    mut pred: impl FnMut(&FleetEvent) -> bool,
) -> FleetEvent {
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let ev = tokio::time::timeout(left, rx.recv())
            .await
            .expect("timed out waiting for an event")
            .expect("fleet stopped");
        if pred(&ev) {
            return ev;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn runs_finish_and_a_killed_worker_is_detected_and_restarted() {
    let instance = format!("ft{}", std::process::id());
    let _fx = Fixture {
        instance: instance.clone(),
    };
    let specs = robots(2);
    let (handle, backend, mut events) = fleet::channels(specs.clone());
    // trash under the middle 20 m of both lanes, 2 m wide: 2 × 20 m × 2 m × 0.1 kg/m²
    let band = |y: f64| skimmer_proto::Region {
        polygon: vec![
            [7.0, y - 1.0],
            [27.0, y - 1.0],
            [27.0, y + 1.0],
            [7.0, y + 1.0],
        ],
        holes: vec![],
        density_kg_per_m2: 0.1,
    };
    let map = skimmer_proto::TrashMap {
        regions: vec![band(10.0), band(14.0)],
        ..skimmer_proto::TrashMap::default()
    };
    let mission = MissionId(1);
    handle
        .world
        .lock()
        .unwrap()
        .add_mission(mission, TrashField::new(&map, 10_000));
    // the runs the robots will fly, as the mission core registers them when it queues them
    for (id, y) in [(11, 10.0), (12, 14.0)] {
        let r = run(id, y);
        let world = &mut handle.world.lock().unwrap();
        world.register_run(r.run_id, mission, &r.waypoints, &r.density_kg_per_m2);
    }
    let mut cfg =
        ShmFleetConfig::one_robot_per_worker(&instance, worker_bin(), &specs, [0.0, 0.0], 0.0);
    // 4 m apart from the origin, heading north: each lane's start is ahead of its robot, which
    // so sweeps its whole band
    for (i, w) in cfg.workers.iter_mut().enumerate() {
        w.starts = vec![[4.0 * i as f64, 0.0, std::f64::consts::FRAC_PI_2]];
    }
    let backend = shm::spawn(cfg, backend).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut up = 0;
    while up < 2 {
        next_event(&mut events, deadline, |e| {
            matches!(e, FleetEvent::RobotUp { .. })
        })
        .await;
        up += 1;
    }
    // wait until both have reported a state (health up)
    let mut snap = handle.snapshot.clone();
    wait_all_up(&mut snap, Duration::from_secs(10)).await;

    handle
        .send(FleetCommand::StartRun {
            robot_id: "r1".into(),
            run: run(11, 10.0),
        })
        .unwrap();
    handle
        .send(FleetCommand::StartRun {
            robot_id: "r2".into(),
            run: run(12, 14.0),
        })
        .unwrap();
    let mut finished = Vec::new();
    while finished.len() < 2 {
        if let FleetEvent::RunFinished {
            robot_id,
            run_id,
            trash_kg,
        } = next_event(&mut events, deadline, |e| {
            matches!(e, FleetEvent::RunFinished { .. })
        })
        .await
        {
            // the world's figure: the 2 m intake took every cell of its band (20 m × 2 m ×
            // 0.1 kg/m²) and nothing of the other's
            assert!((trash_kg - 4.0).abs() < 1e-9, "{robot_id}: {trash_kg} kg");
            finished.push((robot_id, run_id.0));
        }
    }
    finished.sort();
    let f = handle.world.lock().unwrap().figures(mission).unwrap();
    assert!(f.conservation_error_kg().abs() < 1e-9, "{f:?}");
    assert!((f.collected_kg() - 8.0).abs() < 1e-9, "{f:?}");
    assert_eq!(
        finished,
        vec![("r1".to_string(), 11), ("r2".to_string(), 12)]
    );

    // kill -9 r1's worker mid-run: detected within 500 ms, restarted, up again
    handle
        .send(FleetCommand::StartRun {
            robot_id: "r1".into(),
            run: run(13, 10.0),
        })
        .unwrap();
    next_event(&mut events, deadline, |e| {
        matches!(e, FleetEvent::WaypointReached { robot_id, waypoint: 1, .. } if robot_id == "r1")
    })
    .await;
    let pid = snap.borrow().robots[0].worker_id.clone();
    assert_eq!(pid, "r1");
    let out = std::process::Command::new("pkill")
        .args([
            "-9",
            "-f",
            &format!("sim-worker run --instance {instance} .*--robot-id r1"),
        ])
        .status()
        .unwrap();
    assert!(out.success(), "pkill found the worker");
    let killed = Instant::now();
    let lost = next_event(&mut events, deadline, |e| {
        matches!(e, FleetEvent::RobotLost { .. })
    })
    .await;
    let detect = killed.elapsed();
    match lost {
        FleetEvent::RobotLost {
            robot_id,
            run_id,
            detected_after_ms,
            ..
        } => {
            assert_eq!(robot_id, "r1");
            assert_eq!(run_id.map(|r| r.0), Some(13));
            assert!(
                detect < Duration::from_millis(500),
                "detected after {detect:?}"
            );
            assert!(
                detected_after_ms < 500.0,
                "{detected_after_ms} ms after the last state"
            );
        }
        _ => unreachable!(),
    }
    next_event(
        &mut events,
        deadline,
        |e| matches!(e, FleetEvent::RobotUp { robot_id } if robot_id == "r1"),
    )
    .await;
    backend.stop();
}

/// A worker played by the test over real iceoryx2 ports (its node is alive before the backend
/// starts, so the backend re-attaches to it instead of spawning one), with one robot; the
/// backend runs on instance `fx`, in sea state `sea` from the start.
struct Played {
    worker: skimmer_proto::shm::WorkerPorts,
    /// the played worker's node: alive as long as the test plays it
    _node: iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
    handle: fleet::FleetHandle,
    backend: shm::ShmFleet,
    /// the mission manager's event stream: the backend runs while it is open
    _events: tokio::sync::mpsc::UnboundedReceiver<FleetEvent>,
    /// dropped last: removes the instance's files
    _fx: Fixture,
}

fn played_worker(tag: &str, sea: Option<skimmer_proto::sea::Environment>) -> Played {
    let instance = format!("{tag}{}", std::process::id());
    let fx = Fixture {
        instance: instance.clone(),
    };
    let cfg = skimmer_proto::shm::config(&instance).unwrap();
    let worker_node = skimmer_proto::shm::node(&cfg, "worker/w1").unwrap();
    let worker = skimmer_proto::shm::WorkerPorts::open(&worker_node, "w1", 1).unwrap();
    let specs = robots(1);
    let (handle, backend, events) = fleet::channels(specs.clone());
    if let Some(sea) = sea {
        handle.set_environment(sea).unwrap();
    }
    let config = ShmFleetConfig {
        instance,
        worker_bin: worker_bin(),
        workers: vec![shm::WorkerSpec {
            worker_id: "w1".into(),
            robots: specs,
            starts: vec![[0.0, 0.0, 0.0]],
            link: skimmer_server::fleet::Link::Local,
        }],
        time_scale: 1.0,
        worker_args: Vec::new(),
        berths: 0,
        mothership: [0.0, 0.0],
        traffic_relay: false,
        remote_lost_after: std::time::Duration::from_secs(30),
        epoch_unix_ns: 0,
    };
    let backend = shm::spawn(config, backend).unwrap();
    Played {
        worker,
        _node: worker_node,
        handle,
        backend,
        _events: events,
        _fx: fx,
    }
}

/// Publishes one state batch of the played worker: `state` as batch `seq`, with pid 0 (were the
/// backend to restart this worker, it would have no process to kill).
fn send_state(
    worker: &skimmer_proto::shm::WorkerPorts,
    seq: u64,
    state: skimmer_proto::shm::RobotState,
) {
    publish_state(worker, seq, state);
    worker.to_server.notify().unwrap();
}

/// [`send_state`] without the wake-up: the batch is published, the fleet thread not notified.
fn publish_state(
    worker: &skimmer_proto::shm::WorkerPorts,
    seq: u64,
    state: skimmer_proto::shm::RobotState,
) {
    let mut s = worker.state.loan_slice_uninit(1).unwrap();
    s.user_header_mut().seq = seq;
    s.user_header_mut().pid = 0;
    let s = s.write_from_fn(|_| state);
    s.send().unwrap();
}

/// A worker of another build, played by the test over real iceoryx2 ports (its node is alive
/// before the backend starts, so the backend re-attaches to it instead of spawning one): a batch
/// with a mode this build does not know is dropped whole and counted, and never marks the robot
/// up or idle; a valid batch is taken.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_with_an_unknown_mode_is_rejected_counted_and_changes_no_robot() {
    use skimmer_proto::shm::{RobotMode, RobotState};
    // (every field bound: the node, the event stream and the fixture live to the test's end)
    let Played {
        worker,
        _node,
        handle,
        backend,
        _events,
        _fx,
    } = played_worker("fb", None);
    let send = |seq: u64, mode: u32, x: f64| {
        send_state(
            &worker,
            seq,
            RobotState {
                mode,
                x,
                ..RobotState::default()
            },
        )
    };
    let mut snap = handle.snapshot.clone();
    let mut wait_for = async |what: &str, pred: &dyn Fn(&fleet::FleetSnapshot) -> bool| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !pred(&snap.borrow_and_update()) {
            let left = deadline.saturating_duration_since(Instant::now());
            tokio::time::timeout(left, snap.changed())
                .await
                .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
                .unwrap();
        }
        snap.borrow().clone()
    };

    send(1, 99, 5.0);
    let s = wait_for("the rejection", &|s| s.bad_batches == 1).await;
    assert_eq!(s.states_received, 0);
    assert_eq!(s.robots[0].health, Health::Starting, "{:?}", s.robots[0]);
    assert_eq!(s.robots[0].x, 0.0);

    send(2, RobotMode::Sweeping as u32, 6.0);
    let s = wait_for("the valid batch", &|s| s.states_received == 1).await;
    assert_eq!(s.robots[0].health, Health::Up);
    assert_eq!(s.robots[0].mode, RobotMode::Sweeping);
    assert_eq!(s.robots[0].x, 6.0);
    assert_eq!(s.bad_batches, 1);

    send(3, 100, 7.0);
    let s = wait_for("the second rejection", &|s| s.bad_batches == 2).await;
    assert_eq!(s.states_received, 1);
    assert_eq!(s.robots[0].mode, RobotMode::Sweeping);
    assert_eq!(s.robots[0].x, 6.0);
    backend.stop();
}

/// A worker whose wake-ups never reach the fleet thread (it publishes its states and never
/// notifies): its states are still taken in, at the tick, and counted as missed wakes once they
/// are found long after its last wake-up (none here). Without the tick's read it stayed
/// "silent", and so did every restart of it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_whose_wake_ups_are_lost_is_still_read() {
    use skimmer_proto::shm::{RobotMode, RobotState};
    let Played {
        worker,
        _node,
        handle,
        backend,
        _events,
        _fx,
    } = played_worker("fw", None);
    let mut snap = handle.snapshot.clone();
    let t0 = Instant::now();
    for seq in 1..=40u64 {
        let state = RobotState {
            mode: RobotMode::Sweeping as u32,
            x: seq as f64,
            ..RobotState::default()
        };
        publish_state(&worker, seq, state);
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let s = snap.borrow_and_update().clone();
        if s.robots[0].x == 40.0 {
            assert_eq!(s.robots[0].health, Health::Up);
            assert!(
                s.states_received >= 20,
                "{} batches taken",
                s.states_received
            );
            assert!(s.missed_wakes >= 1, "the missed wakes were not counted");
            eprintln!(
                "{} of 40 batches taken without a wake-up, {} missed wakes, in {:?}",
                s.states_received,
                s.missed_wakes,
                t0.elapsed()
            );
            break;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        assert!(
            !left.is_zero(),
            "the last state was never taken in: {:?}",
            s.robots[0]
        );
        let _ = tokio::time::timeout(left, snap.changed()).await;
    }
    backend.stop();
}

/// The pid and arguments of the live `sim-worker` process of iceoryx2 instance `instance` (a
/// killed one not yet reaped has no command line, so it is not found).
fn worker_process(instance: &str) -> Option<(u32, Vec<String>)> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = raw
            .split(|&b| b == 0)
            .filter(|a| !a.is_empty())
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let ours = args.first().is_some_and(|a| a.ends_with("sim-worker"))
            && args
                .windows(2)
                .any(|w| w[0] == "--instance" && w[1] == instance);
        if ours {
            return Some((pid, args));
        }
    }
    None
}

/// Waits until robot 0's estimate of the current is within 0.02 m/s of `want` [east, north].
async fn estimate_settles(
    snap: &mut tokio::sync::watch::Receiver<std::sync::Arc<fleet::FleetSnapshot>>,
    want: [f64; 2],
) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let c = snap.borrow_and_update().robots[0].current_estimate;
        if (c.east_mps - want[0]).hypot(c.north_mps - want[1]) < 0.02 {
            return;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        tokio::time::timeout(left, snap.changed())
            .await
            .unwrap_or_else(|_| panic!("the estimate {c:?} did not settle at {want:?}"))
            .unwrap();
    }
}

/// A worker starts with the sea state on its command line (only what differs from the worker's
/// defaults), a running one is brought to a new sea state by a command, and one restarted after
/// a crash starts in the sea state as it is then, not as it was when the fleet started.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restarted_worker_starts_in_the_sea_state_as_it_is_now() {
    use skimmer_proto::sea::Environment;
    let instance = format!("fw{}", std::process::id());
    let _fx = Fixture {
        instance: instance.clone(),
    };
    let specs = robots(1);
    let (handle, backend, mut events) = fleet::channels(specs.clone());
    // 0.3 m/s flowing east
    let east = Environment::from_flags(Some((0.3, 90.0)), None, None, None, 1, 0.03).unwrap();
    handle.set_environment(east).unwrap();
    let cfg =
        ShmFleetConfig::one_robot_per_worker(&instance, worker_bin(), &specs, [0.0, 0.0], 0.0);
    let backend = shm::spawn(cfg, backend).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    next_event(&mut events, deadline, |e| {
        matches!(e, FleetEvent::RobotUp { .. })
    })
    .await;
    let (pid, args) = worker_process(&instance).expect("the worker runs");
    let sea: Vec<&String> = args
        .iter()
        .filter(|a| {
            [
                "--current",
                "--tide",
                "--wind",
                "--gusts",
                "--wind-seed",
                "--leeway",
            ]
            .iter()
            .any(|f| a.starts_with(f))
        })
        .collect();
    assert_eq!(sea, ["--current=0.3@90"], "{args:?}");
    let mut snap = handle.snapshot.clone();
    estimate_settles(&mut snap, [0.3, 0.0]).await;

    // changed while it runs: 0.4 m/s flowing north, and a wind
    let north =
        Environment::from_flags(Some((0.4, 0.0)), None, Some((6.0, 200.0)), None, 1, 0.03).unwrap();
    handle.set_environment(north).unwrap();
    estimate_settles(&mut snap, [0.0, 0.4]).await;

    // kill -9 it: the new worker is started in the sea state of now
    // the odometer starts again from 0 in the new worker (its clock goes on from the fleet's)
    let distance_before = snap.borrow().robots[0].distance_m;
    assert!(distance_before > 0.0, "it kept station in the current");
    let killed = std::process::Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    next_event(&mut events, deadline, |e| {
        matches!(e, FleetEvent::RobotLost { .. })
    })
    .await;
    next_event(&mut events, deadline, |e| {
        matches!(e, FleetEvent::RobotUp { .. })
    })
    .await;
    let (again, args) = worker_process(&instance).expect("the worker runs again");
    assert_ne!(again, pid);
    assert!(
        args.iter().any(|a| a == "--current=0.4@0") && args.iter().any(|a| a == "--wind=6@200"),
        "{args:?}"
    );
    assert!(!args.iter().any(|a| a == "--current=0.3@90"), "{args:?}");
    // its own estimate, from nothing (a new process), settles on the current of now
    while snap.borrow_and_update().robots[0].distance_m >= distance_before {
        tokio::time::timeout(Duration::from_secs(10), snap.changed())
            .await
            .expect("a state of the new worker")
            .unwrap();
    }
    estimate_settles(&mut snap, [0.0, 0.4]).await;
    backend.stop();
}

/// A worker the backend re-attaches to (its sea state unknown: started by an earlier
/// mothership) is sent the live one as soon as it is up, once; each change is sent once more,
/// and setting the one in force sends nothing. (The worker is played by the test over real
/// iceoryx2 ports.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_re_attached_worker_is_sent_the_sea_state_once_it_is_up_and_each_change_once() {
    use skimmer_proto::sea::Environment;
    use skimmer_proto::shm::{CommandKind, RobotMode, RobotState};
    let first = Environment::from_flags(Some((0.3, 60.0)), None, None, None, 1, 0.03).unwrap();
    // (every field bound: the node, the event stream and the fixture live to the test's end)
    let Played {
        worker,
        _node,
        handle,
        backend,
        _events,
        _fx,
    } = played_worker("fe", Some(first));
    let mut seq = 0;
    // plays the worker for `for_`, a state every 20 ms (it stays up); returns the sea states
    // it was sent
    let mut play = |for_: Duration| {
        let until = Instant::now() + for_;
        let mut got = Vec::new();
        while Instant::now() < until {
            seq += 1;
            let idle = RobotState {
                mode: RobotMode::Idle as u32,
                ..RobotState::default()
            };
            send_state(&worker, seq, idle);
            while let Some(c) = worker.commands.receive().unwrap() {
                if c.kind == CommandKind::SetEnvironment as u32 {
                    got.push(c.sea);
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        got
    };
    assert_eq!(play(Duration::from_millis(600)), [first]);
    let second =
        Environment::from_flags(None, None, Some((6.0, 200.0)), Some((1.5, 4.0)), 3, 0.02).unwrap();
    handle.set_environment(second).unwrap();
    assert_eq!(play(Duration::from_millis(400)), [second]);
    handle.set_environment(second).unwrap();
    assert_eq!(play(Duration::from_millis(300)), []);
    // out of its domain: refused, nothing sent
    let mut bad = second;
    bad.leeway = 0.5;
    let e = handle.set_environment(bad).unwrap_err();
    assert_eq!(e.to_string(), "environment.leeway: must be within 0–0.1");
    assert_eq!(handle.environment(), second);
    assert_eq!(play(Duration::from_millis(300)), []);
    backend.stop();
}

/// With one berth, three robots back from their runs at about the same time unload one at a
/// time, in the order they came within the dock's approach radius; the others are queued at
/// waiting points (mode `waiting` once there); every run finishes, and each robot parks where it
/// started.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_one_berth_robots_unload_one_at_a_time_in_queue_order() {
    use skimmer_proto::shm::RobotMode;
    use skimmer_server::fleet::dock::APPROACH_M;
    let instance = format!("fd{}", std::process::id());
    let _fx = Fixture {
        instance: instance.clone(),
    };
    let specs = robots(3);
    let (handle, backend, mut events) = fleet::channels(specs.clone());
    let mut cfg =
        ShmFleetConfig::one_robot_per_worker(&instance, worker_bin(), &specs, [0.0, 0.0], 10.0);
    cfg.berths = 1;
    let starts: Vec<[f64; 2]> = cfg
        .workers
        .iter()
        .map(|w| [w.starts[0][0], w.starts[0][1]])
        .collect();
    let backend = shm::spawn(cfg, backend).unwrap();
    let deadline = Instant::now() + Duration::from_secs(150);
    let mut snap = handle.snapshot.clone();
    wait_all_up(&mut snap, Duration::from_secs(20)).await;
    // the runs, each sent again until its robot is seen on it: the fleet does not promise
    // delivery (the mission core requeues a run whose robot idles without it; in two runs of
    // the whole suite one StartRun of three was never acted on, and the cause is not known)
    let started = |snap: &fleet::FleetSnapshot, i: usize| {
        snap.robots[i].run_id.map(|r| r.0) == Some(21 + i as u64)
    };
    for attempt in 0..10 {
        for (i, y) in [20.0, 40.0, 60.0].into_iter().enumerate() {
            if attempt == 0 || !started(&snap.borrow(), i) {
                handle
                    .send(FleetCommand::StartRun {
                        robot_id: format!("r{}", i + 1),
                        run: run(21 + i as u64, y),
                    })
                    .unwrap();
            }
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        if (0..3).all(|i| started(&snap.borrow(), i)) {
            if attempt > 0 {
                eprintln!("a StartRun was sent {} times", attempt + 1);
            }
            break;
        }
    }
    // watch the snapshots: who asks first (back within the approach radius), who unloads when
    let (mut asked, mut unloaded) = (Vec::new(), Vec::new());
    let (mut waited, mut most_unloading) = (Vec::new(), 0);
    let mut finished = 0;
    let mut modes = [RobotMode::Idle; 3];
    while finished < 3 {
        tokio::select! {
            ev = next_event(&mut events, deadline, |e| matches!(e, FleetEvent::RunFinished { .. })) => {
                let _ = ev;
                finished += 1;
            }
            r = tokio::time::timeout(Duration::from_secs(20), snap.changed()) => {
                r.unwrap().unwrap();
                let s = snap.borrow().clone();
                let mut unloading = 0;
                for (i, r) in s.robots.iter().enumerate() {
                    if r.mode != modes[i] {
                        modes[i] = r.mode;
                        eprintln!("{} {:?} at {:.1} s ({:.1}, {:.1})", r.robot_id, r.mode, r.sim_time_s, r.x, r.y);
                    }
                    let id = r.robot_id.clone();
                    let near = r.x.hypot(r.y) < APPROACH_M;
                    if r.mode == RobotMode::Returning && near && !asked.contains(&id) {
                        asked.push(id.clone());
                    }
                    if r.mode == RobotMode::Unloading {
                        unloading += 1;
                        if !unloaded.contains(&id) {
                            unloaded.push(id.clone());
                        }
                    }
                    if r.mode == RobotMode::Waiting && !waited.contains(&id) {
                        waited.push(id);
                    }
                }
                most_unloading = most_unloading.max(unloading);
            }
        }
    }
    eprintln!("asked {asked:?}, unloaded {unloaded:?}, waited {waited:?}");
    assert_eq!(
        most_unloading, 1,
        "one berth: one robot unloading at a time"
    );
    assert_eq!(unloaded.len(), 3, "{unloaded:?}");
    assert_eq!(unloaded, asked, "unloaded in the order they came back");
    // r1 got the berth at once; r2 and r3 were queued, and one at least reached its waiting
    // point (the other may be given the berth on its way there: the points are 80 m out)
    assert!(
        !waited.is_empty() && !waited.contains(&"r1".to_string()),
        "waited: {waited:?}"
    );
    // each parks where it started (arrived within its l_min, 1.5 m, as at every waypoint)
    let t0 = Instant::now();
    loop {
        let parked = {
            let s = snap.borrow();
            s.robots
                .iter()
                .zip(&starts)
                .all(|(r, p)| r.mode == RobotMode::Idle && (r.x - p[0]).hypot(r.y - p[1]) < 2.0)
        };
        if parked {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "not parked: {:?}",
            snap.borrow().robots
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    backend.stop();
}

/// Headless, every worker stays within the lockstep's window of the slowest robot: the fleet's
/// robots share one clock. (Twice it did not hold and nothing failed: `Hold::base` lifted the
/// limit whenever no round was awaited, and before that a worker the busy machine did not
/// schedule for 150 ms was left out of the slowest; the robots drifted hundreds of seconds of
/// sim time apart and a headless mission flew a schedule no time scale gives.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn headless_workers_keep_within_the_lockstep_window_of_one_another() {
    let instance = format!("fl{}", std::process::id());
    let _fx = Fixture {
        instance: instance.clone(),
    };
    let specs = robots(3);
    let (handle, backend, _events) = fleet::channels(specs.clone());
    let cfg =
        ShmFleetConfig::one_robot_per_worker(&instance, worker_bin(), &specs, [0.0, 0.0], 0.0);
    let backend = shm::spawn(cfg, backend).unwrap();
    let mut snap = handle.snapshot.clone();
    wait_all_up(&mut snap, Duration::from_secs(20)).await;
    // two of the three fly runs (the third idles), for 3 s of wall time
    for i in 0..2 {
        handle
            .send(FleetCommand::StartRun {
                robot_id: format!("r{}", i + 1),
                run: run(31 + i as u64, 20.0 + 20.0 * i as f64),
            })
            .unwrap();
    }
    let t0 = Instant::now();
    let (mut widest, mut samples) = (0.0_f64, 0);
    let mut first = None;
    let mut last = 0.0;
    let mut start_hi = None;
    while t0.elapsed() < Duration::from_secs(3) {
        tokio::time::sleep(Duration::from_millis(10)).await;
        let s = snap.borrow();
        let times: Vec<f64> = s.robots.iter().map(|r| r.sim_time_s).collect();
        let lo = times.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // from when the slowest has caught up with where the fastest was once all had stepped:
        // a worker runs unbounded until its first heartbeat, a few milliseconds of wall time
        // (1.3–2.1 s of sim time seen here), and is then held until the others reach it
        if times.iter().any(|t| *t <= 0.0) {
            continue;
        }
        let caught_up = *start_hi.get_or_insert(hi);
        if lo < caught_up {
            continue;
        }
        widest = widest.max(hi - lo);
        samples += 1;
        first.get_or_insert(lo);
        last = lo;
    }
    backend.stop();
    let advanced = last - first.unwrap_or(0.0);
    eprintln!(
        "FIGURE lockstep: widest spread of the robots' sim times {widest:.3} s over {samples} \
         samples, the slowest advanced {advanced:.0} s of sim time in 3 s"
    );
    // the window, and a state batch's span for the slowest's newest state
    assert!(
        widest <= shm::LOCKSTEP_WINDOW_S + 0.1,
        "the robots' clocks {widest} s apart"
    );
    // and the lockstep let them on: headless is many times real time even in a debug build
    assert!(advanced > 30.0, "the fleet's clock went on {advanced} s");
}
