//! The fleet backend: `sim-worker` processes, spawned and supervised here, talking to the
//! mothership over iceoryx2 shared memory.
//!
//! All iceoryx2 ports live on one plain thread ([`spawn`]), which sleeps in a WaitSet until a
//! worker notifies it or the housekeeping interval fires. It turns state batches into the
//! [`FleetSnapshot`](super::FleetSnapshot) watch (published at most every [`SNAPSHOT_PERIOD`]), worker events into
//! [`FleetEvent`]s, and [`FleetCommand`]s from tokio into shared-memory commands; it sends each
//! worker a heartbeat every [`HEARTBEAT_PERIOD`] (more often above time scale 1, see [`periods`],
//! and sooner at time scale 0, as flow-control
//! acknowledgement), and notices a dead or silent worker within [`LOST_AFTER`] — its process
//! exited, or its state stream went silent (a re-attached worker, not our child, only by its
//! silence) — then cleans up its stale resources and restarts it at the robot's last pose. The sea
//! state ([`FleetBackend::sea`](super::FleetBackend)) is on every worker's command line as it is
//! when the worker is (re)started, and a `SetEnvironment` command brings every worker that is up
//! to it when it changes (one that was starting, once it is up).
//!
//! This file is the setup and the event loop; the loop calls `ingest` (batches and events in),
//! [`supervisor`] (the verdict on each worker) and `process` (spawn, restart, kill, shutdown).

use super::dock::{Dock, DockLayout};
use super::ingest::{Batch, FleetClock, Telemetry, fleet_events};
use super::process::{self, Worker};
use super::rounds::{Hold, ROUND_WAIT};
use super::send::{send_command, send_dock, send_environment, send_heartbeat};
use super::supervisor::{self, Verdict};
use super::traffic::Relay;
use super::{FleetBackend, FleetCommand, FleetEvent, Link};
use iceoryx2::prelude::*;
use skimmer_proto::RobotSpec;
use skimmer_proto::sea::Environment;
use skimmer_proto::shm::{self, ServerPorts};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub use super::supervisor::{LOST_AFTER, RESTART_BACKOFF, START_GRACE};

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
/// The snapshot watch is republished at most this often (WebSocket clients read at ≤ 100 Hz).
pub const SNAPSHOT_PERIOD: Duration = Duration::from_millis(5);
/// Samples found at a tick this long after their worker's last wake-up count as a missed wake.
pub const MISSED_WAKE_AFTER: Duration = Duration::from_millis(250);
/// At time scale 0, acknowledge a worker's batches once it is this many ahead of the last ack.
pub const ACK_EVERY: u64 = 16;
/// At time scale 0, how far past the slowest robot's sim time the workers may step [s]: they
/// stay about together, so that the separation monitor can compare their robots at one instant
/// (its rings hold 5.12 s of states) and a fast worker does not run minutes ahead. (Figures
/// for other windows measured before the lockstep was mended, 2026-12-18, are void: README.)
pub const LOCKSTEP_WINDOW_S: f64 = 1.0;

/// Spacing of the robots' start poses, which are also their parking spots after unloading at a
/// berth [m]: more than two hull radii and the safety distance (8.3 m), so that robots parked
/// there in any heading are clear of one another.
pub const START_SPACING_M: f64 = 10.0;

/// Where robot `i` of the fleet starts (and parks): [`START_SPACING_M`] × (`i` + 1) east of
/// `origin` (the mothership, where the runs begin and end, stays clear), heading north.
pub fn start_pose(origin: [f64; 2], i: usize) -> [f64; 3] {
    [
        origin[0] + START_SPACING_M * (i + 1) as f64,
        origin[1],
        std::f64::consts::FRAC_PI_2,
    ]
}

