//! The world: the trash that floats, the trash in each robot's hopper, and what each robot did —
//! one shared, conserved state, fed by the robots' own state stream.
//!
//! Where it lives, and why: in the mothership, beside the fleet's ingest. Every state a robot
//! sends (each 5 ms control step in real time, every 4th step headless, in sim time either way)
//! moves its intake from the previous state's pose to this one, and the [`TrashField`] cells the
//! swath passes over give up their trash to the robot's hopper, up to its capacity. So:
//! - robots of every worker (and, later, of other hosts) share one field: what one robot took is
//!   not there for another, and nothing is credited from the plan;
//! - the figures depend on the robots' sim-time path, not on how often the wall clock samples
//!   it: the same mission gives the same figures at any time scale;
//! - the hoppers are the world's, so a worker that crashes and is restarted does not lose the
//!   trash its robot carried, and the control step stays what the paper describes (no trash
//!   bookkeeping in it);
//! - the robot's own `HopperFull` became the world's: when a hopper fills, the fleet tells the
//!   mission core, which sends the robot home and requeues the rest of its run.
//!
//! The cost is that the sweep is only as fine as the state stream: between two states the intake
//! is taken along the chord (4 cm at 2 m/s headless), or, when the robot passed waypoints in
//! between, along the run's path through them (after a gap in the stream: a mothership restart).
//!
//! Conservation: for every mission, initial = remaining + on board + unloaded, to rounding
//! ([`Figures::conservation_error_kg`]). Unloading is the moment a robot enters mode `unloading`.
//!
//! The world also records each robot's track at a fixed sim-time period (and at every change of
//! mode or target) for replay and for the world's own restart: [`World::replay`] rebuilds it from the
//! stored tracks.

pub mod field;
pub mod report;
pub mod traffic;

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;
use skimmer_proto::RobotSpec;
use skimmer_proto::shm::{RobotMode, RobotState};

pub use self::field::TrashField;
use crate::ids::{MissionId, RunId};
use crate::plan::geometry::{nearest_on_segment, seg_dist};
use crate::store::TrackRow;

/// Default sim time between two track samples of a robot [s] (4 m at 2 m/s; a sample is also
/// taken at every change of mode and of target waypoint, so the turns are in the track). A
/// headless fleet of 50 at 370× records about 9 000 a second (BENCHMARKS.md, "The world in the
/// loop").
pub const DEFAULT_TRACK_PERIOD_S: f64 = 2.0;

/// Squared distance [m²] (no square root on the per-state path).
fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// A run as the world follows it: its mission, waypoints and densities.
pub type RunPath = (MissionId, Vec<[f64; 2]>, Vec<f32>);

/// Two states of a run farther apart than this, with waypoints passed between them, are a gap in
/// the stream (a mothership restart): the intake is taken along the run's path between them. A
/// closer pair (the stream's own spacing is centimetres) is one chord: the robot turns l_min
/// short of a waypoint, so the path through it would credit water the intake never saw [m].
const MIN_BRIDGE_M: f64 = 2.0;

/// The intake is swept in chords of at least this length [m] along a lane (and at every change
/// of mode or target): on a turn of 1 m radius a 0.5 m chord strays 3 cm from the arc, against
/// 1 m cells; sweeping every state (4 cm apart headless) was the largest of the world's costs in
/// a profile of the headless benchmark (BENCHMARKS.md, "The world in the loop").
const SWEEP_STEP_M: f64 = 0.5;

/// Likewise, two states of a run further apart than this in sim time [s] (the stream's spacing is
/// 5–50 ms; the robot may have come back near where it was, a lane over).
const MIN_GAP_S: f64 = 0.5;

/// A chord longer than this between two states that are not of the same run is not swept [m]
/// (a robot that dropped its run between them may have gone anywhere).
const MAX_LOOSE_CHORD_M: f64 = 1.0;

/// A mission's trash, as the world holds it.
#[derive(Debug, Clone)]
pub struct MissionWorld {
    /// the floating trash
    pub field: TrashField,
    /// remaining mass, kept as the field is swept (the report also sums the cells) [kg]
    pub remaining_kg: f64,
    /// unloaded at the mothership [kg]
    pub unloaded_kg: f64,
    /// what each robot did for this mission, by robot slot (see [`World::tallies`])
    tally: Vec<Option<Tally>>,
    /// what each run's intake took [kg]
    pub runs: BTreeMap<RunId, f64>,
    /// how far the trash has drifted with the sea since the mission was planned, as its robots
    /// last reported it [m, east and north]: the field (and the lanes) are in the trash's frame,
    /// a point planned at p is now at p + drift_m
    pub drift_m: [f64; 2],
}

