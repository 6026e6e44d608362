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

#[cfg(feature = "remote")]
pub mod remote;
pub mod sea;
pub mod shm;
pub mod traffic;
pub mod wire;

/// The project's one colour palette (sRGB), for series and robots in order: the robot's
/// experiment plots and the mothership's plan plots both draw with it (and the two crates share
/// nothing else but this crate).
pub const PALETTE_RGB: [[u8; 3]; 8] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [23, 190, 207],
    [227, 119, 194],
    [127, 127, 127],
];
