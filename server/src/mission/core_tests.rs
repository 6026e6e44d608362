//! One test per transition of the mission core: inputs in, state and effects checked. No clock,
//! no store, no fleet: time is a value that the tests move on.

use std::time::{Duration, Instant};

use skimmer_proto::shm::RobotMode;
use skimmer_proto::{Fleet, PlanRequest, PlannerParams, Region, RobotSpec, TrashMap};

use super::*;
use crate::fleet::{FleetCommand, FleetEvent, FleetSnapshot, Health, RobotTelemetry};
use crate::mission::OperatorCommand;
use crate::world::Figures;

const GRACE: Duration = Duration::from_secs(3);

fn specs(n: usize) -> Vec<RobotSpec> {
    (1..=n)
        .map(|i| RobotSpec {
            id: format!("r{i}"),
            capacity_kg: 3.0,
            ..RobotSpec::default()
        })
        .collect()
}

/// A 10 m × 10 m square of 10 kg, 5 m west of the mothership: 4 runs of at most 3 kg.
fn request(robots: &[RobotSpec]) -> PlanRequest {
    PlanRequest {
        map: TrashMap {
            mothership: [-5.0, 0.0],
            regions: vec![Region {
                polygon: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
                holes: vec![],
                density_kg_per_m2: 0.1,
            }],
            ..TrashMap::default()
        },
        fleet: Fleet {
            robots: robots.to_vec(),
        },
        params: PlannerParams::default(),
    }
}

struct T {
    book: Book,
    now: Now,
}

impl T {
    fn new(n: usize) -> T {
        let config = CoreConfig {
            dispatch_grace: GRACE,
            // the tests' square is 10 m across: kept apart, its runs would go one at a time
            // (`runs_near_lanes_still_to_sweep_wait` checks that)
            sweep_clearance_m: 0.0,
            // the tests' robots are all at the origin: `robots_near_one_setting_out_wait`
            // checks the rule
            departure_clearance_m: 0.0,
        };
        let t0 = Instant::now();
        T {
            book: Book::new(&specs(n), config),

            now: Now {
                at: t0,
                unix_ms: 1_000,
            },
        }
    }

    fn advance(&mut self, d: Duration) {
        self.now.at += d;
        self.now.unix_ms += d.as_millis() as i64;
    }

    /// Submits the square to robots `fleet`; returns the mission and its runs' ids by planned
    /// robot and index.
    fn submit(&mut self, fleet: &[&str]) -> (MissionId, Vec<RunRecord>) {
        let req = request(&specs(fleet.len().max(2)));
        let plan = crate::plan::plan(&req).expect("plan");
        let fleet: Vec<String> = fleet.iter().map(|s| s.to_string()).collect();
        let (record, runs) = self.book.prepare(req, plan, fleet, self.now);
        let id = record.id;
        let mut fx = Effects::new();
        self.book.admit(record, runs.clone(), &mut fx);
        (id, runs)
    }

    fn event(&mut self, ev: FleetEvent, snap: &FleetSnapshot) -> Effects {
        let mut fx = Effects::new();
        self.book.on_fleet_event(&ev, snap, self.now, &mut fx);
        fx
    }

    /// Robot `robot` reached waypoint `wp` of `run`.
    fn reached(&mut self, robot: &str, run: RunId, wp: u32) -> Effects {
        let ev = FleetEvent::WaypointReached {
            robot_id: robot.into(),
            run_id: run,
            waypoint: wp,
        };
        self.event(ev, &idle(&[]))
    }

    fn dispatch(&mut self, snap: &FleetSnapshot) -> Effects {
        let mut fx = Effects::new();
        self.book.dispatch(snap, self.now, &mut fx);
        fx
    }

    fn sample(&mut self, snap: &FleetSnapshot) -> Effects {
        let mut fx = Effects::new();
        self.book.sample(snap, self.now, &mut fx);
        fx
    }

    /// What the store would hold of this book.
    fn stored(&self) -> Restored {
        Restored {
            missions: self
                .book
                .missions
                .values()
                .map(|e| e.record.clone())
                .collect(),
            runs: self.book.runs.values().cloned().collect(),
            max_mission_id: self.book.missions.keys().max().map_or(0, |m| m.0),
            max_run_id: self.book.runs.keys().max().map_or(0, |r| r.0),
        }
    }

