//! The coverage planner: from a trash map and a fleet to capacity-split boustrophedon runs.
//!
//! Pipeline: [`validate`] the input; per region pick the lane direction of minimum width and
//! [`decompose`] it into monotone, hole-free cells; per cell pick its own lane direction and lay
//! its [`lanes`]; chain all cells into one sweep tour and cut it into runs of equal mass ≤ capacity
//! ([`split`]); time each run with eq 21 ([`timing`]); [`assign`] runs to robots for the smallest
//! makespan. No I/O here except in [`load`], [`geojson`] and [`plot`].

pub mod assign;
pub mod decompose;
pub mod dock;
pub mod error;
pub mod geojson;
pub mod geometry;
pub mod lanes;
pub mod load;
pub mod plot;
pub mod scenes;
pub mod split;
pub mod timing;
pub mod validate;

use skimmer_proto::{
    Fleet, Plan, PlanRequest, PlanTotals, PlannerParams, RobotPlan, Run, TrashMap,
};

pub use error::{PlanError, Problem};
use geometry::{dist, extent_y, hull_widths};
use split::{Piece, SweepCell};

/// Limit on the number of lanes of one plan.
pub const MAX_LANES: u64 = 1_000_000;
/// Limit on the number of runs of one plan (trash ÷ the smallest hold): a hold of 1 mg on a
/// 40 kg map would need 4·10⁷ runs and exhaust the memory (found by fuzz_props).
pub const MAX_RUNS: u64 = 10_000;

/// A plan with the figures that explain it.
#[derive(Debug, Clone)]
pub struct Planned {
    /// the plan
    pub plan: Plan,
    /// makespan of greedy longest-first on the same runs [s]
    pub greedy_makespan_s: f64,
    /// makespan of the baseline: fewest runs (⌈M/C⌉) assigned greedy longest-first [s]
    pub baseline_makespan_s: f64,
}

/// Plans a request (regions named `regions[i]` in errors).
pub fn plan(req: &PlanRequest) -> Result<Plan, PlanError> {
    plan_detailed(req, &|i| format!("regions[{i}]")).map(|p| p.plan)
}

/// Plans `map` for `fleet` with the given parameters.
pub fn plan_map(map: &TrashMap, fleet: &Fleet, params: PlannerParams) -> Result<Plan, PlanError> {
    plan(&PlanRequest {
        map: map.clone(),
        fleet: fleet.clone(),
        params,
    })
}

/// Lane direction of a region [rad]: along the hull edge of minimum width (fewest lanes).
fn region_direction(outer: &[geometry::P]) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for (phi, width) in hull_widths(outer) {
        if width < best.0 - 1e-9 {
            best = (width, phi);
        }
    }
    best.1
}

struct Draft {
    pieces: Vec<Piece>,
    waypoints: Vec<[f64; 2]>,
    lanes: Vec<usize>,
    length_m: f64,
    unit_time_s: f64, // time at v_d = 1 m/s [s·m/s]
}

fn drafts(tour: &[Piece], n: usize, ms: [f64; 2], p: &PlannerParams) -> Vec<Draft> {
    split::split(tour, n, p.lane_extension_m())
        .into_iter()
        .map(|pieces| {
            let mut waypoints = Vec::with_capacity(2 * pieces.len() + 2);
            let mut lanes = Vec::with_capacity(pieces.len());
            waypoints.push(ms);
            for pc in &pieces {
                lanes.push(waypoints.len());
                waypoints.push(pc.a);
                waypoints.push(pc.b);
            }
            waypoints.push(ms);
            let length_m = waypoints.windows(2).map(|w| dist(w[0], w[1])).sum();
            let unit_time_s = timing::path_time_s(&waypoints, 1.0, p);
            Draft {
                pieces,
                waypoints,
                lanes,
                length_m,
                unit_time_s,
            }
        })
        .collect()
}

