//! Criterion benches of the 5 ms control step and its parts.

use criterion::{Criterion, criterion_group, criterion_main};
use skimmer_proto::shm::{Command, RobotMode};
use skimmer_proto::traffic::HullPose;
use skimmer_sim::agent::{AgentParams, SkimmerAgent, example_zigzag_run};
use skimmer_sim::experiments::paper::fig8_setting;
use skimmer_sim::guidance::avoid::{AvoidParams, MAX_NEIGHBOURS, Neighbour};
use skimmer_sim::guidance::brake;
use skimmer_sim::guidance::{Law, PurePursuit};
use skimmer_sim::vessel::environment::{Current, Environment, Wind};
use skimmer_sim::vessel::{BodyForces, VesselParams, VesselState, integrator::rk4_step};
use skimmer_sim::{Mode, Robot, RobotParams};
use std::hint::black_box;

fn robot() -> Robot {
    fig8_setting().robot(&RobotParams::default())
}

fn benches(c: &mut Criterion) {
    let mut r = robot();
    c.bench_function("robot_step (guidance+PI+thrusters+RK4)", |b| {
        b.iter(|| {
            let rec = r.step();
            if rec.mode == Mode::Finished {
                r = robot();
            }
            black_box(rec)
        })
    });
    // the fleet's law, in still water and at sea (what the environment costs in the step)
    let sea = |env: Environment| {
        move || {
            let mut setting = fig8_setting();
            setting.guidance.law = Law::Course;
            let mut r = setting.robot(&RobotParams::default());
            r.set_environment(env, 0);
            r
        }
    };
    let at_sea = Environment {
        current: Current {
            speed_mps: 0.3,
            to_deg: 60.0,
            ..Current::default()
        },
        wind: Wind {
            speed_mps: 6.0,
            from_deg: 200.0,
            gust_std_mps: 1.5,
            gust_tau_s: 4.0,
            seed: 1,
        },
        ..Environment::default()
    };
    for (name, env) in [
        ("robot_step course law, still water", Environment::default()),
        (
            "robot_step course law, current 0.3 m/s + gusty wind 6 m/s",
            at_sea,
        ),
    ] {
        let fresh = sea(env);
        let mut r = fresh();
        c.bench_function(name, |b| {
            b.iter(|| {
                let rec = r.step();
                if rec.mode == Mode::Finished {
                    r = fresh();
                }
                black_box(rec)
            })
        });
    }
    // the fleet's agent (the worker's step) on a drifting run at sea: the waypoints in the frame
    // of the trash, the arrival, the modes and the counters
    let fresh_agent = || {
        let mut a = SkimmerAgent::new(0, AgentParams::default(), RobotParams::fleet(), [0.0; 3]);
        a.set_environment(at_sea, 0);
        let mut c = Box::<Command>::default();
        example_zigzag_run(&mut c, 0, 1);
        c.drift_set = 1;
        a.command(&c, &mut |_| {}).expect("the example run");
        a
    };
    let mut a = fresh_agent();
    c.bench_function("agent_step, drifting run at sea", |b| {
        b.iter(|| {
            let s = a.step(&mut |_| {});
            if s.mode == RobotMode::Idle as u32 {
                a = fresh_agent();
            }
            black_box(s)
        })
    });
    // the collision avoidance: told of 8 robots every step, as the agent tells it, one holding
    // station on the path (kept clear of), the others beside it (not to be brought closer)
    let traffic: Vec<Neighbour> = (0..MAX_NEIGHBOURS)
        .map(|k| {
            let k = k as f64;
            Neighbour {
                key: k as u32,
                x: 40.0 + 10.0 * k,
                y: if k == 0.0 {
                    0.0
                } else {
                    20.0 * (k % 2.0 - 0.5)
                },
                restricted: true,
                ..Neighbour::default()
            }
        })
        .collect();
    let fresh_traffic = || {
        let mut r = Robot::new(RobotParams::fleet(), VesselState::at_rest(0.0, 0.0, 0.0));
        r.set_path(&[[150.0, 0.0]]);
        r
    };
    let mut r = fresh_traffic();
    c.bench_function("robot_step, 8 neighbours (one on the path)", |b| {
        b.iter(|| {
            r.set_traffic(black_box(&traffic));
            let rec = r.step();
            if rec.mode == Mode::Finished {
                r = fresh_traffic();
            }
            black_box(rec)
        })
    });
    // the same 8 under way across the path at 1 m/s, sweeping lanes north to south, each telling
    // its intent (its lane's end, the turn and the next lane): predicted in four legs each
    let sweeping: Vec<Neighbour> = traffic
        .iter()
        .map(|n| {
            let end = [n.x, n.y - 30.0];
            Neighbour {
                vy_mps: -1.0,
                theta: -std::f64::consts::FRAC_PI_2,
                intent: Some([end, [end[0] + 2.0, end[1]], [end[0] + 2.0, end[1] + 60.0]]),
                ..*n
            }
        })
        .collect();
    let held: Vec<Neighbour> = sweeping
        .iter()
        .map(|n| Neighbour { intent: None, ..*n })
        .collect();
    for (name, told) in [
        ("robot_step, 8 neighbours under way, with intent", &sweeping),
        (
            "robot_step, 8 neighbours under way, held at their velocity",
            &held,
        ),
    ] {
        let mut r = fresh_traffic();
        c.bench_function(name, |b| {
            b.iter(|| {
                r.set_traffic(black_box(told));
                let rec = r.step();
                if rec.mode == Mode::Finished {
                    r = fresh_traffic();
                }
                black_box(rec)
            })
        });
    }
    // the brake alone, its worst case: all 8 near enough to check (each corner of either hull
    // against the other's outline), the robot under way at 2 m/s
    let close: Vec<Neighbour> = (0..MAX_NEIGHBOURS)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / MAX_NEIGHBOURS as f64;
            Neighbour {
                key: k as u32 + 1,
                x: 9.0 * a.cos(),
                y: 9.0 * a.sin(),
                theta: a + 1.0,
                vx_mps: -0.5 * a.cos(),
                vy_mps: -0.5 * a.sin(),
                ..Neighbour::default()
            }
        })
        .collect();
    let motion = brake::Motion {
        t_s: 0.0,
        pose: HullPose::default(),
        v_ref_mps: 2.0,
        omega_ref_rad_s: 0.2,
        v_ground: [2.0, 0.0],
        current_mps: [0.0; 2],
        omega_rad_s: 0.2,
        swing_floor_m: 2.0,
    };
    let avoid = AvoidParams::default();
    c.bench_function("brake caps, 8 neighbours within 9 m", |b| {
        b.iter(|| brake::caps(black_box(&avoid), black_box(&motion), black_box(&close)))
    });
    let p = VesselParams::default();
    let s = VesselState {
        x: 1.0,
        y: 2.0,
        theta: 0.3,
        v_x: 1.8,
        v_y: 0.02,
        omega: 0.1,
    };
    let f = BodyForces::from_thrusts(2000.0, 2500.0, 2.0);
    c.bench_function("rk4_step", |b| {
        b.iter(|| rk4_step(black_box(&p), black_box(&s), black_box(&f), 0.005))
    });
    let pp = PurePursuit::new(fig8_setting().guidance);
    c.bench_function("improved_pure_pursuit", |b| {
        b.iter(|| {
            pp.step(
                black_box((1.0, 29.0, 0.1)),
                1.9,
                [-40.0, 30.0],
                [30.0, 30.0],
            )
        })
    });
}

criterion_group!(control, benches);
criterion_main!(control);
