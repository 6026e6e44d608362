//! Robots meeting on the water. Each is told the others' states every 10 control steps (20 Hz,
//! as the mothership relays them: up to 50 ms old, with their time) when within 40 m, and keeps
//! clear by the rules of `guidance::avoid`. Every case ends with every robot finished at its
//! goal within a bound of its time alone on the same path, the hulls never closer than the
//! safety distance, and, sailed again with nobody told of anybody, closer than that: the cases
//! can fail. `cargo test -p skimmer-sim --test encounters -- --nocapture` prints the figures
//! (`ENCOUNTER` lines).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use skimmer_proto::traffic::{
    DEFAULT_SAFETY_DISTANCE_M, HULL_BEAM_M, HULL_LENGTH_M, HULL_RADIUS_M, HullPose, hull_distance_m,
};
use skimmer_sim::guidance::avoid::{MAX_NEIGHBOURS, Neighbour};
use skimmer_sim::vessel::VesselState;
use skimmer_sim::{Mode, Robot, RobotParams};
use std::f64::consts::{FRAC_PI_2, PI};

/// How often the mothership relays the neighbours, in 5 ms control steps (20 Hz).
const RELAY_EVERY_STEPS: u64 = 10;
/// How far from a robot the mothership relays its neighbours [m].
const RELAY_RANGE_M: f64 = 40.0;
/// A finished robot is at its goal: within l_min (eq 23) and a little [m].
const AT_GOAL_M: f64 = 2.0;
/// How much longer than alone a robot may take to reach its goal [s].
const EXTRA_TIME_S: f64 = 15.0;
/// Every run ends by then [s].
const MAX_S: f64 = 300.0;

#[derive(Clone)]
struct Boat {
    start: [f64; 3],
    path: Vec<[f64; 2]>,
    v_d_mps: f64,
    /// told of the others (one that is not holds its course: Rule 17's case)
    told: bool,
    /// restricted in its ability to manoeuvre (sweeping)
    restricted: bool,
}

fn boat(start: [f64; 3], goal: [f64; 2]) -> Boat {
    Boat {
        start,
        path: vec![goal],
        v_d_mps: 2.0,
        told: true,
        restricted: false,
    }
}

struct Outcome {
    /// the least hull-to-hull distance over every step and pair [m]
    min_gap_m: f64,
    /// when each robot finished [s]
    finished_s: Vec<Option<f64>>,
    /// where each ended
    end: Vec<[f64; 2]>,
}

fn pose(x: f64, y: f64, theta: f64) -> HullPose {
    HullPose { x, y, theta }
}

fn hull(r: &Robot) -> HullPose {
    let s = r.state();
    pose(s.x, s.y, s.theta)
}

/// Sails `boats` and the fixed neighbours `fixed` in lockstep until every boat has finished or
/// `MAX_S`; `avoid` false: nobody is told of anybody.
fn sail(boats: &[Boat], fixed: &[Neighbour], avoid: bool) -> Outcome {
    let mut robots: Vec<Robot> = boats
        .iter()
        .map(|b| {
            let mut p = RobotParams::fleet();
            p.guidance.v_d_mps = b.v_d_mps;
            let s = b.start;
            let mut r = Robot::new(p, VesselState::at_rest(s[0], s[1], s[2]));
            r.set_restricted(b.restricted);
            r.set_path(&b.path);
            r
        })
        .collect();
    let mut finished_s = vec![None; boats.len()];
    let mut min_gap_m = f64::INFINITY;
    let mut told = Vec::with_capacity(MAX_NEIGHBOURS);
    let mut step = 0u64;
    while finished_s.iter().any(Option::is_none) && robots[0].time_s() < MAX_S {
        if avoid && step.is_multiple_of(RELAY_EVERY_STEPS) {
            for (i, _) in boats.iter().enumerate().filter(|(_, b)| b.told) {
                let here = *robots[i].state();
                let near = |n: &Neighbour| (n.x - here.x).hypot(n.y - here.y) <= RELAY_RANGE_M;
                told.clear();
                for (j, other) in robots.iter().enumerate().filter(|&(j, _)| j != i) {
                    told.push(other.as_neighbour(j as u32 + 1, boats[j].restricted));
                }
                told.extend_from_slice(fixed);
                told.retain(near);
                robots[i].set_traffic(&told);
            }
        }
        for (r, done) in robots.iter_mut().zip(&mut finished_s) {
            r.step();
            if r.mode() == Mode::Finished && done.is_none() {
                *done = Some(r.time_s());
            }
        }
        for (i, a) in robots.iter().enumerate() {
            for b in &robots[i + 1..] {
                min_gap_m = min_gap_m.min(hull_distance_m(&hull(a), &hull(b)));
            }
            let s = a.state();
            // hulls more than their two half-lengths and the gap so far apart cannot matter
            let within = 2.0 * HULL_RADIUS_M + min_gap_m.min(RELAY_RANGE_M);
            for n in fixed
                .iter()
                .filter(|n| (n.x - s.x).abs().max((n.y - s.y).abs()) < within)
            {
                let d = hull_distance_m(&hull(a), &pose(n.x, n.y, n.theta));
                min_gap_m = min_gap_m.min(d);
            }
        }
        step += 1;
    }
    Outcome {
        min_gap_m,
        finished_s,
        end: robots.iter().map(|r| [r.state().x, r.state().y]).collect(),
    }
}

