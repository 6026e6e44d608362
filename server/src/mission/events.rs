//! The mission core's answers to fleet events: a run's progress, its end, and the loss of a run
//! whose robot stopped flying it (its remainder requeued). Part of [`Book`].

use super::core::{Book, Effect, Effects, Now, emit, event_row};
use super::model::{MissionStatus, RunRecord, RunStatus};
use super::remainder::remainder;
use super::views::MissionEvent;
use crate::fleet::{FleetCommand, FleetEvent, FleetSnapshot};
use crate::ids::{MissionId, RunId};

/// Where a lost run's remainder begins ([`Book::requeue`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum RestFrom {
    /// its last waypoint reached, as its robot reported it
    Progress,
    /// where its robot was: heading for waypoint `heading_for` (or a later one, if its progress
    /// says so: the fleet's snapshot can be older than the progress event) at `at`
    Robot {
        heading_for: Option<u32>,
        at: Option<[f64; 2]>,
    },
    /// where the world saw its hopper fill, heading for `heading_for` at `at`: the water after
    /// it is untouched whatever progress the robot reported since (in a gap of the state stream,
    /// a mothership restart, it may have flown on, full, lanes past it)
    Fill { heading_for: u32, at: [f64; 2] },
}

impl Book {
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
            FleetEvent::RunStarted { run_id, .. } => self.on_run_started(*run_id, now, fx),
            FleetEvent::WaypointReached {
                run_id, waypoint, ..
            } => self.on_waypoint(*run_id, *waypoint, fx),
            FleetEvent::RunFinished {
                robot_id, run_id, ..
            } => self.on_run_finished(robot_id, *run_id, now, fx),
            FleetEvent::Aborted {
                robot_id, run_id, ..
            } => {
                let at = snap
                    .robots
                    .iter()
                    .find(|r| &r.robot_id == robot_id)
                    .map(|r| (r.waypoint_index, [r.x, r.y]));
                let from = RestFrom::Robot {
                    heading_for: at.map(|a| a.0),
                    at: at.map(|a| a.1),
                };
                self.requeue(*run_id, from, now, fx);
            }
            FleetEvent::HopperFull {
                robot_id,
                run_id,
                waypoint_index,
                x,
                y,
                ..
            } => self.on_hopper_full(robot_id, *run_id, *waypoint_index, [*x, *y], now, fx),
            FleetEvent::RobotLost {
                robot_id,
                run_id,
                waypoint_index,
                ..
            } => {
                let at = snap
                    .robots
                    .iter()
                    .find(|r| &r.robot_id == robot_id)
                    // where it was among its run's waypoints: in the frame of the trash
                    .map(|r| [r.x - r.drift_m[0], r.y - r.drift_m[1]]);
                self.on_robot_lost(robot_id, *run_id, *waypoint_index, at, now, fx)
            }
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
                    self.requeue(run_id, RestFrom::Progress, now, fx);
                }
            }
            FleetEvent::RobotUp { .. }
            | FleetEvent::NearMiss { .. }
            | FleetEvent::Paused { .. }
            | FleetEvent::Resumed { .. }
            | FleetEvent::LinkLost { .. }
            | FleetEvent::LinkRestored { .. } => {}
        }
    }

    /// Stores `ev` (all but `waypoint_reached`, which the run's progress records), with the
    /// mission of its run when known.
    fn store_fleet_event(&self, ev: &FleetEvent, now: Now, fx: &mut Effects) {
        let mission_of = |run_id: RunId| self.runs.get(&run_id).map(|r| r.mission_id);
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
            | FleetEvent::NearMiss { robot_id, .. }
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

    /// A hopper filled (the world says so): the robot goes home to unload, and the rest of its
    /// run, from where it filled, is requeued for whoever is free first.
    fn on_hopper_full(
        &mut self,
        robot_id: &str,
        run_id: RunId,
        heading_for: u32,
        at: [f64; 2],
        now: Now,
        fx: &mut Effects,
    ) {
        let flying = self
            .robots
            .get(robot_id)
            .is_some_and(|b| b.busy == Some(run_id));
        if !flying || !self.in_flight(run_id) {
            return;
        }
        fx.push(Effect::Command(FleetCommand::ReturnHome {
            robot_id: robot_id.to_string(),
        }));
        let from = if heading_for > 0 {
            RestFrom::Fill { heading_for, at }
        } else {
            RestFrom::Robot {
                heading_for: None,
                at: Some(at),
            }
        };
        self.requeue(run_id, from, now, fx);
    }

    fn on_run_finished(&mut self, robot_id: &str, run_id: RunId, now: Now, fx: &mut Effects) {
        if let Some(b) = self.robots.get_mut(robot_id)
            && b.busy == Some(run_id)
        {
            b.busy = None;
            b.since = None;
        }
        if let Some(r) = self.runs.get_mut(&run_id) {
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
        at: Option<[f64; 2]>,
        now: Now,
        fx: &mut Effects,
    ) {
        let entry = self.robots.get(robot_id);
        let Some(run_id) = run_id.or_else(|| entry.and_then(|b| b.busy)) else {
            return;
        };
        let from = RestFrom::Robot {
            heading_for: (heading_for > 0).then_some(heading_for),
            at,
        };
        self.requeue(run_id, from, now, fx);
    }

    /// Marks run `run_id` lost and requeues its unswept remainder, starting where `from` says.
    /// A run that was never started is simply queued again; one of a finished or cancelled
    /// mission is cancelled.
    pub(super) fn requeue(&mut self, run_id: RunId, from: RestFrom, now: Now, fx: &mut Effects) {
        let (heading_for, at) = match from {
            RestFrom::Progress => (None, None),
            RestFrom::Robot { heading_for, at } => (heading_for, at),
            RestFrom::Fill { heading_for, at } => (Some(heading_for), Some(at)),
        };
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
        let from = match (from, heading_for) {
            (RestFrom::Fill { .. }, Some(h)) => h,
            (_, Some(h)) => h.max(run.last_waypoint),
            (_, None) => run.last_waypoint,
        };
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
        let back_m = m.record.request.params.lane_extension_m();
        if let Some((waypoints, densities)) =
            remainder(&lost, mothership, from as usize, at, back_m)
        {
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
            trash_collected_kg: m.figures.collected_kg(),
            covered_fraction: m.figures.covered_fraction(),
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
}