impl MissionWorld {
    /// Robot slot `slot`'s tally, made when it is its first.
    fn tally_mut(&mut self, slot: usize) -> &mut Tally {
        if self.tally.len() <= slot {
            self.tally.resize(slot + 1, None);
        }
        self.tally[slot].get_or_insert_with(Tally::default)
    }
}

/// What one robot did for one mission, measured from its state stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Tally {
    /// distance over ground while flying the mission's runs [m]
    pub distance_m: f64,
    /// sim time spent flying them [s]
    pub sim_time_s: f64,
    /// thrust work ∫ (T_left + T_right)·v_x dt [J]
    pub energy_j: f64,
    /// trash its intake took [kg]
    pub collected_kg: f64,
}

/// A mission's world figures.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Figures {
    /// trash at the start [kg]
    pub initial_kg: f64,
    /// still floating [kg]
    pub remaining_kg: f64,
    /// in hoppers [kg]
    pub on_board_kg: f64,
    /// unloaded at the mothership [kg]
    pub unloaded_kg: f64,
    /// fraction of the trash cells an intake passed over
    pub swept_area_fraction: f64,
    /// how far the trash has drifted since planning [m] ([`MissionWorld::drift_m`])
    pub drift_m: [f64; 2],
}

impl Tally {
    /// Adds `other`'s distance, time and work (not its trash).
    fn add_motion(&mut self, other: &Tally) {
        self.distance_m += other.distance_m;
        self.energy_j += other.energy_j;
        self.sim_time_s += other.sim_time_s;
    }
}

impl Figures {
    /// Taken by the intakes: on board + unloaded [kg].
    pub fn collected_kg(&self) -> f64 {
        self.on_board_kg + self.unloaded_kg
    }

    /// Collected over initial, in [0, 1] (1 for a map without trash): the coverage by mass.
    pub fn covered_fraction(&self) -> f64 {
        if self.initial_kg > 0.0 {
            (self.collected_kg() / self.initial_kg).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// initial − (remaining + on board + unloaded) [kg]: zero to rounding.
    pub fn conservation_error_kg(&self) -> f64 {
        self.initial_kg - (self.remaining_kg + self.on_board_kg + self.unloaded_kg)
    }
}

/// A hopper that just filled: the robot should go home; the rest of its run is to be flown by
/// another (or by it, once empty).
#[derive(Debug, Clone, PartialEq)]
pub struct HopperFull {
    /// robot id
    pub robot_id: String,
    /// the run it was flying
    pub run_id: RunId,
    /// trash on board [kg]
    pub trash_kg: f64,
    /// the waypoint it was heading for where it filled (in a gap of the state stream, the
    /// robot may have flown on since, taking nothing)
    pub waypoint_index: u32,
    /// where it filled, in the frame of the run's trash [m]: the water after it is untouched
    pub at: [f64; 2],
}

/// One observation of a robot, from its state stream (or a stored track sample).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obs {
    /// position in the frame of its run's trash (over ground less `drift`) [m]: the frame the
    /// field and the run's waypoints are in, so a drifting patch is swept where it floats
    pub p: [f64; 2],
    /// how far that frame has drifted [m]
    pub drift: [f64; 2],
    /// heading [rad]
    pub theta: f64,
    /// mode
    pub mode: RobotMode,
    /// run being flown (0: none)
    pub run: u64,
    /// index of the target waypoint
    pub target: u32,
    /// sim time [s]
    pub t_s: f64,
    /// odometer [m]
    pub distance_m: f64,
    /// thrust work counter [J]
    pub energy_j: f64,
    /// unloads begun, counter
    pub unloads: u32,
}

impl Obs {
    /// Whether the robot's worker restarted since `prev`: its counters start again from 0, and
    /// the odometer never falls otherwise (the thrust work does, while braking).
    fn restarted_since(&self, prev: &Obs) -> bool {
        self.distance_m < prev.distance_m
    }

