//! The world's rules, on a 10 m × 10 m field of 0.1 kg/m² (1 m cells, 10 kg) swept by 2 m
//! intakes. Each test would fail on the plan-credited collection this replaced: there a robot
//! was credited its lane's planned mass from its progress along the lane, whoever had been there
//! and wherever the robot really was.

use super::*;
use crate::plan::geometry::dist;
use skimmer_proto::{Region, TrashMap};

const MS: MissionId = MissionId(1);
/// mothership (-5, 1) → lane y = 1 → turn → lane y = 3 → home
const RUN: [[f64; 2]; 5] = [
    [-5.0, 1.0],
    [0.0, 1.0],
    [10.0, 1.0],
    [10.0, 3.0],
    [0.0, 3.0],
];
const DENS: [f32; 5] = [0.0, 0.1, 0.0, 0.1, 0.0];

fn field() -> TrashField {
    TrashField::new(
        &TrashMap {
            mothership: [-5.0, 1.0],
            regions: vec![Region {
                polygon: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
                holes: vec![],
                density_kg_per_m2: 0.1,
            }],
            ..TrashMap::default()
        },
        1000,
    )
}

fn world(robots: &[(&str, f64)]) -> World {
    let specs: Vec<RobotSpec> = robots
        .iter()
        .map(|&(id, capacity_kg)| RobotSpec {
            id: id.into(),
            capacity_kg,
            intake_width_m: 2.0,
            ..RobotSpec::default()
        })
        .collect();
    let mut w = World::new(&specs, DEFAULT_TRACK_PERIOD_S);
    w.add_mission(MS, field());
    w
}

/// A robot's states along `a → b` every `step_m`, in `mode`, heading for `target` of run 7.
struct Fly {
    slot: usize,
    t_s: f64,
    odo_m: f64,
    run: u64,
    /// unloads begun, and the last mode (an unload begins when the mode becomes `unloading`)
    unloads: u32,
    mode: RobotMode,
    /// the trash's frame drifts at this [m/s] from sim time 0: the robot's states are over
    /// ground, at the frame's point + the drift, and say how far it drifted
    drift_mps: [f64; 2],
}

impl Fly {
    fn new(slot: usize) -> Fly {
        Fly {
            slot,
            t_s: 0.0,
            odo_m: 0.0,
            run: 7,
            unloads: 0,
            mode: RobotMode::Idle,
            drift_mps: [0.0; 2],
        }
    }

    /// The state at `p` in the trash's frame.
    fn state(&self, p: [f64; 2], mode: RobotMode, target: u32) -> RobotState {
        let d = [self.drift_mps[0] * self.t_s, self.drift_mps[1] * self.t_s];
        RobotState {
            x: p[0] + d[0],
            y: p[1] + d[1],
            drift_x_m: d[0],
            drift_y_m: d[1],
            mode: mode as u32,
            run_id: self.run,
            waypoint_index: target,
            sim_time_s: self.t_s,
            distance_m: self.odo_m,
            energy_j: self.odo_m * 100.0,
            unloads: self.unloads,
            ..RobotState::default()
        }
    }

    fn at(&mut self, w: &mut World, p: [f64; 2], mode: RobotMode, target: u32) -> Vec<HopperFull> {
        if mode == RobotMode::Unloading && self.mode != RobotMode::Unloading {
            self.unloads += 1;
        }
        self.mode = mode;
        let s = self.state(p, mode, target);
        w.observe(self.slot, &s, mode, 0).into_iter().collect()
    }

    /// Flies [`RUN`]'s lane 1, the turn and lane 2 as far as `x_end`, sweeping, one state every
    /// `every_s`.
    fn lanes(&mut self, w: &mut World, x_end: f64, every_s: f64) {
        let sweep = RobotMode::Sweeping;
        self.line(w, [0.0, 1.0], [10.0, 1.0], sweep, 2, every_s);
        self.line(w, [10.0, 1.0], [10.0, 3.0], sweep, 3, every_s);
        self.line(w, [10.0, 3.0], [x_end, 3.0], sweep, 4, every_s);
    }

