//! The mothership's store: SQLite through rusqlite (bundled), one file, one writer thread.
//!
//! Durability: the database runs in WAL mode with `synchronous=FULL`, so every transaction is
//! fsynced to the WAL before `COMMIT` returns; a mission's insert is awaited before its `201` is
//! sent, so an acknowledged mission survives a crash of the process or of the machine.
//! (`synchronous=NORMAL` in WAL mode may lose the last transactions on power loss, which is why it
//! is not used.)
//!
//! All access goes through one dedicated thread that owns the connection: async code hands it
//! jobs over a channel, in FIFO order (so progress updates of a run land in the order they were
//! made), and awaits the answer when it needs one — the tokio runtime never blocks on SQLite.
//!
//! Storage failures ([`writes`]): a write nobody waits for (progress, events, tracks) that the
//! database cannot take now (full disk, I/O error) is kept in an ordered, bounded backlog and
//! retried every [`RETRY_PERIOD`] until it lands; meanwhile [`StoreHealth`] says why
//! (`/healthz` degraded, `/metrics` counts), and the durable writes (`insert_mission`,
//! `cancel_mission`) are refused with [`StoreError::Unavailable`] and change nothing.
//!
//! Schema migrations are numbered by SQLite's `user_version`: [`MIGRATIONS`]`[i]` takes a database
//! from version `i` to `i + 1`. A database newer than this binary is refused.
//!
//! Swapping the store: everything else in the mothership uses only the typed methods of
//! [`Store`] (`insert_mission`, `cancel_mission`, `insert_run`, `update_run`, `update_mission`,
//! `add_event`, `add_tracks`, `load_open`, `tracks`, `counts`, `health`); another backend implements those over its own
//! transactions, with the same rule that `insert_mission` returns only once the mission is durable.

mod keep;
mod rows;
mod schema;
mod writes;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc as std_mpsc;

use rusqlite::{Connection, params};
use serde::Serialize;
use tokio::sync::oneshot;

use crate::mission::{MissionRecord, Restored, RunRecord, RunStatus};
pub use keep::{BackedUp, Housekept, Retention, backup};
pub use schema::{MIGRATIONS, open_connection};
use writes::{Job, Msg, Write};
pub use writes::{MAX_BACKLOG_EVENTS, MAX_BACKLOG_TRACKS, RETRY_PERIOD, StoreHealth};

/// Store failures. None of them is caused by a client's input.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite said no
    #[error("sqlite: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// a stored JSON column does not parse
    #[error("stored json: {0}")]
    Json(#[from] serde_json::Error),
    /// the store thread has stopped
    #[error("the store is closed")]
    Closed,
    /// the database was written by a newer mothership
    #[error("database schema version {found} is newer than this binary's {known}")]
    TooNew {
        /// its user_version
        found: i64,
        /// the newest this binary knows
        known: i64,
    },
    /// a stored value is not one this binary knows
    #[error("stored value {0:?} is not valid")]
    Corrupt(String),
    /// a backup cannot be made as asked (the copy exists, the database does not)
    #[error("{0}")]
    Backup(String),
    /// writes are being held back (a full disk, an I/O error): a durable write is refused
    #[error("storage unavailable: {0}")]
    Unavailable(String),
}

impl StoreError {
    /// The database cannot take writes now but may later (full, I/O error, busy, read-only):
    /// such a write is held back and retried, a durable one refused with a 503.
    pub fn is_unavailable(&self) -> bool {
        use rusqlite::ErrorCode as C;
        match self {
            StoreError::Unavailable(_) => true,
            StoreError::Sqlite(rusqlite::Error::SqliteFailure(e, _)) => matches!(
                e.code,
                C::DiskFull
                    | C::SystemIoFailure
                    | C::CannotOpen
                    | C::ReadOnly
                    | C::DatabaseBusy
                    | C::DatabaseLocked
                    | C::OutOfMemory
            ),
            _ => false,
        }
    }
}

