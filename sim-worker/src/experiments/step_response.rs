//! Step response of the speed loop (paper §4.2): v_ref = 1 m/s, ω_ref = 0, from rest.

use crate::control::{SpeedControlParams, SpeedController};
use crate::vessel::{BodyForces, VesselParams, VesselState, integrator::rk4_step};
use serde::Serialize;

/// Half-width of the settling band, as a fraction of the step (±2 %).
pub const SETTLING_BAND: f64 = 0.02;

/// The step-response figures and the sampled series.
#[derive(Debug, Clone, Serialize)]
pub struct StepResponse {
    /// step size [m/s]
    pub step_mps: f64,
    /// time of the last entry into the ±2 % band [s]
    pub settling_time_s: f64,
    /// (max v_x − step) / step · 100, zero if v_x never exceeds the step [%]
    pub overshoot_pct: f64,
    /// 10 % → 90 % rise time [s]
    pub rise_time_s: f64,
    /// v_x at the end of the run [m/s]
    pub final_speed_mps: f64,
    /// the error normalisation the run used [% per m/s]
    pub error_gain_pct_per_mps: f64,
    /// simulated duration [s]
    pub duration_s: f64,
    /// sampled every control period
    pub samples: Vec<StepSample>,
}

/// One sample of the step response.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StepSample {
    /// time [s]
    pub t: f64,
    /// surge speed [m/s]
    pub v_x: f64,
    /// speed reference [m/s]
    pub v_ref: f64,
    /// left thruster input [%]
    pub u_left: f64,
    /// right thruster input [%]
    pub u_right: f64,
}

/// Runs the step for `duration_s` at `dt_s`.
pub fn run(
    vessel: &VesselParams,
    control: &SpeedControlParams,
    step_mps: f64,
    duration_s: f64,
    dt_s: f64,
) -> StepResponse {
    let mut ctl = SpeedController::new(*control, vessel.shaft_distance_m);
    let mut s = VesselState::default();
    let n = (duration_s / dt_s).round() as usize;
    let mut samples = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let (u_l, u_r) = ctl.step(step_mps, 0.0, s.v_x, s.omega, dt_s);
        samples.push(StepSample {
            t: i as f64 * dt_s,
            v_x: s.v_x,
            v_ref: step_mps,
            u_left: u_l,
            u_right: u_r,
        });
        let th = &vessel.thruster;
        let f =
            BodyForces::from_thrusts(th.thrust_n(u_l), th.thrust_n(u_r), vessel.shaft_distance_m);
        s = rk4_step(vessel, &s, &f, dt_s);
    }
    let band = SETTLING_BAND * step_mps.abs();
    let mut settling = 0.0;
    for w in samples.windows(2) {
        let out_before = (w[0].v_x - step_mps).abs() > band;
        let in_now = (w[1].v_x - step_mps).abs() <= band;
        if out_before && in_now {
            settling = w[1].t;
        }
    }
    if samples
        .last()
        .is_some_and(|l| (l.v_x - step_mps).abs() > band)
    {
        settling = f64::INFINITY; // never settled
    }
    let vmax = samples.iter().map(|p| p.v_x).fold(f64::MIN, f64::max);
    let crossing = |frac: f64| {
        samples
            .iter()
            .find(|p| p.v_x >= frac * step_mps)
            .map_or(f64::INFINITY, |p| p.t)
    };
    StepResponse {
        step_mps,
        settling_time_s: settling,
        overshoot_pct: ((vmax - step_mps) / step_mps * 100.0).max(0.0),
        rise_time_s: crossing(0.9) - crossing(0.1),
        final_speed_mps: samples.last().map_or(0.0, |p| p.v_x),
        error_gain_pct_per_mps: control.error_gain_pct_per_mps,
        duration_s,
        samples,
    }
}

/// One row of the normalisation sweep.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SweepRow {
    /// error normalisation [% per m/s]
    pub error_gain_pct_per_mps: f64,
    /// settling time into ±2 % [s] (infinite: not settled within the run)
    pub settling_time_s: f64,
    /// overshoot [%]
    pub overshoot_pct: f64,
    /// whether the paper's claim (settling < 0.2 s, no overshoot: < 0.5 %) holds
    pub meets_paper: bool,
}

/// Settling time and overshoot for each error normalisation in `gains`.
pub fn sweep(
    vessel: &VesselParams,
    control: &SpeedControlParams,
    gains: &[f64],
    dt_s: f64,
) -> Vec<SweepRow> {
    gains
        .iter()
        .map(|&g| {
            let c = SpeedControlParams {
                error_gain_pct_per_mps: g,
                ..*control
            };
            let r = run(vessel, &c, 1.0, 10.0, dt_s);
            SweepRow {
                error_gain_pct_per_mps: g,
                settling_time_s: r.settling_time_s,
                overshoot_pct: r.overshoot_pct,
                meets_paper: r.settling_time_s < 0.2 && r.overshoot_pct < 0.5,
            }
        })
        .collect()
}