    fn run(&self, id: RunId) -> &RunRecord {
        &self.book.runs[&id]
    }

    fn busy(&self, robot: &str) -> Option<RunId> {
        self.book.assignment(robot).run_id
    }
}

fn bot(id: &str, mode: RobotMode, at: [f64; 2]) -> RobotTelemetry {
    RobotTelemetry {
        robot_id: id.into(),
        health: Health::Up,
        mode,
        x: at[0],
        y: at[1],
        ..RobotTelemetry::default()
    }
}

fn snap(robots: Vec<RobotTelemetry>) -> FleetSnapshot {
    FleetSnapshot {
        robots,
        ..FleetSnapshot::default()
    }
}

fn idle(ids: &[&str]) -> FleetSnapshot {
    snap(
        ids.iter()
            .map(|id| bot(id, RobotMode::Idle, [-5.0, 0.0]))
            .collect(),
    )
}

/// The StartRun commands in `fx`: (robot, run).
fn starts(fx: &Effects) -> Vec<(String, RunId)> {
    fx.iter()
        .filter_map(|e| match e {
            Effect::Command(FleetCommand::StartRun { robot_id, run }) => {
                Some((robot_id.clone(), run.run_id))
            }
            _ => None,
        })
        .collect()
}

/// The run requeued by `fx` (the remainder of a lost one).
fn requeued(fx: &Effects) -> RunId {
    published(fx)
        .into_iter()
        .find_map(|e| match e {
            MissionEvent::RunRequeued { run_id, .. } => Some(run_id),
            _ => None,
        })
        .expect("requeued")
}

/// r1's hopper found full on run `run`, heading for `waypoint_index`, at (`x`, 1).
fn hopper_full(run: RunId, waypoint_index: u32, x: f64) -> FleetEvent {
    FleetEvent::HopperFull {
        robot_id: "r1".into(),
        run_id: run,
        trash_kg: 3.0,
        waypoint_index,
        x,
        y: 1.0,
    }
}

fn published(fx: &Effects) -> Vec<MissionEvent> {
    fx.iter()
        .filter_map(|e| match e {
            Effect::Publish(m) => Some(m.clone()),
            _ => None,
        })
        .collect()
}

fn stored_kinds(fx: &Effects) -> Vec<String> {
    fx.iter()
        .filter_map(|e| match e {
            Effect::StoreEvent(r) => Some(r.kind.clone()),
            _ => None,
        })
        .collect()
}

fn first_of(runs: &[RunRecord], robot: &str) -> RunId {
    runs.iter()
        .filter(|r| r.planned_robot == robot)
        .min_by_key(|r| r.index)
        .expect("a run for the robot")
        .id
}

#[test]
fn dispatch_gives_each_idle_robot_its_own_first_run_then_others_backlog() {
    let mut t = T::new(2);
    let (m, runs) = t.submit(&["r1", "r2"]);
    assert!(runs.len() >= 4, "{} runs", runs.len());
    let fx = t.dispatch(&idle(&["r1", "r2"]));
    let sent = starts(&fx);
    assert_eq!(
        sent,
        vec![
            ("r1".to_string(), first_of(&runs, "r1")),
            ("r2".to_string(), first_of(&runs, "r2"))
        ]
    );
    assert_eq!(t.book.summary(m).unwrap().status, MissionStatus::Running);
    let ev = published(&fx);
    assert!(matches!(
        ev[0],
        MissionEvent::MissionStatus {
            status: MissionStatus::Running,
            ..
        }
    ));
    // busy robots get nothing more
    assert!(starts(&t.dispatch(&idle(&["r1", "r2"]))).is_empty());
    // r2 finishes and is idle again while r1 flies on: it takes its own next run first
    let r2_first = first_of(&runs, "r2");
    t.event(
        FleetEvent::RunFinished {
            robot_id: "r2".into(),
            run_id: r2_first,
            trash_kg: 2.0,
        },
        &idle(&["r2"]),
    );
    let own: Vec<RunId> = runs
        .iter()
        .filter(|r| r.planned_robot == "r2" && r.id != r2_first)
        .map(|r| r.id)
        .collect();
    let sent = starts(&t.dispatch(&idle(&["r2"])));
    let want = own
        .first()
        .copied()
        .unwrap_or_else(|| first_of(&runs, "r1"));
    assert_eq!(sent, vec![("r2".to_string(), want)]);
}

