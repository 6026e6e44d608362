//! The API's error body and the JSON body extractor.
//!
//! Every error is `{"error": {"code": "...", "message": "..."}}` with:
//! - 400 `bad_json`: the body is not JSON (syntax, truncated, a number out of the f64 range) or
//!   a query parameter is malformed;
//! - 401 `unauthorized`: a write without `Authorization: Bearer TOKEN` or with a wrong token;
//! - 404 `not_found`: no such route, mission or robot (a malformed id is an unknown one);
//! - 405 `method_not_allowed`;
//! - 409 `conflict`: the mission is already done or cancelled;
//! - 408 `request_timeout`: the body did not arrive whole within the body read timeout (the
//!   connection is closed after the answer);
//! - 413 `payload_too_large`: the body is over the limit;
//! - 422 `invalid_body`: JSON of the wrong shape (wrong type, unknown or missing field);
//! - 422 `invalid_input`: well-formed but out of range (the planner's validation, unknown robots,
//!   a sea state out of its domain);
//! - 500 `internal` / 503 `unavailable`: the store or the fleet failed — never caused by input;
//! - 503 `storage_unavailable`: a durable write (a mission, a cancel) while the store cannot
//!   write (a full disk); nothing changed;
//! - 503 `busy` with `Retry-After`: every plan slot is taken (`--max-concurrent-plans`).
//!
//! The errors of the mission manager, the store, the fleet and the planner convert into these
//! (`From`), so handlers use `?`.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::fleet::FleetError;
use crate::mission::MissionError;
use crate::plan::PlanError;
use crate::store::StoreError;

/// An error answer.
#[derive(Debug, Clone)]
pub struct ApiError {
    /// HTTP status
    pub status: StatusCode,
    /// short machine-readable code
    pub code: &'static str,
    /// what is wrong, for people
    pub message: String,
}

/// The error body.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    /// the error
    pub error: ErrorDetail,
}

/// Code and message.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorDetail {
    /// `bad_json`, `unauthorized`, `not_found`, `method_not_allowed`, `conflict`,
    /// `request_timeout`, `payload_too_large`, `invalid_body`, `invalid_input`, `internal`,
    /// `unavailable`, `storage_unavailable`, `busy`
    pub code: String,
    /// human-readable explanation
    pub message: String,
}

impl ApiError {
    /// An error with status, code and message.
    pub fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        ApiError {
            status,
            code,
            message: message.into(),
        }
    }
    /// 400 bad_json
    pub fn bad_request(m: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, "bad_json", m)
    }
    /// 404 not_found
    pub fn not_found(m: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, "not_found", m)
    }
    /// 422 invalid_input
    pub fn invalid(m: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, "invalid_input", m)
    }
    /// 500 internal (logged)
    pub fn internal(m: impl std::fmt::Display) -> Self {
        tracing::error!(error = %m, "internal error");
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "internal error",
        )
    }
}

/// The mission manager's errors: an unknown mission or robot is a 404, a cancel of a finished one
/// a 409, the fleet's and the store's failures as theirs.
impl From<MissionError> for ApiError {
    fn from(e: MissionError) -> Self {
        match e {
            MissionError::NotFound(_) => ApiError::not_found(e.to_string()),
            MissionError::Terminal(..) => {
                ApiError::new(StatusCode::CONFLICT, "conflict", e.to_string())
            }
            MissionError::UnknownRobot(id) => FleetError::UnknownRobot(id).into(),
            MissionError::Fleet(e) => e.into(),
            MissionError::Store(e) => e.into(),
        }
    }
}

/// The store never fails because of the input: a store that cannot write now (full disk, I/O
/// error) is a 503 `storage_unavailable` (nothing was changed; try again later), anything else a
/// 500 (logged, not shown).
impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        if e.is_unavailable() {
            tracing::warn!(error = %e, "a durable write was refused");
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "storage_unavailable",
                "the store cannot write now (see /api/v1/healthz); nothing was changed",
            )
        } else {
            ApiError::internal(e)
        }
    }
}

