//! `sim-worker run` as a real process, with the test acting as the mothership over iceoryx2.
//! Each test has its own iceoryx2 instance and removes its files at the end.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use skimmer_proto::shm::{
    self, BatchHeader, Command, CommandKind, EventKind, Heartbeat, RobotEvent, RobotMode,
    RobotState, ServerPorts,
};
use skimmer_sim::agent::example_zigzag_run;
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

static NEXT: AtomicU32 = AtomicU32::new(0);

/// The test's side: server ports, the worker process, and everything received.
struct Mothership {
    instance: String,
    child: Child,
    ports: Option<ServerPorts>,
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    heartbeats: bool,
    /// the heartbeats' `sim_time_limit_s` (0: none)
    sim_limit_s: f64,
    hb_seq: u64,
    cmd_seq: u64,
    newest_seq: u64,
    batches: u64,
    /// control steps per batch seen: every (steps − previous steps) of consecutive batches
    steps_per_batch: std::collections::BTreeSet<u64>,
    last_header: BatchHeader,
    events: Vec<RobotEvent>,
    /// the newest state of each robot
    last: Vec<RobotState>,
    /// each robot's modes, in order of appearance
    modes: Vec<Vec<RobotMode>>,
}

impl Mothership {
    fn start(args: &[&str]) -> Self {
        let instance = format!(
            "wt{}{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        );
        shm::remove_instance_files(&instance);
        let cfg = shm::config(&instance).unwrap();
        let node = shm::node(&cfg, "mothership").unwrap();
        let worker_id = args
            .windows(2)
            .find(|w| w[0] == "--robot-id" || w[0] == "--worker-id")
            .map(|w| w[1])
            .unwrap();
        // the server's ports exist before the worker publishes anything (no history)
        let ports = ServerPorts::open(&node, worker_id).unwrap();
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_sim-worker"))
            .arg("run")
            .args(["--instance", &instance])
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut m = Self {
            instance,
            child,
            ports: Some(ports),
            _node: node,
            heartbeats: true,
            sim_limit_s: 0.0,
            hb_seq: 0,
            cmd_seq: 0,
            newest_seq: 0,
            batches: 0,
            steps_per_batch: Default::default(),
            last_header: BatchHeader::default(),
            events: Vec::new(),
            last: Vec::new(),
            modes: Vec::new(),
        };
        // commands sent before the worker's subscriber exists are lost (no history): wait for
        // WorkerReady and a first batch
        m.pump_until("WorkerReady", LIMIT, |m| {
            m.has(EventKind::WorkerReady) && !m.last.is_empty()
        });
        m
    }

    fn ports(&self) -> &ServerPorts {
        self.ports.as_ref().unwrap()
    }

    fn heartbeat(&mut self) {
        self.hb_seq += 1;
        let hb = Heartbeat {
            seq: self.hb_seq,
            send_unix_ns: shm::unix_ns(),
            acked_state_seq: self.newest_seq,
            sim_time_limit_s: self.sim_limit_s,
        };
        self.ports().heartbeats.send_copy(hb).unwrap();
        self.ports().to_worker.notify().unwrap();
    }

    fn command(&mut self, fill: impl FnOnce(&mut Command)) {
        self.cmd_seq += 1;
        let mut s = self.ports().commands.loan().unwrap();
        s.payload_mut().seq = self.cmd_seq;
        fill(s.payload_mut());
        s.send().unwrap();
        self.ports().to_worker.notify().unwrap();
    }

    /// Receives (and heartbeats, if on) until `done`, or fails after `limit` of wall time.
    fn pump_until(&mut self, what: &str, limit: Duration, mut done: impl FnMut(&Self) -> bool) {
        let t0 = Instant::now();
        let mut last_hb = Instant::now() - Duration::from_secs(1);
        loop {
            if done(self) {
                return;
            }
            assert!(
                t0.elapsed() < limit,
                "{what}: not within {limit:?}; events {:?}, modes {:?}",
                self.events.iter().map(|e| e.kind).collect::<Vec<_>>(),
                self.modes
            );
            // an error here is EINTR (another test's child exiting sends us SIGCHLD): the
            // receive below and the time limit above cover it
            let _ = self
                .ports()
                .to_server
                .timed_wait(|_| {}, Duration::from_millis(5));
            let mut fresh = false;
            while let Some(b) = self.ports().state.receive().unwrap() {
                fresh = true;
                self.batches += 1;
                self.newest_seq = self.newest_seq.max(b.user_header().seq);
                let h = *b.user_header();
                if h.seq == self.last_header.seq + 1 {
                    self.steps_per_batch
                        .insert(h.steps - self.last_header.steps);
                }
                self.last_header = h;
                for s in b.payload() {
                    let i = s.robot_index as usize;
                    if self.last.len() <= i {
                        self.last.resize(i + 1, RobotState::default());
                        self.modes.resize(i + 1, Vec::new());
                    }
                    self.last[i] = *s;
                    let m = RobotMode::try_from(s.mode).expect("a mode this build knows");
                    if self.modes[i].last() != Some(&m) {
                        self.modes[i].push(m);
                    }
                }
            }
            while let Some(e) = self.ports().events.receive().unwrap() {
                self.events.push(*e);
            }
            if self.heartbeats && (fresh || last_hb.elapsed() > Duration::from_millis(5)) {
                self.heartbeat();
                last_hb = Instant::now();
            }
        }
    }

    fn events_of(&self, kind: EventKind) -> Vec<RobotEvent> {
        self.events
            .iter()
            .filter(|e| e.kind == kind as u32)
            .copied()
            .collect()
    }

    fn has(&self, kind: EventKind) -> bool {
        self.events.iter().any(|e| e.kind == kind as u32)
    }

    fn finished(&self, robot: u32) -> bool {
        self.events
            .iter()
            .any(|e| e.kind == EventKind::RunFinished as u32 && e.robot_index == robot)
    }

    /// Waits for the process to end (bounded) and returns its exit code.
    fn wait_exit(&mut self, limit: Duration) -> Option<i32> {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st.code();
            }
            if t0.elapsed() > limit {
                let _ = self.child.kill();
                panic!("worker did not exit within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn shutdown(mut self) {
        self.command(|c| c.kind = CommandKind::Shutdown as u32);
        assert_eq!(self.wait_exit(Duration::from_secs(5)), Some(0));
    }
}

impl Drop for Mothership {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        self.ports = None;
        shm::remove_instance_files(&self.instance);
    }
}

/// [`example_zigzag_run`].
fn zigzag(c: &mut Command, robot: u32, run_id: u64) {
    example_zigzag_run(c, robot, run_id);
}
const LIMIT: Duration = Duration::from_secs(20);

fn waypoints_reached(m: &Mothership, robot: u32) -> Vec<u32> {
    m.events_of(EventKind::WaypointReached)
        .iter()
        .filter(|e| e.robot_index == robot)
        .map(|e| e.waypoint)
        .collect()
}

#[test]
fn zigzag_run_at_time_scale_0_then_shutdown() {
    let t0 = Instant::now();
    let mut m = Mothership::start(&["--robot-id", "r1", "--time-scale", "0"]);
    assert_eq!(m.events_of(EventKind::WorkerReady)[0].value, 1.0);
    m.command(|c| zigzag(c, 0, 11));
    m.pump_until("RunFinished", LIMIT, |m| m.finished(0));
    m.pump_until("idle", LIMIT, |m| {
        m.modes[0].last() == Some(&RobotMode::Idle)
    });
    use RobotMode::*;
    assert_eq!(
        m.modes[0],
        [Idle, Transiting, Sweeping, Returning, Unloading, Idle]
    );
    assert!(m.has(EventKind::RunStarted));
    assert_eq!(waypoints_reached(&m, 0), [1, 2, 3, 4, 5]);
    let fin = m.events_of(EventKind::RunFinished)[0];
    assert_eq!(fin.run_id, 11);
    let s = m.last[0];
    assert!(
        s.x.hypot(s.y) < 1.0,
        "within l_min of the mothership: {s:?}"
    );
    assert!(
        (80.0..100.0).contains(&s.distance_m),
        "odometer {}",
        s.distance_m
    );
    // headless default: a batch every 4 control steps; each robot still steps every 5 ms
    assert_eq!(m.steps_per_batch, [4].into(), "steps between batches");
    assert_eq!(s.step, m.last_header.steps);
    assert!((s.sim_time_s - s.step as f64 * 0.005).abs() < 1e-9);
    eprintln!(
        "zigzag: {:.1} s sim in {:.2} s wall, {} batches, {:.1} m, {:.0} J",
        s.sim_time_s,
        t0.elapsed().as_secs_f64(),
        m.newest_seq,
        s.distance_m,
        s.energy_j
    );
    m.shutdown();
}

/// Headless, the mothership's lockstep: the robots never step past the heartbeats' sim-time
/// limit, and a restarted worker's clock starts where it is told.
#[test]
fn headless_robots_stop_at_the_sim_time_limit_and_the_clock_starts_where_told() {
    let mut m = Mothership::start(&[
        "--robot-id",
        "r1",
        "--time-scale",
        "0",
        "--clock-start-s",
        "100",
        // at time scale 0 the link's silence is wall time: a test process starved for 1.5 s
        // on a loaded machine (the whole suite in parallel) lost the link, the robot held
        // station, and the run finished late (231.1 s). This test is of the lockstep, not of
        // the link (`link_loss_holds_returns_and_recovers` is)
        "--link-min-wall-s",
        "30",
    ]);
    m.sim_limit_s = 103.0;
    m.command(|c| zigzag(c, 0, 12));
    let t0 = Instant::now();
    // well past the time the worker needs for 3 s of sim time (the zigzag's 130 s take 0.5 s)
    m.pump_until("a second of wall time", LIMIT, |_| {
        t0.elapsed() > Duration::from_secs(1)
    });
    let t = m.last[0].sim_time_s;
    assert!(
        (102.9..=103.0).contains(&t),
        "held at {t} s, the limit 103 s"
    );
    assert!(!m.finished(0));
    // the limit lifted: it goes on, its clock from 100 s
    m.sim_limit_s = 0.0;
    m.pump_until("RunFinished", LIMIT, |m| m.finished(0));
    let fin = m.events_of(EventKind::RunFinished)[0];
    assert!(
        (229.0..231.0).contains(&fin.sim_time_s),
        "129.6 s after 100 s: {} (link lost {} times)",
        fin.sim_time_s,
        m.events_of(EventKind::LinkLost).len()
    );
    m.shutdown();
}

#[test]
fn pause_holds_and_resume_finishes() {
    let mut m = Mothership::start(&["--robot-id", "r3", "--time-scale", "0"]);
    m.command(|c| zigzag(c, 0, 13));
    m.pump_until("sweeping", LIMIT, |m| {
        m.modes.first().and_then(|v| v.last()) == Some(&RobotMode::Sweeping)
    });
    m.command(|c| c.kind = CommandKind::Pause as u32);
    m.pump_until("Paused", LIMIT, |m| m.has(EventKind::Paused));
    let p = m.events_of(EventKind::Paused)[0];
    let mut worst: f64 = 0.0;
    m.pump_until("60 s paused", LIMIT, |m| {
        let s = m.last[0];
        // the batch read with the Paused event may be from the step before it (the event goes
        // out as the command is taken, the batch of the step before can still be in the queue)
        if s.sim_time_s <= p.sim_time_s {
            return false;
        }
        assert_eq!(RobotMode::try_from(s.mode), Ok(RobotMode::Paused));
        worst = worst.max((s.x - p.x).hypot(s.y - p.y));
        s.sim_time_s > p.sim_time_s + 60.0
    });
    assert!(worst < 2.0, "{worst} m from the hold point");
    m.command(|c| c.kind = CommandKind::Resume as u32);
    m.pump_until("RunFinished", LIMIT, |m| m.finished(0));
    assert!(m.has(EventKind::Resumed));
    assert_eq!(waypoints_reached(&m, 0), [1, 2, 3, 4, 5]);
    eprintln!("pause: worst {worst:.3} m from the hold point over 60 s");
    m.shutdown();
}

#[test]
fn link_loss_holds_returns_and_recovers() {
    let mut m = Mothership::start(&[
        "--robot-id",
        "r4",
        "--time-scale",
        "50",
        "--link-return-after-s",
        "5",
        // 1.5 s of sim time is 30 ms of wall time at 50×: no wall-clock floor for this test
        "--link-min-wall-s",
        "0",
    ]);
    m.command(|c| zigzag(c, 0, 14));
    m.pump_until("sweeping", LIMIT, |m| {
        m.modes.first().and_then(|v| v.last()) == Some(&RobotMode::Sweeping)
    });
    m.heartbeat();
    let t_hb = m.last[0].sim_time_s;
    m.heartbeats = false;
    m.pump_until("LinkLost", LIMIT, |m| m.has(EventKind::LinkLost));
    let lost = m.events_of(EventKind::LinkLost)[0];
    let after = lost.sim_time_s - t_hb;
    // 1.5 s of wall time × 50; in sim time give or take the worker's pacing jitter and the
    // test's wake-up latency (at 50×, 1 s sim = 20 ms wall)
    assert!(
        (1.3..3.5).contains(&after),
        "LinkLost {after} s after the heartbeat"
    );
    let mut worst: f64 = 0.0;
    m.pump_until("returning", LIMIT, |m| {
        let s = m.last[0];
        if RobotMode::try_from(s.mode) == Ok(RobotMode::LinkLost) {
            worst = worst.max((s.x - lost.x).hypot(s.y - lost.y));
        }
        m.modes[0].last() == Some(&RobotMode::Returning)
    });
    assert!(worst < 2.0, "held within {worst} m");
    let t_ret = m.last[0].sim_time_s - lost.sim_time_s;
    // the link is checked once per wake, and a late wake runs up to 64 steps (0.32 s) at once
    assert!(
        (4.6..7.0).contains(&t_ret),
        "returning {t_ret} s after LinkLost"
    );
    m.heartbeats = true;
    m.pump_until("LinkRestored", LIMIT, |m| m.has(EventKind::LinkRestored));
    m.pump_until("RunFinished", LIMIT, |m| m.finished(0));
    assert_eq!(waypoints_reached(&m, 0), [1, 2, 3, 4, 5]);
    eprintln!(
        "link loss: LinkLost {after:.2} s (sim) after the last heartbeat, held within {worst:.3} m, \
         returning {t_ret:.2} s later"
    );
    m.shutdown();
}

#[test]
fn three_robots_in_one_process() {
    let mut m = Mothership::start(&[
        "--worker-id",
        "w3",
        "--robots",
        "3",
        "--time-scale",
        "0",
        "--state-every",
        "1",
        "--start",
        "0,0,0",
    ]);
    assert_eq!(m.events_of(EventKind::WorkerReady)[0].value, 3.0);
    for r in 0..3 {
        m.command(|c| zigzag(c, r, 20 + u64::from(r)));
    }
    m.pump_until("three RunFinished", LIMIT, |m| {
        (0..3).all(|r| m.finished(r))
    });
    for r in 0..3u32 {
        assert_eq!(waypoints_reached(&m, r), [1, 2, 3, 4, 5]);
        let fin = m
            .events_of(EventKind::RunFinished)
            .into_iter()
            .find(|e| e.robot_index == r)
            .unwrap();
        assert_eq!(fin.run_id, 20 + u64::from(r));
        let s = m.last[r as usize];
        assert!(
            (80.0..100.0).contains(&s.distance_m),
            "odometer {}",
            s.distance_m
        );
    }
    assert_eq!(m.steps_per_batch, [1].into(), "--state-every 1: every step");
    m.shutdown();
}

/// The scheduling policy of `pid`'s main thread (field 41 of /proc/PID/stat; 1 is SCHED_FIFO).
fn policy(pid: u32) -> u32 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // fields after the parenthesised command name, which may contain spaces
    let rest = &stat[stat.rfind(')').unwrap() + 2..];
    rest.split(' ').nth(41 - 3).unwrap().parse().unwrap()
}

