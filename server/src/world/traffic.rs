//! Separation: how close the robots' hulls came to one another, measured from their state
//! streams at common instants of time.
//!
//! Robots of different workers are heard at different moments (and, headless, at different sim
//! times), so comparing each robot's latest state would compare positions of different instants.
//! Instead every robot's recent states are kept (a ring of [`RING`]), and at every
//! [`EVAL_PERIOD_S`] of the fleet's clock that every robot has reached, each robot's pose is
//! interpolated there and the hulls near one another are measured ([`hull_distance_m`]). The
//! fleet's clock is the robots' sim time headless (the workers are kept in step with the slowest,
//! `fleet::shm`), and the wall clock at publish times the time scale otherwise.
//!
//! Near pairs are found in a grid of [`MEASURED_WITHIN_M`] cells (a sort, not all pairs). A pair
//! closer than that (centre to centre) is measured; farther ones are more than
//! `MEASURED_WITHIN_M − 2 × HULL_RADIUS_M` (13.7 m) apart. A **near miss** is an episode of a
//! pair closer than the safety distance (counted once, until it opens past the safety distance
//! plus [`HYSTERESIS_M`]); a **contact** an episode of touching (hull distance 0). A contact is
//! also a near miss.

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;
use skimmer_proto::traffic::{HullPose, hull_distance_m};

use crate::ids::MissionId;

/// States kept per robot: 5.12 s headless (a state every 20 ms), 1.28 s in real time; more than
/// the headless workers' lockstep window, so every robot's ring covers the common instant.
pub const RING: usize = 256;
/// The fleet's clock between two separation checks [s]: 4 cm at 2 m/s.
pub const EVAL_PERIOD_S: f64 = 0.02;
/// Robots whose positions are closer than this are measured hull to hull [m].
pub const MEASURED_WITHIN_M: f64 = 20.0;
/// A near miss (contact) episode ends when the pair opens this much past the safety distance
/// (past touching) [m], so that a pair hovering at the threshold counts once.
pub const HYSTERESIS_M: f64 = 0.25;
/// Most instants checked in one call: a backlog longer than this (a stalled mothership) is
/// skipped, not worked through at once.
const MAX_INSTANTS_PER_CALL: usize = 250;

/// Separation figures of the fleet or of one mission.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct SeparationFigures {
    /// the closest two hulls came [m]; `null`: no two came within 13.7 m
    pub min_separation_m: Option<f64>,
    /// episodes of two hulls closer than the safety distance (contacts included)
    pub near_misses: u64,
    /// episodes of two hulls touching
    pub contacts: u64,
}

impl SeparationFigures {
    fn record(&mut self, d_m: f64) {
        self.min_separation_m = Some(self.min_separation_m.map_or(d_m, |m| m.min(d_m)));
    }
}

/// One robot's recent states on the fleet's clock.
#[derive(Debug, Clone)]
struct Ring {
    t: [f64; RING],
    pose: [HullPose; RING],
    /// states held, and the slot of the newest
    len: usize,
    head: usize,
    /// the mission whose run it flies (its pairs count for that mission too)
    mission: Option<MissionId>,
}

impl Ring {
    fn new() -> Self {
        Self {
            t: [0.0; RING],
            pose: [HullPose::default(); RING],
            len: 0,
            head: 0,
            mission: None,
        }
    }

    fn at_newest(&self) -> Option<HullPose> {
        (self.len > 0).then(|| self.pose[self.head])
    }

    fn newest_t(&self) -> Option<f64> {
        (self.len > 0).then(|| self.t[self.head])
    }

    fn push(&mut self, t: f64, pose: HullPose) {
        if self.newest_t().is_some_and(|n| t < n) {
            // its clock went back (a worker restarted from an older time): start again
            self.len = 0;
        }
        self.head = if self.len == 0 {
            0
        } else {
            (self.head + 1) % RING
        };
        self.t[self.head] = t;
        self.pose[self.head] = pose;
        self.len = (self.len + 1).min(RING);
    }

