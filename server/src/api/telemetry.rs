//! WebSocket `/api/v1/telemetry?hz=20&robots=r1,r2`.
//!
//! Frames:
//! - `{"type": "state", "t": <unix s>, "seq": n, "robots": [<RobotTelemetry>, ...]}` at the
//!   client's rate (`hz`, 1..=100, default 20): every robot's latest state (or those in
//!   `robots`), every field (or those in `fields`, e.g. `fields=x,y,theta,mode`); with
//!   `format=binary` the state frames are binary messages instead, in the fixed little-endian
//!   layout of [`super::frame`] (a fifth of the bytes with every field: what the dashboard asks for);
//! - `{"type": "event", "t": <unix s>, "source": "robot" | "mission", "event": {"kind": ...}}` (JSON
//!   text in either format) as
//!   events happen (robot events: `run_started`, `waypoint_reached`, `run_finished`,
//!   `robot_lost`, ...; mission events: `mission_status`, `run_status`, `run_requeued`). A filtered
//!   client gets the events of its robots and every mission event.
//!
//! State frames of a rate, format and field set are serialised once, by one task for all the
//! clients that ask for them, into a `watch` channel
//! (latest wins): a slow client skips frames and never holds back the others or the fleet.
//! Events are serialised once into a `broadcast`; a client that lags past its buffer skips them.
//! A client that cannot be sent to for `ws_send_timeout` (10 s by default) is closed.
//!
//! At most `max_ws_clients` clients (64 by default, `mothership --max-ws-clients`) are served at
//! once: past it the request is a 503 JSON error (`unavailable`, with `Retry-After: 1`) before
//! the upgrade, counted in `skimmer_ws_clients_refused_total`.

use std::collections::{HashMap, HashSet};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::extract::ws::{Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{RawQuery, State};
use axum::response::{IntoResponse, Response};
use futures_util::{SinkExt, StreamExt};
use serde::Serialize;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, broadcast, watch};

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::frame::{self, FieldSet, Format};
use super::metrics::Metrics;
use crate::fleet::{FleetEvent, FleetHandle, RobotTelemetry};
use crate::mission::Missions;

/// Default and largest client rate [Hz].
pub const DEFAULT_HZ: u32 = 20;
/// Largest client rate [Hz].
pub const MAX_HZ: u32 = 100;

/// Wall clock [s since the Unix epoch], from the one clock helper every process uses.
fn now_s() -> f64 {
    skimmer_proto::shm::unix_ns() as f64 * 1e-9
}

#[derive(Serialize)]
struct StateFrame<'a> {
    r#type: &'static str,
    t: f64,
    seq: u64,
    robots: Vec<frame::Selected<'a>>,
}

#[derive(Serialize)]
struct EventFrame<'a, E: Serialize> {
    r#type: &'static str,
    t: f64,
    source: &'static str,
    event: &'a E,
}

/// An event frame and the robot it concerns (for filtered clients).
pub type EventMsg = (Option<String>, Utf8Bytes);

/// What a shared state-frame task makes: its rate [Hz], format and fields.
type FrameKind = (u32, Format, FieldSet);

/// The latest state frame of a kind (`None` before the first).
type Latest = watch::Receiver<Option<Message>>;

/// The shared state-frame broadcasters (one per kind asked for) and the event broadcaster.
#[derive(Debug)]
pub struct Hub {
    fleet: FleetHandle,
    rates: Mutex<HashMap<FrameKind, watch::Sender<Option<Message>>>>,
    events: broadcast::Sender<EventMsg>,
}

fn robot_of(e: &FleetEvent) -> &str {
    match e {
        FleetEvent::RobotUp { robot_id }
        | FleetEvent::RobotLost { robot_id, .. }
        | FleetEvent::RunStarted { robot_id, .. }
        | FleetEvent::WaypointReached { robot_id, .. }
        | FleetEvent::RunFinished { robot_id, .. }
        | FleetEvent::HopperFull { robot_id, .. }
        | FleetEvent::NearMiss { robot_id, .. }
        | FleetEvent::Paused { robot_id }
        | FleetEvent::Resumed { robot_id }
        | FleetEvent::Aborted { robot_id, .. }
        | FleetEvent::LinkLost { robot_id }
        | FleetEvent::LinkRestored { robot_id }
        | FleetEvent::CommandRejected { robot_id, .. } => robot_id,
    }
}

