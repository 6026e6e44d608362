//! Pure pursuit: the original algorithm and the improved one (paper §3.1–3.3, eqs 13–23).

use super::conic;
use serde::{Deserialize, Serialize};

/// Which pure pursuit to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// adaptive look-ahead and velocity profile (eqs 18–22)
    #[default]
    Improved,
    /// fixed look-ahead `l_d_m`, constant speed reference `v_d_mps` (the paper's baseline, §4.3)
    Original,
}

/// What the pursuit steers: the paper's heading, or the course over ground.
///
/// In a cross current the paper's law (the look-ahead angle measured from the heading) settles
/// off the lane, on the side the water pushes it to: 1.1 m in 0.3 m/s across a 2 m/s lane, and
/// at 0.4 m/s it passes its waypoint too far off to enter the arrival circle. Measuring the
/// angle from the course over ground instead (the ground velocity's direction, which a GNSS
/// receiver gives, as ArduPilot's L1 controller does) makes the boat crab: it holds its ground
/// track on the line to the look-ahead point, so the lane is held whatever the current, with
/// nothing to wind up. The robot steers the ground velocity it expects at the commanded speed
/// (its estimate of the current across its heading added), so that slowing down for a waypoint
/// or a turn into the current is steered for before the water shows it. Below
/// [`COURSE_MIN_MPS`] over ground the course is unknown and the heading is used, blended in over
/// as much again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// the paper's: the look-ahead angle from the heading (eqs 16–17)
    #[default]
    Paper,
    /// the look-ahead angle from the course over ground (the fleet's default)
    Course,
}

impl Law {
    /// Whether this is the paper's law.
    pub fn is_paper(&self) -> bool {
        *self == Law::Paper
    }

    /// Name as in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Law::Paper => "paper",
            Law::Course => "course",
        }
    }
}

/// Ground speed below which the course over ground is not trusted [m/s] (see [`Law::Course`]).
pub const COURSE_MIN_MPS: f64 = 0.2;

/// Guidance parameters; `Default` is the paper's §4.3–4.5 setting (v_d = 2 m/s, l_max = 8 m,
/// l_min = 1.5 m, ε = 0) and its law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuidanceParams {
    /// which algorithm
    pub algorithm: Algorithm,
    /// desired (cruise) speed v_d [m/s] (eq 21)
    pub v_d_mps: f64,
    /// minimum look-ahead l_min [m] (eqs 19–20); also the arrival distance (eq 23)
    pub l_min_m: f64,
    /// maximum look-ahead l_max [m] (eqs 19–21)
    pub l_max_m: f64,
    /// margin ε before W_k [m] (eq 20)
    pub epsilon_m: f64,
    /// fixed look-ahead l_d [m] of the original algorithm
    pub l_d_m: f64,
    /// what the look-ahead angle is measured from (left out of the JSON when it is the
    /// paper's, so that the paper's experiments print what they printed before it existed)
    #[serde(skip_serializing_if = "Law::is_paper")]
    pub law: Law,
}

impl Default for GuidanceParams {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::Improved,
            v_d_mps: 2.0,
            l_min_m: 1.5,
            l_max_m: 8.0,
            epsilon_m: 0.0,
            l_d_m: 1.5,
            law: Law::Paper,
        }
    }
}

impl GuidanceParams {
    /// Checks every field; `prefix` names the object in the error.
    pub fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        use crate::config::{finite_positive, finite_positive_or_zero};
        finite_positive(prefix, "v_d_mps", self.v_d_mps)?;
        // l_min = 0 would give l_d = 0 at W_{k-1}: no speed reference and a division by zero.
        finite_positive(prefix, "l_min_m", self.l_min_m)?;
        finite_positive(prefix, "l_max_m", self.l_max_m)?;
        finite_positive_or_zero(prefix, "epsilon_m", self.epsilon_m)?;
        finite_positive(prefix, "l_d_m", self.l_d_m)?;
        if self.l_min_m > self.l_max_m {
            return Err(crate::ConfigError::invalid(
                prefix,
                "l_min_m",
                format!(
                    "must not exceed l_max_m ({} > {})",
                    self.l_min_m, self.l_max_m
                ),
            ));
        }
        Ok(())
    }
}

/// What the guidance asks of the speed controller in one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GuidanceOutput {
    /// look-ahead distance l_d [m] (eq 18, or the fixed one)
    pub l_d_m: f64,
    /// surge speed reference v_ref [m/s] (eq 21)
    pub v_ref_mps: f64,
    /// yaw-rate reference ω_ref [rad/s] (eqs 17, 22)
    pub omega_ref_rad_s: f64,
    /// the look-ahead point p_l in the world frame [m]
    pub lookahead: [f64; 2],
    /// false when the look-ahead circle misses the path line and the foot of the
    /// perpendicular is pursued instead
    pub on_path: bool,
    /// eq 23: W_k lies inside the look-ahead circle, or the robot has crossed the line through
    /// W_k perpendicular to the segment (so that no robot sails on past a waypoint it missed)
    pub arrived: bool,
}