    /// The pose at `t`, interpolated between the states around it; `None` outside the ring.
    fn at(&self, t: f64) -> Option<HullPose> {
        // k-th newest state's index; times fall as k grows: the first k at or before `t` by
        // bisection (a worker up to the lockstep's window ahead is that many states deep)
        let idx = |k: usize| (self.head + RING - k) % RING;
        let (mut lo, mut hi) = (0, self.len);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.t[idx(mid)] <= t {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        let k = lo;
        if k == self.len {
            return None;
        }
        let i = idx(k);
        if k == 0 {
            return (self.t[i] == t).then_some(self.pose[i]);
        }
        let newer = idx(k - 1);
        let (a, b) = (&self.pose[i], &self.pose[newer]);
        let span = self.t[newer] - self.t[i];
        let f = if span > 0.0 {
            (t - self.t[i]) / span
        } else {
            0.0
        };
        let turn = (b.theta - a.theta + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        Some(HullPose {
            x: a.x + f * (b.x - a.x),
            y: a.y + f * (b.y - a.y),
            theta: a.theta + f * turn,
        })
    }
}

/// What a pair's episode is at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Episode {
    Near,
    Contact,
}

/// A pair's episode: what it is at, the instant it was last seen at, its least distance so far
/// [m], and the missions it has been counted for, as a near miss and as a contact. A mission
/// counts an episode it joins midway (a robot given its run while it lies beside another at
/// its parking spot): its report had a least distance under the safety distance and no near
/// miss.
#[derive(Debug, Clone)]
struct Ep {
    state: Episode,
    seen: u64,
    least_m: f64,
    near_for: Vec<MissionId>,
    contact_for: Vec<MissionId>,
}

/// The separation monitor (module docs).
#[derive(Debug)]
pub struct Separation {
    safety_m: f64,
    rings: Vec<Ring>,
    /// robots heard from and not lost since
    active: Vec<bool>,
    next_t: Option<f64>,
    /// each pair's episode
    episodes: HashMap<(u32, u32), Ep>,
    /// scratch: (cell, slot, pose) of each robot at the instant checked, sorted by cell
    cells: Vec<(u64, u32, HullPose)>,
    fleet: SeparationFigures,
    missions: BTreeMap<MissionId, SeparationFigures>,
    /// instants checked, and pairs measured hull to hull
    pub instants: u64,
    pub pairs_measured: u64,
    /// near misses and contacts begun since the last [`Separation::take_begun`]
    episodes_begun: Vec<Begun>,
}

/// A near miss or a contact that began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Begun {
    /// the robots' slots
    pub robots: (u32, u32),
    /// their hulls' distance [m]
    pub distance_m: f64,
    /// they touch
    pub contact: bool,
    /// midway between them [m]
    pub at: [f64; 2],
    /// not a new episode: one already begun came closer, by more than [`DEEPER_M`] since it
    /// was last told (the fleet logs it, for tracing a near miss; it is not a new event)
    pub deeper: bool,
}

/// An episode is told again when it comes this much closer [m].
pub const DEEPER_M: f64 = 0.1;

fn cell_key(x: f64, y: f64) -> (i32, i32) {
    (
        (x / MEASURED_WITHIN_M).floor() as i32,
        (y / MEASURED_WITHIN_M).floor() as i32,
    )
}

fn pack(c: (i32, i32)) -> u64 {
    (u64::from(c.0 as u32) << 32) | u64::from(c.1 as u32)
}

impl Separation {
    /// A monitor of `robots` robots keeping `safety_m` between hulls.
    pub fn new(robots: usize, safety_m: f64) -> Self {
        Self {
            safety_m,
            rings: vec![Ring::new(); robots],
            active: vec![false; robots],
            next_t: None,
            episodes: HashMap::new(),
            cells: Vec::with_capacity(robots),
            fleet: SeparationFigures::default(),
            missions: BTreeMap::new(),
            instants: 0,
            pairs_measured: 0,
            episodes_begun: Vec::new(),
        }
    }

    /// The near misses and contacts begun since the last call (the fleet tells of each).
    pub fn take_begun(&mut self) -> Vec<Begun> {
        std::mem::take(&mut self.episodes_begun)
    }

