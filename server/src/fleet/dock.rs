//! The mothership's dock: unloading berths, a queue at waiting points, parking spots.
//!
//! Every run ends at the mothership, where its robot unloads. With one point for all, robots
//! arrive and unload on top of one another; here a robot coming back, once within
//! [`ASK_M`] of the mothership, is given a berth of its own when one is free; else the
//! berth's staging point [`WAIT_FIRST_M`] from it, when free, to be next; else a waiting point
//! near where it is, [`APPROACH_M`] out ([`DockLayout::waiting_near`]). A waiting robot keeps
//! station in mode `waiting`. The queue is first come first served: the order in which the
//! robots came within [`ASK_M`]. A robot that has unloaded clears its berth for its parking
//! spot (its start pose); once it is [`RELEASE_M`] from the berth, the staged robot is given the
//! berth and the head of the queue comes in to the staging point.
//!
//! The decisions are taken in the fleet's thread at each state a robot sends (each 5 ms step in
//! real time, each 20 ms of sim time headless), not in the mission manager's rounds: so the
//! queue is the same at any time scale. Pure: states in, orders out; the fleet thread sends the
//! orders ([`skimmer_proto::shm::CommandKind::Dock`]).
//!
//! Geometry (`DockLayout::around`): berths on a line 15 m west of the mothership, going south,
//! [`BERTH_SPACING_M`] apart (room for a robot to set off from one past the robot at the next); each
//! berth's staging point west of it; waiting points round the mothership, [`WAIT_SPACING_M`]
//! apart. Earlier layouts and where their contacts were: fixed points on a line 10 m apart (a
//! robot called to the berth passed the others at arm's length); an arc 80 m from the berth
//! (the berth stood empty while each robot crossed the 80 m); a lane west of the berths moving
//! up (the 50-robot loadtest's robots coming back from the east passed the whole queue). Those
//! were measured while the headless lockstep did not hold (README); after its fix, more:
//! waiting points on water still to be swept ([`WORK_CLEARANCE_M`]); 12 m and 20 m apart
//! ([`WAIT_SPACING_M`]); asked for inside the outer rings ([`ASK_M`]); whose ways crossed the
//! parking line or the way in of a robot queued before ([`WAY_CLEARANCE_M`]); berths 10 m apart
//! ([`BERTH_SPACING_M`]); points beside the parking lane, and ways past the berths
//! ([`CORE_CLEARANCE_M`]).

use std::collections::VecDeque;

use crate::plan::geometry::{dist, seg_dist, seg_seg_dist};

use skimmer_proto::shm::RobotMode;

/// Between two berths [m]: two hull lengths and more (10 m, two hull radii and the safety
/// distance, left a robot setting off from one berth touching the robot at the next: 4 contacts
/// in the 10-robot mission with 2 berths, 0 and 1 at 20 m).
pub const BERTH_SPACING_M: f64 = 20.0;
/// Waiting points are this far from the mothership [m].
pub const APPROACH_M: f64 = 80.0;
/// A robot coming back asks for a berth when it is this close to the mothership [m]: 40 m
/// outside the outermost waiting points, so that one sent to a point beside a taken one comes in
/// from outside, past its neighbour at about the points' spacing (asked on the circle, it went
/// along it, through its neighbour: the 50-robot loadtest's contacts; asked inside the outer
/// rings, robots coming back ran into those waiting there, and were sent back out through them).
pub const ASK_M: f64 = APPROACH_M + WAIT_SPACING_M * (WAIT_RINGS - 1) as f64 + 40.0;
/// A berth is free again once the robot that unloaded there is this far from it [m]: the next
/// one comes in from the staging point, 20 m off, in about 10 s, while the one leaving may be
/// turning for its next run. (At 8 m, a robot came into the berth 6.6 m from the one leaving:
/// 50-robot loadtest.)
pub const RELEASE_M: f64 = 15.0;
/// A berth's staging point, where the next robot for it waits, is this far west of it [m].
pub const WAIT_FIRST_M: f64 = 20.0;
/// A robot that has unloaded leaves its berth this far east before it turns south [m].
pub const PARK_LANE_EAST_M: f64 = 10.0;
/// The lane to the parking spots is this far south of the last berth [m].
pub const PARK_LANE_SOUTH_M: f64 = 25.0;
/// Between two waiting points, and two rings of them [m]: room for the collision avoidance to
/// take a robot through the queue. A robot crossing a field of robots holding station came
/// within 0.00 m of one when they were 20 m apart, 1.61 m at 30 m, 5.02 m at 40 m (`sim-worker`
/// test `encounters` `crossing_a_field_of_robots_holding_station`, `FIELD_M=20`); at 20 m the
/// 50-robot loadtest's robots coming back ran into the queue. (12 m, before: two robots' turns
/// touched as they set off.)
pub const WAIT_SPACING_M: f64 = 40.0;
/// A robot's way to its waiting point, and from it when called in, keeps this far from the
/// dock's lanes and from the robots waiting [m]: two hulls end on (6 m) and the safety distance
/// (2 m), and 2 m for the robot's station keeping and the pure pursuit's corner cutting.
pub const WAY_CLEARANCE_M: f64 = 10.0;
/// A robot's way to its waiting point keeps this far from the berths and their staging points
/// [m]: the water where robots come in, unload and set off (sent from the east to a point in
/// the west, a robot crossed 13 m from the staging point, was called in on the way, and wandered
/// among the robots at the berth: 50-robot loadtest).
pub const CORE_CLEARANCE_M: f64 = 40.0;
/// Rings of waiting points round the mothership, [`WAIT_SPACING_M`] apart from [`APPROACH_M`].
pub const WAIT_RINGS: usize = 6;
/// A waiting point is this far from water still to sweep [m]: a robot turning at the end of a
/// lane runs past the region by a turn's width, and a waiting robot keeps station within a few
/// metres of its point (waiting points inside a region were most of the 10-robot mission's
/// contacts: robots sweeping ran into robots waiting on their lanes).
pub const WORK_CLEARANCE_M: f64 = 15.0;