#[test]
fn runs_near_lanes_still_to_sweep_wait() {
    let mut t = T::new(2);
    t.book.config.sweep_clearance_m = crate::mission::swaths::SWEEP_CLEARANCE_M;
    let (_, runs) = t.submit(&["r1", "r2"]);
    // every lane of the 10 m square is within the clearance of every other: one robot at a time
    let sent = starts(&t.dispatch(&idle(&["r1", "r2"])));
    assert_eq!(sent, vec![("r1".to_string(), first_of(&runs, "r1"))]);
    assert!(starts(&t.dispatch(&idle(&["r2"]))).is_empty());
    // r1 past its last lane (on its way home): its lanes are free, r2 goes
    let first = first_of(&runs, "r1");
    let run = &runs.iter().find(|r| r.id == first).unwrap();
    let last_lane = run.densities.iter().rposition(|d| *d > 0.0).unwrap() as u32;
    t.event(
        FleetEvent::WaypointReached {
            robot_id: "r1".into(),
            run_id: first,
            waypoint: last_lane + 1,
        },
        &idle(&["r2"]),
    );
    let sent = starts(&t.dispatch(&idle(&["r2"])));
    assert_eq!(sent, vec![("r2".to_string(), first_of(&runs, "r2"))]);
}

#[test]
fn robots_near_one_setting_out_wait() {
    let mut t = T::new(4);
    t.book.config.departure_clearance_m = crate::mission::dispatch::DEPARTURE_CLEARANCE_M;
    let (_, runs) = t.submit(&["r1", "r2", "r3", "r4"]);
    // parked 10 m apart on a line (r4 40 m from r1): in one round r1 and r4 set out, r2 and r3
    // (within 30 m of r1) wait
    let at = |i: u32| [10.0 * f64::from(i), 0.0];
    let parked = |ids: &[u32]| {
        snap(
            ids.iter()
                .map(|&i| bot(&format!("r{i}"), RobotMode::Idle, at(i)))
                .collect(),
        )
    };
    let mut s = parked(&[1, 2, 3, 4]);
    let sent = starts(&t.dispatch(&s));
    let sent_to: Vec<&str> = sent.iter().map(|(r, _)| r.as_str()).collect();
    assert_eq!(sent_to, ["r1", "r4"]);
    // r1 and r4 took their runs but have not moved yet: still nobody else goes
    assert!(starts(&t.dispatch(&s)).is_empty());
    // r1 transiting 25 m out, r4 still idle on its spot: r2 (27 m from r1) waits, r3 too (by r4)
    s.robots[0] = bot("r1", RobotMode::Transiting, [10.0, 25.0]);
    assert!(starts(&t.dispatch(&s)).is_empty());
    // r4 away, r1 farther: r2 goes, r3 (10 m from r2, sent this round) waits
    s.robots[0] = bot("r1", RobotMode::Transiting, [10.0, 60.0]);
    s.robots[3] = bot("r4", RobotMode::Transiting, [40.0, 60.0]);
    let sent = starts(&t.dispatch(&s));
    assert_eq!(sent, vec![("r2".to_string(), first_of(&runs, "r2"))]);
    // a robot moving near it holds one back as well, whatever its mode (one going to park)
    s.robots[1] = bot("r2", RobotMode::Transiting, [20.0, 60.0]);
    let mut drifting_by = bot("r9", RobotMode::Idle, [30.0, 12.0]);
    drifting_by.v_x = 0.5;
    s.robots.push(drifting_by);
    assert!(starts(&t.dispatch(&s)).is_empty());
    s.robots.pop();
    // one sweeping (restricted: kept clear of by the avoidance) does not
    let mut sweeping_by = bot("r9", RobotMode::Sweeping, [30.0, 12.0]);
    sweeping_by.v_x = 2.0;
    s.robots.push(sweeping_by);
    // r3 under way itself, near the mothership (on its way out of the berth): it waits until
    // it is clear of the dock, or at rest
    s.robots[2] = bot("r3", RobotMode::Idle, [-10.0, -20.0]);
    s.robots[2].v_y = -1.0;
    assert!(starts(&t.dispatch(&s)).is_empty());
    // at rest over ground, holding station into a current: 0.4 m/s through the water
    s.robots[2].v_y = 0.0;
    s.robots[2].theta = 0.0;
    s.robots[2].v_x = 0.4;
    s.robots[2].current_estimate = crate::fleet::CurrentEstimate {
        east_mps: -0.4,
        north_mps: 0.0,
    };
    let sent = starts(&t.dispatch(&s));
    assert_eq!(sent, vec![("r3".to_string(), first_of(&runs, "r3"))]);
}