    /// The safety distance [m].
    pub fn safety_m(&self) -> f64 {
        self.safety_m
    }

    /// Robot `slot` was at `pose` at `t_s` on the fleet's clock, flying a run of `mission`.
    pub fn observe(&mut self, slot: usize, t_s: f64, pose: HullPose, mission: Option<MissionId>) {
        if let Some(r) = self.rings.get_mut(slot) {
            r.push(t_s, pose);
            r.mission = mission;
            self.active[slot] = true;
        }
    }

    /// Robot `slot` is lost: it holds nobody back, and its old states are dropped.
    pub fn forget(&mut self, slot: usize) {
        if let Some(r) = self.rings.get_mut(slot) {
            r.len = 0;
            self.active[slot] = false;
        }
    }

    /// The latest instant every active robot has reached on the fleet's clock [s].
    pub fn common_time_s(&self) -> Option<f64> {
        self.rings
            .iter()
            .zip(&self.active)
            .filter(|(_, a)| **a)
            .filter_map(|(r, _)| r.newest_t())
            .min_by(f64::total_cmp)
    }

    /// The fleet's figures.
    pub fn fleet(&self) -> SeparationFigures {
        self.fleet
    }

    /// Mission `id`'s figures: pairs of which one robot or both flew its runs.
    pub fn mission(&self, id: MissionId) -> SeparationFigures {
        self.missions.get(&id).copied().unwrap_or_default()
    }

    /// Checks every instant of the fleet's clock up to the common time not checked yet.
    pub fn evaluate(&mut self) {
        let Some(now) = self.common_time_s() else {
            return;
        };
        let mut t = match self.next_t {
            Some(t) if now - t <= MAX_INSTANTS_PER_CALL as f64 * EVAL_PERIOD_S => t,
            _ => (now / EVAL_PERIOD_S).floor() * EVAL_PERIOD_S,
        };
        while t <= now {
            self.check(t);
            t += EVAL_PERIOD_S;
        }
        self.next_t = Some(t);
    }

    /// Measures the pairs near one another at instant `t`.
    fn check(&mut self, t: f64) {
        self.instants += 1;
        let instant = self.instants;
        self.cells.clear();
        for (slot, r) in self.rings.iter().enumerate() {
            if self.active[slot]
                && let Some(p) = r.at(t)
            {
                self.cells.push((pack(cell_key(p.x, p.y)), slot as u32, p));
            }
        }
        self.cells.sort_unstable_by_key(|c| c.0);
        let within2 = MEASURED_WITHIN_M * MEASURED_WITHIN_M;
        for i in 0..self.cells.len() {
            let (_, a, pa) = self.cells[i];
            let (cx, cy) = cell_key(pa.x, pa.y);
            // this cell (the robots after `a`) and four of its neighbours: each pair once
            for (dx, dy) in [(0, 0), (1, -1), (1, 0), (1, 1), (0, 1)] {
                let key = pack((cx + dx, cy + dy));
                let from = self.cells.partition_point(|c| c.0 < key);
                let to = self.cells.partition_point(|c| c.0 <= key);
                let from = if (dx, dy) == (0, 0) { i + 1 } else { from };
                for j in from..to {
                    let (_, b, pb) = self.cells[j];
                    if (pa.x - pb.x).powi(2) + (pa.y - pb.y).powi(2) >= within2 {
                        continue;
                    }
                    let d = hull_distance_m(&pa, &pb);
                    self.pairs_measured += 1;
                    self.pair(a.min(b), a.max(b), d, instant);
                }
            }
        }
        self.episodes.retain(|_, e| e.seen == instant);
    }