/// One worker process and the robots it hosts.
#[derive(Debug, Clone)]
pub struct WorkerSpec {
    /// worker id (service names); for a one-robot worker, the robot's id
    pub worker_id: String,
    /// robots, in batch-index order
    pub robots: Vec<RobotSpec>,
    /// start pose of each robot (x [m], y [m], θ [rad]); one for several robots spaces them
    /// as the worker does (`sim-worker run --start`)
    pub starts: Vec<[f64; 3]>,
    /// `Local`: this mothership starts it and restarts it; `Remote`: it runs on another host,
    /// joins over the network (`super::remote`), and is only waited for
    pub link: Link,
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
    /// the dock's berths (0: none, every robot unloads at its run's last waypoint)
    pub berths: usize,
    /// where the robots' runs start and end [m]
    pub mothership: [f64; 2],
    /// tell each worker the robots near its robots (`traffic`), for their collision avoidance
    pub traffic_relay: bool,
    /// a remote worker silent this long is lost (wall time; `supervisor::verdict_remote`)
    pub remote_lost_after: Duration,
    /// the wall clock at the fleet's sim time 0 [ns since the Unix epoch] (0: when the backend
    /// starts); remote workers are given it to set their clocks by (`super::remote`)
    pub epoch_unix_ns: u64,
}

impl ShmFleetConfig {
    /// One worker per robot, robots lined up [`START_SPACING_M`] apart east of `origin`,
    /// heading north.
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
                    starts: vec![start_pose(origin, i)],
                    link: Link::Local,
                })
                .collect(),
            time_scale,
            worker_args: Vec::new(),
            berths: 0,
            mothership: origin,
            traffic_relay: false,
            remote_lost_after: Duration::from_secs(30),
            epoch_unix_ns: 0,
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

/// Opens worker `spec`'s ports (telling a second mothership on the instance apart from other
/// failures).
fn open_ports(
    node: &Node<ipc::Service>,
    spec: &WorkerSpec,
    instance: &str,
) -> Result<ServerPorts, shm::ShmError> {
    ServerPorts::open(node, &spec.worker_id).map_err(|e| {
        if e.0.contains("ExceedsMaxSupportedPublishers") {
            shm::ShmError(format!(
                "another mothership already runs iceoryx2 instance {instance:?} (stop it, or pick \
                 another with --instance): {e}"
            ))
        } else {
            e
        }
    })
}

/// Opens every worker's ports, and starts the workers that are not running yet in sea state
/// `sea` (those whose node is alive are re-attached to; they are sent it once they are up).
fn open_workers(
    config: &ShmFleetConfig,
    node: &Node<ipc::Service>,
    alive_nodes: &[String],
    heartbeat_period: Duration,
    sea: &Environment,
) -> Result<(Vec<ServerPorts>, Vec<Worker>), shm::ShmError> {
    let mut workers = Vec::with_capacity(config.workers.len());
    let mut ports = Vec::with_capacity(config.workers.len());
    for spec in &config.workers {
        ports.push(open_ports(node, spec, &config.instance)?);
        let attached = alive_nodes.contains(&shm::names::node(&spec.worker_id));
        let child = if spec.link == Link::Remote {
            tracing::info!(worker = %spec.worker_id, "waiting for remote worker to join");
            None
        } else if attached {
            tracing::info!(worker = %spec.worker_id, "re-attached to a running worker");
            None
        } else {
            Some(
                process::spawn(config, spec, &spec.starts, 0.0, sea).map_err(|e| {
                    shm::ShmError(format!("cannot start worker {}: {e}", spec.worker_id))
                })?,
            )
        };
        let mut w = Worker::new(spec.clone(), child, Instant::now(), heartbeat_period);
        w.sea = w.child.is_some().then_some(*sea);
        w.clock_start_s = w.child.is_some().then_some(0.0);
        workers.push(w);
    }
    Ok((ports, workers))
}

/// Cleans up the remains of a crashed earlier run (dead nodes, their stale ports: they must not
/// block a start); returns the names of the nodes alive (workers to re-attach to).
fn alive_after_cleanup(cfg: &iceoryx2::config::Config, node: &Node<ipc::Service>) -> Vec<String> {
    let cleaned = node.try_cleanup_dead_nodes();
    if cleaned.cleanups > 0 {
        tracing::info!(
            cleanups = cleaned.cleanups,
            "removed stale iceoryx2 resources of dead nodes"
        );
    }
    process::node_states(cfg).0
}

