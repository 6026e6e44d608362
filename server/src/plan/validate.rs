//! Input validation: everything the geometry code relies on is checked here, with the feature named.

use skimmer_proto::{Fleet, PlannerParams, TrashMap};

use super::error::{PlanError, Problem};
use super::geometry::{
    P, clean_ring, convex_hull, in_ring, rings_meet, self_intersection, signed_area,
};

/// Largest region (and map) area accepted [m²] (100 km²).
pub const MAX_AREA_M2: f64 = 100e6;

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

/// Validates the map; `label(i)` names region `i` in errors (`regions[i]`, or a GeoJSON feature).
pub fn map(m: &TrashMap, label: &dyn Fn(usize) -> String) -> Result<Vec<CleanRegion>, PlanError> {
    if !m.mothership.iter().all(|v| v.is_finite()) {
        return Err(PlanError::invalid(
            "mothership",
            Problem::NonFinite { index: 0 },
        ));
    }
    if m.mothership.iter().any(|v| v.abs() > MAX_COORD_M) {
        return Err(PlanError::invalid(
            "mothership",
            Problem::TooFar { index: 0 },
        ));
    }
    let mut out = Vec::with_capacity(m.regions.len());
    let mut total = 0.0;
    for (i, r) in m.regions.iter().enumerate() {
        let at = label(i);
        if !(r.density_kg_per_m2 >= 0.0 && r.density_kg_per_m2.is_finite()) {
            return Err(PlanError::invalid(
                at,
                Problem::BadDensity(r.density_kg_per_m2),
            ));
        }
        let outer = ring(&at, &r.polygon)?;
        let outer_area = signed_area(&outer).abs();
        if outer_area > MAX_AREA_M2 {
            return Err(PlanError::invalid(at, Problem::TooLarge(outer_area)));
        }
        let mut holes: Vec<Vec<P>> = Vec::with_capacity(r.holes.len());
        let mut area = outer_area;
        for (k, h) in r.holes.iter().enumerate() {
            let hat = format!("{at}.holes[{k}]");
            let h = ring(&hat, h)?;
            if rings_meet(&outer, &h) {
                return Err(PlanError::invalid(hat, Problem::Crosses(at.clone())));
            }
            if !in_ring(h[0], &outer) {
                return Err(PlanError::invalid(hat, Problem::HoleOutside));
            }
            for (q, other) in holes.iter().enumerate() {
                let oat = format!("{at}.holes[{q}]");
                if rings_meet(other, &h) {
                    return Err(PlanError::invalid(hat, Problem::Crosses(oat)));
                }
                if in_ring(h[0], other) {
                    return Err(PlanError::invalid(hat, Problem::Nested(oat)));
                }
                if in_ring(other[0], &h) {
                    return Err(PlanError::invalid(oat, Problem::Nested(hat)));
                }
            }
            area -= signed_area(&h).abs();
            holes.push(h);
        }
        total += area;
        out.push(CleanRegion {
            outer,
            holes,
            area_m2: area,
            density_kg_per_m2: r.density_kg_per_m2,
        });
    }
    if total > MAX_AREA_M2 {
        return Err(PlanError::invalid("regions", Problem::TooLarge(total)));
    }
    Ok(out)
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
    Ok(())
}