    /// From a state whose mode has been checked.
    pub fn of(s: &RobotState, mode: RobotMode) -> Obs {
        Obs {
            p: [s.x - s.drift_x_m, s.y - s.drift_y_m],
            drift: [s.drift_x_m, s.drift_y_m],
            theta: s.theta,
            mode,
            run: s.run_id,
            target: s.waypoint_index,
            t_s: s.sim_time_s,
            distance_m: s.distance_m,
            energy_j: s.energy_j,
            unloads: s.unloads,
        }
    }
}

/// The run a robot was given, as the world needs it.
#[derive(Debug, Clone)]
struct Task {
    mission: MissionId,
    run: RunId,
    waypoints: Vec<[f64; 2]>,
    /// first and last target whose incoming segment the robot flies in mode `sweeping`
    sweep: Option<(u32, u32)>,
    /// a state of this run has been seen
    started: bool,
    full_sent: bool,
}

impl Task {
    fn new(mission: MissionId, run: RunId, waypoints: &[[f64; 2]], densities: &[f32]) -> Task {
        let swept = |j: &usize| densities.get(j - 1).is_some_and(|&d| d > 0.0);
        let first = (1..waypoints.len()).find(swept);
        let last = (1..waypoints.len()).rev().find(swept);
        Task {
            mission,
            run,
            waypoints: waypoints.to_vec(),
            sweep: first.zip(last).map(|(a, b)| (a as u32, b as u32)),
            started: false,
            full_sent: false,
        }
    }

    /// From `prev` (off its segment, say mid-turn) onto the segment it was heading along, as the
    /// follower does: sweeps that piece with `sweep` where the run sweeps, and returns the point
    /// reached (a straight line from a turn to the far end of the lane would cut across it).
    fn rejoin(&self, prev: Obs, sweep: &mut impl FnMut([f64; 2], [f64; 2], u32)) -> [f64; 2] {
        let k = prev.target as usize;
        if k == 0 || k >= self.waypoints.len() {
            return prev.p;
        }
        let q = nearest_on_segment(prev.p, self.waypoints[k - 1], self.waypoints[k]);
        if self.sweeps_towards(prev.target) {
            sweep(prev.p, q, prev.target);
        }
        q
    }

    /// From `prev` along the rest of the run's path to its end (rejoining its segment first),
    /// sweeping where the run sweeps: the run was flown to its end while the world was not told.
    fn fly_rest(&self, prev: Obs, sweep: &mut impl FnMut([f64; 2], [f64; 2], u32)) {
        let mut a = self.rejoin(prev, sweep);
        for k in prev.target..self.waypoints.len() as u32 {
            let b = self.waypoints[k as usize];
            if self.sweeps_towards(k) {
                sweep(a, b, k);
            }
            a = b;
        }
    }

    fn sweeps_towards(&self, target: u32) -> bool {
        self.sweep.is_some_and(|(a, b)| (a..=b).contains(&target))
    }

    /// The field's pass of the segment towards `target`: one segment (lane or turn) of one run.
    fn pass(&self, target: u32) -> u32 {
        (self.run.0 as u32).wrapping_mul(1024).wrapping_add(target)
    }
}

/// What became of a run, as the mission core has it (for [`World::replay`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunFate {
    /// queued, dispatched or active: a robot may still be flying it
    InFlight,
    /// flown to its end and unloaded
    Finished,
    /// lost, cancelled or unknown
    Over,
}

#[derive(Debug, Clone)]
struct RobotWorld {
    id: String,
    capacity_kg: f64,
    intake_m: f64,
    /// trash on board, per mission it came from [kg]
    hopper: Vec<(MissionId, f64)>,
    task: Option<Task>,
    last: Option<Obs>,
    next_track_s: f64,
    /// where the intake's pending chord begins: the states of a lane are centimetres apart, so
    /// the sweep is taken in chords of [`SWEEP_STEP_M`] (and at every change of mode or target)
    anchor: Option<[f64; 2]>,
    /// distance, time and work of the states taken by [`RobotWorld::quick`] since the last full
    /// step, for the task's tally (added at the next full step: a chord or a mode change later)
    pending: Tally,
    /// the mission whose trash frame the robot's drift is (it flew that mission's run last, and
    /// its worker has not restarted since): its next run of that mission goes on in it
    frame: Option<MissionId>,
}

impl RobotWorld {
    fn on_board_kg(&self) -> f64 {
        self.hopper.iter().map(|h| h.1).sum()
    }

