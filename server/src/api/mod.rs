//! The REST and WebSocket API under `/api/v1`: routes, OpenAPI document, auth, errors, metrics.
//!
//! Every route is registered through utoipa-axum's `OpenApiRouter`, so the OpenAPI document and
//! the router are built from the same list ([`ROUTES`] names it for tests and docs).

pub mod auth;
pub mod basemap;
pub mod environment;
pub mod error;
pub mod frame;
pub mod metrics;
pub mod missions;
pub mod openapi;
pub mod robots;
pub mod telemetry;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::http::StatusCode;
use axum::http::header::AUTHORIZATION;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::sensitive_headers::SetSensitiveRequestHeadersLayer;
use tower_http::trace::TraceLayer;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::fleet::FleetHandle;
use crate::mission::Missions;
use error::{ApiError, BodyLimit};

/// Every operation: (method, path), as in the OpenAPI document.
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/api/v1/healthz"),
    ("get", "/api/v1/metrics"),
    ("get", "/api/v1/openapi.json"),
    ("post", "/api/v1/plan"),
    ("get", "/api/v1/missions"),
    ("post", "/api/v1/missions"),
    ("get", "/api/v1/missions/{id}"),
    ("get", "/api/v1/missions/{id}/trash"),
    ("get", "/api/v1/missions/{id}/tracks"),
    ("get", "/api/v1/missions/{id}/report"),
    ("get", "/api/v1/missions/{id}/report.geojson"),
    ("post", "/api/v1/missions/{id}/cancel"),
    ("get", "/api/v1/robots"),
    ("get", "/api/v1/robots/{id}"),
    ("post", "/api/v1/robots/{id}/pause"),
    ("post", "/api/v1/robots/{id}/resume"),
    ("post", "/api/v1/robots/{id}/return"),
    ("get", "/api/v1/environment"),
    ("put", "/api/v1/environment"),
    ("get", "/api/v1/basemap"),
    ("get", "/api/v1/tiles/{z}/{x}/{y}"),
    ("get", "/api/v1/telemetry"),
];

/// Everything a handler needs. Cheap to clone.
#[derive(Debug, Clone)]
pub struct AppState {
    /// the missions
    pub missions: Missions,
    /// the robots
    pub fleet: FleetHandle,
    /// the write token (never logged)
    pub token: Arc<str>,
    /// counters
    pub metrics: Arc<metrics::Metrics>,
    /// WebSocket frame broadcasters
    pub hub: Arc<telemetry::Hub>,
    /// the OpenAPI document, serialised once
    pub openapi_json: Arc<str>,
    /// a WebSocket client that cannot be sent to for this long is closed
    pub ws_send_timeout: Duration,
    /// the store's failures and backlog
    pub store_health: Arc<crate::store::StoreHealth>,
    /// one permit per plan that may run at once (`POST /plan` and `POST /missions` share them)
    pub plan_slots: Arc<tokio::sync::Semaphore>,
    /// one permit per WebSocket telemetry client (`HttpLimits::max_ws_clients` in all)
    pub ws_slots: telemetry::WsSlots,
    /// the basemap of `--tiles`, if any
    pub basemap: Option<Arc<crate::basemap::Basemap>>,
    /// the dock's unloading berths: a plan request that names none is scheduled for these
    pub berths: u32,
}

/// The routes with their OpenAPI document.
pub fn openapi_router() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(<openapi::ApiDoc as utoipa::OpenApi>::openapi())
        .routes(routes!(metrics::healthz))
        .routes(routes!(metrics::metrics))
        .routes(routes!(openapi::openapi_json))
        .routes(routes!(missions::plan))
        .routes(routes!(missions::list, missions::create))
        .routes(routes!(missions::get))
        .routes(routes!(missions::trash))
        .routes(routes!(missions::tracks))
        .routes(routes!(missions::report))
        .routes(routes!(missions::report_geojson))
        .routes(routes!(missions::cancel))
        .routes(routes!(robots::list))
        .routes(routes!(robots::get))
        .routes(routes!(robots::pause))
        .routes(routes!(robots::resume))
        .routes(routes!(robots::go_home))
        .routes(routes!(environment::get, environment::put))
        .routes(routes!(basemap::config))
        .routes(routes!(basemap::tile))
        .routes(routes!(telemetry::telemetry))
}

/// The OpenAPI document (no state needed), with the sea state's ranges ([`openapi::SeaRules`]).
pub fn openapi_document() -> utoipa::openapi::OpenApi {
    let mut doc = openapi_router().split_for_parts().1;
    utoipa::Modify::modify(&openapi::SeaRules, &mut doc);
    doc
}

async fn not_found() -> ApiError {
    ApiError::not_found("no such route")
}

async fn method_not_allowed() -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        "method not allowed on this route",
    )
}

/// The router with its layers (tracing without the Authorization header, panics turned into a
/// JSON 500, the body limit).
pub fn router(state: AppState, body_limit_bytes: usize) -> Router {
    let (router, _) = openapi_router().split_for_parts();
    router
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .with_state(state)
        .layer(axum::Extension(BodyLimit(body_limit_bytes)))
        .layer(CatchPanicLayer::custom(|_| {
            axum::response::IntoResponse::into_response(ApiError::internal("handler panicked"))
        }))
        // the span names the path only: a query string may carry what a client should not have
        // put there (a token), and logs must not repeat it
        .layer(
            TraceLayer::new_for_http().make_span_with(|req: &axum::http::Request<_>| {
                tracing::debug_span!("request", method = %req.method(), path = %req.uri().path())
            }),
        )
        .layer(SetSensitiveRequestHeadersLayer::new([AUTHORIZATION]))
}

/// Parses a numeric id; anything else is an unknown id (404).
pub fn parse_id(s: &str, what: &str) -> Result<u64, ApiError> {
    s.parse::<u64>()
        .map_err(|_| ApiError::not_found(format!("no {what} {s:?}")))
}
