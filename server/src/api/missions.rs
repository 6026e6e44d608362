//! `/missions` and `/plan`.

use axum::Json;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::http::header::{LOCATION, RETRY_AFTER};
use axum::response::IntoResponse;
use serde::{Deserialize, Serialize};
use skimmer_proto::{Fleet, Plan, PlanRequest, PlannerParams, RobotSpec, TrashMap};

use super::auth::WriteAuth;
use super::error::{ApiError, ApiJson, ErrorBody, IdPath};
use super::{AppState, parse_id};
use crate::ids::MissionId;
use crate::mission::MissionStatus;
use crate::mission::{MissionDetail, MissionError, MissionSummary, TrashView};
use crate::plan;
use crate::store::TrackRow;
use crate::world::report::MissionReport;

/// A robot of the mission's fleet: an id of the mothership's fleet, or its spec (the id must be
/// one of the mothership's robots; the spec's figures are used for planning).
#[derive(Debug, Clone, Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum FleetEntry {
    /// a robot id, e.g. `"r1"`
    Id(String),
    /// a robot spec
    Spec(#[serde(deserialize_with = "object")] RobotSpec),
}

/// `T` from a JSON object only: serde's derived structs also take an array of their fields in
/// order, which the OpenAPI document does not allow (schemathesis found `"params": []` accepted).
fn object<'de, D, T>(d: D) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    use serde::de::Error;
    let v = serde_json::Value::deserialize(d)?;
    if !v.is_object() {
        let kind = super::error::json_kind(&v);
        return Err(D::Error::custom(format!("expected an object, not {kind}")));
    }
    T::deserialize(v).map_err(D::Error::custom)
}

/// [`object`], or `None` for `null`.
fn optional_object<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    let v = serde_json::Value::deserialize(d)?;
    if v.is_null() {
        return Ok(None);
    }
    object(v).map(Some).map_err(serde::de::Error::custom)
}

/// A mission (or plan) request.
#[derive(Debug, Clone, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MissionRequest {
    /// the trash map: the local form (below), or a GeoJSON FeatureCollection (WGS84) as described
    /// in docs/planner.md
    #[schema(value_type = TrashMap)]
    pub map: serde_json::Value,
    /// robots to use, at least one (default, or `null`: all of the mothership's)
    #[serde(default)]
    #[schema(min_items = 1)]
    pub fleet: Option<Vec<FleetEntry>>,
    /// planner parameters (default: l_min 1.5 m, l_max 8 m)
    #[serde(default, deserialize_with = "optional_object")]
    pub params: Option<PlannerParams>,
}

/// A mission accepted.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MissionCreated {
    /// mission id
    pub id: MissionId,
    /// lifecycle (`queued`, or `done` for a map without trash)
    pub status: MissionStatus,
    /// robots that may fly its runs
    pub fleet: Vec<String>,
    /// the plan
    pub plan: Plan,
}

/// A mission's tracks.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TracksView {
    /// mission id
    pub mission_id: MissionId,
    /// samples in the order recorded: every 1 s of each robot's sim time while it flies a run
    /// of the mission, and at each change of its mode
    pub tracks: Vec<TrackRow>,
}

/// `?limit=` of the tracks route.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct TracksQuery {
    /// most samples returned (1..=1000000, default 100000)
    #[param(minimum = 1, maximum = 1_000_000)]
    pub limit: Option<u64>,
}

/// Resolves a request into what the planner takes, and the ids of the robots that fly it.
fn resolve(state: &AppState, req: MissionRequest) -> Result<(PlanRequest, Vec<String>), ApiError> {
    let map = plan::load::map_from_value(&req.map)?.map;
    let robots: Vec<RobotSpec> = match req.fleet {
        None => state.fleet.robots.as_ref().clone(),
        Some(list) => {
            if list.is_empty() {
                return Err(ApiError::invalid(
                    "fleet: empty; omit it to use every robot",
                ));
            }
            let mut out = Vec::with_capacity(list.len());
            for (i, e) in list.into_iter().enumerate() {
                let spec = match e {
                    FleetEntry::Id(id) => state.fleet.robot(&id).cloned(),
                    FleetEntry::Spec(s) => state.fleet.robot(&s.id).map(|_| s),
                };
                match spec {
                    Some(s) => out.push(s),
                    None => {
                        return Err(ApiError::invalid(format!(
                            "fleet[{i}]: not one of the mothership's robots"
                        )));
                    }
                }
            }
            out
        }
    };
    let ids = robots.iter().map(|r| r.id.clone()).collect();
    let params = req.params.unwrap_or_default();
    Ok((
        PlanRequest {
            map,
            fleet: Fleet { robots },
            params: PlannerParams {
                berths: Some(params.berths.unwrap_or(state.berths)),
                ..params
            },
        },
        ids,
    ))
}

/// Seconds a client is asked to wait when every plan slot is taken (a plan within the vertex
/// limits takes about a second at most).
pub const BUSY_RETRY_AFTER_S: u32 = 1;

