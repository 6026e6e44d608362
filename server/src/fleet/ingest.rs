//! What the workers send, turned into what the mothership serves: state batches into the world
//! (which sweeps the trash along them) and the robots' [`RobotTelemetry`] (and the
//! [`FleetSnapshot`] published from it), worker events into [`FleetEvent`]s. Nothing here
//! touches iceoryx2 or reads a clock; the steady state (a batch in, a snapshot out every 5 ms)
//! allocates nothing but the world's track samples (a row per robot per second of sim time,
//! `world`).

use super::dock::{Dock, DockOrder, WORK_CLEARANCE_M};
use super::process::Worker;
use super::shm::WorkerSpec;
use super::{
    CurrentEstimate, FleetBackend, FleetEvent, FleetSnapshot, Health, Link, RobotTelemetry,
};
use crate::ids::RunId;
use crate::world::World;
use crate::world::traffic::SeparationFigures;
use skimmer_proto::RobotSpec;
use skimmer_proto::shm::{BatchHeader, EventKind, RobotEvent, RobotMode, RobotState, UnknownMode};
use skimmer_proto::traffic::HullPose;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Index of a robot in the snapshot.
#[derive(Debug, Clone, Copy)]
pub(super) struct Slot {
    /// its worker
    pub worker: usize,
    /// its index in that worker's batches
    pub index: u32,
}

/// The clock on which the robots' states are compared (`world::traffic`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FleetClock {
    /// the robots' sim time: headless, where the workers step in step with the slowest
    SimTime,
    /// at a time scale: the wall clock at publish, from `epoch_unix_ns`, times `scale` — the
    /// workers' sim clocks started at different moments, their publish stamps did not
    Wall {
        /// the time scale
        scale: f64,
        /// wall time of the clock's zero [ns since the Unix epoch]
        epoch_unix_ns: u64,
    },
}

impl FleetClock {
    /// The clock's reading for a state stamped `sim_time_s`, published at `publish_unix_ns`.
    pub fn at(&self, sim_time_s: f64, publish_unix_ns: u64) -> f64 {
        match *self {
            Self::SimTime => sim_time_s,
            Self::Wall {
                scale,
                epoch_unix_ns,
            } => publish_unix_ns.saturating_sub(epoch_unix_ns) as f64 * 1e-9 * scale,
        }
    }
}

/// What became of one state batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Batch {
    /// from a pid other than the worker's current child (its killed predecessor's): ignored
    Stale,
    /// ingested
    Taken,
    /// a robot's mode is one this build does not know: dropped whole, counted
    Rejected(UnknownMode),
    /// a remote worker's batch from another process than before, while it was up: it restarted
    /// (its robots start afresh, idle) within its loss allowance. Not ingested: the caller
    /// marks its robots lost first, then takes its batches as a return
    Restarted,
}

/// The robots as the mothership last heard them, and the snapshot published from them.
#[derive(Debug)]
pub(super) struct Telemetry {
    /// one per robot, in the fleet's order (the snapshot's)
    pub robots: Vec<RobotTelemetry>,
    /// where each robot comes from
    pub slots: Vec<Slot>,
    /// each worker's first slot (its batch index 0)
    pub first_slot: Vec<usize>,
    /// state batches ingested
    pub states_received: u64,
    /// state batches rejected for an unknown mode
    pub bad_batches: u64,
    /// ticks at which a worker's samples were found without its wake-up
    pub missed_wakes: u64,
    /// changed since the last publish
    pub dirty: bool,
    /// the fleet's clock the separation monitor compares the robots on
    pub clock: FleetClock,
    /// the separation monitor's fleet figures and safety distance [m], as last evaluated
    pub separation: (SeparationFigures, f64),
    /// the berths and the queue (`None`: no dock, robots unload where their runs end)
    pub dock: Option<Dock>,
    /// the dock's orders not sent yet: (robot slot, order)
    pub dock_orders: Vec<(usize, DockOrder)>,
    /// a robot went idle or was lost since the fleet thread last asked the mission manager for
    /// a round (`super::rounds`)
    pub wants_round: bool,
    last_publish: Instant,
    /// the snapshot published before the last, reused when no reader holds it
    spare: Option<Arc<FleetSnapshot>>,
}

