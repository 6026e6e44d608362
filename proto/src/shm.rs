//! What crosses shared memory between the mothership and its workers (iceoryx2 0.10).
//!
//! Every payload is fixed-size `#[repr(C)]` with an explicit, versioned `#[type_name]`; JSON never
//! crosses here. Each service is built by exactly one function below, used by both sides, so that
//! their limits always agree. Services are per worker process `W` (a process may host several
//! robots, indexed `0..count` in its batches):
//!
//! | service | direction | payload | purpose |
//! |---|---|---|---|
//! | `skimmer/worker/W/state` | worker → server | [`BatchHeader`] + `[RobotState]` | every robot's state, every control step |
//! | `skimmer/worker/W/events` | worker → server | [`RobotEvent`] | run started, waypoint reached, run finished, … |
//! | `skimmer/worker/W/to-server` | worker → server | event (wake-up) | notified after each state batch or event |
//! | `skimmer/worker/W/command` | server → worker | [`Command`] | start run, pause, resume, abort, return, shutdown |
//! | `skimmer/worker/W/heartbeat` | server → worker | [`Heartbeat`] | link liveness and flow-control acks |
//! | `skimmer/worker/W/traffic` | server → worker | [`TrafficHeader`] + `[NeighbourState]` | the robots near each of its robots, at 20 Hz |
//! | `skimmer/worker/W/to-worker` | server → worker | event (wake-up) | notified after each command or heartbeat |
//!
//! Isolation: [`config`] gives every fleet instance (and every test) its own iceoryx2 prefix and
//! root directory, so several can run side by side on one machine.

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe as publish_subscribe_builder;
use iceoryx2::service::port_factory::{event, publish_subscribe};

type PubSubFactory<T, H = ()> = publish_subscribe::PortFactory<ipc::Service, T, H>;
type EventFactory = event::PortFactory<ipc::Service>;

/// Robots one worker process may host (the longest state batch).
pub const MAX_ROBOTS_PER_WORKER: usize = 256;
/// Waypoints one run may carry (the length of [`Command::waypoints`]).
pub const MAX_RUN_WAYPOINTS: usize = 1024;
/// Event id notified on `to-server` / `to-worker` when data was sent.
pub const WAKE_DATA: usize = 1;
/// Event id iceoryx2 notifies on a listener when a dead peer's notifier is cleaned up.
pub const WAKE_PEER_DEAD: usize = 7;

/// The iceoryx2 configuration of one fleet instance: its own prefix (shared-memory names) and
/// root directory (sockets and node files), so instances and parallel tests never collide.
/// `instance` must be a short name of `[A-Za-z0-9_-]` (it ends up in a socket path).
pub fn config(instance: &str) -> Result<Config, ShmError> {
    if instance.is_empty()
        || instance.len() > 24
        || !instance
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(ShmError(format!(
            "iceoryx2 instance name {instance:?}: use 1 to 24 characters of [A-Za-z0-9_-]"
        )));
    }
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(format!("sk_{instance}_").as_bytes())
        .map_err(|e| ShmError(format!("prefix for {instance}: {e:?}")))?;
    let root = format!("/tmp/skimmer-iox/{instance}/");
    cfg.global.set_root_path(
        &Path::new(root.as_bytes()).map_err(|e| ShmError(format!("root path {root}: {e:?}")))?,
    );
    Ok(cfg)
}

/// Removes what an instance leaves on disk and in `/dev/shm` (after all its processes are gone,
/// or to clear the remains of a crashed run before a fresh start). Returns the files removed.
pub fn remove_instance_files(instance: &str) -> usize {
    let mut removed = 0;
    let prefix = format!("sk_{instance}_");
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix)
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    let root = format!("/tmp/skimmer-iox/{instance}");
    if std::path::Path::new(&root).exists() && std::fs::remove_dir_all(&root).is_ok() {
        removed += 1;
    }
    removed
}

/// An iceoryx2 failure, with what was being done.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShmError(pub String);

impl std::fmt::Display for ShmError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ShmError {}

fn err<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> ShmError + '_ {
    move |e| ShmError(format!("{what}: {e:?}"))
}

