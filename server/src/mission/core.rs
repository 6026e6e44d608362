//! The mission core: every decision about missions and runs, as a pure state machine.
//!
//! A [`Book`] takes inputs — a fleet event, a sample of the fleet's snapshot, a submission, a
//! cancel, an operator's command, a dispatch round — with the current time as a value ([`Now`]),
//! and pushes the [`Effect`]s they call for: store writes, fleet commands, events to publish. It
//! holds no lock, reads no clock and does no I/O, so every transition is a unit test
//! (`core_tests.rs`). [`super::Missions`] applies an input under its one lock and carries out the
//! effects in order.
//!
//! Dispatch rule: a robot that is up, in mode `idle`, not held by an operator and not flying one of
//! our runs gets the oldest queued run it may fly, its own planned runs first (then any run of a
//! mission whose fleet includes it — a lost run's remainder, or another robot's backlog).

use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use skimmer_proto::shm::{MAX_RUN_WAYPOINTS, RobotMode};
use skimmer_proto::{Plan, PlanRequest, RobotSpec};

use super::model::{MissionRecord, MissionStatus, RunRecord, RunStatus};
use super::raster::Raster;
use super::remainder::{remainder, run_densities};
use super::views::MissionEvent;
use super::{MissionError, OperatorCommand};
use crate::fleet::{FleetCommand, FleetEvent, FleetSnapshot, Health, RunDispatch};
use crate::ids::{MissionId, RunId};
use crate::store::{EventRow, TrackRow};

/// The core's tuning.
#[derive(Debug, Clone)]
pub struct CoreConfig {
    /// time after a dispatch before an idle robot is taken as not flying its run
    pub dispatch_grace: Duration,
    /// most cells of one mission's trash raster (the cell grows past 1 m to stay below)
    pub raster_max_cells: usize,
}

/// The current time, handed to the core as a value.
#[derive(Debug, Clone, Copy)]
pub struct Now {
    /// monotonic time, for grace periods
    pub at: Instant,
    /// wall clock [ms since the Unix epoch], for what is stored and served
    pub unix_ms: i64,
}

/// What a transition asks the world to do, in order.
#[derive(Debug, Clone)]
pub enum Effect {
    /// store a new run (a lost run's requeued remainder)
    InsertRun(RunRecord),
    /// store a run's status and progress
    UpdateRun(RunRecord),
    /// store a mission's status and figures
    UpdateMission {
        /// mission
        id: MissionId,
        /// its status
        status: MissionStatus,
        /// trash collected so far [kg]
        trash_collected_kg: f64,
        /// swept fraction of its raster
        covered_fraction: f64,
    },
    /// store an event
    StoreEvent(EventRow),
    /// store track samples
    StoreTracks(Vec<TrackRow>),
    /// hand a command to the fleet
    Command(FleetCommand),
    /// tell WebSocket clients (the event is also stored, by a [`Effect::StoreEvent`] before it)
    Publish(MissionEvent),
    /// run a dispatch round soon (a robot or a run may have become free)
    Wake,
    /// something an operator should read in the log
    Warn(String),
}

/// Effects, pushed in the order they must be carried out.
pub type Effects = Vec<Effect>;

/// A mission as the core holds it.
#[derive(Debug)]
pub(super) struct MissionEntry {
    pub(super) record: MissionRecord,
    pub(super) raster: Raster,
    pub(super) run_ids: Vec<RunId>,
}

/// A robot as the core sees it.
#[derive(Debug)]
pub(super) struct RobotEntry {
    spec: RobotSpec,
    /// our run it is flying
    pub(super) busy: Option<RunId>,
    /// when that run was dispatched (or taken back up after a restart)
    since: Option<Instant>,
    /// held at home by an operator (`return`) until `resume`
    pub(super) held: bool,
    /// last sampled position and mode
    last: Option<([f64; 2], RobotMode)>,
}

