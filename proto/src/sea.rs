//! The sea state: a uniform current (optionally tidal), a wind (optionally gusty) and the leeway
//! of floating trash, in the field's conventions. The mothership sets it (`--current`, `PUT
//! /api/v1/environment`), the robots sail in it (`skimmer_sim::vessel::environment` has the hull's
//! side: its windage and the gusts), and the trash drifts in it.
//!
//! Conventions (as in oceanography and meteorology, and as the API takes them):
//! - the **current's direction is where it flows to**, the **wind's is where it comes from**,
//!   both in degrees clockwise from north; the local frame is x east, y north; SI units.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A sea state field outside its domain; the message names the field (`environment.wind.speed_mps`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeaError {
    /// dotted path of the field
    pub field: String,
    /// what is wrong with it
    pub problem: String,
}

impl SeaError {
    fn invalid(prefix: &str, field: &str, problem: impl Into<String>) -> Self {
        let field = if prefix.is_empty() {
            field.to_string()
        } else {
            format!("{prefix}.{field}")
        };
        Self {
            field,
            problem: problem.into(),
        }
    }
}

impl std::fmt::Display for SeaError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

impl std::error::Error for SeaError {}

fn finite(prefix: &str, field: &str, v: f64) -> Result<(), SeaError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(SeaError::invalid(
            prefix,
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

fn finite_positive_or_zero(prefix: &str, field: &str, v: f64) -> Result<(), SeaError> {
    finite(prefix, field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(SeaError::invalid(
            prefix,
            field,
            format!("must not be negative, got {v}"),
        ))
    }
}

/// A uniform current, optionally with a tidal oscillation along its axis.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    Serialize,
    Deserialize,
    ToSchema,
    ZeroCopySend,
    bytemuck::Pod,
    bytemuck::Zeroable,
)]
#[repr(C)]
#[serde(default, deny_unknown_fields)]
pub struct Current {
    /// mean speed [m/s]
    pub speed_mps: f64,
    /// where it flows to, clockwise from north [deg]
    pub to_deg: f64,
    /// tidal amplitude along the same axis [m/s] (0: steady); the speed is
    /// `speed_mps + tidal_amplitude_mps · sin(2π t / tidal_period_s)` and may reverse
    pub tidal_amplitude_mps: f64,
    /// tidal period [s] (the semi-diurnal M2 tide: 44 714 s)
    pub tidal_period_s: f64,
}

/// A wind, optionally gusty.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    Serialize,
    Deserialize,
    ToSchema,
    ZeroCopySend,
    bytemuck::Pod,
    bytemuck::Zeroable,
)]
#[repr(C)]
#[serde(default, deny_unknown_fields)]
pub struct Wind {
    /// mean speed [m/s]
    pub speed_mps: f64,
    /// where it comes from, clockwise from north [deg]
    pub from_deg: f64,
    /// standard deviation of the gusts about the mean speed [m/s] (0: steady)
    pub gust_std_mps: f64,
    /// correlation time of the gusts [s] (a first-order Gauss–Markov process)
    pub gust_tau_s: f64,
    /// seed of the gusts (each robot draws its own sequence from it and its index)
    pub seed: u64,
}

/// The sea state: a current, a wind, and how much of the wind floating trash takes.
/// `Default` is still water and no wind, in which every result is the paper's to the last digit.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Serialize,
    Deserialize,
    ToSchema,
    ZeroCopySend,
    bytemuck::Pod,
    bytemuck::Zeroable,
)]
#[repr(C)]
#[serde(default, deny_unknown_fields)]
pub struct Environment {
    /// the surface current
    pub current: Current,
    /// the wind 10 m above the sea
    pub wind: Wind,
    /// floating trash drifts with the current plus this fraction of the wind's mean velocity
    /// (the leeway factor; drift models of floating debris use 1–5 %, e.g. Maximenko et al.
    /// 2012 and the leeway tables of Allen & Plourde 1999 for small floating objects)
    pub leeway: f64,
}

/// Default [`Environment::leeway`]: 3 % of the wind.
pub const DEFAULT_LEEWAY: f64 = 0.03;

impl Default for Environment {
    fn default() -> Self {
        Self {
            current: Current::default(),
            wind: Wind::default(),
            leeway: DEFAULT_LEEWAY,
        }
    }
}

/// (east, north) of a unit vector `deg` clockwise from north.
#[inline]
fn compass(deg: f64) -> [f64; 2] {
    let (s, c) = deg.to_radians().sin_cos();
    [s, c]
}