impl Telemetry {
    /// Every robot of `workers` at its start pose, `starting`; nothing published yet.
    pub fn new(workers: &[WorkerSpec], now: Instant, publish_period: Duration) -> Self {
        let mut slots = Vec::new();
        let mut robots = Vec::new();
        for (wi, spec) in workers.iter().enumerate() {
            for (ri, r) in spec.robots.iter().enumerate() {
                slots.push(Slot {
                    worker: wi,
                    index: ri as u32,
                });
                let start = spec.starts.get(ri).copied().unwrap_or_default();
                robots.push(placeholder(r, &spec.worker_id, spec.link, start));
            }
        }
        let mut first_slot = vec![0usize; workers.len()];
        for (i, s) in slots.iter().enumerate().rev() {
            first_slot[s.worker] = i;
        }
        Self {
            robots,
            slots,
            first_slot,
            states_received: 0,
            bad_batches: 0,
            missed_wakes: 0,
            dirty: true,
            clock: FleetClock::SimTime,
            separation: (SeparationFigures::default(), 0.0),
            dock: None,
            dock_orders: Vec::new(),
            wants_round: false,
            last_publish: now - publish_period,
            spare: None,
        }
    }

    /// The slot of robot `id`.
    pub fn slot_of(&self, id: &str) -> Option<usize> {
        self.robots.iter().position(|r| r.robot_id == id)
    }

    /// Takes state batch `states` with header `batch` from worker `wi` (`w`), received at `now`
    /// (`now_ns` on the wall clock), into `world` and the telemetry; a hopper that fills pushes
    /// a [`FleetEvent::HopperFull`] to `events`. A batch with any unknown mode is dropped whole
    /// before it touches a robot or the worker's liveness; the first of a worker is logged.
    #[allow(clippy::too_many_arguments)]
    pub fn ingest(
        &mut self,
        wi: usize,
        w: &mut Worker,
        batch: &BatchHeader,
        states: &[RobotState],
        now: Instant,
        now_ns: u64,
        world: &mut World,
        events: &mut Vec<FleetEvent>,
    ) -> Batch {
        // a batch the killed predecessor of a restarted worker left in the queue says nothing
        // about the new process: it must not mark the robots up
        match &w.child {
            Some(c) if batch.pid != c.id() => return Batch::Stale,
            Some(_) => {}
            None if w.spec.link == Link::Remote
                && !w.live.restarting
                && w.adopted_pid.is_some_and(|p| p != batch.pid) =>
            {
                return Batch::Restarted;
            }
            None => w.adopted_pid = Some(batch.pid),
        }
        if let Some(bad) = states
            .iter()
            .find_map(|s| RobotMode::try_from(s.mode).err())
        {
            self.bad_batches += 1;
            self.dirty = true;
            if !w.bad_mode_logged {
                w.bad_mode_logged = true;
                tracing::error!(
                    worker = %w.spec.worker_id,
                    pid = batch.pid,
                    "{bad}: state batch dropped (a worker of another version?); further ones \
                     are dropped and counted (skimmer_state_batches_rejected_total), not logged"
                );
            }
            return Batch::Rejected(bad);
        }
        self.states_received += 1;
        w.live.on_state(now);
        w.last_seq = batch.seq;
        w.newest_sim_s = states
            .iter()
            .map(|s| s.sim_time_s)
            .fold(w.newest_sim_s, f64::max);
        w.deadline_misses = batch.deadline_misses;
        w.steps = batch.steps;
        for s in states {
            let slot = self.first_slot[wi] + s.robot_index as usize;
            if let Some(r) = self.robots.get_mut(slot)
                && self.slots.get(slot).is_some_and(|x| x.worker == wi)
                && let Ok(m) = RobotMode::try_from(s.mode)
            {
                let now_ms = (now_ns / 1_000_000) as i64;
                if let Some(full) = world.observe(slot, s, m, now_ms) {
                    events.push(full.into());
                }
                let mission = world.mission_of(slot);
                let pose = HullPose {
                    x: s.x,
                    y: s.y,
                    theta: s.theta,
                };
                let t = self.clock.at(s.sim_time_s, batch.publish_unix_ns);
                world.separation.observe(slot, t, pose, mission);
                if let Some(d) = &mut self.dock {
                    let work_near = |p: [f64; 2]| world.work_near(p, WORK_CLEARANCE_M);
                    d.observe(slot, m, [s.x, s.y], &mut self.dock_orders, &work_near);
                }
                if m != r.mode {
                    tracing::trace!(
                        robot = %r.robot_id,
                        t_s = s.sim_time_s,
                        from = r.mode.as_str(),
                        to = m.as_str(),
                        run = s.run_id,
                        x = s.x,
                        y = s.y,
                        "mode"
                    );
                    if m == RobotMode::Idle {
                        self.wants_round = true;
                    }
                }
                update(r, s, m, batch.publish_unix_ns, now_ns, world.hopper(slot));
            }
        }
        self.dirty = true;
        Batch::Taken
    }

