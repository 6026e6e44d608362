//! Error distributor (eq 10) and the two anti-windup PI controllers (eqs 11–12).
//!
//! ## The error normalisation (SPEC §3)
//! The paper does not give the unit of the speed error fed to the PI. Taken in m/s with
//! K_p = 1.5, a 1 m/s step gives each side e = 0.5 m/s and u = 0.75 % — inside the thrusters'
//! 5 % dead zone — so the vessel would take seconds to move, not the 0.2 s the paper reports.
//! We therefore scale the error by a constant gain before the PI:
//! `e [%] = error_gain_pct_per_mps · (v_side_ref − v_side) [m/s]`. A gain of 100 %/(m/s) —
//! the error expressed in cm/s, or in percent of the 1 m/s reference step — is the value the
//! `sim-worker experiment step-gain-sweep` command shows to satisfy the paper's claim; see the
//! README for the sweep.

use serde::{Deserialize, Serialize};

/// Gains of one PI controller; `Default` is the paper's (§4.2), the same for both sides.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PiGains {
    /// proportional gain K_p [% per %] (eq 11)
    pub kp: f64,
    /// integral gain K_i [1/s] (eq 12)
    pub ki_per_s: f64,
    /// back-calculation anti-windup gain K_aw [1/s] (eq 12)
    pub kaw_per_s: f64,
}

impl Default for PiGains {
    fn default() -> Self {
        Self {
            kp: 1.5,
            ki_per_s: 3.0,
            kaw_per_s: 2.0,
        }
    }
}

/// Parameters of the speed controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedControlParams {
    /// gains of both PI controllers
    pub gains: PiGains,
    /// normalisation of the side-speed error before the PI [% per m/s] (SPEC §3); see the
    /// module documentation for why it exists and how its value was found.
    pub error_gain_pct_per_mps: f64,
    /// controller output limit [%]: u = sat(ξ) ∈ [−limit, limit]
    pub output_limit_pct: f64,
}

impl Default for SpeedControlParams {
    fn default() -> Self {
        Self {
            gains: PiGains::default(),
            error_gain_pct_per_mps: 400.0,
            output_limit_pct: 100.0,
        }
    }
}

impl SpeedControlParams {
    /// Checks every field; `prefix` names the object in the error.
    pub fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        use crate::config::{finite_positive, finite_positive_or_zero};
        let g = format!("{prefix}.gains");
        finite_positive_or_zero(&g, "kp", self.gains.kp)?;
        finite_positive_or_zero(&g, "ki_per_s", self.gains.ki_per_s)?;
        finite_positive_or_zero(&g, "kaw_per_s", self.gains.kaw_per_s)?;
        finite_positive(
            prefix,
            "error_gain_pct_per_mps",
            self.error_gain_pct_per_mps,
        )?;
        finite_positive(prefix, "output_limit_pct", self.output_limit_pct)
    }
}

/// Left and right "wheel" speeds of eq 10 [m/s].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSpeeds {
    /// left side [m/s]
    pub left_mps: f64,
    /// right side [m/s]
    pub right_mps: f64,
}

impl WheelSpeeds {
    /// Eq 10: v_L = ½ v − ω/D, v_R = ½ v + ω/D. The paper uses the same map for the references
    /// and for the measured (v_x, ω), so the PI errors are consistent whatever its scaling.
    #[inline]
    pub fn from_twist(v_mps: f64, omega_rad_s: f64, shaft_distance_m: f64) -> Self {
        let turn = omega_rad_s / shaft_distance_m;
        Self {
            left_mps: 0.5 * v_mps - turn,
            right_mps: 0.5 * v_mps + turn,
        }
    }
}

/// A PI controller with output saturation and back-calculation anti-windup (eqs 11–12):
/// ξ = K_p e + I, u = sat(ξ), dI/dt = K_i e + K_aw (sat(ξ) − ξ), integrated with forward Euler
/// at the control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AntiWindupPi {
    /// integral state I [%]
    integral_pct: f64,
}

impl AntiWindupPi {
    /// One controller update with error `e_pct` [%] over `dt_s`; returns u = sat(ξ) [%].
    #[inline]
    pub fn step(&mut self, gains: &PiGains, limit_pct: f64, e_pct: f64, dt_s: f64) -> f64 {
        let xi = gains.kp * e_pct + self.integral_pct;
        let u = xi.clamp(-limit_pct, limit_pct);
        self.integral_pct += dt_s * (gains.ki_per_s * e_pct + gains.kaw_per_s * (u - xi));
        u
    }

