//! What the API serves of the missions: summaries, details, the trash raster, a robot's
//! assignment, and the mission events pushed to WebSocket clients.

use serde::Serialize;
use skimmer_proto::Plan;

use super::core::{Book, MissionEntry};
use super::model::{MissionStatus, RunStatus};
use crate::ids::{MissionId, RunId};
use crate::world::MissionWorld;

/// A mission event, as pushed to WebSocket clients and stored.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MissionEvent {
    /// a mission changed status
    MissionStatus {
        /// mission id
        mission_id: MissionId,
        /// new status
        status: MissionStatus,
    },
    /// a run changed status
    RunStatus {
        /// mission id
        mission_id: MissionId,
        /// run id
        run_id: RunId,
        /// robot flying it, if any
        robot_id: Option<String>,
        /// new status
        status: RunStatus,
    },
    /// a lost run's unswept remainder was queued as a new run
    RunRequeued {
        /// mission id
        mission_id: MissionId,
        /// the lost run
        lost_run_id: RunId,
        /// its remainder
        run_id: RunId,
    },
}

/// Progress of one run, as served.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunView {
    /// run id (as sent to robots)
    pub id: RunId,
    /// robot the plan gave it to
    pub planned_robot: String,
    /// robot flying (or that flew) it
    pub robot_id: Option<String>,
    /// index in the planned robot's runs
    pub index: u32,
    /// the lost run this one finishes
    pub parent_run: Option<RunId>,
    /// lifecycle
    pub status: RunStatus,
    /// waypoints in the run
    pub waypoint_count: u32,
    /// highest waypoint index reached
    pub last_waypoint: u32,
    /// trash this run collected [kg]
    pub trash_kg: f64,
}

/// Summary of the trash raster.
#[derive(Debug, Clone, Default, Serialize, utoipa::ToSchema)]
pub struct TrashSummary {
    /// cell side [m]
    pub cell_m: f64,
    /// cells east
    pub nx: usize,
    /// cells north
    pub ny: usize,
    /// trash on the raster at the start [kg]
    pub initial_kg: f64,
    /// trash left [kg]
    pub remaining_kg: f64,
    /// cells that held trash
    pub trash_cells: usize,
    /// of those, passed over by an intake
    pub swept_cells: usize,
}

/// A mission as listed.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MissionSummary {
    /// mission id
    pub id: MissionId,
    /// acceptance time [ms since the Unix epoch]
    pub created_unix_ms: i64,
    /// lifecycle
    pub status: MissionStatus,
    /// robots allowed to fly its runs
    pub fleet: Vec<String>,
    /// runs (including remainders of lost runs)
    pub run_count: usize,
    /// runs finished
    pub runs_finished: usize,
    /// trash the robots collected [kg]
    pub trash_collected_kg: f64,
    /// trash on the map according to the plan [kg]
    pub planned_trash_kg: f64,
    /// fraction of the mission's trash (by mass) that the robots' intakes took, in [0, 1]:
    /// measured in the world, from what the robots did (`GET /missions/{id}/report` has the
    /// fraction by area too)
    pub covered_fraction: f64,
    /// how far the mission's trash has drifted with the sea since it was planned, as its
    /// robots last reported it [m, east and north]: the trash, the raster and every waypoint of
    /// its runs but the mothership (each run's first and last) are now at the planned point +
    /// `drift_m`
    #[schema(value_type = Vec<f64>)]
    pub drift_m: [f64; 2],
}

/// A mission in full.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MissionDetail {
    /// the summary
    #[serde(flatten)]
    pub summary: MissionSummary,
    /// every run's progress
    pub runs: Vec<RunView>,
    /// the trash raster
    pub trash: TrashSummary,
    /// the plan
    pub plan: Plan,
    /// where the mission's local frame (x east, y north, metres) has its origin on the earth,
    /// `[lon, lat]` [deg] (WGS 84; the local frame is the tangent plane there, as the planner
    /// projected the map): only for a mission whose map came as GeoJSON, absent for a local one
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<f64>>, min_items = 2, max_items = 2)]
    pub geo_origin: Option<[f64; 2]>,
}