/// One track sample of a robot: taken by the world every 2 s of the robot's sim time and at
/// each change of mode or target (see `world`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TrackRow {
    /// robot id
    pub robot_id: String,
    /// mission whose run it was flying
    pub mission_id: u64,
    /// when the mothership received it [ms since the Unix epoch]
    pub t_unix_ms: i64,
    /// the robot's sim time [s] (the replay's clock: the same at any time scale)
    pub t_sim_s: f64,
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
    /// robot mode at that time
    pub mode: String,
    /// run being flown (0: none)
    pub run_id: u64,
    /// index of the waypoint it was heading for
    pub waypoint: u32,
    /// its odometer [m]
    pub distance_m: f64,
    /// its thrust work counter [J]
    pub energy_j: f64,
    /// its count of unloads begun
    pub unloads: u32,
    /// how far the frame of its run's trash had drifted [m, east and north]: (x, y) less this
    /// is where it was in that frame, the one the world's trash and the run's lanes are in
    pub drift_m: [f64; 2],
}

/// One stored event.
#[derive(Debug, Clone)]
pub struct EventRow {
    /// time [ms since the Unix epoch]
    pub t_unix_ms: i64,
    /// mission, when known
    pub mission_id: Option<u64>,
    /// robot, when any
    pub robot_id: Option<String>,
    /// short kind, e.g. `run_finished`
    pub kind: String,
    /// the event as JSON
    pub body: serde_json::Value,
}

/// Handle on the store thread. Cheap to clone.
#[derive(Debug, Clone)]
pub struct Store {
    tx: std_mpsc::Sender<Msg>,
    path: PathBuf,
    health: Arc<StoreHealth>,
}

impl Store {
    /// Opens (or creates) the database and starts its thread.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        let conn = open_connection(path)?;
        let (tx, rx) = std_mpsc::channel::<Msg>();
        let health = Arc::new(StoreHealth::default());
        let h = health.clone();
        std::thread::Builder::new()
            .name("store".into())
            .spawn(move || writes::serve(conn, rx, &h))
            .map_err(|e| StoreError::Corrupt(format!("cannot start the store thread: {e}")))?;
        Ok(Store {
            tx,
            path: path.to_path_buf(),
            health,
        })
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The store's health: failures, the backlog, why writes are held back.
    pub fn health(&self) -> &Arc<StoreHealth> {
        &self.health
    }

    /// Runs `f` on the store thread and awaits its result (reads: the backlog does not matter).
    async fn call<R, F>(&self, f: F) -> Result<R, StoreError>
    where
        R: Send + 'static,
        F: FnOnce(&mut Connection) -> Result<R, StoreError> + Send + 'static,
    {
        self.job(move |c, _| f(c)).await
    }

    /// Runs durable write `f` on the store thread and awaits it: refused while writes are held
    /// back (it must not land before them), and a failure the database may recover from is
    /// [`StoreError::Unavailable`].
    async fn durable<R, F>(&self, f: F) -> Result<R, StoreError>
    where
        R: Send + 'static,
        F: FnOnce(&mut Connection) -> Result<R, StoreError> + Send + 'static,
    {
        self.job(move |c, held_back| match held_back {
            Some(why) => Err(StoreError::Unavailable(why.to_string())),
            None => f(c).map_err(|e| match e {
                e if e.is_unavailable() => StoreError::Unavailable(e.to_string()),
                e => e,
            }),
        })
        .await
    }

    async fn job<R, F>(&self, f: F) -> Result<R, StoreError>
    where
        R: Send + 'static,
        F: FnOnce(&mut Connection, Option<&str>) -> Result<R, StoreError> + Send + 'static,
    {
        let (tx, rx) = oneshot::channel();
        let job: Job = Box::new(move |c, held_back| {
            let _ = tx.send(f(c, held_back));
        });
        self.tx
            .send(Msg::Job(job))
            .map_err(|_| StoreError::Closed)?;
        rx.await.map_err(|_| StoreError::Closed)?
    }

    /// Queues write `w` on the store thread, in order with every other.
    fn write(&self, w: Write) {
        if self.tx.send(Msg::Write(w)).is_err() {
            tracing::warn!("store closed; write dropped");
        }
    }