    /// Flies `a → b` at 2 m/s, one state every `every_s` of sim time.
    fn line(
        &mut self,
        w: &mut World,
        a: [f64; 2],
        b: [f64; 2],
        mode: RobotMode,
        target: u32,
        every_s: f64,
    ) -> Vec<HopperFull> {
        let len = dist(a, b);
        let n = ((len / (2.0 * every_s)).ceil() as usize).max(1);
        let mut full = Vec::new();
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            if k > 0 {
                self.t_s += len / n as f64 / 2.0;
                self.odo_m += len / n as f64;
            }
            full.extend(self.at(w, p, mode, target));
        }
        full
    }
}

fn check_conserved(w: &World) -> Figures {
    let f = w.figures(MS).unwrap();
    assert!(f.conservation_error_kg().abs() < 1e-9, "{f:?}");
    let m = w.mission(MS).unwrap();
    assert!((m.field.remaining_kg() - f.remaining_kg).abs() < 1e-9);
    f
}

#[test]
fn a_robot_aborted_halfway_along_a_lane_took_only_what_its_intake_passed_over() {
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.line(
        &mut w,
        [0.0, 1.0],
        [5.0, 1.0],
        RobotMode::Sweeping,
        2,
        0.005,
    );
    // the Abort: idle where it is, no run
    a.run = 0;
    a.at(&mut w, [5.0, 1.0], RobotMode::Idle, 0);
    let f = check_conserved(&w);
    // cells of rows y = 0.5 and 1.5 with centres x = 0.5 … 4.5, and the 5.5 ones within 1 m of
    // (5, 1): 0.5² + 0.5² < 1 → 2 × 6 cells × 0.1 kg
    assert!((f.collected_kg() - 1.2).abs() < 1e-9, "{f:?}");
    assert!((f.remaining_kg - 8.8).abs() < 1e-9);
    assert!((w.on_board_kg("a") - 1.2).abs() < 1e-9);
    // what it did not pass over is still in the world, for the run's remainder
    let m = w.mission(MS).unwrap();
    let i = m.field.nx + 8; // (8.5, 1.5)
    assert!((m.field.mass_kg[i] - 0.1).abs() < 1e-12);
}