/// The lane spacing of a plan for `fleet`: its narrowest intake [m] (infinite for no robot, which
/// validation refuses). One lane layout serves every robot.
pub fn swath_m(fleet: &skimmer_proto::Fleet) -> f64 {
    fleet
        .robots
        .iter()
        .map(|r| r.intake_width_m)
        .fold(f64::INFINITY, f64::min)
}

/// Plans a request within the default [`validate::Limits`]; `label(i)` names region `i` in errors.
pub fn plan_detailed(
    req: &PlanRequest,
    label: &dyn Fn(usize) -> String,
) -> Result<Planned, PlanError> {
    plan_with(req, label, &validate::Limits::DEFAULT)
}

/// Plans a request within `limits`.
pub fn plan_with(
    req: &PlanRequest,
    label: &dyn Fn(usize) -> String,
    limits: &validate::Limits,
) -> Result<Planned, PlanError> {
    let regions = validate::map_with(&req.map, label, limits)?;
    validate::fleet(&req.fleet)?;
    validate::params(&req.params)?;
    let robots = &req.fleet.robots;
    // one lane layout serves every robot: the narrowest swath (less the overlap) and the
    // smallest hold
    let w = validate::lane_spacing(&req.params, swath_m(&req.fleet))?;
    let extension_m = req.params.lane_extension_m();
    let cap = robots
        .iter()
        .map(|r| r.capacity_kg)
        .fold(f64::INFINITY, f64::min);
    let speeds: Vec<f64> = robots.iter().map(|r| r.v_d).collect();

    let layout = lay_out_cells(&regions, w)?;
    let min_runs = (layout.trash_kg / cap).ceil();
    if min_runs > MAX_RUNS as f64 {
        return Err(PlanError::TooManyRuns {
            runs: min_runs,
            limit: MAX_RUNS,
            capacity_kg: cap,
        });
    }
    let (sweep_cells, uncovered_m2) = sweep_cells(&regions, &layout.cells, w, extension_m);
    let ms = req.map.mothership;
    let tour = split::tour(&sweep_cells, ms);
    let (best, baseline_makespan_s) = best_split(&tour, ms, cap, &speeds, &req.params);

    let totals = PlanTotals {
        area_m2: layout.area_m2,
        trash_kg: layout.trash_kg,
        covered_fraction: if layout.area_m2 > 0.0 {
            (1.0 - uncovered_m2 / layout.area_m2).clamp(0.0, 1.0)
        } else {
            1.0
        },
        lane_overlap_m: req.params.lane_overlap_m,
        lane_extension_m: extension_m,
        ..PlanTotals::default()
    };
    let (mut robot_plans, mut totals, greedy_makespan_s) =
        robot_plans(best, robots, &speeds, totals);
    let berths = req.params.berths.unwrap_or(PlannerParams::DEFAULT_BERTHS) as usize;
    // the dock's ways in and out at the slowest robot's speed (the plan is an estimate)
    let slowest_mps = speeds.iter().copied().fold(f64::INFINITY, f64::min);
    let berthing = dock::Berthing::at(req.params.unload_time_s, slowest_mps, &req.params);
    (totals.makespan_s, totals.dock_wait_s) = dock::schedule(&mut robot_plans, berths, berthing);
    check_finite(&totals)?;
    Ok(Planned {
        plan: Plan {
            robots: robot_plans,
            totals,
        },
        greedy_makespan_s,
        baseline_makespan_s,
    })
}

/// The cells of every region with trash and their lane directions, with the swept totals.
struct Layout {
    /// (region index, cell, lane direction [rad]) in region order
    cells: Vec<(usize, decompose::Cell, f64)>,
    /// area with trash [m²]
    area_m2: f64,
    /// trash on it [kg]
    trash_kg: f64,
}

