//! Mission lifecycle: runs dispatched to idle robots, progress tracked from the fleet's events and
//! snapshots, the trash map's remaining mass kept per raster cell.
//!
//! One [`Missions`] value is shared by the API handlers (reads, submit, cancel) and the manager
//! task ([`Missions::run`]), which owns the fleet's lossless event stream. State lives behind one
//! `std::sync::Mutex`, held only for short, await-free sections; writes go to the [`Store`]'s
//! thread in order.
//!
//! Dispatch rule: a robot that is up, in `idle` mode, not held by an operator and not flying one of
//! our runs gets the oldest queued run it may fly, its own planned runs first (then any run of a
//! mission whose fleet includes it — a lost robot's remainder, or another robot's backlog).

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::Serialize;
use skimmer_proto::shm::RobotMode;
use skimmer_proto::{Plan, PlanRequest, TrashMap};
use tokio::sync::{Notify, broadcast, mpsc, watch};

use crate::fleet::{FleetCommand, FleetError, FleetEvent, FleetHandle, Health, RunDispatch};
use crate::plan::geometry::{dist, in_ring, seg_dist};
use crate::store::{EventRow, MissionRow, MissionStatus, RunRow, RunStatus, Store, TrackRow};

/// Tuning of the manager.
#[derive(Debug, Clone)]
pub struct MissionConfig {
    /// snapshot sampling rate for progress and the trash raster [Hz]
    pub sample_hz: f64,
    /// track downsampling rate [Hz]
    pub track_hz: f64,
    /// time after a dispatch before an idle robot is taken as not flying its run [s]
    pub dispatch_grace: Duration,
    /// most cells of one mission's trash raster (the cell grows past 1 m to stay below)
    pub raster_max_cells: usize,
}

impl Default for MissionConfig {
    fn default() -> Self {
        MissionConfig {
            sample_hz: 20.0,
            track_hz: 2.0,
            dispatch_grace: Duration::from_secs(3),
            raster_max_cells: 250_000,
        }
    }
}

/// Why a mission operation failed.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// no such mission
    #[error("no mission {0}")]
    NotFound(u64),
    /// the mission is done or cancelled
    #[error("mission {0} is already {1}")]
    Terminal(u64, &'static str),
    /// the store failed
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
}

/// Remaining trash per cell of a square raster over the trash regions.
#[derive(Debug, Clone)]
pub struct Raster {
    /// south-west corner of cell (0, 0) [m]
    pub origin: [f64; 2],
    /// cell side [m]
    pub cell_m: f64,
    /// cells east
    pub nx: usize,
    /// cells north
    pub ny: usize,
    /// remaining mass, row-major from the south-west (index `iy * nx + ix`) [kg]
    pub mass_kg: Vec<f32>,
    /// mass at the start [kg]
    pub initial_kg: f64,
    /// cells with trash at the start
    pub trash_cells: usize,
    /// of those, cells swept
    pub swept_cells: usize,
    had_trash: Vec<bool>,
}

impl Raster {
    /// The raster of `map`: cells of `max(1 m, …)` so that at most `max_cells` cover the trash
    /// regions' bounding box; a cell holds its region's density × cell area when its centre is
    /// inside the region and outside its holes.
    pub fn new(map: &TrashMap, max_cells: usize) -> Raster {
        let regions: Vec<_> = map
            .regions
            .iter()
            .filter(|r| r.density_kg_per_m2 > 0.0 && r.polygon.len() >= 3)
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for r in &regions {
            for p in &r.polygon {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        if regions.is_empty() || !(lo[0].is_finite() && hi[0].is_finite()) {
            return Raster {
                origin: [0.0, 0.0],
                cell_m: 1.0,
                nx: 0,
                ny: 0,
                mass_kg: vec![],
                initial_kg: 0.0,
                trash_cells: 0,
                swept_cells: 0,
                had_trash: vec![],
            };
        }
        let (w, h) = ((hi[0] - lo[0]).max(1e-3), (hi[1] - lo[1]).max(1e-3));
        let cell_m = (w * h / max_cells.max(1) as f64).sqrt().max(1.0);
        let nx = ((w / cell_m).ceil() as usize).max(1);
        let ny = ((h / cell_m).ceil() as usize).max(1);
        let mut mass_kg = vec![0f32; nx * ny];
        let mut had_trash = vec![false; nx * ny];
        let mut initial_kg = 0.0;
        let mut trash_cells = 0;
        for iy in 0..ny {
            for ix in 0..nx {
                let c = [
                    lo[0] + (ix as f64 + 0.5) * cell_m,
                    lo[1] + (iy as f64 + 0.5) * cell_m,
                ];
                for r in &regions {
                    if in_ring(c, &r.polygon) && !r.holes.iter().any(|h| in_ring(c, h)) {
                        let m = r.density_kg_per_m2 * cell_m * cell_m;
                        mass_kg[iy * nx + ix] = m as f32;
                        had_trash[iy * nx + ix] = true;
                        initial_kg += m;
                        trash_cells += 1;
                        break;
                    }
                }
            }
        }
        Raster {
            origin: lo,
            cell_m,
            nx,
            ny,
            mass_kg,
            initial_kg,
            trash_cells,
            swept_cells: 0,
            had_trash,
        }
    }

    /// Sweeps the strip of width `width_m` along `a → b`: cells whose centre lies within half the
    /// width of the segment are emptied. Returns the mass removed [kg].
    pub fn sweep(&mut self, a: [f64; 2], b: [f64; 2], width_m: f64) -> f64 {
        if self.nx == 0 || !(a[0].is_finite() && a[1].is_finite() && b[0].is_finite()) {
            return 0.0;
        }
        let r = width_m / 2.0;
        let cell = |v: f64, o: f64, n: usize| -> usize {
            (((v - o) / self.cell_m).floor().max(0.0) as usize).min(n.saturating_sub(1))
        };
        let (x0, x1) = (a[0].min(b[0]) - r, a[0].max(b[0]) + r);
        let (y0, y1) = (a[1].min(b[1]) - r, a[1].max(b[1]) + r);
        let ox = self.origin[0] + self.nx as f64 * self.cell_m;
        let oy = self.origin[1] + self.ny as f64 * self.cell_m;
        if x1 < self.origin[0] || y1 < self.origin[1] || x0 > ox || y0 > oy {
            return 0.0;
        }
        let (ix0, ix1) = (
            cell(x0, self.origin[0], self.nx),
            cell(x1, self.origin[0], self.nx),
        );
        let (iy0, iy1) = (
            cell(y0, self.origin[1], self.ny),
            cell(y1, self.origin[1], self.ny),
        );
        let mut removed = 0.0;
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                let i = iy * self.nx + ix;
                if self.mass_kg[i] <= 0.0 && !self.had_trash[i] {
                    continue;
                }
                let c = [
                    self.origin[0] + (ix as f64 + 0.5) * self.cell_m,
                    self.origin[1] + (iy as f64 + 0.5) * self.cell_m,
                ];
                if seg_dist(c, a, b) <= r && self.had_trash[i] && self.mass_kg[i] > 0.0 {
                    removed += self.mass_kg[i] as f64;
                    self.mass_kg[i] = 0.0;
                    self.swept_cells += 1;
                }
            }
        }
        removed
    }