#[test]
fn two_robots_over_the_same_cells_collect_them_once() {
    let mut w = world(&[("a", 100.0), ("b", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    w.register_run(RunId(8), MS, &RUN, &DENS);
    let (mut a, mut b) = (Fly::new(0), Fly::new(1));
    b.run = 8;
    a.line(
        &mut w,
        [0.0, 1.0],
        [10.0, 1.0],
        RobotMode::Sweeping,
        2,
        0.005,
    );
    b.line(
        &mut w,
        [0.0, 1.0],
        [10.0, 1.0],
        RobotMode::Sweeping,
        2,
        0.005,
    );
    let f = check_conserved(&w);
    assert!(
        (f.collected_kg() - 2.0).abs() < 1e-9,
        "one lane's 2 kg: {f:?}"
    );
    assert!((w.on_board_kg("a") - 2.0).abs() < 1e-9);
    assert_eq!(w.on_board_kg("b"), 0.0, "nothing left where a had been");
    let t = w.tallies(MS);
    assert_eq!(t["b"].collected_kg, 0.0);
    assert!((t["b"].distance_m - 10.0).abs() < 1e-9);
}

#[test]
fn a_robot_pushed_off_its_lane_collects_less_than_the_plan() {
    let mut w = world(&[("a", 100.0)]);
    // planned: the top lane y = 9, 2 kg; the current holds it 1.5 m north, half off the field
    let run = [[-5.0, 9.0], [0.0, 9.0], [10.0, 9.0], [-5.0, 9.0]];
    let dens = [0.0, 0.1, 0.0, 0.0];
    w.register_run(RunId(7), MS, &run, &dens);
    let mut a = Fly::new(0);
    let (transit, sweep) = (RobotMode::Transiting, RobotMode::Sweeping);
    a.line(&mut w, [-5.0, 10.5], [0.0, 10.5], transit, 1, 0.005);
    a.line(&mut w, [0.0, 10.5], [10.0, 10.5], sweep, 2, 0.005);
    let f = check_conserved(&w);
    // only the row y = 9.5 lies within 1 m of its path
    assert!((f.collected_kg() - 1.0).abs() < 1e-9, "{f:?}");
}

#[test]
fn a_full_hopper_says_so_once_and_leaves_the_rest_floating() {
    let mut w = world(&[("a", 0.75)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    let full = a.line(
        &mut w,
        [0.0, 1.0],
        [10.0, 1.0],
        RobotMode::Sweeping,
        2,
        0.005,
    );
    assert_eq!(full.len(), 1, "{full:?}");
    assert_eq!(full[0].run_id, RunId(7));
    assert!((full[0].trash_kg - 0.75).abs() < 1e-12);
    assert!(
        full[0].at[0] < 4.0,
        "filled after 7.5 cells: {:?}",
        full[0].at
    );
    let f = check_conserved(&w);
    assert!((f.on_board_kg - 0.75).abs() < 1e-12);
    assert!((f.remaining_kg - 9.25).abs() < 1e-9);
    // home and unloaded: on board → unloaded
    a.line(
        &mut w,
        [10.0, 1.0],
        [-5.0, 1.0],
        RobotMode::Returning,
        4,
        0.005,
    );
    a.at(&mut w, [-5.0, 1.0], RobotMode::Unloading, 4);
    let f = check_conserved(&w);
    assert_eq!((f.on_board_kg, f.unloaded_kg), (0.0, 0.75));
    assert_eq!(w.on_board_kg("a"), 0.0);
}

#[test]
fn the_same_path_gives_the_same_figures_at_any_state_rate() {
    // every control step (real time), every 4th (headless), at 20 Hz (a remote link)
    let mut got = Vec::new();
    for every_s in [0.005, 0.02, 0.05] {
        let mut w = world(&[("a", 100.0)]);
        w.register_run(RunId(7), MS, &RUN, &DENS);
        let mut a = Fly::new(0);
        a.line(
            &mut w,
            [0.0, 1.0],
            [10.0, 1.0],
            RobotMode::Sweeping,
            2,
            every_s,
        );
        a.line(
            &mut w,
            [10.0, 1.0],
            [10.0, 3.0],
            RobotMode::Sweeping,
            3,
            every_s,
        );
        a.line(
            &mut w,
            [10.0, 3.0],
            [0.0, 3.0],
            RobotMode::Sweeping,
            4,
            every_s,
        );
        got.push(check_conserved(&w));
        // the odometer's 22 m and 11 s, whichever states took the quick way
        let t = w.tallies(MS)["a"];
        assert!(
            (t.distance_m - 22.0).abs() < 1e-9 && (t.sim_time_s - 11.0).abs() < 1e-9,
            "{every_s} s: {t:?}"
        );
        assert!((t.energy_j - 2200.0).abs() < 1e-6, "{t:?}");
    }
    for f in &got[1..] {
        assert!(
            (f.collected_kg() - got[0].collected_kg()).abs() < 1e-9,
            "{got:?}"
        );
        assert_eq!(f.swept_area_fraction, got[0].swept_area_fraction);
    }
    // rows 0.5 … 3.5 (and the turn's x = 9.5 column beyond): 4 rows × 10 cells
    assert!((got[0].collected_kg() - 4.0).abs() < 1e-9, "{:?}", got[0]);
}

#[test]
fn a_hopper_that_fills_in_a_gap_of_the_stream_says_where_it_filled() {
    let mut w = world(&[("a", 0.75)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    assert!(a.at(&mut w, [0.5, 1.0], RobotMode::Sweeping, 2).is_empty());
    // nothing heard while it flew on to lane 2 (a mothership restart): its hopper filled on
    // lane 1, after 7.5 cells, at x = 3.5
    a.t_s += 10.0;
    a.odo_m += 20.0;
    let full = a.at(&mut w, [5.0, 3.0], RobotMode::Sweeping, 4);
    assert_eq!(full.len(), 1, "{full:?}");
    assert_eq!(full[0].waypoint_index, 2, "on lane 1: {full:?}");
    assert!(
        (full[0].at[0] - 3.5).abs() < 1e-9 && (full[0].at[1] - 1.0).abs() < 1e-9,
        "{full:?}"
    );
    // the cells after it, on lane 1 and beyond, are all still there
    check_conserved(&w);
    let m = w.mission(MS).unwrap();
    for i in 0..m.field.nx * m.field.ny {
        let c = m.field.centre(i);
        if c[0] > 4.0 || c[1] > 2.0 {
            assert_eq!(m.field.mass_kg[i], 0.1, "cell {c:?}");
        }
    }
}

#[test]
fn a_gap_in_the_stream_is_swept_along_the_run_s_path() {
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.at(&mut w, [2.0, 1.0], RobotMode::Sweeping, 2);
    // nothing heard while it finished lane 1, turned, and flew half of lane 2
    a.t_s += 10.0;
    a.odo_m += 20.0;
    a.at(&mut w, [5.0, 3.0], RobotMode::Sweeping, 4);
    let f = check_conserved(&w);
    let straight = field()
        .sweep([2.0, 1.0], [5.0, 3.0], 2.0, f64::INFINITY, 0)
        .kg;
    // (2,1)→(10,1): 2 rows × 9 cells, →(10,3) and →(5,3): rows 2.5, 3.5 from x = 4.5 on … well
    // more than the straight chord would take
    assert!(
        f.collected_kg() > 2.0 * straight,
        "{f:?} vs chord {straight}"
    );
    assert!(f.collected_kg() > 2.5, "{f:?}");
}

#[test]
fn replaying_the_recorded_tracks_rebuilds_the_world() {
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.line(
        &mut w,
        [-5.0, 1.0],
        [0.0, 1.0],
        RobotMode::Transiting,
        1,
        0.005,
    );
    a.lanes(&mut w, 4.0, 0.005);
    let live = check_conserved(&w);
    let tracks = w.take_tracks();
    // every track period of sim time and at each change of mode or target, not every state
    assert!(tracks.len() < 30, "{} samples", tracks.len());
    let mut w2 = world(&[("a", 100.0)]);
    let run = |id: RunId| (id == RunId(7)).then(|| (MS, RUN.to_vec(), DENS.to_vec()));
    w2.replay(&tracks, &run, &|_| RunFate::InFlight);
    let f = check_conserved(&w2);
    // all but what the intake passed over after the last sample (at most a track period:
    // 2 m/s × 2 s = 4 m of lane, 0.8 kg); the robot's next live state sweeps that from the last
    // sample on
    let period_m = 2.0 * DEFAULT_TRACK_PERIOD_S;
    let behind = live.collected_kg() - f.collected_kg();
    assert!(
        (-1e-9..=period_m * 0.2 + 1e-9).contains(&behind),
        "replayed {f:?} live {live:?}"
    );
    let (t1, t2) = (w.tallies(MS)["a"], w2.tallies(MS)["a"]);
    assert!(t1.distance_m - t2.distance_m < period_m + 1e-9 && t2.distance_m > 0.0);
    // the robot goes on where the replay left it: the rest of lane 2
    a.line(
        &mut w2,
        [4.0, 3.0],
        [0.0, 3.0],
        RobotMode::Sweeping,
        4,
        0.005,
    );
    let f = check_conserved(&w2);
    assert!((f.collected_kg() - 4.0).abs() < 1e-9, "{f:?}");
}

#[test]
fn a_finished_run_whose_last_samples_were_lost_is_replayed_to_its_end_and_unloaded() {
    // the crash came after the run's end was stored but before its last track samples were:
    // the tracks stop 4 m into lane 2
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.lanes(&mut w, 6.0, 0.005);
    let tracks = w.take_tracks();
    let run = |id: RunId| (id == RunId(7)).then(|| (MS, RUN.to_vec(), DENS.to_vec()));
    let replayed = |fate: RunFate| {
        let mut w2 = world(&[("a", 100.0)]);
        w2.replay(&tracks, &run, &|_| fate);
        check_conserved(&w2)
    };
    let f = replayed(RunFate::Finished);
    assert!((f.collected_kg() - 4.0).abs() < 1e-9, "{f:?}");
    assert_eq!(f.on_board_kg, 0.0, "and unloaded");
    // a run lost there was not flown on: its remainder sweeps the rest
    let f = replayed(RunFate::Over);
    assert!(f.collected_kg() < 3.5, "{f:?}");
}

#[test]
fn a_run_first_seen_under_way_is_swept_from_its_start() {
    // a mothership restarted before any track of the run was stored: the first state it hears
    // is mid-run, heading for waypoint 4
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.at(&mut w, [5.0, 3.0], RobotMode::Sweeping, 4);
    let f = check_conserved(&w);
    // lane 1 whole (2 kg), the turn, and lane 2 from x = 10 back to 5
    assert!(f.collected_kg() > 3.0 && f.collected_kg() < 4.0, "{f:?}");
}

#[test]
fn a_run_that_ended_in_a_gap_of_the_stream_is_swept_to_its_end() {
    // the mothership was down while the robot finished lane 2, went home and unloaded: its next
    // state is idle, with no run and one more unload
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.lanes(&mut w, 6.0, 0.005);
    a.run = 0;
    a.odo_m += 20.0;
    a.unloads += 1;
    a.at(&mut w, [-5.0, 1.0], RobotMode::Idle, 0);
    let f = check_conserved(&w);
    assert!((f.collected_kg() - 4.0).abs() < 1e-9, "{f:?}");
    assert_eq!(f.on_board_kg, 0.0, "and unloaded");
}

#[test]
fn a_gap_that_ends_near_where_it_began_is_still_swept_along_the_path() {
    // 30 s unheard: down lane 1 to its end, the turn, and lane 2 back to just above the start
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.at(&mut w, [9.0, 1.0], RobotMode::Sweeping, 2);
    a.t_s += 30.0;
    a.odo_m += 60.0;
    a.at(&mut w, [9.0, 2.5], RobotMode::Sweeping, 4);
    let f = check_conserved(&w);
    assert!(f.collected_kg() > 0.5, "{f:?}");
}

#[test]
fn a_gap_from_a_turn_along_the_same_lane_rejoins_the_lane() {
    // heard mid-turn (heading for the far end of lane 2, 1.5 m below it), then 20 s later half
    // way along lane 2: the robot went onto the lane, not straight across
    let mut w = world(&[("a", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    let mut a = Fly::new(0);
    a.at(&mut w, [9.5, 1.5], RobotMode::Sweeping, 4);
    a.t_s += 20.0;
    a.odo_m += 8.0;
    a.at(&mut w, [2.0, 3.0], RobotMode::Sweeping, 4);
    let m = w.mission(MS).unwrap();
    // (5.5, 3.5): 0.5 m from lane 2, 1.5 m from the straight line between the two states
    let i = 3 * m.field.nx + 5;
    assert_eq!(m.field.mass_kg[i], 0.0, "{:?}", check_conserved(&w));
}

#[test]
fn a_drifting_patch_is_swept_where_it_floats_and_replayed_there() {
    let run = |id: RunId| (id == RunId(7)).then(|| (MS, RUN.to_vec(), DENS.to_vec()));
    let mut figures = Vec::new();
    for drift_mps in [[0.0, 0.0], [0.3, 0.4]] {
        let mut w = world(&[("a", 100.0)]);
        w.register_run(RunId(7), MS, &RUN, &DENS);
        let mut a = Fly::new(0);
        a.drift_mps = drift_mps;
        a.lanes(&mut w, 0.0, 0.005);
        let f = check_conserved(&w);
        // 11 s at 0.5 m/s: the lanes are 5.5 m from where they were planned, and swept there
        assert!(
            (f.collected_kg() - 4.0).abs() < 1e-9,
            "{drift_mps:?}: {f:?}"
        );
        let d = [drift_mps[0] * a.t_s, drift_mps[1] * a.t_s];
        assert!((f.drift_m[0] - d[0]).abs() < 1e-9 && (f.drift_m[1] - d[1]).abs() < 1e-9);
        // in the trash's frame: rows y < 4 taken, the rest still there
        let m = w.mission(MS).unwrap();
        for (i, &kg) in m.field.mass_kg.iter().enumerate() {
            let want = if i / m.field.nx < 4 { 0.0 } else { 0.1 };
            assert!((kg - want).abs() < 1e-6, "{drift_mps:?} cell {i}: {kg} kg");
        }
        // the tracks are over ground, with the drift to take them back to the trash's frame
        let tracks = w.take_tracks();
        let last = tracks.last().unwrap();
        let d = [drift_mps[0] * last.t_sim_s, drift_mps[1] * last.t_sim_s];
        assert!((last.drift_m[0] - d[0]).abs() < 1e-9 && (last.drift_m[1] - d[1]).abs() < 1e-9);
        assert!((last.y - (3.0 + d[1])).abs() < 1e-9, "{last:?}");
        let mut w2 = world(&[("a", 100.0)]);
        w2.replay(&tracks, &run, &|_| RunFate::InFlight);
        // all but the last track period's sweep (as `replaying_the_recorded_tracks_…`)
        let g = check_conserved(&w2);
        assert!(
            g.collected_kg() > 4.0 - 0.8,
            "replayed {drift_mps:?}: {g:?}"
        );
        assert_eq!(g.drift_m, last.drift_m);
        figures.push((f, g));
    }
    let ([f0, g0], [f1, g1]) = ([figures[0].0, figures[0].1], [figures[1].0, figures[1].1]);
    assert_eq!(f0.swept_area_fraction, f1.swept_area_fraction);
    assert!(
        (g0.collected_kg() - g1.collected_kg()).abs() < 1e-9,
        "{g0:?} {g1:?}"
    );
}

#[test]
fn a_robot_goes_on_in_the_frame_of_its_mission_and_a_new_one_starts_from_the_latest_drift() {
    let mut w = world(&[("a", 100.0), ("b", 100.0)]);
    w.register_run(RunId(7), MS, &RUN, &DENS);
    w.register_run(RunId(8), MS, &RUN, &DENS);
    // a mission nobody flew yet: from where it was planned
    assert_eq!(w.drift_origin("a", RunId(7)), Some([0.0; 2]));
    let mut a = Fly::new(0);
    a.drift_mps = [0.3, 0.4];
    a.lanes(&mut w, 5.0, 0.005);
    // a flew it: it goes on in its own frame; b starts from a's latest drift
    assert_eq!(w.drift_origin("a", RunId(8)), None);
    let d = w.drift_origin("b", RunId(8)).unwrap();
    assert!(
        (d[0] - 0.3 * a.t_s).abs() < 1e-9 && (d[1] - 0.4 * a.t_s).abs() < 1e-9,
        "{d:?}"
    );
    // a's worker restarts (its odometer and drift start from 0): it is told the frame again
    a.odo_m = 0.0;
    a.run = 0;
    a.drift_mps = [0.0; 2];
    a.at(&mut w, [-5.0, 1.0], RobotMode::Idle, 0);
    assert!(w.drift_origin("a", RunId(8)).is_some());
}

#[test]
fn lanes_of_runs_not_over_are_work_and_a_run_over_is_not() {
    let mut w = world(&[("r1", 10.0)]);
    w.add_mission(MS, field());
    // RUN: a lane along y = 1 from x 0 to 10, then one along y = 3
    w.register_run(RunId(7), MS, &RUN, &DENS);
    assert!(w.work_near([5.0, -3.0], 4.5));
    assert!(!w.work_near([5.0, -3.0], 3.5));
    // the transit legs (no trash on them) are not work
    assert!(!w.work_near([-5.0, 1.0], 3.0));
    // the last lane (segment 3) ends at waypoint 4
    assert!(w.past_last_lane(RunId(7), 4));
    assert!(!w.past_last_lane(RunId(7), 2) && !w.past_last_lane(RunId(7), 3));
    w.forget_run(RunId(7));
    assert!(!w.work_near([5.0, 1.0], 15.0));
}