impl Hub {
    /// The hub; spawns the event serialiser (ends with the fleet's and missions' channels).
    pub fn new(fleet: FleetHandle, missions: &Missions) -> Arc<Hub> {
        let (events, _) = broadcast::channel(1024);
        let hub = Arc::new(Hub {
            fleet: fleet.clone(),
            rates: Mutex::new(HashMap::new()),
            events: events.clone(),
        });
        let mut fleet_rx = fleet.events.subscribe();
        let mut mission_rx = missions.subscribe();
        tokio::spawn(async move {
            loop {
                let msg = tokio::select! {
                    e = fleet_rx.recv() => match e {
                        Ok(e) => {
                            let f = EventFrame { r#type: "event", t: now_s(), source: "robot", event: &e };
                            serde_json::to_string(&f).ok().map(|s| (Some(robot_of(&e).to_string()), s))
                        }
                        Err(broadcast::error::RecvError::Lagged(_)) => None,
                        Err(broadcast::error::RecvError::Closed) => break,
                    },
                    e = mission_rx.recv() => match e {
                        Ok(e) => {
                            let f = EventFrame { r#type: "event", t: now_s(), source: "mission", event: &e };
                            serde_json::to_string(&f).ok().map(|s| (None, s))
                        }
                        Err(broadcast::error::RecvError::Lagged(_)) => None,
                        Err(broadcast::error::RecvError::Closed) => break,
                    },
                };
                if let Some((robot, s)) = msg {
                    let _ = events.send((robot, Utf8Bytes::from(s)));
                }
            }
        });
        hub
    }

    /// State frames of `kind` for every robot: one shared task per kind, stopped when its last
    /// client leaves.
    fn frames(self: &Arc<Self>, kind: FrameKind) -> Latest {
        let mut rates = self.rates.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(tx) = rates.get(&kind) {
            return tx.subscribe();
        }
        let (tx, rx) = watch::channel(None);
        rates.insert(kind, tx.clone());
        let hub = Arc::clone(self);
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / kind.0 as f64));
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            let mut seq = 0;
            loop {
                tick.tick().await;
                if tx.receiver_count() == 0 {
                    let mut rates = hub.rates.lock().unwrap_or_else(|e| e.into_inner());
                    if tx.receiver_count() == 0 {
                        rates.remove(&kind);
                        return;
                    }
                }
                seq += 1;
                tx.send_replace(Some(state_frame(&hub.fleet, None, kind, seq)));
            }
        });
        rx
    }

    /// State frames of `kind` for some robots: a task of the client's own.
    fn filtered_frames(&self, kind: FrameKind, robots: HashSet<String>) -> Latest {
        let (tx, rx) = watch::channel(None);
        let fleet = self.fleet.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / kind.0 as f64));
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            let mut seq = 0;
            while !tx.is_closed() {
                tick.tick().await;
                seq += 1;
                tx.send_replace(Some(state_frame(&fleet, Some(&robots), kind, seq)));
            }
        });
        rx
    }
}

/// The state frame of `kind` from the fleet's latest snapshot.
fn state_frame(
    fleet: &FleetHandle,
    only: Option<&HashSet<String>>,
    (_, format, fields): FrameKind,
    seq: u64,
) -> Message {
    let snap = fleet.snapshot.borrow().clone();
    let robots: Vec<&RobotTelemetry> = snap
        .robots
        .iter()
        .filter(|r| only.is_none_or(|o| o.contains(&r.robot_id)))
        .collect();
    match format {
        Format::Binary => Message::Binary(frame::binary(&robots, fields, now_s(), seq).into()),
        Format::Json => {
            let frame = StateFrame {
                r#type: "state",
                t: now_s(),
                seq,
                robots: robots
                    .into_iter()
                    .map(|r| frame::Selected(r, fields))
                    .collect(),
            };
            Message::Text(Utf8Bytes::from(
                serde_json::to_string(&frame).unwrap_or_default(),
            ))
        }
    }
}

/// The WebSocket client slots: a client holds one from before its upgrade to its end.
#[derive(Debug, Clone)]
pub struct WsSlots {
    slots: Arc<Semaphore>,
    max: usize,
}

