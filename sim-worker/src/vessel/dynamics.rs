//! Equations of motion (paper eqs 1–8; Ashrafiuon et al. 2008 simplified surface vessel).

use super::VesselParams;
use serde::{Deserialize, Serialize};

/// The vessel's state: pose in the world frame and velocities in the body frame, through the
/// water (over ground when there is no current; see [`super::environment`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VesselState {
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading, counter-clockwise from +x [rad] (not wrapped: continuous over turns)
    pub theta: f64,
    /// surge velocity v_x [m/s]
    pub v_x: f64,
    /// sway velocity v_y [m/s]
    pub v_y: f64,
    /// yaw rate ω [rad/s]
    pub omega: f64,
}

/// Body-frame force and moment produced by the two thrusters (eqs 7–8), and the wind's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyForces {
    /// surge force f [N]
    pub surge_n: f64,
    /// sway force [N] (the thrusters have none: the wind's)
    pub sway_n: f64,
    /// yaw moment T [N·m]
    pub yaw_nm: f64,
}

impl BodyForces {
    /// f = f_R + f_L (eq 7); T = ½ (f_R − f_L) D (eq 8).
    #[inline]
    pub fn from_thrusts(left_n: f64, right_n: f64, shaft_distance_m: f64) -> Self {
        Self {
            surge_n: right_n + left_n,
            sway_n: 0.0,
            yaw_nm: 0.5 * (right_n - left_n) * shaft_distance_m,
        }
    }
}

/// sgn(v)·|v|^α, the damping law of eqs 4–6.
///
/// Computed as 2^(α·log₂|v|): within 1e-15 of `powf` and a third faster, which matters
/// because RK4 evaluates it twelve times per control step (see BENCHMARKS.md).
#[inline]
pub fn signed_pow(v: f64, alpha: f64) -> f64 {
    if v == 0.0 {
        0.0
    } else {
        (alpha * v.abs().log2()).exp2().copysign(v)
    }
}

/// Relative change |v − v₀|/|v₀| up to which [`PowNear`] uses its series.
pub const NEAR_R: f64 = 1e-2;

/// sgn(v)·|v|^α near a point v₀ where it is known exactly: by the binomial series
/// (1 + r)^α = 1 + αr + α(α−1)/2·r² + … to r⁵, r = (v − v₀)/v₀, when |r| ≤ [`NEAR_R`] and
/// 0 < α ≤ 3 (the paper's are 1.58–1.79); else exactly ([`signed_pow`]). The truncation is about
/// |α(α−1)…(α−5)/720|·r⁶ ≤ 0.0235·10⁻¹² = 2.4e-14 relative (tested against `powf`). RK4's later stages evaluate the damping a fraction
/// of a step away from the first, where this costs a fraction of the `exp2`/`log2` pair.
#[derive(Debug, Clone, Copy)]
pub struct PowNear {
    alpha: f64,
    v0: f64,
    inv_v0: f64,
    p0: f64,
    /// α, α(α−1)/2!, …, α(α−1)…(α−4)/5!; all 0 when the series is not used
    c: [f64; 5],
}

impl PowNear {
    /// Expands sgn(v)·|v|^α about `v0`.
    #[inline(always)]
    pub fn new(v0: f64, alpha: f64) -> Self {
        let p0 = signed_pow(v0, alpha);
        let usable = v0 != 0.0 && alpha > 0.0 && alpha <= 3.0;
        let mut c = [0.0; 5];
        if usable {
            c[0] = alpha;
            c[1] = c[0] * (alpha - 1.0) * 0.5;
            c[2] = c[1] * (alpha - 2.0) * (1.0 / 3.0);
            c[3] = c[2] * (alpha - 3.0) * 0.25;
            c[4] = c[3] * (alpha - 4.0) * 0.2;
        }
        Self {
            alpha,
            v0,
            inv_v0: if usable { 1.0 / v0 } else { f64::INFINITY },
            p0,
            c,
        }
    }

    /// The exact value at v₀.
    #[inline(always)]
    pub fn at_v0(&self) -> f64 {
        self.p0
    }

