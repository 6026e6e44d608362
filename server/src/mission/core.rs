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
//! mission whose fleet includes it — a lost run's remainder, or another robot's backlog), passing
//! over runs whose lanes come near lanes another robot has still to sweep (`super::swaths`);
//! and none while another robot setting out or under way is within the departure clearance of
//! it, or while it is itself under way that near the mothership (`super::dispatch`): robots
//! leave their parking spots, and the dock, one after another.

use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use skimmer_proto::{Plan, PlanRequest, RobotSpec};

use super::events::RestFrom;
use super::model::{MissionRecord, MissionStatus, RunRecord, RunStatus};
use super::remainder::run_densities;
use super::views::MissionEvent;
use super::{MissionError, OperatorCommand};
use crate::fleet::FleetCommand;
use crate::ids::{MissionId, RunId};
use crate::store::EventRow;
use crate::world::Figures;
use crate::world::RunFate;

/// The core's tuning.
#[derive(Debug, Clone)]
pub struct CoreConfig {
    /// time after a dispatch before an idle robot is taken as not flying its run
    pub dispatch_grace: Duration,
    /// runs whose lanes come this near lanes another robot has still to sweep wait
    /// (`super::swaths`; 0: never) [m]
    pub sweep_clearance_m: f64,
    /// an idle robot is not sent out while a robot setting out or under way is this near it
    /// (`super::dispatch`; 0: never held) [m]
    pub departure_clearance_m: f64,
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
        /// collected over initial trash (by mass)
        covered_fraction: f64,
    },
    /// store an event
    StoreEvent(EventRow),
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
    /// the world's figures, as last copied in ([`Book::set_figures`])
    pub(super) figures: Figures,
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
                    };
                    (s.id.clone(), entry)
                })
                .collect(),
            next_mission_id: 1,
            next_run_id: 1,
            config,
        }
    }

    /// Takes up what the store held: runs that were in flight go back to their robot, which will
    /// be found flying them, or idle without them (then they are requeued, see [`Book::sample`]).
    /// Then rebuild the world from the stored tracks (`World::replay`, with [`Book::run_path`])
    /// and call [`Book::requeue_orphans`].
    pub fn restore(&mut self, stored: Restored, now: Now) {
        self.next_mission_id = self.next_mission_id.max(stored.max_mission_id + 1);
        self.next_run_id = self.next_run_id.max(stored.max_run_id + 1);
        for m in stored.missions {
            let entry = MissionEntry {
                figures: Figures::default(),
                record: m,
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

    /// Mission `id`'s request and planned trash [kg].
    pub fn request(&self, id: MissionId) -> Option<(&PlanRequest, f64)> {
        let m = self.missions.get(&id)?;
        Some((&m.record.request, m.record.plan.totals.planned_trash_kg))
    }

    /// Run `id`'s mission, waypoints and densities (what the world needs to follow it).
    pub fn run_path(&self, id: RunId) -> Option<crate::world::RunPath> {
        let r = self.runs.get(&id)?;
        Some((r.mission_id, r.waypoints.clone(), r.densities.clone()))
    }

    /// The runs not over yet, with their paths.
    pub fn open_runs(&self) -> Vec<(RunId, crate::world::RunPath)> {
        self.runs
            .values()
            .filter(|r| !r.status.is_terminal())
            .map(|r| {
                (
                    r.id,
                    (r.mission_id, r.waypoints.clone(), r.densities.clone()),
                )
            })
            .collect()
    }

    /// Whether run `id` is being flown (dispatched or active).
    pub fn in_flight(&self, id: RunId) -> bool {
        self.runs.get(&id).is_some_and(|r| r.status.in_flight())
    }

    /// What became of run `id`, for the world's replay.
    pub fn run_fate(&self, id: RunId) -> RunFate {
        match self.runs.get(&id).map(|r| r.status) {
            Some(s) if s.in_flight() => RunFate::InFlight,
            Some(RunStatus::Finished) => RunFate::Finished,
            _ => RunFate::Over,
        }
    }

    /// Missions that are not done or cancelled (those whose figures can still change).
    pub fn open_missions(&self) -> Vec<MissionId> {
        self.missions
            .values()
            .filter(|m| !m.record.status.is_terminal())
            .map(|m| m.record.id)
            .collect()
    }

    /// Copies in the world's figures for mission `id` (the shell does, before each input).
    pub fn set_figures(&mut self, id: MissionId, figures: Figures) {
        if let Some(m) = self.missions.get_mut(&id) {
            m.figures = figures;
        }
    }

    /// Copies in what the world says run `id`'s intake took [kg].
    pub fn set_run_collected(&mut self, id: RunId, kg: f64) {
        if let Some(r) = self.runs.get_mut(&id) {
            r.trash_kg = kg;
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
            self.requeue(id, RestFrom::Progress, now, fx);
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
        let run_ids = runs.iter().map(|r| r.id).collect();
        for r in runs {
            self.runs.insert(r.id, r);
        }
        let entry = MissionEntry {
            record,
            figures: Figures::default(),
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
        let (kg, covered) = (m.figures.collected_kg(), m.figures.covered_fraction());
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
