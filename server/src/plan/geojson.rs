//! GeoJSON (RFC 7946) trash maps, projected onto the local tangent plane of the mothership.
//!
//! Projection: WGS84 geodetic → ECEF → local east-north-up (ENU) at the mothership (height 0 for
//! all points), keeping east and north. It is exact for the tangent plane; against the true geodesic
//! distance and azimuth from the mothership (Vincenty) the position error at 10 km is below a
//! centimetre (`cargo run -p skimmer-server --example projection_error`, see docs/planner.md).
//!
//! Accepted: a FeatureCollection of Polygon and MultiPolygon features with a numeric
//! `properties.density_kg_per_m2`, plus one Point feature with `properties.role = "mothership"`.
//! Unknown members are rejected, except the RFC's `bbox` and `id` and an optional `name`.

use serde::Deserialize;
use skimmer_proto::{Frame, Region, TrashMap};

use super::error::{PlanError, Problem};

/// WGS84 semi-major axis [m]
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

#[derive(Debug, Deserialize)]
enum FcTag {
    FeatureCollection,
}
#[derive(Debug, Deserialize)]
enum FeatureTag {
    Feature,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Collection {
    #[serde(rename = "type")]
    _kind: FcTag,
    features: Vec<Feature>,
    #[serde(default)]
    #[allow(dead_code)]
    bbox: Option<Vec<f64>>,
    #[serde(default)]
    #[allow(dead_code)]
    name: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Feature {
    #[serde(rename = "type")]
    _kind: FeatureTag,
    geometry: Geometry,
    #[serde(default)]
    properties: Properties,
    #[serde(default)]
    #[allow(dead_code)]
    id: Option<serde_json::Value>,
    #[serde(default)]
    #[allow(dead_code)]
    bbox: Option<Vec<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Properties {
    density_kg_per_m2: Option<f64>,
    role: Option<String>,
    #[allow(dead_code)]
    name: Option<String>,
}

type Ring = Vec<Vec<f64>>;

#[derive(Debug, Deserialize)]
#[serde(tag = "type", deny_unknown_fields)]
enum Geometry {
    Point { coordinates: Vec<f64> },
    Polygon { coordinates: Vec<Ring> },
    MultiPolygon { coordinates: Vec<Vec<Ring>> },
}

/// Local tangent plane at a geodetic origin.
#[derive(Debug, Clone, Copy)]
pub struct Enu {
    lat0: f64,
    lon0: f64,
    ecef0: [f64; 3],
}

/// WGS84 geodetic (degrees, height 0) to ECEF [m].
pub fn ecef(lon_deg: f64, lat_deg: f64) -> [f64; 3] {
    let (lat, lon) = (lat_deg.to_radians(), lon_deg.to_radians());
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let n = WGS84_A_M / (1.0 - e2 * lat.sin().powi(2)).sqrt();
    [
        n * lat.cos() * lon.cos(),
        n * lat.cos() * lon.sin(),
        n * (1.0 - e2) * lat.sin(),
    ]
}

impl Enu {
    /// Tangent plane at `(lon, lat)` [deg].
    pub fn new(lon_deg: f64, lat_deg: f64) -> Self {
        Enu {
            lat0: lat_deg.to_radians(),
            lon0: lon_deg.to_radians(),
            ecef0: ecef(lon_deg, lat_deg),
        }
    }

    /// `[east, north]` [m] back to `(lon, lat)` [deg]: the point of the ellipsoid that
    /// [`Enu::project`] maps there (the one nearest the tangent plane).
    pub fn unproject(&self, east_m: f64, north_m: f64) -> [f64; 2] {
        let (sl, cl) = self.lon0.sin_cos();
        let (sp, cp) = self.lat0.sin_cos();
        let e_hat = [-sl, cl, 0.0];
        let n_hat = [-sp * cl, -sp * sl, cp];
        let u_hat = [cp * cl, cp * sl, sp];
        let q: [f64; 3] =
            std::array::from_fn(|k| self.ecef0[k] + east_m * e_hat[k] + north_m * n_hat[k]);
        // q + u·û on the ellipsoid: (x² + y²)/a² + z²/b² = 1, a quadratic in u
        let b = WGS84_A_M * (1.0 - WGS84_F);
        let w = [
            1.0 / (WGS84_A_M * WGS84_A_M),
            1.0 / (WGS84_A_M * WGS84_A_M),
            1.0 / (b * b),
        ];
        let qa: f64 = (0..3).map(|k| w[k] * u_hat[k] * u_hat[k]).sum();
        let qb: f64 = (0..3).map(|k| 2.0 * w[k] * q[k] * u_hat[k]).sum();
        let qc: f64 = (0..3).map(|k| w[k] * q[k] * q[k]).sum::<f64>() - 1.0;
        let disc = (qb * qb - 4.0 * qa * qc).max(0.0).sqrt();
        // the root nearest 0 (the other is through the earth), without cancellation
        let u = if qb >= 0.0 {
            2.0 * qc / (-qb - disc)
        } else {
            2.0 * qc / (-qb + disc)
        };
        let p: [f64; 3] = std::array::from_fn(|k| q[k] + u * u_hat[k]);
        // geodetic latitude of a point on the ellipsoid: its normal's
        let lon = p[1].atan2(p[0]);
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let lat = (p[2] / ((1.0 - e2) * p[0].hypot(p[1]))).atan();
        [lon.to_degrees(), lat.to_degrees()]
    }

    /// `(lon, lat)` [deg] to `[east, north]` [m].
    pub fn project(&self, lon_deg: f64, lat_deg: f64) -> [f64; 2] {
        let p = ecef(lon_deg, lat_deg);
        let d = [
            p[0] - self.ecef0[0],
            p[1] - self.ecef0[1],
            p[2] - self.ecef0[2],
        ];
        let (sl, cl) = self.lon0.sin_cos();
        let (sp, cp) = self.lat0.sin_cos();
        [
            -sl * d[0] + cl * d[1],
            -sp * cl * d[0] - sp * sl * d[1] + cp * d[2],
        ]
    }
}

/// A parsed GeoJSON map: the local map and, per region, the feature it came from.
#[derive(Debug, Clone)]
pub struct GeoMap {
    /// projected map (mothership at the origin)
    pub map: TrashMap,
    /// per region, e.g. `features[3]` or `features[3].coordinates[1]`
    pub labels: Vec<String>,
    /// mothership `(lon, lat)` [deg]: the origin of the local frame
    pub origin_lon_lat: [f64; 2],
}

fn position(at: &str, c: &[f64]) -> Result<(f64, f64), PlanError> {
    match c {
        [lon, lat] | [lon, lat, _] if lon.is_finite() && lat.is_finite() => {
            if lat.abs() > 90.0 || lon.abs() > 180.0 {
                Err(PlanError::invalid(
                    at,
                    Problem::Other(format!("({lon}, {lat}) is not a WGS84 longitude/latitude")),
                ))
            } else {
                Ok((*lon, *lat))
            }
        }
        [_, _] | [_, _, _] => Err(PlanError::invalid(at, Problem::NonFinite { index: 0 })),
        _ => Err(PlanError::invalid(
            at,
            Problem::Other(format!("a position needs 2 or 3 numbers, got {}", c.len())),
        )),
    }
}

/// Parses a GeoJSON FeatureCollection into a local map.
pub fn parse(text: &str) -> Result<GeoMap, PlanError> {
    let fc: Collection = serde_json::from_str(text).map_err(|e| PlanError::Parse {
        what: "map (GeoJSON)".into(),
        message: e.to_string(),
    })?;
    let (lon0, lat0) = mothership_lon_lat(&fc.features)?;
    let enu = Enu::new(lon0, lat0);
    let mut regions = Vec::new();
    let mut labels = Vec::new();
    for (i, f) in fc.features.iter().enumerate() {
        feature_regions(i, f, &enu, &mut regions, &mut labels)?;
    }
    Ok(GeoMap {
        map: TrashMap {
            frame: Frame::Local,
            mothership: [0.0, 0.0],
            regions,
            geo_origin: Some([lon0, lat0]),
        },
        labels,
        origin_lon_lat: [lon0, lat0],
    })
}

/// The mothership `(lon, lat)` [deg]: the one Point feature, which must have role
/// "mothership"; it is the origin of the local frame.
fn mothership_lon_lat(features: &[Feature]) -> Result<(f64, f64), PlanError> {
    let mut origin: Option<(usize, f64, f64)> = None;
    for (i, f) in features.iter().enumerate() {
        if let Geometry::Point { coordinates } = &f.geometry {
            let at = format!("features[{i}]");
            if f.properties.role.as_deref() != Some("mothership") {
                return Err(PlanError::invalid(
                    at,
                    Problem::Other("a Point must have role \"mothership\"".into()),
                ));
            }
            if let Some((j, _, _)) = origin {
                return Err(PlanError::invalid(
                    at,
                    Problem::Other(format!("second mothership (first: features[{j}])")),
                ));
            }
            let (lon, lat) = position(&at, coordinates)?;
            origin = Some((i, lon, lat));
        }
    }
    let Some((_, lon0, lat0)) = origin else {
        return Err(PlanError::invalid(
            "features",
            Problem::Other("no Point feature with role \"mothership\"".into()),
        ));
    };
    Ok((lon0, lat0))
}

/// A ring of `(lon, lat)` positions [deg] projected onto the local plane [m]; `at` names it.
fn project_ring(enu: &Enu, at: &str, r: &Ring) -> Result<Vec<[f64; 2]>, PlanError> {
    r.iter()
        .map(|c| position(at, c).map(|(lon, lat)| enu.project(lon, lat)))
        .collect()
}

/// Appends the regions of feature `i` (one per polygon; none for the Point) and their labels: a
/// polygon feature needs a density and no role.
fn feature_regions(
    i: usize,
    f: &Feature,
    enu: &Enu,
    regions: &mut Vec<Region>,
    labels: &mut Vec<String>,
) -> Result<(), PlanError> {
    let polys: Vec<(String, &Vec<Ring>)> = match &f.geometry {
        Geometry::Point { .. } => return Ok(()),
        Geometry::Polygon { coordinates } => vec![(format!("features[{i}]"), coordinates)],
        Geometry::MultiPolygon { coordinates } => coordinates
            .iter()
            .enumerate()
            .map(|(k, p)| (format!("features[{i}].coordinates[{k}]"), p))
            .collect(),
    };
    let density = f.properties.density_kg_per_m2.ok_or_else(|| {
        PlanError::invalid(
            format!("features[{i}]"),
            Problem::Other("no numeric property density_kg_per_m2".into()),
        )
    })?;
    if f.properties.role.is_some() {
        return Err(PlanError::invalid(
            format!("features[{i}]"),
            Problem::Other("only a Point may have a role".into()),
        ));
    }
    for (at, rings) in polys {
        let Some((outer, holes)) = rings.split_first() else {
            return Err(PlanError::invalid(at, Problem::TooFewPoints(0)));
        };
        let polygon = project_ring(enu, &at, outer)?;
        let holes = holes
            .iter()
            .enumerate()
            .map(|(k, h)| project_ring(enu, &format!("{at}.holes[{k}]"), h))
            .collect::<Result<Vec<_>, _>>()?;
        regions.push(Region {
            polygon,
            holes,
            density_kg_per_m2: density,
        });
        labels.push(at);
    }
    Ok(())
}

/// Vincenty's inverse on WGS84: geodesic distance [m] and initial azimuth [rad, clockwise from
/// north] from `(lon1, lat1)` to `(lon2, lat2)` [deg]. Reference for the projection error.
pub fn vincenty_inverse(lon1: f64, lat1: f64, lon2: f64, lat2: f64) -> (f64, f64) {
    let (a, f) = (WGS84_A_M, WGS84_F);
    let b = a * (1.0 - f);
    let l = (lon2 - lon1).to_radians();
    let u1 = ((1.0 - f) * lat1.to_radians().tan()).atan();
    let u2 = ((1.0 - f) * lat2.to_radians().tan()).atan();
    let (su1, cu1) = u1.sin_cos();
    let (su2, cu2) = u2.sin_cos();
    let mut lambda = l;
    let (mut s_sig, mut c_sig, mut sig, mut c2a, mut c2sm) = (0.0, 1.0, 0.0, 1.0, 1.0);
    for _ in 0..200 {
        let (sl, cl) = lambda.sin_cos();
        s_sig = ((cu2 * sl).powi(2) + (cu1 * su2 - su1 * cu2 * cl).powi(2)).sqrt();
        if s_sig == 0.0 {
            return (0.0, 0.0);
        }
        c_sig = su1 * su2 + cu1 * cu2 * cl;
        sig = s_sig.atan2(c_sig);
        let sa = cu1 * cu2 * sl / s_sig;
        c2a = 1.0 - sa * sa;
        c2sm = if c2a != 0.0 {
            c_sig - 2.0 * su1 * su2 / c2a
        } else {
            0.0
        };
        let c = f / 16.0 * c2a * (4.0 + f * (4.0 - 3.0 * c2a));
        let prev = lambda;
        lambda = l
            + (1.0 - c)
                * f
                * sa
                * (sig + c * s_sig * (c2sm + c * c_sig * (-1.0 + 2.0 * c2sm * c2sm)));
        if (lambda - prev).abs() < 1e-14 {
            break;
        }
    }
    let u_sq = c2a * (a * a - b * b) / (b * b);
    let big_a = 1.0 + u_sq / 16384.0 * (4096.0 + u_sq * (-768.0 + u_sq * (320.0 - 175.0 * u_sq)));
    let big_b = u_sq / 1024.0 * (256.0 + u_sq * (-128.0 + u_sq * (74.0 - 47.0 * u_sq)));
    let d_sig = big_b
        * s_sig
        * (c2sm
            + big_b / 4.0
                * (c_sig * (-1.0 + 2.0 * c2sm * c2sm)
                    - big_b / 6.0
                        * c2sm
                        * (-3.0 + 4.0 * s_sig * s_sig)
                        * (-3.0 + 4.0 * c2sm * c2sm)));
    let s = b * big_a * (sig - d_sig);
    let (sl, cl) = lambda.sin_cos();
    let az = (cu2 * sl).atan2(cu1 * su2 - su1 * cu2 * cl);
    (s, az)
}

/// Largest position error [m] of the tangent-plane projection for points about `radius_m` from an
/// origin at latitude `lat_deg`, against the point at the geodesic distance and azimuth (Vincenty),
/// over 72 bearings.
pub fn projection_error_m(lat_deg: f64, radius_m: f64) -> f64 {
    let lon0 = 10.0;
    let enu = Enu::new(lon0, lat_deg);
    let lat = lat_deg.to_radians();
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let w = (1.0 - e2 * lat.sin().powi(2)).sqrt();
    let m_rad = WGS84_A_M * (1.0 - e2) / w.powi(3);
    let n_rad = WGS84_A_M / w;
    (0..72)
        .map(|k| {
            let beta = (k as f64 * 5.0).to_radians();
            let lat2 = lat_deg + (radius_m * beta.cos() / m_rad).to_degrees();
            let lon2 = lon0 + (radius_m * beta.sin() / (n_rad * lat.cos())).to_degrees();
            let p = enu.project(lon2, lat2);
            let (s, az) = vincenty_inverse(lon0, lat_deg, lon2, lat2);
            (p[0] - s * az.sin()).hypot(p[1] - s * az.cos())
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn vincenty_matches_a_known_distance() {
        // Flinders Peak → Buninyong, Vincenty (1975): 54 972.271 m
        let (s, _) = vincenty_inverse(
            144.0 + 25.0 / 60.0 + 29.52440 / 3600.0,
            -(37.0 + 57.0 / 60.0 + 3.72030 / 3600.0),
            143.0 + 55.0 / 60.0 + 35.38390 / 3600.0,
            -(37.0 + 39.0 / 60.0 + 10.15610 / 3600.0),
        );
        assert!((s - 54_972.271).abs() < 0.01, "{s}");
    }

    #[test]
    fn projection_error_over_10_km_is_below_a_centimetre() {
        for lat in [0.0, 35.0, 60.0, 80.0] {
            let e = projection_error_m(lat, 10_000.0);
            assert!(e < 0.01, "lat {lat}: {e} m");
        }
    }

    #[test]
    fn parses_features_and_names_them_in_errors() {
        let text = r#"{"type": "FeatureCollection", "features": [
          {"type": "Feature", "properties": {"role": "mothership"},
           "geometry": {"type": "Point", "coordinates": [129.0, 35.0]}},
          {"type": "Feature", "properties": {"density_kg_per_m2": 0.1},
           "geometry": {"type": "Polygon", "coordinates": [[[129.0, 35.0], [129.001, 35.0], [129.001, 35.001], [129.0, 35.0]]]}}
        ]}"#;
        let g = parse(text).unwrap();
        assert_eq!(g.map.regions.len(), 1);
        let p = g.map.regions[0].polygon[1];
        assert!((p[0] - 91.3).abs() < 1.0 && p[1].abs() < 0.1, "{p:?}");
        let bad = text.replace("0.1}", "0.1, \"colour\": 1}");
        assert!(matches!(parse(&bad), Err(PlanError::Parse { .. })));
        let no_ms = text.replace("\"mothership\"", "\"boat\"");
        assert!(
            parse(&no_ms)
                .unwrap_err()
                .to_string()
                .starts_with("features[0]")
        );
    }
}