/// Checks that every boat finished at its goal, and the gap was kept.
fn check(name: &str, boats: &[Boat], out: &Outcome, alone_s: &[f64]) {
    for (i, b) in boats.iter().enumerate() {
        let t = out.finished_s[i].unwrap_or_else(|| panic!("{name}: robot {i} never finished"));
        let goal = b.path[b.path.len() - 1];
        let off = (out.end[i][0] - goal[0]).hypot(out.end[i][1] - goal[1]);
        assert!(off <= AT_GOAL_M, "{name}: robot {i} ended {off:.2} m off");
        assert!(
            t <= alone_s[i] + EXTRA_TIME_S,
            "{name}: robot {i} took {t:.2} s, alone {:.2} s",
            alone_s[i]
        );
    }
    assert!(
        out.min_gap_m >= DEFAULT_SAFETY_DISTANCE_M,
        "{name}: {:.3} m",
        out.min_gap_m
    );
}

fn alone_s(boats: &[Boat]) -> Vec<f64> {
    boats
        .iter()
        .map(|b| sail(std::slice::from_ref(b), &[], false).finished_s[0].unwrap())
        .collect()
}

/// Sails an encounter with the avoidance, without it, and each boat alone; prints the figures
/// and checks them.
fn encounter(name: &str, boats: &[Boat], fixed: &[Neighbour]) -> Outcome {
    let with = sail(boats, fixed, true);
    let without = sail(boats, fixed, false);
    let alone = alone_s(boats);
    let mut line = format!(
        "ENCOUNTER {name}: min gap {:.2} m (without avoidance {:.2} m)",
        with.min_gap_m, without.min_gap_m
    );
    for (i, t) in with.finished_s.iter().enumerate() {
        let t = t.map_or("never".into(), |t| format!("{t:.2} s"));
        line += &format!("; robot {i} {t} (alone {:.2} s)", alone[i]);
    }
    println!("{line}");
    check(name, boats, &with, &alone);
    assert!(
        without.min_gap_m < DEFAULT_SAFETY_DISTANCE_M,
        "{name} is no test: {:.3} m apart without avoidance",
        without.min_gap_m
    );
    with
}

#[test]
fn crossing_at_right_angles_the_one_with_the_other_to_starboard_passes_astern() {
    // both reach the crossing point at the same time: robot 0 has robot 1 on its starboard bow
    let boats = [
        boat([-40.0, 0.0, 0.0], [40.0, 0.0]),
        boat([0.0, -40.0, FRAC_PI_2], [0.0, 40.0]),
    ];
    let out = encounter("crossing at 90°", &boats, &[]);
    // the stand-on robot held its course and speed: no slower than alone
    assert!(out.finished_s[1].unwrap() <= alone_s(&boats[1..])[0] + 0.1);
}

#[test]
fn head_on_on_the_same_line_both_alter_to_starboard() {
    let boats = [
        boat([-45.0, 0.0, 0.0], [45.0, 0.0]),
        boat([45.0, 0.0, PI], [-45.0, 0.0]),
    ];
    encounter("head-on", &boats, &[]);
}

