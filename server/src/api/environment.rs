//! `/environment`: the simulated sea state the robots sail in (current, tide, wind, gusts, and
//! the leeway of floating trash), read by anyone and changed with the write token.

use axum::Json;
use axum::extract::State;
use skimmer_proto::sea::Environment;

use super::AppState;
use super::auth::WriteAuth;
use super::error::{ApiError, ApiJson, ErrorBody, deserialize_json, not_an_object};

/// The sea state the robots sail in now: the one of the mothership's command line (`--current`,
/// `--tide`, `--wind`, `--gusts`, `--wind-seed`, `--leeway`; still water without them) until a
/// `PUT` changes it. Directions in degrees clockwise from north, the current's where it flows
/// to, the wind's where it comes from; x east, y north; SI units.
#[utoipa::path(get, path = "/api/v1/environment", tag = "environment", operation_id = "get_environment",
    responses((status = 200, description = "the sea state in force", body = Environment)))]
pub async fn get(State(state): State<AppState>) -> Json<Environment> {
    Json(state.fleet.environment())
}

/// Sets the sea state: a whole `Environment` (a field left out takes its default: 0, and a leeway
/// of 0.03; an unknown field is a 422 `invalid_body`). Out of range is a 422 `invalid_input`
/// naming the field, and nothing changes: every speed, amplitude, deviation, period and time
/// constant ≥ 0; `current.speed_mps + current.tidal_amplitude_mps` ≤ 3;
/// `wind.speed_mps + 3 · wind.gust_std_mps` ≤ 40; `leeway` within 0–0.1;
/// `current.tidal_period_s` > 0 when `current.tidal_amplitude_mps` > 0; `wind.gust_tau_s` > 0
/// when `wind.gust_std_mps` > 0. Every robot sails in it within a few control periods (each
/// worker is sent it once; a worker restarted later starts in it); setting the one in force
/// changes nothing. It is not stored: a mothership that restarts starts in the sea state of its
/// command line again.
#[utoipa::path(put, path = "/api/v1/environment", tag = "environment", operation_id = "put_environment",
    security(("bearer" = [])),
    request_body(content = Environment, description = "the new sea state, whole"),
    responses(
        (status = 200, description = "the sea state now in force", body = Environment),
        (status = 400, description = "not JSON", body = ErrorBody),
        (status = 401, description = "no or wrong token", body = ErrorBody),
        (status = 422, description = "`invalid_body`: a wrong type or an unknown field; \
            `invalid_input`: a value out of range (the message names the field)", body = ErrorBody)))]
pub async fn put(
    State(state): State<AppState>,
    _auth: WriteAuth,
    ApiJson(body): ApiJson<serde_json::Value>,
) -> Result<Json<Environment>, ApiError> {
    // `current` and `wind` are objects: serde's derived structs also take an array of their
    // fields in order, which the OpenAPI document does not allow
    for part in ["current", "wind"] {
        if body.get(part).is_some_and(serde_json::Value::is_array) {
            return Err(not_an_object(part, "an array"));
        }
    }
    let env: Environment = deserialize_json(body)?;
    state.fleet.set_environment(env)?;
    tracing::info!(sea = ?env, "sea state set");
    Ok(Json(env))
}
