//! The path-tracking experiments of §4.2–4.5 (Figs 6, 7a, 7b, 8) with their plots.

use super::plot::{self, Chart, Layout, Line, PlotError};
use super::table2;
use super::trace::{self, Sample, Trace};
use crate::guidance::{Algorithm, GuidanceParams};
use crate::robot::{Robot, RobotParams};
use crate::vessel::VesselState;
use serde::Serialize;
use std::path::Path;

/// Plot every k-th 5 ms sample (20 ms): plenty for the eye, small files.
const PLOT_EVERY: usize = 4;

/// A setting of the paper: start pose, waypoints, guidance.
#[derive(Debug, Clone, Serialize)]
pub struct Setting {
    /// start pose (x [m], y [m], θ [rad])
    pub start: [f64; 3],
    /// W_1 … W_n [m]
    pub waypoints: Vec<[f64; 2]>,
    /// guidance parameters
    pub guidance: GuidanceParams,
}

impl Setting {
    /// A robot with `robot` parameters (their guidance replaced by the setting's), at rest at
    /// the start pose, given the waypoints.
    pub fn robot(&self, robot: &RobotParams) -> Robot {
        let params = RobotParams {
            guidance: self.guidance,
            ..*robot
        };
        let mut r = Robot::new(
            params,
            VesselState::at_rest(self.start[0], self.start[1], self.start[2]),
        );
        r.set_path(&self.waypoints);
        r
    }

    /// Runs the setting with `robot` parameters (their guidance replaced by the setting's).
    pub fn run(&self, robot: &RobotParams, max_duration_s: f64) -> Trace {
        trace::run(&mut self.robot(robot), max_duration_s, true)
    }

    /// W_0 (the start) followed by the waypoints.
    pub fn path_with_start(&self) -> Vec<[f64; 2]> {
        std::iter::once([self.start[0], self.start[1]])
            .chain(self.waypoints.iter().copied())
            .collect()
    }
}

/// §4.2 / Fig. 6: (0, 0, 0) → (20, 0) → (20, 5) → (30, 5), l_max 8, l_min 1.5, v_d 4.
pub fn fig6_setting() -> Setting {
    Setting {
        start: [0.0, 0.0, 0.0],
        waypoints: vec![[20.0, 0.0], [20.0, 5.0], [30.0, 5.0]],
        guidance: GuidanceParams {
            algorithm: Algorithm::Improved,
            v_d_mps: 4.0,
            l_min_m: 1.5,
            l_max_m: 8.0,
            ..GuidanceParams::default()
        },
    }
}

/// §4.5 / Fig. 8: the collection mission from (−40, 0, π/2).
///
/// The paper lists only the start, the first waypoint (−40, 30), the end of the sweep
/// (30, 10) = W10 and the turn there (−153.43°). Five lanes 5 m apart between y = 30 and
/// y = 10, swept alternately east and west, put W10 at (30, 10) arriving eastbound; the
/// −153.43° turn (tan 26.57° = ½) then fixes the return leg's direction to (−2, −1). We end it
/// at (10, 0), the first point on that ray level with the start: our reconstruction, not the
/// paper's data.
pub fn fig8_setting() -> Setting {
    let mut w = vec![[-40.0, 30.0]];
    for (i, y) in [30.0, 25.0, 20.0, 15.0, 10.0].iter().enumerate() {
        let (a, b) = if i % 2 == 0 {
            (-40.0, 30.0)
        } else {
            (30.0, -40.0)
        };
        if i > 0 {
            w.push([a, *y]);
        }
        w.push([b, *y]);
    }
    w.push([10.0, 0.0]);
    Setting {
        start: [-40.0, 0.0, std::f64::consts::FRAC_PI_2],
        waypoints: w,
        guidance: GuidanceParams {
            algorithm: Algorithm::Improved,
            v_d_mps: 2.0,
            l_min_m: 1.5,
            l_max_m: 8.0,
            ..GuidanceParams::default()
        },
    }
}

