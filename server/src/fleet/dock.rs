//! The mothership's dock: unloading berths, a queue at waiting points, parking spots.
//!
//! Every run ends at the mothership, where its robot unloads. With one point for all, robots
//! arrive and unload on top of one another; here a robot coming back is given a berth of its own
//! when one is free, else a waiting point, where it keeps station in mode `waiting`, in a queue,
//! first come first served: the order in which the robots came within [`APPROACH_M`] of the
//! mothership on their way back. A robot that has unloaded clears its berth for its parking spot
//! (its start pose), and the berth goes to the head of the queue once the robot is
//! [`RELEASE_M`] from it.
//!
//! The decisions are taken in the fleet's thread at each state a robot sends (each 5 ms step in
//! real time, each 20 ms of sim time headless), not in the mission manager's 20 Hz rounds of wall
//! time, which headless are tens of seconds of sim time apart: so the queue is the same at any
//! time scale. Pure: states in, orders out; the fleet thread sends the orders
//! ([`skimmer_proto::shm::CommandKind::Dock`]).
//!
//! Geometry (`DockLayout::around`): berths on a line 15 m west of the mothership, going south,
//! [`BERTH_SPACING_M`] apart (10 m is more than two hull radii plus the safety distance, 8.3 m,
//! so two robots at neighbouring berths are clear of each other whatever their headings);
//! waiting points on an arc south of the first berth ([`DockLayout::waiting`]). Waiting
//! points on a straight line 10 m apart were where every contact of a 10-robot mission was: a
//! robot leaving for the berth, or arriving, passed its neighbours at arm's length.

use std::collections::VecDeque;

use skimmer_proto::shm::RobotMode;

/// Between two berths, and two waiting points [m].
pub const BERTH_SPACING_M: f64 = 10.0;
/// A robot coming back asks for a berth when it is this close to the mothership [m].
pub const APPROACH_M: f64 = 80.0;
/// A berth is free again once the robot that unloaded there is this far from it [m].
pub const RELEASE_M: f64 = 8.0;
/// Radius of the arc of waiting points around the first berth [m].
pub const WAIT_RING_M: f64 = 80.0;
/// Waiting points on one arc (7° apart, 185° to 353°).
pub const WAIT_PER_RING: usize = 25;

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

    /// Waiting point `q` [m] (as many as there are robots in the queue): on an arc
    /// [`WAIT_RING_M`] around the first berth, from west (185°) round by the south towards east,
    /// 7° (9.8 m) apart, so that the straight way from each point to the berth passes no other
    /// point; past [`WAIT_PER_RING`] points, on arcs 40 m farther out (whose ways do pass the
    /// inner points: a queue that long is not kept clear).
    pub fn waiting(&self, q: usize) -> [f64; 2] {
        let berth = self.berths.first().copied().unwrap_or(self.mothership);
        let (ring, k) = (q / WAIT_PER_RING, q % WAIT_PER_RING);
        let r = WAIT_RING_M + 40.0 * ring as f64;
        let (s, c) = (185.0 + 7.0 * k as f64).to_radians().sin_cos();
        [berth[0] + r * c, berth[1] + r * s]
    }
}

/// What the dock tells a robot: where its run ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DockOrder {
    /// unload at `point`, then go to `park`
    Berth {
        /// the berth [m]
        point: [f64; 2],
        /// its parking spot [m]
        park: [f64; 2],
    },
    /// hold at `point` until a berth is given
    Wait {
        /// the waiting point [m]
        point: [f64; 2],
    },
}

/// What a robot holds of the dock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Holds {
    Nothing,
    /// waiting point `q`, in the queue
    Queued(usize),
    /// berth `b`
    Berth(usize),
}

/// The dock's state (module docs).
#[derive(Debug)]
pub struct Dock {
    layout: DockLayout,
    /// the robot at each berth
    berth_of: Vec<Option<usize>>,
    /// the robot at each waiting point
    waiting_of: Vec<Option<usize>>,
    holds: Vec<Holds>,
    queue: VecDeque<usize>,
    /// berths given, in order: (robot slot, berth) — what the tests check the queue by
    pub given: Vec<(usize, usize)>,
    /// most robots in the queue at once
    pub longest_queue: usize,
}