/// Decomposes every region with trash into cells and picks each cell's lane direction at swath
/// `w` [m]; refuses the plan as soon as the lanes counted so far pass [`MAX_LANES`] (before any
/// lane is laid).
fn lay_out_cells(regions: &[validate::CleanRegion], w: f64) -> Result<Layout, PlanError> {
    let mut cells = Vec::new(); // (region, ring, area, phi)
    let mut lane_total: u64 = 0;
    let mut area_m2 = 0.0;
    let mut trash_kg = 0.0;
    for (ri, r) in regions.iter().enumerate() {
        if r.density_kg_per_m2 <= 0.0 {
            continue; // nothing to collect: not swept, not counted as trash area
        }
        area_m2 += r.area_m2;
        trash_kg += r.area_m2 * r.density_kg_per_m2;
        let phi_r = region_direction(&r.outer);
        for c in decompose::decompose(&r.outer, &r.holes, phi_r) {
            let phi = lanes::cell_direction(&c.ring, phi_r, w);
            let (lo, hi) = extent_y(&c.ring, phi);
            lane_total += lanes::lane_count(hi - lo, w) as u64;
            if lane_total > MAX_LANES {
                return Err(PlanError::TooManyLanes {
                    lanes: lane_total,
                    limit: MAX_LANES,
                    intake_width_m: w,
                });
            }
            cells.push((ri, c, phi));
        }
    }
    Ok(Layout {
        cells,
        area_m2,
        trash_kg,
    })
}

/// Lays the lanes of every cell at spacing `w` [m], each run on `extension_m` past both its ends,
/// and spreads the cell's trash over them in proportion to their lengths (evenly if all are
/// points). Returns the cells and the area the hole trimming left farther than `w/2` from every
/// lane [m²].
fn sweep_cells(
    regions: &[validate::CleanRegion],
    cells: &[(usize, decompose::Cell, f64)],
    w: f64,
    extension_m: f64,
) -> (Vec<SweepCell>, f64) {
    let mut unswept = Vec::new();
    let sweep_cells: Vec<SweepCell> = cells
        .iter()
        .map(|(ri, c, phi)| {
            let reg = &regions[*ri];
            let holes: Vec<&[geometry::P]> = reg.holes.iter().map(|h| h.as_slice()).collect();
            let mut cl = lanes::cell_lanes(&c.ring, *phi, w, &holes);
            unswept.append(&mut cl.unswept);
            let (ux, uy) = (phi.cos(), phi.sin());
            for l in &mut cl.lanes {
                // along the lane's own direction (its ends may be in either order)
                let s = if (l[1][0] - l[0][0]) * ux + (l[1][1] - l[0][1]) * uy >= 0.0 {
                    extension_m
                } else {
                    -extension_m
                };
                l[0] = [l[0][0] - s * ux, l[0][1] - s * uy];
                l[1] = [l[1][0] + s * ux, l[1][1] + s * uy];
            }
            let lens: Vec<f64> = cl.lanes.iter().map(|l| dist(l[0], l[1])).collect();
            let total_len: f64 = lens.iter().sum();
            let mass = c.area_m2 * reg.density_kg_per_m2;
            let lane_mass_kg = lens
                .iter()
                .map(|&l| {
                    if total_len > 0.0 {
                        mass * l / total_len
                    } else {
                        mass / lens.len() as f64
                    }
                })
                .collect();
            SweepCell {
                region: *ri,
                lanes: cl.lanes,
                lane_mass_kg,
            }
        })
        .collect();
    let all_lanes: Vec<[geometry::P; 2]> = sweep_cells
        .iter()
        .flat_map(|c| c.lanes.iter().copied())
        .collect();
    (sweep_cells, lanes::unswept_m2(&unswept, &all_lanes, w))
}

/// The chosen split of the tour: its makespan [s], its runs and their assignment.
type Best = Option<(f64, Vec<Draft>, assign::Assignment)>;