    /// Remaining mass [kg].
    pub fn remaining_kg(&self) -> f64 {
        self.mass_kg.iter().map(|&m| m as f64).sum()
    }

    /// Swept fraction of the cells that held trash, in [0, 1] (1 for a map without trash).
    pub fn covered_fraction(&self) -> f64 {
        if self.trash_cells == 0 {
            1.0
        } else {
            self.swept_cells as f64 / self.trash_cells as f64
        }
    }
}

/// A mission as the manager holds it.
#[derive(Debug)]
struct Mission {
    row: MissionRow,
    raster: Raster,
    run_ids: Vec<u64>,
}

#[derive(Debug, Default)]
struct RobotBook {
    /// our run it is flying
    busy: Option<u64>,
    /// when that run was dispatched
    since: Option<Instant>,
    /// held at home by an operator (`return`) until `resume`
    held: bool,
    /// last sampled position and mode
    last: Option<([f64; 2], RobotMode)>,
}

#[derive(Debug, Default)]
struct State {
    missions: BTreeMap<u64, Mission>,
    runs: BTreeMap<u64, RunRow>,
    robots: HashMap<String, RobotBook>,
    next_mission_id: u64,
    next_run_id: u64,
}

/// A mission event, as pushed to WebSocket clients and stored.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MissionEvent {
    /// a mission changed status
    MissionStatus {
        /// mission id
        mission_id: u64,
        /// new status
        status: MissionStatus,
    },
    /// a run changed status
    RunStatus {
        /// mission id
        mission_id: u64,
        /// run id
        run_id: u64,
        /// robot flying it, if any
        robot_id: Option<String>,
        /// new status
        status: RunStatus,
    },
    /// a lost run's unswept remainder was queued as a new run
    RunRequeued {
        /// mission id
        mission_id: u64,
        /// the lost run
        lost_run_id: u64,
        /// its remainder
        run_id: u64,
    },
}

/// Progress of one run, as served.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunView {
    /// run id (as sent to robots)
    pub id: u64,
    /// robot the plan gave it to
    pub planned_robot: String,
    /// robot flying (or that flew) it
    pub robot_id: Option<String>,
    /// index in the planned robot's runs
    pub index: u32,
    /// the lost run this one finishes
    pub parent_run: Option<u64>,
    /// lifecycle
    pub status: RunStatus,
    /// waypoints in the run
    pub waypoint_count: u32,
    /// highest waypoint index reached
    pub last_waypoint: u32,
    /// trash this run collected [kg]
    pub trash_kg: f64,
}

/// Summary of the trash raster.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TrashSummary {
    /// cell side [m]
    pub cell_m: f64,
    /// cells east
    pub nx: usize,
    /// cells north
    pub ny: usize,
    /// trash on the raster at the start [kg]
    pub initial_kg: f64,
    /// trash left [kg]
    pub remaining_kg: f64,
    /// cells that held trash
    pub trash_cells: usize,
    /// of those, swept
    pub swept_cells: usize,
}

/// A mission as listed.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MissionSummary {
    /// mission id
    pub id: u64,
    /// acceptance time [ms since the Unix epoch]
    pub created_unix_ms: i64,
    /// lifecycle
    pub status: MissionStatus,
    /// robots allowed to fly its runs
    pub fleet: Vec<String>,
    /// runs (including remainders of lost runs)
    pub run_count: usize,
    /// runs finished
    pub runs_finished: usize,
    /// trash the robots collected [kg]
    pub trash_collected_kg: f64,
    /// trash on the map according to the plan [kg]
    pub planned_trash_kg: f64,
    /// swept fraction of the trash raster's cells, in [0, 1]
    pub covered_fraction: f64,
}

/// A mission in full.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MissionDetail {
    /// the summary
    #[serde(flatten)]
    pub summary: MissionSummary,
    /// every run's progress
    pub runs: Vec<RunView>,
    /// the trash raster
    pub trash: TrashSummary,
    /// the plan
    pub plan: Plan,
}

/// The remaining trash per cell.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TrashView {
    /// mission id
    pub mission_id: u64,
    /// south-west corner of cell (0, 0) [m]
    #[schema(value_type = Vec<f64>)]
    pub origin: [f64; 2],
    /// the summary
    #[serde(flatten)]
    pub summary: TrashSummary,
    /// remaining mass per cell, row-major from the south-west (`iy * nx + ix`), rounded to 1 g
    /// [kg] (`cells_kg`: `remaining_kg` is the summary's total, flattened beside it)
    pub cells_kg: Vec<f32>,
}

