//! The store's thread: the writes the mothership does not wait for, applied in order, and kept in a
//! backlog while the database cannot take them (a full disk, an I/O error), to be written when it
//! can again.
//!
//! The backlog is bounded without losing state: a run's or a mission's later write replaces its
//! earlier one (each carries the whole row), so those entries are at most one per run and per
//! mission; events and track samples are appended, and past [`MAX_BACKLOG_EVENTS`] /
//! [`MAX_BACKLOG_TRACKS`] the oldest are dropped (counted in [`StoreHealth`]). The backlog is
//! written in one transaction, so a retry that fails changes nothing and loses nothing.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc as std_mpsc;
use std::time::{Duration, Instant};

use rusqlite::{Connection, params};
use tokio::sync::oneshot;

use super::rows::insert_run_tx;
use super::{EventRow, StoreError, TrackRow};
use crate::mission::{MissionStatus, RunRecord};

/// How often a backlog is retried.
pub const RETRY_PERIOD: Duration = Duration::from_millis(250);
/// Events kept in a backlog before the oldest are dropped.
pub const MAX_BACKLOG_EVENTS: usize = 100_000;
/// Track samples kept in a backlog before the oldest are dropped (a 1000-robot fleet records
/// 2 000 a second).
pub const MAX_BACKLOG_TRACKS: usize = 200_000;

/// A job awaited by its caller; it is told whether writes are backlogged (and why), so that a
/// durable write can refuse rather than jump ahead of them.
pub(super) type Job = Box<dyn FnOnce(&mut Connection, Option<&str>) + Send>;

pub(super) enum Msg {
    Write(Write),
    Job(Job),
    Stop(oneshot::Sender<()>),
}

impl std::fmt::Debug for Msg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Msg")
    }
}

/// A write nobody waits for.
#[derive(Debug)]
pub(super) enum Write {
    InsertRun(RunRecord),
    UpdateRun(RunRecord),
    UpdateMission {
        id: u64,
        status: MissionStatus,
        trash_collected_kg: f64,
        covered_fraction: f64,
    },
    Event(EventRow),
    Tracks(Vec<TrackRow>),
}

/// The store's health, shared with `/healthz` and `/metrics`.
#[derive(Debug, Default)]
pub struct StoreHealth {
    failures: AtomicU64,
    backlog_rows: AtomicU64,
    dropped_rows: AtomicU64,
    degraded: Mutex<Option<String>>,
}

impl StoreHealth {
    /// Writes that failed (each try of a backlog counts once).
    pub fn failures_total(&self) -> u64 {
        self.failures.load(Ordering::Relaxed)
    }
    /// Rows waiting in the backlog.
    pub fn backlog_rows(&self) -> u64 {
        self.backlog_rows.load(Ordering::Relaxed)
    }
    /// Events and track samples dropped from a full backlog.
    pub fn dropped_rows(&self) -> u64 {
        self.dropped_rows.load(Ordering::Relaxed)
    }
    /// Why writes are being held back, while they are.
    pub fn degraded(&self) -> Option<String> {
        self.degraded
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Counts a failure; the first of an outage is logged and becomes the reason.
    pub(super) fn failed(&self, what: &str, e: &StoreError) {
        self.failures.fetch_add(1, Ordering::Relaxed);
        let mut d = self.degraded.lock().unwrap_or_else(|e| e.into_inner());
        if d.is_none() {
            tracing::error!(what, error = %e, "store write failed; holding writes back and retrying");
            *d = Some(format!("{what}: {e}"));
        }
    }

    fn recovered(&self) {
        let mut d = self.degraded.lock().unwrap_or_else(|e| e.into_inner());
        if d.take().is_some() {
            tracing::warn!("store writes are landing again; backlog written");
        }
    }
}

/// Writes held back, coalesced.
#[derive(Debug, Default)]
struct Backlog {
    /// run id → its latest row, and whether it still has to be inserted
    runs: BTreeMap<u64, (RunRecord, bool)>,
    missions: BTreeMap<u64, (MissionStatus, f64, f64)>,
    events: VecDeque<EventRow>,
    tracks: VecDeque<TrackRow>,
}

impl Backlog {
    fn is_empty(&self) -> bool {
        self.runs.is_empty()
            && self.missions.is_empty()
            && self.events.is_empty()
            && self.tracks.is_empty()
    }

