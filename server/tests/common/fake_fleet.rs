//! A fake fleet backend for tests: robots that fly their runs quickly along the waypoints (no
//! dynamics), emit the events a real worker would, feed the world their states (as the real
//! backend does) and publish snapshots every 10 ms.

#![allow(dead_code)]

use std::sync::{Arc, Mutex};
use std::time::Duration;

use skimmer_proto::RobotSpec;
use skimmer_proto::sea::Environment;
use skimmer_proto::shm::{RobotMode, RobotState};
use skimmer_server::fleet::{
    self, CurrentEstimate, FleetBackend, FleetCommand, FleetEvent, FleetHandle, FleetSnapshot,
    Health, RobotTelemetry, RunDispatch,
};
use tokio::sync::mpsc;

/// Test-side controls of the fake.
#[derive(Debug)]
pub enum Ctl {
    /// the robot's worker dies: RobotLost, then it comes back at the mothership after 200 ms
    Lose(String),
}

/// A running fake.
#[derive(Debug)]
pub struct Fake {
    pub handle: FleetHandle,
    pub mission_events: Option<mpsc::UnboundedReceiver<FleetEvent>>,
    pub ctl: mpsc::UnboundedSender<Ctl>,
    pub task: tokio::task::JoinHandle<()>,
    /// every sea state the fleet was given, in order (what a real backend sends each worker as
    /// a `SetEnvironment` command)
    pub sea_commands: Arc<Mutex<Vec<Environment>>>,
}

impl Drop for Fake {
    fn drop(&mut self) {
        self.task.abort();
    }
}

struct Bot {
    spec: RobotSpec,
    slot: usize,
    pos: [f64; 2],
    home: [f64; 2],
    run: Option<RunDispatch>,
    target: usize,
    /// sim time [s] and odometer [m]
    t_s: f64,
    odo_m: f64,
    /// unloads begun
    unloads: u32,
    paused: bool,
    health: Health,
    down_ticks: u32,
    mode: RobotMode,
}

/// `n` robots `r1`..`rn` at `home`, moving `speed_mps` [m/s]; `up` false keeps them starting
/// (never idle) forever.
pub fn start(n: usize, home: [f64; 2], speed_mps: f64, up: bool) -> Fake {
    let specs: Vec<RobotSpec> = (1..=n)
        .map(|i| RobotSpec {
            id: format!("r{i}"),
            ..RobotSpec::default()
        })
        .collect();
    let (handle, backend, mission_events) = fleet::channels(specs.clone());
    let (ctl, ctl_rx) = mpsc::unbounded_channel();
    let bots = specs
        .into_iter()
        .enumerate()
        .map(|(slot, spec)| Bot {
            spec,
            slot,
            pos: home,
            home,
            run: None,
            target: 0,
            t_s: 0.0,
            odo_m: 0.0,
            unloads: 0,
            paused: false,
            health: if up { Health::Up } else { Health::Starting },
            down_ticks: 0,
            mode: RobotMode::Idle,
        })
        .collect();
    let sea_commands = Arc::new(Mutex::new(Vec::new()));
    let task = tokio::spawn(run(
        backend,
        ctl_rx,
        bots,
        speed_mps,
        up,
        sea_commands.clone(),
    ));
    Fake {
        handle,
        mission_events: Some(mission_events),
        ctl,
        task,
        sea_commands,
    }
}

impl Bot {
    /// Its state now, to the world; a hopper that fills is told to the missions.
    fn observe(&mut self, backend: &FleetBackend, mode: RobotMode) {
        if mode == RobotMode::Unloading {
            self.unloads += 1;
        }
        let s = RobotState {
            x: self.pos[0],
            y: self.pos[1],
            mode: mode as u32,
            run_id: self.run.as_ref().map_or(0, |r| r.run_id.0),
            waypoint_index: self.target as u32,
            sim_time_s: self.t_s,
            distance_m: self.odo_m,
            unloads: self.unloads,
            ..RobotState::default()
        };
        let full = backend
            .world
            .lock()
            .unwrap()
            .observe(self.slot, &s, mode, 0);
        if let Some(f) = full {
            emit(backend, f.into());
        }
    }
}