    /// The common state, centimetres on from the last with nothing new in it, taken in a few
    /// comparisons (most of the 1.5 million states a second of a headless fleet): the same run
    /// (the one followed), target, mode and unload count, no gap, no track due, and in mode
    /// `sweeping` still short of the pending chord's end with room in the hopper. What the full
    /// step would do with it is only to move the tally's counters and the last state; `false`:
    /// take the full step.
    fn quick(&mut self, obs: &Obs) -> bool {
        let (Some(p), Some(t)) = (&self.last, &self.task) else {
            return false;
        };
        let dt = obs.t_s - p.t_s;
        let plain = t.started
            && t.run.0 == obs.run
            && obs.run == p.run
            && obs.target == p.target
            && obs.mode == p.mode
            && obs.unloads == p.unloads
            && !obs.restarted_since(p)
            && (0.0..=MIN_GAP_S).contains(&dt)
            && obs.t_s < self.next_track_s
            && dist2(p.p, obs.p) <= MIN_BRIDGE_M * MIN_BRIDGE_M;
        if !plain {
            return false;
        }
        if obs.mode == RobotMode::Sweeping {
            let short = self
                .anchor
                .is_some_and(|a| dist2(a, obs.p) < SWEEP_STEP_M * SWEEP_STEP_M);
            let room = self.capacity_kg - self.on_board_kg();
            if !short || room <= 1e-9 * self.capacity_kg.max(1.0) {
                return false;
            }
        }
        self.pending.distance_m += obs.distance_m - p.distance_m;
        self.pending.energy_j += obs.energy_j - p.energy_j;
        self.pending.sim_time_s += dt;
        self.last = Some(*obs);
        true
    }

    /// Adds [`RobotWorld::pending`] to the tally of the run it was taken on.
    fn flush_pending(&mut self, missions: &mut BTreeMap<MissionId, MissionWorld>, slot: usize) {
        let p = std::mem::take(&mut self.pending);
        if p == Tally::default() {
            return;
        }
        let Some(m) = self
            .task
            .as_ref()
            .and_then(|t| missions.get_mut(&t.mission))
        else {
            return;
        };
        m.tally_mut(slot).add_motion(&p);
    }

    /// Empties the hopper at the mothership.
    fn unload(&mut self, missions: &mut BTreeMap<MissionId, MissionWorld>) {
        for (mission, kg) in self.hopper.drain(..) {
            if let Some(m) = missions.get_mut(&mission) {
                m.unloaded_kg += kg;
            }
        }
    }
}

/// `kg` taken from mission `m`'s field by robot slot `slot` flying `run`, into `hopper`.
fn credit(
    hopper: &mut Vec<(MissionId, f64)>,
    m: &mut MissionWorld,
    (mission, run): (MissionId, RunId),
    slot: usize,
    kg: f64,
) {
    if kg <= 0.0 {
        return;
    }
    m.remaining_kg -= kg;
    m.tally_mut(slot).collected_kg += kg;
    *m.runs.entry(run).or_default() += kg;
    match hopper.iter_mut().find(|h| h.0 == mission) {
        Some(h) => h.1 += kg,
        None => hopper.push((mission, kg)),
    }
}

/// The world: every mission's trash field and every robot's hopper and tally (module docs).
#[derive(Debug)]
pub struct World {
    missions: BTreeMap<MissionId, MissionWorld>,
    robots: Vec<RobotWorld>,
    index: HashMap<String, usize>,
    tracks: Vec<TrackRow>,
    track_period_s: f64,
    /// the runs not yet over: a robot seen flying one is followed on it, whoever sent it (also a
    /// run dispatched just before a mothership crash, its dispatch never stored)
    runs: HashMap<RunId, RunPath>,
    /// how close the robots' hulls come (fed by the fleet's ingest with the fleet's clock)
    pub separation: traffic::Separation,
}

impl World {
    /// The world of a fleet: robot `i` of `robots` is slot `i` of [`World::observe`].
    pub fn new(robots: &[RobotSpec], track_period_s: f64) -> World {
        World {
            missions: BTreeMap::new(),
            robots: robots
                .iter()
                .map(|s| RobotWorld {
                    id: s.id.clone(),
                    capacity_kg: s.capacity_kg,
                    intake_m: s.intake_width_m,
                    hopper: Vec::new(),
                    task: None,
                    last: None,
                    next_track_s: 0.0,
                    anchor: None,
                    pending: Tally::default(),
                    frame: None,
                })
                .collect(),
            index: robots
                .iter()
                .enumerate()
                .map(|(i, s)| (s.id.clone(), i))
                .collect(),
            tracks: Vec::new(),
            track_period_s,
            runs: HashMap::new(),
            separation: traffic::Separation::new(
                robots.len(),
                skimmer_proto::traffic::DEFAULT_SAFETY_DISTANCE_M,
            ),
        }
    }

    /// The mission whose run robot `slot` flies (its world follows it on that run).
    pub fn mission_of(&self, slot: usize) -> Option<MissionId> {
        self.robots
            .get(slot)?
            .task
            .as_ref()
            .filter(|t| t.started)
            .map(|t| t.mission)
    }

