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
use skimmer_proto::sea::Environment;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use crate::api::{self, AppState, metrics::Metrics, telemetry::Hub};
use crate::fleet::{FleetEvent, FleetHandle};
use crate::http::HttpLimits;
use crate::mission::{MissionConfig, Missions};
use crate::store::{Retention, Store};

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
    /// what the store keeps (applied at start and every [`HOUSEKEEPING_PERIOD`])
    pub retention: Retention,
    /// most plans computed at once (`POST /plan` and `POST /missions`); past it, 503 `busy`
    /// with `Retry-After` (default: [`default_max_concurrent_plans`])
    pub max_concurrent_plans: usize,
    /// timeouts and limits on slow and many clients (see [`crate::http`])
    pub http: HttpLimits,
    /// the sea state at start (`--current`, `--wind`, …; default still water): [`build`] sets
    /// the fleet's to it. It is not stored: `PUT /environment` changes it until the mothership
    /// stops, and the next one starts in its own.
    pub environment: Environment,
    /// the basemap the dashboard draws under missions in WGS 84 (`--tiles`; default none)
    pub basemap: Option<Arc<crate::basemap::Basemap>>,
    /// the dock's unloading berths, for the plans' schedules that name none (`PlannerParams::berths`)
    pub berths: u32,
}

/// The default cap on concurrent plans: the number of cores, at least 1 (a plan is one core busy
/// for up to about a second; more at once would only queue for the cores the robots' control
/// threads need).
pub fn default_max_concurrent_plans() -> usize {
    std::thread::available_parallelism().map_or(2, std::num::NonZero::get)
}

/// How often the retention policy runs.
pub const HOUSEKEEPING_PERIOD: Duration = Duration::from_secs(3600);

impl AppConfig {
    /// Defaults with a token and a database file.
    pub fn new(token: impl Into<String>, db_path: impl Into<PathBuf>) -> AppConfig {
        AppConfig {
            token: token.into(),
            db_path: db_path.into(),
            body_limit_bytes: api::error::DEFAULT_BODY_LIMIT_BYTES,
            ws_send_timeout: Duration::from_secs(10),
            mission: MissionConfig::default(),
            retention: Retention::default(),
            max_concurrent_plans: default_max_concurrent_plans(),
            berths: 0,
            http: HttpLimits::default(),
            environment: Environment::default(),
            basemap: None,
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
        config.max_concurrent_plans >= 1
            && config.http.max_connections >= 1
            && config.http.max_ws_clients >= 1,
        "the plan, connection and WebSocket client limits must be at least 1"
    );
    // the fleet checks it (and leaves the one in force when it is the same)
    fleet
        .set_environment(config.environment)
        .context("the sea state")?;
    let store = Store::open(&config.db_path)
        .with_context(|| format!("opening the store {}", config.db_path.display()))?;
    let missions = Missions::load(store.clone(), fleet.clone(), config.mission.clone())
        .await
        .context("loading missions")?;
    let (stop, stop_rx) = watch::channel(false);
    let manager = tokio::spawn(missions.clone().run(mission_events, stop_rx.clone()));
    tokio::spawn(housekeeping(store.clone(), config.retention, stop_rx));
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
        store_health: store.health().clone(),
        plan_slots: Arc::new(tokio::sync::Semaphore::new(config.max_concurrent_plans)),
        ws_slots: api::telemetry::WsSlots::new(config.http.max_ws_clients),
        basemap: config.basemap.clone(),
        berths: config.berths,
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

/// Applies the retention policy at start and every [`HOUSEKEEPING_PERIOD`] until `stop`.
async fn housekeeping(store: Store, policy: Retention, mut stop: watch::Receiver<bool>) {
    let mut every = tokio::time::interval(HOUSEKEEPING_PERIOD);
    loop {
        tokio::select! {
            _ = stop.changed() => return,
            _ = every.tick() => {}
        }
        let now_ms = (skimmer_proto::shm::unix_ns() / 1_000_000) as i64;
        match store.housekeep(policy, now_ms).await {
            Ok(h) if h != crate::store::Housekept::default() => tracing::info!(
                tracks_thinned = h.tracks_thinned,
                tracks_dropped = h.tracks_dropped,
                events_dropped = h.events_dropped,
                "housekeeping"
            ),
            Ok(_) => {}
            Err(e) => tracing::warn!(error = %e, "housekeeping skipped"),
        }
    }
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
