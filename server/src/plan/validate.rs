//! Input validation: everything the geometry code relies on is checked here, with the feature named.

use skimmer_proto::{Fleet, PlannerParams, Region, TrashMap};

use super::error::{PlanError, Problem};
use super::geometry::{
    P, clean_ring, convex_hull, first_meeting, in_ring, self_intersection, signed_area,
};

/// Bounding box `[x0, y0, x1, y1]` of a ring.
fn bbox(r: &[P]) -> [f64; 4] {
    r.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

fn in_box(p: P, b: &[f64; 4]) -> bool {
    p[0] >= b[0] && p[0] <= b[2] && p[1] >= b[1] && p[1] <= b[3]
}

/// Largest region (and map) area accepted [m²] (100 km²).
pub const MAX_AREA_M2: f64 = 100e6;

/// Most vertices of one ring (a polygon's outline or one hole), as sent (closing point included).
/// The planner's worst case, a jagged outline whose every vertex is a critical point of the
/// decomposition (`plan_scaling`'s `star`), takes about 0.2 s at 5 000 vertices and grows with
/// the square of the count; smooth outlines of 100 000 vertices plan in under a second.
pub const MAX_RING_VERTICES: usize = skimmer_proto::mission::MAX_RING_VERTICES;
/// Most vertices of one region: its outline and all its holes.
pub const MAX_REGION_VERTICES: usize = 5_000;
/// Most vertices of a whole map (every region, every hole): two worst-case regions, about 0.4 s.
pub const MAX_MAP_VERTICES: usize = 10_000;

/// Bounds on the input's size, checked before any geometry: they bound the planner's work
/// (docs/planner.md, "Bounded work").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// most vertices per ring
    pub ring_vertices: usize,
    /// most vertices per region (outline + holes)
    pub region_vertices: usize,
    /// most vertices per map
    pub map_vertices: usize,
}

impl Limits {
    /// The limits of `POST /plan`, `POST /missions` and `mothership plan`.
    pub const DEFAULT: Limits = Limits {
        ring_vertices: MAX_RING_VERTICES,
        region_vertices: MAX_REGION_VERTICES,
        map_vertices: MAX_MAP_VERTICES,
    };
    /// No limit (benchmarks that draw the curve past the limits).
    pub const NONE: Limits = Limits {
        ring_vertices: usize::MAX,
        region_vertices: usize::MAX,
        map_vertices: usize::MAX,
    };
}

impl Default for Limits {
    fn default() -> Self {
        Limits::DEFAULT
    }
}

fn within(at: &str, scope: &'static str, count: usize, limit: usize) -> Result<(), PlanError> {
    if count > limit {
        Err(PlanError::invalid(
            at,
            Problem::TooManyVertices {
                count,
                limit,
                scope,
            },
        ))
    } else {
        Ok(())
    }
}

/// A validated region: cleaned rings (no duplicate or closing points).
#[derive(Debug, Clone)]
pub struct CleanRegion {
    /// outer ring [m]
    pub outer: Vec<P>,
    /// holes [m]
    pub holes: Vec<Vec<P>>,
    /// area, holes excluded [m²]
    pub area_m2: f64,
    /// [kg/m²]
    pub density_kg_per_m2: f64,
}

/// Largest coordinate accepted [m] (a local frame of 100 000 km): beyond it areas and lengths
/// overflow to infinity (a map at ±1.8e308 was accepted with NaN totals; found by schemathesis).
pub const MAX_COORD_M: f64 = 1e8;

fn ring(at: &str, r: &[P]) -> Result<Vec<P>, PlanError> {
    if let Some(index) = r
        .iter()
        .position(|p| !p[0].is_finite() || !p[1].is_finite())
    {
        return Err(PlanError::invalid(at, Problem::NonFinite { index }));
    }
    if let Some(index) = r
        .iter()
        .position(|p| p[0].abs() > MAX_COORD_M || p[1].abs() > MAX_COORD_M)
    {
        return Err(PlanError::invalid(at, Problem::TooFar { index }));
    }
    let c = clean_ring(r);
    let mut distinct = c.clone();
    distinct.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    distinct.dedup();
    if distinct.len() < 3 {
        return Err(PlanError::invalid(
            at,
            Problem::TooFewPoints(distinct.len()),
        ));
    }
    if convex_hull(&c).len() < 3 {
        return Err(PlanError::invalid(at, Problem::ZeroArea));
    }
    if let Some((i, j)) = self_intersection(&c) {
        return Err(PlanError::invalid(at, Problem::SelfIntersecting(i, j)));
    }
    if signed_area(&c) == 0.0 {
        return Err(PlanError::invalid(at, Problem::ZeroArea));
    }
    Ok(c)
}