/// Signed turn at each inner waypoint, W_1 … W_{n−1} [deg] (left positive).
pub fn turn_angles_deg(path: &[[f64; 2]]) -> Vec<(usize, f64)> {
    path.windows(3)
        .enumerate()
        .map(|(i, w)| {
            let a = (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]);
            let b = (w[2][1] - w[1][1]).atan2(w[2][0] - w[1][0]);
            let mut d = (b - a).to_degrees();
            if d > 180.0 {
                d -= 360.0;
            }
            if d <= -180.0 {
                d += 360.0;
            }
            (i + 1, d)
        })
        .collect()
}

/// Signed distance of (x, y) from the line through a → b [m], left positive.
pub fn cross_track_m(a: [f64; 2], b: [f64; 2], x: f64, y: f64) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let n = dx.hypot(dy);
    if n == 0.0 {
        return (x - a[0]).hypot(y - a[1]);
    }
    (dx * (y - a[1]) - dy * (x - a[0])) / n
}

/// Per-segment tracking figures of a run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SegmentStats {
    /// k of the segment W_{k−1} → W_k
    pub target: usize,
    /// turn at W_{k−1} onto this segment [deg] (0 for the first)
    pub turn_deg: f64,
    /// largest |cross-track error| while tracking this segment [m]
    pub max_cross_track_m: f64,
    /// mean |cross-track error| while tracking this segment [m]
    pub mean_cross_track_m: f64,
    /// furthest excursion to the other side of the line than the robot started on [m]
    pub overshoot_m: f64,
    /// smallest speed reference on the segment [m/s]
    pub min_v_ref_mps: f64,
    /// largest surge speed on the segment [m/s]
    pub max_v_x_mps: f64,
}

/// Tracking figures of every segment of a run over `path` (W_0 first).
pub fn segment_stats(path: &[[f64; 2]], trace: &Trace) -> Vec<SegmentStats> {
    let turns = turn_angles_deg(path);
    (1..path.len())
        .filter_map(|k| {
            let on: Vec<&Sample> = trace.samples.iter().filter(|s| s.target == k).collect();
            if on.is_empty() {
                return None;
            }
            let signed: Vec<f64> = on
                .iter()
                .map(|s| cross_track_m(path[k - 1], path[k], s.x, s.y))
                .collect();
            let side = signed[0].signum();
            let overshoot = signed.iter().map(|e| -side * e).fold(0.0, f64::max);
            let e: Vec<f64> = signed.iter().map(|e| e.abs()).collect();
            Some(SegmentStats {
                target: k,
                turn_deg: if k >= 2 { turns[k - 2].1 } else { 0.0 },
                max_cross_track_m: e.iter().copied().fold(0.0, f64::max),
                mean_cross_track_m: e.iter().sum::<f64>() / e.len() as f64,
                overshoot_m: overshoot,
                min_v_ref_mps: on
                    .iter()
                    .filter(|s| s.l_d > 0.0)
                    .map(|s| s.v_ref)
                    .fold(f64::MAX, f64::min),
                max_v_x_mps: on.iter().map(|s| s.v_x).fold(f64::MIN, f64::max),
            })
        })
        .collect()
}

/// The result of a single-run figure (6 or 8).
#[derive(Debug, Clone, Serialize)]
pub struct RunFigure {
    /// what was run
    pub setting: Setting,
    /// per-segment figures
    pub segments: Vec<SegmentStats>,
    /// largest |v_x − v_ref| after the first second [m/s]
    pub max_speed_tracking_error_mps: f64,
    /// the run
    pub trace: Trace,
}

fn run_figure(setting: Setting, robot: &RobotParams) -> RunFigure {
    let trace = setting.run(robot, 600.0);
    let max_speed_err = trace
        .samples
        .iter()
        .filter(|s| s.t > 1.0 && s.v_ref > 0.0)
        .map(|s| (s.v_x - s.v_ref).abs())
        .fold(0.0, f64::max);
    RunFigure {
        segments: segment_stats(&setting.path_with_start(), &trace),
        max_speed_tracking_error_mps: max_speed_err,
        trace,
        setting,
    }
}

/// Fig. 6.
pub fn fig6(robot: &RobotParams) -> RunFigure {
    run_figure(fig6_setting(), robot)
}

/// Fig. 8.
pub fn fig8(robot: &RobotParams) -> RunFigure {
    run_figure(fig8_setting(), robot)
}

fn series(trace: &Trace, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    plot::decimate(&trace.samples, PLOT_EVERY)
        .iter()
        .map(|s| (s.t, f(s)))
        .collect()
}

