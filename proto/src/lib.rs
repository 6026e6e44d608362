//! skimmer-proto: the types every process of the skimmer fleet agrees on.
//!
//! Geometry is in a local metric frame: metres, x east, y north, angles in radians
//! counter-clockwise from +x.

use serde::{Deserialize, Serialize};

/// A pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading, counter-clockwise from +x [rad]
    pub theta: f64,
}

/// A waypoint in the world frame, `[x, y]` in metres.
pub type Waypoint = [f64; 2];

pub mod mission;
pub use mission::{
    Fleet, Frame, Plan, PlanRequest, PlanTotals, PlannerParams, Region, RobotPlan, RobotSpec, Run,
    TrashMap,
};

pub mod shm;