/// Where the dock's points are.
#[derive(Debug, Clone, PartialEq)]
pub struct DockLayout {
    /// the mothership [m]
    pub mothership: [f64; 2],
    /// unloading berths [m]
    pub berths: Vec<[f64; 2]>,
    /// each robot's parking spot, by fleet slot [m]
    pub parking: Vec<[f64; 2]>,
}

impl DockLayout {
    /// `berths` berths around `mothership`, and the robots' parking spots `parking`.
    pub fn around(mothership: [f64; 2], berths: usize, parking: Vec<[f64; 2]>) -> Self {
        let at = |x: f64, k: usize| {
            [
                mothership[0] + x,
                mothership[1] - BERTH_SPACING_M * k as f64,
            ]
        };
        Self {
            mothership,
            berths: (0..berths).map(|k| at(-15.0, k)).collect(),
            parking,
        }
    }

    /// Berth `b`'s staging point [m]: [`WAIT_FIRST_M`] west of it, where the next robot for
    /// the berth waits while it is taken, so that the way in is short (a queue 80 m out left
    /// the berth empty while each robot crossed those 80 m: one berth served one robot in
    /// 100 s).
    pub fn staging(&self, b: usize) -> [f64; 2] {
        let p = self.berths[b];
        [p[0] - WAIT_FIRST_M, p[1]]
    }

    /// The way from berth `b` to parking spot `spot` [m]: east out of the berth, south past
    /// the last berth, east on a lane below them all, and north into the spot. Straight from
    /// the berth to the spot, a robot ran along the line of parked robots (they park on one
    /// line east of the mothership), through each one short of its own.
    pub fn park_via(&self, b: usize, spot: [f64; 2]) -> [[f64; 2]; 3] {
        let berth = self.berths[b];
        let x = berth[0] + PARK_LANE_EAST_M;
        let lane_y = self.mothership[1]
            - BERTH_SPACING_M * self.berths.len().saturating_sub(1) as f64
            - PARK_LANE_SOUTH_M;
        [[x, berth[1]], [x, lane_y], [spot[0], lane_y]]
    }

    /// The dock's own lanes [m]: each staging point to its berth (the first
    /// `berths.len()`), each berth's way out to the parking lane ([`Self::park_via`]), the lane
    /// to the farthest parking spot, and each spot's last leg up from the lane.
    fn lanes(&self) -> Vec<([f64; 2], [f64; 2])> {
        let mut lanes: Vec<_> = (0..self.berths.len())
            .map(|b| (self.staging(b), self.berths[b]))
            .collect();
        let mut lane_x = (f64::INFINITY, f64::NEG_INFINITY);
        let mut lane_y = self.mothership[1];
        for (b, &berth) in self.berths.iter().enumerate() {
            let via = self.park_via(b, berth);
            lanes.push((berth, via[0]));
            lanes.push((via[0], via[1]));
            lane_x.0 = lane_x.0.min(via[1][0]);
            lane_y = via[1][1];
        }
        for s in &self.parking {
            lanes.push(([s[0], lane_y], *s));
            lane_x = (lane_x.0.min(s[0]), lane_x.1.max(s[0]));
        }
        if lane_x.0 < lane_x.1 {
            lanes.push(([lane_x.0, lane_y], [lane_x.1, lane_y]));
        }
        lanes
    }