    /// Finishes the queued jobs, closes the database and stops the thread.
    pub async fn close(&self) {
        let (tx, rx) = oneshot::channel();
        if self.tx.send(Msg::Stop(tx)).is_ok() {
            let _ = rx.await;
        }
    }

    /// Stores a new mission and its runs in one transaction; returns once it is durable.
    pub async fn insert_mission(
        &self,
        mission: MissionRecord,
        runs: Vec<RunRecord>,
    ) -> Result<(), StoreError> {
        self.durable(move |c| {
            let tx = c.transaction()?;
            tx.execute(
                "INSERT INTO missions (id, created_unix_ms, status, request_json, plan_json, \
                 fleet_json, trash_collected_kg, covered_fraction) VALUES (?1,?2,?3,?4,?5,?6,?7,?8)",
                params![
                    mission.id.0 as i64,
                    mission.created_unix_ms,
                    mission.status.as_str(),
                    serde_json::to_string(&mission.request)?,
                    serde_json::to_string(&mission.plan)?,
                    serde_json::to_string(&mission.fleet)?,
                    mission.trash_collected_kg,
                    mission.covered_fraction,
                ],
            )?;
            for r in &runs {
                rows::insert_run_tx(&tx, r)?;
            }
            tx.commit()?;
            Ok(())
        })
        .await
    }

    /// Marks mission `id` (unless it is done) and its runs not yet over cancelled, in one
    /// transaction; returns once it is durable (refused while writes are held back).
    pub async fn cancel_mission(&self, id: u64) -> Result<(), StoreError> {
        self.durable(move |c| {
            let tx = c.transaction()?;
            // a mission that finished meanwhile stays done (the cancel is then refused as such)
            let n = tx.execute(
                "UPDATE missions SET status='cancelled' WHERE id=?1 \
                 AND status NOT IN ('done', 'cancelled')",
                params![id as i64],
            )?;
            if n == 0 {
                return Ok(());
            }
            tx.execute(
                "UPDATE runs SET status=?2 WHERE mission_id=?1 AND status IN (?3, ?4, ?5)",
                params![
                    id as i64,
                    RunStatus::Cancelled.as_str(),
                    RunStatus::Queued.as_str(),
                    RunStatus::Dispatched.as_str(),
                    RunStatus::Active.as_str()
                ],
            )?;
            tx.commit()?;
            Ok(())
        })
        .await
    }

    /// Stores a new run (a lost run's remainder), in order with the other writes.
    pub fn insert_run(&self, run: RunRecord) {
        self.write(Write::InsertRun(run));
    }

    /// Updates a run's status, robot and progress.
    pub fn update_run(&self, run: &RunRecord) {
        self.write(Write::UpdateRun(run.clone()));
    }

    /// Updates a mission's status and progress figures.
    pub fn update_mission(
        &self,
        id: u64,
        status: crate::mission::MissionStatus,
        trash_collected_kg: f64,
        covered_fraction: f64,
    ) {
        self.write(Write::UpdateMission {
            id,
            status,
            trash_collected_kg,
            covered_fraction,
        });
    }

    /// Appends an event.
    pub fn add_event(&self, e: EventRow) {
        self.write(Write::Event(e));
    }

    /// Appends track samples in one transaction.
    pub fn add_tracks(&self, rows: Vec<TrackRow>) {
        if !rows.is_empty() {
            self.write(Write::Tracks(rows));
        }
    }

    /// One pass of the retention policy (in one transaction, in order with the other writes;
    /// skipped while writes are held back).
    pub async fn housekeep(
        &self,
        policy: Retention,
        now_unix_ms: i64,
    ) -> Result<Housekept, StoreError> {
        self.durable(move |c| keep::housekeep(c, &policy, now_unix_ms))
            .await
    }

    /// Fault injection for tests: caps the database at `pages` pages (SQLite's
    /// `max_page_count`), so that writes past it fail as on a full disk; `None` lifts the cap.
    pub async fn limit_pages(&self, pages: Option<u64>) -> Result<(), StoreError> {
        self.call(move |c| {
            let n = pages.unwrap_or(u32::MAX as u64 - 1) as i64;
            c.pragma_update(None, "max_page_count", n)?;
            Ok(())
        })
        .await
    }

