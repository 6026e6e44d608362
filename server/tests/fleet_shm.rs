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
    let cfg =
        ShmFleetConfig::one_robot_per_worker(&instance, worker_bin(), &specs, [0.0, 0.0], 0.0);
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
    while !snap.borrow().robots.iter().all(|r| r.health == Health::Up) {
        tokio::time::timeout(Duration::from_secs(10), snap.changed())
            .await
            .unwrap()
            .unwrap();
    }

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

/// A worker of another build, played by the test over real iceoryx2 ports (its node is alive
/// before the backend starts, so the backend re-attaches to it instead of spawning one): a batch
/// with a mode this build does not know is dropped whole and counted, and never marks the robot
/// up or idle; a valid batch is taken.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_with_an_unknown_mode_is_rejected_counted_and_changes_no_robot() {
    use skimmer_proto::shm::{RobotMode, RobotState, WorkerPorts};
    let instance = format!("fb{}", std::process::id());
    let _fx = Fixture {
        instance: instance.clone(),
    };
    let cfg = skimmer_proto::shm::config(&instance).unwrap();
    let worker_node = skimmer_proto::shm::node(&cfg, "worker/w1").unwrap();
    let worker = WorkerPorts::open(&worker_node, "w1", 1).unwrap();
    let specs = robots(1);
    let (handle, backend, _events) = fleet::channels(specs.clone());
    let config = ShmFleetConfig {
        instance: instance.clone(),
        worker_bin: worker_bin(),
        workers: vec![shm::WorkerSpec {
            worker_id: "w1".into(),
            robots: specs,
            starts: vec![[0.0, 0.0, 0.0]],
        }],
        time_scale: 1.0,
        worker_args: Vec::new(),
    };
    let backend = shm::spawn(config, backend).unwrap();
    // pid 0: were the backend to restart this worker, it would have no process to kill
    let send = |seq: u64, mode: u32, x: f64| {
        let mut s = worker.state.loan_slice_uninit(1).unwrap();
        s.user_header_mut().seq = seq;
        s.user_header_mut().pid = 0;
        let s = s.write_from_fn(|_| RobotState {
            mode,
            x,
            ..RobotState::default()
        });
        s.send().unwrap();
        worker.to_server.notify().unwrap();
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

    send(3, 7, 7.0);
    let s = wait_for("the second rejection", &|s| s.bad_batches == 2).await;
    assert_eq!(s.states_received, 1);
    assert_eq!(s.robots[0].mode, RobotMode::Sweeping);
    assert_eq!(s.robots[0].x, 6.0);
    backend.stop();
}