/// Everything the event loop owns but the ports (the WaitSet's guards borrow their listeners).
struct Fleet<'a> {
    config: &'a ShmFleetConfig,
    cfg: &'a iceoryx2::config::Config,
    node: &'a Node<ipc::Service>,
    backend: FleetBackend,
    workers: Vec<Worker>,
    view: Telemetry,
    heartbeat_period: Duration,
    last_iteration: Instant,
    /// the latest instant every robot has reached on the fleet's clock (`world::traffic`)
    common_s: Option<f64>,
    /// the traffic relay (when `config.traffic_relay`)
    relay: Relay,
    /// headless, the mission manager's round the lockstep waits for (`super::rounds`)
    hold: Hold,
    /// where the lockstep's limit goes from: `common_s`, or less while a round is awaited
    lockstep_base_s: Option<f64>,
}

fn emit(backend: &FleetBackend, ev: FleetEvent) {
    let _ = backend.events.send(ev.clone());
    let _ = backend.mission_events.send(ev);
}

fn run(
    config: ShmFleetConfig,
    backend: FleetBackend,
    stop: Arc<AtomicBool>,
    ready: &std::sync::mpsc::Sender<Result<(), shm::ShmError>>,
) -> Result<(), shm::ShmError> {
    let cfg = shm::config(&config.instance)?;
    let node = shm::node(&cfg, "mothership")?;
    let alive_nodes = alive_after_cleanup(&cfg, &node);
    let (heartbeat_period, tick_period) = periods(config.time_scale);
    let sea = *backend.sea.borrow();
    let (ports, workers) = open_workers(&config, &node, &alive_nodes, heartbeat_period, &sea)?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| shm::ShmError(format!("waitset: {e:?}")))?;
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

    let mut view = Telemetry::new(&config.workers, Instant::now(), SNAPSHOT_PERIOD);
    if config.berths > 0 {
        // each robot parks where it started
        let parking = view.robots.iter().map(|r| [r.x, r.y]).collect();
        let layout = DockLayout::around(config.mothership, config.berths, parking);
        view.dock = Some(Dock::new(layout, view.robots.len()));
    }
    if config.time_scale > 0.0 {
        view.clock = FleetClock::Wall {
            scale: config.time_scale,
            epoch_unix_ns: if config.epoch_unix_ns > 0 {
                config.epoch_unix_ns
            } else {
                shm::unix_ns()
            },
        };
    }
    let mut fleet = Fleet {
        view,
        config: &config,
        cfg: &cfg,
        node: &node,
        backend,
        workers,
        heartbeat_period,
        last_iteration: Instant::now(),
        common_s: None,
        relay: Relay::default(),
        hold: Hold::default(),
        lockstep_base_s: None,
    };
    let mut woken: Vec<usize> = Vec::with_capacity(ports.len());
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
        fleet.iteration(&ports, &woken, housekeeping);
        if fleet.backend.commands.is_closed() && fleet.backend.snapshot.is_closed() {
            break;
        }
    }
    process::shutdown(&mut fleet.workers, &ports);
    drop(guards);
    drop(tick);
    Ok(())
}

