//! Assigning runs to robots to minimise the makespan (uniform machines, Q||Cmax).
//!
//! Run `j` takes `unit_time[j] / v_d[i]` on robot `i` (eq 21 time scales exactly with `1/v_d`).
//! The baseline is greedy longest-processing-time-first (LPT): runs by decreasing duration, each to
//! the robot that would finish it earliest. The planner then improves it by local search: moves of a
//! run off the most loaded robot, then pairwise swaps between it and any other robot, accepted when
//! they lower the larger of the two loads below the current makespan; repeated until no move helps.

/// A run-to-robot assignment.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// robot index per run
    pub robot_of: Vec<usize>,
    /// busy time per robot [s]
    pub load_s: Vec<f64>,
}

impl Assignment {
    /// time until the last robot is back [s]
    pub fn makespan_s(&self) -> f64 {
        self.load_s.iter().copied().fold(0.0, f64::max)
    }
}

/// Greedy longest-first (LPT) baseline. `speeds` must be non-empty and positive.
pub fn greedy_lpt(unit_time: &[f64], speeds: &[f64]) -> Assignment {
    let mut order: Vec<usize> = (0..unit_time.len()).collect();
    order.sort_by(|&a, &b| unit_time[b].total_cmp(&unit_time[a]).then(a.cmp(&b)));
    let mut robot_of = vec![0; unit_time.len()];
    let mut load_s = vec![0.0; speeds.len()];
    for j in order {
        let mut best = 0;
        let mut best_finish = f64::INFINITY;
        for (i, &v) in speeds.iter().enumerate() {
            let finish = load_s[i] + unit_time[j] / v;
            if finish < best_finish - 1e-12 {
                best = i;
                best_finish = finish;
            }
        }
        robot_of[j] = best;
        load_s[best] = best_finish;
    }
    Assignment { robot_of, load_s }
}

/// LPT followed by move/swap local search; never worse than [`greedy_lpt`].
pub fn assign(unit_time: &[f64], speeds: &[f64]) -> Assignment {
    let mut a = greedy_lpt(unit_time, speeds);
    let n_robots = speeds.len();
    let eps = 1e-9;
    // each accepted step lowers the makespan or the number of robots at it; bound the work anyway
    for _ in 0..(50 * unit_time.len() + 100) {
        let cmax = a.makespan_s();
        let worst = (0..n_robots)
            .find(|&i| a.load_s[i] >= cmax - eps)
            .unwrap_or(0);
        let mine: Vec<usize> = (0..unit_time.len())
            .filter(|&j| a.robot_of[j] == worst)
            .collect();
        // best single move or swap, by the resulting max of the two loads involved
        let mut best: Option<(f64, usize, usize, Option<usize>)> = None;
        for &j in &mine {
            for k in (0..n_robots).filter(|&k| k != worst) {
                let lw = a.load_s[worst] - unit_time[j] / speeds[worst];
                let lk = a.load_s[k] + unit_time[j] / speeds[k];
                let m = lw.max(lk);
                if m < cmax - eps && best.is_none_or(|b| m < b.0) {
                    best = Some((m, j, k, None));
                }
                for l in (0..unit_time.len()).filter(|&l| a.robot_of[l] == k) {
                    let lw2 = lw + unit_time[l] / speeds[worst];
                    let lk2 = lk - unit_time[l] / speeds[k];
                    let m2 = lw2.max(lk2);
                    if m2 < cmax - eps && best.is_none_or(|b| m2 < b.0) {
                        best = Some((m2, j, k, Some(l)));
                    }
                }
            }
        }
        let Some((_, j, k, swap)) = best else { break };
        a.robot_of[j] = k;
        a.load_s[worst] -= unit_time[j] / speeds[worst];
        a.load_s[k] += unit_time[j] / speeds[k];
        if let Some(l) = swap {
            a.robot_of[l] = worst;
            a.load_s[k] -= unit_time[l] / speeds[k];
            a.load_s[worst] += unit_time[l] / speeds[worst];
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_search_beats_lpt_on_the_classic_bad_case() {
        // LPT is 4/3-suboptimal on 2m+1 jobs: 3,3,2,2,2 on 2 machines → LPT 7, optimum 6
        let t = [3.0, 3.0, 2.0, 2.0, 2.0];
        let g = greedy_lpt(&t, &[1.0, 1.0]);
        let a = assign(&t, &[1.0, 1.0]);
        assert_eq!(g.makespan_s(), 7.0);
        assert_eq!(a.makespan_s(), 6.0);
    }

    #[test]
    fn faster_robot_gets_more() {
        let t = [4.0; 6];
        let a = assign(&t, &[2.0, 1.0]);
        let fast = a.robot_of.iter().filter(|&&r| r == 0).count();
        assert_eq!(fast, 4);
        assert!((a.makespan_s() - 8.0).abs() < 1e-9);
    }
}
