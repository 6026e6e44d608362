//! The mission domain: what a mission and a run are and the statuses they pass through. The store
//! maps these to its rows; the API serves views of them ([`super::views`]).
//!
//! One word for one thing: a run whose robot stopped flying it (lost, aborted, refused, found idle
//! without it) is **lost** — status `lost` — and its unswept remainder is **requeued** as a new run
//! whose `parent_run` is the lost one (event `run_requeued`).

use serde::{Deserialize, Serialize};
use skimmer_proto::{Plan, PlanRequest};

use crate::ids::{MissionId, RunId};

/// A mission's lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionStatus {
    /// accepted, no run dispatched yet
    Queued,
    /// at least one run dispatched
    Running,
    /// every run finished
    Done,
    /// cancelled by an operator
    Cancelled,
}

impl MissionStatus {
    /// All statuses, for metrics.
    pub const ALL: [MissionStatus; 4] = [Self::Queued, Self::Running, Self::Done, Self::Cancelled];
    /// Name as stored and served.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Done => "done",
            Self::Cancelled => "cancelled",
        }
    }
    /// The status named `s` (as [`MissionStatus::as_str`] gives it).
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }
    /// Done or cancelled: nothing more happens to it.
    pub fn is_terminal(self) -> bool {
        matches!(self, Self::Done | Self::Cancelled)
    }
}

/// A run's lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// waiting for an idle robot
    Queued,
    /// `StartRun` sent, not yet confirmed
    Dispatched,
    /// the robot confirmed it (`RunStarted`)
    Active,
    /// the robot is back and unloaded
    Finished,
    /// its robot stopped flying it mid-run; its remainder is requeued as a new run
    Lost,
    /// dropped by a cancel
    Cancelled,
}

impl RunStatus {
    /// All statuses.
    pub const ALL: [RunStatus; 6] = [
        Self::Queued,
        Self::Dispatched,
        Self::Active,
        Self::Finished,
        Self::Lost,
        Self::Cancelled,
    ];
    /// Name as stored and served.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Dispatched => "dispatched",
            Self::Active => "active",
            Self::Finished => "finished",
            Self::Lost => "lost",
            Self::Cancelled => "cancelled",
        }
    }
    /// The status named `s` (as [`RunStatus::as_str`] gives it).
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }
    /// Finished, lost or cancelled.
    pub fn is_terminal(self) -> bool {
        matches!(self, Self::Finished | Self::Lost | Self::Cancelled)
    }
    /// Sent to a robot and not yet over (dispatched or active).
    pub fn in_flight(self) -> bool {
        matches!(self, Self::Dispatched | Self::Active)
    }
}

/// A mission as accepted and stored.
#[derive(Debug, Clone)]
pub struct MissionRecord {
    /// mission id
    pub id: MissionId,
    /// acceptance time [ms since the Unix epoch]
    pub created_unix_ms: i64,
    /// lifecycle
    pub status: MissionStatus,
    /// the request as planned (fleet resolved)
    pub request: PlanRequest,
    /// the plan
    pub plan: Plan,
    /// robots allowed to fly its runs
    pub fleet: Vec<String>,
    /// trash collected so far [kg]
    pub trash_collected_kg: f64,
    /// fraction of the trash (by mass) the intakes took, in [0, 1] (the world's figure)
    pub covered_fraction: f64,
}

/// One sortie: a path from the mothership over lanes and back, flown by one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// the run id sent to robots, never 0
    pub id: RunId,
    /// its mission
    pub mission_id: MissionId,
    /// robot the plan gave it to (it goes to that robot first)
    pub planned_robot: String,
    /// index in that robot's plan
    pub index: u32,
    /// the lost run this one is the remainder of
    pub parent_run: Option<RunId>,
    /// path [m]; first and last are the mothership
    pub waypoints: Vec<[f64; 2]>,
    /// density on segment i → i+1 [kg/m²]
    pub densities: Vec<f32>,
    /// lifecycle
    pub status: RunStatus,
    /// robot flying (or that flew) it
    pub flown_by: Option<String>,
    /// highest waypoint index reached
    pub last_waypoint: u32,
    /// trash this run collected (on board at its end, minus what was on board at its start) [kg]
    pub trash_kg: f64,
    /// trash on board when it was dispatched [kg]
    pub start_trash_kg: f64,
}

impl RunRecord {
    /// Index of the last waypoint (the mothership).
    pub fn last_index(&self) -> u32 {
        self.waypoints.len().saturating_sub(1) as u32
    }
}