/// The fleet's errors: an unknown robot is a 404; a stopped backend, or a command it cannot
/// carry, is a 503; a sea state out of its domain a 422 naming the field as in the body
/// (`current.speed_mps`: the body is the sea state).
impl From<FleetError> for ApiError {
    fn from(e: FleetError) -> Self {
        match e {
            FleetError::UnknownRobot(_) => ApiError::not_found(e.to_string()),
            FleetError::BadSeaState(e) => {
                let field = e.field.strip_prefix("environment.").unwrap_or(&e.field);
                ApiError::invalid(format!("{field}: {}", e.problem))
            }
            FleetError::Stopped | FleetError::RunTooLong(_) => ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "unavailable",
                e.to_string(),
            ),
        }
    }
}

/// The planner's errors: a map that does not parse as the local form or GeoJSON is a 422
/// `invalid_body` (the shape is wrong); every validation error or limit is a 422 `invalid_input`.
impl From<PlanError> for ApiError {
    fn from(e: PlanError) -> Self {
        match e {
            PlanError::Parse { what, message } => {
                // the API parses only the map (both forms are reported as `map`)
                let what = if what.starts_with("map") {
                    "map"
                } else {
                    &what
                };
                ApiError::new(
                    StatusCode::UNPROCESSABLE_ENTITY,
                    "invalid_body",
                    format!("{what}: {message}"),
                )
            }
            other => ApiError::invalid(other.to_string()),
        }
    }
}

/// A blocking task that panicked or was cancelled: a 500.
impl From<tokio::task::JoinError> for ApiError {
    fn from(e: tokio::task::JoinError) -> Self {
        ApiError::internal(e)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        // the client is somewhere in its body: the connection cannot carry another request
        let close = (self.status == StatusCode::REQUEST_TIMEOUT)
            .then_some([(axum::http::header::CONNECTION, "close")]);
        (
            self.status,
            close,
            axum::Json(ErrorBody {
                error: ErrorDetail {
                    code: self.code.to_string(),
                    message: self.message,
                },
            }),
        )
            .into_response()
    }
}

/// Body size limit of every request [bytes].
pub const DEFAULT_BODY_LIMIT_BYTES: usize = 8 * 1024 * 1024;

/// A JSON body: read up to the limit (413 past it), parsed strictly (400 for bad syntax, 422
/// for a wrong shape, with the path of the offending field).
#[derive(Debug)]
pub struct ApiJson<T>(pub T);

/// The body limit in force, set as a request extension by the app.
#[derive(Debug, Clone, Copy)]
pub struct BodyLimit(pub usize);

/// The body read timeout in force and the counter of its 408s, set as a request extension by
/// the app (without it: [`crate::http::DEFAULT_BODY_READ_TIMEOUT`], uncounted).
#[derive(Debug, Clone)]
pub struct BodyTimeout {
    /// the whole body is read within this long
    pub timeout: std::time::Duration,
    /// counts the 408s
    pub metrics: std::sync::Arc<crate::api::metrics::Metrics>,
}

/// Reads the body as bytes within the limit and the body read timeout (408 past it: a client
/// that promises a body and sends it slowly or not at all does not hold its handler).
pub async fn read_body(req: Request) -> Result<Bytes, ApiError> {
    let limit = req
        .extensions()
        .get::<BodyLimit>()
        .map_or(DEFAULT_BODY_LIMIT_BYTES, |l| l.0);
    let timeout = req.extensions().get::<BodyTimeout>().cloned();
    let wait = timeout
        .as_ref()
        .map_or(crate::http::DEFAULT_BODY_READ_TIMEOUT, |t| t.timeout);
    let read = tokio::time::timeout(wait, axum::body::to_bytes(req.into_body(), limit)).await;
    let Ok(read) = read else {
        if let Some(t) = &timeout {
            t.metrics
                .http_body_timeouts
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        return Err(ApiError::new(
            StatusCode::REQUEST_TIMEOUT,
            "request_timeout",
            format!("the body did not arrive within {wait:?}"),
        ));
    };
    read.map_err(|e| {
        let too_big = std::error::Error::source(&e)
            .is_some_and(|s| s.is::<http_body_util::LengthLimitError>());
        if too_big {
            ApiError::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                "payload_too_large",
                format!("the body exceeds {limit} bytes"),
            )
        } else {
            ApiError::bad_request(format!("cannot read the body: {e}"))
        }
    })
}