/// Pure-pursuit guidance; stateless between steps (the robot keeps the waypoint index).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PurePursuit {
    params: GuidanceParams,
}

impl PurePursuit {
    /// Guidance with these parameters (validated by the caller's configuration).
    pub fn new(params: GuidanceParams) -> Self {
        Self { params }
    }

    /// The parameters.
    pub fn params(&self) -> &GuidanceParams {
        &self.params
    }

    /// (sin, cos) of the direction the look-ahead angle is measured from: the heading's
    /// `heading_trig` for [`Law::Paper`]; for [`Law::Course`], that of the ground velocity
    /// `v_ground` [m/s, world frame] (the robot gives the one it expects), blended with the
    /// heading's between [`COURSE_MIN_MPS`] and twice that.
    #[inline]
    pub fn reference_direction(&self, heading_trig: (f64, f64), v_ground: [f64; 2]) -> (f64, f64) {
        if self.params.law == Law::Paper {
            return heading_trig;
        }
        let speed2 = v_ground[0] * v_ground[0] + v_ground[1] * v_ground[1];
        if speed2 <= COURSE_MIN_MPS * COURSE_MIN_MPS {
            return heading_trig;
        }
        let speed = speed2.sqrt();
        if speed >= 2.0 * COURSE_MIN_MPS {
            // the common case: the course alone, one division
            let inv = 1.0 / speed;
            return (v_ground[1] * inv, v_ground[0] * inv);
        }
        let w = (speed - COURSE_MIN_MPS) / COURSE_MIN_MPS;
        let (hs, hc) = heading_trig;
        let (s, c) = (
            w * v_ground[1] / speed + (1.0 - w) * hs,
            w * v_ground[0] / speed + (1.0 - w) * hc,
        );
        let n = (s * s + c * c).sqrt();
        if n > 1e-9 {
            (s / n, c / n)
        } else {
            heading_trig
        }
    }

    /// The adaptive look-ahead of eqs 18–20 for distances `d_a` to W_{k−1} and `d_b` to W_k [m].
    #[inline]
    pub fn adaptive_lookahead_m(&self, d_a_m: f64, d_b_m: f64) -> f64 {
        let p = &self.params;
        let l_a = d_a_m.min(p.l_max_m).max(p.l_min_m);
        let l_b = (d_b_m - p.epsilon_m).min(p.l_max_m).max(p.l_min_m);
        l_a.min(l_b)
    }

    /// One guidance step for the robot at (x, y, θ) with measured surge `v_x_mps`, on the
    /// segment `w_prev` → `w_k`.
    ///
    /// The look-ahead point is the intersection of the look-ahead circle Q_R with the segment's
    /// line that lies further along W_{k−1} → W_k. When the circle misses the line (the robot is
    /// more than l_d from it) the robot pursues the foot of the perpendicular instead: the limit
    /// of the tangent case, so the command is continuous as the robot comes within l_d, and
    /// the robot heads straight for the line. A zero-length segment pursues W_k itself.
    #[inline]
    pub fn step(
        &self,
        pose: (f64, f64, f64),
        v_x_mps: f64,
        w_prev: [f64; 2],
        w_k: [f64; 2],
    ) -> GuidanceOutput {
        self.step_with_trig(pose, pose.2.sin_cos(), v_x_mps, w_prev, w_k)
    }

