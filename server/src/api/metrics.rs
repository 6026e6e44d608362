//! `/healthz` and `/metrics` (Prometheus text format 0.0.4).
//!
//! Metric names: `skimmer_robots{health}`, `skimmer_robots_up`, `skimmer_states_received_total`,
//! `skimmer_states_per_second`, `skimmer_state_batches_rejected_total`,
//! `skimmer_fleet_missed_wakes_total`,
//! `skimmer_control_steps_total`,
//! `skimmer_control_deadline_misses_total`, `skimmer_missions{status}`,
//! `skimmer_ws_clients`, `skimmer_ws_frames_sent_total`, `skimmer_ws_clients_stalled_total`,
//! `skimmer_ws_events_skipped_total`, `skimmer_ws_clients_refused_total`,
//! `skimmer_http_connections`, `skimmer_http_connections_refused_total`,
//! `skimmer_http_connections_timed_out_total`, `skimmer_http_body_timeouts_total`,
//! `skimmer_fleet_min_separation_m`, `skimmer_fleet_near_misses_total`,
//! `skimmer_fleet_contacts_total`, `skimmer_fleet_safety_distance_m`,
//! `skimmer_remote_frames_received_total`, `skimmer_remote_frames_sent_total`,
//! `skimmer_remote_frames_dropped_total{reason}`, `skimmer_remote_events_replayed_total`,
//! `skimmer_remote_commands_resent_total`, `skimmer_remote_commands_expired_total`,
//! `skimmer_remote_joins_total`.

use std::fmt::Write;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

use axum::Json;
use axum::extract::State;
use axum::http::header::CONTENT_TYPE;
use axum::response::IntoResponse;
use serde::Serialize;

use super::AppState;
use crate::fleet::{FleetHandle, Health};

/// Counters kept by the API.
#[derive(Debug, Default)]
pub struct Metrics {
    /// WebSocket clients connected
    pub ws_clients: AtomicI64,
    /// WebSocket messages sent
    pub ws_frames_sent: AtomicU64,
    /// WebSocket clients closed for stalling
    pub ws_clients_stalled: AtomicU64,
    /// events skipped by lagging WebSocket clients
    pub ws_events_skipped: AtomicU64,
    /// WebSocket clients refused at the limit (503)
    pub ws_clients_refused: AtomicU64,
    /// open HTTP connections (WebSockets included)
    pub http_connections: AtomicI64,
    /// connections refused at the connection limit
    pub http_connections_refused: AtomicU64,
    /// connections closed by the header read or idle timeout
    pub http_connections_timed_out: AtomicU64,
    /// requests answered 408: the body did not arrive within the body read timeout
    pub http_body_timeouts: AtomicU64,
    /// states ingested per second over the last second, as f64 bits
    pub states_per_s_bits: AtomicU64,
}

impl Metrics {
    /// Samples the fleet's state counter once a second into `states_per_s`.
    pub fn spawn_rate_sampler(self: &std::sync::Arc<Self>, fleet: FleetHandle) {
        let me = std::sync::Arc::clone(self);
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
            let mut last: Option<(u64, tokio::time::Instant)> = None;
            loop {
                tick.tick().await;
                if std::sync::Arc::strong_count(&me) == 1 {
                    return; // the app is gone
                }
                let n = fleet.snapshot.borrow().states_received;
                let now = tokio::time::Instant::now();
                if let Some((n0, t0)) = last {
                    let dt = now.duration_since(t0).as_secs_f64().max(1e-3);
                    let rate = n.saturating_sub(n0) as f64 / dt;
                    me.states_per_s_bits
                        .store(rate.to_bits(), Ordering::Relaxed);
                }
                last = Some((n, now));
            }
        });
    }
}

/// Liveness.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Healthz {
    /// `ok`, or `degraded` while the store cannot write (its writes are held back and retried;
    /// new missions and cancels are refused with 503 `storage_unavailable`)
    pub status: String,
    /// why it is degraded
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// store writes waiting to be written
    pub store_backlog_rows: u64,
    /// robots with health `up`
    pub robots_up: usize,
    /// robots in the fleet
    pub robots: usize,
}

/// Liveness and robot count.
#[utoipa::path(get, path = "/api/v1/healthz", tag = "meta",
    responses((status = 200, description = "alive", body = Healthz)))]