#[test]
fn dispatch_skips_robots_not_up_not_idle_not_in_the_fleet_or_held() {
    let mut t = T::new(3);
    t.submit(&["r1", "r2"]);
    // r3 is not in the mission's fleet, r2 is starting, r1 is unloading
    let mut s = snap(vec![
        bot("r1", RobotMode::Unloading, [-5.0, 0.0]),
        bot("r2", RobotMode::Idle, [-5.0, 0.0]),
        bot("r3", RobotMode::Idle, [-5.0, 0.0]),
    ]);
    s.robots[1].health = Health::Starting;
    assert!(starts(&t.dispatch(&s)).is_empty());
    // every mode but idle keeps a robot from a run
    for mode in [
        RobotMode::Transiting,
        RobotMode::Sweeping,
        RobotMode::Returning,
        RobotMode::Unloading,
        RobotMode::Paused,
        RobotMode::LinkLost,
    ] {
        let s = snap(vec![bot("r1", mode, [-5.0, 0.0])]);
        assert!(starts(&t.dispatch(&s)).is_empty(), "{mode:?}");
    }
    // a robot the core does not know (not in the fleet it was built for) is ignored
    let s = snap(vec![bot("stranger", RobotMode::Idle, [-5.0, 0.0])]);
    assert!(starts(&t.dispatch(&s)).is_empty());
    assert_eq!(starts(&t.dispatch(&idle(&["r1"]))).len(), 1);
}

#[test]
fn a_lost_robot_s_remainder_is_requeued_from_its_last_position_and_flown_by_another() {
    let mut t = T::new(2);
    let (m, runs) = t.submit(&["r1", "r2"]);
    let fx = t.dispatch(&idle(&["r1"]));
    let run = starts(&fx)[0].1;
    let started = t.event(
        FleetEvent::RunStarted {
            robot_id: "r1".into(),
            run_id: run,
        },
        &idle(&[]),
    );
    assert_eq!(t.run(run).status, RunStatus::Active);
    assert_eq!(stored_kinds(&started), vec!["run_started", "run_status"]);
    t.reached("r1", run, 2);
    assert_eq!(t.run(run).last_waypoint, 2);
    // the robot is sampled mid-lane, then lost while heading for waypoint 3
    let mut at = bot("r1", RobotMode::Sweeping, [4.0, 1.0]);
    at.run_id = Some(run);
    t.sample(&snap(vec![at.clone()]));
    // the snapshot published with the loss still shows where it was
    let fx = t.event(
        FleetEvent::RobotLost {
            robot_id: "r1".into(),
            run_id: Some(run),
            waypoint_index: 3,
            trash_on_board_kg: 0.7,
            detected_after_ms: 400.0,
        },
        &snap(vec![at]),
    );
    let lost = t.run(run);
    assert_eq!(lost.status, RunStatus::Lost);
    assert_eq!(t.busy("r1"), None);
    let ev = published(&fx);
    let requeued = match ev.as_slice() {
        [
            MissionEvent::RunStatus {
                status: RunStatus::Lost,
                robot_id: Some(r),
                ..
            },
            MissionEvent::RunRequeued {
                lost_run_id,
                run_id,
                ..
            },
        ] if r == "r1" && *lost_run_id == run => *run_id,
        other => panic!("{other:?}"),
    };
    let rem = t.run(requeued).clone();
    let orig = runs.iter().find(|r| r.id == run).unwrap();
    assert_eq!(rem.parent_run, Some(run));
    assert_eq!(rem.planned_robot, "r1");
    assert_eq!(rem.waypoints[0], [-5.0, 0.0], "starts at the mothership");
    assert_eq!(rem.waypoints[1], [4.0, 1.0], "then where the robot was");
    assert_eq!(rem.waypoints[2..], orig.waypoints[3..]);
    assert_eq!(rem.waypoints.len(), rem.densities.len());
    assert!(
        fx.iter()
            .any(|e| matches!(e, Effect::InsertRun(r) if r.id == requeued))
    );
    // the mission is not done while the remainder waits; r2 takes its own run, then r1 (back,
    // idle) takes its own remainder first
    assert_eq!(t.book.summary(m).unwrap().status, MissionStatus::Running);
    let sent = starts(&t.dispatch(&idle(&["r1"])));
    assert_eq!(sent, vec![("r1".to_string(), requeued)]);
}