fn path_line(label: &str, color: usize, trace: &Trace) -> Line {
    Line::solid(
        label,
        color,
        plot::decimate(&trace.samples, PLOT_EVERY)
            .iter()
            .map(|s| (s.x, s.y))
            .collect(),
    )
}

fn planned(path: &[[f64; 2]]) -> Line {
    Line::dashed(
        "planned path",
        5,
        path.iter().map(|w| (w[0], w[1])).collect(),
    )
}

/// The time-series panels of a run: v and v_ref, ω and ω_ref, l_d, thruster inputs.
fn time_panels(trace: &Trace) -> Vec<Chart> {
    let t = "t [s]".to_string();
    vec![
        Chart {
            title: "surge speed".into(),
            x_label: t.clone(),
            y_label: "v [m/s]".into(),
            lines: vec![
                Line::solid("v_x", 0, series(trace, |s| s.v_x)),
                Line::dashed("v_ref", 1, series(trace, |s| s.v_ref)),
            ],
            ..Chart::default()
        },
        Chart {
            title: "yaw rate".into(),
            x_label: t.clone(),
            y_label: "ω [rad/s]".into(),
            lines: vec![
                Line::solid("ω", 0, series(trace, |s| s.omega)),
                Line::dashed("ω_ref", 1, series(trace, |s| s.omega_ref)),
            ],
            ..Chart::default()
        },
        Chart {
            title: "look-ahead distance".into(),
            x_label: t.clone(),
            y_label: "l_d [m]".into(),
            lines: vec![Line::solid("l_d", 2, series(trace, |s| s.l_d))],
            ..Chart::default()
        },
        Chart {
            title: "thruster inputs".into(),
            x_label: t,
            y_label: "u [%]".into(),
            lines: vec![
                Line::solid("u_left", 3, series(trace, |s| s.u_left)),
                Line::solid("u_right", 4, series(trace, |s| s.u_right)),
            ],
            ..Chart::default()
        },
    ]
}

/// Plot of a single run: the path with its waypoints, and its time series.
pub fn plot_run(file: &Path, title: &str, fig: &RunFigure) -> Result<(), PlotError> {
    let path = fig.setting.path_with_start();
    let mut charts = vec![Chart {
        title: title.into(),
        x_label: "x [m]".into(),
        y_label: "y [m]".into(),
        lines: vec![planned(&path), path_line("robot", 0, &fig.trace)],
        waypoints: path,
        equal_aspect: true,
        ..Chart::default()
    }];
    charts.extend(time_panels(&fig.trace));
    plot::write_svg(file, (1400, 900), Layout::PathAndSeries, &charts)
}

/// Fig. 8 as in the paper: the whole mission, and close-ups of W2–W3 and of W10.
pub fn plot_fig8(file: &Path, fig: &RunFigure) -> Result<(), PlotError> {
    let path = fig.setting.path_with_start();
    let chart = |title: &str, bounds: Option<[f64; 4]>| Chart {
        title: title.into(),
        x_label: "x [m]".into(),
        y_label: "y [m]".into(),
        lines: vec![planned(&path), path_line("robot", 0, &fig.trace)],
        waypoints: path.clone(),
        bounds,
        equal_aspect: bounds.is_none(),
    };
    let mut charts = vec![
        chart("Fig. 8a: collection mission (l_min 1.5 m, v_d 2 m/s)", None),
        chart("Fig. 8b: close-up of W2–W3", Some([24.0, 34.0, 22.0, 32.0])),
        chart(
            "close-up of W10 (turn −153.43°)",
            Some([20.0, 34.0, 4.0, 14.0]),
        ),
    ];
    charts.extend(time_panels(&fig.trace).into_iter().take(1));
    plot::write_svg(file, (1400, 900), Layout::PathAndSeries, &charts)
}

/// Fig. 7: one run per parameter value on the corner of §4.3.
#[derive(Debug, Clone, Serialize)]
pub struct CornerFigure {
    /// `l_d` (7a: original) or `l_min` (7b: improved)
    pub parameter: &'static str,
    /// one entry per value
    pub runs: Vec<CornerRun>,
}

