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
//! Schema migrations are numbered by SQLite's `user_version`: [`MIGRATIONS`]`[i]` takes a database
//! from version `i` to `i + 1`. A database newer than this binary is refused.
//!
//! Swapping the store: everything else in the mothership uses only the typed methods of
//! [`Store`] (`insert_mission`, `insert_run`, `update_run`, `update_mission`, `add_event`,
//! `add_tracks`, `load_open`, `tracks`, `counts`); another backend implements those over its own
//! transactions, with the same rule that `insert_mission` returns only once the mission is durable.

use std::path::{Path, PathBuf};
use std::sync::mpsc as std_mpsc;

use rusqlite::{Connection, OptionalExtension, params};
use serde::Serialize;

use crate::ids::{MissionId, RunId};
use crate::mission::{MissionRecord, MissionStatus, Restored, RunRecord, RunStatus};
use tokio::sync::oneshot;

/// Schema migrations; entry `i` takes `user_version` `i` to `i + 1`.
pub const MIGRATIONS: &[&str] = &[r#"
CREATE TABLE missions (
    id INTEGER PRIMARY KEY,
    created_unix_ms INTEGER NOT NULL,
    status TEXT NOT NULL,
    request_json TEXT NOT NULL,
    plan_json TEXT NOT NULL,
    fleet_json TEXT NOT NULL,
    trash_collected_kg REAL NOT NULL DEFAULT 0,
    covered_fraction REAL NOT NULL DEFAULT 0
);
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    mission_id INTEGER NOT NULL REFERENCES missions(id),
    robot_id TEXT NOT NULL,
    run_index INTEGER NOT NULL,
    parent_run INTEGER,
    waypoints_json TEXT NOT NULL,
    densities_json TEXT NOT NULL,
    status TEXT NOT NULL,
    assigned_robot TEXT,
    last_waypoint INTEGER NOT NULL DEFAULT 0,
    trash_kg REAL NOT NULL DEFAULT 0,
    start_trash_kg REAL NOT NULL DEFAULT 0
);
CREATE INDEX runs_by_mission ON runs(mission_id);
CREATE TABLE events (
    id INTEGER PRIMARY KEY,
    t_unix_ms INTEGER NOT NULL,
    mission_id INTEGER,
    robot_id TEXT,
    kind TEXT NOT NULL,
    body_json TEXT NOT NULL
);
CREATE INDEX events_by_mission ON events(mission_id);
CREATE TABLE tracks (
    robot_id TEXT NOT NULL,
    mission_id INTEGER NOT NULL,
    t_unix_ms INTEGER NOT NULL,
    x REAL NOT NULL,
    y REAL NOT NULL,
    theta REAL NOT NULL,
    mode TEXT NOT NULL
);
CREATE INDEX tracks_by_mission ON tracks(mission_id, t_unix_ms);
"#];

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
}

/// One sampled robot pose.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TrackRow {
    /// robot id
    pub robot_id: String,
    /// mission whose run it was flying
    pub mission_id: u64,
    /// sample time [ms since the Unix epoch]
    pub t_unix_ms: i64,
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
    /// robot mode at that time
    pub mode: String,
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

type Job = Box<dyn FnOnce(&mut Connection) + Send>;

enum Msg {
    Job(Job),
    Stop(oneshot::Sender<()>),
}

/// Handle on the store thread. Cheap to clone.
#[derive(Debug, Clone)]
pub struct Store {
    tx: std_mpsc::Sender<Msg>,
    path: PathBuf,
}

impl std::fmt::Debug for Msg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Msg")
    }
}

/// Opens `path`, sets WAL + `synchronous=FULL`, migrates.
pub fn open_connection(path: &Path) -> Result<Connection, StoreError> {
    let mut conn = Connection::open(path)?;
    let mode: String = conn.pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get(0))?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(StoreError::Corrupt(format!("journal_mode {mode}")));
    }
    conn.pragma_update(None, "synchronous", "FULL")?;
    conn.pragma_update(None, "foreign_keys", "ON")?;
    conn.busy_timeout(std::time::Duration::from_secs(5))?;
    migrate(&mut conn)?;
    Ok(conn)
}

fn migrate(conn: &mut Connection) -> Result<(), StoreError> {
    let v: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0))?;
    let known = MIGRATIONS.len() as i64;
    if v > known {
        return Err(StoreError::TooNew { found: v, known });
    }
    for (i, sql) in MIGRATIONS.iter().enumerate().skip(v as usize) {
        let tx = conn.transaction()?;
        tx.execute_batch(sql)?;
        tx.pragma_update(None, "user_version", (i + 1) as i64)?;
        tx.commit()?;
    }
    Ok(())
}