    /// Puts mission `id`'s trash in the world (again: a no-op).
    pub fn add_mission(&mut self, id: MissionId, field: TrashField) {
        self.separation.add_mission(id);
        self.missions.entry(id).or_insert_with(|| MissionWorld {
            remaining_kg: field.initial_kg,
            field,
            unloaded_kg: 0.0,
            tally: Vec::new(),
            runs: BTreeMap::new(),
            drift_m: [0.0; 2],
        });
    }

    /// Mission `id`'s trash.
    pub fn mission(&self, id: MissionId) -> Option<&MissionWorld> {
        self.missions.get(&id)
    }

    /// What each robot did for mission `id`, by robot id (robots that flew none of its runs
    /// left out).
    pub fn tallies(&self, id: MissionId) -> BTreeMap<String, Tally> {
        let Some(m) = self.missions.get(&id) else {
            return BTreeMap::new();
        };
        m.tally
            .iter()
            .enumerate()
            .filter_map(|(i, t)| {
                let r = self.robots.get(i)?;
                let mut t = (*t)?;
                if r.task.as_ref().is_some_and(|t| t.mission == id) {
                    t.add_motion(&r.pending);
                }
                Some((r.id.clone(), t))
            })
            .collect()
    }

    /// Mission `id`'s figures.
    pub fn figures(&self, id: MissionId) -> Option<Figures> {
        let m = self.missions.get(&id)?;
        let on_board_kg = self
            .robots
            .iter()
            .flat_map(|r| &r.hopper)
            .filter(|h| h.0 == id)
            .map(|h| h.1)
            .sum();
        Some(Figures {
            initial_kg: m.field.initial_kg,
            remaining_kg: m.remaining_kg,
            on_board_kg,
            unloaded_kg: m.unloaded_kg,
            swept_area_fraction: m.field.swept_area_fraction(),
            drift_m: m.drift_m,
        })
    }

    /// Every mission's figures.
    pub fn all_figures(&self) -> Vec<(MissionId, Figures)> {
        self.missions
            .keys()
            .filter_map(|&id| Some((id, self.figures(id)?)))
            .collect()
    }

    /// Whether waypoint `waypoint` of run `run` ends its last lane (the last segment with trash).
    pub fn past_last_lane(&self, run: RunId, waypoint: u32) -> bool {
        self.runs.get(&run).is_some_and(|(_, _, densities)| {
            densities
                .iter()
                .rposition(|d| *d > 0.0)
                .is_some_and(|k| waypoint as usize == k + 1)
        })
    }

    /// Whether a lane of a run not yet over (queued or in flight) passes within `r_m` of `p`,
    /// in the mothership's frame (a mission's lanes are where its trash has drifted to).
    pub fn work_near(&self, p: [f64; 2], r_m: f64) -> bool {
        self.runs.values().any(|(mission, wps, densities)| {
            let d = self.missions.get(mission).map_or([0.0; 2], |m| m.drift_m);
            let q = [p[0] - d[0], p[1] - d[1]];
            wps.windows(2)
                .zip(densities)
                .any(|(w, &rho)| rho > 0.0 && seg_dist(q, w[0], w[1]) < r_m)
        })
    }

    /// Trash in robot `slot`'s hopper and its capacity [kg].
    pub fn hopper(&self, slot: usize) -> (f64, f64) {
        self.robots
            .get(slot)
            .map_or((0.0, 0.0), |r| (r.on_board_kg(), r.capacity_kg))
    }

    /// What run `run`'s intake took [kg].
    pub fn run_collected_kg(&self, run: RunId) -> f64 {
        self.missions
            .values()
            .find_map(|m| m.runs.get(&run))
            .copied()
            .unwrap_or(0.0)
    }

    /// Trash in robot `id`'s hopper [kg].
    pub fn on_board_kg(&self, id: &str) -> f64 {
        self.index
            .get(id)
            .map_or(0.0, |&i| self.robots[i].on_board_kg())
    }

    /// Run `run` of mission `mission` (path `waypoints`, lanes where `densities` > 0) may be
    /// flown: from the first state of a robot that shows it, what that robot's intake passes over
    /// in mode `sweeping` is taken for that mission. The one way the world learns of runs,
    /// whoever sent them (the mission core registers every run it queues).
    pub fn register_run(
        &mut self,
        run: RunId,
        mission: MissionId,
        waypoints: &[[f64; 2]],
        densities: &[f32],
    ) {
        self.runs
            .entry(run)
            .or_insert_with(|| (mission, waypoints.to_vec(), densities.to_vec()));
    }

