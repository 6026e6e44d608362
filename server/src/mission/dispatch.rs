//! The mission core's rounds over the fleet's snapshot: sampling (an idle robot's dropped run
//! found), the figures to store, and dispatch. Part of [`Book`]. (The trash is the world's:
//! `crate::world`.)

use skimmer_proto::shm::{MAX_RUN_WAYPOINTS, RobotMode};

use super::core::{Book, Effect, Effects, Now, emit};
use super::events::RestFrom;
use super::model::{MissionStatus, RunStatus};
use super::swaths::Swath;
use super::views::MissionEvent;
use crate::fleet::{FleetCommand, FleetSnapshot, Health, RunDispatch};
use crate::ids::{MissionId, RunId};
use crate::plan::geometry::dist;

/// A robot faster than this over ground counts as under way for the departure rule [m/s] (a
/// robot holding station moves slower). Over ground, not through the water: one holding station
/// in a current faces into it at the current's speed through the water and goes nowhere
/// (counted as under way, three robots holding in 0.3 m/s kept each other from being sent out
/// for hours of sim time).
pub const UNDER_WAY_MPS: f64 = 0.3;

/// Default departure clearance: no robot is sent out while another robot setting out or under
/// way is this near it [m]: three parking spots either side (`fleet::shm::START_SPACING_M`),
/// and 15 s at cruise speed for the one ahead to get clear.
pub const DEPARTURE_CLEARANCE_M: f64 = 30.0;

/// Whether `rt` moves faster than [`UNDER_WAY_MPS`] over ground.
fn under_way(rt: &crate::fleet::RobotTelemetry) -> bool {
    let [east, north] = rt.ground_velocity();
    east.hypot(north) >= UNDER_WAY_MPS
}

impl Book {
    /// One sample of the fleet: requeues the run of a robot found idle without it after the
    /// dispatch grace.
    pub fn sample(&mut self, snap: &FleetSnapshot, now: Now, fx: &mut Effects) {
        let mut orphans = Vec::new();
        for rt in &snap.robots {
            let Some(entry) = self.robots.get(&rt.robot_id) else {
                continue;
            };
            let Some(run_id) = entry.busy else { continue };
            if rt.health == Health::Up
                && rt.mode == RobotMode::Idle
                && rt.run_id != Some(run_id)
                && entry
                    .since
                    .is_none_or(|s| now.at.duration_since(s) > self.config.dispatch_grace)
            {
                orphans.push(run_id);
            }
        }
        for run_id in orphans {
            fx.push(Effect::Warn(format!(
                "robot idle but not flying its run {run_id}: requeued"
            )));
            self.requeue(run_id, RestFrom::Progress, now, fx);
        }
    }

    /// Hands the running missions' figures to the store (a run's is stored with its progress and
    /// its end).
    pub fn persist(&mut self, fx: &mut Effects) {
        for m in self.missions.values() {
            if m.record.status == MissionStatus::Running {
                fx.push(Effect::UpdateMission {
                    id: m.record.id,
                    status: m.record.status,
                    trash_collected_kg: m.figures.collected_kg(),
                    covered_fraction: m.figures.covered_fraction(),
                });
            }
        }
    }

    /// Sends queued runs to idle robots (the dispatch rule of the module docs), none while a
    /// robot setting out or under way is within the departure clearance of it, or while it is
    /// itself under way that near the mothership.
    pub fn dispatch(&mut self, snap: &FleetSnapshot, now: Now, fx: &mut Effects) {
        let mut events = Vec::new();
        let clearance = self.config.departure_clearance_m;
        let mut setting_out: Vec<(&str, [f64; 2])> = if clearance > 0.0 {
            snap.robots
                .iter()
                .filter(|rt| rt.health == Health::Up && self.setting_out(rt))
                .map(|rt| (rt.robot_id.as_str(), [rt.x, rt.y]))
                .collect()
        } else {
            Vec::new()
        };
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
            let near = |(id, p): &(&str, [f64; 2])| {
                *id != rt.robot_id && dist(*p, [rt.x, rt.y]) < clearance
            };
            if setting_out.iter().any(near) || self.leaving_a_dock(rt, clearance) {
                continue;
            }
            let Some(run_id) = self.pick_run(&rt.robot_id) else {
                continue;
            };
            if clearance > 0.0 {
                setting_out.push((rt.robot_id.as_str(), [rt.x, rt.y]));
            }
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

    /// Whether a robot is under way on the water or about to be (sent a run it has not yet
    /// started): one at rest near it waits before it is sent out (two robots leaving
    /// neighbouring parking spots in one step, each on a course across the other's bow, met
    /// before either could see the other as under way: 50-robot loadtest). Only robots free
    /// to manoeuvre count (idle, transiting, returning), moving faster than [`UNDER_WAY_MPS`]
    /// or sent a run: the others (sweeping, unloading, waiting) are kept clear of by the
    /// robot's avoidance, and counting them starved the robots parked by a region being
    /// swept (the soak's 60 m map by the start line: no mission done in 3 minutes).
    fn setting_out(&self, rt: &crate::fleet::RobotTelemetry) -> bool {
        let free = matches!(
            rt.mode,
            RobotMode::Idle | RobotMode::Transiting | RobotMode::Returning
        );
        let sent = self
            .robots
            .get(&rt.robot_id)
            .is_some_and(|e| e.busy.is_some());
        free && (sent || under_way(rt))
    }

    /// Whether a robot is under way within `clearance_m` of the mothership of a mission it
    /// flies for: on its way out of the berth, it is sent on once clear of the dock (sent on
    /// from the dock's lane, a robot cut across the lane of the one that unloaded after it:
    /// 50-robot loadtest). A robot parked there, at rest, is sent.
    fn leaving_a_dock(&self, rt: &crate::fleet::RobotTelemetry, clearance_m: f64) -> bool {
        clearance_m > 0.0
            && under_way(rt)
            && self.missions.values().any(|m| {
                let o = m.record.request.map.mothership;
                !m.record.status.is_terminal()
                    && m.record.fleet.contains(&rt.robot_id)
                    && dist(o, [rt.x, rt.y]) < clearance_m
            })
    }

    /// The queued run robot `robot` should fly next, if any: its own first, and none whose lanes
    /// come near lanes another robot has still to sweep for the same mission
    /// ([`super::swaths`]).
    fn pick_run(&self, robot: &str) -> Option<RunId> {
        let clearance = self.config.sweep_clearance_m;
        let reserved: Vec<(MissionId, Swath)> = self
            .runs
            .values()
            .filter(|r| clearance > 0.0 && r.status.in_flight())
            .filter_map(|r| Some((r.mission_id, Swath::of(r, r.last_waypoint)?)))
            .collect();
        self.runs
            .values()
            .filter(|r| r.status == RunStatus::Queued)
            .filter(|r| {
                self.missions.get(&r.mission_id).is_some_and(|m| {
                    !m.record.status.is_terminal() && m.record.fleet.iter().any(|f| f == robot)
                })
            })
            .filter(|r| {
                Swath::of(r, 0).is_none_or(|s| {
                    reserved
                        .iter()
                        .all(|(m, b)| *m != r.mission_id || !b.near(&s, clearance))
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
            run_id,
            waypoints: run.waypoints.clone(),
            density_kg_per_m2: run.densities.clone(),
            first_waypoint: 1,
            v_d_mps: entry.spec.v_d,
            l_min_m: params.l_min_m,
            l_max_m: params.l_max_m,
            drift_origin_m: Some([0.0; 2]),
            drifter_m: [0.0; 2],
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