/// What a robot is doing, as carried in [`RobotState::mode`]. In JSON, its snake_case name
/// (`"idle"`, `"link_lost"`, …, as [`RobotMode::as_str`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u32)]
pub enum RobotMode {
    /// at the mothership, no run
    #[default]
    Idle = 0,
    /// outbound from the mothership to the first lane
    Transiting = 1,
    /// sweeping lanes
    Sweeping = 2,
    /// on the way back to the mothership
    Returning = 3,
    /// at the mothership, emptying its hopper
    Unloading = 4,
    /// holding position on command
    Paused = 5,
    /// holding position: nothing heard from the mothership
    LinkLost = 6,
    /// back from its run, holding position at a waiting point for a free unloading berth
    Waiting = 7,
}

impl std::str::FromStr for RobotMode {
    type Err = String;

    /// From its API name ([`RobotMode::as_str`]).
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| format!("unknown robot mode {s:?}"))
    }
}

/// A [`RobotState::mode`] wire value that names no [`RobotMode`] of this build (a worker of
/// another version, or a corrupt sample).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownMode(pub u32);

impl std::fmt::Display for UnknownMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "unknown robot mode {}", self.0)
    }
}

impl std::error::Error for UnknownMode {}

impl TryFrom<u32> for RobotMode {
    type Error = UnknownMode;

    /// From the wire value; a value this build does not know is an error, never a mode.
    fn try_from(v: u32) -> Result<Self, UnknownMode> {
        Ok(match v {
            0 => Self::Idle,
            1 => Self::Transiting,
            2 => Self::Sweeping,
            3 => Self::Returning,
            4 => Self::Unloading,
            5 => Self::Paused,
            6 => Self::LinkLost,
            7 => Self::Waiting,
            _ => return Err(UnknownMode(v)),
        })
    }
}

impl RobotMode {
    /// Every mode, in wire order.
    pub const ALL: [Self; 8] = [
        Self::Idle,
        Self::Transiting,
        Self::Sweeping,
        Self::Returning,
        Self::Unloading,
        Self::Paused,
        Self::LinkLost,
        Self::Waiting,
    ];

    /// Lower-case name, as in the REST API (and its serde name).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Transiting => "transiting",
            Self::Sweeping => "sweeping",
            Self::Returning => "returning",
            Self::Unloading => "unloading",
            Self::Paused => "paused",
            Self::LinkLost => "link_lost",
            Self::Waiting => "waiting",
        }
    }
}

/// How many points of its path a robot's intent holds ([`RobotState::intent_m`]): the one it
/// steers for and two more, enough for a sweeper's lane end, the turn and the next lane.
pub const INTENT_POINTS: usize = 3;

/// One robot's state after one control step.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("skimmer::RobotState.v4")]
pub struct RobotState {
    /// index of the robot in its worker (0 for a one-robot worker)
    pub robot_index: u32,
    /// [`RobotMode`] as u32
    pub mode: u32,
    /// control steps taken by this robot since the worker started
    pub step: u64,
    /// simulated time [s]
    pub sim_time_s: f64,
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
    /// surge [m/s]
    pub v_x: f64,
    /// sway [m/s]
    pub v_y: f64,
    /// yaw rate [rad/s]
    pub omega: f64,
    /// surge reference [m/s]
    pub v_ref: f64,
    /// yaw-rate reference [rad/s]
    pub omega_ref: f64,
    /// look-ahead distance [m] (0 when not tracking)
    pub l_d: f64,
    /// look-ahead point, east [m]
    pub lookahead_x: f64,
    /// look-ahead point, north [m]
    pub lookahead_y: f64,
    /// left thruster input [%]
    pub u_left: f64,
    /// right thruster input [%]
    pub u_right: f64,
    /// distance travelled over ground since the worker started [m] (the odometer)
    pub distance_m: f64,
    /// thrust work since the worker started: ∫ (T_left + T_right)·v_x dt [J]
    pub energy_j: f64,
    /// run being flown (0: none)
    pub run_id: u64,
    /// index of the target waypoint in the run's waypoint list (the last reached + 1)
    pub waypoint_index: u32,
    /// waypoints in the run
    pub waypoint_count: u32,
    /// unloads begun since the worker started (the world empties the hopper when it sees this
    /// grow, even across a gap in the stream)
    pub unloads: u32,
    /// 1: `intent_m` holds where the robot is headed (it is tracking a path)
    pub has_intent: u32,
    /// how far the frame of the run's trash has drifted, east [m]: a point of the run's
    /// waypoints (but the mothership's) is now at `(x + drift_x_m, y + drift_y_m)`
    pub drift_x_m: f64,
    /// likewise, north [m]
    pub drift_y_m: f64,
    /// the current as the robot estimates it from its own motion, east [m/s]
    pub current_est_x_mps: f64,
    /// likewise, north [m/s]
    pub current_est_y_mps: f64,
    /// the robot's intent, over ground (east, north) [m]: the point it steers for (its target
    /// waypoint, shifted as its collision avoidance shifts it) and the waypoints after it, the
    /// last repeated at the path's end (its neighbours' avoidance predicts it along them)
    pub intent_m: [[f64; 2]; INTENT_POINTS],
}