    /// sgn(v)·|v|^α.
    #[inline(always)]
    pub fn at(&self, v: f64) -> f64 {
        let r = (v - self.v0) * self.inv_v0;
        if r.abs() <= NEAR_R {
            let c = &self.c;
            self.p0 * (1.0 + r * (c[0] + r * (c[1] + r * (c[2] + r * (c[3] + r * c[4])))))
        } else {
            signed_pow(v, self.alpha)
        }
    }
}

/// The three damping laws' sgn(v)·|v|^α at a state: surge, sway, yaw (eqs 4–6).
pub type Damping = [f64; 3];

/// [`Damping`] computed exactly.
#[inline]
pub fn damping(p: &VesselParams, s: &VesselState) -> Damping {
    [
        signed_pow(s.v_x, p.alpha1),
        signed_pow(s.v_y, p.alpha2),
        signed_pow(s.omega, p.alpha3),
    ]
}

/// [`Damping`] near a state `s0`, by [`PowNear`].
#[derive(Debug, Clone, Copy)]
pub struct DampingNear([PowNear; 3]);

impl DampingNear {
    /// Expands the damping about `s0` (three exact powers).
    #[inline(always)]
    pub fn new(p: &VesselParams, s0: &VesselState) -> Self {
        Self([
            PowNear::new(s0.v_x, p.alpha1),
            PowNear::new(s0.v_y, p.alpha2),
            PowNear::new(s0.omega, p.alpha3),
        ])
    }

    /// The exact damping at `s0`.
    #[inline(always)]
    pub fn at_s0(&self) -> Damping {
        [self.0[0].at_v0(), self.0[1].at_v0(), self.0[2].at_v0()]
    }

    /// The damping at `s`.
    #[inline(always)]
    pub fn at(&self, s: &VesselState) -> Damping {
        [
            self.0[0].at(s.v_x),
            self.0[1].at(s.v_y),
            self.0[2].at(s.omega),
        ]
    }
}

/// Time derivative of the state under constant body forces:
/// kinematics (eqs 1–3) and dynamics (eqs 4–6).
#[inline]
pub fn derivative(p: &VesselParams, s: &VesselState, u: &BodyForces) -> VesselState {
    derivative_with_trig(p, s, u, s.theta.sin_cos())
}

/// [`derivative`] with (sin θ, cos θ) supplied by the caller, who may know them cheaper.
#[inline]
pub fn derivative_with_trig(
    p: &VesselParams,
    s: &VesselState,
    u: &BodyForces,
    trig: (f64, f64),
) -> VesselState {
    derivative_damped(p, s, u, trig, &damping(p, s))
}

/// [`derivative_with_trig`] with the damping terms `d` supplied by the caller.
#[inline]
pub fn derivative_damped(
    p: &VesselParams,
    s: &VesselState,
    u: &BodyForces,
    (sin, cos): (f64, f64),
    d: &Damping,
) -> VesselState {
    VesselState {
        x: s.v_x * cos - s.v_y * sin,
        y: s.v_x * sin + s.v_y * cos,
        theta: s.omega,
        v_x: (u.surge_n + p.m22_kg * s.v_y * s.omega - p.d1 * d[0]) / p.m11_kg,
        v_y: (u.sway_n - p.m11_kg * s.v_x * s.omega - p.d2 * d[1]) / p.m22_kg,
        omega: (u.yaw_nm - (p.m22_kg - p.m11_kg) * s.v_x * s.v_y - p.d3 * d[2]) / p.m33_kg_m2,
    }
}

impl VesselState {
    /// A vessel at rest at a pose.
    pub fn at_rest(x: f64, y: f64, theta: f64) -> Self {
        Self {
            x,
            y,
            theta,
            ..Self::default()
        }
    }

