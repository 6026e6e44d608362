//! The plan's schedule at the dock: each robot flies its runs back to back, and at the end of
//! each it unloads at one of the mothership's berths, one robot per berth at a time, first come
//! first served (as `fleet::dock` runs it); a robot that finds every berth taken waits. The
//! makespan is when the last robot has unloaded.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use skimmer_proto::{PlannerParams, RobotPlan};

use super::timing::segment_time_s;
use crate::fleet::dock::{RELEASE_M, WAIT_FIRST_M};

/// How long a robot takes at the dock [s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Berthing {
    /// unloading at the berth
    pub unload_s: f64,
    /// from the head of the queue to the berth ([`WAIT_FIRST_M`]), once the berth is free
    pub in_s: f64,
    /// from the berth until it is free again ([`RELEASE_M`])
    pub out_s: f64,
}

impl Berthing {
    /// At `v_d` [m/s] with the velocity profile of `p` (`super::timing`): the way in is a
    /// segment of its own; the way out the first [`RELEASE_M`] of the next run's first leg.
    pub fn at(unload_s: f64, v_d: f64, p: &PlannerParams) -> Self {
        Self {
            unload_s,
            in_s: segment_time_s(WAIT_FIRST_M, v_d, p),
            out_s: 0.5 * segment_time_s(2.0 * RELEASE_M, v_d, p),
        }
    }
}

/// Sets each run's `start_s` and each robot's `time_s` (to its last unload's end) for `berths`
/// berths (0: none, every robot unloads at once where it arrives), each robot taking `b` at
/// the dock; returns (makespan, total wait for a berth) [s].
///
/// A berth is held for the unloading and for the way out until it is free again; a robot that
/// had to queue also comes in from the head of the queue after the berth is free. (Counting the
/// unloading alone planned the 10-robot map of README "Robots that share the water" at a third
/// of the time its robots waited.)
pub fn schedule(plans: &mut [RobotPlan], berths: usize, b: Berthing) -> (f64, f64) {
    let Berthing {
        unload_s,
        in_s,
        out_s,
    } = b;
    // (arrival at the dock, robot, run), earliest first; ties by robot, then run
    let mut arrivals = BinaryHeap::new();
    let key = |t: f64| Reverse((t.max(0.0) * 1e6).round() as u64);
    for (i, rp) in plans.iter_mut().enumerate() {
        rp.time_s = 0.0;
        if let Some(r) = rp.runs.first_mut() {
            r.start_s = 0.0;
            arrivals.push((key(r.est_time_s), Reverse(i), Reverse(0usize)));
        }
    }
    let mut free_at = vec![0.0f64; berths];
    let (mut makespan, mut wait) = (0.0f64, 0.0);
    while let Some((_, Reverse(i), Reverse(j))) = arrivals.pop() {
        let run = &plans[i].runs[j];
        let arrival = run.start_s + run.est_time_s;
        let start = match free_at.iter_mut().min_by(|a, b| a.total_cmp(b)) {
            Some(berth) => {
                let start = if arrival >= *berth {
                    arrival
                } else {
                    *berth + in_s
                };
                *berth = start + unload_s + out_s;
                start
            }
            None => arrival,
        };
        wait += start - arrival;
        let end = start + unload_s;
        makespan = makespan.max(end);
        let rp = &mut plans[i];
        rp.time_s = end;
        if let Some(next) = rp.runs.get_mut(j + 1) {
            next.start_s = end;
            arrivals.push((key(end + next.est_time_s), Reverse(i), Reverse(j + 1)));
        }
    }
    (makespan, wait)
}

#[cfg(test)]
mod tests {
    use super::*;
    use skimmer_proto::Run;

    fn robot(times: &[f64]) -> RobotPlan {
        RobotPlan {
            runs: times
                .iter()
                .map(|&t| Run {
                    est_time_s: t,
                    ..Run::default()
                })
                .collect(),
            ..RobotPlan::default()
        }
    }

    const B: Berthing = Berthing {
        unload_s: 10.0,
        in_s: 20.0,
        out_s: 8.0,
    };

    #[test]
    fn the_runs_ends_queue_for_the_berths() {
        // three robots back at 100 s, one berth of 10 s: the berth is held 8 s more (the way
        // out) and a queued robot comes in 20 s from the head of the queue: they unload at 100,
        // 138 (100 + 10 + 8 + 20) and 176
        let mut p = vec![robot(&[100.0]), robot(&[100.0]), robot(&[100.0])];
        let (m, w) = schedule(&mut p, 1, B);
        assert_eq!((m, w), (186.0, 38.0 + 76.0));
        // two berths: 100, 100, 138
        let (m, w) = schedule(&mut p, 2, B);
        assert_eq!((m, w), (148.0, 38.0));
        // no dock: all at once
        let (m, w) = schedule(&mut p, 0, B);
        assert_eq!((m, w), (110.0, 0.0));
        // a robot's next run starts when it has unloaded, after its wait; a robot that comes
        // after the berth is free again goes straight in
        let mut p = vec![robot(&[50.0, 50.0]), robot(&[50.0])];
        let (m, w) = schedule(&mut p, 1, B);
        assert_eq!(p[1].runs[0].start_s, 0.0);
        assert_eq!(p[1].time_s, 98.0); // 50 + 10 + 8 + 20, then 10
        assert_eq!(p[0].runs[1].start_s, 60.0);
        assert_eq!(p[0].time_s, 120.0); // back at 110, the berth free since 106: straight in
        assert_eq!((m, w), (120.0, 38.0));
    }
}