fn emit(b: &FleetBackend, e: FleetEvent) {
    let _ = b.events.send(e.clone());
    let _ = b.mission_events.send(e);
}

async fn run(
    mut backend: FleetBackend,
    mut ctl: mpsc::UnboundedReceiver<Ctl>,
    mut bots: Vec<Bot>,
    speed_mps: f64,
    up: bool,
    sea_commands: Arc<Mutex<Vec<Environment>>>,
) {
    let dt = 0.01;
    // the robots' estimate of the current is the current itself (a real robot learns it from
    // its motion); not marked seen: a sea state set before this task first ran is still taken
    // in, and recorded, below
    let mut sea = *backend.sea.borrow();
    let mut sea_open = true;
    let mut tick = tokio::time::interval(Duration::from_millis(10));
    let mut states: u64 = 0;
    if up {
        for b in &bots {
            emit(
                &backend,
                FleetEvent::RobotUp {
                    robot_id: b.spec.id.clone(),
                },
            );
        }
    }
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            changed = backend.sea.changed(), if sea_open => {
                match changed {
                    Ok(()) => {
                        sea = *backend.sea.borrow_and_update();
                        sea_commands.lock().unwrap().push(sea);
                    }
                    Err(_) => sea_open = false,
                }
                continue;
            }
            c = backend.commands.recv() => {
                let Some(c) = c else { return };
                let Some(b) = bots.iter_mut().find(|b| b.spec.id == c.robot_id()) else { continue };
                let id = b.spec.id.clone();
                match c {
                    FleetCommand::StartRun { run, .. } => {
                        if b.run.is_some() || b.health != Health::Up {
                            emit(&backend, FleetEvent::CommandRejected { robot_id: id, command: 1 });
                        } else {
                            b.target = run.first_waypoint as usize;
                            emit(&backend, FleetEvent::RunStarted { robot_id: id, run_id: run.run_id });
                            b.run = Some(run);
                            b.mode = RobotMode::Transiting;
                        }
                    }
                    FleetCommand::Pause { .. } => {
                        b.paused = true;
                        emit(&backend, FleetEvent::Paused { robot_id: id });
                    }
                    FleetCommand::Resume { .. } => {
                        b.paused = false;
                        emit(&backend, FleetEvent::Resumed { robot_id: id });
                    }
                    FleetCommand::Abort { .. } | FleetCommand::ReturnHome { .. } => {
                        if let Some(r) = b.run.take() {
                            let kg = backend.world.lock().unwrap().run_collected_kg(r.run_id);
                            emit(&backend, FleetEvent::Aborted { robot_id: id, run_id: r.run_id, trash_kg: kg });
                        }
                        // home at once, and unloaded
                        b.pos = b.home;
                        b.observe(&backend, RobotMode::Unloading);
                        b.mode = RobotMode::Idle;
                    }
                }
                continue;
            }
            c = ctl.recv() => {
                if let Some(Ctl::Lose(id)) = c
                    && let Some(b) = bots.iter_mut().find(|b| b.spec.id == id)
                {
                    emit(&backend, FleetEvent::RobotLost {
                        robot_id: id,
                        run_id: b.run.as_ref().map(|r| r.run_id),
                        waypoint_index: b.target as u32,
                        trash_on_board_kg: backend.world.lock().unwrap().hopper(b.slot).0,
                        detected_after_ms: 10.0,
                    });
                    b.run = None;
                    b.health = Health::Lost;
                    b.down_ticks = 20;
                    b.mode = RobotMode::Idle;
                }
                continue;
            }
        }
        for b in bots.iter_mut() {
            if b.health == Health::Lost {
                b.down_ticks = b.down_ticks.saturating_sub(1);
                if b.down_ticks == 0 {
                    b.health = Health::Up;
                    b.pos = b.home;
                    emit(
                        &backend,
                        FleetEvent::RobotUp {
                            robot_id: b.spec.id.clone(),
                        },
                    );
                }
                continue;
            }
            if b.paused {
                continue;
            }
            let Some(run) = b.run.as_ref() else { continue };
            let mut budget = speed_mps * dt;
            let mut finished = false;
            while budget > 0.0 {
                if b.target >= run.waypoints.len() {
                    finished = true;
                    break;
                }
                let t = run.waypoints[b.target];
                let (dx, dy) = (t[0] - b.pos[0], t[1] - b.pos[1]);
                let d = (dx * dx + dy * dy).sqrt();
                let dens = run.density_kg_per_m2[b.target.saturating_sub(1)] as f64;
                b.mode = if dens > 0.0 {
                    RobotMode::Sweeping
                } else {
                    RobotMode::Transiting
                };
                let step = d.min(budget);
                if d > 0.0 {
                    b.pos = [b.pos[0] + dx / d * step, b.pos[1] + dy / d * step];
                }
                b.odo_m += step;
                b.t_s += step / speed_mps;
                budget -= step;
                if step >= d {
                    emit(
                        &backend,
                        FleetEvent::WaypointReached {
                            robot_id: b.spec.id.clone(),
                            run_id: run.run_id,
                            waypoint: b.target as u32,
                        },
                    );
                    b.target += 1;
                    if b.target >= run.waypoints.len() {
                        finished = true;
                        break;
                    }
                }
            }
            let run_id = run.run_id;
            let mode = b.mode;
            b.observe(&backend, mode);
            if finished {
                b.observe(&backend, RobotMode::Unloading);
                let kg = backend.world.lock().unwrap().run_collected_kg(run_id);
                emit(
                    &backend,
                    FleetEvent::RunFinished {
                        robot_id: b.spec.id.clone(),
                        run_id,
                        trash_kg: kg,
                    },
                );
                b.run = None;
                b.mode = RobotMode::Idle;
            }
        }
        states += bots.len() as u64;
        let c = sea.current.velocity(0.0);
        let current_estimate = CurrentEstimate {
            east_mps: c[0],
            north_mps: c[1],
        };
        let world = backend.world.lock().unwrap();
        let robots = bots
            .iter()
            .filter(|b| b.health != Health::Starting)
            .map(|b| RobotTelemetry {
                robot_id: b.spec.id.clone(),
                worker_id: format!("fake-{}", b.spec.id),
                link: Default::default(),
                health: b.health,
                mode: if b.paused { RobotMode::Paused } else { b.mode },
                x: b.pos[0],
                y: b.pos[1],
                theta: 0.0,
                v_x: 0.0,
                v_y: 0.0,
                omega: 0.0,
                v_ref: 0.0,
                omega_ref: 0.0,
                l_d: 0.0,
                lookahead: b.pos,
                u_left: 0.0,
                u_right: 0.0,
                trash_on_board_kg: world.hopper(b.slot).0,
                capacity_kg: b.spec.capacity_kg,
                distance_m: b.odo_m,
                energy_j: 0.0,
                run_id: b.run.as_ref().map(|r| r.run_id),
                waypoint_index: b.target as u32,
                waypoint_count: b.run.as_ref().map_or(0, |r| r.waypoints.len() as u32),
                sim_time_s: 0.0,
                publish_unix_ns: 0,
                receive_unix_ns: 0,
                current_estimate,
                drift_m: [0.0; 2],
                intent: None,
            })
            .collect();
        drop(world);
        backend.snapshot.send_replace(Arc::new(FleetSnapshot {
            robots,
            states_received: states,
            deadline_misses: 0,
            steps: states,
            bad_batches: 0,
            missed_wakes: 0,
            ..FleetSnapshot::default()
        }));
    }
}
