//! Time model: the velocity profile of eq 21 integrated in closed form.
//!
//! On a segment of length `L`, at distance `s` from its start, the adaptive look-ahead is
//! `l_d = min(L_a, L_b)`, `L_a = clamp(s, l_min, l_max)`, `L_b = clamp(L − s, l_min, l_max)`
//! (eqs 18–20, ε = 0), and the speed reference is `v_ref = v_d · l_d / l_max` (eq 21). Since clamp
//! is monotone, `l_d = clamp(min(s, L − s), l_min, l_max)`, symmetric about `L/2`, so
//! `t = 2 · (l_max / v_d) · ∫₀^{L/2} ds / clamp(s, l_min, l_max)`, which is piecewise: `s / l_min`
//! up to `l_min` (crawl at `v_d·l_min/l_max` near each waypoint), `ln(s / l_min)` up to `l_max`
//! (accelerating), `s / l_max` beyond (cruise at `v_d`). The robot is assumed to follow the
//! reference exactly; the turn itself is taken at the crawl speed, as the paper's §4.5 describes.

use skimmer_proto::PlannerParams;

/// Time to run one straight segment of `length_m` [m] at cruise speed `v_d` [m/s] [s].
pub fn segment_time_s(length_m: f64, v_d: f64, p: &PlannerParams) -> f64 {
    let (a, b) = (p.l_min_m, p.l_max_m);
    let h = 0.5 * length_m.max(0.0);
    let mut integral = h.min(a) / a;
    if h > a {
        integral += (h.min(b) / a).ln();
    }
    if h > b {
        integral += (h - b) / b;
    }
    2.0 * b / v_d * integral
}

/// Time along a polyline [s] (each waypoint is a stop of the look-ahead logic).
pub fn path_time_s(waypoints: &[[f64; 2]], v_d: f64, p: &PlannerParams) -> f64 {
    waypoints
        .windows(2)
        .map(|w| segment_time_s((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]), v_d, p))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric(l: f64, v_d: f64, p: &PlannerParams) -> f64 {
        let n = 200_000;
        let ds = l / n as f64;
        (0..n)
            .map(|i| {
                let s = (i as f64 + 0.5) * ds;
                let la = s.clamp(p.l_min_m, p.l_max_m);
                let lb = (l - s).clamp(p.l_min_m, p.l_max_m);
                ds / (v_d * la.min(lb) / p.l_max_m)
            })
            .sum()
    }

    #[test]
    fn closed_form_matches_numeric_integration() {
        let p = PlannerParams::default();
        for l in [0.5, 2.0, 3.0, 5.0, 10.0, 16.0, 17.0, 70.0, 1000.0] {
            for v in [1.0, 2.0, 4.0] {
                let (c, n) = (segment_time_s(l, v, &p), numeric(l, v, &p));
                assert!((c - n).abs() < 1e-6 * n.max(1.0), "L={l} v={v}: {c} vs {n}");
            }
        }
    }

    #[test]
    fn long_segment_cruises_and_turns_crawl() {
        let p = PlannerParams::default();
        // far from the ends the robot runs at v_d: extra length costs L/v_d
        let dt = segment_time_s(1100.0, 2.0, &p) - segment_time_s(1000.0, 2.0, &p);
        assert!((dt - 50.0).abs() < 1e-9);
        // a 2 m turn between lanes is run at the crawl speed 2.0·1.5/8.0 = 0.375 m/s (§4.5)
        assert!((segment_time_s(2.0, 2.0, &p) - 2.0 / 0.375).abs() < 1e-9);
        assert_eq!(segment_time_s(0.0, 2.0, &p), 0.0);
    }
}