/// Everything the core knows: missions, runs, robots.
#[derive(Debug)]
pub struct Book {
    pub(super) missions: BTreeMap<MissionId, MissionEntry>,
    pub(super) runs: BTreeMap<RunId, RunRecord>,
    pub(super) robots: HashMap<String, RobotEntry>,
    next_mission_id: u64,
    next_run_id: u64,
    config: CoreConfig,
    /// track samples not yet handed to the store
    tracks: Vec<TrackRow>,
}

/// What the store held at start.
#[derive(Debug, Default)]
pub struct Restored {
    /// every mission
    pub missions: Vec<MissionRecord>,
    /// every run
    pub runs: Vec<RunRecord>,
    /// the largest mission id ever stored
    pub max_mission_id: u64,
    /// the largest run id ever stored
    pub max_run_id: u64,
}

impl Book {
    /// An empty book for the fleet `robots`.
    pub fn new(robots: &[RobotSpec], config: CoreConfig) -> Book {
        Book {
            missions: BTreeMap::new(),
            runs: BTreeMap::new(),
            robots: robots
                .iter()
                .map(|s| {
                    let entry = RobotEntry {
                        spec: s.clone(),
                        busy: None,
                        since: None,
                        held: false,
                        last: None,
                    };
                    (s.id.clone(), entry)
                })
                .collect(),
            next_mission_id: 1,
            next_run_id: 1,
            config,
            tracks: Vec::new(),
        }
    }

    /// Takes up what the store held: runs that were in flight go back to their robot, which will
    /// be found flying them, or idle without them (then they are requeued, see [`Book::sample`]).
    /// Call [`Book::replay_tracks`] for each mission and then [`Book::requeue_orphans`].
    pub fn restore(&mut self, stored: Restored, now: Now) {
        self.next_mission_id = self.next_mission_id.max(stored.max_mission_id + 1);
        self.next_run_id = self.next_run_id.max(stored.max_run_id + 1);
        for m in stored.missions {
            let raster = Raster::new(&m.request.map, self.config.raster_max_cells);
            let entry = MissionEntry {
                record: m,
                raster,
                run_ids: vec![],
            };
            self.missions.insert(entry.record.id, entry);
        }
        for r in stored.runs {
            let Some(m) = self.missions.get_mut(&r.mission_id) else {
                continue;
            };
            m.run_ids.push(r.id);
            if r.status.in_flight()
                && !m.record.status.is_terminal()
                && let Some(robot) = &r.flown_by
                && let Some(entry) = self.robots.get_mut(robot)
                && entry.busy.is_none()
            {
                entry.busy = Some(r.id);
                entry.since = Some(now.at);
            }
            self.runs.insert(r.id, r);
        }
    }

    /// Missions whose tracks [`Book::replay_tracks`] should see after a restart.
    pub fn mission_ids(&self) -> Vec<MissionId> {
        self.missions.keys().copied().collect()
    }

    /// Sweeps mission `id`'s raster along its stored tracks, as [`Book::sample`] did live.
    pub fn replay_tracks(&mut self, id: MissionId, tracks: &[TrackRow]) {
        let Some(m) = self.missions.get_mut(&id) else {
            return;
        };
        let swath = crate::plan::swath_m(&m.record.request.fleet);
        let mut last: HashMap<&str, [f64; 2]> = HashMap::new();
        for t in tracks {
            let p = [t.x, t.y];
            if t.mode == RobotMode::Sweeping.as_str()
                && let Some(a) = last.get(t.robot_id.as_str())
            {
                let w = self
                    .robots
                    .get(&t.robot_id)
                    .map_or(swath, |r| r.spec.intake_width_m);
                m.raster.sweep(*a, p, w);
            }
            last.insert(&t.robot_id, p);
        }
    }

    /// Requeues runs in flight whose robot is not flying them (after [`Book::restore`]: a robot
    /// gone from the fleet, or two runs on one robot).
    pub fn requeue_orphans(&mut self, now: Now, fx: &mut Effects) {
        let orphans: Vec<RunId> = self
            .runs
            .values()
            .filter(|r| r.status.in_flight())
            .filter(|r| {
                r.flown_by
                    .as_ref()
                    .is_none_or(|a| self.robots.get(a).and_then(|b| b.busy) != Some(r.id))
            })
            .map(|r| r.id)
            .collect();
        for id in orphans {
            self.take_back(id, None, None, now, fx);
        }
    }

