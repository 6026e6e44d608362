//! The sea state the skimmer sails in: a uniform current (optionally tidal) and a wind (optionally
//! gusty), in the field's conventions, and the wind's force on the hull.
//!
//! Conventions (as in oceanography and meteorology, and as the API takes them):
//! - the **current's direction is where it flows to**, the **wind's is where it comes from**,
//!   both in degrees clockwise from north; the local frame is x east, y north; SI units.
//!
//! How they enter the vessel model (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion
//! Control*, 2nd ed., §10.3, the relative-velocity form): with a current that is uniform and
//! irrotational, the paper's equations of motion (eqs 4–6, masses including added mass) hold for
//! the velocity **relative to the water** ν_r = (u_r, v_r, r), and the kinematics are over ground:
//! η̇ = R(ψ)·ν_r + V_c. So [`super::VesselState`]'s velocities are through the water, and the
//! current only moves the whole vessel with the water (added to x, y after each step). A current
//! that changes in time (the tide) makes the form approximate: the water's acceleration is not
//! felt by the hull, a 10⁻⁵ m/s² effect for a semi-diurnal tide of 1 m/s.
//!
//! The wind acts as a force and a moment from the wind relative to the moving hull, through the
//! usual drag model (Fossen §10.1, the coefficients' form of Isherwood 1972 reduced to its
//! leading terms): with the relative air velocity (a_x, a_y) in the body frame, its speed V and
//! its angle γ = atan2(a_y, a_x),
//! X = ½ρ_a·c_x·A_F·|a_x|·a_x, Y = ½ρ_a·c_y·A_L·|a_y|·a_y, N = ½ρ_a·c_n·A_L·L·V²·sin 2γ,
//! with A_F, A_L the frontal and lateral areas above water ([`Windage`]). c_n > 0 turns the bow
//! into the wind, as a hull whose superstructure is aft does.

use serde::{Deserialize, Serialize};

pub use skimmer_proto::sea::{Current, Environment, Wind};

/// Density of air at 15 °C, sea level [kg/m³].
pub const AIR_DENSITY_KG_M3: f64 = 1.225;

/// The hull's area above water and its drag coefficients; `Default` sizes them for the paper's
/// 6 m × 2 m skimmer with about 1 m of freeboard and superstructure (not in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Windage {
    /// frontal projected area A_F [m²]
    pub frontal_area_m2: f64,
    /// lateral projected area A_L [m²]
    pub lateral_area_m2: f64,
    /// surge drag coefficient c_x [-]
    pub c_x: f64,
    /// sway drag coefficient c_y [-]
    pub c_y: f64,
    /// yaw moment coefficient c_n [-] (× A_L × L)
    pub c_n: f64,
}

impl Default for Windage {
    fn default() -> Self {
        // Isherwood's (1972) range for small craft: c_x 0.5–0.9, c_y 0.7–1.0, c_n ≈ 0.1
        Self {
            frontal_area_m2: 2.0,
            lateral_area_m2: 6.0,
            c_x: 0.7,
            c_y: 0.9,
            c_n: 0.1,
        }
    }
}

impl Windage {
    /// Checks every field.
    pub fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        use crate::config::{finite, finite_positive_or_zero};
        finite_positive_or_zero(prefix, "frontal_area_m2", self.frontal_area_m2)?;
        finite_positive_or_zero(prefix, "lateral_area_m2", self.lateral_area_m2)?;
        finite_positive_or_zero(prefix, "c_x", self.c_x)?;
        finite_positive_or_zero(prefix, "c_y", self.c_y)?;
        finite(prefix, "c_n", self.c_n)
    }

    /// Body-frame force (surge, sway) [N] and yaw moment [N·m] on a hull of length `length_m`
    /// from the air moving at `(a_x, a_y)` relative to it, in the body frame [m/s].
    #[inline]
    pub fn force(&self, length_m: f64, a_x: f64, a_y: f64) -> (f64, f64, f64) {
        let q = 0.5 * AIR_DENSITY_KG_M3;
        let v2 = a_x * a_x + a_y * a_y;
        // sin 2γ = 2·sin γ·cos γ = 2·a_x·a_y / V²
        let sin2g = if v2 > 0.0 { 2.0 * a_x * a_y / v2 } else { 0.0 };
        (
            q * self.c_x * self.frontal_area_m2 * a_x.abs() * a_x,
            q * self.c_y * self.lateral_area_m2 * a_y.abs() * a_y,
            q * self.c_n * self.lateral_area_m2 * length_m * v2 * sin2g,
        )
    }
}