/// What a JSON value is, for an error saying what was expected instead.
pub(crate) fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Object(_) => "an object",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Null => "null",
    }
}

/// 422 `invalid_body`: `path` is `kind`, not an object.
pub(crate) fn not_an_object(path: &str, kind: &str) -> ApiError {
    ApiError::new(
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        format!("{path}: expected an object, not {kind}"),
    )
}

/// Parses JSON strictly, classifying errors.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    deserialize_json(&mut serde_json::Deserializer::from_slice(bytes))
}

/// `T` from a JSON deserializer (text or an already parsed `serde_json::Value`), the errors
/// classified: a wrong type or an unknown field is a 422 naming its path, malformed text a 400.
pub fn deserialize_json<'de, D, T>(de: D) -> Result<T, ApiError>
where
    D: serde::Deserializer<'de, Error = serde_json::Error>,
    T: DeserializeOwned,
{
    let v: T = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        use serde_json::error::Category;
        match inner.classify() {
            Category::Data => ApiError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid_body",
                if path == "." || path.is_empty() {
                    inner.to_string()
                } else {
                    format!("{path}: {inner}")
                },
            ),
            Category::Syntax | Category::Eof | Category::Io => {
                ApiError::bad_request(format!("malformed JSON: {inner}"))
            }
        }
    })?;
    Ok(v)
}

impl<S, T> FromRequest<S> for ApiJson<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, _state: &S) -> Result<Self, Self::Rejection> {
        let bytes = read_body(req).await?;
        if bytes.iter().all(|b| b.is_ascii_whitespace()) {
            return Err(ApiError::bad_request("the body is empty; JSON expected"));
        }
        // every body is an object: serde's derived structs also take an array of their fields
        // in order, which the OpenAPI document does not allow (schemathesis found `PUT
        // /environment` with `[]` answered 200); text that does not open one is parsed only to
        // say what it is
        if bytes.iter().find(|b| !b.is_ascii_whitespace()) != Some(&b'{') {
            let v: serde_json::Value = parse_json(&bytes)?;
            return Err(not_an_object(".", json_kind(&v)));
        }
        parse_json(&bytes).map(ApiJson)
    }
}

/// An optional JSON body: empty means `T::default()`.
#[derive(Debug)]
pub struct OptionalJson<T>(pub Option<T>);

impl<S, T> FromRequest<S> for OptionalJson<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, _state: &S) -> Result<Self, Self::Rejection> {
        let bytes = read_body(req).await?;
        if bytes.iter().all(|b| b.is_ascii_whitespace()) {
            return Ok(OptionalJson(None));
        }
        parse_json(&bytes).map(|v| OptionalJson(Some(v)))
    }
}

/// The `{id}` of a route as a string; an id that is not valid UTF-8 (or otherwise not a path
/// segment axum can decode) is an unknown one: a 404 JSON error, not axum's plain-text 400.
#[derive(Debug, Clone)]
pub struct IdPath(pub String);

impl<S: Send + Sync> axum::extract::FromRequestParts<S> for IdPath {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &S,
    ) -> Result<Self, Self::Rejection> {
        axum::extract::Path::<String>::from_request_parts(parts, state)
            .await
            .map(|axum::extract::Path(id)| IdPath(id))
            .map_err(|_| ApiError::not_found("no such id (malformed)"))
    }
}
