//! Running a robot along a path and recording every control step.

use crate::robot::{Mode, Robot, StepRecord};
use serde::Serialize;

/// One control step as written to JSON (the `simulate` contract; units in the field docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// time [s]
    pub t: f64,
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
    /// surge [m/s]
    pub v_x: f64,
    /// sway [m/s]
    pub v_y: f64,
    /// yaw rate [rad/s]
    pub omega: f64,
    /// look-ahead distance [m]
    pub l_d: f64,
    /// surge reference [m/s]
    pub v_ref: f64,
    /// yaw-rate reference [rad/s]
    pub omega_ref: f64,
    /// left thruster input [%]
    pub u_left: f64,
    /// right thruster input [%]
    pub u_right: f64,
    /// index k of the target waypoint W_k (W_0 is the start)
    pub target: usize,
}

impl From<&StepRecord> for Sample {
    fn from(r: &StepRecord) -> Self {
        Self {
            t: r.t_s,
            x: r.state.x,
            y: r.state.y,
            theta: r.state.theta,
            v_x: r.state.v_x,
            v_y: r.state.v_y,
            omega: r.state.omega,
            l_d: r.guidance.l_d_m,
            v_ref: r.guidance.v_ref_mps,
            omega_ref: r.guidance.omega_ref_rad_s,
            u_left: r.u_left_pct,
            u_right: r.u_right_pct,
            target: r.target,
        }
    }
}

/// Arrival at a waypoint (eq 23).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Arrival {
    /// index i of W_i (1 is the first waypoint after the start)
    pub waypoint: usize,
    /// time of the step in which it was reached [s]
    pub t: f64,
    /// index of that step in `samples`
    pub sample: usize,
}

/// A recorded run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trace {
    /// every control step
    pub samples: Vec<Sample>,
    /// arrivals in order
    pub arrivals: Vec<Arrival>,
    /// whether the last waypoint was reached within the time limit
    pub finished: bool,
}

/// Steps `robot` until it has reached its last waypoint or `max_duration_s` has passed
/// (`stop_at_finish = false` keeps going to the time limit).
pub fn run(robot: &mut Robot, max_duration_s: f64, stop_at_finish: bool) -> Trace {
    let dt = robot.params().control_period_s;
    let n = (max_duration_s / dt).round() as usize;
    let mut trace = Trace {
        samples: Vec::with_capacity(n.min(1 << 22)),
        ..Trace::default()
    };
    for i in 0..n {
        let r = robot.step();
        trace.samples.push(Sample::from(&r));
        if let Some(w) = r.arrived {
            trace.arrivals.push(Arrival {
                waypoint: w,
                t: r.t_s,
                sample: i,
            });
        }
        if r.mode == Mode::Finished {
            trace.finished = true;
            if stop_at_finish {
                break;
            }
        }
    }
    trace
}