/// The header of a state batch: one worker's robots after one control step. The batch itself is
/// a slice of [`RobotState`] (one per robot, `robot_index` order) carried as the sample's payload,
/// with this as its iceoryx2 user header; so a loan is exactly as long as the worker's fleet and
/// nothing is zero-filled that is then overwritten.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("skimmer::BatchHeader.v1")]
pub struct BatchHeader {
    /// batch sequence number, from 1, per worker process
    pub seq: u64,
    /// wall clock at publish, ns since the Unix epoch (for latency measurement)
    pub publish_unix_ns: u64,
    /// control steps of this worker that ran late (more than one period after their due time)
    pub deadline_misses: u64,
    /// control steps of this worker so far
    pub steps: u64,
    /// the worker's process id
    pub pid: u32,
    /// explicit padding (keeps the layout free of implicit holes)
    pub _reserved: u32,
}

/// What happened, as carried in [`RobotEvent::kind`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EventKind {
    /// the worker is up and its robots idle at their start poses (`value`: robot count)
    WorkerReady = 1,
    /// a run was accepted and started
    RunStarted = 2,
    /// a waypoint was reached (`waypoint`: its index in the run)
    WaypointReached = 3,
    /// the run's last waypoint (the mothership) was reached and the hopper emptied (the trash
    /// itself is the mothership's world's: see `skimmer_server::world`)
    RunFinished = 4,
    /// paused on command
    Paused = 5,
    /// resumed on command
    Resumed = 6,
    /// the run was abandoned on command
    Aborted = 7,
    /// nothing heard from the mothership for the link timeout: holding position
    LinkLost = 8,
    /// the mothership is heard again
    LinkRestored = 9,
    // 10 was `HopperFull`: the hopper is the mothership world's now, and so is that event
    /// a command was refused (`value`: the command's kind)
    CommandRejected = 11,
}

impl EventKind {
    /// From the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::WorkerReady,
            2 => Self::RunStarted,
            3 => Self::WaypointReached,
            4 => Self::RunFinished,
            5 => Self::Paused,
            6 => Self::Resumed,
            7 => Self::Aborted,
            8 => Self::LinkLost,
            9 => Self::LinkRestored,
            11 => Self::CommandRejected,
            _ => return None,
        })
    }
}

/// A robot event.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("skimmer::RobotEvent.v2")]
pub struct RobotEvent {
    /// event sequence number, from 1, per worker process
    pub seq: u64,
    /// [`EventKind`] as u32
    pub kind: u32,
    /// robot index in its worker
    pub robot_index: u32,
    /// the run concerned (0: none)
    pub run_id: u64,
    /// simulated time [s]
    pub sim_time_s: f64,
    /// waypoint index, where it applies
    pub waypoint: u32,
    /// padding
    pub _pad: u32,
    /// a figure that depends on the kind (see [`EventKind`])
    pub value: f64,
    /// robot position, east [m]
    pub x: f64,
    /// robot position, north [m]
    pub y: f64,
}