    /// Marks worker `wi`'s `count` robots lost (a loss that is news, with `detected_after_ms`,
    /// also pushes their `robot_lost` events); returns the poses to restart them at.
    pub fn mark_lost(
        &mut self,
        wi: usize,
        count: usize,
        detected_after_ms: Option<f64>,
        events: &mut Vec<FleetEvent>,
    ) -> Vec<[f64; 3]> {
        let base = self.first_slot[wi];
        let mut starts = Vec::with_capacity(count);
        for r in &mut self.robots[base..base + count] {
            if let Some(detected_after_ms) = detected_after_ms {
                events.push(FleetEvent::RobotLost {
                    robot_id: r.robot_id.clone(),
                    run_id: r.run_id,
                    waypoint_index: r.waypoint_index,
                    trash_on_board_kg: r.trash_on_board_kg,
                    detected_after_ms,
                });
            }
            r.health = Health::Lost;
            r.run_id = None;
            starts.push([r.x, r.y, r.theta]);
        }
        if let Some(d) = &mut self.dock {
            for slot in base..base + count {
                d.lost(slot, &mut self.dock_orders);
            }
        }
        self.dirty = true;
        self.wants_round = true;
        starts
    }

    /// Publishes the next snapshot at `now` (nothing is left to publish); the one it replaces
    /// becomes the spare for the next.
    pub fn publish(&mut self, backend: &FleetBackend, workers: &[Worker], now: Instant) {
        let snap = next_snapshot(self.spare.take(), self, workers);
        self.spare = Some(backend.snapshot.send_replace(snap));
        self.last_publish = now;
        self.dirty = false;
    }

    /// Publishes if anything changed and the last publish is `period` old.
    pub fn publish_if_due(
        &mut self,
        backend: &FleetBackend,
        workers: &[Worker],
        now: Instant,
        period: Duration,
    ) {
        if self.dirty && now.duration_since(self.last_publish) >= period {
            self.publish(backend, workers, now);
        }
    }
}

/// Writes state `s` (mode `m`, already checked) and the world's `(on board, capacity)` [kg]
/// into `r` in place: the ids (and their heap buffers) stay, so ingesting a state allocates
/// nothing. The destructuring is exhaustive: a new field must be handled here.
fn update(
    r: &mut RobotTelemetry,
    s: &RobotState,
    m: RobotMode,
    publish_ns: u64,
    now_ns: u64,
    hopper: (f64, f64),
) {
    let RobotTelemetry {
        robot_id: _,
        worker_id: _,
        link: _,
        health,
        mode,
        x,
        y,
        theta,
        v_x,
        v_y,
        omega,
        v_ref,
        omega_ref,
        l_d,
        lookahead,
        u_left,
        u_right,
        trash_on_board_kg,
        capacity_kg,
        distance_m,
        energy_j,
        run_id,
        waypoint_index,
        waypoint_count,
        sim_time_s,
        publish_unix_ns,
        receive_unix_ns,
        current_estimate,
        drift_m,
        intent,
    } = r;
    *health = Health::Up;
    *mode = m;
    *x = s.x;
    *y = s.y;
    *theta = s.theta;
    *v_x = s.v_x;
    *v_y = s.v_y;
    *omega = s.omega;
    *v_ref = s.v_ref;
    *omega_ref = s.omega_ref;
    *l_d = s.l_d;
    *lookahead = [s.lookahead_x, s.lookahead_y];
    *u_left = s.u_left;
    *u_right = s.u_right;
    (*trash_on_board_kg, *capacity_kg) = hopper;
    *distance_m = s.distance_m;
    *energy_j = s.energy_j;
    *run_id = (s.run_id != 0).then_some(RunId(s.run_id));
    *waypoint_index = s.waypoint_index;
    *waypoint_count = s.waypoint_count;
    *sim_time_s = s.sim_time_s;
    *publish_unix_ns = publish_ns;
    *receive_unix_ns = now_ns;
    // two copies: its speed and direction are worked out when it is served
    *current_estimate = CurrentEstimate {
        east_mps: s.current_est_x_mps,
        north_mps: s.current_est_y_mps,
    };
    *drift_m = [s.drift_x_m, s.drift_y_m];
    *intent = (s.has_intent != 0).then_some(s.intent_m);
}