pub async fn healthz(State(state): State<AppState>) -> Json<Healthz> {
    let snap = state.fleet.snapshot.borrow().clone();
    let reason = state.store_health.degraded();
    Json(Healthz {
        status: if reason.is_some() { "degraded" } else { "ok" }.into(),
        reason,
        store_backlog_rows: state.store_health.backlog_rows(),
        robots_up: snap
            .robots
            .iter()
            .filter(|r| r.health == Health::Up)
            .count(),
        robots: state.fleet.robots.len(),
    })
}

/// Prometheus metrics.
#[utoipa::path(get, path = "/api/v1/metrics", tag = "meta",
    responses((status = 200, description = "Prometheus text format", content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    let snap = state.fleet.snapshot.borrow().clone();
    let m = &state.metrics;
    let count = |h: Health| snap.robots.iter().filter(|r| r.health == h).count();
    let (up, lost) = (count(Health::Up), count(Health::Lost));
    let starting = state.fleet.robots.len() - up - lost;
    let mut s = String::with_capacity(2048);
    let health = [("starting", starting), ("up", up), ("lost", lost)];
    labelled(
        &mut s,
        "skimmer_robots",
        "Robots by link health.",
        "health",
        health,
    );
    let load = |a: &AtomicU64| a.load(Ordering::Relaxed).to_string();
    let states_per_s = f64::from_bits(m.states_per_s_bits.load(Ordering::Relaxed));
    #[rustfmt::skip]
    let series: [(&str, &str, &str, String); 9] = [
        ("skimmer_robots_up", "Robots whose states arrive.", "gauge", up.to_string()),
        ("skimmer_states_received_total", "State batches ingested.", "counter",
            snap.states_received.to_string()),
        ("skimmer_states_per_second", "State batches ingested per second, last second.",
            "gauge", states_per_s.to_string()),
        ("skimmer_state_batches_rejected_total",
            "State batches dropped whole: a robot mode this build does not know.", "counter",
            snap.bad_batches.to_string()),
        ("skimmer_fleet_missed_wakes_total",
            "Ticks at which a worker's samples were found without its wake-up.", "counter",
            snap.missed_wakes.to_string()),
        ("skimmer_control_steps_total", "Control steps reported by the workers.", "counter",
            snap.steps.to_string()),
        ("skimmer_control_deadline_misses_total",
            "Control-loop deadline misses reported by the workers.", "counter",
            snap.deadline_misses.to_string()),
        ("skimmer_ws_clients", "WebSocket telemetry clients connected.", "gauge",
            m.ws_clients.load(Ordering::Relaxed).to_string()),
        ("skimmer_http_connections", "Open HTTP connections, WebSockets included.", "gauge",
            m.http_connections.load(Ordering::Relaxed).to_string()),
    ];
    for (name, help, kind, v) in &series {
        single(&mut s, name, help, kind, v);
    }
    let missions = state.missions.counts();
    let missions = missions.iter().map(|(st, n)| (st.as_str(), *n));
    labelled(
        &mut s,
        "skimmer_missions",
        "Missions by status.",
        "status",
        missions,
    );
    #[rustfmt::skip]
    let ws: [(&str, &str, String); 7] = [
        ("skimmer_ws_frames_sent_total", "WebSocket messages sent.", load(&m.ws_frames_sent)),
        ("skimmer_ws_clients_stalled_total", "WebSocket clients closed for stalling.",
            load(&m.ws_clients_stalled)),
        ("skimmer_ws_events_skipped_total", "Events skipped by lagging WebSocket clients.",
            load(&m.ws_events_skipped)),
        ("skimmer_ws_clients_refused_total",
            "WebSocket clients refused (503) at the telemetry client limit.",
            load(&m.ws_clients_refused)),
        ("skimmer_http_connections_refused_total",
            "Connections closed at once at the connection limit.",
            load(&m.http_connections_refused)),
        ("skimmer_http_connections_timed_out_total",
            "Connections closed by the header read or idle timeout.",
            load(&m.http_connections_timed_out)),
        ("skimmer_http_body_timeouts_total",
            "Requests answered 408: the body did not arrive within the body read timeout.",
            load(&m.http_body_timeouts)),
    ];
    for (name, help, v) in &ws {
        single(&mut s, name, help, "counter", v);
    }
    store_series(&mut s, &state.store_health);
    separation_series(&mut s, &snap);
    remote_series(&mut s, &state.fleet.link_stats);
    ([(CONTENT_TYPE, "text/plain; version=0.0.4")], s)
}

/// The store's failures and backlog.
fn store_series(s: &mut String, store: &crate::store::StoreHealth) {
    #[rustfmt::skip]
    let series: [(&str, &str, &str, u64); 3] = [
        ("skimmer_store_failures_total", "Store writes that failed (each retry counts).",
            "counter", store.failures_total()),
        ("skimmer_store_backlog_rows", "Store writes held back, waiting to be written.", "gauge",
            store.backlog_rows()),
        ("skimmer_store_dropped_rows_total",
            "Events and track samples dropped from a full store backlog.", "counter",
            store.dropped_rows()),
    ];
    for (name, help, kind, v) in &series {
        single(s, name, help, kind, &v.to_string());
    }
}

/// How close the robots' hulls have come (`world::traffic`).
fn separation_series(s: &mut String, snap: &crate::fleet::FleetSnapshot) {
    let f = &snap.separation;
    // no two hulls within the measured range yet: NaN, as Prometheus has no "none"
    let min = f
        .min_separation_m
        .map_or("NaN".to_string(), |m| m.to_string());
    #[rustfmt::skip]
    let series: [(&str, &str, &str, String); 4] = [
        ("skimmer_fleet_min_separation_m",
            "Closest two robots' hulls have come since start [m]; NaN: none within 13.7 m.",
            "gauge", min),
        ("skimmer_fleet_near_misses_total",
            "Episodes of two hulls closer than the safety distance (contacts included).",
            "counter", f.near_misses.to_string()),
        ("skimmer_fleet_contacts_total", "Episodes of two hulls touching.", "counter",
            f.contacts.to_string()),
        ("skimmer_fleet_safety_distance_m", "The safety distance between hulls [m].", "gauge",
            snap.safety_distance_m.to_string()),
    ];
    for (name, help, kind, v) in &series {
        single(s, name, help, kind, v);
    }
}

/// The link to robots on other hosts (`fleet::remote`; zeros without one).
fn remote_series(s: &mut String, l: &crate::fleet::remote::LinkStats) {
    let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
    let _ = writeln!(
        s,
        "# HELP skimmer_remote_frames_dropped_total Frames from remote workers dropped, by reason."
    );
    let _ = writeln!(s, "# TYPE skimmer_remote_frames_dropped_total counter");
    for (reason, c) in [
        ("foreign", &l.dropped_foreign),
        ("too_new", &l.dropped_too_new),
        ("too_old", &l.dropped_too_old),
        ("malformed", &l.dropped_malformed),
        ("overflow", &l.dropped_overflow),
    ] {
        let _ = writeln!(
            s,
            "skimmer_remote_frames_dropped_total{{reason=\"{reason}\"}} {}",
            load(c)
        );
    }
    #[rustfmt::skip]
    let series: [(&str, &str, &AtomicU64); 6] = [
        ("skimmer_remote_frames_received_total", "Frames from remote workers.", &l.frames_in),
        ("skimmer_remote_frames_sent_total", "Frames to remote workers.", &l.frames_out),
        ("skimmer_remote_events_replayed_total",
            "Remote workers' events that arrived again after a cut (taken once).",
            &l.events_replayed),
        ("skimmer_remote_commands_resent_total",
            "Commands sent again to remote workers, not yet acknowledged.", &l.commands_resent),
        ("skimmer_remote_commands_expired_total",
            "Commands to remote workers given up unacknowledged (too old, or a restarted worker).",
            &l.commands_expired),
        ("skimmer_remote_joins_total", "Remote worker sessions begun.", &l.joins),
    ];
    for (name, help, c) in series {
        single(s, name, help, "counter", &load(c).to_string());
    }
}

/// One series without labels, with its HELP and TYPE lines.
fn single(s: &mut String, name: &str, help: &str, kind: &str, v: &str) {
    let _ = writeln!(s, "# HELP {name} {help}");
    let _ = writeln!(s, "# TYPE {name} {kind}");
    let _ = writeln!(s, "{name} {v}");
}

/// A gauge with one label, one line per value.
fn labelled<'a>(
    s: &mut String,
    name: &str,
    help: &str,
    label: &str,
    values: impl IntoIterator<Item = (&'a str, usize)>,
) {
    let _ = writeln!(s, "# HELP {name} {help}");
    let _ = writeln!(s, "# TYPE {name} gauge");
    for (v, n) in values {
        let _ = writeln!(s, "{name}{{{label}=\"{v}\"}} {n}");
    }
}