    /// Numbers a planned mission and its runs. Nothing is queued until [`Book::admit`], which the
    /// caller calls once the mission is durable.
    pub fn prepare(
        &mut self,
        request: PlanRequest,
        plan: Plan,
        fleet: Vec<String>,
        now: Now,
    ) -> (MissionRecord, Vec<RunRecord>) {
        let swath_m = crate::plan::swath_m(&request.fleet);
        let id = MissionId(self.next_mission_id);
        self.next_mission_id += 1;
        let mut runs = Vec::new();
        for rp in &plan.robots {
            for (k, run) in rp.runs.iter().enumerate() {
                runs.push(RunRecord {
                    id: self.new_run_id(),
                    mission_id: id,
                    planned_robot: rp.robot_id.clone(),
                    index: k as u32,
                    parent_run: None,
                    waypoints: run.waypoints.clone(),
                    densities: run_densities(&request.map, run, swath_m),
                    status: RunStatus::Queued,
                    flown_by: None,
                    last_waypoint: 0,
                    trash_kg: 0.0,
                    start_trash_kg: 0.0,
                });
            }
        }
        let status = if runs.is_empty() {
            MissionStatus::Done
        } else {
            MissionStatus::Queued
        };
        let record = MissionRecord {
            id,
            created_unix_ms: now.unix_ms,
            status,
            request,
            plan,
            fleet,
            trash_collected_kg: 0.0,
            covered_fraction: 0.0,
        };
        (record, runs)
    }

    fn new_run_id(&mut self) -> RunId {
        let id = RunId(self.next_run_id);
        self.next_run_id += 1;
        id
    }

    /// Queues a prepared mission's runs.
    pub fn admit(&mut self, record: MissionRecord, runs: Vec<RunRecord>, fx: &mut Effects) {
        let raster = Raster::new(&record.request.map, self.config.raster_max_cells);
        let run_ids = runs.iter().map(|r| r.id).collect();
        for r in runs {
            self.runs.insert(r.id, r);
        }
        let entry = MissionEntry {
            record,
            raster,
            run_ids,
        };
        self.missions.insert(entry.record.id, entry);
        fx.push(Effect::Wake);
    }

    /// Cancels mission `id`: its queued runs are dropped, robots flying its runs sent home.
    pub fn cancel(
        &mut self,
        id: MissionId,
        now: Now,
        fx: &mut Effects,
    ) -> Result<(), MissionError> {
        let m = self
            .missions
            .get_mut(&id)
            .ok_or(MissionError::NotFound(id))?;
        if m.record.status.is_terminal() {
            return Err(MissionError::Terminal(id, m.record.status.as_str()));
        }
        m.record.status = MissionStatus::Cancelled;
        let (kg, covered) = (
            collected_kg(&self.runs, &m.run_ids),
            m.raster.covered_fraction(),
        );
        fx.push(Effect::UpdateMission {
            id,
            status: MissionStatus::Cancelled,
            trash_collected_kg: kg,
            covered_fraction: covered,
        });
        let mut home = Vec::new();
        for rid in &m.run_ids {
            let Some(r) = self.runs.get_mut(rid) else {
                continue;
            };
            if r.status.is_terminal() {
                continue;
            }
            if r.status.in_flight()
                && let Some(robot) = &r.flown_by
            {
                home.push(robot.clone());
            }
            r.status = RunStatus::Cancelled;
            fx.push(Effect::UpdateRun(r.clone()));
        }
        emit(
            fx,
            now,
            MissionEvent::MissionStatus {
                mission_id: id,
                status: MissionStatus::Cancelled,
            },
        );
        for robot_id in home {
            fx.push(Effect::Command(FleetCommand::ReturnHome { robot_id }));
        }
        fx.push(Effect::Wake);
        Ok(())
    }

