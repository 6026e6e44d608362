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
//! the queue on a lane going west from the first berth, which moves up as its head is called to
//! a berth ([`DockLayout::waiting`]). Fixed waiting points on a straight line 10 m apart were
//! where every contact of a 10-robot mission was: a robot leaving for the berth, or arriving,
//! passed its neighbours at arm's length.

use std::collections::VecDeque;

use skimmer_proto::shm::RobotMode;

/// Between two berths, and two waiting points [m].
pub const BERTH_SPACING_M: f64 = 10.0;
/// A robot coming back asks for a berth when it is this close to the mothership [m].
pub const APPROACH_M: f64 = 80.0;
/// A berth is free again once the robot that unloaded there is this far from it [m].
pub const RELEASE_M: f64 = 8.0;
/// The head of the queue waits this far west of the first berth [m].
pub const WAIT_FIRST_M: f64 = 20.0;
/// Between two robots in the queue [m]: a hull length, the safety distance and two hold radii.
pub const WAIT_SPACING_M: f64 = 12.0;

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

    /// Waiting point `q` [m], the place of the robot `q`-th in the queue: on a lane going
    /// west from the first berth, the head [`WAIT_FIRST_M`] from it, [`WAIT_SPACING_M`] apart.
    /// The queue moves up as its head leaves for a berth, so a robot only ever follows the one
    /// ahead of it and never passes another. (Fixed waiting points, on a line or an arc, had a
    /// robot called to the berth pass the others, and a 80 m arc made every robot in the queue
    /// cross 80 m of water while the berth stood empty: one berth served one robot in 100 s.)
    pub fn waiting(&self, q: usize) -> [f64; 2] {
        let berth = self.berths.first().copied().unwrap_or(self.mothership);
        [
            berth[0] - WAIT_FIRST_M - WAIT_SPACING_M * q as f64,
            self.mothership[1],
        ]
    }

    /// How long a berth is held beyond the unloading itself, at `v_mps` [s]: the way in from
    /// the head of the queue and out until the berth is free again ([`RELEASE_M`]). What the
    /// plan's makespan counts (`crate::plan::dock`).
    pub fn turnaround_s(v_mps: f64) -> f64 {
        (WAIT_FIRST_M + RELEASE_M) / v_mps.max(0.1)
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
    /// a place in the queue
    Queued,
    /// berth `b`
    Berth(usize),
}

/// The dock's state (module docs).
#[derive(Debug)]
pub struct Dock {
    layout: DockLayout,
    /// the robot at each berth
    berth_of: Vec<Option<usize>>,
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
            Holds::Queued => {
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
        self.holds[slot] = Holds::Queued;
        self.queue.push_back(slot);
        self.longest_queue = self.longest_queue.max(self.queue.len());
        out.push((
            slot,
            DockOrder::Wait {
                point: self.layout.waiting(self.queue.len() - 1),
            },
        ));
    }

    /// The robots from place `from` of the queue on move up to their new places.
    fn move_up(&self, from: usize, out: &mut Vec<(usize, DockOrder)>) {
        for (q, &r) in self.queue.iter().enumerate().skip(from) {
            out.push((
                r,
                DockOrder::Wait {
                    point: self.layout.waiting(q),
                },
            ));
        }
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

    /// Frees what `slot` holds; a freed berth goes to the head of the queue, and the queue
    /// moves up.
    fn release(&mut self, slot: usize, out: &mut Vec<(usize, DockOrder)>) {
        match self.holds.get(slot).copied() {
            Some(Holds::Berth(b)) => {
                self.berth_of[b] = None;
                self.holds[slot] = Holds::Nothing;
                if let Some(next) = self.queue.pop_front() {
                    self.give(next, b, out);
                    self.move_up(0, out);
                }
            }
            Some(Holds::Queued) => {
                self.holds[slot] = Holds::Nothing;
                if let Some(q) = self.queue.iter().position(|&r| r == slot) {
                    self.queue.remove(q);
                    self.move_up(q, out);
                }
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
        // ... and the queue moves up: 3 to the head's place
        assert_eq!(
            out,
            [
                (
                    0,
                    DockOrder::Berth {
                        point: berth,
                        park: [0.0, 0.0]
                    }
                ),
                (3, DockOrder::Wait { point: w0 }),
            ]
        );
        out.clear();
        // a robot that asks now queues behind 3
        d.observe(1, Returning, [0.0, 60.0], &mut out);
        assert_eq!(out, [(1, DockOrder::Wait { point: w1 })]);
        out.clear();
        // 3 leaves the queue (aborted): 1 moves up; 0 leaves its berth on a new run: the
        // berth goes to 1
        d.observe(3, Idle, [100.0, 0.0], &mut out);
        assert_eq!(out, [(1, DockOrder::Wait { point: w0 })]);
        out.clear();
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
    fn the_queue_is_a_lane_where_each_robot_only_follows_the_one_ahead() {
        let l = DockLayout::around([0.0, 0.0], 4, vec![[10.0, 0.0], [20.0, 0.0]]);
        let pts: Vec<[f64; 2]> = (0..60).map(|q| l.waiting(q)).collect();
        let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        // the head is WAIT_FIRST_M from the first berth
        assert!((dist(pts[0], l.berths[0]) - WAIT_FIRST_M).abs() < 1e-9);
        for (q, p) in pts.iter().enumerate() {
            // more than two hull radii, the safety distance (8.3 m) and two hold radii
            for o in &pts[q + 1..] {
                assert!(dist(*p, *o) >= WAIT_SPACING_M - 1e-9, "{q}");
            }
            // moving up (to the place ahead) passes no other place: the places are in a row
            if q > 0 {
                let (a, b) = (pts[q - 1], *p);
                for (k, o) in pts
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k + 1 != q && *k != q)
                {
                    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
                    let t = (((o[0] - b[0]) * dx + (o[1] - b[1]) * dy) / (dx * dx + dy * dy))
                        .clamp(0.0, 1.0);
                    let off = dist([b[0] + t * dx, b[1] + t * dy], *o);
                    assert!(off > 8.3, "moving up from {q} passes {k} at {off} m");
                }
            }
            // west of the berths, the mothership and the parking line: clear of all three
            for b in l.berths.iter().chain(&l.parking) {
                assert!(dist(*p, *b) >= WAIT_FIRST_M - 1e-9, "{q}: {p:?} by {b:?}");
            }
            assert!(p[0] < l.berths[0][0], "{q}: {p:?}");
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
