//! The mission report: what the world says the robots did for a mission — trash, coverage,
//! overlap, distance, time and energy — and its GeoJSON export for QGIS and the like.

use serde::Serialize;
use serde_json::{Value, json};
use skimmer_proto::{PlanRequest, TrashMap};

use super::traffic::SeparationFigures;
use super::{Figures, MissionWorld, Tally};
use crate::ids::MissionId;
use crate::plan::geojson::Enu;
use crate::store::TrackRow;

/// What one robot did for the mission.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RobotReport {
    /// robot id
    pub robot_id: String,
    /// its figures
    #[serde(flatten)]
    pub tally: Tally,
}

/// A mission's report, measured in the world from the robots' state streams (sim time).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MissionReport {
    /// mission id
    pub mission_id: MissionId,
    /// trash on the map at the start, as the world's raster holds it [kg]
    pub initial_kg: f64,
    /// taken by the intakes: on board + unloaded [kg]
    pub collected_kg: f64,
    /// still floating (the cells summed) [kg]
    pub remaining_kg: f64,
    /// in hoppers [kg]
    pub on_board_kg: f64,
    /// unloaded at the mothership [kg]
    pub unloaded_kg: f64,
    /// initial − (remaining + on board + unloaded): zero to rounding [kg]
    pub conservation_error_kg: f64,
    /// the plan's figure [kg]
    pub planned_trash_kg: f64,
    /// collected / initial, in [0, 1] (the mission's `covered_fraction`)
    pub covered_fraction: f64,
    /// trash cells an intake passed over / trash cells, in [0, 1]
    pub covered_area_fraction: f64,
    /// planned overlap of adjacent lanes' swaths [m]
    pub planned_overlap_m: f64,
    /// the area the plan sweeps twice, as a fraction of the swept area: overlap / lane spacing
    pub planned_overlap_fraction: f64,
    /// of the swept trash cells, those more than one lane pass swept
    pub achieved_overlap_fraction: f64,
    /// raster cell side [m]
    pub cell_m: f64,
    /// cells that held trash at the start
    pub trash_cells: usize,
    /// cells with trash left
    pub unswept_cells: usize,
    /// per robot, in id order
    pub robots: Vec<RobotReport>,
    /// summed over the robots (`sim_time_s`: the longest robot's, the mission's duration as flown)
    pub total: Tally,
    /// how close its robots' hulls came to any robot's, measured from the state streams
    pub separation: SeparationReport,
}

/// How close a mission's robots came to other robots (`world::traffic`).
#[derive(Debug, Clone, Copy, Serialize, utoipa::ToSchema)]
pub struct SeparationReport {
    /// the distance between hulls below which an approach is a near miss [m]
    pub safety_distance_m: f64,
    /// the figures: pairs of which one robot or both flew this mission's runs
    #[serde(flatten)]
    pub figures: SeparationFigures,
}

impl MissionReport {
    /// The report of mission `id` (asked with `request`, planned at `planned_kg`) from its
    /// world `m`, figures `f`, robots' `tallies` and `separation`.
    pub fn build(
        id: MissionId,
        request: &PlanRequest,
        planned_kg: f64,
        m: &MissionWorld,
        f: &Figures,
        tallies: &std::collections::BTreeMap<String, Tally>,
        separation: SeparationReport,
    ) -> MissionReport {
        let remaining_kg = m.field.remaining_kg();
        let robots: Vec<RobotReport> = tallies
            .iter()
            .map(|(id, t)| RobotReport {
                robot_id: id.clone(),
                tally: *t,
            })
            .collect();
        let total = robots.iter().fold(Tally::default(), |a, r| Tally {
            distance_m: a.distance_m + r.tally.distance_m,
            sim_time_s: a.sim_time_s.max(r.tally.sim_time_s),
            energy_j: a.energy_j + r.tally.energy_j,
            collected_kg: a.collected_kg + r.tally.collected_kg,
        });
        let swath = crate::plan::swath_m(&request.fleet);
        let overlap = request.params.lane_overlap_m;
        MissionReport {
            mission_id: id,
            initial_kg: f.initial_kg,
            collected_kg: f.collected_kg(),
            remaining_kg,
            on_board_kg: f.on_board_kg,
            unloaded_kg: f.unloaded_kg,
            conservation_error_kg: f.initial_kg - (remaining_kg + f.on_board_kg + f.unloaded_kg),
            planned_trash_kg: planned_kg,
            covered_fraction: f.covered_fraction(),
            covered_area_fraction: f.swept_area_fraction,
            planned_overlap_m: overlap,
            planned_overlap_fraction: if swath > overlap {
                overlap / (swath - overlap)
            } else {
                0.0
            },
            achieved_overlap_fraction: m.field.overlap_fraction(),
            cell_m: m.field.cell_m,
            trash_cells: m.field.trash_cells,
            unswept_cells: m.field.mass_kg.iter().filter(|&&v| v > 0.0).count(),
            robots,
            total,
            separation,
        }
    }
}