    /// An operator's command to `robot`: the hold policy lives here. `return` sends it home and
    /// holds it there (no new runs; the robot drops its run, whose remainder is requeued when its
    /// `aborted` event comes); `resume` releases such a hold as well as a pause.
    pub fn operator(
        &mut self,
        robot: &str,
        cmd: OperatorCommand,
        fx: &mut Effects,
    ) -> Result<(), MissionError> {
        let entry = self
            .robots
            .get_mut(robot)
            .ok_or_else(|| MissionError::UnknownRobot(robot.to_string()))?;
        let robot_id = robot.to_string();
        fx.push(Effect::Command(match cmd {
            OperatorCommand::Pause => FleetCommand::Pause { robot_id },
            OperatorCommand::Resume => FleetCommand::Resume { robot_id },
            OperatorCommand::Return => FleetCommand::ReturnHome { robot_id },
        }));
        match cmd {
            OperatorCommand::Pause => return Ok(()),
            OperatorCommand::Resume => entry.held = false,
            OperatorCommand::Return => entry.held = true,
        }
        fx.push(Effect::Wake);
        Ok(())
    }

    /// Applies one fleet event; `snap` is the fleet's latest snapshot (where an aborting robot is).
    pub fn on_fleet_event(
        &mut self,
        ev: &FleetEvent,
        snap: &FleetSnapshot,
        now: Now,
        fx: &mut Effects,
    ) {
        self.store_fleet_event(ev, now, fx);
        match ev {
            FleetEvent::RunStarted { run_id, .. } => self.on_run_started(RunId(*run_id), now, fx),
            FleetEvent::WaypointReached {
                run_id, waypoint, ..
            } => self.on_waypoint(RunId(*run_id), *waypoint, fx),
            FleetEvent::RunFinished {
                robot_id,
                run_id,
                trash_kg,
            } => self.on_run_finished(robot_id, RunId(*run_id), *trash_kg, now, fx),
            FleetEvent::Aborted {
                robot_id,
                run_id,
                trash_kg,
            } => {
                let at = snap
                    .robots
                    .iter()
                    .find(|r| &r.robot_id == robot_id)
                    .map(|r| (r.waypoint_index, [r.x, r.y]));
                let run_id = RunId(*run_id);
                if let Some(r) = self.runs.get_mut(&run_id) {
                    r.note_on_board(*trash_kg);
                    fx.push(Effect::UpdateRun(r.clone()));
                }
                self.take_back(run_id, at.map(|a| a.0), at.map(|a| a.1), now, fx);
            }
            FleetEvent::RobotLost {
                robot_id,
                run_id,
                waypoint_index,
                trash_on_board_kg,
                ..
            } => self.on_robot_lost(
                robot_id,
                run_id.map(RunId),
                *waypoint_index,
                *trash_on_board_kg,
                now,
                fx,
            ),
            FleetEvent::CommandRejected { robot_id, command } => {
                let busy = self.robots.get(robot_id).and_then(|b| b.busy);
                if let Some(run_id) = busy
                    && self
                        .runs
                        .get(&run_id)
                        .is_some_and(|r| r.status == RunStatus::Dispatched)
                {
                    fx.push(Effect::Warn(format!(
                        "robot {robot_id} refused run {run_id} (command kind {command}); requeued"
                    )));
                    self.take_back(run_id, None, None, now, fx);
                }
            }
            // the robot flies on with a full hopper (its run ends at the mothership anyway); the
            // event is stored, nothing else changes
            FleetEvent::HopperFull { .. }
            | FleetEvent::RobotUp { .. }
            | FleetEvent::Paused { .. }
            | FleetEvent::Resumed { .. }
            | FleetEvent::LinkLost { .. }
            | FleetEvent::LinkRestored { .. } => {}
        }
    }