/// Copies `src` into `dst`, reusing `dst`'s id buffers (a derived `clone_from` would allocate
/// both ids again).
fn copy_into(dst: &mut RobotTelemetry, src: &RobotTelemetry) {
    let mut robot_id = std::mem::take(&mut dst.robot_id);
    let mut worker_id = std::mem::take(&mut dst.worker_id);
    robot_id.clone_from(&src.robot_id);
    worker_id.clone_from(&src.worker_id);
    // every other field is Copy (a field that is not fails to compile here)
    *dst = RobotTelemetry {
        robot_id,
        worker_id,
        ..*src
    };
}

/// The next snapshot, written into `spare` (the one published before the last) when no reader
/// holds it any more, so that publishing every 5 ms allocates nothing in the steady state.
fn next_snapshot(
    spare: Option<Arc<FleetSnapshot>>,
    t: &Telemetry,
    workers: &[Worker],
) -> Arc<FleetSnapshot> {
    let robots = &t.robots[..];
    let mut arc = spare
        .filter(|a| Arc::strong_count(a) == 1 && Arc::weak_count(a) == 0)
        .unwrap_or_default();
    if let Some(snap) = Arc::get_mut(&mut arc) {
        snap.robots.truncate(robots.len());
        let reused = snap.robots.len();
        for (d, r) in snap.robots.iter_mut().zip(robots) {
            copy_into(d, r);
        }
        snap.robots.extend_from_slice(&robots[reused..]);
        snap.states_received = t.states_received;
        snap.bad_batches = t.bad_batches;
        snap.missed_wakes = t.missed_wakes;
        (snap.separation, snap.safety_distance_m) = t.separation;
        snap.deadline_misses = workers.iter().map(|w| w.deadline_misses).sum();
        snap.steps = workers.iter().map(|w| w.steps).sum();
        arc
    } else {
        Arc::new(FleetSnapshot {
            robots: robots.to_vec(),
            states_received: t.states_received,
            deadline_misses: workers.iter().map(|w| w.deadline_misses).sum(),
            steps: workers.iter().map(|w| w.steps).sum(),
            bad_batches: t.bad_batches,
            missed_wakes: t.missed_wakes,
            separation: t.separation.0,
            safety_distance_m: t.separation.1,
        })
    }
}

/// A robot before its worker's first state: at its start pose, idle, `starting`.
fn placeholder(robot: &RobotSpec, worker_id: &str, link: Link, start: [f64; 3]) -> RobotTelemetry {
    let mut t = RobotTelemetry {
        robot_id: robot.id.clone(),
        worker_id: worker_id.to_string(),
        link,
        ..RobotTelemetry::default()
    };
    let at_start = RobotState {
        x: start[0],
        y: start[1],
        theta: start[2],
        ..RobotState::default()
    };
    update(
        &mut t,
        &at_start,
        RobotMode::Idle,
        0,
        0,
        (0.0, robot.capacity_kg),
    );
    t.health = Health::Starting;
    t
}

