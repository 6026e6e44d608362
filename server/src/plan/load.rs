//! Reading map and fleet files: the local JSON form or GeoJSON, told apart by a top-level `type`.

use skimmer_proto::{Fleet, TrashMap};

use super::error::PlanError;
use super::geojson;

/// A loaded map and the names of its regions for error messages.
#[derive(Debug, Clone)]
pub struct LoadedMap {
    /// the map, local frame
    pub map: TrashMap,
    /// per region: `regions[i]`, or the GeoJSON feature it came from
    pub labels: Vec<String>,
}

impl LoadedMap {
    /// Region name for errors.
    pub fn label(&self, i: usize) -> String {
        self.labels
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("regions[{i}]"))
    }
}

/// Parses a map: GeoJSON if the top-level object has `"type": "FeatureCollection"`, else local.
pub fn map_from_str(text: &str) -> Result<LoadedMap, PlanError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| PlanError::Parse {
        what: "map".into(),
        message: e.to_string(),
    })?;
    if v.get("type").is_some() {
        let g = geojson::parse(text)?;
        return Ok(LoadedMap {
            map: g.map,
            labels: g.labels,
        });
    }
    let map: TrashMap = serde_json::from_str(text).map_err(|e| PlanError::Parse {
        what: "map".into(),
        message: e.to_string(),
    })?;
    let labels = (0..map.regions.len())
        .map(|i| format!("regions[{i}]"))
        .collect();
    Ok(LoadedMap { map, labels })
}

/// Parses a fleet file.
pub fn fleet_from_str(text: &str) -> Result<Fleet, PlanError> {
    serde_json::from_str(text).map_err(|e| PlanError::Parse {
        what: "fleet".into(),
        message: e.to_string(),
    })
}