/// What a command asks, as carried in [`Command::kind`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// follow `waypoints[..waypoint_count]` from `first_waypoint`, sweeping (intake on) from the
    /// first segment with density > 0 to the last, then unload at the last waypoint
    StartRun = 1,
    /// hold position
    Pause = 2,
    /// go on after a pause
    Resume = 3,
    /// drop the run and idle where it is
    Abort = 4,
    /// drop the run and go back to `waypoints[0]` (the mothership), then unload
    ReturnHome = 5,
    /// stop the worker process
    Shutdown = 6,
    /// sail in sea state `sea` from now on (every robot of the worker; `robot_index` unused)
    SetEnvironment = 7,
    /// where the run ends: `waypoints[0]`, an unloading berth (`first_waypoint` 1: unload
    /// there, then go to `waypoints[1]`, its parking spot, and idle) or a waiting point
    /// (`first_waypoint` 0: hold there in mode `waiting` until a berth is given)
    Dock = 8,
}

impl CommandKind {
    /// From the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::StartRun,
            2 => Self::Pause,
            3 => Self::Resume,
            4 => Self::Abort,
            5 => Self::ReturnHome,
            6 => Self::Shutdown,
            7 => Self::SetEnvironment,
            8 => Self::Dock,
            _ => return None,
        })
    }
}

/// A command to one robot of a worker.
#[derive(Debug, Clone, Copy, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("skimmer::Command.v4")]
pub struct Command {
    /// command sequence number, from 1, per worker
    pub seq: u64,
    /// [`CommandKind`] as u32
    pub kind: u32,
    /// robot index in the worker
    pub robot_index: u32,
    /// the run (StartRun), chosen by the mothership, never 0
    pub run_id: u64,
    /// cruise speed v_d [m/s]
    pub v_d_mps: f64,
    /// minimum look-ahead [m]
    pub l_min_m: f64,
    /// maximum look-ahead [m]
    pub l_max_m: f64,
    /// valid entries in `waypoints` and `density_kg_per_m2`
    pub waypoint_count: u32,
    /// waypoint to head for first (a resumed run starts mid-way; 1 for a fresh run)
    pub first_waypoint: u32,
    /// the run's path [m]; for ReturnHome, `waypoints[0]` is the mothership
    pub waypoints: [[f64; 2]; MAX_RUN_WAYPOINTS],
    /// trash density swept on segment i → i+1 [kg/m²]; 0 on transits and turns
    pub density_kg_per_m2: [f32; MAX_RUN_WAYPOINTS],
    /// StartRun: the waypoints but the last (the mothership) are in the frame of the run's
    /// trash, which drifts with the sea; with `drift_set` 1 that frame has drifted
    /// `drift_origin_m` so far, with 0 it is the frame the robot already follows (its last run
    /// was of the same mission)
    pub drift_origin_m: [f64; 2],
    /// see `drift_origin_m`
    pub drift_set: u32,
    /// padding
    pub _pad: u32,
    /// StartRun: where the trash's drifter was released, in the trash's frame [m] (where the
    /// current varies in space, the frame drifts with the water there)
    pub drifter_m: [f64; 2],
    /// SetEnvironment: the sea state
    pub sea: crate::sea::Environment,
}

impl Default for Command {
    fn default() -> Self {
        Self {
            seq: 0,
            kind: 0,
            robot_index: 0,
            run_id: 0,
            v_d_mps: 0.0,
            l_min_m: 0.0,
            l_max_m: 0.0,
            waypoint_count: 0,
            first_waypoint: 0,
            waypoints: [[0.0; 2]; MAX_RUN_WAYPOINTS],
            density_kg_per_m2: [0.0; MAX_RUN_WAYPOINTS],
            drift_origin_m: [0.0; 2],
            drift_set: 0,
            _pad: 0,
            drifter_m: [0.0; 2],
            sea: crate::sea::Environment::default(),
        }
    }
}

impl Command {
    /// The valid waypoints.
    pub fn waypoints(&self) -> &[[f64; 2]] {
        &self.waypoints[..(self.waypoint_count as usize).min(MAX_RUN_WAYPOINTS)]
    }

