//! skimmer-sim: the skimmer robot of Kim & Ha (2019).
//!
//! Layers, each a plain struct with no I/O or clock inside, so that the worker process, the
//! paper's experiments and the benchmarks all drive the same code:
//! - [`vessel`]: the 3-DOF model (eqs 1–8), the thrusters (eq 9), RK4 integration;
//! - [`control`]: the speed loop (eqs 10–12);
//! - [`guidance`]: pure pursuit, original and improved (eqs 13–23);
//! - [`robot`]: one 5 ms control step through all of them;
//! - [`agent`]: a robot's mission (modes, collection, pause, link loss) over its control step;
//! - [`worker`]: the `sim-worker run` process loop (iceoryx2, pacing, flow control);
//! - [`remote`]: `run --remote`, the worker's link to a mothership on another host (Zenoh);
//! - [`experiments`]: the paper's §4, reproduced.

pub mod agent;
pub mod cli;
pub mod config;
pub mod control;
pub mod experiments;
pub mod guidance;
pub mod remote;
pub mod robot;
pub mod vessel;
pub mod worker;

pub use config::ConfigError;
pub use robot::{Mode, Robot, RobotParams, StepRecord};
