//! Planning a 1 km² map with 20 regions for 10 robots (docs/planner-bench.md).

use criterion::{Criterion, criterion_group, criterion_main};
use skimmer_proto::{Fleet, PlannerParams, RobotSpec};
use skimmer_server::plan::{plan_map, scenes};

fn bench(c: &mut Criterion) {
    let map = scenes::random_map(1, 20, 1000.0);
    let fleet = Fleet {
        robots: (1..=10)
            .map(|i| RobotSpec {
                id: format!("r{i}"),
                ..RobotSpec::default()
            })
            .collect(),
    };
    c.bench_function("plan 1 km², 20 regions, 10 robots", |b| {
        b.iter(|| plan_map(std::hint::black_box(&map), &fleet, PlannerParams::default()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
