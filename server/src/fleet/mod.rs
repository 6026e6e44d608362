//! The fleet: the robots, as the rest of the mothership sees them.
//!
//! A [`FleetHandle`] is all that missions and the API need: the latest state of every robot
//! (a `watch` channel, latest wins), robot events (lossless to the mission manager through an
//! unbounded `mpsc`, and best-effort to WebSocket clients through a `broadcast`), and
//! [`FleetCommand`]s. The backend that fills it — worker processes over iceoryx2 shared memory,
//! on plain threads — lives in [`shm`]; its ports never leave their thread. [`shm`] is the setup
//! and the event loop; the decisions on a worker's liveness are the pure [`supervisor::verdict`];
//! `ingest` turns batches and events into telemetry and snapshots; `process` spawns, restarts,
//! kills and shuts down the worker processes.

pub mod dock;
mod ingest;
mod process;
pub mod remote;
pub mod rounds;
mod send;
pub mod shm;
pub mod supervisor;
mod traffic;

use serde::Serialize;
use skimmer_proto::RobotSpec;
use skimmer_proto::sea::{Environment, SeaError};
use skimmer_proto::shm::RobotMode;

use crate::ids::RunId;
use crate::world::{DEFAULT_TRACK_PERIOD_S, World};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use tokio::sync::{broadcast, mpsc, watch};

/// How the mothership sees a robot's link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Health {
    /// its worker is being started, or has not sent a state yet
    #[default]
    Starting,
    /// states arriving
    Up,
    /// its worker died or went silent; being restarted
    Lost,
}

/// Where a robot's worker runs, as the mothership reaches it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Link {
    /// a process on this host, over shared memory; the mothership starts and restarts it
    #[default]
    Local,
    /// on another host, over the network (`remote`); it joins by itself
    Remote,
}

/// The latest state of one robot, as served over REST and WebSocket.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RobotTelemetry {
    /// robot id
    pub robot_id: String,
    /// worker process hosting it
    pub worker_id: String,
    /// link health
    pub health: Health,
    /// `local` (shared memory) or `remote` (another host, over the network); served in
    /// `/robots` beside the state, not in the state frames (whose fields are pinned)
    #[serde(skip)]
    pub link: Link,
    /// what it is doing; in JSON `idle`, `transiting`, `sweeping`, `returning`, `unloading`,
    /// `paused` or `link_lost`
    pub mode: RobotMode,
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
    /// look-ahead distance [m]
    pub l_d: f64,
    /// look-ahead point [m]
    pub lookahead: [f64; 2],
    /// left thruster input [%]
    pub u_left: f64,
    /// right thruster input [%]
    pub u_right: f64,
    /// trash in the hopper [kg] (the world's figure)
    pub trash_on_board_kg: f64,
    /// hopper capacity [kg]
    pub capacity_kg: f64,
    /// odometer since its worker started [m]
    pub distance_m: f64,
    /// thrust work since its worker started [J]
    pub energy_j: f64,
    /// run being flown
    pub run_id: Option<RunId>,
    /// index of the target waypoint in the run
    pub waypoint_index: u32,
    /// waypoints in the run
    pub waypoint_count: u32,
    /// simulated time of the robot [s]
    pub sim_time_s: f64,
    /// wall clock when the worker published this state [ns since the Unix epoch]
    pub publish_unix_ns: u64,
    /// wall clock when the mothership received it [ns since the Unix epoch]
    pub receive_unix_ns: u64,
    /// the current as the robot estimates it from its own motion
    pub current_estimate: CurrentEstimate,
    /// how far the frame of its run's trash has drifted [m]: (x, y) less this is where it is
    /// among its run's waypoints (all but the mothership drift with the trash)
    pub drift_m: [f64; 2],
    /// where it is headed over ground: the point it steers for and the waypoints after
    /// (`RobotState::intent_m`; its neighbours' avoidance predicts it along them:
    /// `fleet::traffic`); `None` off a path. Not served
    #[serde(skip)]
    pub intent: Option<[[f64; 2]; skimmer_proto::shm::INTENT_POINTS]>,
}

impl RobotTelemetry {
    /// Its velocity over ground: its surge and sway through the water, turned into the world
    /// frame, plus its estimate of the current [m/s, east and north].
    pub fn ground_velocity(&self) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [
            self.v_x * c - self.v_y * s + self.current_estimate.east_mps,
            self.v_x * s + self.v_y * c + self.current_estimate.north_mps,
        ]
    }
}

/// A robot's estimate of the surface current. Only the components are kept (a state is written
/// into the telemetry 1.5 M times a second headless); the speed and the direction are worked
/// out when it is serialised: `{"east_mps", "north_mps", "speed_mps", "to_deg"}`, `to_deg`
/// where the water flows to, clockwise from north, in [0, 360) (0 in still water).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CurrentEstimate {
    /// east component [m/s]
    pub east_mps: f64,
    /// north component [m/s]
    pub north_mps: f64,
}