/// An error of a route that plans: an API error, or every plan slot taken (503 `busy` with
/// `Retry-After`).
#[derive(Debug)]
pub enum PlanFailure {
    /// any other error
    Api(ApiError),
    /// `max_concurrent_plans` plans are running
    Busy,
}

impl From<ApiError> for PlanFailure {
    fn from(e: ApiError) -> Self {
        PlanFailure::Api(e)
    }
}

impl IntoResponse for PlanFailure {
    fn into_response(self) -> axum::response::Response {
        match self {
            PlanFailure::Api(e) => e.into_response(),
            PlanFailure::Busy => (
                [(RETRY_AFTER, BUSY_RETRY_AFTER_S.to_string())],
                ApiError::new(
                    StatusCode::SERVICE_UNAVAILABLE,
                    "busy",
                    format!(
                        "as many plans as the server computes at once are running (--max-concurrent-plans); retry after {BUSY_RETRY_AFTER_S} s"
                    ),
                ),
            )
                .into_response(),
        }
    }
}

/// Plans on a blocking thread, holding one of the plan slots until the planner returns (even if
/// the client has gone: the core is busy until then); none free: [`PlanFailure::Busy`] at once.
async fn run_planner(
    state: &AppState,
    req: PlanRequest,
) -> Result<(PlanRequest, Plan), PlanFailure> {
    let slot = state
        .plan_slots
        .clone()
        .try_acquire_owned()
        .map_err(|_| PlanFailure::Busy)?;
    tokio::task::spawn_blocking(move || {
        let out = plan::plan(&req).map(|p| (req, p));
        drop(slot);
        out
    })
    .await
    .map_err(ApiError::from)?
    .map_err(|e| PlanFailure::Api(e.into()))
}

/// Plans a map without dispatching anything (no state change; open like the reads).
#[utoipa::path(post, path = "/api/v1/plan", tag = "missions", request_body = MissionRequest,
    responses(
        (status = 200, description = "the plan", body = Plan),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 413, description = "body too large", body = ErrorBody),
        (status = 422, description = "wrong shape or out-of-range input (a vertex limit: `invalid_input` naming the limit and the count)", body = ErrorBody),
        (status = 503, description = "`busy`: as many plans as the server computes at once are running; retry after `Retry-After` seconds", body = ErrorBody,
            headers(("Retry-After" = u32, description = "seconds to wait")))))]
pub async fn plan(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<MissionRequest>,
) -> Result<Json<Plan>, PlanFailure> {
    let (req, _) = resolve(&state, req)?;
    Ok(Json(run_planner(&state, req).await?.1))
}

/// Submits a mission: planned, stored (durable before the answer), its runs queued for the robots.
#[utoipa::path(post, path = "/api/v1/missions", tag = "missions", request_body = MissionRequest,
    security(("bearer" = [])),
    responses(
        (status = 201, description = "accepted and stored", body = MissionCreated),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "no or wrong token", body = ErrorBody),
        (status = 413, description = "body too large", body = ErrorBody),
        (status = 422, description = "wrong shape or out-of-range input (a vertex limit: `invalid_input` naming the limit and the count)", body = ErrorBody),
        (status = 503, description = "`busy`: as many plans as the server computes at once are running, retry after `Retry-After` seconds; or `storage_unavailable`: the store cannot write now, nothing stored", body = ErrorBody,
            headers(("Retry-After" = u32, description = "seconds to wait (with `busy`)")))))]
pub async fn create(
    State(state): State<AppState>,
    _auth: WriteAuth,
    ApiJson(req): ApiJson<MissionRequest>,
) -> Result<impl IntoResponse, PlanFailure> {
    let (req, ids) = resolve(&state, req)?;
    let (req, plan) = run_planner(&state, req).await?;
    let s = state
        .missions
        .submit(req, plan.clone(), ids)
        .await
        .map_err(ApiError::from)?;
    Ok((
        StatusCode::CREATED,
        [(LOCATION, format!("/api/v1/missions/{}", s.id))],
        Json(MissionCreated {
            id: s.id,
            status: s.status,
            fleet: s.fleet,
            plan,
        }),
    ))
}

/// Every mission, oldest first.
#[utoipa::path(get, path = "/api/v1/missions", tag = "missions",
    responses((status = 200, description = "missions", body = Vec<MissionSummary>)))]
pub async fn list(State(state): State<AppState>) -> Json<Vec<MissionSummary>> {
    Json(state.missions.list())
}

/// One mission: status, per-run progress, trash collected, covered fraction, raster summary.
#[utoipa::path(get, path = "/api/v1/missions/{id}", tag = "missions",
    params(("id" = u64, Path, description = "mission id")),
    responses(
        (status = 200, description = "the mission", body = MissionDetail),
        (status = 404, description = "no such mission", body = ErrorBody)))]
