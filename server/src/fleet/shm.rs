//! The fleet backend: `sim-worker` processes, spawned and supervised here, talking to the
//! mothership over iceoryx2 shared memory.
//!
//! All iceoryx2 ports live on one plain thread ([`spawn`]), which sleeps in a WaitSet until a
//! worker notifies it or the housekeeping interval fires. It turns state batches into the
//! [`FleetSnapshot`] watch (published at most every [`SNAPSHOT_PERIOD`]), worker events into
//! [`FleetEvent`]s, and [`FleetCommand`]s from tokio into shared-memory commands; it sends each
//! worker a heartbeat every [`HEARTBEAT_PERIOD`] (more often above time scale 1, see [`periods`],
//! and sooner at time scale 0, as flow-control
//! acknowledgement), and notices a dead or silent worker within [`LOST_AFTER`] — its process
//! exited, iceoryx2 reports its node dead, or its state stream went silent — then cleans up its
//! stale resources and restarts it at the robot's last pose.

use super::{FleetBackend, FleetCommand, FleetEvent, FleetSnapshot, Health, RobotTelemetry};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use skimmer_proto::RobotSpec;
use skimmer_proto::shm::{
    self, Command, CommandKind, EventKind, RobotEvent, RobotMode, RobotState, ServerPorts,
};
use std::path::PathBuf;
use std::process::{Child, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often each worker hears from the mothership at time scale ≤ 1 (its link-loss timer is
/// 1.5 s).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);
/// Housekeeping interval at time scale ≤ 1: commands, heartbeats, liveness checks.
pub const TICK: Duration = Duration::from_millis(10);
/// Simulated time between heartbeats at time scales above 1: a worker counts its link's silence
/// in simulated time, so the mothership must speak up more often in wall time as the simulation
/// runs faster (else a worker at 20× would see 2 s of silence between two 100 ms heartbeats).
pub const HEARTBEAT_SIM_PERIOD_S: f64 = 0.25;

/// Heartbeat period and housekeeping tick (wall time) for a worker time scale.
pub fn periods(time_scale: f64) -> (Duration, Duration) {
    if time_scale <= 1.0 {
        return (HEARTBEAT_PERIOD, TICK);
    }
    let hb = Duration::from_secs_f64((HEARTBEAT_SIM_PERIOD_S / time_scale).clamp(0.001, 0.1));
    (hb, hb.min(TICK))
}
/// A worker silent for this long (wall time) is lost.
pub const LOST_AFTER: Duration = Duration::from_millis(400);
/// Grace period after (re)starting a worker before silence counts against it.
pub const START_GRACE: Duration = Duration::from_secs(10);
/// A restarted worker that exits again is restarted no sooner than this after its last start.
pub const RESTART_BACKOFF: Duration = Duration::from_secs(1);
/// The snapshot watch is republished at most this often (WebSocket clients read at ≤ 100 Hz).
pub const SNAPSHOT_PERIOD: Duration = Duration::from_millis(5);
/// At time scale 0, acknowledge a worker's batches once it is this many ahead of the last ack.
pub const ACK_EVERY: u64 = 16;

/// One worker process and the robots it hosts.
#[derive(Debug, Clone)]
pub struct WorkerSpec {
    /// worker id (service names); for a one-robot worker, the robot's id
    pub worker_id: String,
    /// robots, in batch-index order
    pub robots: Vec<RobotSpec>,
    /// start pose of each robot (x [m], y [m], θ [rad])
    pub starts: Vec<[f64; 3]>,
}

/// How the backend runs.
#[derive(Debug, Clone)]
pub struct ShmFleetConfig {
    /// iceoryx2 instance (isolates fleets and tests from one another)
    pub instance: String,
    /// the `sim-worker` executable
    pub worker_bin: PathBuf,
    /// the workers to spawn (or re-attach to, when already running)
    pub workers: Vec<WorkerSpec>,
    /// `--time-scale` for the workers (0: as fast as the mothership keeps up)
    pub time_scale: f64,
    /// extra arguments for every worker (e.g. `--link-timeout-s 1.5`)
    pub worker_args: Vec<String>,
}

impl ShmFleetConfig {
    /// One worker per robot, robots lined up 4 m apart east of `origin`, heading north.
    pub fn one_robot_per_worker(
        instance: &str,
        worker_bin: PathBuf,
        robots: &[RobotSpec],
        origin: [f64; 2],
        time_scale: f64,
    ) -> Self {
        Self {
            instance: instance.to_string(),
            worker_bin,
            workers: robots
                .iter()
                .enumerate()
                .map(|(i, r)| WorkerSpec {
                    worker_id: r.id.clone(),
                    robots: vec![r.clone()],
                    starts: vec![[
                        origin[0] + 4.0 * i as f64,
                        origin[1],
                        std::f64::consts::FRAC_PI_2,
                    ]],
                })
                .collect(),
            time_scale,
            worker_args: Vec::new(),
        }
    }

    /// Every robot of every worker.
    pub fn robots(&self) -> Vec<RobotSpec> {
        self.workers
            .iter()
            .flat_map(|w| w.robots.iter().cloned())
            .collect()
    }
}

/// The running backend; dropping it (or [`ShmFleet::stop`]) shuts the workers down.
#[derive(Debug)]
pub struct ShmFleet {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ShmFleet {
    /// Stops the workers (Shutdown command, then kill after 2 s) and the thread.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for ShmFleet {
    fn drop(&mut self) {
        self.halt();
    }
}

/// A setup failure of the backend.
#[derive(Debug, thiserror::Error)]
pub enum FleetStartError {
    /// iceoryx2 could not be set up
    #[error("shared memory")]
    Shm(#[from] shm::ShmError),
    /// the worker executable is missing
    #[error("worker executable {0} not found (build sim-worker, or pass --worker-bin)")]
    NoWorkerBin(String),
    /// the thread could not be started
    #[error("cannot start the fleet thread: {0}")]
    Thread(String),
}

/// Starts the backend thread; returns once its ports are open (workers start asynchronously).
pub fn spawn(config: ShmFleetConfig, backend: FleetBackend) -> Result<ShmFleet, FleetStartError> {
    if !config.worker_bin.is_file() {
        return Err(FleetStartError::NoWorkerBin(
            config.worker_bin.display().to_string(),
        ));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let thread_stop = stop.clone();
    let thread = std::thread::Builder::new()
        .name("fleet-iox".into())
        .spawn(move || {
            if let Err(e) = run(config, backend, thread_stop, &ready_tx) {
                let _ = ready_tx.send(Err(e));
            }
        })
        .map_err(|e| FleetStartError::Thread(e.to_string()))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(ShmFleet {
            stop,
            thread: Some(thread),
        }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(FleetStartError::Shm(e))
        }
        Err(_) => {
            let _ = thread.join();
            Err(FleetStartError::Thread(
                "fleet thread ended during start".into(),
            ))
        }
    }
}

/// The mothership's record of one worker.
struct Worker {
    spec: WorkerSpec,
    child: Option<Child>,
    /// pid of a worker re-attached after a mothership restart (not our child), from its batches
    adopted_pid: Option<u32>,
    /// when the worker was (re)started or re-attached
    started: Instant,
    /// wall time of the last state batch
    last_state: Option<Instant>,
    /// newest batch seq received, and the newest acknowledged
    last_seq: u64,
    acked_seq: u64,
    heartbeat_seq: u64,
    command_seq: u64,
    last_heartbeat: Instant,
    deadline_misses: u64,
    steps: u64,
    lost: bool,
    /// a batch with an unknown mode was logged (later ones are only counted)
    bad_mode_logged: bool,
}

/// Index of a robot in the snapshot.
#[derive(Clone, Copy)]
struct Slot {
    worker: usize,
    index: u32,
}

/// Writes state `s` into `r` in place: the ids (and their heap buffers) stay, so ingesting a state
/// allocates nothing. The destructuring is exhaustive: a new field must be handled here.
fn update(r: &mut RobotTelemetry, s: &RobotState, m: RobotMode, publish_ns: u64, now_ns: u64) {
    let RobotTelemetry {
        robot_id: _,
        worker_id: _,
        health,
        mode,
        x,
        y,
        theta,
        v_x,
        v_y,
        omega,
        v_ref,
        omega_ref,
        l_d,
        lookahead,
        u_left,
        u_right,
        trash_on_board_kg,
        capacity_kg,
        run_id,
        waypoint_index,
        waypoint_count,
        sim_time_s,
        publish_unix_ns,
        receive_unix_ns,
    } = r;
    *health = Health::Up;
    *mode = m;
    *x = s.x;
    *y = s.y;
    *theta = s.theta;
    *v_x = s.v_x;
    *v_y = s.v_y;
    *omega = s.omega;
    *v_ref = s.v_ref;
    *omega_ref = s.omega_ref;
    *l_d = s.l_d;
    *lookahead = [s.lookahead_x, s.lookahead_y];
    *u_left = s.u_left;
    *u_right = s.u_right;
    *trash_on_board_kg = s.trash_on_board_kg;
    *capacity_kg = s.capacity_kg;
    *run_id = (s.run_id != 0).then_some(s.run_id);
    *waypoint_index = s.waypoint_index;
    *waypoint_count = s.waypoint_count;
    *sim_time_s = s.sim_time_s;
    *publish_unix_ns = publish_ns;
    *receive_unix_ns = now_ns;
}

/// Copies `src` into `dst`, reusing `dst`'s id buffers (a derived `clone_from` would allocate
/// both ids again).
fn copy_into(dst: &mut RobotTelemetry, src: &RobotTelemetry) {
    let mut robot_id = std::mem::take(&mut dst.robot_id);
    let mut worker_id = std::mem::take(&mut dst.worker_id);
    robot_id.clone_from(&src.robot_id);
    worker_id.clone_from(&src.worker_id);
    // every other field is Copy (a field that is not fails to compile here)
    *dst = RobotTelemetry {
        robot_id,
        worker_id,
        ..*src
    };
}

/// The next snapshot, written into `spare` (the one published before the last) when no reader
/// holds it any more, so that publishing every 5 ms allocates nothing in the steady state.
fn next_snapshot(
    spare: Option<Arc<FleetSnapshot>>,
    robots: &[RobotTelemetry],
    states_received: u64,
    bad_batches: u64,
    workers: &[Worker],
) -> Arc<FleetSnapshot> {
    let mut arc = spare
        .filter(|a| Arc::strong_count(a) == 1 && Arc::weak_count(a) == 0)
        .unwrap_or_default();
    if let Some(snap) = Arc::get_mut(&mut arc) {
        snap.robots.truncate(robots.len());
        let reused = snap.robots.len();
        for (d, r) in snap.robots.iter_mut().zip(robots) {
            copy_into(d, r);
        }
        snap.robots.extend_from_slice(&robots[reused..]);
        snap.states_received = states_received;
        snap.bad_batches = bad_batches;
        snap.deadline_misses = workers.iter().map(|w| w.deadline_misses).sum();
        snap.steps = workers.iter().map(|w| w.steps).sum();
        arc
    } else {
        Arc::new(FleetSnapshot {
            robots: robots.to_vec(),
            states_received,
            deadline_misses: workers.iter().map(|w| w.deadline_misses).sum(),
            steps: workers.iter().map(|w| w.steps).sum(),
            bad_batches,
        })
    }
}

/// Publishes the next snapshot; the one it replaces becomes the `spare` for the next.
fn publish(
    backend: &FleetBackend,
    spare: &mut Option<Arc<FleetSnapshot>>,
    robots: &[RobotTelemetry],
    states_received: u64,
    bad_batches: u64,
    workers: &[Worker],
) {
    let snap = next_snapshot(spare.take(), robots, states_received, bad_batches, workers);
    *spare = Some(backend.snapshot.send_replace(snap));
}

/// A robot before its worker's first state: at its start pose, idle, `starting`.
fn placeholder(robot: &RobotSpec, worker_id: &str, start: [f64; 3]) -> RobotTelemetry {
    let mut t = RobotTelemetry {
        robot_id: robot.id.clone(),
        worker_id: worker_id.to_string(),
        ..RobotTelemetry::default()
    };
    let at_start = RobotState {
        x: start[0],
        y: start[1],
        theta: start[2],
        capacity_kg: robot.capacity_kg,
        ..RobotState::default()
    };
    update(&mut t, &at_start, RobotMode::Idle, 0, 0);
    t.health = Health::Starting;
    t
}

fn spawn_worker(
    config: &ShmFleetConfig,
    spec: &WorkerSpec,
    starts: &[[f64; 3]],
) -> std::io::Result<Child> {
    let mut cmd = std::process::Command::new(&config.worker_bin);
    cmd.arg("run")
        .arg("--instance")
        .arg(&config.instance)
        .arg("--time-scale")
        .arg(config.time_scale.to_string());
    if spec.robots.len() == 1 {
        cmd.arg("--robot-id").arg(&spec.worker_id);
        let s = starts[0];
        cmd.arg("--start")
            .arg(format!("{},{},{}", s[0], s[1], s[2]));
    } else {
        cmd.arg("--worker-id")
            .arg(&spec.worker_id)
            .arg("--robots")
            .arg(spec.robots.len().to_string());
        if let Some(s) = starts.first() {
            cmd.arg("--start")
                .arg(format!("{},{},{}", s[0], s[1], s[2]));
        }
    }
    cmd.args(&config.worker_args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    cmd.spawn()
}

/// Names of the worker nodes iceoryx2 reports alive, and cleans up the dead ones.
fn node_states(cfg: &iceoryx2::config::Config) -> (Vec<String>, Vec<String>) {
    let mut alive = Vec::new();
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        match state {
            NodeState::Alive(v) => {
                if let Some(d) = v.details() {
                    alive.push(d.name().as_str().to_string());
                }
            }
            NodeState::Dead(v) => {
                if let Some(d) = v.details() {
                    dead.push(d.name().as_str().to_string());
                }
                let _ = v.try_remove_stale_resources();
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    });
    (alive, dead)
}

fn run(
    config: ShmFleetConfig,
    mut backend: FleetBackend,
    stop: Arc<AtomicBool>,
    ready: &std::sync::mpsc::Sender<Result<(), shm::ShmError>>,
) -> Result<(), shm::ShmError> {
    let cfg = shm::config(&config.instance)?;
    let node = shm::node(&cfg, "mothership")?;
    // Remains of a crashed earlier run (dead nodes, their stale ports) must not block a start.
    let cleaned = node.try_cleanup_dead_nodes();
    if cleaned.cleanups > 0 {
        tracing::info!(
            cleanups = cleaned.cleanups,
            "removed stale iceoryx2 resources of dead nodes"
        );
    }
    let (alive_nodes, _) = node_states(&cfg);

    let (heartbeat_period, tick_period) = periods(config.time_scale);
    let mut workers = Vec::with_capacity(config.workers.len());
    // the ports stay apart from the bookkeeping: the WaitSet's guards borrow their listeners
    let mut ports = Vec::with_capacity(config.workers.len());
    let mut slots: Vec<Slot> = Vec::new();
    let mut robots: Vec<RobotTelemetry> = Vec::new();
    for (wi, spec) in config.workers.iter().enumerate() {
        ports.push(ServerPorts::open(&node, &spec.worker_id).map_err(|e| {
            if e.0.contains("ExceedsMaxSupportedPublishers") {
                shm::ShmError(format!(
                    "another mothership already runs iceoryx2 instance {:?} (stop it, or pick \
                     another with --instance): {e}",
                    config.instance
                ))
            } else {
                e
            }
        })?);
        let attached = alive_nodes.contains(&shm::names::node(&spec.worker_id));
        let child = if attached {
            tracing::info!(worker = %spec.worker_id, "re-attached to a running worker");
            None
        } else {
            match spawn_worker(&config, spec, &spec.starts) {
                Ok(c) => Some(c),
                Err(e) => {
                    return Err(shm::ShmError(format!(
                        "cannot start worker {}: {e}",
                        spec.worker_id
                    )));
                }
            }
        };
        for (ri, r) in spec.robots.iter().enumerate() {
            slots.push(Slot {
                worker: wi,
                index: ri as u32,
            });
            robots.push(placeholder(
                r,
                &spec.worker_id,
                spec.starts.get(ri).copied().unwrap_or_default(),
            ));
        }
        workers.push(Worker {
            spec: spec.clone(),
            child,
            adopted_pid: None,
            started: Instant::now(),
            last_state: None,
            last_seq: 0,
            acked_seq: 0,
            heartbeat_seq: 0,
            command_seq: 0,
            last_heartbeat: Instant::now() - heartbeat_period,
            deadline_misses: 0,
            steps: 0,
            lost: false,
            bad_mode_logged: false,
        });
    }
    // robot id → slot, for commands
    let robot_slot =
        |id: &str, robots: &[RobotTelemetry]| robots.iter().position(|r| r.robot_id == id);
    // (worker, batch index) → slot, for states
    let mut first_slot = vec![0usize; workers.len()];
    for (i, s) in slots.iter().enumerate().rev() {
        first_slot[s.worker] = i;
    }

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| shm::ShmError(format!("waitset: {e:?}")))?;
    let ports = ports;
    let mut guards = Vec::with_capacity(ports.len());
    for (p, w) in ports.iter().zip(&workers) {
        guards.push(
            waitset
                .attach_notification(&p.to_server)
                .map_err(|e| shm::ShmError(format!("attach {}: {e:?}", w.spec.worker_id)))?,
        );
    }
    let tick = waitset
        .attach_interval(tick_period)
        .map_err(|e| shm::ShmError(format!("attach interval: {e:?}")))?;
    let ids: Vec<WaitSetAttachmentId<ipc::Service>> =
        guards.iter().map(WaitSetAttachmentId::from_guard).collect();
    let _ = ready.send(Ok(()));

    let mut states_received: u64 = 0;
    let mut bad_batches: u64 = 0;
    let mut last_publish = Instant::now() - SNAPSHOT_PERIOD;
    let mut dirty = true;
    // the snapshot published before the last, reused when no reader holds it
    let mut spare: Option<Arc<FleetSnapshot>> = None;
    let mut woken: Vec<usize> = Vec::with_capacity(workers.len());
    let time_scale_zero = config.time_scale == 0.0;
    let mut last_iteration = Instant::now();
    let emit = |backend: &FleetBackend, ev: FleetEvent| {
        let _ = backend.events.send(ev.clone());
        let _ = backend.mission_events.send(ev);
    };

    while !stop.load(Ordering::Relaxed) {
        woken.clear();
        let mut housekeeping = false;
        let result = waitset.wait_and_process_once_with_timeout(
            |id| {
                if let Some(i) = ids.iter().position(|x| *x == id) {
                    woken.push(i);
                } else if id.has_event_from(&tick) {
                    housekeeping = true;
                }
                CallbackProgression::Continue
            },
            tick_period,
        );
        if let Err(e) = result {
            tracing::warn!("waitset: {e:?}");
        }
        let now = Instant::now();
        let now_ns = shm::unix_ns();
        // A mothership that was itself not running (SIGSTOP, a stalled host) heard nothing in
        // that gap: the silence is its own, not the workers'. Count it from now, or healthy
        // workers would be declared lost and restarted (exits and dead nodes still count).
        if now.duration_since(last_iteration) > LOST_AFTER / 2 {
            tracing::warn!(
                gap_ms = now.duration_since(last_iteration).as_millis() as u64,
                "the fleet thread did not run for a while; worker silence counted from now"
            );
            for w in &mut workers {
                if let Some(t) = w.last_state.as_mut() {
                    *t = now;
                }
            }
        }
        last_iteration = now;

        // 1. states and events from the workers that woke us
        for &wi in &woken {
            let w = &mut workers[wi];
            let p = &ports[wi];
            let _ = p.to_server.try_wait(|_| {});
            loop {
                match p.state.receive() {
                    Ok(Some(sample)) => {
                        let batch = sample.user_header();
                        // a batch the killed predecessor of a restarted worker left in the queue
                        // says nothing about the new process: it must not mark the robots up
                        match &w.child {
                            Some(c) if batch.pid != c.id() => continue,
                            Some(_) => {}
                            None => w.adopted_pid = Some(batch.pid),
                        }
                        // a mode this build does not know is no mode: the batch is dropped whole
                        if let Some(bad) = sample
                            .payload()
                            .iter()
                            .find_map(|s| RobotMode::try_from(s.mode).err())
                        {
                            bad_batches += 1;
                            dirty = true;
                            if !w.bad_mode_logged {
                                w.bad_mode_logged = true;
                                tracing::error!(worker = %w.spec.worker_id, pid = batch.pid, "{bad}: state batch dropped (a worker of another version?); further ones are dropped and counted without a log");
                            }
                            continue;
                        }
                        states_received += 1;
                        w.last_state = Some(now);
                        w.last_seq = batch.seq;
                        w.deadline_misses = batch.deadline_misses;
                        w.steps = batch.steps;
                        for s in sample.payload() {
                            let slot = first_slot[wi] + s.robot_index as usize;
                            if let Some(r) = robots.get_mut(slot)
                                && slots.get(slot).is_some_and(|x| x.worker == wi)
                                && let Ok(m) = RobotMode::try_from(s.mode)
                            {
                                update(r, s, m, batch.publish_unix_ns, now_ns);
                            }
                        }
                        dirty = true;
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!(worker = %w.spec.worker_id, "state receive: {e:?}");
                        break;
                    }
                }
            }
            loop {
                match p.events.receive() {
                    Ok(Some(ev)) => {
                        for fe in fleet_events(&ev, first_slot[wi], &robots, &w.spec) {
                            emit(&backend, fe);
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!(worker = %w.spec.worker_id, "event receive: {e:?}");
                        break;
                    }
                }
            }
            if w.lost && w.last_state.is_some() {
                w.lost = false;
            }
            if time_scale_zero && w.last_seq >= w.acked_seq + ACK_EVERY {
                send_heartbeat(w, p);
            }
        }

        // 2. commands from the mothership
        while let Ok(cmd) = backend.commands.try_recv() {
            let Some(slot) = robot_slot(cmd.robot_id(), &robots) else {
                continue;
            };
            let s = slots[slot];
            let w = &mut workers[s.worker];
            let spec = w.spec.robots[s.index as usize].clone();
            if let Err(e) = send_command(w, &ports[s.worker], s.index, &spec, &cmd) {
                tracing::warn!(robot = cmd.robot_id(), "command not sent: {e}");
            }
        }

        // 3. heartbeats and liveness
        if housekeeping || woken.is_empty() {
            // (worker index, whether its robots' loss is news) for each worker to (re)start
            let mut to_restart: Vec<(usize, bool)> = Vec::new();
            for (wi, (w, p)) in workers.iter_mut().zip(&ports).enumerate() {
                if now.duration_since(w.last_heartbeat) >= heartbeat_period {
                    send_heartbeat(w, p);
                }
                let exited = match w.child.as_mut().map(Child::try_wait) {
                    Some(Ok(Some(status))) => Some(status.to_string()),
                    _ => None,
                };
                let silent_since = w.last_state.unwrap_or(w.started);
                let grace = if w.last_state.is_some() {
                    LOST_AFTER
                } else {
                    START_GRACE
                };
                let silent = now.duration_since(silent_since) > grace;
                if !(exited.is_some() || silent) {
                    continue;
                }
                // a worker restarted moments ago gets time to come up (a crash loop backs off)
                if w.lost && now.duration_since(w.started) < RESTART_BACKOFF {
                    continue;
                }
                let why = exited.unwrap_or_else(|| "state stream silent".into());
                if w.lost {
                    tracing::warn!(worker = %w.spec.worker_id, reason = %why, "restarted worker failed; restarting again");
                } else {
                    tracing::warn!(worker = %w.spec.worker_id, reason = %why, "worker lost");
                }
                to_restart.push((wi, !w.lost));
                w.lost = true;
            }
            if !to_restart.is_empty() {
                // clean up the dead nodes' stale ports before restarting their workers
                let _ = node_states(&cfg);
                let _ = node.try_cleanup_dead_nodes();
                // Mark the robots lost and publish that snapshot before the events go out, so
                // that a client who sees `robot_lost` on the WebSocket never reads "up" over REST
                // for a worker that is still being respawned.
                let mut lost_events = Vec::new();
                let mut restarts = Vec::new();
                for &(wi, news) in &to_restart {
                    let w = &workers[wi];
                    let base = first_slot[wi];
                    let mut starts = Vec::with_capacity(w.spec.robots.len());
                    let detected_after_ms = w
                        .last_state
                        .map_or(0.0, |t| now.duration_since(t).as_secs_f64() * 1e3);
                    for (ri, _) in w.spec.robots.iter().enumerate() {
                        let r = &mut robots[base + ri];
                        if news {
                            lost_events.push(FleetEvent::RobotLost {
                                robot_id: r.robot_id.clone(),
                                run_id: r.run_id,
                                waypoint_index: r.waypoint_index,
                                trash_on_board_kg: r.trash_on_board_kg,
                                detected_after_ms,
                            });
                        }
                        r.health = Health::Lost;
                        r.run_id = None;
                        starts.push([r.x, r.y, r.theta]);
                    }
                    restarts.push((wi, starts));
                }
                publish(
                    &backend,
                    &mut spare,
                    &robots,
                    states_received,
                    bad_batches,
                    &workers,
                );
                last_publish = now;
                for ev in lost_events {
                    emit(&backend, ev);
                }
                for (wi, starts) in restarts {
                    let w = &mut workers[wi];
                    if let Some(mut c) = w.child.take() {
                        let _ = c.kill();
                        let _ = c.wait();
                    } else if let Some(pid) = w.adopted_pid.take() {
                        kill_adopted(&config.instance, pid);
                        let _ = node.try_cleanup_dead_nodes();
                    }
                    match spawn_worker(&config, &w.spec, &starts) {
                        Ok(c) => w.child = Some(c),
                        Err(e) => {
                            tracing::error!(worker = %w.spec.worker_id, "restart failed: {e}")
                        }
                    }
                    w.started = Instant::now();
                    w.last_state = None;
                    w.last_seq = 0;
                    w.acked_seq = 0;
                    dirty = true;
                }
            }
        }

        // 4. the snapshot
        if dirty && now.duration_since(last_publish) >= SNAPSHOT_PERIOD {
            publish(
                &backend,
                &mut spare,
                &robots,
                states_received,
                bad_batches,
                &workers,
            );
            last_publish = now;
            dirty = false;
        }
        if backend.commands.is_closed() && backend.snapshot.is_closed() {
            break;
        }
    }

    // shut the workers down: Shutdown command, then kill what is still running after 2 s
    for (w, p) in workers.iter_mut().zip(&ports) {
        let mut c = Command {
            kind: CommandKind::Shutdown as u32,
            ..Command::default()
        };
        w.command_seq += 1;
        c.seq = w.command_seq;
        let _ = p.commands.send_copy(c);
        let _ = p.to_worker.notify();
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    for w in &mut workers {
        if let Some(mut c) = w.child.take() {
            loop {
                match c.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    _ => {
                        let _ = c.kill();
                        let _ = c.wait();
                        break;
                    }
                }
            }
        }
    }
    drop(guards);
    drop(tick);
    Ok(())
}

/// Kills a hung worker this mothership re-attached to but did not start, and waits up to 1 s
/// for it to go (its node must be dead before its successor can take the name). The pid came from
/// the worker's own batches; it is only killed if its command line is still a sim-worker of this
/// instance, so a reused pid is never hit.
fn kill_adopted(instance: &str, pid: u32) {
    let is_ours = |pid: u32| {
        std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|raw| {
            let args: Vec<&[u8]> = raw.split(|&b| b == 0).collect();
            args.first().is_some_and(|a0| a0.ends_with(b"sim-worker"))
                && args
                    .windows(2)
                    .any(|w| w[0] == b"--instance" && w[1] == instance.as_bytes())
        })
    };
    let Some(p) = rustix::process::Pid::from_raw(pid as i32) else {
        return;
    };
    if !is_ours(pid) {
        tracing::warn!(
            pid,
            "adopted worker's pid is no longer a worker of ours; not killed"
        );
        return;
    }
    match rustix::process::kill_process(p, rustix::process::Signal::KILL) {
        Ok(()) => tracing::warn!(pid, "killed a hung re-attached worker"),
        Err(e) => tracing::warn!(pid, "cannot kill the re-attached worker: {e}"),
    }
    let deadline = Instant::now() + Duration::from_secs(1);
    // a zombie (killed, not yet reaped by its parent) has an empty command line
    while is_ours(pid) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn send_heartbeat(w: &mut Worker, p: &ServerPorts) {
    w.heartbeat_seq += 1;
    let hb = shm::Heartbeat {
        seq: w.heartbeat_seq,
        send_unix_ns: shm::unix_ns(),
        acked_state_seq: w.last_seq,
    };
    if p.heartbeats.send_copy(hb).is_ok() {
        let _ = p.to_worker.notify();
        w.acked_seq = w.last_seq;
        w.last_heartbeat = Instant::now();
    }
}

fn send_command(
    w: &mut Worker,
    p: &ServerPorts,
    robot_index: u32,
    spec: &RobotSpec,
    cmd: &FleetCommand,
) -> Result<(), String> {
    let mut sample = p.commands.loan().map_err(|e| format!("{e:?}"))?;
    let c = sample.payload_mut();
    w.command_seq += 1;
    c.seq = w.command_seq;
    c.robot_index = robot_index;
    c.capacity_kg = spec.capacity_kg;
    c.intake_width_m = spec.intake_width_m;
    c.v_d_mps = spec.v_d;
    c.kind = match cmd {
        FleetCommand::StartRun { run, .. } => {
            c.run_id = run.run_id;
            c.v_d_mps = run.v_d_mps;
            c.l_min_m = run.l_min_m;
            c.l_max_m = run.l_max_m;
            c.trash_on_board_kg = run.trash_on_board_kg;
            c.first_waypoint = run.first_waypoint;
            c.set_path(&run.waypoints, &run.density_kg_per_m2)
                .map_err(|e| e.to_string())?;
            CommandKind::StartRun
        }
        FleetCommand::Pause { .. } => CommandKind::Pause,
        FleetCommand::Resume { .. } => CommandKind::Resume,
        FleetCommand::Abort { .. } => CommandKind::Abort,
        FleetCommand::ReturnHome { .. } => CommandKind::ReturnHome,
    } as u32;
    sample.send().map_err(|e| format!("{e:?}"))?;
    p.to_worker.notify().map_err(|e| format!("{e:?}"))?;
    Ok(())
}

/// The fleet events a worker event stands for.
fn fleet_events(
    ev: &RobotEvent,
    first_slot: usize,
    robots: &[RobotTelemetry],
    spec: &WorkerSpec,
) -> Vec<FleetEvent> {
    let Some(kind) = EventKind::from_u32(ev.kind) else {
        return Vec::new();
    };
    if kind == EventKind::WorkerReady {
        return spec
            .robots
            .iter()
            .map(|r| FleetEvent::RobotUp {
                robot_id: r.id.clone(),
            })
            .collect();
    }
    let Some(r) = robots.get(first_slot + ev.robot_index as usize) else {
        return Vec::new();
    };
    let robot_id = r.robot_id.clone();
    let run_id = ev.run_id;
    vec![match kind {
        EventKind::WorkerReady => unreachable!("handled above"),
        EventKind::RunStarted => FleetEvent::RunStarted { robot_id, run_id },
        EventKind::WaypointReached => FleetEvent::WaypointReached {
            robot_id,
            run_id,
            waypoint: ev.waypoint,
        },
        EventKind::RunFinished => FleetEvent::RunFinished {
            robot_id,
            run_id,
            trash_kg: ev.value,
        },
        EventKind::Paused => FleetEvent::Paused { robot_id },
        EventKind::Resumed => FleetEvent::Resumed { robot_id },
        EventKind::Aborted => FleetEvent::Aborted {
            robot_id,
            run_id,
            trash_kg: ev.value,
        },
        EventKind::LinkLost => FleetEvent::LinkLost { robot_id },
        EventKind::LinkRestored => FleetEvent::LinkRestored { robot_id },
        EventKind::HopperFull => FleetEvent::HopperFull {
            robot_id,
            run_id,
            trash_kg: ev.value,
        },
        EventKind::CommandRejected => FleetEvent::CommandRejected {
            robot_id,
            command: ev.value as u32,
        },
    }]
}
