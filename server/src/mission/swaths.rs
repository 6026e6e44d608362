//! Keeping robots' sweeps apart. A sweeping robot is restricted in its ability to manoeuvre (it
//! only slows down, never leaves its lane: `sim-worker`'s avoidance), so two robots sweeping
//! neighbouring strips of one region at once meet on adjacent lanes, a lane width apart, and no
//! reactive layer can part them without leaving water unswept. The dispatcher keeps them apart
//! instead, as a time-windowed reservation in the manner of Open-RMF's traffic schedule: a queued
//! run whose sweep lanes come within [`SWEEP_CLEARANCE_M`] of lanes another robot has still to
//! sweep for the same mission is not started; the robot takes another run, or waits for a later
//! round (every run's end asks one). Transits are left to the robots' avoidance, which keeps
//! clear of sweepers. Two missions over the same water do not hold each other's runs: reserved
//! across missions, `faults.rs`'s crash test (twenty missions on one 16 m × 8 m region) ended a
//! mission with 98.4 % of its planned trash, below its 99 % (cause not traced).
//!
//! Limits: the plan's makespan does not count these waits; a reservation lasts to the last sweep
//! lane of the run in flight, so a robot whose neighbour's strip is long may wait that long.

use skimmer_proto::traffic::{DEFAULT_SAFETY_DISTANCE_M, HULL_RADIUS_M};

use super::model::RunRecord;
use crate::plan::geometry::seg_seg_dist;

/// Two runs' sweep lanes closer than this are not swept at once [m]: two hull radii (any
/// headings, in the turns at the lanes' ends) and the safety distance, plus 1 m for the path
/// follower's cross-track error.
pub const SWEEP_CLEARANCE_M: f64 = 2.0 * HULL_RADIUS_M + DEFAULT_SAFETY_DISTANCE_M + 1.0;

/// The sweep lanes of a run (the segments with trash on them), from one of its waypoints on.
#[derive(Debug, Clone, PartialEq)]
pub struct Swath {
    segments: Vec<[[f64; 2]; 2]>,
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Swath {
    /// `run`'s sweep segments from waypoint `from` on (segment `i` runs from waypoint `i` to
    /// `i + 1`); none: nothing left to sweep.
    pub fn of(run: &RunRecord, from: u32) -> Option<Swath> {
        let mut s = Swath {
            segments: Vec::new(),
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
        };
        for (i, w) in run.waypoints.windows(2).enumerate().skip(from as usize) {
            if run.densities.get(i).is_some_and(|d| *d > 0.0) {
                s.segments.push([w[0], w[1]]);
                for p in w {
                    s.lo = [s.lo[0].min(p[0]), s.lo[1].min(p[1])];
                    s.hi = [s.hi[0].max(p[0]), s.hi[1].max(p[1])];
                }
            }
        }
        (!s.segments.is_empty()).then_some(s)
    }

    /// Whether a lane of `self` comes within `d_m` of a lane of `other`.
    pub fn near(&self, other: &Swath, d_m: f64) -> bool {
        let apart =
            (0..2).any(|k| self.lo[k] - other.hi[k] >= d_m || other.lo[k] - self.hi[k] >= d_m);
        !apart
            && self.segments.iter().any(|a| {
                other
                    .segments
                    .iter()
                    .any(|b| seg_seg_dist(a[0], a[1], b[0], b[1]) < d_m)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ids::{MissionId, RunId};
    use crate::mission::model::RunStatus;

    /// A run from the mothership to a strip of two lanes at `x` and `x + 2` (y 10..50) and back.
    fn strip(x: f64) -> RunRecord {
        RunRecord {
            id: RunId(1),
            mission_id: MissionId(1),
            planned_robot: "r1".into(),
            index: 0,
            parent_run: None,
            waypoints: vec![
                [0.0, 0.0],
                [x, 10.0],
                [x, 50.0],
                [x + 2.0, 50.0],
                [x + 2.0, 10.0],
                [0.0, 0.0],
            ],
            densities: vec![0.0, 0.1, 0.1, 0.1, 0.0],
            status: RunStatus::Queued,
            flown_by: None,
            last_waypoint: 0,
            trash_kg: 0.0,
            start_trash_kg: 0.0,
        }
    }

    #[test]
    fn neighbouring_strips_are_near_and_strips_a_clearance_apart_are_not() {
        let a = Swath::of(&strip(100.0), 0).unwrap();
        // the next strip, 2 m over: near
        assert!(a.near(&Swath::of(&strip(104.0), 0).unwrap(), SWEEP_CLEARANCE_M));
        // its lanes 11.4 m from a's: clear (the transits to both cross, but are not lanes)
        let far = Swath::of(&strip(102.0 + SWEEP_CLEARANCE_M + 0.1), 0).unwrap();
        assert!(!a.near(&far, SWEEP_CLEARANCE_M));
        assert!(!far.near(&a, SWEEP_CLEARANCE_M));
    }

    #[test]
    fn only_the_lanes_still_to_sweep_are_reserved() {
        let run = strip(100.0);
        // past the first lane (waypoint 3 reached): the second lane, at x = 102, is left
        let rest = Swath::of(&run, 3).unwrap();
        assert_eq!(rest.segments, [[[102.0, 50.0], [102.0, 10.0]]]);
        // a strip whose nearer lane is 8 m west of the first (done) lane, 10 m from the second
        let west = Swath::of(&strip(90.0), 0).unwrap();
        assert!(Swath::of(&run, 0).unwrap().near(&west, SWEEP_CLEARANCE_M));
        assert!(!rest.near(&west, SWEEP_CLEARANCE_M));
        // on its way home: nothing to reserve
        assert_eq!(Swath::of(&run, 4), None);
    }
}