    /// A waiting point for a robot that asked at `pos`: on the circle [`APPROACH_M`] around
    /// the mothership (or a ring further out), at the robot's bearing or the nearest
    /// [`WAIT_SPACING_M`] steps round it that is that far from every point in `taken` and 20 m
    /// from the berths, their staging points and the dock's lanes (the parking spots among
    /// them: a point 5 m off the parking lane had a robot going to park brush the one waiting
    /// there); and whose ways keep [`WAY_CLEARANCE_M`] clear, and the way there
    /// [`CORE_CLEARANCE_M`] from the berths. What stays in the way while robots wait must be
    /// clear: the way there from `pos` and the way from it to the nearest staging point (where it is
    /// called in) off the dock's lanes ([`Self::lanes`]: 50 robots coming back from the
    /// north-east, sent round to the south, crossed the parking line and its lane), and the point
    /// off the ways of the robots queued before it (called in before it; its own way may pass
    /// their points, empty by then, so the queue stacks outward along its ways). What it passes
    /// once, on its way there, should be: the robots waiting. The queue waits where it came from,
    /// spread round the mothership: no robot joins it through the others (on a lane west of the
    /// berths, robots coming back from the east passed the whole queue). Points off water still
    /// to sweep (`work_near`) come first; among them the first whose ways are clear, else the
    /// clearest: off the ways of those queued before it first, then off the lanes, then passing
    /// the waiting robots widest; then, with water to sweep all round, the same anywhere.
    pub fn waiting_near(
        &self,
        pos: [f64; 2],
        taken: &[[f64; 2]],
        work_near: &dyn Fn([f64; 2]) -> bool,
    ) -> [f64; 2] {
        let m = self.mothership;
        let bearing = (pos[1] - m[1]).atan2(pos[0] - m[0]);
        let step = WAIT_SPACING_M / APPROACH_M;
        let lanes = self.lanes();
        let clear = |p: [f64; 2]| {
            taken.iter().all(|&q| dist(p, q) >= WAIT_SPACING_M)
                && self.berths.iter().all(|&q| dist(p, q) >= 20.0)
                && (0..self.berths.len()).all(|b| dist(p, self.staging(b)) >= 20.0)
                && lanes.iter().all(|l| seg_dist(p, l.0, l.1) >= 20.0)
        };
        // the berths and their staging points, which the way to a waiting point keeps
        // `CORE_CLEARANCE_M` from
        let core: Vec<[f64; 2]> = (0..self.berths.len())
            .flat_map(|b| [self.berths[b], self.staging(b)])
            .collect();
        let staging_lanes = self.berths.len();
        let called_to = |p: [f64; 2]| {
            (0..self.berths.len())
                .map(|b| self.staging(b))
                .min_by(|a, b| dist(p, *a).total_cmp(&dist(p, *b)))
                .unwrap_or(m)
        };
        // how clear `p` and its ways are [m], in order of what matters most: `p` off the ways
        // of the robots queued before it (called in before it, they would run into it); its
        // ways there and on to the staging point off the dock's lanes; the way there off the
        // robots waiting (passed once, under way). The queue is called in its order: `p`'s own
        // way on passes the points of robots called before it, gone by then (so the queue
        // stacks out along its ways).
        let min = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::INFINITY, f64::min);
        let ways_clearance = |p: [f64; 2]| {
            let out = called_to(p);
            let on_way = min(&mut taken.iter().map(|&q| seg_dist(p, q, called_to(q))));
            let lanes_in = lanes.iter().map(|l| seg_seg_dist(pos, p, l.0, l.1));
            let lanes_out = lanes[staging_lanes..]
                .iter()
                .map(|l| seg_seg_dist(p, out, l.0, l.1));
            // past the berths at `CORE_CLEARANCE_M` counts as past a lane at `WAY_CLEARANCE_M`
            let by_core = core
                .iter()
                .map(|&q| seg_dist(q, pos, p) - (CORE_CLEARANCE_M - WAY_CLEARANCE_M));
            let across = min(&mut lanes_in.chain(lanes_out).chain(by_core));
            let passes = min(&mut taken.iter().map(|&q| seg_dist(q, pos, p)));
            [on_way, across, passes]
        };
        // whether water still to sweep lies along `a`–`b` short of the last
        // `CORE_CLEARANCE_M` to the staging point `b` (the dock's own water): `work_near` every
        // `WORK_CLEARANCE_M` (its radius) from `a` on, so that nothing between is missed by much
        let work_on_way = |a: [f64; 2], b: [f64; 2]| {
            let d = dist(a, b);
            let l = d - CORE_CLEARANCE_M;
            let n = (l / WORK_CLEARANCE_M).ceil() as usize;
            (1..=n).any(|i| {
                let f = (i as f64 * WORK_CLEARANCE_M).min(l) / d;
                work_near([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])])
            })
        };
        let mut first = None;
        // out of the work first; then, with water to sweep all round, anywhere; in each, the
        // first point clear in every way, else the clearest in the order above
        for off_work in [true, false] {
            let mut best: Option<([f64; 3], [f64; 2])> = None;
            for ring in 0..WAIT_RINGS {
                let r = APPROACH_M + WAIT_SPACING_M * ring as f64;
                let step = step * APPROACH_M / r;
                let n = (std::f64::consts::TAU / step) as i64;
                for k in 0..=n / 2 {
                    for sign in [1.0, -1.0] {
                        let a = bearing + sign * k as f64 * step;
                        let p = [m[0] + r * a.cos(), m[1] + r * a.sin()];
                        first.get_or_insert(p);
                        if !clear(p) || (off_work && work_near(p)) {
                            continue;
                        }
                        let c = ways_clearance(p).map(|d| d.min(WAY_CLEARANCE_M));
                        let ways_clear = c.iter().all(|&d| d >= WAY_CLEARANCE_M);
                        let better = ways_clear || best.is_none_or(|(b, _)| c > b);
                        // sampled last, for the few points that would be taken: the way in
                        // from it when called crosses no water still to sweep
                        if better && off_work && work_on_way(p, called_to(p)) {
                            continue;
                        }
                        if ways_clear {
                            return p;
                        }
                        if better {
                            best = Some((c, p));
                        }
                    }
                }
            }
            if let Some(([on_way, across, passes], p)) = best {
                tracing::debug!(
                    ?pos,
                    ?p,
                    on_way,
                    across,
                    passes,
                    queued = taken.len(),
                    "no waiting point with clear ways"
                );
                return p;
            }
        }
        // a queue that fills every ring: at the bearing (not kept clear)
        first.unwrap_or(pos)
    }
}

