//! How much the planner's assignment beats greedy longest-first, on seeded random maps.
//!
//! `cargo run --release -p skimmer-server --example assign_gain`
//!
//! For each map: (a) local search vs LPT on the very same runs; (b) the whole planner (run-count
//! search + local search) vs the baseline of the fewest runs (⌈M/C⌉) assigned by LPT.

use skimmer_proto::{Fleet, PlanRequest, PlannerParams, RobotSpec};
use skimmer_server::plan::{plan_detailed, scenes};

fn main() {
    let mut rows = Vec::new();
    for (robots, regions) in [(3usize, 5usize), (5, 10), (10, 20)] {
        for seed in 1..=20u64 {
            let map = scenes::random_map(seed, regions, 1000.0);
            let fleet = Fleet {
                robots: (1..=robots)
                    .map(|i| RobotSpec {
                        id: format!("r{i}"),
                        // a mixed fleet: every third robot faster
                        v_d: if i % 3 == 0 { 3.0 } else { 2.0 },
                        ..RobotSpec::default()
                    })
                    .collect(),
            };
            let req = PlanRequest {
                map,
                fleet,
                params: PlannerParams::default(),
            };
            let Ok(p) = plan_detailed(&req, &|i| format!("regions[{i}]")) else {
                eprintln!("seed {seed}: planning failed");
                continue;
            };
            let m = p.plan.totals.makespan_s;
            rows.push((
                robots,
                1.0 - m / p.greedy_makespan_s,
                1.0 - m / p.baseline_makespan_s,
            ));
        }
    }
    println!("robots  maps  vs LPT same runs (mean / max)  vs baseline ⌈M/C⌉+LPT (mean / max)");
    for robots in [3, 5, 10] {
        let r: Vec<_> = rows.iter().filter(|x| x.0 == robots).collect();
        let mean =
            |f: fn(&&(usize, f64, f64)) -> f64| r.iter().map(f).sum::<f64>() / r.len() as f64;
        let max = |f: fn(&&(usize, f64, f64)) -> f64| r.iter().map(f).fold(0.0, f64::max);
        println!(
            "{robots:>6}  {:>4}  {:>12.2} % / {:>5.2} %        {:>12.2} % / {:>5.2} %",
            r.len(),
            100.0 * mean(|x| x.1),
            100.0 * max(|x| x.1),
            100.0 * mean(|x| x.2),
            100.0 * max(|x| x.2)
        );
    }
}
