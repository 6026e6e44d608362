//! §4.3–4.4: the corner (0, 0, π/2) → (0, 6) → (20, 6) and Table 2's tracking errors.

use super::trace::{self, Trace};
use crate::guidance::{Algorithm, GuidanceParams};
use crate::robot::{Robot, RobotParams};
use crate::vessel::VesselState;
use serde::Serialize;

/// The l_min values of Fig. 7b and Table 2 [m].
pub const L_MIN_VALUES: [f64; 5] = [0.1, 0.5, 1.0, 1.5, 2.0];
/// The fixed look-ahead values of Fig. 7a [m].
pub const L_D_VALUES: [f64; 3] = [1.0, 1.5, 2.0];
/// The corner's waypoints W_1, W_2 [m].
pub const WAYPOINTS: [[f64; 2]; 2] = [[0.0, 6.0], [20.0, 6.0]];
/// Cruise speed v_d [m/s].
pub const V_D_MPS: f64 = 2.0;
/// Seconds after which a run that never arrives is cut off.
pub const TIME_LIMIT_S: f64 = 120.0;
/// Window at the end of the error record over which the steady-state error is averaged [s].
pub const SSE_WINDOW_S: f64 = 1.0;

/// The paper's Table 2: (l_min, MAE, SSE, max) [m].
pub const PAPER_TABLE2: [(f64, f64, f64, f64); 5] = [
    (0.1, 0.0109, 0.0007, 0.0998),
    (0.5, 0.0565, 0.0014, 0.4990),
    (1.0, 0.1241, 0.0019, 0.9977),
    (1.5, 0.2019, 0.0028, 1.4965),
    (2.0, 0.3021, 0.0042, 1.9972),
];

/// Runs the corner with the given guidance (algorithm and look-ahead) from (0, 0, π/2).
pub fn run_corner(robot: &RobotParams, guidance: GuidanceParams) -> Trace {
    let params = RobotParams { guidance, ..*robot };
    let mut robot = Robot::new(
        params,
        VesselState::at_rest(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    robot.set_path(&WAYPOINTS);
    trace::run(&mut robot, TIME_LIMIT_S, true)
}

/// Guidance of Fig. 7b / Table 2: improved, l_max = 8, given l_min.
pub fn improved(l_min_m: f64) -> GuidanceParams {
    GuidanceParams {
        algorithm: Algorithm::Improved,
        v_d_mps: V_D_MPS,
        l_min_m,
        l_max_m: 8.0,
        ..GuidanceParams::default()
    }
}

/// Guidance of Fig. 7a: original, fixed l_d.
pub fn original(l_d_m: f64) -> GuidanceParams {
    GuidanceParams {
        algorithm: Algorithm::Original,
        v_d_mps: V_D_MPS,
        l_d_m,
        ..GuidanceParams::default()
    }
}

/// One row of Table 2.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Row {
    /// minimum look-ahead [m]
    pub l_min: f64,
    /// mean |y − 6| from the switch to W_2 until arrival [m]
    pub mae: f64,
    /// steady-state error: mean |y − 6| over the last `SSE_WINDOW_S` before arrival [m]
    pub sse: f64,
    /// max |y − 6| over the same record [m]
    pub max: f64,
    /// number of 5 ms samples in the record
    pub samples: usize,
    /// time of the switch to W_2 [s]
    pub switch_t: f64,
    /// time of arrival at W_2 [s]
    pub arrival_t: f64,
}

/// The error record of one run: |y − 6| from the step that switched the target to W_2 up to
/// and including the step of arrival at W_2. `None` if the run never arrived.
pub fn error_record(trace: &Trace) -> Option<(Vec<f64>, f64, f64)> {
    let switch = trace.arrivals.iter().find(|a| a.waypoint == 1)?;
    let arrive = trace.arrivals.iter().find(|a| a.waypoint == 2)?;
    let e = trace.samples[switch.sample..=arrive.sample]
        .iter()
        .map(|s| (s.y - WAYPOINTS[0][1]).abs())
        .collect();
    Some((e, switch.t, arrive.t))
}

/// Table 2 for one l_min.
pub fn row(robot: &RobotParams, l_min_m: f64) -> Option<Row> {
    let trace = run_corner(robot, improved(l_min_m));
    let (e, switch_t, arrival_t) = error_record(&trace)?;
    let dt = robot.control_period_s;
    let tail = ((SSE_WINDOW_S / dt).round() as usize).clamp(1, e.len());
    Some(Row {
        l_min: l_min_m,
        mae: e.iter().sum::<f64>() / e.len() as f64,
        sse: e[e.len() - tail..].iter().sum::<f64>() / tail as f64,
        max: e.iter().copied().fold(0.0, f64::max),
        samples: e.len(),
        switch_t,
        arrival_t,
    })
}

/// All of Table 2; `None` rows never arrived.
pub fn table(robot: &RobotParams) -> Vec<Option<Row>> {
    L_MIN_VALUES.iter().map(|&l| row(robot, l)).collect()
}