#[test]
fn overtaking_on_the_same_line_the_overtaker_keeps_clear() {
    // robot 0 at 2 m/s comes up behind robot 1 at 1 m/s; robot 1's goal is on the line, but
    // robot 0 is past it long before robot 1 gets there
    let mut slow = boat([15.0, 0.0, 0.0], [100.0, 0.0]);
    slow.v_d_mps = 1.0;
    let boats = [boat([0.0, 0.0, 0.0], [150.0, 0.0]), slow];
    encounter("overtaking", &boats, &[]);
}

#[test]
fn a_robot_holding_station_on_the_path_is_kept_clear_of() {
    // restricted (holding station), broadside across the path
    let holding = Neighbour {
        key: 9,
        t_s: 0.0,
        x: 40.0,
        y: 0.0,
        theta: FRAC_PI_2,
        omega_rad_s: 0.0,
        vx_mps: 0.0,
        vy_mps: 0.0,
        restricted: true,
        intent: None,
    };
    let boats = [boat([0.0, 0.0, 0.0], [80.0, 0.0])];
    encounter("holding station on the path", &boats, &[holding]);
}

#[test]
fn a_transiting_robot_keeps_clear_of_a_sweeping_one() {
    // the crossing of the first case, but the robot that would give way by Rule 15 (it has the
    // other on its starboard side) is sweeping, restricted: it stands on (Rule 18), and the
    // transiting one keeps clear
    let mut sweeping = boat([-40.0, 0.0, 0.0], [40.0, 0.0]);
    sweeping.restricted = true;
    let boats = [sweeping, boat([0.0, -40.0, FRAC_PI_2], [0.0, 40.0])];
    let out = encounter("transiting and sweeping", &boats, &[]);
    assert!(out.finished_s[0].unwrap() <= alone_s(&boats[..1])[0] + 0.1);
}

#[test]
fn rule_17_the_stand_on_robot_acts_when_the_give_way_one_does_not() {
    // the crossing of the first case, but the give-way robot is told nothing and holds on
    let mut blind = boat([-40.0, 0.0, 0.0], [40.0, 0.0]);
    blind.told = false;
    let boats = [blind, boat([0.0, -40.0, FRAC_PI_2], [0.0, 40.0])];
    encounter("rule 17 (give-way robot blind)", &boats, &[]);
}

#[test]
fn three_robots_head_on_and_crossing_at_one_point() {
    let boats = [
        boat([-45.0, 0.0, 0.0], [45.0, 0.0]),
        boat([45.0, 0.0, PI], [-45.0, 0.0]),
        boat([0.0, -45.0, FRAC_PI_2], [0.0, 45.0]),
    ];
    encounter("three robots", &boats, &[]);
}

#[test]
fn every_crossing_angle_and_timing_keeps_the_gap() {
    // robot 1 heads for robot 0's path at each angle, reaching the meeting point when robot 0
    // does, or 6 m ahead or behind: both run the same rules, whatever the geometry
    let d = 45.0;
    let mut worst = f64::INFINITY;
    for angle_deg in [30.0, 60.0, 90.0, 120.0, 150.0, 175.0, -60.0, -120.0f64] {
        for lead_m in [-6.0, 0.0, 6.0] {
            let a = angle_deg.to_radians();
            let (c, s) = (a.cos(), a.sin());
            let boats = [
                boat([-d, 0.0, 0.0], [d, 0.0]),
                boat([-(d + lead_m) * c, -(d + lead_m) * s, a], [d * c, d * s]),
            ];
            let out = sail(&boats, &[], true);
            let name = format!("{angle_deg}° lead {lead_m} m");
            check(&name, &boats, &out, &alone_s(&boats));
            worst = worst.min(out.min_gap_m);
        }
    }
    println!("ENCOUNTER sweep of 24 crossings: min gap {worst:.2} m");
}

/// Robots holding station `spacing_m` apart on a 5 × 5 grid, each on its own heading.
fn field(spacing_m: f64) -> Vec<Neighbour> {
    let mut field = Vec::new();
    for i in -2i32..=2 {
        for j in -2i32..=2 {
            field.push(Neighbour {
                key: 100 + field.len() as u32,
                t_s: 0.0,
                x: f64::from(i) * spacing_m,
                y: f64::from(j) * spacing_m,
                theta: f64::from(i * 7 + j * 3).sin() * PI,
                omega_rad_s: 0.0,
                vx_mps: 0.0,
                vy_mps: 0.0,
                restricted: true,
                intent: None,
            });
        }
    }
    field
}

