//! The traffic relay: every [`RELAY_PERIOD_S`] of the fleet's clock, each worker is told, for
//! each of its robots, the [`MAX_NEIGHBOURS`] nearest robots within [`NEIGHBOUR_RANGE_M`] as the
//! mothership last heard them (position, heading, yaw rate, velocity over ground, where they are headed,
//! and whether they are restricted in their ability to manoeuvre), so that the robot's collision
//! avoidance (`skimmer_sim::guidance::avoid`) can keep clear of robots of other workers as of its
//! own.
//!
//! The states are as old as the stream makes them (a few ms in real time); each carries its age
//! on the receiving robot's clock, and the robot extrapolates it to its own time. Near robots are
//! found in a grid of [`NEIGHBOUR_RANGE_M`] cells (a sort, not all pairs).

use super::ingest::{FleetClock, Slot};
use super::{Health, RobotTelemetry};
use skimmer_proto::shm::{INTENT_POINTS, NeighbourState, RobotMode, ServerPorts, TrafficHeader};

/// Fleet-clock time between two traffic batches [s] (20 Hz, as the network rate).
pub const RELAY_PERIOD_S: f64 = 0.05;
/// Robots farther apart than this are not told of each other [m] (two robots closing at 4 m/s
/// take 8 s to cover it, more than the avoidance's look-ahead).
pub const NEIGHBOUR_RANGE_M: f64 = 40.0;
/// At most this many neighbours per robot (the robot keeps as many).
pub const MAX_NEIGHBOURS: usize = 8;

/// Whether a robot in `mode` is restricted in its ability to manoeuvre: it sweeps a lane, unloads,
/// waits or keeps station, or idles; robots in transit keep clear of it.
pub fn restricted(mode: RobotMode) -> bool {
    !matches!(mode, RobotMode::Transiting | RobotMode::Returning)
}

/// The relay's state: when the next batch is due, and its scratch buffers.
#[derive(Debug, Default)]
pub struct Relay {
    next_s: f64,
    seq: u64,
    cells: Vec<(u64, u32)>,
    near: Vec<(f64, u32)>,
    batch: Vec<NeighbourState>,
    /// batches sent, and neighbour entries in them
    pub batches: u64,
    pub entries: u64,
}

fn cell(x: f64, y: f64) -> (i32, i32) {
    (
        (x / NEIGHBOUR_RANGE_M).floor() as i32,
        (y / NEIGHBOUR_RANGE_M).floor() as i32,
    )
}

fn pack(c: (i32, i32)) -> u64 {
    (u64::from(c.0 as u32) << 32) | u64::from(c.1 as u32)
}

impl Relay {
    /// Sends every worker its traffic batch if one is due at `now_s` on the fleet's `clock`
    /// (`now_unix_ns`: the wall clock now). `robots`/`slots` are the fleet's, `first_slot` each
    /// worker's first.
    #[allow(clippy::too_many_arguments)]
    pub fn relay(
        &mut self,
        now_s: f64,
        now_unix_ns: u64,
        clock: FleetClock,
        robots: &[RobotTelemetry],
        slots: &[Slot],
        first_slot: &[usize],
        ports: &[ServerPorts],
    ) {
        if now_s < self.next_s {
            return;
        }
        self.next_s = now_s + RELAY_PERIOD_S;
        self.seq += 1;
        let up = |r: &RobotTelemetry| r.health == Health::Up;
        self.cells.clear();
        for (i, r) in robots.iter().enumerate().filter(|(_, r)| up(r)) {
            self.cells.push((pack(cell(r.x, r.y)), i as u32));
        }
        self.cells.sort_unstable();
        // each robot's clock reading now: the fleet's, or (headless) its own sim time
        let clock_of = |r: &RobotTelemetry| match clock {
            FleetClock::SimTime => r.sim_time_s,
            FleetClock::Wall { .. } => clock.at(r.sim_time_s, r.publish_unix_ns),
        };
        let now_of = |r: &RobotTelemetry| match clock {
            FleetClock::SimTime => r.sim_time_s,
            FleetClock::Wall { .. } => clock.at(0.0, now_unix_ns),
        };
        for (wi, p) in ports.iter().enumerate() {
            self.batch.clear();
            let first = first_slot[wi];
            let mine = slots[first..].iter().take_while(|s| s.worker == wi).count();
            for (k, me) in robots[first..first + mine].iter().enumerate() {
                if !up(me) {
                    continue;
                }
                self.near.clear();
                let (cx, cy) = cell(me.x, me.y);
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        let key = pack((cx + dx, cy + dy));
                        let from = self.cells.partition_point(|c| c.0 < key);
                        for &(c, j) in &self.cells[from..] {
                            if c != key {
                                break;
                            }
                            let o = &robots[j as usize];
                            let d2 = (o.x - me.x).powi(2) + (o.y - me.y).powi(2);
                            if j as usize != first + k && d2 < NEIGHBOUR_RANGE_M.powi(2) {
                                self.near.push((d2, j));
                            }
                        }
                    }
                }
                self.near.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
                let t_me = now_of(me);
                for &(_, j) in self.near.iter().take(MAX_NEIGHBOURS) {
                    let o = &robots[j as usize];
                    let v = o.ground_velocity();
                    self.batch.push(NeighbourState {
                        robot_index: k as u32,
                        key: j,
                        age_s: t_me - clock_of(o),
                        x: o.x,
                        y: o.y,
                        theta: o.theta,
                        omega_rad_s: o.omega,
                        vx_mps: v[0],
                        vy_mps: v[1],
                        restricted: u32::from(restricted(o.mode)),
                        has_intent: u32::from(o.intent.is_some()),
                        intent_m: o.intent.unwrap_or([[o.x, o.y]; INTENT_POINTS]),
                    });
                }
            }
            self.send(p);
        }
    }

    /// Sends the batch built in `self.batch` to one worker (a failed loan is dropped: the
    /// robots' last neighbours age out).
    fn send(&mut self, p: &ServerPorts) {
        let Ok(sample) = p.traffic.loan_slice_uninit(self.batch.len()) else {
            return;
        };
        let mut sample = sample;
        *sample.user_header_mut() = TrafficHeader { seq: self.seq };
        let batch = &self.batch;
        let sample = sample.write_from_fn(|i| batch[i]);
        if sample.send().is_ok() {
            self.batches += 1;
            self.entries += self.batch.len() as u64;
        }
    }
}
