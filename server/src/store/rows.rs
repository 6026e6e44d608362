//! The SQL of each row: reading missions and runs back, writing a run.

use rusqlite::{Connection, OptionalExtension, params};

use super::StoreError;
use crate::ids::{MissionId, RunId};
use crate::mission::{MissionRecord, MissionStatus, RunRecord, RunStatus};

/// Every stored mission, by id.
pub(super) fn load_missions(c: &Connection) -> Result<Vec<MissionRecord>, StoreError> {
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
pub(super) fn load_runs(c: &Connection) -> Result<Vec<RunRecord>, StoreError> {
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
pub(super) fn max_id(c: &Connection, table: &str) -> Result<u64, StoreError> {
    let v = c
        .query_row(&format!("SELECT MAX(id) FROM {table}"), [], |r| {
            r.get::<_, Option<i64>>(0)
        })
        .optional()?
        .flatten()
        .unwrap_or(0);
    Ok(v as u64)
}

pub(super) fn insert_run_tx(c: &Connection, r: &RunRecord) -> Result<usize, StoreError> {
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
