//! Missions: runs dispatched to idle robots, progress tracked from the fleet's events and
//! snapshots; the trash itself is the world's ([`crate::world`]), which the fleet feeds.
//!
//! - [`core`]: every decision, as a pure state machine ([`Book`]): inputs in, [`Effect`]s out.
//! - [`model`]: what a mission and a run are; [`views`]: what the API serves of them.
//! - [`remainder`]: run densities and a lost run's remainder.
//! - [`swaths`]: which runs may be swept at once (no two robots on neighbouring lanes).
//! - this file: [`Missions`], the shell. It is shared by the API handlers (reads, submit, cancel,
//!   operator commands) and the manager task ([`Missions::run`]), which owns the fleet's lossless
//!   event stream. It reads the clock and the fleet's snapshot, applies each input to the book
//!   under one `std::sync::Mutex`, and carries out the effects in order before the lock is
//!   released: they are channel sends that never block (the store's thread, the fleet, a
//!   broadcast), and carrying them out under the lock keeps the store's writes in the order of
//!   the transitions that made them. Before each input it copies the world's figures of the
//!   open missions into the book (lock order: book, then world; the fleet takes only the world).

pub mod core;
pub mod dispatch;
mod events;
pub mod model;
pub mod remainder;
pub mod swaths;
pub mod views;

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use skimmer_proto::{Plan, PlanRequest};
use tokio::sync::{Notify, broadcast, mpsc, watch};

pub use self::core::{Book, CoreConfig, Effect, Effects, Now, Restored};
pub use self::model::{MissionRecord, MissionStatus, RunRecord, RunStatus};
pub use self::views::{
    MissionDetail, MissionEvent, MissionSummary, RobotAssignment, RunView, TrashSummary, TrashView,
};
use crate::fleet::{FleetCommand, FleetError, FleetEvent, FleetHandle};
use crate::ids::MissionId;
use crate::store::{Store, TrackRow};
use crate::world::report::MissionReport;
use crate::world::{RunFate, TrashField, World};

/// Tuning of the manager.
#[derive(Debug, Clone)]
pub struct MissionConfig {
    /// snapshot sampling rate for dispatch and progress [Hz]
    pub sample_hz: f64,
    /// time after a dispatch before an idle robot is taken as not flying its run [s]
    pub dispatch_grace: Duration,
    /// most cells of one mission's trash raster (the cell grows past 1 m to stay below)
    pub raster_max_cells: usize,
    /// runs whose lanes come this near lanes another robot has still to sweep wait
    /// ([`swaths`]; 0: never) [m]
    pub sweep_clearance_m: f64,
    /// an idle robot is not sent out while a robot setting out or under way is this near it
    /// ([`dispatch`]; 0: never held) [m]
    pub departure_clearance_m: f64,
}

impl Default for MissionConfig {
    fn default() -> Self {
        MissionConfig {
            sample_hz: 20.0,
            dispatch_grace: Duration::from_secs(3),
            raster_max_cells: 250_000,
            sweep_clearance_m: swaths::SWEEP_CLEARANCE_M,
            departure_clearance_m: dispatch::DEPARTURE_CLEARANCE_M,
        }
    }
}

/// Why a mission operation failed.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// no such mission
    #[error("no mission {0}")]
    NotFound(MissionId),
    /// the mission is done or cancelled
    #[error("mission {0} is already {1}")]
    Terminal(MissionId, &'static str),
    /// no such robot
    #[error("no robot {0:?}")]
    UnknownRobot(String),
    /// the fleet did not take a command
    #[error(transparent)]
    Fleet(#[from] FleetError),
    /// the store failed
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
}

/// What an operator can tell a robot (`POST /robots/{id}/...`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorCommand {
    /// hold position; the run stays the robot's
    Pause,
    /// go on after a pause, and release a robot held at home by `Return`
    Resume,
    /// go home and stay there (no new runs) until `Resume`; the run's rest is requeued
    Return,
}

impl OperatorCommand {
    /// The command's name in the API path.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Pause => "pause",
            Self::Resume => "resume",
            Self::Return => "return",
        }
    }
}

/// The missions: shared by the API and the manager task. Cheap to clone.
#[derive(Debug, Clone)]
pub struct Missions {
    book: Arc<Mutex<Book>>,
    world: Arc<Mutex<World>>,
    store: Store,
    fleet: FleetHandle,
    config: MissionConfig,
    wake: Arc<Notify>,
    events: broadcast::Sender<MissionEvent>,
}