    /// Pair `(a, b)` is `d` apart at the instant numbered `instant`.
    fn pair(&mut self, a: u32, b: u32, d: f64, instant: u64) {
        let missions = [
            self.rings[a as usize].mission,
            self.rings[b as usize].mission,
        ];
        let missions = [missions[0], missions[1].filter(|m| Some(*m) != missions[0])];
        let (mut near, mut contact, mut deeper) = (false, false, false);
        let safety = self.safety_m;
        match self.episodes.get_mut(&(a, b)) {
            None if d < safety => {
                near = true;
                contact = d <= 0.0;
                let state = if contact {
                    Episode::Contact
                } else {
                    Episode::Near
                };
                let ep = Ep {
                    state,
                    seen: instant,
                    least_m: d,
                    near_for: Vec::new(),
                    contact_for: Vec::new(),
                };
                self.episodes.insert((a, b), ep);
            }
            None => {}
            Some(ep) => {
                ep.seen = instant;
                if d < ep.least_m - DEEPER_M {
                    ep.least_m = d;
                    deeper = true;
                }
                match ep.state {
                    Episode::Near if d <= 0.0 => {
                        contact = true;
                        ep.state = Episode::Contact;
                        // a new touch: every mission of the pair counts it
                        ep.contact_for.clear();
                    }
                    Episode::Contact if d > HYSTERESIS_M => ep.state = Episode::Near,
                    _ => {}
                }
                if d > safety + HYSTERESIS_M {
                    // over: the next approach is a new near miss
                    ep.seen = 0;
                }
            }
        }
        if near || contact || deeper {
            let (pa, pb) = (
                self.rings[a as usize].at_newest(),
                self.rings[b as usize].at_newest(),
            );
            tracing::debug!(
                robots = ?(a, b), d_m = d, contact, a = ?pa, b = ?pb,
                "hulls closer than the safety distance"
            );
            if let (Some(pa), Some(pb)) = (pa, pb) {
                self.episodes_begun.push(Begun {
                    robots: (a, b),
                    distance_m: d,
                    contact,
                    at: [0.5 * (pa.x + pb.x), 0.5 * (pa.y + pb.y)],
                    deeper: deeper && !(near || contact),
                });
            }
        }
        self.fleet.record(d);
        self.fleet.near_misses += u64::from(near);
        self.fleet.contacts += u64::from(contact);
        // each mission of the pair counts the episode once, the first instant it is part of it
        // under the safety distance (and the touch, touching)
        let mut ep = self.episodes.get_mut(&(a, b)).filter(|e| e.seen == instant);
        for id in missions.into_iter().flatten() {
            let Some(f) = self.missions.get_mut(&id) else {
                continue;
            };
            f.record(d);
            let Some(e) = ep.as_deref_mut() else {
                continue;
            };
            if d < safety && !e.near_for.contains(&id) {
                e.near_for.push(id);
                f.near_misses += 1;
            }
            if d <= 0.0 && e.state == Episode::Contact && !e.contact_for.contains(&id) {
                e.contact_for.push(id);
                f.contacts += 1;
            }
        }
    }

    /// Starts mission `id`'s figures (before its first run flies).
    pub fn add_mission(&mut self, id: MissionId) {
        self.missions.entry(id).or_default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, y: f64) -> HullPose {
        HullPose { x, y, theta: 0.0 }
    }

    /// Two robots abreast at `gap(t)` m between centres, heard at different moments.
    fn abreast(sep: &mut Separation, t_end: f64, gap: impl Fn(f64) -> f64) {
        let mut t = 0.0;
        while t <= t_end {
            sep.observe(0, t, pose(t, 0.0), Some(MissionId(1)));
            // the other robot's states come half a period later, on its own schedule
            let u = t + 0.013;
            sep.observe(1, u, pose(u, gap(u)), None);
            sep.evaluate();
            t += 0.02;
        }
    }

    #[test]
    fn an_approach_is_one_near_miss_and_a_touch_one_contact() {
        let mut sep = Separation::new(2, 2.0);
        sep.add_mission(MissionId(1));
        // 10 m apart closing to 2.5 m (hulls 0.5 m) at 4.7 m/s and opening again, four times
        let gap = |t: f64| 2.5 + 7.5 * ((t / 10.0) * std::f64::consts::TAU).cos().abs();
        abreast(&mut sep, 19.99, gap);
        let f = sep.fleet();
        assert_eq!((f.near_misses, f.contacts), (4, 0), "{f:?}");
        // the closest instants checked are within 0.1 m of the closest approach
        let m = f.min_separation_m.unwrap();
        assert!((m - 0.5).abs() < 0.1, "{m}");
        assert_eq!(sep.mission(MissionId(1)), f);
        assert_eq!(sep.mission(MissionId(2)), SeparationFigures::default());
        // now they touch: a contact, and a near miss with it
        let mut sep = Separation::new(2, 2.0);
        abreast(&mut sep, 9.99, |t| 10.0 - t.min(9.0));
        let f = sep.fleet();
        assert_eq!((f.near_misses, f.contacts), (1, 1), "{f:?}");
        assert_eq!(f.min_separation_m, Some(0.0));
    }