#[test]
fn a_dispatched_run_never_started_is_queued_again_as_it_was() {
    let mut t = T::new(1);
    let (_, runs) = t.submit(&["r1"]);
    let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
    let fx = t.event(
        FleetEvent::CommandRejected {
            robot_id: "r1".into(),
            command: 1,
        },
        &idle(&["r1"]),
    );
    assert_eq!(t.run(run).status, RunStatus::Queued);
    assert_eq!(t.run(run).flown_by, None);
    assert!(published(&fx).is_empty(), "no lost run, nothing requeued");
    assert_eq!(t.book.runs.len(), runs.len());
    // and it goes out again
    assert_eq!(
        starts(&t.dispatch(&idle(&["r1"]))),
        vec![("r1".into(), run)]
    );
}

#[test]
fn restart_recovery_gives_runs_back_to_their_robots_and_requeues_the_rest() {
    let mut t = T::new(2);
    t.submit(&["r1", "r2"]);
    let sent = starts(&t.dispatch(&idle(&["r1", "r2"])));
    let (r1_run, r2_run) = (sent[0].1, sent[1].1);
    for (robot, run, wp) in [("r1", r1_run, 2), ("r2", r2_run, 1)] {
        t.reached(robot, run, wp);
    }
    // what the store would hold; a new mothership (r3 gone from its fleet) takes it up
    let stored = t.stored();
    let mut u = T::new(2);
    u.now = t.now;
    u.book.restore(stored, u.now);
    assert_eq!(u.busy("r1"), Some(r1_run));
    assert_eq!(u.busy("r2"), Some(r2_run));
    let mut fx = Effects::new();
    u.book.requeue_orphans(u.now, &mut fx);
    assert!(fx.is_empty(), "both runs have their robot");
    // r1 still flies its run; r2 shows idle without its run: within the grace nothing happens
    let mut r1 = bot("r1", RobotMode::Sweeping, [3.0, 1.0]);
    r1.run_id = Some(r1_run);
    let s = snap(vec![r1, bot("r2", RobotMode::Idle, [-5.0, 0.0])]);
    assert!(published(&u.sample(&s)).is_empty());
    u.advance(GRACE);
    assert!(published(&u.sample(&s)).is_empty(), "exactly at the grace");
    u.advance(Duration::from_millis(1));
    let fx = u.sample(&s);
    assert_eq!(u.run(r2_run).status, RunStatus::Lost);
    assert_eq!(u.run(r1_run).status, RunStatus::Active);
    let rem = requeued(&fx);
    assert!(
        rem.0 > t.book.runs.keys().max().unwrap().0,
        "new ids follow the stored ones"
    );
    assert_eq!(u.run(rem).waypoints[1..], t.run(r2_run).waypoints[1..]);
}

#[test]
fn restart_recovery_requeues_a_run_whose_robot_left_the_fleet() {
    let mut t = T::new(2);
    t.submit(&["r1", "r2"]);
    let sent = starts(&t.dispatch(&idle(&["r1", "r2"])));
    let r2_run = sent[1].1;
    let stored = t.stored();
    let mut u = T::new(1); // r2 is not in the new fleet
    u.book.restore(stored, u.now);
    let mut fx = Effects::new();
    u.book.requeue_orphans(u.now, &mut fx);
    assert_eq!(u.run(r2_run).status, RunStatus::Queued, "never started");
    assert_eq!(u.busy("r1"), Some(sent[0].1));
}