impl Current {
    /// Its speed at sim time `t_s` along [`Current::direction`] (negative while the tide
    /// reverses it) [m/s].
    #[inline]
    pub fn speed(&self, t_s: f64) -> f64 {
        let mut v = self.speed_mps;
        if self.tidal_amplitude_mps != 0.0 && self.tidal_period_s > 0.0 {
            v += self.tidal_amplitude_mps
                * (std::f64::consts::TAU * t_s / self.tidal_period_s).sin();
        }
        v
    }

    /// The unit vector it flows along [east, north] (a robot keeps it: one `sin_cos`).
    pub fn direction(&self) -> [f64; 2] {
        compass(self.to_deg)
    }

    /// The current's velocity at sim time `t_s` [m/s, east and north].
    pub fn velocity(&self, t_s: f64) -> [f64; 2] {
        let (v, d) = (self.speed(t_s), self.direction());
        [v * d[0], v * d[1]]
    }

    /// Whether there is any current.
    pub fn is_still(&self) -> bool {
        self.speed_mps == 0.0 && self.tidal_amplitude_mps == 0.0
    }
}

impl Wind {
    /// The unit vector the air moves along (from `from_deg`, so the other way) [east, north].
    pub fn direction(&self) -> [f64; 2] {
        let d = compass(self.from_deg);
        [-d[0], -d[1]]
    }

    /// The mean wind's velocity (where the air goes) [m/s, east and north].
    pub fn mean_velocity(&self) -> [f64; 2] {
        let d = self.direction();
        [self.speed_mps * d[0], self.speed_mps * d[1]]
    }

    /// Whether there is any wind.
    pub fn is_calm(&self) -> bool {
        self.speed_mps == 0.0 && self.gust_std_mps == 0.0
    }
}

impl Environment {
    /// How fast floating trash drifts: the current plus the leeway of the mean wind (gusts
    /// average out over a patch) [m/s, east and north].
    pub fn drift_velocity(&self, t_s: f64) -> [f64; 2] {
        let (c, w) = (self.current.velocity(t_s), self.wind.mean_velocity());
        [c[0] + self.leeway * w[0], c[1] + self.leeway * w[1]]
    }

    /// Checks every field; `prefix` names the object in the error (e.g. `environment`).
    pub fn validate(&self, prefix: &str) -> Result<(), SeaError> {
        let c = format!("{prefix}.current");
        finite_positive_or_zero(&c, "speed_mps", self.current.speed_mps)?;
        finite(&c, "to_deg", self.current.to_deg)?;
        finite_positive_or_zero(&c, "tidal_amplitude_mps", self.current.tidal_amplitude_mps)?;
        finite_positive_or_zero(&c, "tidal_period_s", self.current.tidal_period_s)?;
        needed_by(
            &c,
            ("tidal_period_s", self.current.tidal_period_s),
            ("tidal_amplitude_mps", self.current.tidal_amplitude_mps),
        )?;
        let w = format!("{prefix}.wind");
        finite_positive_or_zero(&w, "speed_mps", self.wind.speed_mps)?;
        finite(&w, "from_deg", self.wind.from_deg)?;
        finite_positive_or_zero(&w, "gust_std_mps", self.wind.gust_std_mps)?;
        finite_positive_or_zero(&w, "gust_tau_s", self.wind.gust_tau_s)?;
        needed_by(
            &w,
            ("gust_tau_s", self.wind.gust_tau_s),
            ("gust_std_mps", self.wind.gust_std_mps),
        )?;
        // beyond these a 6 m skimmer does not work (and the drag model is not meant for them)
        if self.current.speed_mps + self.current.tidal_amplitude_mps > 3.0 {
            return Err(SeaError::invalid(
                &c,
                "speed_mps",
                "with the tide must not exceed 3 m/s",
            ));
        }
        finite(prefix, "leeway", self.leeway)?;
        if !(0.0..=0.1).contains(&self.leeway) {
            return Err(SeaError::invalid(prefix, "leeway", "must be within 0–0.1"));
        }
        if self.wind.speed_mps + 3.0 * self.wind.gust_std_mps > 40.0 {
            return Err(SeaError::invalid(
                &w,
                "speed_mps",
                "with 3 gust deviations must not exceed 40 m/s",
            ));
        }
        Ok(())
    }
}