    /// The trash frame robot `robot_id` is to fly run `run` in: `None` when it goes on in the
    /// one it follows (its last run was of the same mission: its own drift is the freshest),
    /// else how far that mission's trash has drifted as another robot of it last reported (or
    /// as the mission last knew, or 0 for a mission not yet flown).
    pub fn drift_origin(&self, robot_id: &str, run: RunId) -> Option<[f64; 2]> {
        let Some(&(mission, ..)) = self.runs.get(&run) else {
            return Some([0.0; 2]);
        };
        let me = self.index.get(robot_id).map(|&i| &self.robots[i]);
        if me.is_some_and(|r| r.frame == Some(mission)) {
            return None;
        }
        let flown = self
            .robots
            .iter()
            .filter(|r| r.frame == Some(mission))
            .find_map(|r| r.last.map(|l| l.drift));
        Some(flown.unwrap_or_else(|| self.missions.get(&mission).map_or([0.0; 2], |m| m.drift_m)))
    }

    /// Where run `run`'s trash drifter is released, in its frame: the middle of its mission's
    /// field (the origin for a run the world does not know).
    pub fn drifter(&self, run: RunId) -> [f64; 2] {
        self.runs
            .get(&run)
            .and_then(|r| self.missions.get(&r.0))
            .map_or([0.0; 2], |m| {
                let f = &m.field;
                [
                    f.origin[0] + 0.5 * f.cell_m * f.nx as f64,
                    f.origin[1] + 0.5 * f.cell_m * f.ny as f64,
                ]
            })
    }

    /// Run `run` is over (a robot still on it keeps it until it leaves it).
    pub fn forget_run(&mut self, run: RunId) {
        self.runs.remove(&run);
    }

    /// Robot `slot`'s state `s` (mode `mode`, already checked), received at `unix_ms`: its intake
    /// sweeps from its previous state to this one; a hopper that fills is returned.
    pub fn observe(
        &mut self,
        slot: usize,
        s: &RobotState,
        mode: RobotMode,
        unix_ms: i64,
    ) -> Option<HopperFull> {
        self.step(slot, Obs::of(s, mode), unix_ms, true)
    }

