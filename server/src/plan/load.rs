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
    Ok(local(map))
}

/// A map the API has already parsed as JSON: as [`map_from_str`] of its text, without writing
/// and reading the text twice more (a 200 000-vertex map: 4 passes over 4 MB down to 1 in the
/// debug build). A map that does not deserialise goes through [`map_from_str`], so its error
/// is word for word the same.
pub fn map_from_value(v: &serde_json::Value) -> Result<LoadedMap, PlanError> {
    use serde::Deserialize;
    if !v.is_object() {
        // (serde's derived structs would also take an array of the fields in order)
        return Err(PlanError::Parse {
            what: "map".into(),
            message: format!(
                "expected an object (a local map or a GeoJSON FeatureCollection), not {}",
                short(v)
            ),
        });
    }
    if v.get("type").is_none()
        && let Ok(map) = TrashMap::deserialize(v)
    {
        return Ok(local(map));
    }
    map_from_str(&v.to_string())
}

/// A local map, its regions named by their index.
fn local(map: TrashMap) -> LoadedMap {
    let labels = (0..map.regions.len())
        .map(|i| format!("regions[{i}]"))
        .collect();
    LoadedMap { map, labels }
}

/// `v` as JSON, cut to 60 characters.
fn short(v: &serde_json::Value) -> String {
    let s = v.to_string();
    match s.char_indices().nth(60) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s,
    }
}

/// Parses a fleet file.
pub fn fleet_from_str(text: &str) -> Result<Fleet, PlanError> {
    serde_json::from_str(text).map_err(|e| PlanError::Parse {
        what: "fleet".into(),
        message: e.to_string(),
    })
}