/// The current time, read once per input.
fn now() -> Now {
    Now {
        at: Instant::now(),
        unix_ms: (skimmer_proto::shm::unix_ns() / 1_000_000) as i64,
    }
}

impl Missions {
    /// Loads every mission from `store` (missions not done resume: their runs that were in
    /// flight are requeued when their robot shows idle without them, from their last reached
    /// waypoint).
    pub async fn load(
        store: Store,
        fleet: FleetHandle,
        config: MissionConfig,
    ) -> Result<Missions, MissionError> {
        let open = store.load_open().await?;
        let core_config = CoreConfig {
            dispatch_grace: config.dispatch_grace,
            sweep_clearance_m: config.sweep_clearance_m,
            departure_clearance_m: config.departure_clearance_m,
        };
        let mut book = Book::new(&fleet.robots, core_config);
        let maps: Vec<_> = open
            .missions
            .iter()
            .map(|m| (m.id, m.status.is_terminal(), m.request.map.clone()))
            .collect();
        book.restore(open, now());
        // the world as the stored tracks left it: each mission's field, swept again — the
        // finished ones one by one, then the open ones together, in the order the samples were
        // recorded, so that each robot ends where it really was last
        let mut open_ids = Vec::new();
        for (id, terminal, map) in maps {
            lock(&fleet.world).add_mission(id, TrashField::new(&map, config.raster_max_cells));
            if terminal {
                let tracks = store.tracks(id.0, 10_000_000).await?;
                // (none of its runs is still in flight)
                let fate = |r| match book.run_fate(r) {
                    RunFate::InFlight => RunFate::Over,
                    f => f,
                };
                lock(&fleet.world).replay(&tracks, &|r| book.run_path(r), &fate);
            } else {
                open_ids.push(id.0);
            }
        }
        if !open_ids.is_empty() {
            let tracks = store.tracks_of(open_ids, 50_000_000).await?;
            let mut w = lock(&fleet.world);
            w.forget_positions();
            w.replay(&tracks, &|r| book.run_path(r), &|r| book.run_fate(r));
        }
        let missions = Missions {
            book: Arc::new(Mutex::new(book)),
            world: fleet.world.clone(),
            store,
            fleet,
            config,
            wake: Arc::new(Notify::new()),
            events: broadcast::channel(1024).0,
        };
        {
            // the finished missions' figures too, once: the world now holds them again
            let mut book = missions.lock();
            let mut w = lock(&missions.world);
            for id in book.mission_ids() {
                if let Some(f) = w.figures(id) {
                    book.set_figures(id, f);
                }
            }
            // a run given back to its robot, or queued, is followed from the next state that
            // shows it (from the run's start if no stored track showed it yet)
            for (run, (mission, wps, ds)) in book.open_runs() {
                w.register_run(run, mission, &wps, &ds);
            }
        }
        missions.apply(|b, fx| b.requeue_orphans(now(), fx));
        Ok(missions)
    }