impl Store {
    /// Opens (or creates) the database and starts its thread.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        let mut conn = open_connection(path)?;
        let (tx, rx) = std_mpsc::channel::<Msg>();
        std::thread::Builder::new()
            .name("store".into())
            .spawn(move || {
                while let Ok(msg) = rx.recv() {
                    match msg {
                        Msg::Job(job) => job(&mut conn),
                        Msg::Stop(done) => {
                            drop(conn);
                            let _ = done.send(());
                            return;
                        }
                    }
                }
            })
            .map_err(|e| StoreError::Corrupt(format!("cannot start the store thread: {e}")))?;
        Ok(Store {
            tx,
            path: path.to_path_buf(),
        })
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Runs `f` on the store thread and awaits its result.
    async fn call<R, F>(&self, f: F) -> Result<R, StoreError>
    where
        R: Send + 'static,
        F: FnOnce(&mut Connection) -> Result<R, StoreError> + Send + 'static,
    {
        let (tx, rx) = oneshot::channel();
        self.tx
            .send(Msg::Job(Box::new(move |c| {
                let _ = tx.send(f(c));
            })))
            .map_err(|_| StoreError::Closed)?;
        rx.await.map_err(|_| StoreError::Closed)?
    }

    /// Queues `f` on the store thread (in order with every other job); failures are logged.
    fn fire<F>(&self, what: &'static str, f: F)
    where
        F: FnOnce(&mut Connection) -> Result<(), StoreError> + Send + 'static,
    {
        let job: Job = Box::new(move |c| {
            if let Err(e) = f(c) {
                tracing::error!(what, error = %e, "store write failed");
            }
        });
        if self.tx.send(Msg::Job(job)).is_err() {
            tracing::warn!(what, "store closed; write dropped");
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
        self.call(move |c| {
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
                insert_run_tx(&tx, r)?;
            }
            tx.commit()?;
            Ok(())
        })
        .await
    }

    /// Stores a new run (a lost run's remainder), in order with the other writes.
    pub fn insert_run(&self, run: RunRecord) {
        self.fire("insert_run", move |c| insert_run_tx(c, &run).map(|_| ()));
    }

    /// Updates a run's status, robot and progress.
    pub fn update_run(&self, run: &RunRecord) {
        let (id, status, robot, last, trash, start) = (
            run.id.0,
            run.status,
            run.flown_by.clone(),
            run.last_waypoint,
            run.trash_kg,
            run.start_trash_kg,
        );
        self.fire("update_run", move |c| {
            c.execute(
                "UPDATE runs SET status=?2, assigned_robot=?3, last_waypoint=?4, trash_kg=?5, \
                 start_trash_kg=?6 WHERE id=?1",
                params![id as i64, status.as_str(), robot, last, trash, start],
            )?;
            Ok(())
        });
    }

    /// Updates a mission's status and progress figures.
    pub fn update_mission(
        &self,
        id: u64,
        status: MissionStatus,
        trash_collected_kg: f64,
        covered: f64,
    ) {
        self.fire("update_mission", move |c| {
            c.execute(
                "UPDATE missions SET status=?2, trash_collected_kg=?3, covered_fraction=?4 \
                 WHERE id=?1",
                params![id as i64, status.as_str(), trash_collected_kg, covered],
            )?;
            Ok(())
        });
    }

    /// Appends an event.
    pub fn add_event(&self, e: EventRow) {
        self.fire("add_event", move |c| {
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
        });
    }

    /// Appends track samples in one transaction.
    pub fn add_tracks(&self, rows: Vec<TrackRow>) {
        if rows.is_empty() {
            return;
        }
        self.fire("add_tracks", move |c| {
            let tx = c.transaction()?;
            {
                let mut st = tx.prepare_cached(
                    "INSERT INTO tracks (robot_id, mission_id, t_unix_ms, x, y, theta, mode) \
                     VALUES (?1,?2,?3,?4,?5,?6,?7)",
                )?;
                for r in &rows {
                    st.execute(params![
                        r.robot_id,
                        r.mission_id as i64,
                        r.t_unix_ms,
                        r.x,
                        r.y,
                        r.theta,
                        r.mode
                    ])?;
                }
            }
            tx.commit()?;
            Ok(())
        });
    }

    /// Everything needed to resume: all missions and their runs.
    pub async fn load_open(&self) -> Result<Restored, StoreError> {
        self.call(|c| {
            Ok(Restored {
                missions: load_missions(c)?,
                runs: load_runs(c)?,
                max_mission_id: max_id(c, "missions")?,
                max_run_id: max_id(c, "runs")?,
            })
        })
        .await
    }

    /// A mission's track samples in time order (at most `limit`).
    pub async fn tracks(&self, mission_id: u64, limit: usize) -> Result<Vec<TrackRow>, StoreError> {
        self.call(move |c| {
            let mut st = c.prepare_cached(
                "SELECT robot_id, mission_id, t_unix_ms, x, y, theta, mode FROM tracks \
                 WHERE mission_id=?1 ORDER BY t_unix_ms, rowid LIMIT ?2",
            )?;
            let rows = st.query_map(params![mission_id as i64, limit as i64], |r| {
                Ok(TrackRow {
                    robot_id: r.get(0)?,
                    mission_id: r.get::<_, i64>(1)? as u64,
                    t_unix_ms: r.get(2)?,
                    x: r.get(3)?,
                    y: r.get(4)?,
                    theta: r.get(5)?,
                    mode: r.get(6)?,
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

/// Every stored mission, by id.
fn load_missions(c: &Connection) -> Result<Vec<MissionRecord>, StoreError> {
    let mut out = Vec::new();
    let mut st = c.prepare(
        "SELECT id, created_unix_ms, status, request_json, plan_json, fleet_json, \
             trash_collected_kg, covered_fraction FROM missions ORDER BY id",
    )?;
    let rows = st.query_map([], |r| {
        Ok((
            r.get::<_, i64>(0)?,
            r.get::<_, i64>(1)?,
            r.get::<_, String>(2)?,
            r.get::<_, String>(3)?,
            r.get::<_, String>(4)?,
            r.get::<_, String>(5)?,
            r.get::<_, f64>(6)?,
            r.get::<_, f64>(7)?,
        ))
    })?;
    for row in rows {
        let (id, created, status, req, plan, fleet, kg, cov) = row?;
        out.push(MissionRecord {
            id: MissionId(id as u64),
            created_unix_ms: created,
            status: MissionStatus::from_name(&status).ok_or(StoreError::Corrupt(status))?,
            request: serde_json::from_str(&req)?,
            plan: serde_json::from_str(&plan)?,
            fleet: serde_json::from_str(&fleet)?,
            trash_collected_kg: kg,
            covered_fraction: cov,
        });
    }
    Ok(out)
}

/// Every stored run, by id.
fn load_runs(c: &Connection) -> Result<Vec<RunRecord>, StoreError> {
    let mut out = Vec::new();
    let mut st = c.prepare(
        "SELECT id, mission_id, robot_id, run_index, parent_run, waypoints_json, \
             densities_json, status, assigned_robot, last_waypoint, trash_kg, \
             start_trash_kg FROM runs ORDER BY id",
    )?;
    let rows = st.query_map([], |r| {
        Ok((
            r.get::<_, i64>(0)?,
            r.get::<_, i64>(1)?,
            r.get::<_, String>(2)?,
            r.get::<_, u32>(3)?,
            r.get::<_, Option<i64>>(4)?,
            r.get::<_, String>(5)?,
            r.get::<_, String>(6)?,
            r.get::<_, String>(7)?,
            r.get::<_, Option<String>>(8)?,
            r.get::<_, u32>(9)?,
            r.get::<_, f64>(10)?,
            r.get::<_, f64>(11)?,
        ))
    })?;
    for row in rows {
        let (id, m, robot, idx, parent, wps, ds, status, asg, last, kg, start) = row?;
        out.push(RunRecord {
            id: RunId(id as u64),
            mission_id: MissionId(m as u64),
            planned_robot: robot,
            index: idx,
            parent_run: parent.map(|p| RunId(p as u64)),
            waypoints: serde_json::from_str(&wps)?,
            densities: serde_json::from_str(&ds)?,
            status: RunStatus::from_name(&status).ok_or(StoreError::Corrupt(status))?,
            flown_by: asg,
            last_waypoint: last,
            trash_kg: kg,
            start_trash_kg: start,
        });
    }
    Ok(out)
}

/// The largest id in `table` (0 when empty).
fn max_id(c: &Connection, table: &str) -> Result<u64, StoreError> {
    let v = c
        .query_row(&format!("SELECT MAX(id) FROM {table}"), [], |r| {
            r.get::<_, Option<i64>>(0)
        })
        .optional()?
        .flatten()
        .unwrap_or(0);
    Ok(v as u64)
}

fn insert_run_tx(c: &Connection, r: &RunRecord) -> Result<usize, StoreError> {
    Ok(c.execute(
        "INSERT INTO runs (id, mission_id, robot_id, run_index, parent_run, waypoints_json, \
         densities_json, status, assigned_robot, last_waypoint, trash_kg, start_trash_kg) \
         VALUES (?1,?2,?3,?4,?5,?6,?7,?8,?9,?10,?11,?12)",
        params![
            r.id.0 as i64,
            r.mission_id.0 as i64,
            r.planned_robot,
            r.index,
            r.parent_run.map(|p| p.0 as i64),
            serde_json::to_string(&r.waypoints)?,
            serde_json::to_string(&r.densities)?,
            r.status.as_str(),
            r.flown_by,
            r.last_waypoint,
            r.trash_kg,
            r.start_trash_kg,
        ],
    )?)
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
