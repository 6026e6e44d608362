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

use skimmer_proto::shm::RobotMode;
use skimmer_proto::{Plan, PlanRequest, RobotSpec};

use super::model::{MissionRecord, MissionStatus, RunRecord, RunStatus};
use super::raster::Raster;
use super::remainder::run_densities;
use super::views::MissionEvent;
use super::{MissionError, OperatorCommand};
use crate::fleet::FleetCommand;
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
    pub(super) spec: RobotSpec,
    /// our run it is flying
    pub(super) busy: Option<RunId>,
    /// when that run was dispatched (or given back to it after a restart)
    pub(super) since: Option<Instant>,
    /// held at home by an operator (`return`) until `resume`
    pub(super) held: bool,
    /// last sampled position and mode
    pub(super) last: Option<([f64; 2], RobotMode)>,
}

/// Everything the core knows: missions, runs, robots.
#[derive(Debug)]
pub struct Book {
    pub(super) missions: BTreeMap<MissionId, MissionEntry>,
    pub(super) runs: BTreeMap<RunId, RunRecord>,
    pub(super) robots: HashMap<String, RobotEntry>,
    pub(super) next_mission_id: u64,
    pub(super) next_run_id: u64,
    pub(super) config: CoreConfig,
    /// track samples not yet handed to the store
    pub(super) tracks: Vec<TrackRow>,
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
            self.requeue(id, None, None, now, fx);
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

    pub(super) fn new_run_id(&mut self) -> RunId {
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

    /// Whether mission `id` can be cancelled: it exists and is not done or cancelled.
    pub fn check_cancel(&self, id: MissionId) -> Result<(), MissionError> {
        let m = self.missions.get(&id).ok_or(MissionError::NotFound(id))?;
        if m.record.status.is_terminal() {
            return Err(MissionError::Terminal(id, m.record.status.as_str()));
        }
        Ok(())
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
}

/// Trash collected by the runs `ids` [kg].
pub(super) fn collected_kg(runs: &BTreeMap<RunId, RunRecord>, ids: &[RunId]) -> f64 {
    ids.iter()
        .filter_map(|r| runs.get(r))
        .map(|r| r.trash_kg)
        .sum()
}

/// `e` as stored: its JSON body, and its `kind` as the row's kind.
pub(super) fn event_row(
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
pub(super) fn emit(fx: &mut Effects, now: Now, e: MissionEvent) {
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
