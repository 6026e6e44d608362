//! `sim-worker bench`: full control steps per second on one core.

use super::paper::fig8_setting;
use crate::robot::{Mode, RobotParams};
use serde::Serialize;
use std::time::Instant;

/// The bench's result.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    /// full control steps (guidance + PI + thrusters + RK4 dynamics) per second
    pub steps_per_second: f64,
    /// mean time of one step [ns]
    pub ns_per_step: f64,
    /// steps timed
    pub steps: u64,
    /// wall time of the timed loop [s]
    pub elapsed_s: f64,
    /// simulated time covered [s]
    pub simulated_s: f64,
    /// how many times the Fig. 8 mission was completed and restarted
    pub missions_completed: u64,
    /// what was measured
    pub workload: &'static str,
}

/// Times `steps` control steps of one robot flying the Fig. 8 mission over and over.
pub fn run(steps: u64, law: crate::guidance::Law) -> BenchResult {
    let mut setting = fig8_setting();
    setting.guidance.law = law;
    let params = RobotParams::default();
    let fresh = || setting.robot(&params);
    let mut robot = fresh();
    // warm up caches and the branch predictor
    for _ in 0..10_000 {
        std::hint::black_box(robot.step());
    }
    let mut robot = fresh();
    let mut missions = 0;
    let t0 = Instant::now();
    for _ in 0..steps {
        let r = robot.step();
        std::hint::black_box(&r);
        if r.mode == Mode::Finished {
            missions += 1;
            robot = fresh();
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    BenchResult {
        steps_per_second: steps as f64 / elapsed,
        ns_per_step: elapsed * 1e9 / steps as f64,
        steps,
        elapsed_s: elapsed,
        simulated_s: steps as f64 * params.control_period_s,
        missions_completed: missions,
        workload: "one robot, Fig. 8 mission repeated, improved pure pursuit, RK4 at 5 ms",
    }
}