/// Validates the map within the default [`Limits`]; `label(i)` names region `i` in errors
/// (`regions[i]`, or a GeoJSON feature).
pub fn map(m: &TrashMap, label: &dyn Fn(usize) -> String) -> Result<Vec<CleanRegion>, PlanError> {
    map_with(m, label, &Limits::DEFAULT)
}

/// Validates the map within `limits`.
pub fn map_with(
    m: &TrashMap,
    label: &dyn Fn(usize) -> String,
    limits: &Limits,
) -> Result<Vec<CleanRegion>, PlanError> {
    // sizes first, before any work that grows with them
    check_sizes(m, label, limits)?;
    check_mothership(m.mothership)?;
    let mut out = Vec::with_capacity(m.regions.len());
    let mut total = 0.0;
    for (i, r) in m.regions.iter().enumerate() {
        let region = region(&label(i), r)?;
        total += region.area_m2;
        out.push(region);
    }
    if total > MAX_AREA_M2 {
        return Err(PlanError::invalid("regions", Problem::TooLarge(total)));
    }
    Ok(out)
}

/// Refuses a map past the vertex `limits` (per map, per ring, per region), from the counts alone.
fn check_sizes(
    m: &TrashMap,
    label: &dyn Fn(usize) -> String,
    limits: &Limits,
) -> Result<(), PlanError> {
    let sizes: Vec<usize> = m
        .regions
        .iter()
        .map(|r| r.polygon.len() + r.holes.iter().map(Vec::len).sum::<usize>())
        .collect();
    within(
        "regions",
        "map",
        sizes.iter().sum::<usize>(),
        limits.map_vertices,
    )?;
    for (i, r) in m.regions.iter().enumerate() {
        let at = label(i);
        within(&at, "ring", r.polygon.len(), limits.ring_vertices)?;
        for (k, h) in r.holes.iter().enumerate() {
            within(
                &format!("{at}.holes[{k}]"),
                "ring",
                h.len(),
                limits.ring_vertices,
            )?;
        }
        within(
            &at,
            "region (outline and holes)",
            sizes[i],
            limits.region_vertices,
        )?;
    }
    Ok(())
}

/// Refuses a mothership position [m] that is not finite or beyond [`MAX_COORD_M`].
fn check_mothership(mothership: P) -> Result<(), PlanError> {
    if !mothership.iter().all(|v| v.is_finite()) {
        return Err(PlanError::invalid(
            "mothership",
            Problem::NonFinite { index: 0 },
        ));
    }
    if mothership.iter().any(|v| v.abs() > MAX_COORD_M) {
        return Err(PlanError::invalid(
            "mothership",
            Problem::TooFar { index: 0 },
        ));
    }
    Ok(())
}

/// Validates one region named `at`: its density, each ring, its area, and that its holes lie
/// inside the outline, apart, and not in one another.
fn region(at: &str, r: &Region) -> Result<CleanRegion, PlanError> {
    if !(r.density_kg_per_m2 >= 0.0 && r.density_kg_per_m2.is_finite()) {
        return Err(PlanError::invalid(
            at,
            Problem::BadDensity(r.density_kg_per_m2),
        ));
    }
    let outer = ring(at, &r.polygon)?;
    let outer_area = signed_area(&outer).abs();
    if outer_area > MAX_AREA_M2 {
        return Err(PlanError::invalid(at, Problem::TooLarge(outer_area)));
    }
    let mut holes: Vec<Vec<P>> = Vec::with_capacity(r.holes.len());
    let mut area = outer_area;
    for (k, h) in r.holes.iter().enumerate() {
        let h = ring(&format!("{at}.holes[{k}]"), h)?;
        area -= signed_area(&h).abs();
        holes.push(h);
    }
    check_holes(at, &outer, &holes)?;
    Ok(CleanRegion {
        outer,
        holes,
        area_m2: area,
        density_kg_per_m2: r.density_kg_per_m2,
    })
}

