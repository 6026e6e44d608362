//! What the database keeps, and copies of it: the retention policy (old track samples thinned,
//! then dropped; old events dropped) and an online backup through SQLite's backup API.
//!
//! Only finished and cancelled missions' tracks are thinned or dropped: a running mission's
//! tracks rebuild its coverage raster after a restart, so they stay whole.

use std::path::Path;
use std::time::{Duration, Instant};

use rusqlite::{Connection, OpenFlags, params};

use super::StoreError;

/// How long the store keeps what grows without bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retention {
    /// track samples of finished missions older than this are thinned to one per
    /// `thin_tracks_every` and robot
    pub thin_tracks_after: Duration,
    /// the spacing of thinned track samples, in the robots' sim time
    pub thin_tracks_every: Duration,
    /// track samples of finished missions older than this are dropped
    pub keep_tracks: Duration,
    /// events older than this are dropped
    pub keep_events: Duration,
}

impl Default for Retention {
    fn default() -> Self {
        const DAY: Duration = Duration::from_secs(86_400);
        Retention {
            thin_tracks_after: DAY,
            thin_tracks_every: Duration::from_secs(10),
            keep_tracks: 30 * DAY,
            keep_events: 90 * DAY,
        }
    }
}

/// Rows one housekeeping pass removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Housekept {
    /// track samples thinned out
    pub tracks_thinned: u64,
    /// track samples past `keep_tracks`
    pub tracks_dropped: u64,
    /// events past `keep_events`
    pub events_dropped: u64,
}

const FINISHED: &str =
    "mission_id IN (SELECT id FROM missions WHERE status IN ('done', 'cancelled'))";

/// One pass of the retention policy at wall time `now_unix_ms`, in one transaction.
pub(super) fn housekeep(
    c: &mut Connection,
    policy: &Retention,
    now_unix_ms: i64,
) -> Result<Housekept, StoreError> {
    let before = |d: Duration| now_unix_ms - d.as_millis() as i64;
    let every_ms = (policy.thin_tracks_every.as_millis() as i64).max(1);
    let tx = c.transaction()?;
    let tracks_dropped = tx.execute(
        &format!("DELETE FROM tracks WHERE t_unix_ms < ?1 AND {FINISHED}"),
        params![before(policy.keep_tracks)],
    )? as u64;
    let tracks_thinned = tx.execute(
        &format!(
            "DELETE FROM tracks WHERE t_unix_ms < ?1 AND {FINISHED} AND rowid NOT IN \
             (SELECT MIN(rowid) FROM tracks WHERE t_unix_ms < ?1 AND {FINISHED} \
              GROUP BY mission_id, robot_id, CAST(t_sim_s * 1000 AS INTEGER) / ?2)"
        ),
        params![before(policy.thin_tracks_after), every_ms],
    )? as u64;
    let events_dropped = tx.execute(
        "DELETE FROM events WHERE t_unix_ms < ?1",
        params![before(policy.keep_events)],
    )? as u64;
    tx.commit()?;
    Ok(Housekept {
        tracks_thinned,
        tracks_dropped,
        events_dropped,
    })
}

/// What a backup copied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackedUp {
    /// database pages copied
    pub pages: u64,
    /// size of the copy [bytes]
    pub bytes: u64,
    /// how long it took
    pub took: Duration,
}