/// What the dock tells a robot: where its run ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DockOrder {
    /// unload at `point`, then go to `park` by way of `via`
    Berth {
        /// the berth [m]
        point: [f64; 2],
        /// its parking spot [m]
        park: [f64; 2],
        /// the way there ([`DockLayout::park_via`]) [m]
        via: [[f64; 2]; 3],
    },
    /// hold at `point` until a berth is given
    Wait {
        /// the waiting point [m]
        point: [f64; 2],
    },
}

/// What a robot holds of the dock.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Holds {
    Nothing,
    /// a waiting point, in the queue
    Queued([f64; 2]),
    /// berth `b`'s staging point: the next at `b`
    Staged(usize),
    /// berth `b`; whether it has unloaded there yet
    Berth(usize, bool),
}

/// The dock's state (module docs).
#[derive(Debug)]
pub struct Dock {
    layout: DockLayout,
    /// the robot at each berth
    berth_of: Vec<Option<usize>>,
    /// the robot at each berth's staging point
    staged_of: Vec<Option<usize>>,
    holds: Vec<Holds>,
    queue: VecDeque<usize>,
    /// berths given, in order: (robot slot, berth) — what the tests check the queue by
    pub given: Vec<(usize, usize)>,
    /// most robots in the queue at once (the staged ones included)
    pub longest_queue: usize,
}

impl Dock {
    /// The dock of `layout`, for `robots` robots.
    pub fn new(layout: DockLayout, robots: usize) -> Self {
        Self {
            berth_of: vec![None; layout.berths.len()],
            staged_of: vec![None; layout.berths.len()],
            holds: vec![Holds::Nothing; robots],
            queue: VecDeque::new(),
            given: Vec::new(),
            longest_queue: 0,
            layout,
        }
    }

    /// The layout.
    pub fn layout(&self) -> &DockLayout {
        &self.layout
    }

