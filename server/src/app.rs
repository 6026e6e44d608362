//! The mothership's service: store, mission manager and API wired together.
//!
//! ```text
//! let (handle, backend, mission_events) = fleet::channels(robots);
//! // … start the fleet backend with `backend` …
//! let (router, app) = app::build(config, handle, mission_events).await?;
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:8080").await?;
//! app::serve(listener, router, app.serving(), shutdown_signal).await?;
//! app.shutdown().await;
//! ```

use std::future::Future;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use crate::api::{self, AppState, metrics::Metrics, telemetry::Hub};
use crate::fleet::{FleetEvent, FleetHandle};
use crate::http::HttpLimits;
use crate::mission::{MissionConfig, Missions};
use crate::store::Store;

/// How the service is set up.
#[derive(Debug, Clone)]
pub struct AppConfig {
    /// bearer token for writes (must not be empty; never logged)
    pub token: String,
    /// the SQLite database file (created if absent)
    pub db_path: PathBuf,
    /// request body limit [bytes] (default 8 MiB)
    pub body_limit_bytes: usize,
    /// a WebSocket client that cannot be sent to for this long is closed (default 10 s)
    pub ws_send_timeout: Duration,
    /// mission manager tuning
    pub mission: MissionConfig,
    /// timeouts and limits on slow and many clients (see [`crate::http`])
    pub http: HttpLimits,
}

impl AppConfig {
    /// Defaults with a token and a database file.
    pub fn new(token: impl Into<String>, db_path: impl Into<PathBuf>) -> AppConfig {
        AppConfig {
            token: token.into(),
            db_path: db_path.into(),
            body_limit_bytes: api::error::DEFAULT_BODY_LIMIT_BYTES,
            ws_send_timeout: Duration::from_secs(10),
            mission: MissionConfig::default(),
            http: HttpLimits::default(),
        }
    }
}

/// The running service's handles.
#[derive(Debug)]
pub struct App {
    /// shared with the handlers
    pub state: AppState,
    /// the store
    pub store: Store,
    manager: JoinHandle<()>,
    stop: watch::Sender<bool>,
    http: HttpLimits,
}

/// What [`serve`] needs of the app: its limits and its counters.
#[derive(Debug, Clone)]
pub struct Serving {
    /// timeouts and limits
    pub limits: HttpLimits,
    /// where the connection counters go
    pub metrics: Arc<Metrics>,
}

impl App {
    /// The limits and counters to serve this app's router with.
    pub fn serving(&self) -> Serving {
        Serving {
            limits: self.http.clone(),
            metrics: Arc::clone(&self.state.metrics),
        }
    }

    /// Stops the mission manager (its last progress is written) and closes the store.
    pub async fn shutdown(self) {
        let _ = self.stop.send(true);
        let _ = self.manager.await;
        self.store.close().await;
    }
}

/// Opens the store, resumes unfinished missions, starts the mission manager (which consumes
/// `mission_events`) and builds the router.
pub async fn build(
    config: AppConfig,
    fleet: FleetHandle,
    mission_events: mpsc::UnboundedReceiver<FleetEvent>,
) -> anyhow::Result<(axum::Router, App)> {
    anyhow::ensure!(!config.token.is_empty(), "the API token must not be empty");
    anyhow::ensure!(
        config.http.max_connections >= 1 && config.http.max_ws_clients >= 1,
        "the connection and WebSocket client limits must be at least 1"
    );
    let store = Store::open(&config.db_path)
        .with_context(|| format!("opening the store {}", config.db_path.display()))?;
    let missions = Missions::load(store.clone(), fleet.clone(), config.mission.clone())
        .await
        .context("loading missions")?;
    let (stop, stop_rx) = watch::channel(false);
    let manager = tokio::spawn(missions.clone().run(mission_events, stop_rx));
    let metrics = Arc::new(Metrics::default());
    metrics.spawn_rate_sampler(fleet.clone());
    let hub = Hub::new(fleet.clone(), &missions);
    let ids: Vec<String> = fleet.robots.iter().map(|r| r.id.clone()).collect();
    let doc = api::openapi::document_for_fleet(&api::openapi_document(), &ids)
        .context("serialising the OpenAPI document")?;
    let openapi_json: Arc<str> = doc.to_string().into();
    let state = AppState {
        missions,
        fleet,
        token: config.token.as_str().into(),
        metrics,
        hub,
        openapi_json,
        ws_send_timeout: config.ws_send_timeout,
        ws_slots: api::telemetry::WsSlots::new(config.http.max_ws_clients),
    };
    let body_timeout = api::error::BodyTimeout {
        timeout: config.http.body_read_timeout,
        metrics: Arc::clone(&state.metrics),
    };
    let router = api::router(state.clone(), config.body_limit_bytes)
        .layer(axum::Extension(body_timeout))
        .merge(crate::web::router());
    Ok((
        router,
        App {
            state,
            store,
            manager,
            stop,
            http: config.http,
        },
    ))
}

/// Serves `router` on `listener` with the app's limits ([`App::serving`]) until `shutdown`
/// completes (then requests in flight finish; see [`crate::http`]).
pub async fn serve(
    listener: tokio::net::TcpListener,
    router: axum::Router,
    serving: Serving,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    crate::http::serve(listener, router, serving.limits, serving.metrics, shutdown)
        .await
        .context("serving the API")
}