/// What a robot is doing for the missions.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RobotAssignment {
    /// run being flown
    pub run_id: Option<u64>,
    /// its mission
    pub mission_id: Option<u64>,
    /// held at the mothership by an operator (`return`), until `resume`
    pub held: bool,
}

/// The missions: shared by the API and the manager task. Cheap to clone.
#[derive(Debug, Clone)]
pub struct Missions {
    state: Arc<Mutex<State>>,
    store: Store,
    fleet: FleetHandle,
    config: MissionConfig,
    wake: Arc<Notify>,
    events: broadcast::Sender<MissionEvent>,
}

fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// Per segment `i → i+1` of `run`: the density of the region under the lane for `i` in
/// `run.lanes`, 0 elsewhere; as long as the waypoints.
///
/// The densities are scaled so that sweeping every lane with a `swath_m` intake collects the
/// planner's `run.trash_kg` exactly: lane length × swath overstates the trash where a lane's
/// swath sticks out of its region or overlaps the next lane, and a robot must not collect more
/// than the map holds.
pub fn run_densities(map: &TrashMap, run: &skimmer_proto::Run, swath_m: f64) -> Vec<f32> {
    let mut d = vec![0f32; run.waypoints.len()];
    for &i in &run.lanes {
        if i + 1 >= run.waypoints.len() {
            continue;
        }
        let (a, b) = (run.waypoints[i], run.waypoints[i + 1]);
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let region = map
            .regions
            .iter()
            .find(|r| in_ring(mid, &r.polygon) && !r.holes.iter().any(|h| in_ring(mid, h)))
            .or_else(|| run.regions.first().and_then(|&k| map.regions.get(k)));
        d[i] = region.map_or(0.0, |r| r.density_kg_per_m2 as f32);
    }
    let nominal_kg: f64 = (0..d.len().saturating_sub(1))
        .map(|i| dist(run.waypoints[i], run.waypoints[i + 1]) * swath_m * f64::from(d[i]))
        .sum();
    if nominal_kg > 0.0 && run.trash_kg > 0.0 {
        let k = (run.trash_kg / nominal_kg) as f32;
        d.iter_mut().for_each(|x| *x *= k);
    }
    d
}

/// The part of `run` left from waypoint `from` on, starting at the mothership `ms` and, if given,
/// the robot's last position `at` (swept towards `waypoints[from]` at the density of the segment it
/// was on). `None` when nothing is left to sweep.
fn remainder(
    run: &RunRow,
    ms: [f64; 2],
    from: usize,
    at: Option<[f64; 2]>,
) -> Option<(Vec<[f64; 2]>, Vec<f32>)> {
    let n = run.waypoints.len();
    if from == 0 || from >= n {
        return (from == 0).then(|| (run.waypoints.clone(), run.densities.clone()));
    }
    let mut wps = vec![ms];
    let mut ds = vec![0f32];
    if let Some(p) = at
        && dist(p, ms) > 0.5
        && dist(p, run.waypoints[from]) > 0.5
    {
        wps.push(p);
        ds.push(run.densities[from - 1]);
    }
    wps.extend_from_slice(&run.waypoints[from..]);
    ds.extend_from_slice(&run.densities[from..]);
    let sweeps = ds.iter().take(ds.len().saturating_sub(1)).any(|&d| d > 0.0);
    sweeps.then_some((wps, ds))
}

impl Missions {
    /// Loads every mission from `store` (missions not done resume: their runs that were in
    /// flight are taken back when their robot shows idle, from their last reached waypoint).
    pub async fn load(
        store: Store,
        fleet: FleetHandle,
        config: MissionConfig,
    ) -> Result<Missions, MissionError> {
        let open = store.load_open().await?;
        let mut st = State {
            next_mission_id: open.max_mission_id + 1,
            next_run_id: open.max_run_id + 1,
            ..State::default()
        };
        for r in &fleet.robots.as_ref().clone() {
            st.robots.insert(r.id.clone(), RobotBook::default());
        }
        for m in open.missions {
            let raster = Raster::new(&m.request.map, config.raster_max_cells);
            st.missions.insert(
                m.id,
                Mission {
                    row: m,
                    raster,
                    run_ids: vec![],
                },
            );
        }
        let now = Instant::now();
        for r in open.runs {
            if let Some(m) = st.missions.get_mut(&r.mission_id) {
                m.run_ids.push(r.id);
                if matches!(r.status, RunStatus::Dispatched | RunStatus::Active)
                    && !m.row.status.is_terminal()
                    && let Some(robot) = &r.assigned_robot
                    && let Some(book) = st.robots.get_mut(robot)
                    && book.busy.is_none()
                {
                    book.busy = Some(r.id);
                    book.since = Some(now);
                }
                st.runs.insert(r.id, r);
            }
        }
        let missions = Missions {
            state: Arc::new(Mutex::new(st)),
            store,
            fleet,
            config,
            wake: Arc::new(Notify::new()),
            events: broadcast::channel(1024).0,
        };
        missions.replay_tracks().await?;
        // runs in flight whose robot is gone from the fleet: take them back now
        let orphans: Vec<u64> = {
            let st = missions.lock();
            st.runs
                .values()
                .filter(|r| matches!(r.status, RunStatus::Dispatched | RunStatus::Active))
                .filter(|r| {
                    r.assigned_robot
                        .as_ref()
                        .is_none_or(|a| st.robots.get(a).and_then(|b| b.busy) != Some(r.id))
                })
                .map(|r| r.id)
                .collect()
        };
        for id in orphans {
            missions.take_back(id, None, None);
        }
        Ok(missions)
    }