/// Whether this process may ask for SCHED_FIFO (root, or RLIMIT_RTPRIO ≥ the worker's 10).
fn may_use_fifo() -> bool {
    std::process::Command::new("chrt")
        .args(["-f", "10", "true"])
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn control_thread_is_sched_fifo_in_real_time_only() {
    let fifo = may_use_fifo();
    let m = Mothership::start(&["--robot-id", "rt1", "--time-scale", "1"]);
    assert_eq!(
        policy(m.child.id()),
        if fifo { 1 } else { 0 },
        "time scale 1"
    );
    m.shutdown();
    let m = Mothership::start(&[
        "--robot-id",
        "rt2",
        "--time-scale",
        "1",
        "--rt-priority",
        "0",
    ]);
    assert_eq!(policy(m.child.id()), 0, "--rt-priority 0");
    m.shutdown();
    let m = Mothership::start(&["--robot-id", "rt3", "--time-scale", "0"]);
    assert_eq!(policy(m.child.id()), 0, "time scale 0 never asks");
    m.shutdown();
    eprintln!("SCHED_FIFO permitted here: {fifo}");
}

#[test]
fn invalid_commands_rejected_and_sigterm_exits_0() {
    let mut m = Mothership::start(&["--robot-id", "r5", "--time-scale", "10"]);
    m.command(|c| {
        zigzag(c, 0, 15);
        c.waypoint_count = 1;
    });
    m.command(|c| {
        zigzag(c, 0, 16);
        c.l_min_m = 0.0;
    });
    m.command(|c| zigzag(c, 5, 17)); // no robot 5
    m.pump_until("3 CommandRejected", LIMIT, |m| {
        m.events_of(EventKind::CommandRejected).len() == 3
    });
    assert!(
        m.events_of(EventKind::CommandRejected)
            .iter()
            .all(|e| e.value == f64::from(CommandKind::StartRun as u32))
    );
    assert!(!m.has(EventKind::RunStarted));
    assert_eq!(m.last[0].mode, RobotMode::Idle as u32);
    let st = std::process::Command::new("kill")
        .args(["-TERM", &m.child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(m.wait_exit(Duration::from_secs(5)), Some(0));
}

#[test]
fn bad_arguments_exit_non_zero_with_one_line() {
    let bin = env!("CARGO_BIN_EXE_sim-worker");
    for args in [
        &["run"][..],
        &["run", "--robot-id", "a b"],
        &["run", "--robot-id", "r", "--instance", "a/b"],
        &["run", "--robots", "2"],
        &["run", "--robot-id", "r", "--time-scale", "-1"],
        &["run", "--robot-id", "r", "--start", "1,2"],
    ] {
        let out = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.trim().is_empty(), "{args:?}");
    }
}