/// Copies the database `db` into a new file `out` with SQLite's online backup API: consistent
/// while a mothership writes to it (each step copies 1024 pages; a write in between restarts
/// the copy of what changed), checked with `PRAGMA integrity_check`. An existing `out` is never
/// overwritten. `progress(remaining, total)` is called after every step.
pub fn backup(
    db: &Path,
    out: &Path,
    mut progress: impl FnMut(u64, u64),
) -> Result<BackedUp, StoreError> {
    if out.exists() {
        return Err(StoreError::Backup(format!(
            "{} exists: a backup never overwrites",
            out.display()
        )));
    }
    if !db.is_file() {
        return Err(StoreError::Backup(format!("no database {}", db.display())));
    }
    let start = Instant::now();
    let src = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY)?;
    let mut dst = Connection::open(out)?;
    {
        use rusqlite::backup::{Backup, StepResult};
        let b = Backup::new(&src, &mut dst)?;
        loop {
            let step = b.step(1024)?;
            let p = b.progress();
            progress(p.remaining.max(0) as u64, p.pagecount.max(0) as u64);
            match step {
                StepResult::Done => break,
                StepResult::More => {}
                // a writer holds the lock: wait a little and go on
                _ => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }
    let check: String = dst.query_row("PRAGMA integrity_check", [], |r| r.get(0))?;
    if check != "ok" {
        return Err(StoreError::Corrupt(format!(
            "the copy's integrity check: {check}"
        )));
    }
    let pages: i64 = dst.query_row("PRAGMA page_count", [], |r| r.get(0))?;
    drop(dst);
    Ok(BackedUp {
        pages: pages as u64,
        bytes: std::fs::metadata(out).map_or(0, |m| m.len()),
        took: start.elapsed(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db(name: &str) -> (std::path::PathBuf, Connection) {
        let dir = std::env::temp_dir().join(format!("skimmer-keep-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.db");
        let c = super::super::open_connection(&path).unwrap();
        for (id, status) in [(1, "done"), (2, "running")] {
            c.execute(
                "INSERT INTO missions (id, created_unix_ms, status, request_json, plan_json, \
                 fleet_json) VALUES (?1, 0, ?2, '{}', '{}', '[]')",
                params![id, status],
            )
            .unwrap();
        }
        (path, c)
    }

    fn count(c: &Connection, sql: &str) -> i64 {
        c.query_row(sql, [], |r| r.get(0)).unwrap()
    }

    #[test]
    fn old_tracks_of_finished_missions_are_thinned_then_dropped_and_old_events_dropped() {
        let (_, mut c) = db("retention");
        let h: i64 = 3_600_000;
        let now = 100 * 24 * h;
        // one sample a second for 60 s, per mission, at each age
        for (age_h, mission) in [(1, 1), (48, 1), (24 * 40, 1), (48, 2), (24 * 40, 2)] {
            for k in 0..60 {
                c.execute(
                    "INSERT INTO tracks (robot_id, mission_id, t_unix_ms, t_sim_s, x, y, theta, \
                     mode) VALUES ('r1', ?1, ?2, ?3, 0, 0, 0, 'sweeping')",
                    params![mission, now - age_h * h + k * 1000, k as f64],
                )
                .unwrap();
            }
        }
        for age_d in [1, 100] {
            c.execute(
                "INSERT INTO events (t_unix_ms, kind, body_json) VALUES (?1, 'x', '{}')",
                params![now - age_d * 24 * h],
            )
            .unwrap();
        }
        let done = housekeep(&mut c, &Retention::default(), now).unwrap();
        assert_eq!(done.tracks_dropped, 60, "mission 1's 40-day-old samples");
        assert_eq!(done.events_dropped, 1);
        // 60 s at 48 h thinned to one per 10 s (the window may straddle one more bucket)
        assert!((53..=54).contains(&done.tracks_thinned), "{done:?}");
        let m1 = count(&c, "SELECT COUNT(*) FROM tracks WHERE mission_id = 1");
        assert_eq!(m1, 60 + 60 - done.tracks_thinned as i64);
        // the running mission keeps every sample
        assert_eq!(
            count(&c, "SELECT COUNT(*) FROM tracks WHERE mission_id = 2"),
            120
        );
        // a second pass changes nothing
        let again = housekeep(&mut c, &Retention::default(), now).unwrap();
        assert_eq!(again, Housekept::default());
    }

    #[test]
    fn a_backup_is_a_checked_copy_and_never_overwrites() {
        let (path, c) = db("backup");
        c.execute(
            "INSERT INTO events (t_unix_ms, kind, body_json) VALUES (1, 'x', '{}')",
            [],
        )
        .unwrap();
        let out = path.with_file_name("copy.db");
        let mut steps = 0;
        let b = backup(&path, &out, |_, _| steps += 1).unwrap();
        assert!(b.pages > 0 && b.bytes > 0 && steps >= 1, "{b:?}");
        let copy = Connection::open(&out).unwrap();
        assert_eq!(count(&copy, "SELECT COUNT(*) FROM missions"), 2);
        assert_eq!(count(&copy, "SELECT COUNT(*) FROM events"), 1);
        assert!(backup(&path, &out, |_, _| {}).is_err(), "the copy exists");
        assert!(
            backup(
                &path.with_file_name("none.db"),
                &out.with_file_name("x.db"),
                |_, _| {}
            )
            .is_err()
        );
    }
}