    /// Stores `ev` (all but `waypoint_reached`, which the run's progress records), with the
    /// mission of its run when known.
    fn store_fleet_event(&self, ev: &FleetEvent, now: Now, fx: &mut Effects) {
        let mission_of = |run_id: u64| self.runs.get(&RunId(run_id)).map(|r| r.mission_id);
        let (robot_id, mission) = match ev {
            FleetEvent::WaypointReached { .. } => return,
            FleetEvent::RunStarted { robot_id, run_id }
            | FleetEvent::RunFinished {
                robot_id, run_id, ..
            }
            | FleetEvent::HopperFull {
                robot_id, run_id, ..
            }
            | FleetEvent::Aborted {
                robot_id, run_id, ..
            } => (robot_id, mission_of(*run_id)),
            FleetEvent::RobotLost {
                robot_id, run_id, ..
            } => (robot_id, run_id.and_then(mission_of)),
            FleetEvent::RobotUp { robot_id }
            | FleetEvent::Paused { robot_id }
            | FleetEvent::Resumed { robot_id }
            | FleetEvent::LinkLost { robot_id }
            | FleetEvent::LinkRestored { robot_id }
            | FleetEvent::CommandRejected { robot_id, .. } => (robot_id, None),
        };
        fx.push(Effect::StoreEvent(event_row(
            now,
            mission,
            Some(robot_id.clone()),
            ev,
            "robot",
        )));
    }

    fn on_run_started(&mut self, run_id: RunId, now: Now, fx: &mut Effects) {
        if let Some(r) = self.runs.get_mut(&run_id)
            && r.status == RunStatus::Dispatched
        {
            r.status = RunStatus::Active;
            fx.push(Effect::UpdateRun(r.clone()));
            let e = MissionEvent::RunStatus {
                mission_id: r.mission_id,
                run_id,
                robot_id: r.flown_by.clone(),
                status: RunStatus::Active,
            };
            emit(fx, now, e);
        }
    }

    fn on_waypoint(&mut self, run_id: RunId, waypoint: u32, fx: &mut Effects) {
        if let Some(r) = self.runs.get_mut(&run_id)
            && !r.status.is_terminal()
            && waypoint > r.last_waypoint
        {
            r.last_waypoint = waypoint.min(r.last_index());
            if r.status == RunStatus::Dispatched {
                r.status = RunStatus::Active;
            }
            fx.push(Effect::UpdateRun(r.clone()));
        }
    }

    fn on_run_finished(
        &mut self,
        robot_id: &str,
        run_id: RunId,
        unloaded_kg: f64,
        now: Now,
        fx: &mut Effects,
    ) {
        if let Some(b) = self.robots.get_mut(robot_id)
            && b.busy == Some(run_id)
        {
            b.busy = None;
            b.since = None;
        }
        if let Some(r) = self.runs.get_mut(&run_id) {
            r.note_on_board(unloaded_kg);
            if r.status.in_flight() {
                r.status = RunStatus::Finished;
                r.last_waypoint = r.last_index();
            }
            fx.push(Effect::UpdateRun(r.clone()));
            let (mission_id, status) = (r.mission_id, r.status);
            let e = MissionEvent::RunStatus {
                mission_id,
                run_id,
                robot_id: Some(robot_id.to_string()),
                status,
            };
            emit(fx, now, e);
            self.check_done(mission_id, now, fx);
        }
        fx.push(Effect::Wake);
    }

    fn on_robot_lost(
        &mut self,
        robot_id: &str,
        run_id: Option<RunId>,
        heading_for: u32,
        on_board_kg: f64,
        now: Now,
        fx: &mut Effects,
    ) {
        let entry = self.robots.get(robot_id);
        let Some(run_id) = run_id.or_else(|| entry.and_then(|b| b.busy)) else {
            return;
        };
        let at = entry.and_then(|b| b.last).map(|l| l.0);
        if let Some(r) = self.runs.get_mut(&run_id) {
            r.note_on_board(on_board_kg);
        }
        let heading = (heading_for > 0).then_some(heading_for);
        self.take_back(run_id, heading, at, now, fx);
    }