#[test]
fn cancel_during_a_loss_requeues_nothing() {
    let mut t = T::new(2);
    let (m, runs) = t.submit(&["r1", "r2"]);
    let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
    t.reached("r1", run, 2);
    let mut fx = Effects::new();
    t.book.cancel(m, t.now, &mut fx).unwrap();
    assert!(fx.iter().any(
        |e| matches!(e, Effect::Command(FleetCommand::ReturnHome { robot_id }) if robot_id == "r1")
    ));
    assert!(
        t.book
            .runs
            .values()
            .all(|r| r.status == RunStatus::Cancelled)
    );
    // the robot is lost on its way home
    let fx = t.event(
        FleetEvent::RobotLost {
            robot_id: "r1".into(),
            run_id: Some(run),
            waypoint_index: 3,
            trash_on_board_kg: 0.4,
            detected_after_ms: 400.0,
        },
        &idle(&[]),
    );
    assert!(published(&fx).is_empty(), "{fx:?}");
    assert_eq!(t.book.runs.len(), runs.len(), "no remainder");
    assert_eq!(t.busy("r1"), None);
    assert_eq!(t.book.summary(m).unwrap().status, MissionStatus::Cancelled);
    // a second cancel is refused, and nothing is dispatched
    let mut fx = Effects::new();
    assert!(matches!(
        t.book.cancel(m, t.now, &mut fx),
        Err(MissionError::Terminal(..))
    ));
    assert!(starts(&t.dispatch(&idle(&["r1", "r2"]))).is_empty());
}

#[test]
fn return_holds_a_robot_at_home_until_resume() {
    let mut t = T::new(1);
    let mut fx = Effects::new();
    t.book
        .operator("r1", OperatorCommand::Return, &mut fx)
        .unwrap();
    assert!(matches!(
        fx[0],
        Effect::Command(FleetCommand::ReturnHome { .. })
    ));
    assert!(t.book.assignment("r1").held);
    t.submit(&["r1"]);
    assert!(starts(&t.dispatch(&idle(&["r1"]))).is_empty(), "held");
    // a pause neither holds nor releases
    let mut fx = Effects::new();
    t.book
        .operator("r1", OperatorCommand::Pause, &mut fx)
        .unwrap();
    assert!(matches!(
        fx.as_slice(),
        [Effect::Command(FleetCommand::Pause { .. })]
    ));
    assert!(t.book.assignment("r1").held);
    let mut fx = Effects::new();
    t.book
        .operator("r1", OperatorCommand::Resume, &mut fx)
        .unwrap();
    assert!(matches!(
        fx[0],
        Effect::Command(FleetCommand::Resume { .. })
    ));
    assert!(!t.book.assignment("r1").held);
    assert_eq!(starts(&t.dispatch(&idle(&["r1"]))).len(), 1);
    assert!(matches!(
        t.book.operator("nobody", OperatorCommand::Pause, &mut fx),
        Err(MissionError::UnknownRobot(_))
    ));
}

#[test]
fn an_aborted_run_after_return_is_requeued_from_where_the_robot_was() {
    let mut t = T::new(1);
    t.submit(&["r1"]);
    let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
    let mut fx = Effects::new();
    t.book
        .operator("r1", OperatorCommand::Return, &mut fx)
        .unwrap();
    let mut at = bot("r1", RobotMode::Returning, [6.0, 1.0]);
    at.waypoint_index = 2;
    let fx = t.event(
        FleetEvent::Aborted {
            robot_id: "r1".into(),
            run_id: run,
            trash_kg: 0.5,
        },
        &snap(vec![at]),
    );
    assert_eq!(t.run(run).status, RunStatus::Lost);
    let rem = requeued(&fx);
    // where the robot was, on the lane it was heading along (waypoint 1 → 2), moved back by the
    // plan's lane extension (2 × l_min = 3 m) for the robot that takes the rest over
    let orig = t.run(run).clone();
    let (a, b) = (orig.waypoints[1], orig.waypoints[2]);
    let p = t.run(rem).waypoints[1];
    assert!(
        (p[1] - a[1]).abs() < 1e-9 && (b[1] - a[1]).abs() < 1e-9,
        "{p:?} on the lane {a:?}→{b:?}"
    );
    assert!((p[0] - (6.0 - 3.0)).abs() < 1e-9, "{p:?}");
}