/// `field` (a period or a time constant) must be positive when `by` (what it shapes) is.
fn needed_by(prefix: &str, (field, v): (&str, f64), (by, b): (&str, f64)) -> Result<(), SeaError> {
    if b > 0.0 && v <= 0.0 {
        return Err(SeaError::invalid(
            prefix,
            field,
            format!("must be positive when {by} is"),
        ));
    }
    Ok(())
}

/// Parses `A@B` (two finite numbers), as the CLIs take a speed and a direction (`0.3@60`).
pub fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once('@')
        .ok_or_else(|| format!("{s:?}: want two numbers as A@B, e.g. 0.3@60"))?;
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{s:?}: {t:?} is not a finite number"))
    };
    Ok((num(a)?, num(b)?))
}

/// The sea state's command-line flags, the same on `mothership` (the sea the fleet starts in,
/// passed on to every worker) and `sim-worker run`. The field's conventions: the current's
/// direction is where it flows TO, the wind's where it comes FROM, both in degrees clockwise from
/// north; x east, y north; SI units. Without flags: still water and no wind.
#[cfg(feature = "clap")]
#[derive(Debug, Clone, clap::Args)]
#[command(
    next_help_heading = "Sea state (none: still water, no wind; x east, y north, degrees \
                         clockwise from north, SI units)"
)]
pub struct SeaArgs {
    /// a uniform surface current: speed [m/s] @ where it flows TO [deg], e.g. `0.3@60` (0.3 m/s
    /// towards east-north-east); speed ≥ 0, and with the tide's amplitude at most 3 m/s
    #[arg(long, value_name = "SPEED_MPS@TO_DEG", value_parser = parse_pair, allow_hyphen_values = true)]
    pub current: Option<(f64, f64)>,
    /// a tide along the current's axis: amplitude [m/s] @ period [s], e.g. `0.2@44714` (the M2
    /// tide); the speed is SPEED + AMPLITUDE·sin(2π t / PERIOD), and may reverse; amplitude
    /// ≥ 0, period > 0 with an amplitude
    #[arg(long, value_name = "AMPLITUDE_MPS@PERIOD_S", value_parser = parse_pair, allow_hyphen_values = true)]
    pub tide: Option<(f64, f64)>,
    /// the wind 10 m above the sea: speed [m/s] @ where it comes FROM [deg], e.g. `6@200` (from
    /// south-south-west, blowing north-north-east); speed ≥ 0, and with 3 gust deviations at
    /// most 40 m/s
    #[arg(long, value_name = "SPEED_MPS@FROM_DEG", value_parser = parse_pair, allow_hyphen_values = true)]
    pub wind: Option<(f64, f64)>,
    /// gusts about the wind's speed: standard deviation [m/s] @ correlation time [s], e.g.
    /// `1.5@4` (a first-order Gauss–Markov process); deviation ≥ 0, time > 0 with a deviation
    #[arg(long, value_name = "STD_MPS@TAU_S", value_parser = parse_pair, allow_hyphen_values = true)]
    pub gusts: Option<(f64, f64)>,
    /// seed of the gusts (each robot draws its own sequence from it)
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub wind_seed: u64,
    /// floating trash drifts with the current plus this fraction of the mean wind (its leeway),
    /// within 0–0.1
    #[arg(long, value_name = "FRACTION", default_value_t = DEFAULT_LEEWAY, allow_negative_numbers = true)]
    pub leeway: f64,
    /// a current that varies in space, added to --current: a JSON grid file (node values
    /// interpolated bilinearly; README, "A current that varies in space"); `PUT
    /// /api/v1/environment` does not change it
    #[arg(long, value_name = "FILE")]
    pub current_grid: Option<std::path::PathBuf>,
}

#[cfg(feature = "clap")]
impl SeaArgs {
    /// The sea state these flags describe, checked; an error is one line naming the flag and the
    /// field, e.g. `--current: environment.current.speed_mps: with the tide must not exceed 3 m/s`.
    pub fn environment(&self) -> Result<Environment, String> {
        Environment::from_flags(
            self.current,
            self.tide,
            self.wind,
            self.gusts,
            self.wind_seed,
            self.leeway,
        )
        .map_err(|e| {
            let flag = match e.field.strip_prefix("environment.").unwrap_or(&e.field) {
                // the caps on the sums name the speed
                "current.speed_mps" if self.tide.is_some() => "--current/--tide",
                "wind.speed_mps" if self.gusts.is_some() => "--wind/--gusts",
                f if f.starts_with("current.tidal_") => "--tide",
                f if f.starts_with("current.") => "--current",
                f if f.starts_with("wind.gust_") => "--gusts",
                f if f.starts_with("wind.") => "--wind",
                _ => "--leeway",
            };
            format!("{flag}: {e}")
        })
    }