    /// Robot `slot` is at `pos` in mode `mode`; orders for robots go to `out`. `work_near(p)`:
    /// whether water still to sweep is within [`WORK_CLEARANCE_M`] of `p` (no robot is made to
    /// wait there).
    pub fn observe(
        &mut self,
        slot: usize,
        mode: RobotMode,
        pos: [f64; 2],
        out: &mut Vec<(usize, DockOrder)>,
        work_near: &dyn Fn([f64; 2]) -> bool,
    ) {
        let Some(&holds) = self.holds.get(slot) else {
            return;
        };
        let near = |p: [f64; 2], r: f64| (p[0] - pos[0]).powi(2) + (p[1] - pos[1]).powi(2) < r * r;
        match holds {
            // coming back; or waiting with nothing held: a mothership restarted under a queue
            // (its dock starts empty) takes the waiting robots in again
            Holds::Nothing
                if (mode == RobotMode::Returning && near(self.layout.mothership, ASK_M))
                    || mode == RobotMode::Waiting =>
            {
                self.request(slot, pos, out, work_near);
            }
            Holds::Berth(b, unloaded) => {
                // on the way in it may be far off; once it has unloaded, it frees the berth
                // when it is off (on a new run sweeping lanes within 15 m of the berth, it held
                // the berth all its run, and came back with it: the soak's map lies by the
                // dock), or back from another run
                let off = !near(self.layout.berths[b], RELEASE_M);
                let away = match mode {
                    RobotMode::Unloading => {
                        self.holds[slot] = Holds::Berth(b, true);
                        false
                    }
                    RobotMode::Returning => unloaded,
                    RobotMode::Idle | RobotMode::Transiting | RobotMode::Sweeping => off,
                    _ => unloaded && off,
                };
                if away {
                    self.release(slot, out);
                }
            }
            Holds::Queued(_) | Holds::Staged(_) => {
                // it left the queue: a new run, an abort (a return home keeps its place)
                if !matches!(
                    mode,
                    RobotMode::Returning
                        | RobotMode::Waiting
                        | RobotMode::Paused
                        | RobotMode::LinkLost
                ) {
                    self.release(slot, out);
                }
            }
            Holds::Nothing => {}
        }
    }

    /// Robot `slot` is lost: what it held is free.
    pub fn lost(&mut self, slot: usize, out: &mut Vec<(usize, DockOrder)>) {
        self.release(slot, out);
    }

    /// Robots waiting now, staged ones included.
    fn waiting_count(&self) -> usize {
        self.queue.len() + self.staged_of.iter().flatten().count()
    }

    /// A berth for `slot` (at `pos`), else a staging point, else a waiting point at the end of
    /// the queue.
    fn request(
        &mut self,
        slot: usize,
        pos: [f64; 2],
        out: &mut Vec<(usize, DockOrder)>,
        work_near: &dyn Fn([f64; 2]) -> bool,
    ) {
        let free = |b: usize| self.berth_of[b].is_none() && self.staged_of[b].is_none();
        if let Some(b) = (0..self.berth_of.len()).find(|&b| free(b)) {
            self.give(slot, b, out);
            return;
        }
        if self.queue.is_empty()
            && let Some(b) = self.staged_of.iter().position(Option::is_none)
        {
            self.stage(slot, b, out);
            return;
        }
        let taken: Vec<[f64; 2]> = self
            .holds
            .iter()
            .filter_map(|h| match h {
                Holds::Queued(p) => Some(*p),
                _ => None,
            })
            .collect();
        let point = self.layout.waiting_near(pos, &taken, work_near);
        self.holds[slot] = Holds::Queued(point);
        self.queue.push_back(slot);
        self.longest_queue = self.longest_queue.max(self.waiting_count());
        out.push((slot, DockOrder::Wait { point }));
    }

    fn stage(&mut self, slot: usize, b: usize, out: &mut Vec<(usize, DockOrder)>) {
        self.staged_of[b] = Some(slot);
        self.holds[slot] = Holds::Staged(b);
        self.longest_queue = self.longest_queue.max(self.waiting_count());
        out.push((
            slot,
            DockOrder::Wait {
                point: self.layout.staging(b),
            },
        ));
    }

    fn give(&mut self, slot: usize, b: usize, out: &mut Vec<(usize, DockOrder)>) {
        self.berth_of[b] = Some(slot);
        self.holds[slot] = Holds::Berth(b, false);
        self.given.push((slot, b));
        let park = self
            .layout
            .parking
            .get(slot)
            .copied()
            .unwrap_or(self.layout.mothership);
        out.push((
            slot,
            DockOrder::Berth {
                point: self.layout.berths[b],
                park,
                via: self.layout.park_via(b, park),
            },
        ));
    }

    /// The head of the queue to berth `b`'s staging point, if it is free.
    fn restage(&mut self, b: usize, out: &mut Vec<(usize, DockOrder)>) {
        if self.staged_of[b].is_none()
            && let Some(next) = self.queue.pop_front()
        {
            self.stage(next, b, out);
        }
    }