pub async fn get(
    State(state): State<AppState>,
    IdPath(id): IdPath,
) -> Result<Json<MissionDetail>, ApiError> {
    let id = MissionId(parse_id(&id, "mission")?);
    Ok(Json(
        state
            .missions
            .detail(id)
            .ok_or(MissionError::NotFound(id))?,
    ))
}

/// The remaining trash per raster cell.
#[utoipa::path(get, path = "/api/v1/missions/{id}/trash", tag = "missions",
    params(("id" = u64, Path, description = "mission id")),
    responses(
        (status = 200, description = "remaining mass per cell", body = TrashView),
        (status = 404, description = "no such mission", body = ErrorBody)))]
pub async fn trash(
    State(state): State<AppState>,
    IdPath(id): IdPath,
) -> Result<Json<TrashView>, ApiError> {
    let id = MissionId(parse_id(&id, "mission")?);
    Ok(Json(
        state.missions.trash(id).ok_or(MissionError::NotFound(id))?,
    ))
}

/// The mission's report, measured in the world from what the robots did: trash initial,
/// collected, remaining, on board and unloaded (with the conservation error), coverage by mass
/// and by area, planned and achieved overlap, and per robot distance, sim time and energy.
#[utoipa::path(get, path = "/api/v1/missions/{id}/report", tag = "missions",
    params(("id" = u64, Path, description = "mission id")),
    responses(
        (status = 200, description = "the report", body = MissionReport),
        (status = 404, description = "no such mission", body = ErrorBody)))]
pub async fn report(
    State(state): State<AppState>,
    IdPath(id): IdPath,
) -> Result<Json<MissionReport>, ApiError> {
    let id = MissionId(parse_id(&id, "mission")?);
    Ok(Json(
        state
            .missions
            .report(id)
            .ok_or(MissionError::NotFound(id))?,
    ))
}

/// The mission's report as a GeoJSON FeatureCollection, for QGIS and the like: the trash left
/// (row runs of raster cells as polygons, with their `kg`) and each robot's track as a
/// LineString; in WGS 84 for a map submitted as GeoJSON, else in the local frame (then the
/// collection has `"frame": "local"`).
#[utoipa::path(get, path = "/api/v1/missions/{id}/report.geojson", tag = "missions",
    params(("id" = u64, Path, description = "mission id")),
    responses(
        (status = 200, description = "a GeoJSON FeatureCollection",
            content_type = "application/geo+json", body = Object),
        (status = 404, description = "no such mission", body = ErrorBody)))]
pub async fn report_geojson(
    State(state): State<AppState>,
    IdPath(id): IdPath,
) -> Result<impl IntoResponse, ApiError> {
    let id = MissionId(parse_id(&id, "mission")?);
    let fc = state.missions.report_geojson(id).await?;
    Ok((
        [(axum::http::header::CONTENT_TYPE, "application/geo+json")],
        fc.to_string(),
    ))
}

/// The robots' sampled tracks during the mission, for replay.
#[utoipa::path(get, path = "/api/v1/missions/{id}/tracks", tag = "missions",
    params(("id" = u64, Path, description = "mission id"), TracksQuery),
    responses(
        (status = 200, description = "tracks", body = TracksView),
        (status = 400, description = "bad query", body = ErrorBody),
        (status = 404, description = "no such mission", body = ErrorBody)))]
pub async fn tracks(
    State(state): State<AppState>,
    IdPath(id): IdPath,
    q: Result<Query<TracksQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Json<TracksView>, ApiError> {
    let id = MissionId(parse_id(&id, "mission")?);
    let Query(q) = q.map_err(|e| ApiError::bad_request(e.body_text()))?;
    let limit = q.limit.unwrap_or(100_000);
    if !(1..=1_000_000).contains(&limit) {
        return Err(ApiError::bad_request("limit must be in 1..=1000000"));
    }
    let tracks = state.missions.tracks(id, limit as usize).await?;
    Ok(Json(TracksView {
        mission_id: id,
        tracks,
    }))
}

/// Cancels a mission: queued runs dropped, robots flying its runs sent home.
#[utoipa::path(post, path = "/api/v1/missions/{id}/cancel", tag = "missions",
    params(("id" = u64, Path, description = "mission id")),
    security(("bearer" = [])),
    responses(
        (status = 200, description = "cancelled", body = MissionSummary),
        (status = 401, description = "no or wrong token", body = ErrorBody),
        (status = 404, description = "no such mission", body = ErrorBody),
        (status = 409, description = "already done or cancelled", body = ErrorBody),
        (status = 503, description = "`storage_unavailable`: the store cannot write now; nothing changed", body = ErrorBody)))]
pub async fn cancel(
    State(state): State<AppState>,
    _auth: WriteAuth,
    IdPath(id): IdPath,
) -> Result<Json<MissionSummary>, ApiError> {
    let id = MissionId(parse_id(&id, "mission")?);
    Ok(Json(state.missions.cancel(id).await?))
}