    /// One observation of robot `slot`; `record`: keep track samples.
    fn step(&mut self, slot: usize, obs: Obs, unix_ms: i64, record: bool) -> Option<HopperFull> {
        let r = self.robots.get_mut(slot)?;
        if r.quick(&obs) {
            return None;
        }
        r.flush_pending(&mut self.missions, slot);
        let prev = r.last.replace(obs);
        // the run it flies, if the world does not follow it on that one yet (see `runs`)
        if obs.run != 0
            && r.task.as_ref().is_none_or(|t| t.run.0 != obs.run)
            && let Some((mission, wps, ds)) = self.runs.get(&RunId(obs.run))
        {
            r.task = Some(Task::new(*mission, RunId(obs.run), wps, ds));
        }
        if prev.is_some_and(|p| obs.restarted_since(&p)) {
            // a restarted worker: its drift starts again from nothing
            r.frame = None;
        }
        let mut first_of_run = false;
        if let Some(t) = &mut r.task {
            if obs.run == t.run.0 {
                first_of_run = !t.started;
                t.started = true;
                r.frame = Some(t.mission);
                if let Some(m) = self.missions.get_mut(&t.mission) {
                    m.drift_m = obs.drift;
                }
            } else if t.started && prev.is_none_or(|p| p.run != t.run.0) {
                // it has left the run (finished, dropped, restarted without it)
                r.task = None;
            }
        }
        let mut full = None;
        // where the hopper filled on this state's sweep, and the target of that piece of the
        // path: in a gap of the stream the robot may be lanes on since
        let mut filled_at: Option<(u32, [f64; 2])> = None;
        if let Some(t) = &mut r.task
            && t.started
            && let Some(m) = self.missions.get_mut(&t.mission)
        {
            let tally = m.tally_mut(slot);
            if let Some(prev) = prev
                && (prev.run == t.run.0 || obs.run == t.run.0)
            {
                // the counters start again from 0 in a restarted worker
                let (d0, e0) = if obs.restarted_since(&prev) {
                    (0.0, 0.0)
                } else {
                    (prev.distance_m, prev.energy_j)
                };
                tally.distance_m += obs.distance_m - d0;
                tally.energy_j += obs.energy_j - e0;
                tally.sim_time_s += (obs.t_s - prev.t_s).max(0.0);
            }
            // where the intake was before this state: the previous state of this run, or, for
            // the first state seen of a run already under way (a mothership restarted before
            // any of its tracks were stored), the run's start
            let from = match prev {
                Some(p) if p.run == t.run.0 => Some(p),
                _ if first_of_run && t.waypoints.len() >= 2 => Some(Obs {
                    p: t.waypoints[0],
                    mode: RobotMode::Transiting,
                    run: t.run.0,
                    target: 1,
                    ..obs
                }),
                Some(p) if obs.run != t.run.0 => Some(p),
                _ => None,
            };
            let room = r.capacity_kg - r.hopper.iter().map(|h| h.1).sum::<f64>();
            if let Some(prev) = from
                && prev.run == t.run.0
                && room > 0.0
            {
                let mut taken = 0.0;
                let mut sweep = |a: [f64; 2], b: [f64; 2], target: u32| {
                    let got = m
                        .field
                        .sweep(a, b, r.intake_m, room - taken, t.pass(target));
                    taken += got.kg;
                    if let Some(p) = got.filled_at {
                        filled_at = Some((target, p));
                    }
                };
                let n = t.waypoints.len() as u32;
                let chord = prev.mode == RobotMode::Sweeping
                    && obs.run == prev.run
                    && obs.target == prev.target
                    && dist2(prev.p, obs.p) <= MIN_BRIDGE_M * MIN_BRIDGE_M
                    && obs.t_s - prev.t_s <= MIN_GAP_S;
                if !chord && let Some(a) = r.anchor.take() {
                    // the pending chord up to the last state, before anything else
                    sweep(a, prev.p, prev.target);
                }
                if obs.run == prev.run
                    && obs.target >= prev.target
                    && obs.target < n
                    && (dist2(prev.p, obs.p) > MIN_BRIDGE_M * MIN_BRIDGE_M
                        || obs.t_s - prev.t_s > MIN_GAP_S)
                {
                    // a gap in the stream: along the run's path (back onto its segment, through
                    // the waypoints it passed), the intake on where the run sweeps (whatever
                    // modes the two states show)
                    let mut a = t.rejoin(prev, &mut sweep);
                    for k in prev.target..obs.target {
                        let b = t.waypoints[k as usize];
                        if t.sweeps_towards(k) {
                            sweep(a, b, k);
                        }
                        a = b;
                    }
                    if t.sweeps_towards(obs.target) {
                        sweep(a, obs.p, obs.target);
                    }
                } else if obs.run != prev.run
                    && obs.unloads > prev.unloads
                    && !obs.restarted_since(&prev)
                {
                    // the run ended in a gap of the stream, and the robot unloaded: it flew
                    // the run to its end (no one could send it home meanwhile: the gap is the
                    // mothership's), so along the run's path from where it was
                    t.fly_rest(prev, &mut sweep);
                } else if prev.mode == RobotMode::Sweeping
                    && (obs.run == prev.run
                        || dist2(prev.p, obs.p) <= MAX_LOOSE_CHORD_M * MAX_LOOSE_CHORD_M)
                {
                    let a = r.anchor.unwrap_or(prev.p);
                    let same = obs.mode == RobotMode::Sweeping
                        && obs.run == prev.run
                        && obs.target == prev.target;
                    if same && dist2(a, obs.p) < SWEEP_STEP_M * SWEEP_STEP_M {
                        r.anchor = Some(a);
                    } else {
                        sweep(a, obs.p, prev.target);
                        r.anchor = None;
                    }
                }
                credit(&mut r.hopper, m, (t.mission, t.run), slot, taken);
            }
            // full (now, or since before this run: an unload the world did not see) while the
            // intake is on: the robot is to go home
            let room_left = r.capacity_kg - r.hopper.iter().map(|h| h.1).sum::<f64>();
            if let Some(prev) = from
                && prev.run == t.run.0
                && (prev.mode == RobotMode::Sweeping || obs.mode == RobotMode::Sweeping)
                && room_left <= 1e-9 * r.capacity_kg.max(1.0)
                && !t.full_sent
            {
                t.full_sent = true;
                let (waypoint_index, at) = filled_at.unwrap_or((obs.target, obs.p));
                full = Some(HopperFull {
                    robot_id: r.id.clone(),
                    run_id: t.run,
                    trash_kg: r.hopper.iter().map(|h| h.1).sum(),
                    waypoint_index,
                    at,
                });
            }
        }
        if obs.mode != RobotMode::Sweeping {
            r.anchor = None;
        }
        // an unload begun since the last state (its counter restarts with a restarted worker)
        let unloaded = prev.is_some_and(|p| {
            obs.unloads > p.unloads || (obs.restarted_since(&p) && obs.unloads > 0)
        });
        if unloaded {
            r.unload(&mut self.missions);
        }
        if record
            && let Some(t) = &r.task
            && t.started
            && (obs.t_s >= r.next_track_s
                || prev.is_none_or(|p| p.mode != obs.mode || p.target != obs.target))
        {
            self.tracks.push(TrackRow {
                robot_id: r.id.clone(),
                mission_id: t.mission.0,
                t_unix_ms: unix_ms,
                t_sim_s: obs.t_s,
                x: obs.p[0] + obs.drift[0],
                y: obs.p[1] + obs.drift[1],
                theta: obs.theta,
                mode: obs.mode.as_str().to_string(),
                run_id: obs.run,
                waypoint: obs.target,
                distance_m: obs.distance_m,
                energy_j: obs.energy_j,
                unloads: obs.unloads,
                drift_m: obs.drift,
            });
            let k = (obs.t_s / self.track_period_s).floor() + 1.0;
            r.next_track_s = k * self.track_period_s;
        }
        full
    }