    /// [`PurePursuit::step`] with (sin θ, cos θ) supplied by a caller that has them; for
    /// [`Law::Course`], those of the direction the angle is measured from
    /// ([`PurePursuit::reference_direction`]).
    #[inline]
    pub fn step_with_trig(
        &self,
        pose: (f64, f64, f64),
        (sin, cos): (f64, f64),
        v_x_mps: f64,
        w_prev: [f64; 2],
        w_k: [f64; 2],
    ) -> GuidanceOutput {
        let (x, y, _) = pose;
        let p = &self.params;
        let l_d = match p.algorithm {
            Algorithm::Improved => {
                self.adaptive_lookahead_m(distance(w_prev, x, y), distance(w_k, x, y))
            }
            Algorithm::Original => p.l_d_m,
        };
        let q_r = conic::circle(x, y, l_d);
        let wk = conic::point(w_k[0], w_k[1]);
        let seg = [w_k[0] - w_prev[0], w_k[1] - w_prev[1]];
        let seg_len2 = seg[0] * seg[0] + seg[1] * seg[1];
        // eq 23, or past W_k along the segment (ArduPilot Rover's rule); in still water eq 23
        // always comes first, so the paper's runs are unchanged
        let passed = seg_len2 > 0.0 && (x - w_k[0]) * seg[0] + (y - w_k[1]) * seg[1] >= 0.0;
        let arrived = conic::is_inside(&q_r, &wk, l_d) || passed;

        let (lookahead, on_path) = if seg_len2 == 0.0 {
            (w_k, false)
        } else {
            let line = conic::line_through(&conic::point(w_prev[0], w_prev[1]), &wk);
            match conic::intersect_line_conic(&line, &q_r) {
                Some((p1, p2)) => {
                    let ahead = |q: [f64; 2]| (q[0] - x) * seg[0] + (q[1] - y) * seg[1];
                    (if ahead(p2) >= ahead(p1) { p2 } else { p1 }, true)
                }
                None => {
                    let s = ((x - w_prev[0]) * seg[0] + (y - w_prev[1]) * seg[1]) / seg_len2;
                    ([w_prev[0] + s * seg[0], w_prev[1] + s * seg[1]], false)
                }
            }
        };

        // the look-ahead point in the body frame (x_d, y_d); only y_d is needed (eq 16)
        let (dx, dy) = (lookahead[0] - x, lookahead[1] - y);
        let y_d = -sin * dx + cos * dy;
        let dist2 = dx * dx + dy * dy;
        let curvature = if dist2 > 0.0 { 2.0 * y_d / dist2 } else { 0.0 };

        let (v_ref, omega_ref) = match p.algorithm {
            // eq 21 and eq 22
            Algorithm::Improved => {
                let v_ref = p.v_d_mps * l_d / p.l_max_m;
                (v_ref, curvature * v_ref)
            }
            // §3.1: ω_ref from eq 17 with the robot's current surge speed
            Algorithm::Original => (p.v_d_mps, curvature * v_x_mps),
        };
        GuidanceOutput {
            l_d_m: l_d,
            v_ref_mps: v_ref,
            omega_ref_rad_s: omega_ref,
            lookahead,
            on_path,
            arrived,
        }
    }
}

