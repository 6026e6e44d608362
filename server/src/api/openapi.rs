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