/// Picks the run count: from the fewest that fit (⌈M/C⌉, `cap` the smallest hold [kg]) up to one
/// more run per robot, keeps the shortest makespan (more, smaller runs only when they let idle
/// robots help). Returns it (`None` for a tour without trash) and the baseline's makespan [s]:
/// the fewest runs assigned greedy longest-first.
fn best_split(
    tour: &[Piece],
    ms: [f64; 2],
    cap: f64,
    speeds: &[f64],
    params: &PlannerParams,
) -> (Best, f64) {
    let tour_mass: f64 = tour.iter().map(|p| p.mass_kg).sum();
    let mut best: Best = None;
    let mut baseline_makespan_s = 0.0;
    if tour_mass > 0.0 {
        let n_cap = ((tour_mass / (cap * (1.0 - 1e-9))).ceil() as usize).max(1);
        for n in n_cap..=n_cap + speeds.len() {
            let ds = drafts(tour, n, ms, params);
            let times: Vec<f64> = ds.iter().map(|d| d.unit_time_s).collect();
            if n == n_cap {
                baseline_makespan_s = assign::greedy_lpt(&times, speeds).makespan_s();
            }
            let a = assign::assign(&times, speeds);
            let m = a.makespan_s();
            if best.as_ref().is_none_or(|b| m < b.0 * (1.0 - 1e-9)) {
                best = Some((m, ds, a));
            }
        }
    }
    (best, baseline_makespan_s)
}

/// Turns the chosen runs into each robot's plan (runs back to back, in tour order) and adds them
/// up into `totals`. Returns the plans, the totals and the makespan of greedy longest-first on the
/// same runs [s] (0 without runs).
fn robot_plans(
    best: Best,
    robots: &[skimmer_proto::RobotSpec],
    speeds: &[f64],
    mut totals: PlanTotals,
) -> (Vec<RobotPlan>, PlanTotals, f64) {
    let mut robot_plans: Vec<RobotPlan> = robots
        .iter()
        .map(|r| RobotPlan {
            robot_id: r.id.clone(),
            ..RobotPlan::default()
        })
        .collect();
    let mut greedy_makespan_s = 0.0;
    if let Some((_, ds, a)) = best {
        let times: Vec<f64> = ds.iter().map(|d| d.unit_time_s).collect();
        greedy_makespan_s = assign::greedy_lpt(&times, speeds).makespan_s();
        for (j, d) in ds.into_iter().enumerate() {
            let i = a.robot_of[j];
            let rp = &mut robot_plans[i];
            let mut regs: Vec<usize> = d.pieces.iter().map(|p| p.region).collect();
            regs.sort_unstable();
            regs.dedup();
            let est_time_s = d.unit_time_s / robots[i].v_d;
            let run = Run {
                robot_id: robots[i].id.clone(),
                regions: regs,
                sweep_start: 1,
                sweep_end: d.waypoints.len().saturating_sub(2),
                lane_count: d.lanes.len(),
                lanes: d.lanes,
                waypoints: d.waypoints,
                trash_kg: d.pieces.iter().map(|p| p.mass_kg).sum(),
                length_m: d.length_m,
                est_time_s,
                start_s: rp.time_s,
            };
            rp.time_s += est_time_s;
            rp.length_m += run.length_m;
            totals.planned_trash_kg += run.trash_kg;
            totals.run_count += 1;
            totals.lane_count += run.lane_count;
            totals.total_length_m += run.length_m;
            rp.runs.push(run);
        }
    }
    (robot_plans, totals, greedy_makespan_s)
}

/// Refuses a plan with an infinite figure: extreme but finite inputs (a look-ahead of 1e308 m,
/// say) can overflow the time model, and such a plan would be served as JSON null (found by
/// fuzz_props).
fn check_finite(totals: &PlanTotals) -> Result<(), PlanError> {
    let figures = [
        totals.area_m2,
        totals.trash_kg,
        totals.planned_trash_kg,
        totals.total_length_m,
        totals.makespan_s,
    ];
    if figures.iter().any(|v| !v.is_finite()) {
        return Err(PlanError::invalid(
            "params",
            Problem::Other(format!(
                "the plan's figures overflow (area, trash, length, makespan: {figures:?}); use realistic values"
            )),
        ));
    }
    Ok(())
}