/// One run of Fig. 7.
#[derive(Debug, Clone, Serialize)]
pub struct CornerRun {
    /// the parameter's value [m]
    pub value: f64,
    /// largest y − 6 after the switch to W_2: overshoot beyond the line [m]
    pub overshoot_m: f64,
    /// mean |y − 6| from the switch to W_2 to arrival [m]
    pub mae_m: f64,
    /// sign changes of y − 6 (beyond ±1 cm) after the switch: weaving
    pub crossings: usize,
    /// time from the switch to W_2 until |y − 6| stays below 5 cm [s] (infinite: never)
    pub settle_5cm_s: f64,
    /// the run
    pub trace: Trace,
}

fn corner_run(value: f64, trace: Trace) -> CornerRun {
    let (mut overshoot, mut mae, mut crossings, mut settle) =
        (f64::NAN, f64::NAN, 0, f64::INFINITY);
    if let Some(sw) = trace.arrivals.iter().find(|a| a.waypoint == 1) {
        let after = &trace.samples[sw.sample..];
        overshoot = after
            .iter()
            .map(|s| s.y - 6.0)
            .fold(f64::MIN, f64::max)
            .max(0.0);
        if let Some((e, _, _)) = table2::error_record(&trace) {
            mae = e.iter().sum::<f64>() / e.len() as f64;
        }
        let mut sign = 0i8;
        for s in after {
            let e = s.y - 6.0;
            let sg = if e > 0.01 {
                1
            } else if e < -0.01 {
                -1
            } else {
                0
            };
            if sg != 0 && sign != 0 && sg != sign {
                crossings += 1;
            }
            if sg != 0 {
                sign = sg;
            }
        }
        let last_out = after.iter().rposition(|s| (s.y - 6.0).abs() >= 0.05);
        settle = match last_out {
            None => 0.0,
            Some(i) if i + 1 < after.len() => after[i + 1].t - sw.t,
            Some(_) => f64::INFINITY,
        };
    }
    CornerRun {
        value,
        overshoot_m: overshoot,
        mae_m: mae,
        crossings,
        settle_5cm_s: settle,
        trace,
    }
}

/// Fig. 7a: the original pure pursuit with l_d ∈ {1.0, 1.5, 2.0}.
pub fn fig7a(robot: &RobotParams) -> CornerFigure {
    CornerFigure {
        parameter: "l_d",
        runs: table2::L_D_VALUES
            .iter()
            .map(|&l| corner_run(l, table2::run_corner(robot, table2::original(l))))
            .collect(),
    }
}

/// Fig. 7b: the improved pure pursuit with l_min ∈ {0.1, 0.5, 1.0, 1.5, 2.0}.
pub fn fig7b(robot: &RobotParams) -> CornerFigure {
    CornerFigure {
        parameter: "l_min",
        runs: table2::L_MIN_VALUES
            .iter()
            .map(|&l| corner_run(l, table2::run_corner(robot, table2::improved(l))))
            .collect(),
    }
}

/// Plot of Fig. 7a or 7b: the paths near W_1, one colour per value, and the whole corner.
pub fn plot_corner(file: &Path, title: &str, fig: &CornerFigure) -> Result<(), PlotError> {
    let path = [[0.0, 0.0], table2::WAYPOINTS[0], table2::WAYPOINTS[1]];
    let lines = |fig: &CornerFigure| {
        let mut v = vec![planned(&path)];
        v.extend(
            fig.runs
                .iter()
                .enumerate()
                .map(|(i, r)| path_line(&format!("{} = {}", fig.parameter, r.value), i, &r.trace)),
        );
        v
    };
    let charts = [
        Chart {
            title: format!("{title}: near W1"),
            x_label: "x [m]".into(),
            y_label: "y [m]".into(),
            lines: lines(fig),
            waypoints: path.to_vec(),
            bounds: Some([-1.0, 9.0, 3.0, 7.5]),
            ..Chart::default()
        },
        Chart {
            title: format!("{title}: the whole corner"),
            x_label: "x [m]".into(),
            y_label: "y [m]".into(),
            lines: lines(fig),
            waypoints: path.to_vec(),
            equal_aspect: true,
            ..Chart::default()
        },
    ];
    plot::write_svg(file, (1400, 560), Layout::Row, &charts)
}