    fn rows(&self) -> usize {
        self.runs.len() + self.missions.len() + self.events.len() + self.tracks.len()
    }

    /// Adds `w`; returns the rows dropped to stay within the bounds.
    fn push(&mut self, w: Write) -> u64 {
        match w {
            Write::InsertRun(r) => {
                self.runs.insert(r.id.0, (r, true));
            }
            Write::UpdateRun(r) => {
                let insert = self.runs.get(&r.id.0).is_some_and(|e| e.1);
                self.runs.insert(r.id.0, (r, insert));
            }
            Write::UpdateMission {
                id,
                status,
                trash_collected_kg,
                covered_fraction,
            } => {
                self.missions
                    .insert(id, (status, trash_collected_kg, covered_fraction));
            }
            Write::Event(e) => self.events.push_back(e),
            Write::Tracks(t) => self.tracks.extend(t),
        }
        let over_e = self.events.len().saturating_sub(MAX_BACKLOG_EVENTS);
        let over_t = self.tracks.len().saturating_sub(MAX_BACKLOG_TRACKS);
        self.events.drain(..over_e);
        self.tracks.drain(..over_t);
        (over_e + over_t) as u64
    }

    /// Writes everything in one transaction; empties the backlog only once it is committed.
    fn flush(&mut self, c: &mut Connection) -> Result<(), StoreError> {
        let tx = c.transaction()?;
        for (r, insert) in self.runs.values() {
            if *insert {
                insert_run_tx(&tx, r)?;
            } else {
                update_run(&tx, r)?;
            }
        }
        for (id, (status, kg, cov)) in &self.missions {
            update_mission(&tx, *id, *status, *kg, *cov)?;
        }
        for e in &self.events {
            add_event(&tx, e)?;
        }
        add_tracks(&tx, self.tracks.iter())?;
        tx.commit()?;
        *self = Backlog::default();
        Ok(())
    }
}

impl Write {
    fn what(&self) -> &'static str {
        match self {
            Write::InsertRun(_) => "insert_run",
            Write::UpdateRun(_) => "update_run",
            Write::UpdateMission { .. } => "update_mission",
            Write::Event(_) => "add_event",
            Write::Tracks(_) => "add_tracks",
        }
    }

    /// Writes this inside the caller's transaction.
    fn apply_in(&self, c: &Connection) -> Result<(), StoreError> {
        match self {
            Write::InsertRun(r) => insert_run_tx(c, r).map(|_| ()),
            Write::UpdateRun(r) => update_run(c, r),
            Write::UpdateMission {
                id,
                status,
                trash_collected_kg,
                covered_fraction,
            } => update_mission(c, *id, *status, *trash_collected_kg, *covered_fraction),
            Write::Event(e) => add_event(c, e),
            Write::Tracks(rows) => add_tracks(c, rows.iter()),
        }
    }
}

/// Writes `batch` in order in one transaction: all or nothing.
fn apply_batch(c: &mut Connection, batch: &[Write]) -> Result<(), StoreError> {
    let tx = c.transaction()?;
    for w in batch {
        w.apply_in(&tx)?;
    }
    tx.commit()?;
    Ok(())
}

/// Writes taken from the queue into one transaction at most.
const MAX_BATCH_WRITES: usize = 4096;

/// How long the store gathers writes into one transaction after the first (group commit): a
/// headless fleet's mission loop hands over a track batch 20 times a second and an event at
/// every waypoint, a hundred a second in all, and each commit costs an fsync (the store thread
/// was a third of the mothership's CPU, mostly in the kernel, with one commit per write). Nobody
/// waits for these writes; a crash loses at most this much more of them, in order.
pub const BATCH_LINGER: Duration = Duration::from_millis(50);

