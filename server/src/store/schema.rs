//! The schema and its migrations, and how a connection is opened.

use std::path::Path;

use rusqlite::Connection;

use super::StoreError;

/// Schema migrations; entry `i` takes `user_version` `i` to `i + 1`.
pub const MIGRATIONS: &[&str] = &[
    r#"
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
"#,
    r#"
ALTER TABLE tracks ADD COLUMN t_sim_s REAL NOT NULL DEFAULT 0;
ALTER TABLE tracks ADD COLUMN run_id INTEGER NOT NULL DEFAULT 0;
ALTER TABLE tracks ADD COLUMN waypoint INTEGER NOT NULL DEFAULT 0;
ALTER TABLE tracks ADD COLUMN distance_m REAL NOT NULL DEFAULT 0;
ALTER TABLE tracks ADD COLUMN energy_j REAL NOT NULL DEFAULT 0;
ALTER TABLE tracks ADD COLUMN unloads INTEGER NOT NULL DEFAULT 0;
DROP INDEX tracks_by_mission;
CREATE INDEX tracks_by_mission ON tracks(mission_id);
"#,
    r#"
ALTER TABLE tracks ADD COLUMN drift_x_m REAL NOT NULL DEFAULT 0;
ALTER TABLE tracks ADD COLUMN drift_y_m REAL NOT NULL DEFAULT 0;
"#,
];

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