    fn lock(&self) -> MutexGuard<'_, Book> {
        lock(&self.book)
    }

    /// Copies the world's figures of the open missions, and of their runs, into `book`.
    fn refresh(&self, book: &mut Book) {
        let open = book.open_missions();
        let w = lock(&self.world);
        for id in open {
            let (Some(f), Some(m)) = (w.figures(id), w.mission(id)) else {
                continue;
            };
            book.set_figures(id, f);
            // a run's figure is the world's while it is flown, then the stored one
            for (&run, &kg) in &m.runs {
                if book.in_flight(run) {
                    book.set_run_collected(run, kg);
                }
            }
        }
    }

    /// Applies `input` to the book under the lock and carries out its effects; returns the
    /// input's result and the first command the fleet refused, if any.
    fn apply<R>(
        &self,
        input: impl FnOnce(&mut Book, &mut Effects) -> R,
    ) -> (R, Option<FleetError>) {
        let mut book = self.lock();
        self.refresh(&mut book);
        // the tracks of what the world saw go to the store before any write that follows from
        // it: a crash between a run's end and its last samples would leave the replay short
        self.store_tracks();
        let mut fx = Effects::new();
        let r = input(&mut book, &mut fx);
        let refused = self.carry_out(&mut book, fx);
        (r, refused)
    }

    /// Carries out `fx` in order. A run the fleet would not take goes back to the queue (its
    /// effects are carried out in turn).
    fn carry_out(&self, book: &mut Book, fx: Effects) -> Option<FleetError> {
        let mut refused = None;
        let mut queue = std::collections::VecDeque::from(fx);
        while let Some(e) = queue.pop_front() {
            match e {
                Effect::InsertRun(r) => {
                    lock(&self.world).register_run(r.id, r.mission_id, &r.waypoints, &r.densities);
                    self.store.insert_run(r)
                }
                Effect::UpdateRun(r) => {
                    if r.status.is_terminal() {
                        lock(&self.world).forget_run(r.id);
                    }
                    self.store.update_run(&r)
                }
                Effect::UpdateMission {
                    id,
                    status,
                    trash_collected_kg,
                    covered_fraction,
                } => self
                    .store
                    .update_mission(id.0, status, trash_collected_kg, covered_fraction),
                Effect::StoreEvent(row) => self.store.add_event(row),
                Effect::Publish(e) => {
                    let _ = self.events.send(e);
                }
                Effect::Wake => self.wake.notify_one(),
                Effect::Warn(msg) => tracing::warn!("{msg}"),
                Effect::Command(mut cmd) => {
                    if let FleetCommand::StartRun { robot_id, run } = &mut cmd {
                        let w = lock(&self.world);
                        run.drift_origin_m = w.drift_origin(robot_id, run.run_id);
                        run.drifter_m = w.drifter(run.run_id);
                    }
                    let Err(err) = self.fleet.send(cmd.clone()) else {
                        continue;
                    };
                    tracing::warn!(robot = cmd.robot_id(), error = %err, "command not sent");
                    if let FleetCommand::StartRun { robot_id, run } = &cmd {
                        let mut more = Effects::new();
                        book.start_failed(run.run_id, robot_id, &mut more);
                        queue.extend(more);
                    }
                    refused.get_or_insert(err);
                }
            }
        }
        refused
    }

    /// Mission and run events as they happen.
    pub fn subscribe(&self) -> broadcast::Receiver<MissionEvent> {
        self.events.subscribe()
    }

    /// Accepts a planned mission: stores it with its runs (awaited: durable on return), then
    /// queues the runs. `fleet` is the robots allowed to fly it.
    pub async fn submit(
        &self,
        request: PlanRequest,
        plan: Plan,
        fleet: Vec<String>,
    ) -> Result<MissionSummary, MissionError> {
        let (record, runs) = self.lock().prepare(request, plan, fleet, now());
        self.store
            .insert_mission(record.clone(), runs.clone())
            .await?;
        let id = record.id;
        let field = TrashField::new(&record.request.map, self.config.raster_max_cells);
        {
            let mut w = lock(&self.world);
            w.add_mission(id, field);
            for r in &runs {
                w.register_run(r.id, r.mission_id, &r.waypoints, &r.densities);
            }
        }
        self.apply(|b, fx| b.admit(record, runs, fx));
        self.summary(id).ok_or(MissionError::NotFound(id))
    }

    /// Cancels a mission: its queued runs are dropped, robots flying its runs are sent home. The
    /// cancel is durable before anything changes (a store that cannot write refuses it).
    pub async fn cancel(&self, id: MissionId) -> Result<MissionSummary, MissionError> {
        self.lock().check_cancel(id)?;
        self.store.cancel_mission(id.0).await?;
        let (r, _refused) = self.apply(|b, fx| b.cancel(id, now(), fx));
        r?;
        self.summary(id).ok_or(MissionError::NotFound(id))
    }

    /// Hands an operator's command to robot `robot`, applying the hold policy.
    pub fn command(&self, robot: &str, cmd: OperatorCommand) -> Result<(), MissionError> {
        let (r, refused) = self.apply(|b, fx| b.operator(robot, cmd, fx));
        r?;
        refused.map_or(Ok(()), |e| Err(e.into()))
    }

    /// One mission's summary.
    pub fn summary(&self, id: MissionId) -> Option<MissionSummary> {
        self.lock().summary(id)
    }

    /// Every mission, oldest first.
    pub fn list(&self) -> Vec<MissionSummary> {
        self.lock().list()
    }

    /// One mission in full.
    pub fn detail(&self, id: MissionId) -> Option<MissionDetail> {
        let book = self.lock();
        let w = lock(&self.world);
        let trash = w.mission(id).map(TrashSummary::of).unwrap_or_default();
        book.detail(id, trash)
    }

    /// The remaining trash per cell.
    pub fn trash(&self, id: MissionId) -> Option<TrashView> {
        lock(&self.world).mission(id).map(|m| TrashView::of(id, m))
    }

    /// Mission `id`'s report, from the world.
    pub fn report(&self, id: MissionId) -> Option<MissionReport> {
        let book = self.lock();
        let (request, planned_kg) = book.request(id)?;
        let w = lock(&self.world);
        let (m, f) = (w.mission(id)?, w.figures(id)?);
        let tallies = w.tallies(id);
        let separation = crate::world::report::SeparationReport {
            safety_distance_m: w.separation.safety_m(),
            figures: w.separation.mission(id),
        };
        Some(MissionReport::build(
            id, request, planned_kg, m, &f, &tallies, separation,
        ))
    }

    /// Mission `id`'s report as GeoJSON (the trash left and the tracks; see
    /// [`crate::world::report::geojson`]).
    pub async fn report_geojson(&self, id: MissionId) -> Result<serde_json::Value, MissionError> {
        let map = {
            let book = self.lock();
            book.request(id)
                .ok_or(MissionError::NotFound(id))?
                .0
                .map
                .clone()
        };
        let tracks = self.store.tracks(id.0, 1_000_000).await?;
        let w = lock(&self.world);
        let m = w.mission(id).ok_or(MissionError::NotFound(id))?;
        Ok(crate::world::report::geojson(id, &map, m, &tracks))
    }

    /// A mission's sampled robot tracks, for replay.
    pub async fn tracks(&self, id: MissionId, limit: usize) -> Result<Vec<TrackRow>, MissionError> {
        if !self.lock().contains(id) {
            return Err(MissionError::NotFound(id));
        }
        Ok(self.store.tracks(id.0, limit).await?)
    }

    /// Missions per status.
    pub fn counts(&self) -> Vec<(MissionStatus, usize)> {
        self.lock().counts()
    }

    /// What robot `robot` does for the missions.
    pub fn assignment(&self, robot: &str) -> RobotAssignment {
        self.lock().assignment(robot)
    }

    /// The manager: consumes fleet events, samples snapshots, dispatches. Ends when `shutdown`
    /// turns true or the event stream closes.
    pub async fn run(
        self,
        mut events: mpsc::UnboundedReceiver<FleetEvent>,
        mut shutdown: watch::Receiver<bool>,
    ) {
        let mut tick = tokio::time::interval(Duration::from_secs_f64(
            1.0 / self.config.sample_hz.max(0.1),
        ));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let persist_every = (self.config.sample_hz.round() as u64).max(1);
        let mut n: u64 = 0;
        let rounds = self.fleet.rounds.clone();
        rounds.attach(true);
        loop {
            tokio::select! {
                _ = shutdown.changed() => break,
                ev = events.recv() => match ev {
                    Some(ev) => self.on_fleet_event(&ev),
                    None => break,
                },
                _ = tick.tick() => {
                    n += 1;
                    self.round(&mut events, n.is_multiple_of(persist_every));
                }
                // headless, the robots wait for this round (`crate::fleet::rounds`)
                _ = rounds.asked() => {
                    let asked = rounds.latest();
                    self.round(&mut events, false);
                    rounds.answer(asked);
                }
                _ = self.wake.notified() => self.dispatch(),
            }
        }
        rounds.attach(false);
        self.apply(|b, fx| b.persist(fx));
    }

    /// One round: the fleet's events so far, then a sample of its snapshot and dispatch.
    fn round(&self, events: &mut mpsc::UnboundedReceiver<FleetEvent>, persist: bool) {
        // the fleet sends a robot's events before the snapshot that shows their effect: take
        // them all first, so that a robot seen idle after its last run is never mistaken for
        // one that dropped it
        while let Ok(ev) = events.try_recv() {
            self.on_fleet_event(&ev);
        }
        let snap = self.fleet.snapshot.borrow().clone();
        self.apply(|b, fx| {
            let t = now();
            b.sample(&snap, t, fx);
            if persist {
                b.persist(fx);
            }
            b.dispatch(&snap, t, fx);
        });
    }

    /// Hands the world's new track samples to the store.
    fn store_tracks(&self) {
        let rows = lock(&self.world).take_tracks();
        if !rows.is_empty() {
            self.store.add_tracks(rows);
        }
    }

    fn on_fleet_event(&self, ev: &FleetEvent) {
        let snap = self.fleet.snapshot.borrow().clone();
        self.apply(|b, fx| b.on_fleet_event(ev, &snap, now(), fx));
    }

    fn dispatch(&self) {
        let snap = self.fleet.snapshot.borrow().clone();
        self.apply(|b, fx| b.dispatch(&snap, now(), fx));
    }
}

/// Locks `m`; a panic while holding it leaves consistent-enough data: keep serving.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}
