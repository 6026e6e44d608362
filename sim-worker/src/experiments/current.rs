//! `experiment current`: every guidance law on the same two lanes in still water, in cross, head
//! and following current, and in gusty wind (not in the paper, whose experiments are in still
//! water).
//!
//! The lanes: from rest at (−40, 0) heading east, 140 m east to W_1 = (100, 0), a 6 m step north
//! to W_2 and 140 m back west to W_3 = (−40, 6), at v_d = 2 m/s, l_min = 1 m, l_max = 8 m. Cross-track error is the
//! distance from the lane's line, taken on both lanes from [`SETTLE_M`] along each (the
//! acquisition after a standing start or a turn is the paper's Table 2 subject, not this one's) to
//! its end; `arrived` is whether W_3 was reached within [`TIME_LIMIT_S`] (eq 23 or, for
//! every law, the crossing of the line through W_3 perpendicular to the lane).

use super::plot::{self, Chart, Layout, Line};
use crate::guidance::{Algorithm, GuidanceParams, Law};
use crate::robot::{Robot, RobotParams};
use crate::vessel::VesselState;
use crate::vessel::environment::{Current, Environment, Wind};
use serde::Serialize;
use std::path::Path;

/// The start, at rest heading east [m].
pub const START: [f64; 2] = [-40.0, 0.0];
/// The waypoints W_1 … W_3 [m] (W_0 is the start).
pub const WAYPOINTS: [[f64; 2]; 3] = [[100.0, 0.0], [100.0, 6.0], [-40.0, 6.0]];
/// Distance along a lane after which its cross-track error counts [m]: the acquisition after a
/// standing start or a turn (Table 2's subject, 10–20 m at 2 m/s with l_max = 8 m) is left out.
pub const SETTLE_M: f64 = 20.0;
/// Seconds after which a run that never arrives is cut off.
pub const TIME_LIMIT_S: f64 = 300.0;

/// One case: a law in a sea state.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    /// the law ("paper" or "course")
    pub guidance: &'static str,
    /// what the sea does, in words
    pub sea: &'static str,
    /// current speed [m/s]
    pub current_speed_mps: f64,
    /// where the current flows to, clockwise from north [deg]
    pub current_to_deg: f64,
    /// mean wind speed [m/s]
    pub wind_speed_mps: f64,
    /// where the wind comes from, clockwise from north [deg]
    pub wind_from_deg: f64,
    /// cross-track error RMS on the lanes [m]
    pub cross_track_rms_m: f64,
    /// largest cross-track error on the lanes [m]
    pub cross_track_max_m: f64,
    /// W_3 reached within the time limit
    pub arrived: bool,
    /// time to W_3 (or the limit) [s]
    pub time_s: f64,
    /// thrust work ∫ (T_l + T_r)·v_x dt, v_x through the water [J]
    pub energy_j: f64,
    /// the run's ground track, every 50th step (for the plot; not in the JSON)
    #[serde(skip)]
    pub track: Vec<(f64, f64)>,
}

/// The output of `experiment current --json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// every case
    pub cases: Vec<Case>,
    /// the start, at rest heading east [m]
    pub start: [f64; 2],
    /// the waypoints after the start [m]
    pub waypoints: [[f64; 2]; 3],
    /// distance along each lane from which the cross-track error counts [m]
    pub settle_m: f64,
}

/// The sea states, in the order reported.
pub fn seas() -> Vec<(&'static str, Environment)> {
    let current = |speed_mps: f64, to_deg: f64| Environment {
        current: Current {
            speed_mps,
            to_deg,
            ..Current::default()
        },
        ..Environment::default()
    };
    vec![
        ("still water", Environment::default()),
        ("cross current 0.3 m/s", current(0.3, 0.0)),
        ("cross current 0.5 m/s", current(0.5, 0.0)),
        ("head current 0.5 m/s (lane 1)", current(0.5, 270.0)),
        ("following current 0.5 m/s (lane 1)", current(0.5, 90.0)),
        (
            "gusty wind 8 m/s on the beam (σ 2 m/s, 4 s)",
            Environment {
                wind: Wind {
                    speed_mps: 8.0,
                    from_deg: 180.0,
                    gust_std_mps: 2.0,
                    gust_tau_s: 4.0,
                    seed: 1,
                },
                ..Environment::default()
            },
        ),
    ]
}