impl CurrentEstimate {
    /// Its speed [m/s].
    pub fn speed_mps(&self) -> f64 {
        self.east_mps.hypot(self.north_mps)
    }

    /// Where it flows to, clockwise from north, in [0, 360) [deg] (0 in still water).
    pub fn to_deg(&self) -> f64 {
        if self.east_mps == 0.0 && self.north_mps == 0.0 {
            return 0.0; // (atan2 of signed zeros is 0, -0, 180 or -180)
        }
        let d = self.east_mps.atan2(self.north_mps).to_degrees();
        let d = if d < 0.0 { d + 360.0 } else { d };
        // a tiny negative angle rounds up to 360; atan2(-0, x) is -0: neither in the JSON
        if d >= 360.0 { 0.0 } else { d.abs() }
    }
}

impl Serialize for CurrentEstimate {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("CurrentEstimate", 4)?;
        st.serialize_field("east_mps", &self.east_mps)?;
        st.serialize_field("north_mps", &self.north_mps)?;
        st.serialize_field("speed_mps", &self.speed_mps())?;
        st.serialize_field("to_deg", &self.to_deg())?;
        st.end()
    }
}

/// Every robot's latest state.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FleetSnapshot {
    /// one entry per robot, in a stable order
    pub robots: Vec<RobotTelemetry>,
    /// state batches ingested since start
    pub states_received: u64,
    /// control-step deadline misses reported by the workers, summed
    pub deadline_misses: u64,
    /// control steps reported by the workers, summed
    pub steps: u64,
    /// state batches dropped whole since start because a robot's mode was one this build does
    /// not know
    pub bad_batches: u64,
    /// ticks at which a worker's samples were found without its wake-up (the fleet thread then
    /// reads every worker at each tick as well)
    pub missed_wakes: u64,
    /// how close the robots' hulls have come since start (`world::traffic`)
    pub separation: crate::world::traffic::SeparationFigures,
    /// the safety distance between hulls [m]
    pub safety_distance_m: f64,
}

/// Something that happened to a robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FleetEvent {
    /// the robot's worker is up and idle
    RobotUp {
        /// robot id
        robot_id: String,
    },
    /// the robot's worker died or went silent
    RobotLost {
        /// robot id
        robot_id: String,
        /// run it was flying
        run_id: Option<RunId>,
        /// waypoint index it was heading for
        waypoint_index: u32,
        /// trash on board at its last state [kg]
        trash_on_board_kg: f64,
        /// time from its last state to the detection [ms]
        detected_after_ms: f64,
    },
    /// a run was accepted by the robot
    RunStarted {
        /// robot id
        robot_id: String,
        /// run id
        run_id: RunId,
    },
    /// a waypoint was reached
    WaypointReached {
        /// robot id
        robot_id: String,
        /// run id
        run_id: RunId,
        /// index in the run's waypoints
        waypoint: u32,
    },
    /// the robot is back at the mothership and unloaded
    RunFinished {
        /// robot id
        robot_id: String,
        /// run id
        run_id: RunId,
        /// trash the run's intake took [kg]
        trash_kg: f64,
    },
    /// the hopper is full (the world says so: [`crate::world`]); the robot is to go home
    HopperFull {
        /// robot id
        robot_id: String,
        /// run id
        run_id: RunId,
        /// trash on board [kg]
        trash_kg: f64,
        /// the waypoint it was heading for
        waypoint_index: u32,
        /// where it filled, east [m]
        x: f64,
        /// where it filled, north [m]
        y: f64,
    },
    /// two robots' hulls came closer than the safety distance (an episode begins:
    /// `world::traffic`); one event per episode, and another if they then touch
    NearMiss {
        /// one robot
        robot_id: String,
        /// the other
        other_id: String,
        /// their hulls' distance when it was measured [m] (0: touching)
        distance_m: f64,
        /// they touch
        contact: bool,
        /// where, midway between them, east [m]
        x: f64,
        /// likewise, north [m]
        y: f64,
    },
    /// paused on command
    Paused {
        /// robot id
        robot_id: String,
    },
    /// resumed on command
    Resumed {
        /// robot id
        robot_id: String,
    },
    /// the run was dropped on command
    Aborted {
        /// robot id
        robot_id: String,
        /// run id
        run_id: RunId,
        /// trash the run's intake took [kg]
        trash_kg: f64,
    },
    /// the robot lost its link to the mothership and holds position
    LinkLost {
        /// robot id
        robot_id: String,
    },
    /// the link is back
    LinkRestored {
        /// robot id
        robot_id: String,
    },
    /// the robot refused a command
    CommandRejected {
        /// robot id
        robot_id: String,
        /// the command's kind, as in `skimmer_proto::shm::CommandKind`
        command: u32,
    },
}