impl Dock {
    /// The dock of `layout`, for `robots` robots.
    pub fn new(layout: DockLayout, robots: usize) -> Self {
        Self {
            berth_of: vec![None; layout.berths.len()],
            waiting_of: Vec::new(),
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

    /// Robot `slot` is at `pos` in mode `mode`; orders for robots go to `out`.
    pub fn observe(
        &mut self,
        slot: usize,
        mode: RobotMode,
        pos: [f64; 2],
        out: &mut Vec<(usize, DockOrder)>,
    ) {
        let Some(&holds) = self.holds.get(slot) else {
            return;
        };
        let near = |p: [f64; 2], r: f64| (p[0] - pos[0]).powi(2) + (p[1] - pos[1]).powi(2) < r * r;
        match holds {
            // coming back; or waiting with nothing held: a mothership restarted under a queue
            // (its dock starts empty) takes the waiting robots in again
            Holds::Nothing
                if (mode == RobotMode::Returning && near(self.layout.mothership, APPROACH_M))
                    || mode == RobotMode::Waiting =>
            {
                self.request(slot, out);
            }
            Holds::Berth(b) => {
                let away = matches!(
                    mode,
                    RobotMode::Idle | RobotMode::Transiting | RobotMode::Sweeping
                ) && !near(self.layout.berths[b], RELEASE_M);
                if away {
                    self.release(slot, out);
                }
            }
            Holds::Queued(_) => {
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

    /// A berth for `slot`, or the end of the queue.
    fn request(&mut self, slot: usize, out: &mut Vec<(usize, DockOrder)>) {
        if let Some(b) = self.berth_of.iter().position(Option::is_none) {
            self.give(slot, b, out);
            return;
        }
        let q = match self.waiting_of.iter().position(Option::is_none) {
            Some(q) => q,
            None => {
                self.waiting_of.push(None);
                self.waiting_of.len() - 1
            }
        };
        self.waiting_of[q] = Some(slot);
        self.holds[slot] = Holds::Queued(q);
        self.queue.push_back(slot);
        self.longest_queue = self.longest_queue.max(self.queue.len());
        out.push((
            slot,
            DockOrder::Wait {
                point: self.layout.waiting(q),
            },
        ));
    }

    fn give(&mut self, slot: usize, b: usize, out: &mut Vec<(usize, DockOrder)>) {
        self.berth_of[b] = Some(slot);
        self.holds[slot] = Holds::Berth(b);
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
            },
        ));
    }

    /// Frees what `slot` holds; a freed berth goes to the head of the queue.
    fn release(&mut self, slot: usize, out: &mut Vec<(usize, DockOrder)>) {
        match self.holds.get(slot).copied() {
            Some(Holds::Berth(b)) => {
                self.berth_of[b] = None;
                self.holds[slot] = Holds::Nothing;
                if let Some(next) = self.queue.pop_front() {
                    if let Holds::Queued(q) = self.holds[next] {
                        self.waiting_of[q] = None;
                    }
                    self.give(next, b, out);
                }
            }
            Some(Holds::Queued(q)) => {
                self.waiting_of[q] = None;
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

    #[test]
    fn one_berth_serves_the_robots_in_the_order_they_came_back() {
        let mut d = dock(1);
        let mut out = Vec::new();
        // far out: nothing asked yet
        d.observe(2, Returning, [200.0, 0.0], &mut out);
        assert!(out.is_empty());
        // robot 2 comes within 80 m first, then 0, then 3
        for r in [2, 0, 3] {
            d.observe(r, Returning, [50.0, 10.0], &mut out);
        }
        let berth = d.layout().berths[0];
        let (w0, w1) = (d.layout().waiting(0), d.layout().waiting(1));
        assert_eq!(
            out,
            [
                (
                    2,
                    DockOrder::Berth {
                        point: berth,
                        park: [20.0, 0.0]
                    }
                ),
                (0, DockOrder::Wait { point: w0 }),
                (3, DockOrder::Wait { point: w1 }),
            ]
        );
        out.clear();
        // 2 unloads, then parks: the berth is free once it is 8 m away, and goes to 0
        d.observe(2, Unloading, berth, &mut out);
        d.observe(2, Idle, [berth[0] + 5.0, berth[1]], &mut out);
        assert!(out.is_empty());
        d.observe(2, Idle, [berth[0] + 9.0, berth[1]], &mut out);
        assert_eq!(
            out,
            [(
                0,
                DockOrder::Berth {
                    point: berth,
                    park: [0.0, 0.0]
                }
            )]
        );
        out.clear();
        // a robot that asks now queues at the freed waiting point 0, behind 3
        d.observe(1, Returning, [0.0, 60.0], &mut out);
        assert_eq!(out, [(1, DockOrder::Wait { point: w0 })]);
        out.clear();
        // 3 leaves the queue (aborted); 0 leaves its berth on a new run: the berth goes to 1
        d.observe(3, Idle, [100.0, 0.0], &mut out);
        assert!(out.is_empty());
        d.observe(0, Transiting, [100.0, 0.0], &mut out);
        assert_eq!(
            out,
            [(
                1,
                DockOrder::Berth {
                    point: berth,
                    park: [10.0, 0.0]
                }
            )]
        );
        let order: Vec<usize> = d.given.iter().map(|g| g.0).collect();
        assert_eq!(order, [2, 0, 1]);
        assert_eq!(d.longest_queue, 2);
    }

    #[test]
    fn waiting_points_keep_their_distance_and_a_clear_way_to_the_berth() {
        let l = DockLayout::around([0.0, 0.0], 1, Vec::new());
        let b = l.berths[0];
        let pts: Vec<[f64; 2]> = (0..WAIT_PER_RING).map(|q| l.waiting(q)).collect();
        for (i, p) in pts.iter().enumerate() {
            for (j, o) in pts.iter().enumerate().filter(|(j, _)| *j != i) {
                // more than two hull radii, the safety distance (8.3 m) and a hold radius
                assert!((p[0] - o[0]).hypot(p[1] - o[1]) > 9.5, "{i} {j}");
                // the other point is off the way from this one to the berth
                let (dx, dy) = (b[0] - p[0], b[1] - p[1]);
                let len = dx.hypot(dy);
                let t = (((o[0] - p[0]) * dx + (o[1] - p[1]) * dy) / (len * len)).clamp(0.0, 1.0);
                let off = (p[0] + t * dx - o[0]).hypot(p[1] + t * dy - o[1]);
                assert!(off > 8.3, "{j} is {off} m off the way from {i}");
            }
            // south of the berth, 80 m away: clear of the berths (the first four reach 30 m
            // south) and of the parking line (along y = 0)
            assert!(p[1] < b[1] - 5.0, "{i}: {p:?}");
            assert!(
                ((p[0] - b[0]).hypot(p[1] - b[1]) - 80.0).abs() < 1e-9,
                "{i}: {p:?}"
            );
        }
    }

    #[test]
    fn free_berths_are_given_first_and_a_lost_robot_frees_its_own() {
        let mut d = dock(2);
        let mut out = Vec::new();
        for r in 0..3 {
            d.observe(r, Returning, [0.0, 10.0], &mut out);
        }
        let b = d.layout().berths.clone();
        assert_eq!(b, [[-15.0, 0.0], [-15.0, -10.0]]);
        assert!(matches!(out[0].1, DockOrder::Berth { point, .. } if point == b[0]));
        assert!(matches!(out[1].1, DockOrder::Berth { point, .. } if point == b[1]));
        assert!(matches!(out[2].1, DockOrder::Wait { .. }));
        out.clear();
        d.lost(1, &mut out);
        assert_eq!(
            out,
            [(
                2,
                DockOrder::Berth {
                    point: b[1],
                    park: [20.0, 0.0]
                }
            )]
        );
        // asking again while holding a berth changes nothing
        out.clear();
        d.observe(2, Returning, [0.0, 10.0], &mut out);
        assert!(out.is_empty());
        // a robot found waiting with nothing held (a restarted mothership) is queued again
        let mut d = dock(1);
        d.observe(3, Waiting, d.layout().waiting(4), &mut out);
        assert!(matches!(out[..], [(3, DockOrder::Berth { .. })]), "{out:?}");
    }
}