    /// Copies a path into the command; errors past [`MAX_RUN_WAYPOINTS`] or on length mismatch.
    pub fn set_path(
        &mut self,
        waypoints: &[[f64; 2]],
        density_kg_per_m2: &[f32],
    ) -> Result<(), ShmError> {
        if waypoints.len() > MAX_RUN_WAYPOINTS {
            return Err(ShmError(format!(
                "a run of {} waypoints exceeds the {MAX_RUN_WAYPOINTS} one command carries",
                waypoints.len()
            )));
        }
        if density_kg_per_m2.len() != waypoints.len() {
            return Err(ShmError(format!(
                "{} densities for {} waypoints",
                density_kg_per_m2.len(),
                waypoints.len()
            )));
        }
        self.waypoints[..waypoints.len()].copy_from_slice(waypoints);
        self.density_kg_per_m2[..waypoints.len()].copy_from_slice(density_kg_per_m2);
        self.waypoint_count = waypoints.len() as u32;
        Ok(())
    }
}

/// The mothership's heartbeat to a worker: link liveness and flow control.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("skimmer::Heartbeat.v2")]
pub struct Heartbeat {
    /// heartbeat sequence number, from 1
    pub seq: u64,
    /// wall clock at send, ns since the Unix epoch
    pub send_unix_ns: u64,
    /// the newest state batch `seq` the mothership has processed from this worker
    /// (a worker at time scale 0 stays within a window of it)
    pub acked_state_seq: u64,
    /// time scale 0: the sim time the worker's robots may step to [s] (the fleet's slowest
    /// worker plus a window, so that every worker's robots are at about the same sim time and
    /// the mothership can compare where they are); 0: no limit
    pub sim_time_limit_s: f64,
}

/// The header of a traffic batch: for each robot of a worker, the robots near it (its
/// collision avoidance keeps clear of them). The batch is a slice of [`NeighbourState`], grouped
/// by `robot_index`; a robot with none listed has no neighbour.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("skimmer::TrafficHeader.v1")]
pub struct TrafficHeader {
    /// batch sequence number, from 1
    pub seq: u64,
}

/// One robot near a robot of the worker, as the mothership last heard it.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("skimmer::NeighbourState.v3")]
pub struct NeighbourState {
    /// the worker's robot this is for (its index in the worker)
    pub robot_index: u32,
    /// who the neighbour is: its slot in the fleet (stable while the mothership runs)
    pub key: u32,
    /// how old the state is, on the receiving robot's clock, when sent [s of sim time]
    pub age_s: f64,
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
    /// yaw rate [rad/s, counter-clockwise]: how fast its bow and stern swing (its brake sees a
    /// turning neighbour's swing towards it)
    pub omega_rad_s: f64,
    /// velocity over ground, east [m/s]
    pub vx_mps: f64,
    /// velocity over ground, north [m/s]
    pub vy_mps: f64,
    /// 1: restricted in its ability to manoeuvre (sweeping, unloading, waiting, holding
    /// station, idle): others keep clear of it
    pub restricted: u32,
    /// 1: `intent_m` holds where it is headed ([`RobotState::intent_m`])
    pub has_intent: u32,
    /// where it is headed, over ground (east, north) [m]
    pub intent_m: [[f64; 2]; INTENT_POINTS],
}

/// Wall clock in ns since the Unix epoch (0 if the clock is before it).
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Service names of worker `worker_id`.
pub mod names {
    /// `skimmer/worker/W/state`
    pub fn state(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/state")
    }
    /// `skimmer/worker/W/events`
    pub fn events(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/events")
    }
    /// `skimmer/worker/W/to-server`
    pub fn to_server(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/to-server")
    }
    /// `skimmer/worker/W/command`
    pub fn command(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/command")
    }
    /// `skimmer/worker/W/heartbeat`
    pub fn heartbeat(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/heartbeat")
    }
    /// `skimmer/worker/W/traffic`
    pub fn traffic(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/traffic")
    }
    /// `skimmer/worker/W/to-worker`
    pub fn to_worker(worker_id: &str) -> String {
        format!("skimmer/worker/{worker_id}/to-worker")
    }
    /// The worker's iceoryx2 node name, `worker/W` (how dead-node detection finds it).
    pub fn node(worker_id: &str) -> String {
        format!("worker/{worker_id}")
    }
}

