//! Golden tests: the paper's §4 figures and tables, as the README reports them.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use skimmer_sim::RobotParams;
use skimmer_sim::experiments::{paper, step_response, table2};

#[test]
fn step_response_meets_the_papers_claim() {
    let p = RobotParams::default();
    let r = step_response::run(&p.vessel, &p.speed_control, 1.0, 2.0, p.control_period_s);
    assert!(r.settling_time_s < 0.2, "settling {} s", r.settling_time_s);
    assert!(r.overshoot_pct < 0.5, "overshoot {} %", r.overshoot_pct);
    assert!((r.final_speed_mps - 1.0).abs() < 0.02);
}

#[test]
fn step_response_fails_without_the_error_normalisation() {
    // the error taken in m/s (gain 1): the thrusters stay in their dead zone for seconds
    let mut p = RobotParams::default();
    p.speed_control.error_gain_pct_per_mps = 1.0;
    let r = step_response::run(&p.vessel, &p.speed_control, 1.0, 2.0, p.control_period_s);
    assert!(r.settling_time_s > 1.0, "settling {} s", r.settling_time_s);
}

#[test]
fn table2_reproduced() {
    let rows: Vec<table2::Row> = table2::table(&RobotParams::default())
        .into_iter()
        .map(|r| r.expect("every run reaches W_2"))
        .collect();
    for (r, (l_min, mae, _sse, max)) in rows.iter().zip(table2::PAPER_TABLE2) {
        assert_eq!(r.l_min, l_min);
        assert!(
            (r.max - max).abs() / max < 0.01,
            "l_min {l_min}: max {} vs {max}",
            r.max
        );
        assert!(
            (r.max - l_min).abs() / l_min < 0.01,
            "l_min {l_min}: max {} vs l_min",
            r.max
        );
        assert!(
            (r.mae - mae).abs() / mae < 0.25,
            "l_min {l_min}: MAE {} vs {mae}",
            r.mae
        );
        assert!(r.sse < r.mae, "steady state below the mean");
    }
    for w in rows.windows(2) {
        assert!(
            w[1].mae > w[0].mae && w[1].max > w[0].max,
            "grow with l_min"
        );
    }
}

#[test]
fn fig7a_original_is_sensitive_to_the_lookahead() {
    let f = paper::fig7a(&RobotParams::default());
    let [short, mid, long] = [&f.runs[0], &f.runs[1], &f.runs[2]];
    assert_eq!((short.value, mid.value, long.value), (1.0, 1.5, 2.0));
    // l_d = 1.0 weaves about the path and does not settle; 1.5 and 2.0 settle
    assert!(
        short.crossings >= 5,
        "l_d 1.0 crossings {}",
        short.crossings
    );
    assert!(mid.crossings <= 2 && long.crossings <= 2);
    assert!(short.settle_5cm_s > 2.0 * mid.settle_5cm_s);
    // l_d = 2.0 overshoots more than 1.5
    assert!(long.overshoot_m > mid.overshoot_m);
}

#[test]
fn fig7b_improved_is_stable_and_tighter_for_small_l_min() {
    let f = paper::fig7b(&RobotParams::default());
    let a = paper::fig7a(&RobotParams::default());
    for r in &f.runs {
        assert!(
            r.crossings <= 3,
            "l_min {} weaves: {}",
            r.value,
            r.crossings
        );
    }
    for w in f.runs.windows(2) {
        assert!(w[1].overshoot_m > w[0].overshoot_m && w[1].mae_m > w[0].mae_m);
    }
    // where the original weaves (l_d = 1.0), the improved one with l_min = 1.0 does not and
    // tracks more tightly; with l_min ≤ 0.5 it beats every original run
    let (orig_1, impr_1) = (&a.runs[0], &f.runs[2]);
    assert_eq!((orig_1.value, impr_1.value), (1.0, 1.0));
    assert!(impr_1.crossings < orig_1.crossings && impr_1.mae_m < orig_1.mae_m);
    let best_original = a.runs.iter().map(|r| r.mae_m).fold(f64::MAX, f64::min);
    for r in f.runs.iter().filter(|r| r.value <= 0.5) {
        assert!(
            r.mae_m < best_original,
            "l_min {}: {} vs {best_original}",
            r.value,
            r.mae_m
        );
    }
}

#[test]
fn fig6_speeds_follow_their_references() {
    let f = paper::fig6(&RobotParams::default());
    assert!(f.trace.finished);
    assert!(
        f.max_speed_tracking_error_mps < 0.1,
        "{}",
        f.max_speed_tracking_error_mps
    );
    let l_d: Vec<f64> = f
        .trace
        .samples
        .iter()
        .map(|s| s.l_d)
        .filter(|&l| l > 0.0)
        .collect();
    let (lo, hi) = l_d
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &l| (a.min(l), b.max(l)));
    assert_eq!((lo, hi), (1.5, 8.0), "l_d spans [l_min, l_max]");
}

#[test]
fn fig8_sharpest_turn_at_the_papers_speed() {
    let f = paper::fig8(&RobotParams::default());
    assert!(f.trace.finished);
    let last = f.segments.last().expect("segments");
    assert!(
        (last.turn_deg + 153.43).abs() < 0.01,
        "turn {}",
        last.turn_deg
    );
    assert!(
        (last.min_v_ref_mps - 2.0 * 1.5 / 8.0).abs() < 1e-12,
        "{}",
        last.min_v_ref_mps
    );
    // ten turns: nine of 90° in the zigzag and the −153.43° one onto the return leg
    let turns: Vec<_> = f
        .segments
        .iter()
        .filter(|s| s.turn_deg.abs() > 1.0)
        .collect();
    assert_eq!(turns.len(), 10);
    assert_eq!(
        turns
            .iter()
            .filter(|s| (s.turn_deg.abs() - 90.0).abs() < 1e-9)
            .count(),
        9
    );
    // the sharp turn overshoots more than any 90° corner
    for s in &turns[..9] {
        assert!(
            last.overshoot_m > 2.0 * s.overshoot_m,
            "{} vs {}",
            last.overshoot_m,
            s.overshoot_m
        );
    }
}