/// The lanes' guidance for `law`: the improved pursuit of the measurement.
pub fn guidance(law: Law) -> GuidanceParams {
    GuidanceParams {
        algorithm: Algorithm::Improved,
        v_d_mps: 2.0,
        l_min_m: 1.0,
        l_max_m: 8.0,
        law,
        ..GuidanceParams::default()
    }
}

/// Flies the lanes once with `law` in `env`.
pub fn run_case(robot: &RobotParams, law: Law, sea: &'static str, env: Environment) -> Case {
    let params = RobotParams {
        guidance: guidance(law),
        ..*robot
    };
    let mut r = Robot::new(params, VesselState::at_rest(START[0], START[1], 0.0));
    r.set_environment(env, 0);
    r.set_path(&WAYPOINTS);
    let dt = params.control_period_s;
    let th = params.vessel.thruster;
    let steps = (TIME_LIMIT_S / dt).round() as usize;
    let (mut sum2, mut n, mut max) = (0.0, 0usize, 0.0f64);
    let mut energy_j = 0.0;
    let mut track = Vec::new();
    let mut arrived = false;
    let mut time_s = TIME_LIMIT_S;
    for i in 0..steps {
        let rec = r.step();
        let s = rec.state;
        energy_j += (th.thrust_n(rec.u_left_pct) + th.thrust_n(rec.u_right_pct)) * s.v_x * dt;
        if i % 50 == 0 {
            track.push((s.x, s.y));
        }
        // lane 1 (target W_1, y = 0, from x = −40) and lane 2 (target W_3, y = 6, from x = 100)
        let e = match rec.target {
            1 if s.x >= START[0] + SETTLE_M && s.x <= 100.0 => Some(s.y),
            3 if s.x <= 100.0 - SETTLE_M && s.x >= -40.0 => Some(s.y - 6.0),
            _ => None,
        };
        if let Some(e) = e {
            sum2 += e * e;
            n += 1;
            max = max.max(e.abs());
        }
        if r.mode() == crate::Mode::Finished {
            arrived = true;
            time_s = rec.t_s + dt;
            break;
        }
    }
    let w = &env.wind;
    Case {
        guidance: law.as_str(),
        sea,
        current_speed_mps: env.current.speed_mps,
        current_to_deg: env.current.to_deg,
        wind_speed_mps: w.speed_mps,
        wind_from_deg: w.from_deg,
        cross_track_rms_m: if n > 0 {
            (sum2 / n as f64).sqrt()
        } else {
            f64::NAN
        },
        cross_track_max_m: max,
        arrived,
        time_s,
        energy_j,
        track,
    }
}

/// Every law in every sea state.
pub fn run(robot: &RobotParams) -> Report {
    let mut cases = Vec::new();
    for (sea, env) in seas() {
        for law in [Law::Paper, Law::Course] {
            cases.push(run_case(robot, law, sea, env));
        }
    }
    Report {
        cases,
        start: START,
        waypoints: WAYPOINTS,
        settle_m: SETTLE_M,
    }
}