    /// Frees what `slot` holds: a freed berth goes to the robot staged for it (else to the head
    /// of the queue, else to one staged for another berth), a freed staging point to the head
    /// of the queue.
    fn release(&mut self, slot: usize, out: &mut Vec<(usize, DockOrder)>) {
        match self.holds.get(slot).copied() {
            Some(Holds::Berth(b, _)) => {
                self.berth_of[b] = None;
                self.holds[slot] = Holds::Nothing;
                // the robot staged for it, else the head of the queue, else one staged for
                // another berth
                let next = self.staged_of[b]
                    .take()
                    .or_else(|| self.queue.pop_front())
                    .or_else(|| self.staged_of.iter_mut().find_map(Option::take));
                if let Some(next) = next {
                    self.give(next, b, out);
                }
                for b in 0..self.staged_of.len() {
                    self.restage(b, out);
                }
            }
            Some(Holds::Staged(b)) => {
                self.staged_of[b] = None;
                self.holds[slot] = Holds::Nothing;
                self.restage(b, out);
            }
            Some(Holds::Queued(_)) => {
                self.holds[slot] = Holds::Nothing;
                self.queue.retain(|&r| r != slot);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use RobotMode::*;

    fn dock(berths: usize) -> Dock {
        let parking = (0..4).map(|i| [10.0 * i as f64, 0.0]).collect();
        Dock::new(DockLayout::around([0.0, 0.0], berths, parking), 4)
    }

    fn berth(d: &Dock, b: usize, park: [f64; 2]) -> DockOrder {
        DockOrder::Berth {
            point: d.layout().berths[b],
            park,
            via: d.layout().park_via(b, park),
        }
    }

    #[test]
    fn one_berth_serves_the_robots_in_the_order_they_came_back() {
        let mut d = dock(1);
        let mut out = Vec::new();
        let staging = d.layout().staging(0);
        // far out: nothing asked yet
        d.observe(2, Returning, [ASK_M + 10.0, 0.0], &mut out, &|_| false);
        assert!(out.is_empty());
        // robot 2 comes within ASK_M first (north), then 0 and 3 (north-west)
        d.observe(2, Returning, [0.0, 70.0], &mut out, &|_| false);
        d.observe(0, Returning, [-70.0, 5.0], &mut out, &|_| false);
        d.observe(3, Returning, [-70.0, 5.0], &mut out, &|_| false);
        assert_eq!(out.len(), 3, "{out:?}");
        assert_eq!(out[0], (2, berth(&d, 0, [20.0, 0.0])));
        assert_eq!(out[1], (0, DockOrder::Wait { point: staging }));
        // 3 waits where it came from, 80 m out at its bearing
        let DockOrder::Wait { point: w3 } = out[2].1 else {
            panic!("{out:?}")
        };
        let k = APPROACH_M / 70.0f64.hypot(5.0);
        assert!((w3[0] + 70.0 * k).hypot(w3[1] - 5.0 * k) < 1e-9, "{w3:?}");
        out.clear();
        // 2 unloads, then parks: the berth is free once it is 15 m away, and goes to the staged
        // 0; 3 comes in to the staging point
        d.observe(2, Unloading, d.layout().berths[0], &mut out, &|_| false);
        d.observe(2, Idle, [-5.0, -8.0], &mut out, &|_| false);
        assert!(out.is_empty());
        d.observe(2, Idle, [-5.0, -12.0], &mut out, &|_| false);
        assert_eq!(
            out,
            [
                (0, berth(&d, 0, [0.0, 0.0])),
                (3, DockOrder::Wait { point: staging })
            ]
        );
        out.clear();
        // 1 asks now: it waits, behind 3
        d.observe(1, Returning, [0.0, -75.0], &mut out, &|_| false);
        assert!(matches!(out[..], [(1, DockOrder::Wait { .. })]), "{out:?}");
        out.clear();
        // 3 leaves the queue (aborted): 1 comes to the staging point; 0 leaves its berth on a
        // new run: the berth goes to 1
        d.observe(3, Idle, [100.0, 0.0], &mut out, &|_| false);
        assert_eq!(out, [(1, DockOrder::Wait { point: staging })]);
        out.clear();
        d.observe(0, Transiting, [100.0, 0.0], &mut out, &|_| false);
        assert_eq!(out, [(1, berth(&d, 0, [10.0, 0.0]))]);
        let order: Vec<usize> = d.given.iter().map(|g| g.0).collect();
        assert_eq!(order, [2, 0, 1]);
        assert_eq!(d.longest_queue, 2);
    }

    #[test]
    fn waiting_points_keep_their_distance_round_the_mothership() {
        let parking: Vec<[f64; 2]> = (0..50).map(|i| [10.0 * (i + 1) as f64, 0.0]).collect();
        let l = DockLayout::around([0.0, 0.0], 2, parking.clone());
        let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        // 60 robots all asking from the north-east: spread round, each far enough from the rest
        let mut taken = Vec::new();
        for _ in 0..60 {
            let p = l.waiting_near([50.0, 50.0], &taken, &|_| false);
            for q in &taken {
                assert!(dist(p, *q) >= WAIT_SPACING_M - 1e-9, "{p:?} by {q:?}");
            }
            for q in l.berths.iter().chain(&parking) {
                assert!(dist(p, *q) >= 20.0 - 1e-9, "{p:?} by {q:?}");
            }
            assert!(p[0].hypot(p[1]) >= APPROACH_M - 1e-9, "{p:?}");
            taken.push(p);
        }
        // the first at the robot's bearing, 80 m out
        let p = taken[0];
        assert!((p[0] - p[1]).abs() < 1e-9 && (p[0].hypot(p[1]) - 80.0).abs() < 1e-9);
        // the staging points are the berths' own, 20 m west
        assert_eq!(l.staging(1), [l.berths[1][0] - 20.0, l.berths[1][1]]);
    }

    #[test]
    fn no_robot_waits_on_water_still_to_sweep_or_behind_it() {
        let l = DockLayout::around([0.0, 0.0], 1, vec![[10.0, 0.0]]);
        // a region north of the mothership, y 40..100: robots come back from it
        let work = |p: [f64; 2]| p[1] > 40.0 - WORK_CLEARANCE_M && p[1] < 100.0 + WORK_CLEARANCE_M;
        let staging = l.staging(0);
        let mut taken = Vec::new();
        for k in 0..20 {
            let p = l.waiting_near([0.0, 60.0], &taken, &work);
            assert!(!work(p), "{p:?} waits on the work");
            // nor beyond it: called in from a point north of the region, a robot ran down the
            // lanes' ends past the robots sweeping (10-robot mission)
            for i in 0..=100 {
                let f = f64::from(i) / 100.0;
                let q = [
                    p[0] + f * (staging[0] - p[0]),
                    p[1] + f * (staging[1] - p[1]),
                ];
                let far = dist(q, staging) > CORE_CLEARANCE_M;
                assert!(
                    !far || !work(q),
                    "robot {k} at {p:?}: its way in crosses the work at {q:?}"
                );
            }
            taken.push(p);
        }
        // water all round: the rings are used anyway, each point clear of the others
        let p = l.waiting_near([0.0, 60.0], &[], &|_| true);
        assert!((p[0].hypot(p[1]) - APPROACH_M).abs() < 1e-9, "{p:?}");
    }

    /// The 50-robot loadtest's dock: one berth, 50 parking spots east.
    fn loadtest_layout() -> DockLayout {
        let parking = (0..50).map(|i| [10.0 * (i + 1) as f64, 0.0]).collect();
        DockLayout::around([0.0, 0.0], 1, parking)
    }

    /// The 50-robot loadtest's work: everything north of y = 10 m.
    fn loadtest_work(p: [f64; 2]) -> bool {
        p[1] > 10.0 - WORK_CLEARANCE_M
    }

    #[test]
    fn the_ways_to_and_from_a_waiting_point_pass_nobody() {
        // the 50-robot loadtest's dock: 50 parking spots east, the work north of y = 10 m
        let (l, work) = (loadtest_layout(), loadtest_work);
        let lanes = l.lanes();
        let staging = l.staging(0);
        let mut taken: Vec<[f64; 2]> = Vec::new();
        // robots coming back from the north-east, north and north-west
        for k in 0..12 {
            let a = [0.9f64, 1.6, 2.3][k % 3];
            let pos = [ASK_M * a.cos(), ASK_M * a.sin()];
            let p = l.waiting_near(pos, &taken, &work);
            assert!(!work(p), "{p:?}");
            // the ways never cross the dock's lanes (the parking line among them)
            for (a, b) in &lanes {
                let d = seg_seg_dist(pos, p, *a, *b);
                assert!(
                    d >= WAY_CLEARANCE_M,
                    "robot {k}: {pos:?} → {p:?} by {a:?}–{b:?}"
                );
            }
            for (a, b) in &lanes[1..] {
                let d = seg_seg_dist(p, staging, *a, *b);
                assert!(
                    d >= WAY_CLEARANCE_M,
                    "robot {k}: {p:?} called, by {a:?}–{b:?}"
                );
            }
            // no robot waits on the way of one called in before it
            for &q in &taken {
                assert!(
                    seg_dist(p, q, staging) >= WAY_CLEARANCE_M,
                    "robot {k} {p:?} on {q:?}"
                );
            }
            // and, while there is room, the way there passes no robot waiting
            let passes = taken.iter().map(|&q| seg_dist(q, pos, p));
            let closest = passes.fold(f64::INFINITY, f64::min);
            if k < 6 {
                assert!(
                    closest >= WAY_CLEARANCE_M,
                    "robot {k}: {pos:?} → {p:?}: {closest} m"
                );
            }
            taken.push(p);
        }
    }

    #[test]
    fn robots_coming_back_from_the_east_wait_clear_of_the_dock_and_its_lanes() {
        // the 50-robot loadtest's dock and work (north of y = 10 m); 40 robots come back from
        // east-north-east, over the parking line: none waits by a lane (one waited 5 m off the
        // parking lane), and none is sent across the berths to wait (one sent west passed 13 m
        // from the staging point)
        let (l, work) = (loadtest_layout(), loadtest_work);
        let lanes = l.lanes();
        let core = [l.berths[0], l.staging(0)];
        let mut taken: Vec<[f64; 2]> = Vec::new();
        let pos = [312.0, 67.0];
        for k in 0..40 {
            let p = l.waiting_near(pos, &taken, &work);
            for (a, b) in &lanes {
                assert!(
                    seg_dist(p, *a, *b) >= 20.0,
                    "robot {k} at {p:?} by {a:?}–{b:?}"
                );
            }
            // the first 30: past them, the clearest points left send the way in by the berths
            // (30 robots queued from one side: the 50-robot loadtest queues fewer)
            for q in core.iter().filter(|_| k < 30) {
                let d = seg_dist(*q, pos, p);
                assert!(
                    d >= CORE_CLEARANCE_M,
                    "robot {k}: to {p:?}, {d:.1} m from {q:?}"
                );
            }
            taken.push(p);
        }
    }

    #[test]
    fn a_robot_back_from_a_run_by_the_berth_has_freed_it() {
        // robot 0 unloads, then takes a run whose lanes pass within 15 m of the berth, and
        // comes back: it frees the berth (it held it all its run, and the queue stood still:
        // the soak's map by the dock), robot 1, waiting at the staging point, gets it
        let mut d = dock(1);
        let mut out = Vec::new();
        let b0 = d.layout().berths[0];
        d.observe(0, Returning, [0.0, 70.0], &mut out, &|_| false);
        d.observe(1, Returning, [-70.0, 5.0], &mut out, &|_| false);
        assert!(matches!(out[1], (1, DockOrder::Wait { .. })), "{out:?}");
        out.clear();
        d.observe(0, Unloading, b0, &mut out, &|_| false);
        d.observe(0, Transiting, [b0[0], 5.0], &mut out, &|_| false);
        d.observe(0, Sweeping, [b0[0], 12.0], &mut out, &|_| false);
        assert!(out.is_empty(), "{out:?}");
        d.observe(0, Returning, [b0[0] + 5.0, 10.0], &mut out, &|_| false);
        assert_eq!(out[0], (1, berth(&d, 0, [10.0, 0.0])));
        // on its way in robot 1 holds the berth however far it is
        out.clear();
        d.observe(1, Returning, [-70.0, 5.0], &mut out, &|_| false);
        assert!(
            matches!(out[..], [] | [(0, DockOrder::Wait { .. })]),
            "{out:?}"
        );
    }

    #[test]
    fn free_berths_are_given_first_and_a_lost_robot_frees_its_own() {
        let mut d = dock(2);
        let mut out = Vec::new();
        for r in 0..3 {
            d.observe(r, Returning, [0.0, 10.0], &mut out, &|_| false);
        }
        let b = d.layout().berths.clone();
        assert_eq!(b, [[-15.0, 0.0], [-15.0, -20.0]]);
        assert!(matches!(out[0].1, DockOrder::Berth { point, .. } if point == b[0]));
        assert!(matches!(out[1].1, DockOrder::Berth { point, .. } if point == b[1]));
        assert!(matches!(out[2].1, DockOrder::Wait { .. }));
        out.clear();
        d.lost(1, &mut out);
        assert_eq!(out, [(2, berth(&d, 1, [20.0, 0.0]))]);
        // asking again while holding a berth changes nothing
        out.clear();
        d.observe(2, Returning, [0.0, 10.0], &mut out, &|_| false);
        assert!(out.is_empty());
        // a robot found waiting with nothing held (a restarted mothership) is queued again
        let mut d = dock(1);
        d.observe(3, Waiting, [0.0, -80.0], &mut out, &|_| false);
        assert!(matches!(out[..], [(3, DockOrder::Berth { .. })]), "{out:?}");
    }
}