fn update_run(c: &Connection, r: &RunRecord) -> Result<(), StoreError> {
    c.execute(
        "UPDATE runs SET status=?2, assigned_robot=?3, last_waypoint=?4, trash_kg=?5, \
         start_trash_kg=?6 WHERE id=?1",
        params![
            r.id.0 as i64,
            r.status.as_str(),
            r.flown_by,
            r.last_waypoint,
            r.trash_kg,
            r.start_trash_kg
        ],
    )?;
    Ok(())
}

fn update_mission(
    c: &Connection,
    id: u64,
    status: MissionStatus,
    kg: f64,
    covered: f64,
) -> Result<(), StoreError> {
    c.execute(
        "UPDATE missions SET status=?2, trash_collected_kg=?3, covered_fraction=?4 WHERE id=?1",
        params![id as i64, status.as_str(), kg, covered],
    )?;
    Ok(())
}

fn add_event(c: &Connection, e: &EventRow) -> Result<(), StoreError> {
    c.execute(
        "INSERT INTO events (t_unix_ms, mission_id, robot_id, kind, body_json) \
         VALUES (?1,?2,?3,?4,?5)",
        params![
            e.t_unix_ms,
            e.mission_id.map(|m| m as i64),
            e.robot_id,
            e.kind,
            e.body.to_string()
        ],
    )?;
    Ok(())
}

fn add_tracks<'a>(
    c: &Connection,
    rows: impl Iterator<Item = &'a TrackRow>,
) -> Result<(), StoreError> {
    let mut st = c.prepare_cached(
        "INSERT INTO tracks (robot_id, mission_id, t_unix_ms, x, y, theta, mode, t_sim_s, \
         run_id, waypoint, distance_m, energy_j, unloads, drift_x_m, drift_y_m) \
         VALUES (?1,?2,?3,?4,?5,?6,?7,?8,?9,?10,?11,?12,?13,?14,?15)",
    )?;
    for r in rows {
        st.execute(params![
            r.robot_id,
            r.mission_id as i64,
            r.t_unix_ms,
            r.x,
            r.y,
            r.theta,
            r.mode,
            r.t_sim_s,
            r.run_id as i64,
            r.waypoint,
            r.distance_m,
            r.energy_j,
            r.unloads,
            r.drift_m[0],
            r.drift_m[1]
        ])?;
    }
    Ok(())
}

