//! Encoding one telemetry state frame of 1000 robots: JSON with every field, and the binary layout
//! with the dashboard's fields (BENCHMARKS.md, "Telemetry frames").

use criterion::{Criterion, criterion_group, criterion_main};
use skimmer_server::api::frame::{self, FieldSet, Selected};
use skimmer_server::fleet::RobotTelemetry;

/// The fields web/frame.js asks for.
const DASHBOARD: &str = "health,mode,x,y,theta,v_x,v_y,omega,v_ref,omega_ref,l_d,lookahead,u_left,u_right,trash_on_board_kg,capacity_kg,run_id,waypoint_index,waypoint_count,sim_time_s,current_estimate,drift_m";

fn bench(c: &mut Criterion) {
    let robots: Vec<RobotTelemetry> = (0..1000)
        .map(|i| RobotTelemetry {
            robot_id: format!("r{i}"),
            worker_id: format!("w{}", i / 125),
            x: 4.0 * i as f64 + 0.123_456,
            y: 17.25 + i as f64 * 0.001,
            theta: 1.234_567,
            v_x: 1.987_654,
            sim_time_s: 312.345,
            ..Default::default()
        })
        .collect();
    let refs: Vec<&RobotTelemetry> = robots.iter().collect();
    let dashboard = FieldSet::parse(DASHBOARD).unwrap_or(FieldSet::ALL);
    c.bench_function("state frame, 1000 robots, JSON, every field", |b| {
        b.iter(|| {
            let v: Vec<Selected> = refs.iter().map(|r| Selected(r, FieldSet::ALL)).collect();
            serde_json::to_string(&v).map(|s| s.len()).unwrap_or(0)
        })
    });
    c.bench_function("state frame, 1000 robots, binary, dashboard fields", |b| {
        b.iter(|| frame::binary(std::hint::black_box(&refs), dashboard, 1.0, 1).len())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
