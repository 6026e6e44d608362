//! The plan's schedule at the dock: each robot flies its runs back to back, and at the end of
//! each it unloads at one of the mothership's berths, one robot per berth at a time, first come
//! first served (as `fleet::dock` runs it); a robot that finds every berth taken waits. The
//! makespan is when the last robot has unloaded.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use skimmer_proto::RobotPlan;

/// Sets each run's `start_s` and each robot's `time_s` (to its last unload's end) for `berths`
/// berths (0: none, every robot unloads at once where it arrives) and `unload_s` of unloading;
/// returns (makespan, total wait for a berth) [s].
pub fn schedule(plans: &mut [RobotPlan], berths: usize, unload_s: f64) -> (f64, f64) {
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
                let start = arrival.max(*berth);
                *berth = start + unload_s;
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

    #[test]
    fn the_runs_ends_queue_for_the_berths() {
        // three robots back at 100 s, one berth of 10 s: they unload at 100, 110, 120
        let mut p = vec![robot(&[100.0]), robot(&[100.0]), robot(&[100.0])];
        let (m, w) = schedule(&mut p, 1, 10.0);
        assert_eq!((m, w), (130.0, 30.0));
        // two berths: 100, 100, 110
        let (m, w) = schedule(&mut p, 2, 10.0);
        assert_eq!((m, w), (120.0, 10.0));
        // no dock: all at once
        let (m, w) = schedule(&mut p, 0, 10.0);
        assert_eq!((m, w), (110.0, 0.0));
        // a robot's next run starts when it has unloaded, after its wait
        let mut p = vec![robot(&[50.0, 50.0]), robot(&[50.0])];
        let (m, w) = schedule(&mut p, 1, 10.0);
        assert_eq!(p[0].runs[1].start_s, 60.0);
        assert_eq!(p[1].time_s, 70.0);
        assert_eq!((m, w), (120.0, 10.0));
    }
}