impl WsSlots {
    /// `max` clients at most.
    pub fn new(max: usize) -> WsSlots {
        WsSlots {
            slots: Arc::new(Semaphore::new(max)),
            max,
        }
    }

    /// A slot, or the 503 to answer.
    fn take(&self) -> Result<OwnedSemaphorePermit, Response> {
        Arc::clone(&self.slots).try_acquire_owned().map_err(|_| {
            let mut r = ApiError::new(
                axum::http::StatusCode::SERVICE_UNAVAILABLE,
                "unavailable",
                format!(
                    "{} telemetry clients are connected, the most this server serves; retry later",
                    self.max
                ),
            )
            .into_response();
            r.headers_mut().insert(
                axum::http::header::RETRY_AFTER,
                axum::http::HeaderValue::from_static("1"),
            );
            r
        })
    }
}

/// Parsed `?hz=&robots=`.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryQuery {
    /// rate [Hz]
    pub hz: u32,
    /// robots, all when `None`
    pub robots: Option<HashSet<String>>,
    /// JSON or binary state frames
    pub format: Format,
    /// the robots' fields in the state frames
    pub fields: FieldSet,
}

/// A comma-separated query value, its commas percent-encoded or not.
fn comma_list(v: &str) -> String {
    v.replace("%2C", ",").replace("%2c", ",")
}

/// Parses the query; every problem is a 400 (before any upgrade).
pub fn parse_query(q: Option<&str>, fleet: &FleetHandle) -> Result<TelemetryQuery, ApiError> {
    let mut out = TelemetryQuery {
        hz: DEFAULT_HZ,
        robots: None,
        format: Format::Json,
        fields: FieldSet::ALL,
    };
    let mut seen = HashSet::new();
    for pair in q.unwrap_or("").split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        if !seen.insert(k.to_string()) {
            return Err(ApiError::bad_request(format!(
                "query parameter {k:?} given twice"
            )));
        }
        match k {
            "hz" => {
                out.hz = v
                    .parse::<u32>()
                    .ok()
                    .filter(|h| (1..=MAX_HZ).contains(h))
                    .ok_or_else(|| {
                        ApiError::bad_request(format!("hz must be an integer in 1..={MAX_HZ}"))
                    })?;
            }
            "robots" => {
                let v = comma_list(v);
                let mut set = HashSet::new();
                for id in v.split(',') {
                    if fleet.robot(id).is_none() {
                        return Err(ApiError::bad_request(format!("robots: no robot {id:?}")));
                    }
                    set.insert(id.to_string());
                }
                out.robots = Some(set);
            }
            "format" => {
                out.format = match v {
                    "json" => Format::Json,
                    "binary" => Format::Binary,
                    _ => {
                        return Err(ApiError::bad_request(format!(
                            "format must be json or binary, not {v:?}"
                        )));
                    }
                };
            }
            "fields" => {
                let v = comma_list(v);
                out.fields = FieldSet::parse(&v).map_err(ApiError::bad_request)?;
            }
            other => {
                return Err(ApiError::bad_request(format!(
                    "unknown query parameter {other:?} (hz, robots, format, fields)"
                )));
            }
        }
    }
    Ok(out)
}

/// Telemetry over WebSocket: state frames at `hz`, events as they happen (see the module doc).
#[utoipa::path(get, path = "/api/v1/telemetry", tag = "telemetry",
    params(
        ("hz" = Option<u32>, Query, minimum = 1, maximum = 100, description = "state frames per second, 1..=100 (default 20)"),
        ("robots" = Option<String>, Query, min_length = 1, pattern = r"^[^,]+(,[^,]+)*$",
            description = "comma-separated ids of the mothership's robots, at least one (omit it for all)"),
        ("format" = Option<String>, Query, pattern = "^(json|binary)$",
            description = "state frames as JSON text (`json`, the default) or in the binary layout of the README's Telemetry section (`binary`); events are JSON in either"),
        ("fields" = Option<String>, Query, pattern = "^(robot_id|worker_id|health|mode|x|y|theta|v_x|v_y|omega|v_ref|omega_ref|l_d|lookahead|u_left|u_right|trash_on_board_kg|capacity_kg|distance_m|energy_j|run_id|waypoint_index|waypoint_count|sim_time_s|publish_unix_ns|receive_unix_ns|current_estimate|drift_m)(,(robot_id|worker_id|health|mode|x|y|theta|v_x|v_y|omega|v_ref|omega_ref|l_d|lookahead|u_left|u_right|trash_on_board_kg|capacity_kg|distance_m|energy_j|run_id|waypoint_index|waypoint_count|sim_time_s|publish_unix_ns|receive_unix_ns|current_estimate|drift_m))*$",
            description = "comma-separated robot fields to send (JSON names; `robot_id` always comes), e.g. `x,y,theta,mode`; omit it for all")),
    responses(
        (status = 101, description = "WebSocket upgrade; JSON text frames (state frames binary with `format=binary`)"),
        (status = 400, description = "bad query, or not a WebSocket upgrade", body = ErrorBody),
        (status = 503, description = "as many telemetry clients as the server serves (`--max-ws-clients`) are connected", body = ErrorBody)))]