    async fn replay_tracks(&self) -> Result<(), MissionError> {
        let ids: Vec<(u64, f64)> = {
            let st = self.lock();
            st.missions
                .values()
                .map(|m| {
                    let w = m
                        .row
                        .request
                        .fleet
                        .robots
                        .iter()
                        .map(|r| r.intake_width_m)
                        .fold(f64::INFINITY, f64::min);
                    (m.row.id, if w.is_finite() { w } else { 2.0 })
                })
                .collect()
        };
        for (id, w) in ids {
            let tracks = self.store.tracks(id, 10_000_000).await?;
            let mut st = self.lock();
            let Some(m) = st.missions.get_mut(&id) else {
                continue;
            };
            let mut last: HashMap<&str, [f64; 2]> = HashMap::new();
            for t in &tracks {
                let p = [t.x, t.y];
                if t.mode == RobotMode::Sweeping.as_str()
                    && let Some(a) = last.get(t.robot_id.as_str())
                {
                    m.raster.sweep(*a, p, w);
                }
                last.insert(&t.robot_id, p);
            }
        }
        Ok(())
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // a panic while holding the lock leaves consistent-enough data: keep serving
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Mission and run events as they happen.
    pub fn subscribe(&self) -> broadcast::Receiver<MissionEvent> {
        self.events.subscribe()
    }

    /// Stores and broadcasts `e`; `_st` shows the caller holds the state (events stay in order).
    fn emit(&self, _st: &State, e: MissionEvent) {
        let mission_id = match &e {
            MissionEvent::MissionStatus { mission_id, .. }
            | MissionEvent::RunStatus { mission_id, .. }
            | MissionEvent::RunRequeued { mission_id, .. } => *mission_id,
        };
        let robot_id = match &e {
            MissionEvent::RunStatus { robot_id, .. } => robot_id.clone(),
            _ => None,
        };
        let body = serde_json::to_value(&e).unwrap_or_default();
        let kind = body
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("mission")
            .to_string();
        self.store.add_event(EventRow {
            t_unix_ms: now_ms(),
            mission_id: Some(mission_id),
            robot_id,
            kind,
            body,
        });
        let _ = self.events.send(e);
    }

    /// Accepts a planned mission: stores it with its runs (awaited: durable on return), then
    /// queues the runs. `fleet` is the robots allowed to fly it.
    pub async fn submit(
        &self,
        request: PlanRequest,
        plan: Plan,
        fleet: Vec<String>,
    ) -> Result<MissionSummary, MissionError> {
        // the planner lays every lane for the narrowest intake of the fleet
        let swath_m = request
            .fleet
            .robots
            .iter()
            .map(|r| r.intake_width_m)
            .fold(f64::INFINITY, f64::min);
        let (row, runs) = {
            let mut st = self.lock();
            let id = st.next_mission_id;
            st.next_mission_id += 1;
            let mut runs = Vec::new();
            for rp in &plan.robots {
                for (k, run) in rp.runs.iter().enumerate() {
                    let rid = st.next_run_id;
                    st.next_run_id += 1;
                    runs.push(RunRow {
                        id: rid,
                        mission_id: id,
                        robot_id: rp.robot_id.clone(),
                        index: k as u32,
                        parent_run: None,
                        waypoints: run.waypoints.clone(),
                        densities: run_densities(&request.map, run, swath_m),
                        status: RunStatus::Queued,
                        assigned_robot: None,
                        last_waypoint: 0,
                        trash_kg: 0.0,
                        start_trash_kg: 0.0,
                    });
                }
            }
            let status = if runs.is_empty() {
                MissionStatus::Done
            } else {
                MissionStatus::Queued
            };
            let row = MissionRow {
                id,
                created_unix_ms: now_ms(),
                status,
                request,
                plan,
                fleet,
                trash_collected_kg: 0.0,
                covered_fraction: 0.0,
            };
            (row, runs)
        };
        self.store.insert_mission(row.clone(), runs.clone()).await?;
        let raster = Raster::new(&row.request.map, self.config.raster_max_cells);
        let id = row.id;
        {
            let mut st = self.lock();
            let run_ids = runs.iter().map(|r| r.id).collect();
            for r in runs {
                st.runs.insert(r.id, r);
            }
            st.missions.insert(
                id,
                Mission {
                    row,
                    raster,
                    run_ids,
                },
            );
        }
        self.wake.notify_one();
        self.summary(id).ok_or(MissionError::NotFound(id))
    }

    fn summary_of(st: &State, m: &Mission) -> MissionSummary {
        let runs: Vec<&RunRow> = m.run_ids.iter().filter_map(|r| st.runs.get(r)).collect();
        MissionSummary {
            id: m.row.id,
            created_unix_ms: m.row.created_unix_ms,
            status: m.row.status,
            fleet: m.row.fleet.clone(),
            run_count: runs.len(),
            runs_finished: runs
                .iter()
                .filter(|r| r.status == RunStatus::Finished)
                .count(),
            trash_collected_kg: runs.iter().map(|r| r.trash_kg).sum(),
            planned_trash_kg: m.row.plan.totals.planned_trash_kg,
            covered_fraction: m.raster.covered_fraction(),
        }
    }

    fn trash_summary(r: &Raster) -> TrashSummary {
        TrashSummary {
            cell_m: r.cell_m,
            nx: r.nx,
            ny: r.ny,
            initial_kg: r.initial_kg,
            remaining_kg: r.remaining_kg(),
            trash_cells: r.trash_cells,
            swept_cells: r.swept_cells,
        }
    }

    /// One mission's summary.
    pub fn summary(&self, id: u64) -> Option<MissionSummary> {
        let st = self.lock();
        st.missions.get(&id).map(|m| Self::summary_of(&st, m))
    }

    /// Every mission, oldest first.
    pub fn list(&self) -> Vec<MissionSummary> {
        let st = self.lock();
        st.missions
            .values()
            .map(|m| Self::summary_of(&st, m))
            .collect()
    }

    /// One mission in full.
    pub fn detail(&self, id: u64) -> Option<MissionDetail> {
        let st = self.lock();
        let m = st.missions.get(&id)?;
        let runs = m
            .run_ids
            .iter()
            .filter_map(|r| st.runs.get(r))
            .map(|r| RunView {
                id: r.id,
                planned_robot: r.robot_id.clone(),
                robot_id: r.assigned_robot.clone(),
                index: r.index,
                parent_run: r.parent_run,
                status: r.status,
                waypoint_count: r.waypoints.len() as u32,
                last_waypoint: r.last_waypoint,
                trash_kg: r.trash_kg,
            })
            .collect();
        Some(MissionDetail {
            summary: Self::summary_of(&st, m),
            runs,
            trash: Self::trash_summary(&m.raster),
            plan: m.row.plan.clone(),
        })
    }

    /// The remaining trash per cell.
    pub fn trash(&self, id: u64) -> Option<TrashView> {
        let st = self.lock();
        let m = st.missions.get(&id)?;
        Some(TrashView {
            mission_id: id,
            origin: m.raster.origin,
            summary: Self::trash_summary(&m.raster),
            cells_kg: m
                .raster
                .mass_kg
                .iter()
                .map(|&v| (v * 1000.0).round() / 1000.0)
                .collect(),
        })
    }

    /// A mission's sampled robot tracks, for replay.
    pub async fn tracks(&self, id: u64, limit: usize) -> Result<Vec<TrackRow>, MissionError> {
        if !self.lock().missions.contains_key(&id) {
            return Err(MissionError::NotFound(id));
        }
        Ok(self.store.tracks(id, limit).await?)
    }

    /// Missions per status.
    pub fn counts(&self) -> Vec<(MissionStatus, usize)> {
        let st = self.lock();
        MissionStatus::ALL
            .into_iter()
            .map(|s| {
                (
                    s,
                    st.missions.values().filter(|m| m.row.status == s).count(),
                )
            })
            .collect()
    }

    /// What robot `id` does for the missions.
    pub fn assignment(&self, robot: &str) -> RobotAssignment {
        let st = self.lock();
        let book = st.robots.get(robot);
        let run_id = book.and_then(|b| b.busy);
        RobotAssignment {
            run_id,
            mission_id: run_id.and_then(|r| st.runs.get(&r)).map(|r| r.mission_id),
            held: book.is_some_and(|b| b.held),
        }
    }

    /// Holds robot `id` at home (no new runs) or releases it.
    pub fn hold(&self, robot: &str, held: bool) {
        let mut st = self.lock();
        if let Some(b) = st.robots.get_mut(robot) {
            b.held = held;
        }
        drop(st);
        self.wake.notify_one();
    }

    /// Cancels a mission: its queued runs are dropped, robots flying its runs are sent home.
    pub fn cancel(&self, id: u64) -> Result<MissionSummary, MissionError> {
        let mut home = Vec::new();
        {
            let mut st = self.lock();
            let st = &mut *st;
            let m = st.missions.get_mut(&id).ok_or(MissionError::NotFound(id))?;
            if m.row.status.is_terminal() {
                return Err(MissionError::Terminal(id, m.row.status.as_str()));
            }
            m.row.status = MissionStatus::Cancelled;
            let run_ids = m.run_ids.clone();
            let (kg, cov) = (
                run_ids
                    .iter()
                    .filter_map(|r| st.runs.get(r))
                    .map(|r| r.trash_kg)
                    .sum(),
                m.raster.covered_fraction(),
            );
            self.store
                .update_mission(id, MissionStatus::Cancelled, kg, cov);
            for rid in run_ids {
                let Some(r) = st.runs.get_mut(&rid) else {
                    continue;
                };
                if r.status.is_terminal() {
                    continue;
                }
                if matches!(r.status, RunStatus::Dispatched | RunStatus::Active)
                    && let Some(robot) = &r.assigned_robot
                {
                    home.push(robot.clone());
                }
                r.status = RunStatus::Cancelled;
                self.store.update_run(r);
            }
        }
        {
            let st = self.lock();
            self.emit(
                &st,
                MissionEvent::MissionStatus {
                    mission_id: id,
                    status: MissionStatus::Cancelled,
                },
            );
        }
        for robot in home {
            if let Err(e) = self.fleet.send(FleetCommand::ReturnHome {
                robot_id: robot.clone(),
            }) {
                tracing::warn!(robot, error = %e, "cancel: ReturnHome not sent");
            }
        }
        self.wake.notify_one();
        self.summary(id).ok_or(MissionError::NotFound(id))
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
        let track_every =
            ((self.config.sample_hz / self.config.track_hz.max(0.01)).round() as u64).max(1);
        let persist_every = (self.config.sample_hz.round() as u64).max(1);
        let mut n: u64 = 0;
        let mut tracks = Vec::new();
        loop {
            tokio::select! {
                _ = shutdown.changed() => break,
                ev = events.recv() => match ev {
                    Some(ev) => self.on_event(ev),
                    None => break,
                },
                _ = tick.tick() => {
                    // the fleet sends a robot's events before the snapshot that shows their
                    // effect: take them all first, so that a robot seen idle after its last run
                    // is never mistaken for one that dropped it
                    while let Ok(ev) = events.try_recv() {
                        self.on_event(ev);
                    }
                    n += 1;
                    self.sample(n.is_multiple_of(track_every), &mut tracks);
                    if n.is_multiple_of(persist_every) {
                        self.store.add_tracks(std::mem::take(&mut tracks));
                        self.persist_progress();
                    }
                    self.dispatch();
                }
                _ = self.wake.notified() => self.dispatch(),
            }
        }
        self.store.add_tracks(tracks);
        self.persist_progress();
    }

    fn persist_progress(&self) {
        let st = self.lock();
        for m in st.missions.values() {
            if m.row.status == MissionStatus::Running {
                let s = Self::summary_of(&st, m);
                self.store.update_mission(
                    m.row.id,
                    m.row.status,
                    s.trash_collected_kg,
                    s.covered_fraction,
                );
            }
        }
    }

    /// Samples the snapshot: sweeps the rasters, records tracks, takes back orphaned runs.
    fn sample(&self, record: bool, tracks: &mut Vec<TrackRow>) {
        let snap = self.fleet.snapshot.borrow().clone();
        let t = now_ms();
        let mut orphans = Vec::new();
        {
            let mut st = self.lock();
            let st = &mut *st;
            for rt in &snap.robots {
                let Some(book) = st.robots.get_mut(&rt.robot_id) else {
                    continue;
                };
                let p = [rt.x, rt.y];
                let prev = book.last.replace((p, rt.mode));
                let Some(run_id) = book.busy else { continue };
                if rt.health == Health::Up
                    && rt.mode == RobotMode::Idle
                    && rt.run_id != Some(run_id)
                    && book
                        .since
                        .is_none_or(|s| s.elapsed() > self.config.dispatch_grace)
                {
                    orphans.push((run_id, rt.robot_id.clone()));
                    continue;
                }
                let Some(run) = st.runs.get(&run_id) else {
                    continue;
                };
                let Some(m) = st.missions.get_mut(&run.mission_id) else {
                    continue;
                };
                if rt.mode == RobotMode::Sweeping
                    && let Some((a, _)) = prev
                {
                    let w = self
                        .fleet
                        .robot(&rt.robot_id)
                        .map_or(2.0, |s| s.intake_width_m);
                    m.raster.sweep(a, p, w);
                }
                if record {
                    tracks.push(TrackRow {
                        robot_id: rt.robot_id.clone(),
                        mission_id: run.mission_id,
                        t_unix_ms: t,
                        x: rt.x,
                        y: rt.y,
                        theta: rt.theta,
                        mode: rt.mode.as_str().to_string(),
                    });
                }
            }
        }
        for (run_id, robot) in orphans {
            tracing::info!(
                run_id,
                robot,
                "robot idle but not flying its run: taking the run back"
            );
            self.take_back(run_id, None, None);
        }
    }

    /// Marks run `run_id` lost and queues its unswept remainder (from the robot's target waypoint
    /// `heading_for` and last position `at`, or from its last reached waypoint).
    fn take_back(&self, run_id: u64, heading_for: Option<u32>, at: Option<[f64; 2]>) {
        let mut st = self.lock();
        let st = &mut *st;
        let Some(run) = st.runs.get_mut(&run_id) else {
            return;
        };
        if let Some(robot) = &run.assigned_robot
            && let Some(b) = st.robots.get_mut(robot)
            && b.busy == Some(run_id)
        {
            b.busy = None;
            b.since = None;
        }
        if run.status.is_terminal() {
            return;
        }
        let was_dispatched_only = run.status == RunStatus::Dispatched && heading_for.is_none();
        let Some(m) = st.missions.get_mut(&run.mission_id) else {
            return;
        };
        if m.row.status.is_terminal() {
            run.status = RunStatus::Cancelled;
            self.store.update_run(run);
            return;
        }
        if was_dispatched_only && run.last_waypoint == 0 {
            // never started: simply queue it again
            run.status = RunStatus::Queued;
            run.assigned_robot = None;
            self.store.update_run(run);
            self.wake.notify_one();
            return;
        }
        let from = heading_for.map_or(run.last_waypoint as usize, |h| h as usize);
        let from = from.max(run.last_waypoint as usize);
        run.status = RunStatus::Lost;
        self.store.update_run(run);
        let lost = run.clone();
        let ms = m.row.request.map.mothership;
        let events = vec![MissionEvent::RunStatus {
            mission_id: lost.mission_id,
            run_id,
            robot_id: lost.assigned_robot.clone(),
            status: RunStatus::Lost,
        }];
        let mut events = events;
        if let Some((wps, ds)) = remainder(&lost, ms, from, at) {
            let id = st.next_run_id;
            st.next_run_id += 1;
            let row = RunRow {
                id,
                mission_id: lost.mission_id,
                robot_id: lost.robot_id.clone(),
                index: lost.index,
                parent_run: Some(run_id),
                waypoints: wps,
                densities: ds,
                status: RunStatus::Queued,
                assigned_robot: None,
                last_waypoint: 0,
                trash_kg: 0.0,
                start_trash_kg: 0.0,
            };
            self.store.insert_run(row.clone());
            st.runs.insert(id, row);
            if let Some(m) = st.missions.get_mut(&lost.mission_id) {
                m.run_ids.push(id);
            }
            events.push(MissionEvent::RunRequeued {
                mission_id: lost.mission_id,
                lost_run_id: run_id,
                run_id: id,
            });
        }
        for e in events {
            self.emit(st, e);
        }
        self.check_done(st, lost.mission_id);
        self.wake.notify_one();
    }

    fn check_done(&self, st: &mut State, mission_id: u64) {
        let Some(m) = st.missions.get(&mission_id) else {
            return;
        };
        if m.row.status.is_terminal() {
            return;
        }
        let all = m
            .run_ids
            .iter()
            .filter_map(|r| st.runs.get(r))
            .all(|r| r.status.is_terminal());
        if all {
            let s = Self::summary_of(st, m);
            if let Some(m) = st.missions.get_mut(&mission_id) {
                m.row.status = MissionStatus::Done;
            }
            self.store.update_mission(
                mission_id,
                MissionStatus::Done,
                s.trash_collected_kg,
                s.covered_fraction,
            );
            self.emit(
                st,
                MissionEvent::MissionStatus {
                    mission_id,
                    status: MissionStatus::Done,
                },
            );
        }
    }

    /// Applies one fleet event.
    fn on_event(&self, ev: FleetEvent) {
        let run_of = |run_id: u64| {
            let st = self.lock();
            st.runs.get(&run_id).map(|r| r.mission_id)
        };
        let (robot, mission) = match &ev {
            FleetEvent::RunStarted { robot_id, run_id }
            | FleetEvent::WaypointReached {
                robot_id, run_id, ..
            }
            | FleetEvent::RunFinished {
                robot_id, run_id, ..
            }
            | FleetEvent::HopperFull {
                robot_id, run_id, ..
            }
            | FleetEvent::Aborted {
                robot_id, run_id, ..
            } => (Some(robot_id.clone()), run_of(*run_id)),
            FleetEvent::RobotLost {
                robot_id, run_id, ..
            } => (Some(robot_id.clone()), run_id.and_then(run_of)),
            FleetEvent::RobotUp { robot_id }
            | FleetEvent::Paused { robot_id }
            | FleetEvent::Resumed { robot_id }
            | FleetEvent::LinkLost { robot_id }
            | FleetEvent::LinkRestored { robot_id }
            | FleetEvent::CommandRejected { robot_id, .. } => (Some(robot_id.clone()), None),
        };
        if !matches!(ev, FleetEvent::WaypointReached { .. }) {
            let body = serde_json::to_value(&ev).unwrap_or_default();
            let kind = body
                .get("kind")
                .and_then(|k| k.as_str())
                .unwrap_or("robot")
                .to_string();
            self.store.add_event(EventRow {
                t_unix_ms: now_ms(),
                mission_id: mission,
                robot_id: robot,
                kind,
                body,
            });
        }
        match ev {
            FleetEvent::RunStarted { run_id, .. } => {
                let mut st = self.lock();
                if let Some(r) = st.runs.get_mut(&run_id)
                    && r.status == RunStatus::Dispatched
                {
                    r.status = RunStatus::Active;
                    self.store.update_run(r);
                    let e = MissionEvent::RunStatus {
                        mission_id: r.mission_id,
                        run_id,
                        robot_id: r.assigned_robot.clone(),
                        status: RunStatus::Active,
                    };
                    self.emit(&st, e);
                }
            }
            FleetEvent::WaypointReached {
                run_id, waypoint, ..
            } => {
                let mut st = self.lock();
                if let Some(r) = st.runs.get_mut(&run_id)
                    && !r.status.is_terminal()
                    && waypoint > r.last_waypoint
                {
                    r.last_waypoint = waypoint.min(r.waypoints.len().saturating_sub(1) as u32);
                    if r.status == RunStatus::Dispatched {
                        r.status = RunStatus::Active;
                    }
                    self.store.update_run(r);
                }
            }
            FleetEvent::RunFinished {
                robot_id,
                run_id,
                trash_kg,
            } => {
                let mut st = self.lock();
                let st = &mut *st;
                if let Some(b) = st.robots.get_mut(&robot_id)
                    && b.busy == Some(run_id)
                {
                    b.busy = None;
                    b.since = None;
                }
                if let Some(r) = st.runs.get_mut(&run_id) {
                    let collected = (trash_kg - r.start_trash_kg).max(0.0);
                    r.trash_kg = r.trash_kg.max(collected);
                    if matches!(r.status, RunStatus::Dispatched | RunStatus::Active) {
                        r.status = RunStatus::Finished;
                        r.last_waypoint = r.waypoints.len().saturating_sub(1) as u32;
                    }
                    self.store.update_run(r);
                    let (mission_id, status) = (r.mission_id, r.status);
                    self.emit(
                        st,
                        MissionEvent::RunStatus {
                            mission_id,
                            run_id,
                            robot_id: Some(robot_id),
                            status,
                        },
                    );
                    self.check_done(st, mission_id);
                }
                self.wake.notify_one();
            }
            FleetEvent::Aborted {
                robot_id,
                run_id,
                trash_kg,
            } => {
                {
                    let mut st = self.lock();
                    if let Some(r) = st.runs.get_mut(&run_id) {
                        let collected = (trash_kg - r.start_trash_kg).max(0.0);
                        r.trash_kg = r.trash_kg.max(collected);
                        self.store.update_run(r);
                    }
                }
                let at = self
                    .fleet
                    .snapshot
                    .borrow()
                    .robots
                    .iter()
                    .find(|r| r.robot_id == robot_id)
                    .map(|r| (r.waypoint_index, [r.x, r.y]));
                self.take_back(run_id, at.map(|a| a.0), at.map(|a| a.1));
            }
            FleetEvent::RobotLost {
                robot_id,
                run_id,
                waypoint_index,
                trash_on_board_kg,
                ..
            } => {
                let run_id =
                    run_id.or_else(|| self.lock().robots.get(&robot_id).and_then(|b| b.busy));
                let Some(run_id) = run_id else { return };
                let at = self
                    .lock()
                    .robots
                    .get(&robot_id)
                    .and_then(|b| b.last)
                    .map(|l| l.0);
                {
                    let mut st = self.lock();
                    if let Some(r) = st.runs.get_mut(&run_id) {
                        let collected = (trash_on_board_kg - r.start_trash_kg).max(0.0);
                        r.trash_kg = r.trash_kg.max(collected);
                    }
                }
                let heading = (waypoint_index > 0).then_some(waypoint_index);
                self.take_back(run_id, heading, at);
            }
            FleetEvent::CommandRejected { robot_id, command } => {
                let busy = self.lock().robots.get(&robot_id).and_then(|b| b.busy);
                if let Some(run_id) = busy {
                    let dispatched = self
                        .lock()
                        .runs
                        .get(&run_id)
                        .is_some_and(|r| r.status == RunStatus::Dispatched);
                    if dispatched {
                        tracing::warn!(robot_id, run_id, command, "robot refused a run");
                        self.take_back(run_id, None, None);
                    }
                }
            }
            FleetEvent::RobotUp { .. }
            | FleetEvent::HopperFull { .. }
            | FleetEvent::Paused { .. }
            | FleetEvent::Resumed { .. }
            | FleetEvent::LinkLost { .. }
            | FleetEvent::LinkRestored { .. } => {}
        }
    }

    /// Sends queued runs to idle robots.
    fn dispatch(&self) {
        let snap = self.fleet.snapshot.borrow().clone();
        let mut sends = Vec::new();
        {
            let mut st = self.lock();
            let st = &mut *st;
            for rt in &snap.robots {
                if rt.health != Health::Up || rt.mode != RobotMode::Idle {
                    continue;
                }
                let Some(book) = st.robots.get(&rt.robot_id) else {
                    continue;
                };
                if book.busy.is_some() || book.held {
                    continue;
                }
                let pick = st
                    .runs
                    .values()
                    .filter(|r| r.status == RunStatus::Queued)
                    .filter(|r| {
                        st.missions.get(&r.mission_id).is_some_and(|m| {
                            !m.row.status.is_terminal() && m.row.fleet.contains(&rt.robot_id)
                        })
                    })
                    .min_by_key(|r| (r.robot_id != rt.robot_id, r.mission_id, r.index, r.id))
                    .map(|r| r.id);
                let Some(run_id) = pick else { continue };
                let Some(spec) = self.fleet.robot(&rt.robot_id) else {
                    continue;
                };
                let Some(run) = st.runs.get_mut(&run_id) else {
                    continue;
                };
                let Some(m) = st.missions.get_mut(&run.mission_id) else {
                    continue;
                };
                let params = m.row.request.params;
                let dispatch = RunDispatch {
                    run_id,
                    waypoints: run.waypoints.clone(),
                    density_kg_per_m2: run.densities.clone(),
                    first_waypoint: 1,
                    trash_on_board_kg: rt.trash_on_board_kg.max(0.0),
                    v_d_mps: spec.v_d,
                    l_min_m: params.l_min_m,
                    l_max_m: params.l_max_m,
                };
                match self.fleet.send(FleetCommand::StartRun {
                    robot_id: rt.robot_id.clone(),
                    run: dispatch,
                }) {
                    Ok(()) => {
                        run.status = RunStatus::Dispatched;
                        run.assigned_robot = Some(rt.robot_id.clone());
                        run.start_trash_kg = rt.trash_on_board_kg.max(0.0);
                        self.store.update_run(run);
                        let mission_id = run.mission_id;
                        if m.row.status == MissionStatus::Queued {
                            m.row.status = MissionStatus::Running;
                            self.store
                                .update_mission(mission_id, MissionStatus::Running, 0.0, 0.0);
                            sends.push(MissionEvent::MissionStatus {
                                mission_id,
                                status: MissionStatus::Running,
                            });
                        }
                        sends.push(MissionEvent::RunStatus {
                            mission_id,
                            run_id,
                            robot_id: Some(rt.robot_id.clone()),
                            status: RunStatus::Dispatched,
                        });
                        if let Some(b) = st.robots.get_mut(&rt.robot_id) {
                            b.busy = Some(run_id);
                            b.since = Some(Instant::now());
                        }
                    }
                    Err(FleetError::RunTooLong(msg)) => {
                        tracing::error!(run_id, msg, "run cannot be sent; cancelled");
                        run.status = RunStatus::Cancelled;
                        self.store.update_run(run);
                    }
                    Err(e) => {
                        tracing::warn!(run_id, error = %e, "dispatch failed; run stays queued");
                    }
                }
            }
            for e in sends {
                self.emit(st, e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skimmer_proto::Region;

    fn square_map() -> TrashMap {
        TrashMap {
            mothership: [-5.0, 0.0],
            regions: vec![Region {
                polygon: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
                holes: vec![],
                density_kg_per_m2: 0.1,
            }],
            ..TrashMap::default()
        }
    }

    #[test]
    fn raster_mass_and_sweep() {
        let mut r = Raster::new(&square_map(), 1000);
        assert_eq!((r.nx, r.ny), (10, 10));
        assert!((r.initial_kg - 10.0).abs() < 1e-6);
        // lanes at y = 1, 3, 5, 7, 9 with a 2 m swath cover everything
        for k in 0..5 {
            let y = 1.0 + 2.0 * k as f64;
            r.sweep([0.0, y], [10.0, y], 2.0);
        }
        assert!(r.remaining_kg() < 1e-6, "{}", r.remaining_kg());
        assert!((r.covered_fraction() - 1.0).abs() < 1e-9);
        // sweeping again removes nothing
        assert_eq!(r.sweep([0.0, 1.0], [10.0, 1.0], 2.0), 0.0);
    }

    #[test]
    fn remainder_starts_at_mothership_and_last_position() {
        let run = RunRow {
            id: 1,
            mission_id: 1,
            robot_id: "r1".into(),
            index: 0,
            parent_run: None,
            waypoints: vec![
                [-5.0, 0.0],
                [0.0, 1.0],
                [10.0, 1.0],
                [10.0, 3.0],
                [0.0, 3.0],
                [-5.0, 0.0],
            ],
            densities: vec![0.0, 0.1, 0.0, 0.1, 0.0, 0.0],
            status: RunStatus::Active,
            assigned_robot: Some("r1".into()),
            last_waypoint: 1,
            trash_kg: 0.0,
            start_trash_kg: 0.0,
        };
        let (w, d) = remainder(&run, [-5.0, 0.0], 2, Some([4.0, 1.0])).unwrap();
        assert_eq!(
            w,
            vec![
                [-5.0, 0.0],
                [4.0, 1.0],
                [10.0, 1.0],
                [10.0, 3.0],
                [0.0, 3.0],
                [-5.0, 0.0]
            ]
        );
        assert_eq!(d, vec![0.0, 0.1, 0.0, 0.1, 0.0, 0.0]);
        assert_eq!(w.len(), d.len());
        // heading home: nothing left
        assert!(remainder(&run, [-5.0, 0.0], 5, None).is_none());
    }
}