/// The gusts a robot feels: a first-order Gauss–Markov process on the wind speed, drawn from
/// its own seeded generator (splitmix64 and Box–Muller: no allocation, the same sequence on
/// every machine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gusts {
    state: u64,
    /// current deviation from the mean speed [m/s]
    pub deviation_mps: f64,
    /// the mean speed [m/s] and the unit vector the air moves along
    mean_mps: f64,
    to: [f64; 2],
    /// e^(−dt/τ) and σ·√(1 − e^(−2dt/τ)) of the step (0 without gusts)
    decay: f64,
    kick_mps: f64,
}

impl Gusts {
    /// Gusts for the robot with index `robot` under wind `w`, stepped every `dt_s`.
    pub fn new(w: &Wind, robot: u64, dt_s: f64) -> Gusts {
        let (decay, kick_mps) = if w.gust_std_mps > 0.0 {
            let a = (-dt_s / w.gust_tau_s).exp();
            (a, w.gust_std_mps * (1.0 - a * a).sqrt())
        } else {
            (0.0, 0.0)
        };
        Gusts {
            state: w.seed ^ robot.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            deviation_mps: 0.0,
            mean_mps: w.speed_mps,
            to: w.direction(),
            decay,
            kick_mps,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A standard normal draw.
    fn normal(&mut self) -> f64 {
        let u1 = ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let u2 = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Advances one step and returns the wind's velocity now [m/s, east and north].
    #[inline]
    pub fn step(&mut self) -> [f64; 2] {
        if self.kick_mps > 0.0 {
            self.deviation_mps = self.decay * self.deviation_mps + self.kick_mps * self.normal();
        }
        let speed = (self.mean_mps + self.deviation_mps).max(0.0);
        [speed * self.to[0], speed * self.to[1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_follow_the_field_s_conventions() {
        // a current to the east flows +x; a wind from the north blows −y
        let c = Current {
            speed_mps: 0.5,
            to_deg: 90.0,
            ..Current::default()
        };
        let v = c.velocity(0.0);
        assert!((v[0] - 0.5).abs() < 1e-12 && v[1].abs() < 1e-12, "{v:?}");
        let w = Wind {
            speed_mps: 6.0,
            from_deg: 0.0,
            ..Wind::default()
        };
        let v = w.mean_velocity();
        assert!(v[0].abs() < 1e-12 && (v[1] + 6.0).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn wind_on_the_beam_pushes_sideways_and_ahead_of_the_beam_turns_the_bow_into_it() {
        let h = Windage::default();
        // air moving to port (+y body): wind from starboard
        let (x, y, n) = h.force(6.0, 0.0, 10.0);
        assert!(x.abs() < 1e-12 && n.abs() < 1e-9);
        assert!((y - 0.5 * AIR_DENSITY_KG_M3 * 0.9 * 6.0 * 100.0).abs() < 1e-9);
        // from starboard ahead (air going aft and to port): the bow turns to starboard (ω < 0)
        let (x, _, n) = h.force(6.0, -7.0, 7.0);
        assert!(x < 0.0 && n < 0.0, "{x} {n}");
    }

    #[test]
    fn gusts_have_the_asked_spread_and_repeat_with_their_seed() {
        let w = Wind {
            speed_mps: 6.0,
            from_deg: 200.0,
            gust_std_mps: 1.5,
            gust_tau_s: 4.0,
            seed: 7,
        };
        let run = || {
            let mut g = Gusts::new(&w, 3, 0.05);
            let (mut s, mut s2, n) = (0.0, 0.0, 400_000);
            for _ in 0..n {
                g.step();
                s += g.deviation_mps;
                s2 += g.deviation_mps * g.deviation_mps;
            }
            let mean = s / n as f64;
            ((s2 / n as f64 - mean * mean).sqrt(), mean)
        };
        let (std, mean) = run();
        assert!(
            (std - 1.5).abs() < 0.1 && mean.abs() < 0.15,
            "σ {std} mean {mean}"
        );
        assert_eq!(run(), (std, mean));
    }

    #[test]
    fn out_of_range_values_are_refused_with_the_field_named() {
        let mut e = Environment::default();
        e.current.speed_mps = -0.1;
        let err = e.validate("environment").unwrap_err().to_string();
        assert!(err.starts_with("environment.current.speed_mps"), "{err}");
        let mut e = Environment::default();
        e.wind.gust_std_mps = 1.0;
        let err = e.validate("environment").unwrap_err().to_string();
        assert!(err.contains("gust_tau_s"), "{err}");
        assert!(Environment::default().validate("environment").is_ok());
    }
}