/// A valid worker id: 1 to 32 characters of `[A-Za-z0-9_.-]`.
pub fn check_worker_id(id: &str) -> Result<(), ShmError> {
    if id.is_empty()
        || id.len() > 32
        || !id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
    {
        return Err(ShmError(format!(
            "worker id {id:?}: use 1 to 32 characters of [A-Za-z0-9_.-]"
        )));
    }
    Ok(())
}

fn service_name(name: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(name).map_err(err(name))
}

/// Creates an iceoryx2 node named `name` with the instance's config, with iceoryx2's own signal
/// handling off (the processes handle SIGINT/SIGTERM themselves).
pub fn node(cfg: &Config, name: &str) -> Result<Node<ipc::Service>, ShmError> {
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(err(name))?)
        .config(cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(err("create iceoryx2 node"))
}

/// The pub/sub service `name`'s builder with the limits of every pub/sub service here, which both
/// sides must agree on: one publisher, `subscribers` subscribers of up to `buffer` samples each,
/// no history, safe overflow (a slow reader loses the oldest samples, the writer never blocks).
/// The caller opens it (iceoryx2 opens fixed-size and slice payloads with different methods).
fn pubsub<T: std::fmt::Debug + IceoryxSend + ?Sized>(
    node: &Node<ipc::Service>,
    name: &str,
    subscribers: usize,
    buffer: usize,
) -> Result<publish_subscribe_builder::Builder<T, (), ipc::Service>, ShmError> {
    Ok(node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(subscribers)
        .max_nodes(4)
        .history_size(0)
        .subscriber_max_buffer_size(buffer)
        .enable_safe_overflow(true))
}