    /// Marks run `run_id` lost and requeues its unswept remainder, from the robot's target
    /// waypoint `heading_for` and last position `at`, or from its last reached waypoint. A run that
    /// was never started is simply queued again; one of a finished or cancelled mission is
    /// cancelled.
    fn take_back(
        &mut self,
        run_id: RunId,
        heading_for: Option<u32>,
        at: Option<[f64; 2]>,
        now: Now,
        fx: &mut Effects,
    ) {
        let Some(run) = self.runs.get_mut(&run_id) else {
            return;
        };
        if let Some(robot) = &run.flown_by
            && let Some(b) = self.robots.get_mut(robot)
            && b.busy == Some(run_id)
        {
            b.busy = None;
            b.since = None;
        }
        if run.status.is_terminal() {
            return;
        }
        let Some(m) = self.missions.get(&run.mission_id) else {
            return;
        };
        if m.record.status.is_terminal() {
            run.status = RunStatus::Cancelled;
            fx.push(Effect::UpdateRun(run.clone()));
            return;
        }
        if run.status == RunStatus::Dispatched && heading_for.is_none() && run.last_waypoint == 0 {
            // never started: simply queue it again
            run.status = RunStatus::Queued;
            run.flown_by = None;
            fx.push(Effect::UpdateRun(run.clone()));
            fx.push(Effect::Wake);
            return;
        }
        let from = heading_for.map_or(run.last_waypoint, |h| h.max(run.last_waypoint));
        run.status = RunStatus::Lost;
        fx.push(Effect::UpdateRun(run.clone()));
        let lost = run.clone();
        emit(
            fx,
            now,
            MissionEvent::RunStatus {
                mission_id: lost.mission_id,
                run_id,
                robot_id: lost.flown_by.clone(),
                status: RunStatus::Lost,
            },
        );
        let mothership = m.record.request.map.mothership;
        if let Some((waypoints, densities)) = remainder(&lost, mothership, from as usize, at) {
            let id = self.new_run_id();
            let row = RunRecord {
                id,
                parent_run: Some(run_id),
                waypoints,
                densities,
                status: RunStatus::Queued,
                flown_by: None,
                last_waypoint: 0,
                trash_kg: 0.0,
                start_trash_kg: 0.0,
                ..lost.clone()
            };
            fx.push(Effect::InsertRun(row.clone()));
            self.runs.insert(id, row);
            if let Some(m) = self.missions.get_mut(&lost.mission_id) {
                m.run_ids.push(id);
            }
            let e = MissionEvent::RunRequeued {
                mission_id: lost.mission_id,
                lost_run_id: run_id,
                run_id: id,
            };
            emit(fx, now, e);
        }
        self.check_done(lost.mission_id, now, fx);
        fx.push(Effect::Wake);
    }

    /// Marks mission `id` done once every run of it is over.
    fn check_done(&mut self, id: MissionId, now: Now, fx: &mut Effects) {
        let Some(m) = self.missions.get_mut(&id) else {
            return;
        };
        if m.record.status.is_terminal() {
            return;
        }
        let runs = &self.runs;
        let all_over = m
            .run_ids
            .iter()
            .filter_map(|r| runs.get(r))
            .all(|r| r.status.is_terminal());
        if !all_over {
            return;
        }
        m.record.status = MissionStatus::Done;
        fx.push(Effect::UpdateMission {
            id,
            status: MissionStatus::Done,
            trash_collected_kg: collected_kg(runs, &m.run_ids),
            covered_fraction: m.raster.covered_fraction(),
        });
        emit(
            fx,
            now,
            MissionEvent::MissionStatus {
                mission_id: id,
                status: MissionStatus::Done,
            },
        );
    }