/// The closest a robot came to the field, over 24 courses across it (6 headings, 4 offsets
/// across the grid), each ending at its goal; with and without the avoidance [m].
fn cross_field(spacing_m: f64) -> (f64, f64) {
    let field = field(spacing_m);
    let l = 3.0 * spacing_m + 40.0;
    let (mut with_m, mut without_m) = (f64::INFINITY, f64::INFINITY);
    for a in (0..6).map(|i| 0.05 + 0.26 * f64::from(i)) {
        for off in (0..4).map(|i| spacing_m * f64::from(i) / 4.0) {
            let (c, s) = (a.cos(), a.sin());
            let start = [-l * c - off * s, -l * s + off * c, a];
            let b = boat(start, [l * c - off * s, l * s + off * c]);
            let out = sail(std::slice::from_ref(&b), &field, true);
            let goal = b.path[0];
            let off_goal = (out.end[0][0] - goal[0]).hypot(out.end[0][1] - goal[1]);
            assert!(
                out.finished_s[0].is_some() && off_goal <= AT_GOAL_M,
                "course {a:.2} rad, {off} m over: ended {off_goal:.1} m off its goal"
            );
            with_m = with_m.min(out.min_gap_m);
            without_m = without_m.min(sail(&[b], &field, false).min_gap_m);
        }
    }
    (with_m, without_m)
}

#[test]
fn crossing_a_field_of_robots_holding_station() {
    // the mothership's queue: robots waiting 40 m apart (the server's `fleet::dock::
    // WAIT_SPACING_M`), crossed by one on its way in. `FIELD_M=20` (or 30) sails the field that
    // far apart instead, prints its figure and fails: 0.00 m at 20 m, 1.61 m at 30 m, 5.02 m at
    // 40 m (release build)
    let spacing_m = std::env::var("FIELD_M").map_or(40.0, |v| v.parse().expect("FIELD_M: metres"));
    let (with_m, without_m) = cross_field(spacing_m);
    println!(
        "ENCOUNTER field {spacing_m} m apart: min gap {with_m:.2} m (without avoidance {without_m:.2} m)"
    );
    assert!(with_m >= DEFAULT_SAFETY_DISTANCE_M, "{with_m:.3} m");
    assert!(
        without_m < DEFAULT_SAFETY_DISTANCE_M,
        "no test: {without_m:.3} m"
    );
}

#[test]
fn a_robot_that_finds_itself_close_to_one_holding_station_on_its_path_gets_round_it() {
    let mut stuck = Vec::new();
    for k in 0..8 {
        let theta = f64::from(k) * PI / 8.0;
        for gap in [2.3, 3.0, 5.0] {
            for (dy, bearing) in [(0.0, 0.0), (1.5, 0.0), (-1.5, 0.0), (0.0, 0.4), (0.0, -0.4)] {
                let holding = Neighbour {
                    key: 9,
                    x: 0.0,
                    y: dy,
                    theta,
                    restricted: true,
                    ..Neighbour::default()
                };
                // bow-on to it at about `gap` (the centres' distance less a half-length and the
                // other's half-extent along the line)
                let half = (HULL_LENGTH_M / 2.0 * theta.cos()).abs()
                    + (HULL_BEAM_M / 2.0 * theta.sin()).abs();
                let start = -(3.0 + gap + half);
                let b = boat([start, 0.0, bearing], [60.0, 0.0]);
                let out = sail(std::slice::from_ref(&b), &[holding], true);
                let s = b.start;
                let from_m = hull_distance_m(&pose(s[0], s[1], s[2]), &pose(0.0, dy, theta));
                let kept_m = from_m.min(DEFAULT_SAFETY_DISTANCE_M) - 0.05;
                let at_goal = (out.end[0][0] - 60.0).hypot(out.end[0][1]) <= AT_GOAL_M;
                if out.finished_s[0].is_none() || !at_goal || out.min_gap_m < kept_m {
                    stuck.push(format!(
                        "θ {theta:.2} gap {from_m:.2} dy {dy} bearing {bearing}: {:?} {:.2} m",
                        out.finished_s[0], out.min_gap_m
                    ));
                }
            }
        }
    }
    assert!(stuck.is_empty(), "{}", stuck.join("\n"));
}