/// The fleet events a worker event stands for (their trash figures are the world's).
pub(super) fn fleet_events(
    ev: &RobotEvent,
    first_slot: usize,
    robots: &[RobotTelemetry],
    spec: &WorkerSpec,
    world: &World,
) -> Vec<FleetEvent> {
    let Some(kind) = EventKind::from_u32(ev.kind) else {
        return Vec::new();
    };
    if kind == EventKind::WorkerReady {
        return spec
            .robots
            .iter()
            .map(|r| FleetEvent::RobotUp {
                robot_id: r.id.clone(),
            })
            .collect();
    }
    let Some(r) = robots.get(first_slot + ev.robot_index as usize) else {
        return Vec::new();
    };
    let robot_id = r.robot_id.clone();
    let run_id = RunId(ev.run_id);
    vec![match kind {
        EventKind::WorkerReady => unreachable!("handled above"),
        EventKind::RunStarted => FleetEvent::RunStarted { robot_id, run_id },
        EventKind::WaypointReached => FleetEvent::WaypointReached {
            robot_id,
            run_id,
            waypoint: ev.waypoint,
        },
        EventKind::RunFinished => FleetEvent::RunFinished {
            robot_id,
            run_id,
            trash_kg: world.run_collected_kg(run_id),
        },
        EventKind::Paused => FleetEvent::Paused { robot_id },
        EventKind::Resumed => FleetEvent::Resumed { robot_id },
        EventKind::Aborted => FleetEvent::Aborted {
            robot_id,
            run_id,
            trash_kg: world.run_collected_kg(run_id),
        },
        EventKind::LinkLost => FleetEvent::LinkLost { robot_id },
        EventKind::LinkRestored => FleetEvent::LinkRestored { robot_id },
        EventKind::CommandRejected => FleetEvent::CommandRejected {
            robot_id,
            command: ev.value as u32,
        },
    }]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(worker_id: &str, robots: usize) -> WorkerSpec {
        WorkerSpec {
            worker_id: worker_id.into(),
            robots: (0..robots)
                .map(|i| RobotSpec {
                    id: format!("{worker_id}-{i}"),
                    ..RobotSpec::default()
                })
                .collect(),
            starts: vec![[1.0, 2.0, 0.5]; robots],
            link: Link::Local,
        }
    }

    fn state(robot_index: u32, mode: u32, x: f64) -> RobotState {
        RobotState {
            robot_index,
            mode,
            x,
            ..RobotState::default()
        }
    }

    fn header(seq: u64) -> BatchHeader {
        BatchHeader {
            seq,
            pid: 4242,
            ..BatchHeader::default()
        }
    }

    #[test]
    fn a_batch_with_an_unknown_mode_is_dropped_whole_and_counted() {
        let t0 = Instant::now();
        let specs = [spec("w1", 2)];
        let mut t = Telemetry::new(&specs, t0, Duration::ZERO);
        let mut w = Worker::new(specs[0].clone(), None, t0, Duration::ZERO);
        let mut world = World::new(&specs[0].robots, 0.5);
        let mut ev = Vec::new();
        // robot 0's state is valid, robot 1's mode is from a newer build: nothing is taken
        let bad = [state(0, RobotMode::Idle as u32, 7.0), state(1, 99, 8.0)];
        let got = t.ingest(0, &mut w, &header(1), &bad, t0, 1, &mut world, &mut ev);
        assert_eq!(got, Batch::Rejected(UnknownMode(99)));
        assert_eq!((t.bad_batches, t.states_received), (1, 0));
        assert!(w.bad_mode_logged);
        for r in &t.robots {
            assert_eq!(r.health, Health::Starting, "{r:?}");
            assert_eq!(r.x, 1.0, "the pose is still the start's");
        }
        // the worker was not heard from: its liveness and acks are untouched
        assert_eq!(w.live.last_state, None);
        assert_eq!(w.last_seq, 0);
        // a second bad batch: counted again (logged only once: the flag stays set)
        let got = t.ingest(0, &mut w, &header(2), &bad, t0, 2, &mut world, &mut ev);
        assert_eq!(got, Batch::Rejected(UnknownMode(99)));
        assert_eq!(t.bad_batches, 2);
        // a valid batch is taken
        let good = [
            state(0, RobotMode::Sweeping as u32, 7.0),
            state(1, RobotMode::LinkLost as u32, 8.0),
        ];
        assert_eq!(
            t.ingest(0, &mut w, &header(3), &good, t0, 3, &mut world, &mut ev),
            Batch::Taken
        );
        assert_eq!((t.bad_batches, t.states_received), (2, 1));
        assert_eq!(t.robots[0].mode, RobotMode::Sweeping);
        assert_eq!(t.robots[1].mode, RobotMode::LinkLost);
        assert!(t.robots.iter().all(|r| r.health == Health::Up));
        assert_eq!(w.live.last_state, Some(t0));
        assert_eq!(w.last_seq, 3);
        // then a bad one changes nothing of what the good one wrote
        let later = [state(0, 99, 70.0), state(1, RobotMode::Idle as u32, 80.0)];
        t.ingest(0, &mut w, &header(4), &later, t0, 4, &mut world, &mut ev);
        assert_eq!(t.robots[0].x, 7.0);
        assert_eq!(t.robots[1].mode, RobotMode::LinkLost);
        assert_eq!(w.last_seq, 3);
        assert_eq!(t.bad_batches, 3);
    }

    #[test]
    fn the_spare_snapshot_is_reused_when_no_reader_holds_it() {
        let t0 = Instant::now();
        let specs = [spec("w1", 1), spec("w2", 2)];
        let mut t = Telemetry::new(&specs, t0, Duration::ZERO);
        let workers: Vec<_> = specs
            .iter()
            .map(|s| Worker::new(s.clone(), None, t0, Duration::ZERO))
            .collect();
        let first = next_snapshot(None, &t, &workers);
        let ptr = Arc::as_ptr(&first);
        t.robots[2].x = 9.0;
        t.bad_batches = 5;
        let second = next_snapshot(Some(first), &t, &workers);
        assert_eq!(Arc::as_ptr(&second), ptr, "the spare was written in place");
        assert_eq!(second.robots[2].x, 9.0);
        assert_eq!(second.bad_batches, 5);
        assert_eq!(second.robots[1].robot_id, "w2-0");
        // a spare a reader still holds is left alone
        let held = second.clone();
        let third = next_snapshot(Some(second), &t, &workers);
        assert_ne!(Arc::as_ptr(&third), Arc::as_ptr(&held));
    }

    #[test]
    fn the_current_estimate_is_served_with_its_speed_and_where_it_flows_to() {
        let t0 = Instant::now();
        let specs = [spec("w1", 1)];
        let mut t = Telemetry::new(&specs, t0, Duration::ZERO);
        let mut w = Worker::new(specs[0].clone(), None, t0, Duration::ZERO);
        let mut world = World::new(&specs[0].robots, 0.5);
        let s = RobotState {
            current_est_x_mps: -0.3,
            current_est_y_mps: -0.3,
            ..state(0, RobotMode::Idle as u32, 1.0)
        };
        t.ingest(
            0,
            &mut w,
            &header(1),
            &[s],
            t0,
            1,
            &mut world,
            &mut Vec::new(),
        );
        let json = serde_json::to_value(&t.robots[0]).unwrap();
        let e = &json["current_estimate"];
        assert_eq!(
            (e["east_mps"].as_f64(), e["north_mps"].as_f64()),
            (Some(-0.3), Some(-0.3))
        );
        let speed = e["speed_mps"].as_f64().unwrap();
        assert!(
            (speed - 0.3 * std::f64::consts::SQRT_2).abs() < 1e-12,
            "{e}"
        );
        // flowing to the south-west
        assert!((e["to_deg"].as_f64().unwrap() - 225.0).abs() < 1e-9, "{e}");
        for ((east, north), to) in [
            ((0.0, 0.0), 0.0),
            ((-0.0, -0.0), 0.0),
            ((0.0, 1.0), 0.0),
            ((1.0, 0.0), 90.0),
            ((0.0, -1.0), 180.0),
            ((-1.0, 0.0), 270.0),
            ((-1e-300, 1.0), 0.0),
        ] {
            let c = CurrentEstimate {
                east_mps: east,
                north_mps: north,
            };
            let got = c.to_deg();
            assert!(
                (got - to).abs() < 1e-9 && got.is_sign_positive(),
                "{c:?}: {got}"
            );
            assert!((0.0..360.0).contains(&got));
        }
    }

    #[test]
    fn telemetry_json_names_modes_in_snake_case() {
        let t = Telemetry::new(&[spec("w1", 1)], Instant::now(), Duration::ZERO);
        let mut r = t.robots[0].clone();
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["mode"], "idle");
        assert_eq!(json["health"], "starting");
        for m in RobotMode::ALL {
            r.mode = m;
            assert_eq!(serde_json::to_value(&r).unwrap()["mode"], m.as_str());
        }
        assert_eq!(
            serde_json::to_value(RobotMode::LinkLost).unwrap(),
            "link_lost"
        );
    }
}