    /// One sample of the fleet: sweeps the rasters along each sweeping robot's move since the last
    /// sample, records a track sample when `record`, and requeues the run of a robot found idle
    /// without it after the dispatch grace.
    pub fn sample(&mut self, snap: &FleetSnapshot, now: Now, record: bool, fx: &mut Effects) {
        let mut orphans = Vec::new();
        for rt in &snap.robots {
            let Some(entry) = self.robots.get_mut(&rt.robot_id) else {
                continue;
            };
            let p = [rt.x, rt.y];
            let prev = entry.last.replace((p, rt.mode));
            let Some(run_id) = entry.busy else { continue };
            if rt.health == Health::Up
                && rt.mode == RobotMode::Idle
                && rt.run_id != Some(run_id.0)
                && entry
                    .since
                    .is_none_or(|s| now.at.duration_since(s) > self.config.dispatch_grace)
            {
                orphans.push(run_id);
                continue;
            }
            let intake_m = entry.spec.intake_width_m;
            let Some(run) = self.runs.get(&run_id) else {
                continue;
            };
            let Some(m) = self.missions.get_mut(&run.mission_id) else {
                continue;
            };
            if rt.mode == RobotMode::Sweeping
                && let Some((a, _)) = prev
            {
                m.raster.sweep(a, p, intake_m);
            }
            if record {
                self.tracks.push(TrackRow {
                    robot_id: rt.robot_id.clone(),
                    mission_id: run.mission_id.0,
                    t_unix_ms: now.unix_ms,
                    x: rt.x,
                    y: rt.y,
                    theta: rt.theta,
                    mode: rt.mode.as_str().to_string(),
                });
            }
        }
        for run_id in orphans {
            fx.push(Effect::Warn(format!(
                "robot idle but not flying its run {run_id}: requeued"
            )));
            self.take_back(run_id, None, None, now, fx);
        }
    }

    /// Hands the buffered track samples and the running missions' figures to the store.
    pub fn persist(&mut self, fx: &mut Effects) {
        if !self.tracks.is_empty() {
            fx.push(Effect::StoreTracks(std::mem::take(&mut self.tracks)));
        }
        for m in self.missions.values() {
            if m.record.status == MissionStatus::Running {
                fx.push(Effect::UpdateMission {
                    id: m.record.id,
                    status: m.record.status,
                    trash_collected_kg: collected_kg(&self.runs, &m.run_ids),
                    covered_fraction: m.raster.covered_fraction(),
                });
            }
        }
    }

    /// Sends queued runs to idle robots (the dispatch rule of the module docs).
    pub fn dispatch(&mut self, snap: &FleetSnapshot, now: Now, fx: &mut Effects) {
        let mut events = Vec::new();
        for rt in &snap.robots {
            if rt.health != Health::Up || rt.mode != RobotMode::Idle {
                continue;
            }
            let Some(entry) = self.robots.get(&rt.robot_id) else {
                continue;
            };
            if entry.busy.is_some() || entry.held {
                continue;
            }
            let Some(run_id) = self.pick_run(&rt.robot_id) else {
                continue;
            };
            self.send_run(
                run_id,
                &rt.robot_id,
                rt.trash_on_board_kg.max(0.0),
                now,
                fx,
                &mut events,
            );
        }
        for e in events {
            emit(fx, now, e);
        }
    }

    /// The queued run robot `robot` should fly next, if any.
    fn pick_run(&self, robot: &str) -> Option<RunId> {
        self.runs
            .values()
            .filter(|r| r.status == RunStatus::Queued)
            .filter(|r| {
                self.missions.get(&r.mission_id).is_some_and(|m| {
                    !m.record.status.is_terminal() && m.record.fleet.iter().any(|f| f == robot)
                })
            })
            .min_by_key(|r| (r.planned_robot != robot, r.mission_id, r.index, r.id))
            .map(|r| r.id)
    }

