//! The OpenAPI 3.1 document (utoipa), served at `/api/v1/openapi.json`.

use axum::extract::State;
use axum::http::header::CONTENT_TYPE;
use axum::response::IntoResponse;
use utoipa::Modify;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};

use super::AppState;

/// The document's frame: info, security scheme, shared schemas.
#[derive(Debug, utoipa::OpenApi)]
#[openapi(
    info(
        title = "skimmer mothership",
        description = "Fleet service for unmanned skimmer robots: missions, robots, telemetry."
    ),
    modifiers(&BearerScheme),
    components(schemas(super::error::ErrorBody, crate::mission::MissionEvent))
)]
pub struct ApiDoc;

/// Adds the `bearer` security scheme used by every write.
#[derive(Debug)]
pub struct BearerScheme;

impl Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// States the sea state's rules (`skimmer_proto::sea::Environment::validate`) in the schemas of
/// `Environment`, `Current` and `Wind`: each field's range, and in their descriptions the rules
/// across fields that JSON Schema cannot state (a sum's cap; a period or a time constant that must
/// be positive when what it shapes is). Applied to the whole document: the routes bring their
/// schemas after [`ApiDoc`]'s modifiers have run.
#[derive(Debug)]
pub struct SeaRules;

impl Modify for SeaRules {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::{RefOr, Schema};
        let Some(components) = openapi.components.as_mut() else {
            return;
        };
        fn object<'a>(
            schemas: &'a mut std::collections::BTreeMap<String, RefOr<Schema>>,
            name: &str,
        ) -> Option<&'a mut utoipa::openapi::schema::Object> {
            match schemas.get_mut(name) {
                Some(RefOr::T(Schema::Object(o))) => Some(o),
                _ => None,
            }
        }
        // (schema, field, minimum, maximum)
        let ranges: [(&str, &str, f64, Option<f64>); 7] = [
            ("Current", "speed_mps", 0.0, Some(3.0)),
            ("Current", "tidal_amplitude_mps", 0.0, Some(3.0)),
            ("Current", "tidal_period_s", 0.0, None),
            ("Wind", "speed_mps", 0.0, Some(40.0)),
            ("Wind", "gust_std_mps", 0.0, Some(40.0 / 3.0)),
            ("Wind", "gust_tau_s", 0.0, None),
            ("Environment", "leeway", 0.0, Some(0.1)),
        ];
        for (schema, field, min, max) in ranges {
            let Some(o) = object(&mut components.schemas, schema) else {
                continue;
            };
            if let Some(RefOr::T(Schema::Object(f))) = o.properties.get_mut(field) {
                f.minimum = Some(min.into());
                f.maximum = max.map(Into::into);
            }
        }
        // the seed is any u64 (utoipa says int64, which stops at 2^63 − 1)
        if let Some(o) = object(&mut components.schemas, "Wind")
            && let Some(RefOr::T(Schema::Object(f))) = o.properties.get_mut("seed")
        {
            f.format = Some(utoipa::openapi::SchemaFormat::Custom("uint64".into()));
            f.minimum = Some(0u64.into());
            f.maximum = Some(u64::MAX.into());
        }
        let rules = [
            (
                "Current",
                "Also: `speed_mps + tidal_amplitude_mps` ≤ 3 m/s; `tidal_period_s` > 0 when \
                 `tidal_amplitude_mps` > 0.",
            ),
            (
                "Wind",
                "Also: `speed_mps + 3 · gust_std_mps` ≤ 40 m/s; `gust_tau_s` > 0 when \
                 `gust_std_mps` > 0.",
            ),
            (
                "Environment",
                "A field left out takes its default (0; `leeway` 0.03); an unknown field is \
                 refused. Directions in degrees clockwise from north: the current's where it \
                 flows to, the wind's where it comes from; x east, y north; SI units.",
            ),
        ];
        for (schema, rule) in rules {
            if let Some(o) = object(&mut components.schemas, schema) {
                o.description = Some(match o.description.take() {
                    Some(d) => format!("{d}\n\n{rule}"),
                    None => rule.to_string(),
                });
            }
        }
    }
}

/// The document as this mothership serves it: [`super::openapi_document`] with the ids of its
/// robots stated where a request names one (a fleet entry, a spec's `id`, `/robots/{id}`, the
/// telemetry `robots` list), so the document says which ids exist rather than leaving an unknown
/// one to a 422, 404 or 400. With no robots the generic forms stay.
pub fn document_for_fleet(
    doc: &utoipa::openapi::OpenApi,
    robot_ids: &[String],
) -> serde_json::Result<serde_json::Value> {
    let mut v = serde_json::to_value(doc)?;
    if robot_ids.is_empty() {
        return Ok(v);
    }
    let ids = serde_json::Value::from(robot_ids.to_vec());
    if let Some(schemas) = v.pointer_mut("/components/schemas") {
        if let Some(id) = schemas.pointer_mut("/RobotSpec/properties/id") {
            id["enum"] = ids.clone();
        }
        if let Some(serde_json::Value::Array(alts)) = schemas.pointer_mut("/FleetEntry/oneOf") {
            for alt in alts.iter_mut().filter(|a| a["type"] == "string") {
                alt["enum"] = ids.clone();
            }
        }
    }
    let one = robot_ids
        .iter()
        .map(|id| regex_escape(id))
        .collect::<Vec<_>>()
        .join("|");
    let list_pattern = format!("^({one})(,({one}))*$");
    if let Some(serde_json::Value::Object(paths)) = v.pointer_mut("/paths") {
        for (path, item) in paths.iter_mut() {
            let serde_json::Value::Object(ops) = item else {
                continue;
            };
            for op in ops.values_mut() {
                let Some(serde_json::Value::Array(params)) = op.get_mut("parameters") else {
                    continue;
                };
                for p in params {
                    let robot_path = path.starts_with("/api/v1/robots/{id}")
                        && p["in"] == "path"
                        && p["name"] == "id";
                    let robot_list =
                        path == "/api/v1/telemetry" && p["in"] == "query" && p["name"] == "robots";
                    if robot_path {
                        p["schema"]["enum"] = ids.clone();
                    } else if robot_list {
                        p["schema"]["pattern"] = list_pattern.clone().into();
                    }
                }
            }
        }
    }
    Ok(v)
}

/// `s` as a literal in an ECMA-262 regular expression (the dialect of OpenAPI's `pattern`).
fn regex_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if "\\^$.|?*+()[]{}/".contains(c) {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// This document.
#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "meta",
    responses((status = 200, description = "the OpenAPI 3.1 document", content_type = "application/json")))]
pub async fn openapi_json(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(CONTENT_TYPE, "application/json")],
        state.openapi_json.to_string(),
    )
}
