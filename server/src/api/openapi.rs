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

/// This document.
#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "meta",
    responses((status = 200, description = "the OpenAPI 3.1 document", content_type = "application/json")))]
pub async fn openapi_json(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(CONTENT_TYPE, "application/json")],
        state.openapi_json.to_string(),
    )
}