pub async fn telemetry(
    State(state): State<AppState>,
    RawQuery(q): RawQuery,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Response {
    let q = match parse_query(q.as_deref(), &state.fleet) {
        Ok(q) => q,
        Err(e) => return e.into_response(),
    };
    let ws = match ws {
        Ok(ws) => ws,
        Err(e) => {
            return ApiError::bad_request(format!("a WebSocket upgrade is expected: {e}"))
                .into_response();
        }
    };
    let slot = match state.ws_slots.take() {
        Ok(slot) => slot,
        Err(busy) => {
            state
                .metrics
                .ws_clients_refused
                .fetch_add(1, Ordering::Relaxed);
            return busy;
        }
    };
    let kind = (q.hz, q.format, q.fields);
    let frames = match &q.robots {
        None => state.hub.frames(kind),
        Some(r) => state.hub.filtered_frames(kind, r.clone()),
    };
    let events = state.hub.events.subscribe();
    let metrics = Arc::clone(&state.metrics);
    let timeout = state.ws_send_timeout;
    ws.max_message_size(64 * 1024)
        .on_upgrade(move |socket| async move {
            client(socket, frames, events, q.robots, timeout, metrics).await;
            drop(slot);
        })
}

async fn client(
    socket: WebSocket,
    mut frames: Latest,
    mut events: broadcast::Receiver<EventMsg>,
    robots: Option<HashSet<String>>,
    timeout: Duration,
    metrics: Arc<Metrics>,
) {
    metrics.ws_clients.fetch_add(1, Ordering::Relaxed);
    let (mut sink, mut stream) = socket.split();
    loop {
        let msg = tokio::select! {
            r = frames.changed() => {
                if r.is_err() { break; }
                let Some(f) = frames.borrow_and_update().clone() else { continue };
                f
            }
            e = events.recv() => match e {
                Ok((robot, f)) => {
                    if let (Some(only), Some(r)) = (&robots, &robot) && !only.contains(r) {
                        continue;
                    }
                    Message::Text(f)
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    metrics.ws_events_skipped.fetch_add(n, Ordering::Relaxed);
                    continue;
                }
                Err(broadcast::error::RecvError::Closed) => break,
            },
            m = stream.next() => match m {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(_)) => continue,
            },
        };
        match tokio::time::timeout(timeout, sink.send(msg)).await {
            Ok(Ok(())) => {
                metrics.ws_frames_sent.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Err(_)) => break,
            Err(_) => {
                metrics.ws_clients_stalled.fetch_add(1, Ordering::Relaxed);
                tracing::info!(?timeout, "telemetry client stalled; closing it");
                break;
            }
        }
    }
    metrics.ws_clients.fetch_sub(1, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_documented_fields_pattern_is_the_fields_list() {
        let doc = serde_json::to_value(crate::api::openapi_document()).unwrap();
        let params = doc["paths"]["/api/v1/telemetry"]["get"]["parameters"]
            .as_array()
            .unwrap();
        let fields = params.iter().find(|p| p["name"] == "fields").unwrap();
        let names = format!("robot_id|{}", frame::FIELDS.join("|"));
        assert_eq!(
            fields["schema"]["pattern"],
            format!("^({names})(,({names}))*$")
        );
    }
}