impl Fleet<'_> {
    /// One turn of the loop, after the WaitSet woke it: `woken` are the workers that notified,
    /// `housekeeping` says the tick fired.
    fn iteration(&mut self, ports: &[ServerPorts], woken: &[usize], housekeeping: bool) {
        let now = Instant::now();
        let now_ns = shm::unix_ns();
        // A mothership that was itself not running (SIGSTOP, a stalled host) heard nothing in
        // that gap: the silence is its own, not the workers'. Count it from now, or healthy
        // workers would be declared lost and restarted (exits still count).
        if let Some(gap) = supervisor::thread_gap(self.last_iteration, now) {
            tracing::warn!(
                gap_ms = gap.as_millis() as u64,
                "the fleet thread did not run for a while; worker silence counted from now"
            );
            for w in &mut self.workers {
                w.live.forgive_gap(now);
            }
        }
        self.last_iteration = now;
        // 1. states and events from the workers that woke us, and at each tick from all: a
        //    worker whose wake-ups stop reaching us is still read, a tick late. (At time scale
        //    20 on a loaded machine a worker was declared silent with its states unread, and
        //    every restart of it stayed silent.) Samples found at a tick that long after the
        //    worker's last wake-up are a missed wake: counted, and logged once a worker.
        for &wi in woken {
            self.workers[wi].last_wake = now;
            self.receive(wi, &ports[wi], now, now_ns);
        }
        if housekeeping {
            for wi in (0..ports.len()).filter(|wi| !woken.contains(wi)) {
                let found = self.receive(wi, &ports[wi], now, now_ns);
                let w = &mut self.workers[wi];
                if found > 0 && now.duration_since(w.last_wake) >= MISSED_WAKE_AFTER {
                    self.view.missed_wakes += 1;
                    if !w.missed_wake_logged {
                        w.missed_wake_logged = true;
                        tracing::warn!(
                            worker = %w.spec.worker_id,
                            "samples found at a tick, no wake-up from the worker for {:?}; it \
                             is read at every tick (skimmer_fleet_missed_wakes_total counts these)",
                            now.duration_since(w.last_wake)
                        );
                    }
                }
            }
        }
        // the dock's orders, to whichever workers their robots are in
        self.send_dock_orders(ports);
        // 2. how close the robots came, at the instants they have all reached; headless, the
        //    workers that got ahead wait for that instant to move on
        if !woken.is_empty() || housekeeping {
            let mut world = self.backend.world.lock().unwrap_or_else(|e| e.into_inner());
            world.separation.evaluate();
            self.common_s = world.separation.common_time_s();
            let begun = world.separation.take_begun();
            let figures = (world.separation.fleet(), world.separation.safety_m());
            if figures != self.view.separation {
                self.view.separation = figures;
                self.view.dirty = true;
            }
            drop(world);
            for b in begun {
                let id = |slot: u32| self.view.robots[slot as usize].robot_id.clone();
                // what each robot was doing as the fleet last heard it: for tracing a near miss
                let state = |slot: u32| {
                    let r = &self.view.robots[slot as usize];
                    format!(
                        "{} at ({:.2}, {:.2}) heading {:.3} rad, surge {:.2} sway {:.2} m/s, yaw \
                         rate {:.3} rad/s, references {:.2} m/s {:.3} rad/s",
                        r.mode.as_str(),
                        r.x,
                        r.y,
                        r.theta.rem_euclid(std::f64::consts::TAU),
                        r.v_x,
                        r.v_y,
                        r.omega,
                        r.v_ref,
                        r.omega_ref
                    )
                };
                tracing::debug!(
                    a = %id(b.robots.0),
                    b = %id(b.robots.1),
                    d_m = b.distance_m,
                    contact = b.contact,
                    t_s = self.common_s,
                    a_state = state(b.robots.0),
                    b_state = state(b.robots.1),
                    x = b.at[0],
                    y = b.at[1],
                    "{}",
                    if b.deeper { "near miss closer" } else { "near miss begun" }
                );
                if b.deeper {
                    continue;
                }
                emit(
                    &self.backend,
                    FleetEvent::NearMiss {
                        robot_id: id(b.robots.0),
                        other_id: id(b.robots.1),
                        distance_m: b.distance_m,
                        contact: b.contact,
                        x: b.at[0],
                        y: b.at[1],
                    },
                );
            }
        }
        if self.config.traffic_relay {
            let clock = self.view.clock;
            let now_s = match clock {
                FleetClock::SimTime => self.common_s,
                FleetClock::Wall { .. } => Some(clock.at(0.0, now_ns)),
            };
            if let Some(now_s) = now_s {
                let v = &self.view;
                self.relay.relay(
                    now_s,
                    now_ns,
                    clock,
                    &v.robots,
                    &v.slots,
                    &v.first_slot,
                    ports,
                );
            }
        }
        // 3. commands from the mothership, and headless the lockstep: a round asked of the
        //    mission manager and answered before these commands were taken lets the robots on
        //    (`super::rounds`)
        let headless = self.config.time_scale == 0.0;
        self.lockstep_base_s = if headless {
            self.headless_base(now)
        } else {
            self.common_s
        };
        self.forward_commands(ports);
        if headless {
            if self.view.wants_round && self.backend.rounds.attached() {
                self.view.publish(&self.backend, &self.workers, now);
                let rounds = &self.backend.rounds;
                let n = self.hold.ask(rounds, self.common_s.unwrap_or(0.0), now);
                // the mission manager answers within a millisecond or so: wait for it here
                // rather than a tick, then take its commands
                let until = now + ROUND_WAIT;
                while !rounds.is_answered(n) && Instant::now() < until {
                    std::thread::sleep(Duration::from_micros(50));
                }
                self.lockstep_base_s = self.headless_base(now);
                self.forward_commands(ports);
            }
            self.release_lockstep(ports);
        }
        self.view.wants_round = false;
        // 4. heartbeats and liveness
        if housekeeping || woken.is_empty() {
            self.supervise(ports, now);
        }
        // 5. the snapshot
        self.view
            .publish_if_due(&self.backend, &self.workers, now, SNAPSHOT_PERIOD);
    }

    /// Takes in what worker `wi` sent: state batches (into the world, under its lock, taken
    /// once for all of them), then events; returns how many samples (batches and events) it
    /// found.
    fn receive(&mut self, wi: usize, p: &ServerPorts, now: Instant, now_ns: u64) -> usize {
        let mut found = 0;
        let w = &mut self.workers[wi];
        // a remote worker lost and now heard from again: its robots are back in the fleet
        let returning = w.spec.link == Link::Remote && w.live.restarting;
        let _ = p.to_server.try_wait(|_| {});
        let mut world = self.backend.world.lock().unwrap_or_else(|e| e.into_inner());
        let mut full = Vec::new();
        let mut restarted = false;
        loop {
            match p.state.receive() {
                Ok(Some(sample)) => {
                    found += 1;
                    let header = sample.user_header();
                    let taken = self.view.ingest(
                        wi,
                        w,
                        header,
                        sample.payload(),
                        now,
                        now_ns,
                        &mut world,
                        &mut full,
                    );
                    if taken == Batch::Restarted {
                        // its later batches are a return, after its robots are marked lost
                        restarted = true;
                        break;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(worker = %w.spec.worker_id, "state receive: {e:?}");
                    break;
                }
            }
        }
        // a restarted worker's events wait for the next turn, after its robots are marked lost
        if !restarted {
            loop {
                match p.events.receive() {
                    Ok(Some(ev)) => {
                        found += 1;
                        let first = self.view.first_slot[wi];
                        for fe in fleet_events(&ev, first, &self.view.robots, &w.spec, &world) {
                            // and the end of a run's last lane: its lanes are free for another
                            // robot (`mission::swaths`), which may be waiting for them
                            self.view.wants_round |= fe.asks_a_round()
                                || matches!(fe, FleetEvent::WaypointReached { run_id, waypoint, .. }
                                    if world.past_last_lane(run_id, waypoint));
                            emit(&self.backend, fe);
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!(worker = %w.spec.worker_id, "event receive: {e:?}");
                        break;
                    }
                }
            }
        }
        drop(world);
        if returning && !w.live.restarting {
            tracing::info!(worker = %w.spec.worker_id, "remote worker heard from again");
            let first = self.view.first_slot[wi];
            let robots = w.spec.robots.clone();
            for (k, r) in robots.iter().enumerate() {
                // its runs went to others when it was lost: one it would take up again (its
                // link failsafe resumes where it left off) is dropped, and it comes home
                if self.view.robots[first + k].run_id.is_some() {
                    let cmd = FleetCommand::ReturnHome {
                        robot_id: r.id.clone(),
                    };
                    if let Err(e) = send_command(w, p, k as u32, r, &cmd) {
                        tracing::warn!(robot = %r.id, "return home not sent: {e}");
                    }
                }
                self.view.wants_round = true;
                emit(
                    &self.backend,
                    FleetEvent::RobotUp {
                        robot_id: r.id.clone(),
                    },
                );
            }
        }
        for fe in full {
            self.view.wants_round |= fe.asks_a_round();
            emit(&self.backend, fe);
        }
        if self.config.time_scale == 0.0 && w.last_seq >= w.acked_seq + ACK_EVERY {
            send_heartbeat(w, p, self.lockstep_base_s);
        }
        if restarted {
            tracing::warn!(worker = %w.spec.worker_id, "remote worker restarted (a new process)");
            w.adopted_pid = None;
            self.restart(&[(wi, true)], now);
        }
        found
    }

    /// Time scale 0: where the lockstep's limit goes from: the common instant, held by a round
    /// awaited, and by a worker still starting at its robots' start time.
    fn headless_base(&mut self, now: Instant) -> Option<f64> {
        let base = self.hold.base(&self.backend.rounds, self.common_s, now);
        let starting = self
            .workers
            .iter()
            .filter_map(|w| w.starting_at(now))
            .min_by(f64::total_cmp);
        match (base, starting) {
            (Some(b), Some(s)) => Some(b.min(s)),
            (b, s) => b.or(s),
        }
    }

    /// Time scale 0: a heartbeat to each worker whose sim-time limit the slowest robot has
    /// come within half a window of, moving it on.
    fn release_lockstep(&mut self, ports: &[ServerPorts]) {
        let Some(base) = self.lockstep_base_s else {
            return;
        };
        for (w, p) in self.workers.iter_mut().zip(ports) {
            if w.sim_time_limit_s < base + 0.5 * LOCKSTEP_WINDOW_S {
                send_heartbeat(w, p, self.lockstep_base_s);
            }
        }
    }

    /// Sends the orders the dock gave while the states came in.
    fn send_dock_orders(&mut self, ports: &[ServerPorts]) {
        for (slot, order) in std::mem::take(&mut self.view.dock_orders) {
            let s = self.view.slots[slot];
            let r = &self.view.robots[slot];
            tracing::debug!(robot = %r.robot_id, t_s = self.common_s, at = ?[r.x, r.y], ?order, "dock order");
            let w = &mut self.workers[s.worker];
            if let Err(e) = send_dock(w, &ports[s.worker], s.index, &order) {
                tracing::warn!(robot = %self.view.robots[slot].robot_id, "dock order not sent: {e}");
            }
        }
    }

    /// Hands the mothership's commands to their robots' workers.
    fn forward_commands(&mut self, ports: &[ServerPorts]) {
        while let Ok(cmd) = self.backend.commands.try_recv() {
            let Some(slot) = self.view.slot_of(cmd.robot_id()) else {
                continue;
            };
            let s = self.view.slots[slot];
            let w = &mut self.workers[s.worker];
            let spec = w.spec.robots[s.index as usize].clone();
            if let Err(e) = send_command(w, &ports[s.worker], s.index, &spec, &cmd) {
                tracing::warn!(robot = cmd.robot_id(), "command not sent: {e}");
            }
        }
    }

    /// Sends the heartbeats that are due, and the sea state to the workers that are up and do
    /// not sail in the live one yet; judges every worker, restarts the lost.
    fn supervise(&mut self, ports: &[ServerPorts], now: Instant) {
        // (worker index, whether its robots' loss is news) for each worker to (re)start
        let mut to_restart: Vec<(usize, bool)> = Vec::new();
        let sea = *self.backend.sea.borrow();
        for (wi, (w, p)) in self.workers.iter_mut().zip(ports).enumerate() {
            if now.duration_since(w.last_heartbeat) >= self.heartbeat_period {
                send_heartbeat(w, p, self.lockstep_base_s);
            }
            // headless, a worker held at its limit waits for the slowest: its silence counts
            // from when it is let on. (Leaving a quiet worker out of the slowest instead let
            // the others run ahead of a live one the machine had not scheduled for 150 ms: the
            // fleet's robots drifted hundreds of seconds of sim time apart.)
            if w.held() {
                w.live.forgive_gap(now);
            }
            let verdict = match w.spec.link {
                Link::Local => {
                    let exited = w.exit_status();
                    supervisor::verdict(&w.live, exited, now)
                }
                Link::Remote => {
                    supervisor::verdict_remote(&w.live, self.config.remote_lost_after, now)
                }
            };
            // up: its command port is open, so what is sent now is heard
            if verdict == Verdict::Up && w.sea != Some(sea) {
                match send_environment(w, p, &sea) {
                    Ok(()) => {
                        tracing::debug!(worker = %w.spec.worker_id, ?sea, "sea state sent");
                        w.sea = Some(sea);
                    }
                    Err(e) => {
                        tracing::warn!(worker = %w.spec.worker_id, "sea state not sent: {e}");
                    }
                }
            }
            let worker = &w.spec.worker_id;
            match verdict {
                Verdict::Starting | Verdict::Up | Verdict::BackOff(_) => {}
                Verdict::Lost(why) => {
                    tracing::warn!(worker = %worker, reason = %why, "worker lost");
                    to_restart.push((wi, true));
                }
                Verdict::RestartNow(why) => {
                    tracing::warn!(worker = %worker, reason = %why, "restarted worker failed; restarting again");
                    to_restart.push((wi, false));
                }
            }
        }
        if !to_restart.is_empty() {
            self.restart(&to_restart, now);
        }
    }

    /// Marks the robots of the workers in `to_restart` lost, publishes that, tells of the losses
    /// that are news, and restarts the workers at their robots' last poses.
    fn restart(&mut self, to_restart: &[(usize, bool)], now: Instant) {
        // clean up the dead nodes' stale ports before restarting their workers
        let _ = process::node_states(self.cfg);
        let _ = self.node.try_cleanup_dead_nodes();
        // Mark the robots lost and publish that snapshot before the events go out, so that a
        // client who sees `robot_lost` on the WebSocket never reads "up" over REST for a worker
        // that is still being respawned.
        let mut lost_events = Vec::new();
        let mut restarts = Vec::with_capacity(to_restart.len());
        for &(wi, news) in to_restart {
            let w = &self.workers[wi];
            let detected_after_ms = w.live.silence(now).map_or(0.0, |d| d.as_secs_f64() * 1e3);
            let count = w.spec.robots.len();
            let news = news.then_some(detected_after_ms);
            let starts = self.view.mark_lost(wi, count, news, &mut lost_events);
            let base = self.view.first_slot[wi];
            let robots = &self.view.robots[base..base + count];
            // the restarted robots' clocks go on from where theirs were
            let clock_s = robots.iter().map(|r| r.sim_time_s).fold(0.0, f64::max);
            let mut world = self.backend.world.lock().unwrap_or_else(|e| e.into_inner());
            for slot in base..base + count {
                world.separation.forget(slot);
            }
            restarts.push((wi, starts, clock_s));
        }
        self.view.publish(&self.backend, &self.workers, now);
        for ev in lost_events {
            emit(&self.backend, ev);
        }
        let sea = *self.backend.sea.borrow();
        for (wi, starts, clock_s) in restarts {
            let w = &mut self.workers[wi];
            match w.spec.link {
                Link::Local => w.restart(self.config, &starts, clock_s, self.node, &sea),
                // not ours to start: wait for it to be heard from again (it keeps its clock)
                Link::Remote => w.live.on_restart(now),
            }
            self.view.dirty = true;
        }
    }
}