    /// Pages the database has now (for [`Store::limit_pages`]).
    pub async fn page_count(&self) -> Result<u64, StoreError> {
        self.call(|c| Ok(c.pragma_query_value(None, "page_count", |r| r.get::<_, i64>(0))? as u64))
            .await
    }

    /// Everything needed to resume: all missions and their runs.
    pub async fn load_open(&self) -> Result<Restored, StoreError> {
        self.call(|c| {
            Ok(Restored {
                missions: rows::load_missions(c)?,
                runs: rows::load_runs(c)?,
                max_mission_id: rows::max_id(c, "missions")?,
                max_run_id: rows::max_id(c, "runs")?,
            })
        })
        .await
    }

    /// A mission's track samples in the order they were recorded (at most `limit`).
    pub async fn tracks(&self, mission_id: u64, limit: usize) -> Result<Vec<TrackRow>, StoreError> {
        self.tracks_of(vec![mission_id], limit).await
    }

    /// The track samples of the missions `ids`, all in the order they were recorded (at most
    /// `limit`): a robot that flew for several of them is seen in the order it did.
    pub async fn tracks_of(
        &self,
        ids: Vec<u64>,
        limit: usize,
    ) -> Result<Vec<TrackRow>, StoreError> {
        self.call(move |c| {
            let list: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
            let mut st = c.prepare(&format!(
                "SELECT robot_id, mission_id, t_unix_ms, x, y, theta, mode, t_sim_s, run_id, \
                 waypoint, distance_m, energy_j, unloads, drift_x_m, drift_y_m FROM tracks \
                 WHERE mission_id IN ({}) \
                 ORDER BY rowid LIMIT ?1",
                list.join(",")
            ))?;
            let rows = st.query_map(params![limit as i64], |r| {
                Ok(TrackRow {
                    robot_id: r.get(0)?,
                    mission_id: r.get::<_, i64>(1)? as u64,
                    t_unix_ms: r.get(2)?,
                    x: r.get(3)?,
                    y: r.get(4)?,
                    theta: r.get(5)?,
                    mode: r.get(6)?,
                    t_sim_s: r.get(7)?,
                    run_id: r.get::<_, i64>(8)? as u64,
                    waypoint: r.get(9)?,
                    distance_m: r.get(10)?,
                    energy_j: r.get(11)?,
                    unloads: r.get(12)?,
                    drift_m: [r.get(13)?, r.get(14)?],
                })
            })?;
            Ok(rows.collect::<Result<Vec<_>, _>>()?)
        })
        .await
    }

    /// Row counts per table (missions, runs, events, tracks), for tests and diagnostics.
    pub async fn counts(&self) -> Result<[u64; 4], StoreError> {
        self.call(|c| {
            let mut out = [0u64; 4];
            for (i, t) in ["missions", "runs", "events", "tracks"].iter().enumerate() {
                out[i] = c.query_row(&format!("SELECT COUNT(*) FROM {t}"), [], |r| {
                    r.get::<_, i64>(0)
                })? as u64;
            }
            Ok(out)
        })
        .await
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn wal_full_and_migrated() {
        let dir = std::env::temp_dir().join(format!("skimmer-store-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.db");
        let _ = std::fs::remove_file(&path);
        let c = open_connection(&path).unwrap();
        let sync: i64 = c
            .pragma_query_value(None, "synchronous", |r| r.get(0))
            .unwrap();
        assert_eq!(sync, 2, "synchronous=FULL");
        let v: i64 = c
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .unwrap();
        assert_eq!(v, MIGRATIONS.len() as i64);
        drop(c);
        // reopening does not migrate again
        let s = Store::open(&path).unwrap();
        assert_eq!(s.counts().await.unwrap(), [0, 0, 0, 0]);
        s.close().await;
        assert!(matches!(s.counts().await, Err(StoreError::Closed)));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