impl FleetEvent {
    /// Whether the mission manager acts on it at once (dispatch, requeue, send home): headless,
    /// the robots then wait for its round (`rounds`). A waypoint reached or a near miss does
    /// not (each run has hundreds of waypoints: a round for each cost headless runs 7× their
    /// speed), except the one that ends a run's last lane, which the fleet thread checks against
    /// the world (`World::past_last_lane`).
    pub fn asks_a_round(&self) -> bool {
        matches!(
            self,
            FleetEvent::RobotUp { .. }
                | FleetEvent::RobotLost { .. }
                | FleetEvent::RunFinished { .. }
                | FleetEvent::HopperFull { .. }
                | FleetEvent::Aborted { .. }
        )
    }
}

impl From<crate::world::HopperFull> for FleetEvent {
    fn from(f: crate::world::HopperFull) -> Self {
        FleetEvent::HopperFull {
            robot_id: f.robot_id,
            run_id: f.run_id,
            trash_kg: f.trash_kg,
            waypoint_index: f.waypoint_index,
            x: f.at[0],
            y: f.at[1],
        }
    }
}

/// A run as sent to a robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RunDispatch {
    /// run id, unique in the mothership's store, never 0
    pub run_id: RunId,
    /// path [m]; first and last are the mothership
    pub waypoints: Vec<[f64; 2]>,
    /// density swept on segment i → i+1 [kg/m²]; 0 on transits and turns; same length as
    /// `waypoints`
    pub density_kg_per_m2: Vec<f32>,
    /// waypoint to head for first (1 for a fresh run)
    pub first_waypoint: u32,
    /// cruise speed [m/s]
    pub v_d_mps: f64,
    /// minimum look-ahead [m]
    pub l_min_m: f64,
    /// maximum look-ahead [m]
    pub l_max_m: f64,
    /// the frame of the run's trash, which drifts with the sea (every waypoint but the last,
    /// the mothership, is in it): `None` goes on in the one the robot follows, `Some(d)` starts
    /// it at a drift of `d` [m] (the mission core's dispatch asks for 0; the world fills in
    /// what it knows as the command goes out, [`crate::world::World::drift_origin`])
    pub drift_origin_m: Option<[f64; 2]>,
    /// where the trash's drifter was released, in the trash's frame (the middle of the mission's
    /// trash): where the current varies in space, the frame drifts with the water there
    pub drifter_m: [f64; 2],
}

/// What the mothership asks of a robot.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetCommand {
    /// fly a run
    StartRun {
        /// robot id
        robot_id: String,
        /// the run
        run: RunDispatch,
    },
    /// hold position
    Pause {
        /// robot id
        robot_id: String,
    },
    /// go on
    Resume {
        /// robot id
        robot_id: String,
    },
    /// drop the run and idle
    Abort {
        /// robot id
        robot_id: String,
    },
    /// drop the run and go back to the mothership
    ReturnHome {
        /// robot id
        robot_id: String,
    },
}

impl FleetCommand {
    /// The robot the command is for.
    pub fn robot_id(&self) -> &str {
        match self {
            Self::StartRun { robot_id, .. }
            | Self::Pause { robot_id }
            | Self::Resume { robot_id }
            | Self::Abort { robot_id }
            | Self::ReturnHome { robot_id } => robot_id,
        }
    }
}

/// A command could not be handed to the fleet.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FleetError {
    /// no such robot
    #[error("no robot {0:?}")]
    UnknownRobot(String),
    /// the fleet backend has stopped
    #[error("the fleet is shutting down")]
    Stopped,
    /// the run does not fit a command
    #[error("{0}")]
    RunTooLong(String),
    /// a sea state out of its domain (the field is named as in `Environment::validate` with the
    /// prefix `environment`)
    #[error("{0}")]
    BadSeaState(SeaError),
}

/// The mothership's view of, and hold on, its robots. Cheap to clone.
#[derive(Debug, Clone)]
pub struct FleetHandle {
    /// the robots, their specs, in a stable order
    pub robots: Arc<Vec<RobotSpec>>,
    /// robot id → index in `robots` (lookups are per state sample and per request: O(1))
    index: Arc<HashMap<String, usize>>,
    /// the latest state of every robot
    pub snapshot: watch::Receiver<Arc<FleetSnapshot>>,
    /// events for WebSocket clients (best effort: a lagging receiver skips)
    pub events: broadcast::Sender<FleetEvent>,
    /// the world the robots sweep, fed by the backend from every state it receives
    pub world: Arc<Mutex<World>>,
    commands: mpsc::UnboundedSender<FleetCommand>,
    /// the sea state the robots sail in now (the live value: [`FleetHandle::set_environment`]
    /// writes it, the backend sends it to its workers and spawns every worker it (re)starts in it)
    sea: Arc<watch::Sender<Environment>>,
    /// headless, the fleet asks the mission manager for its rounds here ([`rounds`])
    pub rounds: Arc<rounds::RoundSync>,
    /// what the link to robots on other hosts counted ([`remote`]; zeros without one)
    pub link_stats: Arc<remote::LinkStats>,
}