/// Mission `id`'s report as a GeoJSON FeatureCollection: the trash left (each row's run of cells
/// with trash as one rectangle, `kg` and `cells` in its properties) and each robot's track as a
/// LineString, in WGS 84 for a map that came as GeoJSON (`map.geo_origin`), else in the local
/// frame (metres east and north; the collection says `"frame": "local"`).
pub fn geojson(id: MissionId, map: &TrashMap, m: &MissionWorld, tracks: &[TrackRow]) -> Value {
    let enu = map.geo_origin.map(|[lon, lat]| Enu::new(lon, lat));
    let pt = |x: f64, y: f64| -> Value {
        match &enu {
            Some(e) => {
                let [lon, lat] = e.unproject(x, y);
                json!([round(lon, 1e8), round(lat, 1e8)])
            }
            None => json!([round(x, 1e3), round(y, 1e3)]),
        }
    };
    let f = &m.field;
    let mut features = Vec::new();
    for iy in 0..f.ny {
        let mut ix = 0;
        while ix < f.nx {
            if f.mass_kg[iy * f.nx + ix] <= 0.0 {
                ix += 1;
                continue;
            }
            let start = ix;
            let mut kg = 0.0;
            while ix < f.nx && f.mass_kg[iy * f.nx + ix] > 0.0 {
                kg += f.mass_kg[iy * f.nx + ix];
                ix += 1;
            }
            let x0 = f.origin[0] + start as f64 * f.cell_m;
            let x1 = f.origin[0] + ix as f64 * f.cell_m;
            let y0 = f.origin[1] + iy as f64 * f.cell_m;
            let y1 = y0 + f.cell_m;
            features.push(json!({
                "type": "Feature",
                "properties": {"kind": "trash_left", "kg": round(kg, 1e6), "cells": ix - start},
                "geometry": {"type": "Polygon", "coordinates": [[
                    pt(x0, y0), pt(x1, y0), pt(x1, y1), pt(x0, y1), pt(x0, y0)
                ]]},
            }));
        }
    }
    let mut robots: Vec<&str> = tracks.iter().map(|t| t.robot_id.as_str()).collect();
    robots.sort_unstable();
    robots.dedup();
    for r in robots {
        let line: Vec<Value> = tracks
            .iter()
            .filter(|t| t.robot_id == r)
            .map(|t| pt(t.x, t.y))
            .collect();
        if line.len() >= 2 {
            features.push(json!({
                "type": "Feature",
                "properties": {"kind": "track", "robot_id": r},
                "geometry": {"type": "LineString", "coordinates": line},
            }));
        }
    }
    let mut fc = json!({
        "type": "FeatureCollection",
        "mission_id": id,
        "features": features,
    });
    if enu.is_none() {
        fc["frame"] = json!("local");
    }
    fc
}

fn round(v: f64, k: f64) -> f64 {
    (v * k).round() / k
}