/// One path chart per sea state, both laws on it, the lanes dashed.
pub fn plot(file: &Path, r: &Report) -> Result<(), plot::PlotError> {
    let lanes = vec![
        (START[0], START[1]),
        (100.0, 0.0),
        (100.0, 6.0),
        (-40.0, 6.0),
    ];
    let charts: Vec<Chart> = r
        .cases
        .chunks(2)
        .map(|pair| {
            let mut lines = vec![Line::dashed("lanes", 7, lanes.clone())];
            for (i, c) in pair.iter().enumerate() {
                let label = format!(
                    "{}: rms {:.3} m{}",
                    c.guidance,
                    c.cross_track_rms_m,
                    if c.arrived { "" } else { ", never arrives" }
                );
                lines.push(Line::solid(label, i, c.track.clone()));
            }
            Chart {
                title: pair[0].sea.to_string(),
                x_label: "x (east) [m]".into(),
                y_label: "y (north) [m]".into(),
                lines,
                waypoints: WAYPOINTS.to_vec(),
                bounds: Some([-45.0, 130.0, -8.0, 14.0]),
                equal_aspect: false,
            }
        })
        .collect();
    plot::write_svg(
        file,
        (1100, 260 * charts.len() as u32),
        Layout::Column,
        &charts,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_course_law_holds_the_lane_in_half_a_metre_a_second_across_and_the_paper_s_does_not() {
        let robot = RobotParams::default();
        let env = seas()[2].1;
        let course = run_case(&robot, Law::Course, "", env);
        assert!(course.arrived, "{course:?}");
        assert!(course.cross_track_rms_m < 0.05, "{course:?}");
        let paper = run_case(&robot, Law::Paper, "", env);
        assert!(paper.cross_track_rms_m > 0.5, "{paper:?}");
    }

    #[test]
    fn the_paper_s_law_in_a_current_follows_a_plain_integration_of_the_relative_velocity_model() {
        // the robot's own run, its thrusts recorded; then the same thrusts through the 3-DOF
        // model written out again in full (η̇ = R(ψ)ν_r + V_c, the paper's eqs 4–6 on ν_r),
        // integrated by RK4 at a tenth of the step
        let robot = RobotParams::default();
        let p = robot.vessel;
        let env = seas()[1].1;
        let mut r = Robot::new(
            RobotParams {
                guidance: guidance(Law::Paper),
                ..robot
            },
            VesselState::at_rest(START[0], START[1], 0.0),
        );
        r.set_environment(env, 0);
        r.set_path(&WAYPOINTS);
        let mut thrusts = Vec::new();
        // 30 s: the thrusts replayed open loop, heading is an integrator that the robot's yaw
        // loop holds and the replay does not, so rounding-level differences grow after that
        for _ in 0..(30.0 / robot.control_period_s) as usize {
            let rec = r.step();
            thrusts.push((
                p.thruster.thrust_n(rec.u_left_pct),
                p.thruster.thrust_n(rec.u_right_pct),
            ));
        }
        let vc = env.current.velocity(0.0);
        let f = |s: [f64; 6], tl: f64, tr: f64| -> [f64; 6] {
            let [_, _, th, u, v, w] = s;
            let pw = |x: f64, a: f64| x.abs().powf(a).copysign(x);
            [
                u * th.cos() - v * th.sin() + vc[0],
                u * th.sin() + v * th.cos() + vc[1],
                w,
                (tl + tr + p.m22_kg * v * w - p.d1 * pw(u, p.alpha1)) / p.m11_kg,
                (-p.m11_kg * u * w - p.d2 * pw(v, p.alpha2)) / p.m22_kg,
                (0.5 * (tr - tl) * p.shaft_distance_m
                    - (p.m22_kg - p.m11_kg) * u * v
                    - p.d3 * pw(w, p.alpha3))
                    / p.m33_kg_m2,
            ]
        };
        let mut s = [START[0], START[1], 0.0, 0.0, 0.0, 0.0];
        let h = robot.control_period_s / 10.0;
        let add = |a: [f64; 6], b: [f64; 6], k: f64| std::array::from_fn(|i| a[i] + k * b[i]);
        for &(tl, tr) in &thrusts {
            for _ in 0..10 {
                let k1 = f(s, tl, tr);
                let k2 = f(add(s, k1, h / 2.0), tl, tr);
                let k3 = f(add(s, k2, h / 2.0), tl, tr);
                let k4 = f(add(s, k3, h), tl, tr);
                s = std::array::from_fn(|i| {
                    s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                });
            }
        }
        let end = r.state();
        let off = (end.x - s[0]).hypot(end.y - s[1]);
        // 60 s, 120 m, held off the lane by the current: within a centimetre
        assert!(
            off < 0.01,
            "robot ({}, {}) vs plain ({}, {}): {off} m",
            end.x,
            end.y,
            s[0],
            s[1]
        );
        assert!(end.y > 0.5, "the current held it off its lane: {}", end.y);
    }

    #[test]
    fn in_still_water_the_laws_fly_alike() {
        let robot = RobotParams::default();
        let a = run_case(&robot, Law::Paper, "", Environment::default());
        let b = run_case(&robot, Law::Course, "", Environment::default());
        assert!(a.arrived && b.arrived);
        assert!(
            a.cross_track_rms_m < 0.02 && b.cross_track_rms_m < 0.02,
            "{a:?} {b:?}"
        );
        assert!((a.time_s - b.time_s).abs() < 1.0, "{a:?} {b:?}");
    }
}