    #[test]
    fn a_mission_counts_a_near_miss_it_joins_midway() {
        // two robots 1.5 m apart, hull to hull, idle; then robot 0 takes up mission 1's run
        // beside the other and draws away: the mission's report has the near miss it was in
        let mut sep = Separation::new(2, 2.0);
        sep.add_mission(MissionId(1));
        let mut t = 0.0;
        while t <= 10.0 {
            let mission = (t >= 5.0).then_some(MissionId(1));
            let x = if t < 5.0 { 0.0 } else { 0.5 * (t - 5.0) };
            sep.observe(
                0,
                t,
                HullPose {
                    x,
                    y: 0.0,
                    theta: 0.0,
                },
                mission,
            );
            sep.observe(1, t, pose(0.0, 3.5), None);
            sep.evaluate();
            t += 0.02;
        }
        let (fleet, m) = (sep.fleet(), sep.mission(MissionId(1)));
        assert_eq!((fleet.near_misses, fleet.contacts), (1, 0), "{fleet:?}");
        assert!(
            m.min_separation_m.is_some_and(|d| (d - 1.5).abs() < 1e-9),
            "{m:?}"
        );
        assert_eq!((m.near_misses, m.contacts), (1, 0), "{m:?}");
    }

    #[test]
    fn positions_are_compared_at_the_same_instant() {
        // robot 1 follows robot 0 along x, 8.5 m behind (2.5 m between hulls), its states heard
        // 0.3 s later than robot 0's: latest against latest would put them 0.6 m closer
        let mut sep = Separation::new(2, 2.0);
        for k in 0..500 {
            let t = f64::from(k) * 0.02;
            sep.observe(0, t, pose(2.0 * t, 0.0), None);
            if t >= 0.3 {
                let u = t - 0.3;
                sep.observe(1, u, pose(2.0 * u - 8.5, 0.0), None);
            }
            sep.evaluate();
        }
        let m = sep.fleet().min_separation_m.unwrap();
        assert!((m - 2.5).abs() < 1e-9, "{m}");
        assert_eq!(sep.fleet().near_misses, 0);
        assert!(sep.instants > 400);
    }

    #[test]
    fn a_lost_robot_holds_nobody_back_and_far_robots_are_not_measured() {
        let mut sep = Separation::new(3, 2.0);
        sep.observe(0, 0.0, pose(0.0, 0.0), None);
        sep.observe(1, 0.0, pose(100.0, 0.0), None);
        sep.observe(2, 5.0, pose(0.0, 50.0), None);
        assert_eq!(sep.common_time_s(), Some(0.0));
        sep.forget(0);
        sep.forget(1);
        assert_eq!(sep.common_time_s(), Some(5.0));
        sep.evaluate();
        assert_eq!(sep.pairs_measured, 0);
        assert_eq!(sep.fleet().min_separation_m, None);
        // many robots in one grid: a line 5 m apart measures neighbours only
        let mut sep = Separation::new(100, 2.0);
        for i in 0..100 {
            sep.observe(
                i,
                1.0,
                HullPose {
                    x: 5.0 * i as f64,
                    y: 0.0,
                    theta: std::f64::consts::FRAC_PI_2,
                },
                None,
            );
        }
        sep.evaluate();
        assert_eq!(
            sep.fleet()
                .min_separation_m
                .map(|m| (m * 1e9).round() / 1e9),
            Some(3.0)
        );
        // each robot measured against those within 20 m: 3 either side
        assert_eq!(sep.pairs_measured, 99 + 98 + 97);
        assert_eq!(sep.fleet().near_misses, 0);
    }
}