/// The backend's end of a [`FleetHandle`].
#[derive(Debug)]
pub struct FleetBackend {
    /// publish snapshots here
    pub snapshot: watch::Sender<Arc<FleetSnapshot>>,
    /// publish events to WebSocket clients here
    pub events: broadcast::Sender<FleetEvent>,
    /// publish events to the mission manager here (lossless)
    pub mission_events: mpsc::UnboundedSender<FleetEvent>,
    /// commands arrive here
    pub commands: mpsc::UnboundedReceiver<FleetCommand>,
    /// the world: observe every state, assign every run sent
    pub world: Arc<Mutex<World>>,
    /// the sea state the robots are to sail in now, always valid: give it to every worker, once
    /// per change, and (re)start every worker in it
    pub sea: watch::Receiver<Environment>,
    /// headless, ask the mission manager for a round here when it has something to act on
    pub rounds: Arc<rounds::RoundSync>,
}

/// A handle, its backend's end, and the mission manager's lossless event stream.
pub fn channels(
    robots: Vec<RobotSpec>,
) -> (
    FleetHandle,
    FleetBackend,
    mpsc::UnboundedReceiver<FleetEvent>,
) {
    let (snap_tx, snap_rx) = watch::channel(Arc::new(FleetSnapshot::default()));
    let (ev_tx, _) = broadcast::channel(4096);
    let (mission_tx, mission_rx) = mpsc::unbounded_channel();
    let (cmd_tx, cmd_rx) = mpsc::unbounded_channel();
    let (sea_tx, sea_rx) = watch::channel(Environment::default());
    let world = Arc::new(Mutex::new(World::new(&robots, DEFAULT_TRACK_PERIOD_S)));
    let rounds = Arc::new(rounds::RoundSync::default());
    (
        FleetHandle {
            index: Arc::new(
                robots
                    .iter()
                    .enumerate()
                    .map(|(i, r)| (r.id.clone(), i))
                    .collect(),
            ),
            robots: Arc::new(robots),
            snapshot: snap_rx,
            events: ev_tx.clone(),
            world: world.clone(),
            commands: cmd_tx,
            sea: Arc::new(sea_tx),
            rounds: rounds.clone(),
            link_stats: Arc::default(),
        },
        FleetBackend {
            snapshot: snap_tx,
            events: ev_tx,
            mission_events: mission_tx,
            commands: cmd_rx,
            world,
            sea: sea_rx,
            rounds,
        },
        mission_rx,
    )
}

impl FleetHandle {
    /// Hands a command to the fleet; it reaches the robot within a control period or two.
    pub fn send(&self, cmd: FleetCommand) -> Result<(), FleetError> {
        if self.robot(cmd.robot_id()).is_none() {
            return Err(FleetError::UnknownRobot(cmd.robot_id().to_string()));
        }
        if let FleetCommand::StartRun { run, .. } = &cmd
            && run.waypoints.len() > skimmer_proto::shm::MAX_RUN_WAYPOINTS
        {
            return Err(FleetError::RunTooLong(format!(
                "run {} has {} waypoints; a robot takes at most {}",
                run.run_id,
                run.waypoints.len(),
                skimmer_proto::shm::MAX_RUN_WAYPOINTS
            )));
        }
        self.commands.send(cmd).map_err(|_| FleetError::Stopped)
    }

    /// The spec of robot `id`.
    pub fn robot(&self, id: &str) -> Option<&RobotSpec> {
        self.index_of(id).map(|i| &self.robots[i])
    }

    /// The position of robot `id` in [`FleetHandle::robots`] (and in the snapshot the fleet
    /// backend publishes, which keeps that order).
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.index.get(id).copied()
    }

    /// The sea state the robots sail in now (still water until one is set).
    pub fn environment(&self) -> Environment {
        *self.sea.borrow()
    }

    /// Sets the sea state, checked first (out of its domain: [`FleetError::BadSeaState`], and
    /// nothing changes). The backend brings every worker to it with one `SetEnvironment`
    /// command (within a housekeeping tick for a worker that is up; one being started, once it
    /// is up) and starts every worker it (re)starts from now on in it. Setting the one in force
    /// sends nothing (the robots' gusts do not start again from their seed).
    pub fn set_environment(&self, env: Environment) -> Result<(), FleetError> {
        env.validate("environment")
            .map_err(FleetError::BadSeaState)?;
        self.sea.send_if_modified(|now| {
            let changed = *now != env;
            *now = env;
            changed
        });
        Ok(())
    }
}
