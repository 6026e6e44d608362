//! Advancing the vessel by one control period.
//!
//! Classical fourth-order Runge–Kutta with the thrust held constant over the step (the
//! controller's zero-order hold). Why RK4 at 5 ms: the fastest mode is surge damping,
//! λ = d1·α1·|v_x|^(α1−1)/m11 ≈ 26 s⁻¹ at the top speed of 6 m/s, so λ·dt ≈ 0.13 — far inside
//! RK4's stability region (|λ·dt| < 2.78) and in the range where its fourth-order error is
//! negligible. The test below measures it against RK4 at a 50 µs step: sub-millimetre over a
//! whole manoeuvre, where explicit Euler at 5 ms is off by centimetres.

use super::dynamics::{DampingNear, derivative_damped};
use super::{BodyForces, VesselParams, VesselState};

/// (sin(θ+δ), cos(θ+δ)) from (sin θ, cos θ) by the angle-addition formulas, with sin δ and
/// cos δ from their Taylor series when |δ| is small (the heading moves by |ω|·dt/2 ≲ 0.01 rad
/// between RK4 stages; the series' remainder is then below 1e-20). Saves three `sin_cos` per
/// step; falls back to `sin_cos` for large δ.
#[inline]
fn rotate(sin: f64, cos: f64, delta: f64) -> (f64, f64) {
    let (sd, cd) = if delta.abs() > 0.05 {
        delta.sin_cos()
    } else {
        // sin δ = δ (1 − δ²/6 (1 − δ²/20 (1 − δ²/42))), cos δ = 1 − δ²/2 (1 − δ²/12 (1 − δ²/30 (1 − δ²/56)))
        let d2 = delta * delta;
        (
            delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0))),
            1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0))),
        )
    };
    (sin * cd + cos * sd, cos * cd - sin * sd)
}

/// One RK4 step of `dt_s` seconds.
#[inline]
pub fn rk4_step(p: &VesselParams, s: &VesselState, u: &BodyForces, dt_s: f64) -> VesselState {
    rk4_step_with_trig(p, s, u, dt_s, s.theta.sin_cos())
}

/// [`rk4_step`] with (sin θ, cos θ) of the start state supplied by a caller that has them.
#[inline]
pub fn rk4_step_with_trig(
    p: &VesselParams,
    s: &VesselState,
    u: &BodyForces,
    dt_s: f64,
    (sin0, cos0): (f64, f64),
) -> VesselState {
    let h = 0.5 * dt_s;
    // the damping exactly at the step's start; the later stages, a fraction of a step away,
    // from it by series where that is as exact (`PowNear`, < 2.4e-14 relative)
    let near = DampingNear::new(p, s);
    let k1 = derivative_damped(p, s, u, (sin0, cos0), &near.at_s0());
    let s2 = s.add_scaled(&k1, h);
    let k2 = derivative_damped(p, &s2, u, rotate(sin0, cos0, h * k1.theta), &near.at(&s2));
    let s3 = s.add_scaled(&k2, h);
    let k3 = derivative_damped(p, &s3, u, rotate(sin0, cos0, h * k2.theta), &near.at(&s3));
    let s4 = s.add_scaled(&k3, dt_s);
    let k4 = derivative_damped(
        p,
        &s4,
        u,
        rotate(sin0, cos0, dt_s * k3.theta),
        &near.at(&s4),
    );
    let sixth = dt_s / 6.0;
    VesselState {
        x: s.x + sixth * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x),
        y: s.y + sixth * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y),
        theta: s.theta + sixth * (k1.theta + 2.0 * k2.theta + 2.0 * k3.theta + k4.theta),
        v_x: s.v_x + sixth * (k1.v_x + 2.0 * k2.v_x + 2.0 * k3.v_x + k4.v_x),
        v_y: s.v_y + sixth * (k1.v_y + 2.0 * k2.v_y + 2.0 * k3.v_y + k4.v_y),
        omega: s.omega + sixth * (k1.omega + 2.0 * k2.omega + 2.0 * k3.omega + k4.omega),
    }
}

/// One explicit-Euler step; kept only to show, in tests, why RK4 is used.
#[cfg(test)]
fn euler_step(p: &VesselParams, s: &VesselState, u: &BodyForces, dt_s: f64) -> VesselState {
    s.add_scaled(&super::dynamics::derivative(p, s, u), dt_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_matches_sin_cos() {
        for th in [-3.0, -0.4, 0.0, 1.0, 2.9] {
            for d in [-0.2, -0.05, -0.01, -1e-4, 0.0, 1e-4, 0.01, 0.049, 0.05, 0.3] {
                let (s, c) = rotate(f64::sin(th), f64::cos(th), d);
                let (se, ce) = (th + d).sin_cos();
                assert!(
                    (s - se).abs() < 1e-15 && (c - ce).abs() < 1e-15,
                    "θ {th} δ {d}"
                );
            }
        }
    }

    /// A turning manoeuvre with piecewise-constant forces: 4 s forward, 4 s hard turn.
    fn manoeuvre(
        step: impl Fn(&VesselState, &BodyForces, f64) -> VesselState,
        dt: f64,
    ) -> VesselState {
        let mut s = VesselState::default();
        let n = (8.0 / dt).round() as usize;
        for i in 0..n {
            let t = i as f64 * dt;
            let u = if t < 4.0 {
                BodyForces::from_thrusts(3000.0, 3000.0, 2.0)
            } else {
                BodyForces::from_thrusts(1000.0, 4000.0, 2.0)
            };
            s = step(&s, &u, dt);
        }
        s
    }

    #[test]
    fn rk4_at_5ms_matches_fine_reference() {
        let p = VesselParams::default();
        let reference = manoeuvre(|s, u, dt| rk4_step(&p, s, u, dt), 5e-5);
        let rk4 = manoeuvre(|s, u, dt| rk4_step(&p, s, u, dt), 5e-3);
        let euler = manoeuvre(|s, u, dt| euler_step(&p, s, u, dt), 5e-3);
        let err =
            |a: &VesselState| ((a.x - reference.x).powi(2) + (a.y - reference.y).powi(2)).sqrt();
        assert!(err(&rk4) < 1e-3, "rk4 position error {} m", err(&rk4));
        assert!(
            err(&euler) > 10.0 * err(&rk4),
            "euler {} vs rk4 {}",
            err(&euler),
            err(&rk4)
        );
    }
}