    fn send_run(
        &mut self,
        run_id: RunId,
        robot: &str,
        on_board_kg: f64,
        now: Now,
        fx: &mut Effects,
        events: &mut Vec<MissionEvent>,
    ) {
        let (Some(entry), Some(run)) = (self.robots.get_mut(robot), self.runs.get_mut(&run_id))
        else {
            return;
        };
        let Some(m) = self.missions.get_mut(&run.mission_id) else {
            return;
        };
        if run.waypoints.len() > MAX_RUN_WAYPOINTS {
            fx.push(Effect::Warn(format!(
                "run {run_id} has {} waypoints; a robot takes at most {MAX_RUN_WAYPOINTS}: \
                 cancelled",
                run.waypoints.len()
            )));
            run.status = RunStatus::Cancelled;
            fx.push(Effect::UpdateRun(run.clone()));
            return;
        }
        let params = m.record.request.params;
        let dispatch = RunDispatch {
            run_id: run_id.0,
            waypoints: run.waypoints.clone(),
            density_kg_per_m2: run.densities.clone(),
            first_waypoint: 1,
            trash_on_board_kg: on_board_kg,
            v_d_mps: entry.spec.v_d,
            l_min_m: params.l_min_m,
            l_max_m: params.l_max_m,
        };
        fx.push(Effect::Command(FleetCommand::StartRun {
            robot_id: robot.to_string(),
            run: dispatch,
        }));
        run.status = RunStatus::Dispatched;
        run.flown_by = Some(robot.to_string());
        run.start_trash_kg = on_board_kg;
        fx.push(Effect::UpdateRun(run.clone()));
        let mission_id = run.mission_id;
        if m.record.status == MissionStatus::Queued {
            m.record.status = MissionStatus::Running;
            fx.push(Effect::UpdateMission {
                id: mission_id,
                status: MissionStatus::Running,
                trash_collected_kg: 0.0,
                covered_fraction: 0.0,
            });
            events.push(MissionEvent::MissionStatus {
                mission_id,
                status: MissionStatus::Running,
            });
        }
        events.push(MissionEvent::RunStatus {
            mission_id,
            run_id,
            robot_id: Some(robot.to_string()),
            status: RunStatus::Dispatched,
        });
        entry.busy = Some(run_id);
        entry.since = Some(now.at);
    }

    /// A `StartRun` the fleet would not take (it is shutting down): the run is queued again.
    pub fn start_failed(&mut self, run_id: RunId, robot: &str, fx: &mut Effects) {
        if let Some(b) = self.robots.get_mut(robot)
            && b.busy == Some(run_id)
        {
            b.busy = None;
            b.since = None;
        }
        if let Some(r) = self.runs.get_mut(&run_id)
            && r.status == RunStatus::Dispatched
        {
            r.status = RunStatus::Queued;
            r.flown_by = None;
            r.start_trash_kg = 0.0;
            fx.push(Effect::UpdateRun(r.clone()));
        }
    }
}

/// Trash collected by the runs `ids` [kg].
pub(super) fn collected_kg(runs: &BTreeMap<RunId, RunRecord>, ids: &[RunId]) -> f64 {
    ids.iter()
        .filter_map(|r| runs.get(r))
        .map(|r| r.trash_kg)
        .sum()
}

/// `e` as stored: its JSON body, and its `kind` as the row's kind.
fn event_row(
    now: Now,
    mission_id: Option<MissionId>,
    robot_id: Option<String>,
    e: &impl serde::Serialize,
    default_kind: &str,
) -> EventRow {
    let body = serde_json::to_value(e).unwrap_or_default();
    let kind = body
        .get("kind")
        .and_then(|k| k.as_str())
        .unwrap_or(default_kind)
        .to_string();
    EventRow {
        t_unix_ms: now.unix_ms,
        mission_id: mission_id.map(|m| m.0),
        robot_id,
        kind,
        body,
    }
}

/// Stores and publishes mission event `e`.
fn emit(fx: &mut Effects, now: Now, e: MissionEvent) {
    let (mission_id, robot_id) = match &e {
        MissionEvent::RunStatus {
            mission_id,
            robot_id,
            ..
        } => (*mission_id, robot_id.clone()),
        MissionEvent::MissionStatus { mission_id, .. }
        | MissionEvent::RunRequeued { mission_id, .. } => (*mission_id, None),
    };
    fx.push(Effect::StoreEvent(event_row(
        now,
        Some(mission_id),
        robot_id,
        &e,
        "mission",
    )));
    fx.push(Effect::Publish(e));
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