/// The store thread's loop: messages in order; a backlog retried every [`RETRY_PERIOD`].
pub(super) fn serve(mut conn: Connection, rx: std_mpsc::Receiver<Msg>, health: &StoreHealth) {
    let mut backlog = Backlog::default();
    let mut last_try = Instant::now();
    // a message read while gathering a batch, to be served next
    let mut next: Option<Msg> = None;
    loop {
        let msg = if let Some(m) = next.take() {
            Some(m)
        } else if backlog.is_empty() {
            rx.recv().ok()
        } else {
            match rx.recv_timeout(RETRY_PERIOD) {
                Ok(m) => Some(m),
                Err(std_mpsc::RecvTimeoutError::Timeout) => None,
                Err(std_mpsc::RecvTimeoutError::Disconnected) => break,
            }
        };
        match msg {
            Some(Msg::Write(w)) if backlog.is_empty() => {
                // the writes that come within BATCH_LINGER go in the same transaction (a job or
                // a stop ends the batch at once: it is served after the batch is committed)
                let mut batch = vec![w];
                let deadline = Instant::now() + BATCH_LINGER;
                while batch.len() < MAX_BATCH_WRITES {
                    let left = deadline.saturating_duration_since(Instant::now());
                    match rx.recv_timeout(left) {
                        Ok(Msg::Write(w)) => batch.push(w),
                        Ok(other) => {
                            next = Some(other);
                            break;
                        }
                        Err(_) => break,
                    }
                }
                match apply_batch(&mut conn, &batch) {
                    Ok(()) => {}
                    // one at a time: a write the database refuses is dropped alone, and from
                    // the first that finds it unavailable on, they wait in the backlog
                    Err(_) => {
                        for w in batch {
                            if !backlog.is_empty() {
                                let dropped = backlog.push(w);
                                health.dropped_rows.fetch_add(dropped, Ordering::Relaxed);
                                continue;
                            }
                            let Err(e) = apply_batch(&mut conn, std::slice::from_ref(&w)) else {
                                continue;
                            };
                            if e.is_unavailable() {
                                health.failed(w.what(), &e);
                                backlog.push(w);
                                last_try = Instant::now();
                            } else {
                                health.failures.fetch_add(1, Ordering::Relaxed);
                                tracing::error!(what = w.what(), error = %e, "store write failed; dropped");
                            }
                        }
                    }
                }
            }
            Some(Msg::Write(w)) => {
                let dropped = backlog.push(w);
                health.dropped_rows.fetch_add(dropped, Ordering::Relaxed);
            }
            Some(Msg::Job(job)) => job(&mut conn, health.degraded().as_deref()),
            Some(Msg::Stop(done)) => {
                if !backlog.is_empty() && backlog.flush(&mut conn).is_err() {
                    tracing::error!(
                        rows = backlog.rows(),
                        "store closed with writes not written"
                    );
                }
                drop(conn);
                let _ = done.send(());
                return;
            }
            None if backlog.is_empty() => break,
            None => {}
        }
        if !backlog.is_empty() && last_try.elapsed() >= RETRY_PERIOD {
            last_try = Instant::now();
            match backlog.flush(&mut conn) {
                Ok(()) => health.recovered(),
                Err(e) => health.failed("backlog", &e),
            }
        }
        health
            .backlog_rows
            .store(backlog.rows() as u64, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ids::{MissionId, RunId};
    use crate::mission::RunStatus;

    fn run(id: u64, status: RunStatus) -> RunRecord {
        RunRecord {
            id: RunId(id),
            mission_id: MissionId(1),
            planned_robot: "r1".into(),
            index: 0,
            parent_run: None,
            waypoints: vec![[0.0, 0.0], [1.0, 0.0]],
            densities: vec![0.0, 0.0],
            status,
            flown_by: None,
            last_waypoint: 0,
            trash_kg: 0.0,
            start_trash_kg: 0.0,
        }
    }

    #[test]
    fn a_backlog_keeps_one_row_per_run_and_mission_and_bounds_the_rest() {
        let mut b = Backlog::default();
        b.push(Write::InsertRun(run(7, RunStatus::Queued)));
        b.push(Write::UpdateRun(run(7, RunStatus::Active)));
        b.push(Write::UpdateRun(run(8, RunStatus::Finished)));
        for kg in [1.0, 2.0] {
            b.push(Write::UpdateMission {
                id: 1,
                status: MissionStatus::Running,
                trash_collected_kg: kg,
                covered_fraction: 0.5,
            });
        }
        assert_eq!(b.runs.len(), 2);
        assert_eq!(b.runs[&7].0.status, RunStatus::Active);
        assert!(
            b.runs[&7].1,
            "still to be inserted, with its latest figures"
        );
        assert!(!b.runs[&8].1);
        assert_eq!(b.missions[&1].1, 2.0);
        let track = TrackRow {
            robot_id: "r1".into(),
            mission_id: 1,
            mode: "idle".into(),
            ..TrackRow::default()
        };
        let dropped = b.push(Write::Tracks(vec![track; MAX_BACKLOG_TRACKS + 5]));
        assert_eq!(dropped, 5);
        assert_eq!(b.tracks.len(), MAX_BACKLOG_TRACKS);
        assert_eq!(b.rows(), 2 + 1 + MAX_BACKLOG_TRACKS);
    }
}