    /// The track samples recorded since the last call, for the store.
    pub fn take_tracks(&mut self) -> Vec<TrackRow> {
        std::mem::take(&mut self.tracks)
    }

    /// Forgets where the robots were last seen and what they flew (before a replay of other
    /// tracks; the hoppers stay).
    pub fn forget_positions(&mut self) {
        for (slot, r) in self.robots.iter_mut().enumerate() {
            r.flush_pending(&mut self.missions, slot);
            r.last = None;
            r.anchor = None;
            r.task = None;
        }
    }

    /// Rebuilds the world from stored track samples in the order they were recorded (after a
    /// restart, with the missions added): each sample is an observation, as it was live.
    /// `run(id)` gives a run's mission, waypoints and densities, `fate(id)` what became of it.
    /// Each robot ends where its last sample left it, and then:
    /// - on a run in flight, it stays on it: its next live state is swept from there (along the
    ///   run's path if it passed waypoints meanwhile);
    /// - on a finished run, it flew the rest to the end and unloaded (its last samples can be
    ///   missing: the run's end is a robot's event, applied and stored at once, while the
    ///   states before it may still be on their way to the world and the store);
    /// - on any other run, it left it.
    pub fn replay(
        &mut self,
        tracks: &[TrackRow],
        run: &dyn Fn(RunId) -> Option<RunPath>,
        fate: &dyn Fn(RunId) -> RunFate,
    ) {
        let in_flight = |id: RunId| fate(id) == RunFate::InFlight;
        for row in tracks {
            let Some(&slot) = self.index.get(&row.robot_id) else {
                continue;
            };
            let Ok(mode) = row.mode.parse::<RobotMode>() else {
                continue;
            };
            if row.run_id != 0
                && !self.runs.contains_key(&RunId(row.run_id))
                && let Some((mission, wps, ds)) = run(RunId(row.run_id))
            {
                self.register_run(RunId(row.run_id), mission, &wps, &ds);
            }
            let obs = Obs {
                p: [row.x - row.drift_m[0], row.y - row.drift_m[1]],
                drift: row.drift_m,
                theta: row.theta,
                mode,
                run: row.run_id,
                target: row.waypoint,
                t_s: row.t_sim_s,
                distance_m: row.distance_m,
                energy_j: row.energy_j,
                unloads: row.unloads,
            };
            // a hopper that filled before the crash was dealt with then (its run is not in
            // flight any more)
            let _ = self.step(slot, obs, row.t_unix_ms, false);
        }
        self.runs.retain(|id, _| in_flight(*id));
        for slot in 0..self.robots.len() {
            let r = &mut self.robots[slot];
            r.flush_pending(&mut self.missions, slot);
            let Some(t) = r.task.take_if(|t| !in_flight(t.run)) else {
                continue;
            };
            if fate(t.run) == RunFate::Finished
                && let Some(last) = r.last.filter(|l| l.run == t.run.0)
                && let Some(m) = self.missions.get_mut(&t.mission)
            {
                let room = r.capacity_kg - r.on_board_kg();
                let mut taken = 0.0;
                if room > 0.0 {
                    t.fly_rest(last, &mut |a, b, target| {
                        taken += m
                            .field
                            .sweep(a, b, r.intake_m, room - taken, t.pass(target))
                            .kg;
                    });
                }
                credit(&mut r.hopper, m, (t.mission, t.run), slot, taken);
                r.unload(&mut self.missions);
            }
        }
        for r in &mut self.robots {
            if let Some(l) = &r.last {
                r.next_track_s = l.t_s;
            }
        }
    }
}

#[cfg(test)]
mod tests;