#[test]
fn a_full_hopper_sends_the_robot_home_and_requeues_the_rest_from_where_it_filled() {
    let mut t = T::new(1);
    let (m, _) = t.submit(&["r1"]);
    let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
    t.reached("r1", run, 2);
    let full = hopper_full(run, 3, 6.0);
    let fx = t.event(full.clone(), &idle(&[]));
    assert_eq!(stored_kinds(&fx)[0], "hopper_full");
    assert!(matches!(&fx[0], Effect::StoreEvent(r) if r.mission_id == Some(m.0)));
    assert!(fx.iter().any(
        |e| matches!(e, Effect::Command(FleetCommand::ReturnHome { robot_id }) if robot_id == "r1")
    ));
    assert_eq!(t.run(run).status, RunStatus::Lost);
    assert_eq!(t.busy("r1"), None);
    let rem = requeued(&fx);
    assert_eq!(t.run(rem).waypoints[1], [6.0, 1.0], "from where it filled");
    // the same event again (a late duplicate) changes nothing
    let fx = t.event(full, &idle(&[]));
    assert!(
        !fx.iter().any(|e| matches!(e, Effect::Command(_))),
        "{fx:?}"
    );
}

#[test]
fn a_hopper_that_filled_before_the_robot_s_last_progress_is_requeued_from_where_it_filled() {
    // the world swept a gap in the state stream (a mothership restart) and found the hopper
    // full on the lane towards waypoint 3, while the robot, full, had flown on to waypoint 5
    let mut t = T::new(1);
    t.submit(&["r1"]);
    let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
    t.reached("r1", run, 4);
    let full = hopper_full(run, 3, 6.0);
    let fx = t.event(full, &idle(&[]));
    let rem = requeued(&fx);
    let lost = t.run(run).waypoints.clone();
    let rest = &t.run(rem).waypoints;
    assert_eq!(rest[1], [6.0, 1.0], "from where it filled: {rest:?}");
    assert_eq!(
        &rest[2..],
        &lost[3..],
        "then the lost run's path from waypoint 3 on"
    );
}

#[test]
fn the_last_run_finished_makes_the_mission_done_with_its_figures() {
    let mut t = T::new(1);
    let (m, runs) = t.submit(&["r1"]);
    for k in 0..runs.len() {
        let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
        // the world's figures, as the shell copies them in before each input
        let f = Figures {
            initial_kg: 10.0,
            remaining_kg: 10.0 - 2.0 * (k + 1) as f64,
            on_board_kg: 0.5,
            unloaded_kg: 2.0 * (k + 1) as f64 - 0.5,
            swept_area_fraction: 0.5,
            drift_m: [0.0; 2],
        };
        t.book.set_figures(m, f);
        let fx = t.event(
            FleetEvent::RunFinished {
                robot_id: "r1".into(),
                run_id: run,
                trash_kg: 2.25,
            },
            &idle(&["r1"]),
        );
        let done = published(&fx).iter().any(|e| {
            matches!(
                e,
                MissionEvent::MissionStatus {
                    status: MissionStatus::Done,
                    ..
                }
            )
        });
        assert_eq!(done, k + 1 == runs.len(), "run {k}");
        if done {
            assert!(fx.iter().any(|e| matches!(e,
                Effect::UpdateMission { status: MissionStatus::Done, trash_collected_kg, covered_fraction, .. }
                    if *trash_collected_kg == f.collected_kg() && *covered_fraction == f.covered_fraction())));
        }
        assert_eq!(t.run(run).status, RunStatus::Finished);
        assert_eq!(t.run(run).last_waypoint, t.run(run).last_index());
    }
    let s = t.book.summary(m).unwrap();
    assert_eq!(s.status, MissionStatus::Done);
    assert_eq!(s.runs_finished, runs.len());
    let total = 2.0 * runs.len() as f64;
    assert!((s.trash_collected_kg - total).abs() < 1e-9);
    assert!((s.covered_fraction - total / 10.0).abs() < 1e-9);
}

#[test]
fn a_start_the_fleet_refused_goes_back_to_the_queue() {
    let mut t = T::new(1);
    t.submit(&["r1"]);
    let run = starts(&t.dispatch(&idle(&["r1"])))[0].1;
    let mut fx = Effects::new();
    t.book.start_failed(run, "r1", &mut fx);
    assert_eq!(t.run(run).status, RunStatus::Queued);
    assert_eq!(t.busy("r1"), None);
    assert_eq!(
        starts(&t.dispatch(&idle(&["r1"]))),
        vec![("r1".into(), run)]
    );
}