    /// The grid file of `--current-grid`, read and checked; an error is one line naming the
    /// flag, the file and the field.
    pub fn current_grid(&self) -> Result<Option<CurrentGrid>, String> {
        self.current_grid
            .as_deref()
            .map(CurrentGrid::load)
            .transpose()
            .map_err(|e| format!("--current-grid: {e}"))
    }
}

impl Environment {
    /// The sea state of the CLIs' flags (each pair as [`parse_pair`] reads it), checked:
    /// `--current SPEED_MPS@TO_DEG`, `--tide AMPLITUDE_MPS@PERIOD_S`, `--wind
    /// SPEED_MPS@FROM_DEG`, `--gusts STD_MPS@TAU_S`, the gusts' seed and the leeway.
    pub fn from_flags(
        current: Option<(f64, f64)>,
        tide: Option<(f64, f64)>,
        wind: Option<(f64, f64)>,
        gusts: Option<(f64, f64)>,
        seed: u64,
        leeway: f64,
    ) -> Result<Environment, SeaError> {
        let (speed_mps, to_deg) = current.unwrap_or_default();
        let (tidal_amplitude_mps, tidal_period_s) = tide.unwrap_or_default();
        let (wind_mps, from_deg) = wind.unwrap_or_default();
        let (gust_std_mps, gust_tau_s) = gusts.unwrap_or_default();
        let env = Environment {
            current: Current {
                speed_mps,
                to_deg,
                tidal_amplitude_mps,
                tidal_period_s,
            },
            wind: Wind {
                speed_mps: wind_mps,
                from_deg,
                gust_std_mps,
                gust_tau_s,
                seed,
            },
            leeway,
        };
        env.validate("environment")?;
        Ok(env)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trash_drifts_with_the_current_and_the_leeway_of_the_wind() {
        let e = Environment::from_flags(Some((0.3, 90.0)), None, Some((10.0, 0.0)), None, 1, 0.03)
            .unwrap();
        // 0.3 m/s east, and 3 % of a north wind (blowing south): 0.3 m/s south
        let v = e.drift_velocity(0.0);
        assert!(
            (v[0] - 0.3).abs() < 1e-12 && (v[1] + 0.3).abs() < 1e-12,
            "{v:?}"
        );
    }

    #[test]
    fn bad_flags_are_refused_with_the_field_named() {
        assert!(parse_pair("0.3").unwrap_err().contains("A@B"));
        assert!(
            parse_pair("x@1")
                .unwrap_err()
                .contains("not a finite number")
        );
        let e = Environment::from_flags(None, None, None, None, 1, 0.5).unwrap_err();
        assert_eq!(e.field, "environment.leeway");
        let e = Environment::from_flags(Some((-1.0, 0.0)), None, None, None, 1, 0.03).unwrap_err();
        assert_eq!(
            e.to_string(),
            "environment.current.speed_mps: must not be negative, got -1"
        );
    }
}

/// A current that varies in space: east and north components on a regular grid of nodes, added
/// to the uniform current (and its tide) of [`Environment`]. A JSON file:
/// `{"origin_m": [x0, y0], "cell_m": 100, "nx": 3, "ny": 2, "east_mps": [...], "north_mps": [...]}`,
/// node (i, j) at `origin_m + (i, j) · cell_m`, the components row-major from the south-west
/// (`j * nx + i`), interpolated bilinearly between nodes and held at the edge's value outside.
/// The vessel model uses it as a current that is uniform over the hull (the relative-velocity
/// form with the water's velocity at the hull's centre; its shear over 6 m is not felt).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentGrid {
    /// node (0, 0) [m, east and north]
    pub origin_m: [f64; 2],
    /// distance between nodes [m]
    pub cell_m: f64,
    /// nodes east
    pub nx: usize,
    /// nodes north
    pub ny: usize,
    /// east component per node [m/s]
    pub east_mps: Vec<f64>,
    /// north component per node [m/s]
    pub north_mps: Vec<f64>,
}

/// Most nodes a [`CurrentGrid`] may have.
pub const MAX_GRID_NODES: usize = 1 << 20;