    /// The integral state I [%].
    pub fn integral_pct(&self) -> f64 {
        self.integral_pct
    }

    /// Forgets the integral.
    pub fn reset(&mut self) {
        self.integral_pct = 0.0;
    }
}

/// Both sides: error distributor (eq 10) and two anti-windup PIs. Output: thruster inputs [%].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedController {
    params: SpeedControlParams,
    shaft_distance_m: f64,
    left: AntiWindupPi,
    right: AntiWindupPi,
}

impl SpeedController {
    /// A controller for a vessel whose shafts are `shaft_distance_m` apart (D of eq 10).
    pub fn new(params: SpeedControlParams, shaft_distance_m: f64) -> Self {
        Self {
            params,
            shaft_distance_m,
            left: AntiWindupPi::default(),
            right: AntiWindupPi::default(),
        }
    }

    /// One update from references (v_ref [m/s], ω_ref [rad/s]) and measured surge v_x [m/s] and
    /// yaw rate ω [rad/s]; returns (u_left, u_right) [%].
    #[inline]
    pub fn step(
        &mut self,
        v_ref_mps: f64,
        omega_ref_rad_s: f64,
        v_x_mps: f64,
        omega_rad_s: f64,
        dt_s: f64,
    ) -> (f64, f64) {
        let reference = WheelSpeeds::from_twist(v_ref_mps, omega_ref_rad_s, self.shaft_distance_m);
        let measured = WheelSpeeds::from_twist(v_x_mps, omega_rad_s, self.shaft_distance_m);
        let g = self.params.error_gain_pct_per_mps;
        let lim = self.params.output_limit_pct;
        let u_l = self.left.step(
            &self.params.gains,
            lim,
            g * (reference.left_mps - measured.left_mps),
            dt_s,
        );
        let u_r = self.right.step(
            &self.params.gains,
            lim,
            g * (reference.right_mps - measured.right_mps),
            dt_s,
        );
        (u_l, u_r)
    }

    /// Forgets both integrals.
    pub fn reset(&mut self) {
        self.left.reset();
        self.right.reset();
    }

    /// The parameters it runs with.
    pub fn params(&self) -> &SpeedControlParams {
        &self.params
    }

    /// Integral states (left, right) [%].
    pub fn integrals_pct(&self) -> (f64, f64) {
        (self.left.integral_pct(), self.right.integral_pct())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn distributor_hand_worked() {
        let w = WheelSpeeds::from_twist(2.0, 0.5, 2.0);
        assert_eq!(w.left_mps, 0.75); // ½·2 − 0.5/2
        assert_eq!(w.right_mps, 1.25);
    }

    #[test]
    fn pi_hand_worked() {
        let g = PiGains::default();
        let mut pi = AntiWindupPi::default();
        // ξ = 1.5·10 + 0 = 15, unsaturated; I += 0.005·3·10 = 0.15
        assert_eq!(pi.step(&g, 100.0, 10.0, 0.005), 15.0);
        assert!((pi.integral_pct() - 0.15).abs() < 1e-12);
        // ξ = 1.5·100 + 0.15 = 150.15 → u = 100; I += 0.005·(300 + 2·(100 − 150.15))
        assert_eq!(pi.step(&g, 100.0, 100.0, 0.005), 100.0);
        assert!((pi.integral_pct() - (0.15 + 0.005 * (300.0 - 100.3))).abs() < 1e-12);
    }

    proptest! {
        /// The output never leaves the limit, and under a sustained saturating error the
        /// integral settles where K_i e + K_aw (sat − ξ) = 0 instead of growing without bound.
        #[test]
        fn output_bounded_integral_bounded(errors in prop::collection::vec(-500.0f64..500.0, 1..400),
                                           hold in -500.0f64..500.0) {
            let g = PiGains::default();
            let mut pi = AntiWindupPi::default();
            for e in errors {
                let u = pi.step(&g, 100.0, e, 0.005);
                prop_assert!((-100.0..=100.0).contains(&u));
            }
            for _ in 0..20_000 {
                let u = pi.step(&g, 100.0, hold, 0.005);
                prop_assert!((-100.0..=100.0).contains(&u));
            }
            // fixed point with saturation: I* = sat − K_p e + K_i e / K_aw (bounded by the errors)
            let bound = 100.0 + (g.kp + g.ki_per_s / g.kaw_per_s) * 500.0 + 1.0;
            prop_assert!(pi.integral_pct().abs() <= bound, "I = {}", pi.integral_pct());
        }
    }
}