    /// `self + k·d`, used by the integrator.
    #[inline]
    pub(crate) fn add_scaled(&self, d: &Self, k: f64) -> Self {
        Self {
            x: self.x + k * d.x,
            y: self.y + k * d.y,
            theta: self.theta + k * d.theta,
            v_x: self.v_x + k * d.v_x,
            v_y: self.v_y + k * d.v_y,
            omega: self.omega + k * d.omega,
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        [self.x, self.y, self.theta, self.v_x, self.v_y, self.omega]
            .iter()
            .all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forces_from_thrusts() {
        let f = BodyForces::from_thrusts(1000.0, 3000.0, 2.0);
        assert_eq!(f.surge_n, 4000.0);
        assert_eq!(f.yaw_nm, 2000.0); // ½·(3000−1000)·2
    }

    #[test]
    fn signed_pow_is_odd() {
        assert_eq!(signed_pow(0.0, 1.68), 0.0);
        for v in [1e-9f64, 1e-3, 0.37, 1.0, 2.0, 6.5, 40.0] {
            for a in [1.58, 1.68, 1.79] {
                let exact = v.powf(a);
                assert!(
                    ((signed_pow(v, a) - exact) / exact).abs() < 1e-14,
                    "{v}^{a}"
                );
            }
        }
        assert_eq!(signed_pow(-2.0, 1.68), -signed_pow(2.0, 1.68));
    }

    proptest::proptest! {
        #[test]
        fn pow_near_matches_powf(v0 in proptest::prop_oneof![-50.0f64..-1e-9, 1e-9f64..50.0],
                                 r in -2.0 * NEAR_R..2.0 * NEAR_R,
                                 alpha in 0.05f64..8.0) {
            let v = v0 * (1.0 + r);
            let exact = v.abs().powf(alpha).copysign(v);
            let near = PowNear::new(v0, alpha).at(v);
            proptest::prop_assert!(((near - exact) / exact).abs() < 3e-14,
                "v0 {v0} r {r} α {alpha}: {near} vs {exact}");
        }
    }

    #[test]
    fn pow_near_at_and_through_zero() {
        // from v0 = 0 (r infinite) and across a sign change (|r| > 1): exact
        assert_eq!(PowNear::new(0.0, 1.79).at(0.3), signed_pow(0.3, 1.79));
        assert_eq!(PowNear::new(0.1, 1.79).at(-0.1), signed_pow(-0.1, 1.79));
        assert_eq!(PowNear::new(0.1, 1.79).at(0.0), 0.0);
        assert_eq!(PowNear::new(0.0, 1.79).at(0.0), 0.0);
        assert_eq!(PowNear::new(-0.4, 1.79).at_v0(), signed_pow(-0.4, 1.79));
    }

    #[test]
    fn derivative_hand_worked() {
        let p = VesselParams::default();
        // heading 90°, surging at 1 m/s, no sway, turning at 0.1 rad/s, 1 kN forward, no moment.
        let s = VesselState {
            x: 0.0,
            y: 0.0,
            theta: std::f64::consts::FRAC_PI_2,
            v_x: 1.0,
            v_y: 0.0,
            omega: 0.1,
        };
        let d = derivative(
            &p,
            &s,
            &BodyForces {
                surge_n: 1000.0,
                sway_n: 0.0,
                yaw_nm: 0.0,
            },
        );
        assert!(d.x.abs() < 1e-12); // cos 90° · 1
        assert!((d.y - 1.0).abs() < 1e-12);
        assert_eq!(d.theta, 0.1);
        // (1000 + 0 − 971.43·1) / 210
        assert!((d.v_x - 28.57 / 210.0).abs() < 1e-12);
        // (−210·1·0.1 − 0) / 2620
        assert!((d.v_y + 21.0 / 2620.0).abs() < 1e-12);
        // (0 − 0 − 21.23·0.1^1.58) / 7940
        assert!((d.omega + 21.23 * 0.1f64.powf(1.58) / 7940.0).abs() < 1e-15);
    }

    #[test]
    fn terminal_surge_speed_matches_damping_law() {
        // At full thrust on both sides (20 kN) the drag balances at v = (20000/971.43)^(1/1.68).
        let p = VesselParams::default();
        let v = (20_000.0f64 / p.d1).powf(1.0 / p.alpha1);
        let s = VesselState {
            v_x: v,
            ..Default::default()
        };
        let d = derivative(
            &p,
            &s,
            &BodyForces {
                surge_n: 20_000.0,
                sway_n: 0.0,
                yaw_nm: 0.0,
            },
        );
        assert!(d.v_x.abs() < 1e-9, "{}", d.v_x);
        assert!((v - 6.05).abs() < 0.01, "{v}");
    }
}