impl CurrentGrid {
    /// Reads and checks a grid file.
    pub fn load(path: &std::path::Path) -> Result<CurrentGrid, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let g: CurrentGrid =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        g.validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(g)
    }

    /// Checks every field; the error names it (`current_grid.cell_m: …`).
    pub fn validate(&self) -> Result<(), SeaError> {
        let p = "current_grid";
        finite(p, "origin_m", self.origin_m[0] + self.origin_m[1])?;
        finite(p, "cell_m", self.cell_m)?;
        if self.cell_m <= 0.0 {
            return Err(SeaError::invalid(p, "cell_m", "must be positive"));
        }
        let n = self.nx.saturating_mul(self.ny);
        if self.nx == 0 || self.ny == 0 || n > MAX_GRID_NODES {
            return Err(SeaError::invalid(
                p,
                "nx",
                format!("nx × ny must be within 1–{MAX_GRID_NODES}"),
            ));
        }
        for (field, v) in [("east_mps", &self.east_mps), ("north_mps", &self.north_mps)] {
            if v.len() != n {
                return Err(SeaError::invalid(
                    p,
                    field,
                    format!("has {} values for {} × {} nodes", v.len(), self.nx, self.ny),
                ));
            }
        }
        for (i, (e, n)) in self.east_mps.iter().zip(&self.north_mps).enumerate() {
            if !(e.is_finite() && n.is_finite()) || e.hypot(*n) > 3.0 {
                return Err(SeaError::invalid(
                    p,
                    "east_mps",
                    format!("node {i}: ({e}, {n}) m/s is not a finite current of at most 3 m/s"),
                ));
            }
        }
        Ok(())
    }

    /// The grid's current at `p` [m/s, east and north]: bilinear between the nodes, the edge's
    /// value outside.
    #[inline]
    pub fn sample(&self, p: [f64; 2]) -> [f64; 2] {
        let fx = ((p[0] - self.origin_m[0]) / self.cell_m).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((p[1] - self.origin_m[1]) / self.cell_m).clamp(0.0, (self.ny - 1) as f64);
        // (the clamp also takes NaN to 0: a NaN position samples node 0)
        let (i, j) = (
            (fx as usize).min(self.nx.saturating_sub(2)),
            (fy as usize).min(self.ny.saturating_sub(2)),
        );
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let at = |v: &[f64]| {
            let (a, b) = (v[j * self.nx + i], v[j * self.nx + i1]);
            let (c, d) = (v[j1 * self.nx + i], v[j1 * self.nx + i1]);
            let south = a + tx * (b - a);
            let north = c + tx * (d - c);
            south + ty * (north - south)
        };
        [at(&self.east_mps), at(&self.north_mps)]
    }
}

#[cfg(test)]
mod grid_tests {
    use super::*;

    fn grid() -> CurrentGrid {
        // 3 × 2 nodes 100 m apart: east component 0, 0.2, 0.4 west to east; north 0 then 0.1
        CurrentGrid {
            origin_m: [0.0, 0.0],
            cell_m: 100.0,
            nx: 3,
            ny: 2,
            east_mps: vec![0.0, 0.2, 0.4, 0.0, 0.2, 0.4],
            north_mps: vec![0.0, 0.0, 0.0, 0.1, 0.1, 0.1],
        }
    }

    #[test]
    fn a_grid_is_interpolated_between_its_nodes_and_held_outside() {
        let g = grid();
        g.validate().unwrap();
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
        assert!(close(g.sample([0.0, 0.0]), [0.0, 0.0]));
        assert!(close(g.sample([150.0, 50.0]), [0.3, 0.05]));
        assert!(close(g.sample([200.0, 100.0]), [0.4, 0.1]));
        assert!(close(g.sample([-50.0, 500.0]), [0.0, 0.1]));
        assert!(close(g.sample([900.0, -9.0]), [0.4, 0.0]));
        let one = CurrentGrid {
            nx: 1,
            ny: 1,
            east_mps: vec![0.3],
            north_mps: vec![-0.1],
            ..g
        };
        assert!(close(one.sample([1e4, -1e4]), [0.3, -0.1]));
    }

    #[test]
    fn a_bad_grid_is_refused_with_the_field_named() {
        let mut g = grid();
        g.east_mps.pop();
        assert_eq!(g.validate().unwrap_err().field, "current_grid.east_mps");
        let mut g = grid();
        g.cell_m = 0.0;
        assert_eq!(g.validate().unwrap_err().field, "current_grid.cell_m");
        let mut g = grid();
        g.north_mps[2] = 5.0;
        assert!(g.validate().unwrap_err().problem.contains("node 2"));
    }
}