/// |w − (x, y)| [m]; a plain square root: these distances cannot overflow, and `hypot`'s
/// care for that costs 5 % of a control step.
#[inline]
fn distance(w: [f64; 2], x: f64, y: f64) -> f64 {
    let (dx, dy) = (w[0] - x, w[1] - y);
    (dx * dx + dy * dy).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    fn improved(l_min: f64) -> PurePursuit {
        PurePursuit::new(GuidanceParams {
            l_min_m: l_min,
            ..GuidanceParams::default()
        })
    }

    #[test]
    fn adaptive_lookahead_hand_worked() {
        let pp = improved(1.5);
        assert_eq!(pp.adaptive_lookahead_m(0.0, 20.0), 1.5); // at W_{k-1}: l_min
        assert_eq!(pp.adaptive_lookahead_m(3.0, 17.0), 3.0); // accelerating: d_a
        assert_eq!(pp.adaptive_lookahead_m(10.0, 10.0), 8.0); // cruising: l_max
        assert_eq!(pp.adaptive_lookahead_m(17.0, 3.0), 3.0); // decelerating: d_b
        assert_eq!(pp.adaptive_lookahead_m(19.5, 0.5), 1.5); // near W_k: l_min
        let eps = PurePursuit::new(GuidanceParams {
            epsilon_m: 1.0,
            ..GuidanceParams::default()
        });
        assert_eq!(eps.adaptive_lookahead_m(17.0, 4.0), 3.0); // d_b − ε
    }

    #[test]
    fn improved_on_the_line_hand_worked() {
        // robot at the origin heading +x on the segment (−10,0)→(30,0): l_d = 8, p_l = (8, 0)
        let out = improved(1.5).step((0.0, 0.0, 0.0), 2.0, [-10.0, 0.0], [30.0, 0.0]);
        assert_eq!(out.l_d_m, 8.0);
        assert!((out.lookahead[0] - 8.0).abs() < 1e-12 && out.lookahead[1].abs() < 1e-12);
        assert_eq!(out.v_ref_mps, 2.0);
        assert!(out.omega_ref_rad_s.abs() < 1e-12);
        assert!(out.on_path && !out.arrived);
    }

    #[test]
    fn improved_off_the_line_hand_worked() {
        // robot 1 m below the line y = 0, heading +x, l_d = 8: p_l = (√63, 0), y_d = 1,
        // v_ref = 2, ω_ref = 2·1·2/64 (turn left, towards the line)
        let out = improved(1.5).step((0.0, -1.0, 0.0), 2.0, [-10.0, 0.0], [30.0, 0.0]);
        assert!((out.lookahead[0] - 63f64.sqrt()).abs() < 1e-9);
        assert!((out.omega_ref_rad_s - 4.0 / 64.0).abs() < 1e-12);
    }

    #[test]
    fn velocity_profile_near_waypoint() {
        // 1 m short of W_k (inside l_min): l_d = l_min, v_ref = 2·1.5/8 = 0.375 m/s, arrived
        let out = improved(1.5).step((19.0, 0.0, 0.0), 0.4, [0.0, 0.0], [20.0, 0.0]);
        assert_eq!(out.l_d_m, 1.5);
        assert_eq!(out.v_ref_mps, 0.375);
        assert!(out.arrived);
        // exactly l_min away: not yet (eq 23 is strict)
        let out = improved(1.5).step((18.5, 0.0, 0.0), 0.4, [0.0, 0.0], [20.0, 0.0]);
        assert!(!out.arrived);
    }

    #[test]
    fn no_intersection_pursues_the_foot_of_the_perpendicular() {
        // 20 m left of the line x = 0 (heading +y), l_d = l_max = 8 < 20
        let out = improved(1.5).step((-20.0, 10.0, FRAC_PI_2), 2.0, [0.0, 0.0], [0.0, 40.0]);
        assert!(!out.on_path);
        assert!((out.lookahead[0]).abs() < 1e-12 && (out.lookahead[1] - 10.0).abs() < 1e-12);
        // the foot is straight to the right: y_d = −20, ω_ref = 2·(−20)·2/400 = −0.2 rad/s
        assert!((out.omega_ref_rad_s + 0.2).abs() < 1e-12);
        assert_eq!(out.v_ref_mps, 2.0);
    }

    #[test]
    fn original_uses_fixed_lookahead_and_measured_speed() {
        let pp = PurePursuit::new(GuidanceParams {
            algorithm: Algorithm::Original,
            l_d_m: 2.0,
            ..GuidanceParams::default()
        });
        let out = pp.step((0.0, -1.0, 0.0), 1.5, [-10.0, 0.0], [30.0, 0.0]);
        assert_eq!(out.l_d_m, 2.0);
        assert_eq!(out.v_ref_mps, 2.0);
        // p_l = (√3, 0), y_d = 1, ω = 2·1·1.5/4
        assert!((out.omega_ref_rad_s - 0.75).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = GuidanceParams {
            l_min_m: -1.0,
            ..GuidanceParams::default()
        };
        assert_eq!(
            bad.validate("guidance").unwrap_err().to_string(),
            "guidance.l_min_m: must be positive, got -1"
        );
        let bad = GuidanceParams {
            l_min_m: 9.0,
            ..GuidanceParams::default()
        };
        assert!(
            bad.validate("g")
                .unwrap_err()
                .to_string()
                .starts_with("g.l_min_m: must not exceed")
        );
        let bad = GuidanceParams {
            v_d_mps: f64::NAN,
            ..GuidanceParams::default()
        };
        assert!(
            bad.validate("g")
                .unwrap_err()
                .to_string()
                .starts_with("g.v_d_mps: must be a finite")
        );
    }

    proptest! {
        #[test]
        fn lookahead_within_bounds(l_min in 0.05f64..5.0, span in 0.0f64..10.0,
                                   eps in 0.0f64..3.0, d_a in 0.0f64..100.0, d_b in 0.0f64..100.0) {
            let p = PurePursuit::new(GuidanceParams { l_min_m: l_min, l_max_m: l_min + span,
                epsilon_m: eps, ..GuidanceParams::default() });
            let l = p.adaptive_lookahead_m(d_a, d_b);
            prop_assert!(l >= l_min && l <= l_min + span);
        }

        #[test]
        fn lookahead_point_on_circle_and_line(x in -50.0f64..50.0, y in -50.0f64..50.0,
                                              th in -4.0f64..4.0, l_min in 0.1f64..3.0) {
            let w0 = [-30.0, 5.0];
            let w1 = [40.0, -7.0];
            let out = improved(l_min).step((x, y, th), 1.0, w0, w1);
            prop_assert!(out.l_d_m >= l_min && out.l_d_m <= 8.0);
            let p = out.lookahead;
            // always on the path line
            let (dx, dy) = (w1[0] - w0[0], w1[1] - w0[1]);
            let cross = ((p[0] - w0[0]) * dy - (p[1] - w0[1]) * dx) / dx.hypot(dy);
            prop_assert!(cross.abs() < 1e-6);
            let r = (p[0] - x).hypot(p[1] - y);
            if out.on_path {
                prop_assert!((r - out.l_d_m).abs() < 1e-6);
            } else {
                prop_assert!(r >= out.l_d_m * (1.0 - 1e-9));
            }
            prop_assert!(out.omega_ref_rad_s.is_finite() && out.v_ref_mps > 0.0);
        }
    }
}
