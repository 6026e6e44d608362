//! Plan time against the vertex count of one polygon (BENCHMARKS.md, "plan time against vertices").
//!
//! `cargo run --release -p skimmer-server --example plan_scaling [-- --max-s 30 N...]`
//!
//! Three outlines of radius 300 m, 0.05 kg/m², three default robots: `circle` (a regular N-gon),
//! `wavy` (16 smooth lobes) and `star` (random radii in [0.55 r, r], `scenes::star`, the jagged
//! worst case), and `two stars` (two such regions of N/2 vertices each: the worst map at the map
//! limit). For each: the validation alone (`validate::map`) and the whole planner
//! (`plan_detailed`, validation included), the median of 3 runs (1 run above 1 s). The vertex
//! limits are lifted (`Limits::NONE`) so that the curve can be drawn past them. A shape stops
//! growing N once one figure exceeds `--max-s` (default 30 s).

use std::time::{Duration, Instant};

use skimmer_proto::{Fleet, PlanRequest, PlannerParams};
use skimmer_server::plan::{scenes, validate};

fn time<T>(f: impl Fn() -> T) -> Duration {
    let first = Instant::now();
    let _ = std::hint::black_box(f());
    let d = first.elapsed();
    if d > Duration::from_secs(1) {
        return d;
    }
    let mut v = vec![d];
    for _ in 0..2 {
        let t = Instant::now();
        let _ = std::hint::black_box(f());
        v.push(t.elapsed());
    }
    v.sort();
    v[1]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut max_s = 30.0;
    let mut ns: Vec<usize> = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--max-s" {
            max_s = it.next().and_then(|v| v.parse().ok()).unwrap_or(max_s);
        } else if let Ok(n) = a.parse() {
            ns.push(n);
        }
    }
    if ns.is_empty() {
        ns = vec![1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000];
    }
    println!("| shape | vertices | validate [ms] | plan [ms] | runs | lanes |");
    println!("|---|---|---|---|---|---|");
    for shape in ["circle", "wavy", "star", "two stars"] {
        for &n in &ns {
            let polygon = match shape {
                "circle" => scenes::circle([0.0, 0.0], 300.0, n),
                "wavy" => scenes::wavy([0.0, 0.0], 300.0, n, 16),
                _ => scenes::star(&mut scenes::Rng(7), [0.0, 0.0], n, 165.0, 300.0),
            };
            let mut map = scenes::one_region(polygon);
            if shape == "two stars" {
                // the worst case at the map limit: two jagged regions of n/2 vertices side by side
                map.regions = (0..2)
                    .map(|i| skimmer_proto::Region {
                        polygon: scenes::star(
                            &mut scenes::Rng(7 + i),
                            [700.0 * i as f64, 0.0],
                            n / 2,
                            165.0,
                            300.0,
                        ),
                        holes: vec![],
                        density_kg_per_m2: 0.05,
                    })
                    .collect();
            }
            let req = PlanRequest {
                map,
                fleet: Fleet::default(),
                params: PlannerParams::default(),
            };
            let label = |i: usize| format!("regions[{i}]");
            let none = validate::Limits::NONE;
            let tv = time(|| validate::map_with(&req.map, &label, &none).map(|r| r.len()));
            let result = skimmer_server::plan::plan_with(&req, &label, &none);
            let tp = time(|| skimmer_server::plan::plan_with(&req, &label, &none).is_ok());
            let (runs, lanes) = match &result {
                Ok(p) => (
                    p.plan.totals.run_count.to_string(),
                    p.plan.totals.lane_count.to_string(),
                ),
                Err(e) => (format!("error: {e}"), String::new()),
            };
            println!(
                "| {shape} | {n} | {:.1} | {:.1} | {runs} | {lanes} |",
                tv.as_secs_f64() * 1e3,
                tp.as_secs_f64() * 1e3
            );
            if tv.max(tp).as_secs_f64() > max_s {
                break;
            }
        }
    }
}