/// State batches, worker → server: a [`BatchHeader`] and one [`RobotState`] per robot. The latest
/// win if the server falls behind (safe overflow); the buffer covers the time-scale-0 flow-control
/// window of 64 batches.
pub fn state_service(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<PubSubFactory<[RobotState], BatchHeader>, ShmError> {
    let name = names::state(worker_id);
    pubsub::<[RobotState]>(node, &name, 2, 64)?
        .user_header::<BatchHeader>()
        .open_or_create()
        .map_err(err(&name))
}

/// Events, worker → server: a deep buffer, since events must not be lost.
pub fn events_service(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<PubSubFactory<RobotEvent>, ShmError> {
    let name = names::events(worker_id);
    pubsub::<RobotEvent>(node, &name, 2, 4096)?
        .open_or_create()
        .map_err(err(&name))
}

/// Commands, server → worker.
pub fn command_service(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<PubSubFactory<Command>, ShmError> {
    let name = names::command(worker_id);
    pubsub::<Command>(node, &name, 1, 64)?
        .open_or_create()
        .map_err(err(&name))
}

/// Heartbeats, server → worker: only the newest matters.
pub fn heartbeat_service(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<PubSubFactory<Heartbeat>, ShmError> {
    let name = names::heartbeat(worker_id);
    pubsub::<Heartbeat>(node, &name, 1, 4)?
        .open_or_create()
        .map_err(err(&name))
}

/// Traffic, server → worker: only the newest matters.
pub fn traffic_service(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<PubSubFactory<[NeighbourState], TrafficHeader>, ShmError> {
    let name = names::traffic(worker_id);
    pubsub::<[NeighbourState]>(node, &name, 1, 2)?
        .user_header::<TrafficHeader>()
        .open_or_create()
        .map_err(err(&name))
}

fn wake_service(node: &Node<ipc::Service>, name: &str) -> Result<EventFactory, ShmError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(2)
        .max_listeners(2)
        .max_nodes(4)
        .notifier_dead_event(EventId::new(WAKE_PEER_DEAD))
        .open_or_create()
        .map_err(err(name))
}

/// The wake-up event a worker notifies after sending state or events.
pub fn to_server_event(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<EventFactory, ShmError> {
    wake_service(node, &names::to_server(worker_id))
}

/// The wake-up event the server notifies after sending a command or heartbeat.
pub fn to_worker_event(
    node: &Node<ipc::Service>,
    worker_id: &str,
) -> Result<EventFactory, ShmError> {
    wake_service(node, &names::to_worker(worker_id))
}

/// The worker's side of its services, all on the worker's thread.
pub struct WorkerPorts {
    /// state batches out
    pub state: Publisher<ipc::Service, [RobotState], BatchHeader>,
    /// events out
    pub events: Publisher<ipc::Service, RobotEvent, ()>,
    /// wakes the server
    pub to_server: Notifier<ipc::Service>,
    /// commands in
    pub commands: Subscriber<ipc::Service, Command, ()>,
    /// heartbeats in
    pub heartbeats: Subscriber<ipc::Service, Heartbeat, ()>,
    /// traffic in
    pub traffic: Subscriber<ipc::Service, [NeighbourState], TrafficHeader>,
    /// woken by the server
    pub to_worker: Listener<ipc::Service>,
}

impl std::fmt::Debug for WorkerPorts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("WorkerPorts")
    }
}

impl WorkerPorts {
    /// Opens (or creates) worker `worker_id`'s services and its ports, for a worker hosting
    /// `robots` robots (the length of every state batch it sends, 1 to
    /// [`MAX_ROBOTS_PER_WORKER`]).
    pub fn open(
        node: &Node<ipc::Service>,
        worker_id: &str,
        robots: usize,
    ) -> Result<Self, ShmError> {
        check_worker_id(worker_id)?;
        if !(1..=MAX_ROBOTS_PER_WORKER).contains(&robots) {
            return Err(ShmError(format!(
                "a worker hosts 1 to {MAX_ROBOTS_PER_WORKER} robots, not {robots}"
            )));
        }
        Ok(Self {
            state: state_service(node, worker_id)?
                .publisher_builder()
                .initial_max_slice_len(robots)
                .allocation_strategy(AllocationStrategy::Static)
                .create()
                .map_err(err("state publisher"))?,
            events: events_service(node, worker_id)?
                .publisher_builder()
                .create()
                .map_err(err("events publisher"))?,
            to_server: to_server_event(node, worker_id)?
                .notifier_builder()
                .default_event_id(EventId::new(WAKE_DATA))
                .create()
                .map_err(err("to-server notifier"))?,
            commands: command_service(node, worker_id)?
                .subscriber_builder()
                .create()
                .map_err(err("command subscriber"))?,
            heartbeats: heartbeat_service(node, worker_id)?
                .subscriber_builder()
                .create()
                .map_err(err("heartbeat subscriber"))?,
            traffic: traffic_service(node, worker_id)?
                .subscriber_builder()
                .create()
                .map_err(err("traffic subscriber"))?,
            to_worker: to_worker_event(node, worker_id)?
                .listener_builder()
                .create()
                .map_err(err("to-worker listener"))?,
        })
    }
}

/// The server's side of one worker's services.
pub struct ServerPorts {
    /// state batches in
    pub state: Subscriber<ipc::Service, [RobotState], BatchHeader>,
    /// events in
    pub events: Subscriber<ipc::Service, RobotEvent, ()>,
    /// woken by the worker
    pub to_server: Listener<ipc::Service>,
    /// commands out
    pub commands: Publisher<ipc::Service, Command, ()>,
    /// heartbeats out
    pub heartbeats: Publisher<ipc::Service, Heartbeat, ()>,
    /// traffic out (grows with the batch: the server's side, not the 5 ms loop)
    pub traffic: Publisher<ipc::Service, [NeighbourState], TrafficHeader>,
    /// wakes the worker
    pub to_worker: Notifier<ipc::Service>,
}

impl std::fmt::Debug for ServerPorts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ServerPorts")
    }
}

impl ServerPorts {
    /// Opens (or creates) worker `worker_id`'s services and the server's ports on them.
    pub fn open(node: &Node<ipc::Service>, worker_id: &str) -> Result<Self, ShmError> {
        check_worker_id(worker_id)?;
        Ok(Self {
            state: state_service(node, worker_id)?
                .subscriber_builder()
                .create()
                .map_err(err("state subscriber"))?,
            events: events_service(node, worker_id)?
                .subscriber_builder()
                .create()
                .map_err(err("events subscriber"))?,
            to_server: to_server_event(node, worker_id)?
                .listener_builder()
                .create()
                .map_err(err("to-server listener"))?,
            commands: command_service(node, worker_id)?
                .publisher_builder()
                .create()
                .map_err(err("command publisher"))?,
            heartbeats: heartbeat_service(node, worker_id)?
                .publisher_builder()
                .create()
                .map_err(err("heartbeat publisher"))?,
            traffic: traffic_service(node, worker_id)?
                .publisher_builder()
                .initial_max_slice_len(64)
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .create()
                .map_err(err("traffic publisher"))?,
            to_worker: to_worker_event(node, worker_id)?
                .notifier_builder()
                .default_event_id(EventId::new(WAKE_DATA))
                .create()
                .map_err(err("to-worker notifier"))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_path_bounds() {
        let mut c = Command::default();
        let wps = vec![[1.0, 2.0]; 3];
        c.set_path(&wps, &[0.0, 0.1, 0.0]).unwrap();
        assert_eq!(c.waypoints(), &wps[..]);
        let too_many = vec![[0.0, 0.0]; MAX_RUN_WAYPOINTS + 1];
        let e = c
            .set_path(&too_many, &vec![0.0; MAX_RUN_WAYPOINTS + 1])
            .unwrap_err();
        assert!(e.0.contains("exceeds the 1024"), "{e}");
    }

    #[test]
    fn modes_round_trip_and_unknown_values_are_errors() {
        for (i, m) in RobotMode::ALL.into_iter().enumerate() {
            assert_eq!(m as u32, i as u32);
            assert_eq!(RobotMode::try_from(m as u32), Ok(m));
        }
        for v in [8, 9, 0x100, u32::MAX] {
            assert_eq!(RobotMode::try_from(v), Err(UnknownMode(v)));
        }
        assert_eq!(UnknownMode(9).to_string(), "unknown robot mode 9");
    }

    #[test]
    fn names_are_checked() {
        assert!(config("t1").is_ok());
        assert!(config("").is_err());
        assert!(config("a/b").is_err());
        assert!(check_worker_id("r1").is_ok());
        assert!(check_worker_id("w 1").is_err());
    }

    #[test]
    fn round_trip_between_ports() {
        let cfg = config(&format!("prototest{}", std::process::id())).unwrap();
        let server_node = node(&cfg, "server").unwrap();
        let worker_node = node(&cfg, "worker/r1").unwrap();
        let server = ServerPorts::open(&server_node, "r1").unwrap();
        let worker = WorkerPorts::open(&worker_node, "r1", 2).unwrap();
        assert!(WorkerPorts::open(&worker_node, "r2", MAX_ROBOTS_PER_WORKER + 1).is_err());

        let mut s = worker.state.loan_slice_uninit(2).unwrap();
        s.user_header_mut().seq = 1;
        s.user_header_mut().pid = 7;
        let s = s.write_from_fn(|i| RobotState {
            robot_index: i as u32,
            x: 4.5 + i as f64,
            ..RobotState::default()
        });
        s.send().unwrap();
        // a batch is never longer than the worker's fleet
        assert!(worker.state.loan_slice_uninit(3).is_err());
        worker.to_server.notify().unwrap();
        let mut woken = 0;
        server
            .to_server
            .timed_wait(|_| woken += 1, std::time::Duration::from_secs(1))
            .unwrap();
        assert_eq!(woken, 1);
        let b = server.state.receive().unwrap().unwrap();
        assert_eq!(b.user_header().seq, 1);
        assert_eq!(b.user_header().pid, 7);
        assert_eq!(b.payload().len(), 2);
        assert_eq!(b.payload()[1].x, 5.5);
        assert_eq!(b.payload()[1].robot_index, 1);

        let mut c = server.commands.loan().unwrap();
        c.payload_mut().kind = CommandKind::Pause as u32;
        c.send().unwrap();
        server.to_worker.notify().unwrap();
        let cmd = worker.commands.receive().unwrap().unwrap();
        assert_eq!(CommandKind::from_u32(cmd.kind), Some(CommandKind::Pause));
        drop((cmd, b, server, worker, server_node, worker_node));
        assert!(remove_instance_files(&format!("prototest{}", std::process::id())) > 0);
    }
}
