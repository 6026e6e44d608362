//! `/robots`.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde::Serialize;
use skimmer_proto::RobotSpec;

use super::AppState;
use super::auth::WriteAuth;
use super::error::{ApiError, ErrorBody, IdPath};
use crate::fleet::{FleetError, Link, RobotTelemetry};
use crate::mission::{OperatorCommand, RobotAssignment};

/// A robot: spec, latest state, and what it does for the missions.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RobotInfo {
    /// robot id
    pub id: String,
    /// its spec
    pub spec: RobotSpec,
    /// `starting`, `up` or `lost`; `starting` before its first state
    pub health: String,
    /// `local`: a worker process of this host, over shared memory; `remote`: a worker on
    /// another host, over the network (`mothership --remote-worker`)
    pub link: Link,
    /// latest state (absent before the first); fields as in the WebSocket state frame
    #[schema(value_type = Option<Object>)]
    pub state: Option<RobotTelemetry>,
    /// current run and mission
    pub assignment: RobotAssignment,
}

/// A command handed to a robot.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct CommandAccepted {
    /// robot id
    pub robot_id: String,
    /// `pause`, `resume` or `return`
    pub command: String,
}

fn info(state: &AppState, spec: &RobotSpec) -> RobotInfo {
    let snap = state.fleet.snapshot.borrow().clone();
    // the snapshot keeps the fleet's order: try that slot before searching
    let t = state
        .fleet
        .index_of(&spec.id)
        .and_then(|i| snap.robots.get(i))
        .filter(|r| r.robot_id == spec.id)
        .or_else(|| snap.robots.iter().find(|r| r.robot_id == spec.id))
        .cloned();
    let health = t.as_ref().map_or("starting".to_string(), |t| {
        serde_json::to_value(t.health)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    });
    RobotInfo {
        id: spec.id.clone(),
        spec: spec.clone(),
        health,
        link: t.as_ref().map_or(Link::Local, |t| t.link),
        state: t,
        assignment: state.missions.assignment(&spec.id),
    }
}

/// Every robot.
#[utoipa::path(get, path = "/api/v1/robots", tag = "robots",
    responses((status = 200, description = "robots", body = Vec<RobotInfo>)))]
pub async fn list(State(state): State<AppState>) -> Json<Vec<RobotInfo>> {
    Json(state.fleet.robots.iter().map(|r| info(&state, r)).collect())
}

/// One robot: latest state, health, current run.
#[utoipa::path(get, path = "/api/v1/robots/{id}", tag = "robots",
    params(("id" = String, Path, description = "robot id")),
    responses(
        (status = 200, description = "the robot", body = RobotInfo),
        (status = 404, description = "no such robot", body = ErrorBody)))]
pub async fn get(
    State(state): State<AppState>,
    IdPath(id): IdPath,
) -> Result<Json<RobotInfo>, ApiError> {
    let spec = state
        .fleet
        .robot(&id)
        .ok_or_else(|| FleetError::UnknownRobot(id.clone()))?;
    Ok(Json(info(&state, spec)))
}

fn command(
    state: &AppState,
    id: String,
    cmd: OperatorCommand,
) -> Result<(StatusCode, Json<CommandAccepted>), ApiError> {
    state.missions.command(&id, cmd)?;
    Ok((
        StatusCode::ACCEPTED,
        Json(CommandAccepted {
            robot_id: id,
            command: cmd.as_str().into(),
        }),
    ))
}

/// Holds the robot where it is (its run stays its own).
#[utoipa::path(post, path = "/api/v1/robots/{id}/pause", tag = "robots",
    params(("id" = String, Path, description = "robot id")), security(("bearer" = [])),
    responses(
        (status = 202, description = "sent", body = CommandAccepted),
        (status = 401, description = "no or wrong token", body = ErrorBody),
        (status = 404, description = "no such robot", body = ErrorBody)))]
pub async fn pause(
    State(state): State<AppState>,
    _auth: WriteAuth,
    IdPath(id): IdPath,
) -> Result<(StatusCode, Json<CommandAccepted>), ApiError> {
    command(&state, id, OperatorCommand::Pause)
}

/// Resumes a paused robot, and releases one held at home by `return`.
#[utoipa::path(post, path = "/api/v1/robots/{id}/resume", tag = "robots",
    params(("id" = String, Path, description = "robot id")), security(("bearer" = [])),
    responses(
        (status = 202, description = "sent", body = CommandAccepted),
        (status = 401, description = "no or wrong token", body = ErrorBody),
        (status = 404, description = "no such robot", body = ErrorBody)))]
pub async fn resume(
    State(state): State<AppState>,
    _auth: WriteAuth,
    IdPath(id): IdPath,
) -> Result<(StatusCode, Json<CommandAccepted>), ApiError> {
    command(&state, id, OperatorCommand::Resume)
}

/// Sends the robot home and holds it there (no new runs until `resume`); the unswept rest of its
/// run is queued for another robot.
#[utoipa::path(post, path = "/api/v1/robots/{id}/return", tag = "robots",
    params(("id" = String, Path, description = "robot id")), security(("bearer" = [])),
    responses(
        (status = 202, description = "sent", body = CommandAccepted),
        (status = 401, description = "no or wrong token", body = ErrorBody),
        (status = 404, description = "no such robot", body = ErrorBody)))]
pub async fn go_home(
    State(state): State<AppState>,
    _auth: WriteAuth,
    IdPath(id): IdPath,
) -> Result<(StatusCode, Json<CommandAccepted>), ApiError> {
    command(&state, id, OperatorCommand::Return)
}