/// The remaining trash per cell.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TrashView {
    /// mission id
    pub mission_id: MissionId,
    /// south-west corner of cell (0, 0) as planned [m]; the cells are now `drift_m` from there
    #[schema(value_type = Vec<f64>)]
    pub origin: [f64; 2],
    /// how far the trash has drifted since planning [m] (as the mission's `drift_m`)
    #[schema(value_type = Vec<f64>)]
    pub drift_m: [f64; 2],
    /// the summary
    #[serde(flatten)]
    pub summary: TrashSummary,
    /// remaining mass per cell, row-major from the south-west (`iy * nx + ix`), rounded to 1 g
    /// [kg] (`cells_kg`: `remaining_kg` is the summary's total, flattened beside it)
    pub cells_kg: Vec<f32>,
}

/// What a robot is doing for the missions.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RobotAssignment {
    /// run being flown
    pub run_id: Option<RunId>,
    /// its mission
    pub mission_id: Option<MissionId>,
    /// held at the mothership by an operator (`return`), until `resume`
    pub held: bool,
}

impl Book {
    fn summary_of(&self, m: &MissionEntry) -> MissionSummary {
        let runs = m.run_ids.iter().filter_map(|r| self.runs.get(r));
        MissionSummary {
            id: m.record.id,
            created_unix_ms: m.record.created_unix_ms,
            status: m.record.status,
            fleet: m.record.fleet.clone(),
            run_count: m.run_ids.len(),
            runs_finished: runs.filter(|r| r.status == RunStatus::Finished).count(),
            trash_collected_kg: m.figures.collected_kg(),
            planned_trash_kg: m.record.plan.totals.planned_trash_kg,
            covered_fraction: m.figures.covered_fraction(),
            drift_m: m.figures.drift_m,
        }
    }

    /// Whether mission `id` exists.
    pub fn contains(&self, id: MissionId) -> bool {
        self.missions.contains_key(&id)
    }

    /// One mission's summary.
    pub fn summary(&self, id: MissionId) -> Option<MissionSummary> {
        self.missions.get(&id).map(|m| self.summary_of(m))
    }

    /// Every mission, oldest first.
    pub fn list(&self) -> Vec<MissionSummary> {
        self.missions.values().map(|m| self.summary_of(m)).collect()
    }

    /// One mission in full; `trash` is the world's summary of its field.
    pub fn detail(&self, id: MissionId, trash: TrashSummary) -> Option<MissionDetail> {
        let m = self.missions.get(&id)?;
        let runs = m
            .run_ids
            .iter()
            .filter_map(|r| self.runs.get(r))
            .map(|r| RunView {
                id: r.id,
                planned_robot: r.planned_robot.clone(),
                robot_id: r.flown_by.clone(),
                index: r.index,
                parent_run: r.parent_run,
                status: r.status,
                waypoint_count: r.waypoints.len() as u32,
                last_waypoint: r.last_waypoint,
                trash_kg: r.trash_kg,
            })
            .collect();
        Some(MissionDetail {
            summary: self.summary_of(m),
            runs,
            trash,
            plan: m.record.plan.clone(),
            geo_origin: m.record.request.map.geo_origin,
        })
    }

    /// Missions per status.
    pub fn counts(&self) -> Vec<(MissionStatus, usize)> {
        MissionStatus::ALL
            .into_iter()
            .map(|s| {
                let n = self
                    .missions
                    .values()
                    .filter(|m| m.record.status == s)
                    .count();
                (s, n)
            })
            .collect()
    }

    /// What robot `robot` does for the missions.
    pub fn assignment(&self, robot: &str) -> RobotAssignment {
        let entry = self.robots.get(robot);
        let run_id = entry.and_then(|b| b.busy);
        RobotAssignment {
            run_id,
            mission_id: run_id.and_then(|r| self.runs.get(&r)).map(|r| r.mission_id),
            held: entry.is_some_and(|b| b.held),
        }
    }
}

impl TrashSummary {
    /// The summary of a mission's trash in the world.
    pub fn of(m: &MissionWorld) -> TrashSummary {
        let f = &m.field;
        TrashSummary {
            cell_m: f.cell_m,
            nx: f.nx,
            ny: f.ny,
            initial_kg: f.initial_kg,
            remaining_kg: m.remaining_kg,
            trash_cells: f.trash_cells,
            swept_cells: f.swept_cells,
        }
    }
}

impl TrashView {
    /// Mission `id`'s trash in the world, cell by cell.
    pub fn of(id: MissionId, m: &MissionWorld) -> TrashView {
        TrashView {
            mission_id: id,
            origin: m.field.origin,
            drift_m: m.drift_m,
            summary: TrashSummary::of(m),
            cells_kg: m
                .field
                .mass_kg
                .iter()
                .map(|&v| ((v * 1000.0).round() / 1000.0) as f32)
                .collect(),
        }
    }
}