/// Refuses holes (validated rings) that meet the outline or one another, lie outside the
/// outline, or lie inside another hole; `at` names the region.
fn check_holes(at: &str, outer: &[P], holes: &[Vec<P>]) -> Result<(), PlanError> {
    let ring_at = |q: usize| {
        if q == 0 {
            at.to_string()
        } else {
            format!("{at}.holes[{}]", q - 1)
        }
    };
    // one sweep over every ring of the region finds any two that meet: O(n log n)
    if !holes.is_empty() {
        let rings: Vec<&[P]> = std::iter::once(outer)
            .chain(holes.iter().map(Vec::as_slice))
            .collect();
        if let Some(((qa, _), (qb, _))) = first_meeting(&rings) {
            return Err(PlanError::invalid(
                ring_at(qb),
                Problem::Crosses(ring_at(qa)),
            ));
        }
    }
    // no two rings meet: containment is decided by one point of each
    let boxes: Vec<[f64; 4]> = holes.iter().map(|h| bbox(h)).collect();
    for (k, h) in holes.iter().enumerate() {
        if !in_ring(h[0], outer) {
            return Err(PlanError::invalid(ring_at(k + 1), Problem::HoleOutside));
        }
        for (q, other) in holes[..k].iter().enumerate() {
            if in_box(h[0], &boxes[q]) && in_ring(h[0], other) {
                return Err(PlanError::invalid(
                    ring_at(k + 1),
                    Problem::Nested(ring_at(q + 1)),
                ));
            }
            if in_box(other[0], &boxes[k]) && in_ring(other[0], h) {
                return Err(PlanError::invalid(
                    ring_at(q + 1),
                    Problem::Nested(ring_at(k + 1)),
                ));
            }
        }
    }
    Ok(())
}

fn positive(at: &str, field: &'static str, value: f64) -> Result<(), PlanError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(PlanError::invalid(
            at,
            Problem::NotPositive { field, value },
        ))
    }
}

/// Validates the fleet: at least one robot, unique ids, positive finite quantities.
pub fn fleet(f: &Fleet) -> Result<(), PlanError> {
    if f.robots.is_empty() {
        return Err(PlanError::invalid(
            "fleet.robots",
            Problem::Other("no robots".into()),
        ));
    }
    for (i, r) in f.robots.iter().enumerate() {
        let at = format!("fleet.robots[{i}]");
        if f.robots[..i].iter().any(|o| o.id == r.id) {
            return Err(PlanError::invalid(
                at,
                Problem::Other(format!("duplicate id {:?}", r.id)),
            ));
        }
        positive(&at, "capacity_kg", r.capacity_kg)?;
        positive(&at, "intake_width_m", r.intake_width_m)?;
        positive(&at, "v_d", r.v_d)?;
    }
    Ok(())
}

/// Validates the time-model parameters: `0 < l_min_m ≤ l_max_m`, finite.
pub fn params(p: &PlannerParams) -> Result<(), PlanError> {
    positive("params", "l_min_m", p.l_min_m)?;
    positive("params", "l_max_m", p.l_max_m)?;
    if p.l_min_m > p.l_max_m {
        return Err(PlanError::invalid(
            "params",
            Problem::Other(format!(
                "l_min_m {} exceeds l_max_m {}",
                p.l_min_m, p.l_max_m
            )),
        ));
    }
    let margin = |field: &'static str, v: f64| {
        if v.is_finite() && (0.0..=1000.0).contains(&v) {
            Ok(())
        } else {
            Err(PlanError::invalid(
                "params",
                Problem::Other(format!("{field} must be in [0, 1000] m, got {v}")),
            ))
        }
    };
    margin("lane_overlap_m", p.lane_overlap_m)?;
    margin("lane_extension_m", p.lane_extension_m())?;
    if p.berths.is_some_and(|b| b > 64) {
        return Err(PlanError::invalid(
            "params",
            Problem::Other("berths must be 0 to 64".into()),
        ));
    }
    if !(p.unload_time_s.is_finite() && (0.0..=3600.0).contains(&p.unload_time_s)) {
        return Err(PlanError::invalid(
            "params",
            Problem::Other(format!(
                "unload_time_s must be in [0, 3600] s, got {}",
                p.unload_time_s
            )),
        ));
    }
    Ok(())
}

/// The lanes' spacing [m] for swath `w` and `p`'s overlap: refused unless the overlap is below
/// half the swath (more would sweep most of the water twice).
pub fn lane_spacing(p: &PlannerParams, w: f64) -> Result<f64, PlanError> {
    if p.lane_overlap_m < 0.5 * w {
        Ok(w - p.lane_overlap_m)
    } else {
        Err(PlanError::invalid(
            "params",
            Problem::Other(format!(
                "lane_overlap_m {} must be below half the narrowest intake ({w} m)",
                p.lane_overlap_m
            )),
        ))
    }
}
