//! Run geometry: the density swept on each segment of a run, and what is left of a run that its
//! robot stopped flying.

use skimmer_proto::TrashMap;

use super::model::RunRecord;
use crate::plan::geometry::{dist, in_ring};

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
/// was on). On a lane, the rest starts `back_m` [m] before `at` along it (within the lane): the
/// robot that takes it over joins the lane from its transit with a lateral error, so the water
/// just after `at` would be left (the lane extension of the plan, `PlannerParams`). `None` when
/// nothing is left to sweep.
pub fn remainder(
    run: &RunRecord,
    ms: [f64; 2],
    from: usize,
    at: Option<[f64; 2]>,
    back_m: f64,
) -> Option<(Vec<[f64; 2]>, Vec<f32>)> {
    let n = run.waypoints.len();
    if from == 0 || from >= n {
        return (from == 0).then(|| (run.waypoints.clone(), run.densities.clone()));
    }
    let mut wps = vec![ms];
    let mut ds = vec![0f32];
    let (a, b) = (run.waypoints[from - 1], run.waypoints[from]);
    let on_lane = run.densities[from - 1] > 0.0;
    let at = at.map(|p| {
        let len = dist(a, b);
        if !on_lane || len == 0.0 {
            return p;
        }
        // p's place along the lane, moved back by back_m
        let s = ((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / len;
        let t = (s - back_m).clamp(0.0, len) / len;
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    });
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

#[cfg(test)]
mod tests {
    use super::super::model::RunStatus;
    use super::*;
    use crate::ids::{MissionId, RunId};

    #[test]
    fn remainder_starts_at_mothership_and_last_position() {
        let run = RunRecord {
            id: RunId(1),
            mission_id: MissionId(1),
            planned_robot: "r1".into(),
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
            flown_by: Some("r1".into()),
            last_waypoint: 1,
            trash_kg: 0.0,
            start_trash_kg: 0.0,
        };
        let (w, d) = remainder(&run, [-5.0, 0.0], 2, Some([4.0, 1.0]), 0.0).unwrap();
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
        assert!(remainder(&run, [-5.0, 0.0], 5, None, 0.0).is_none());
        // on a lane the rest starts back_m before where the robot was, not before the lane
        let (w, _) = remainder(&run, [-5.0, 0.0], 2, Some([4.0, 1.0]), 1.5).unwrap();
        assert_eq!(w[1], [2.5, 1.0]);
        let (w, _) = remainder(&run, [-5.0, 0.0], 2, Some([4.0, 1.0]), 100.0).unwrap();
        assert_eq!(w[1], run.waypoints[1]);
    }
}
