//! The mothership process: fleet backend, service, demo, signals — what `mothership` runs.

use crate::app::{self, AppConfig};
use crate::fleet::{self, Health, shm as fleet_shm};
use crate::plan;
use anyhow::Context;
use skimmer_proto::{Fleet, PlanRequest, PlannerParams, RobotSpec};
use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// The example trash map `--demo` submits (three regions around the mothership at the origin).
pub const DEMO_MAP: &str = include_str!("../../examples/maps/demo.json");

/// Everything `mothership` needs to run.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// robots to spawn, `r1`…`rN`, one worker process each (unless `robots_per_worker` > 1)
    pub robots: usize,
    /// robots hosted by one worker process
    pub robots_per_worker: usize,
    /// API write token
    pub token: String,
    /// SQLite database
    pub db_path: PathBuf,
    /// worker `--time-scale`
    pub time_scale: f64,
    /// the `sim-worker` executable
    pub worker_bin: PathBuf,
    /// iceoryx2 instance name
    pub instance: String,
    /// where the robots wait: the mothership's position [m]
    pub mothership: [f64; 2],
    /// submit the demo map when the fleet is up
    pub demo: bool,
    /// extra arguments passed to every worker
    pub worker_args: Vec<String>,
    /// what the store keeps
    pub retention: crate::store::Retention,
    /// most plans computed at once (`AppConfig::max_concurrent_plans`)
    pub max_concurrent_plans: usize,
    /// timeouts and limits on slow and many clients
    pub http: crate::http::HttpLimits,
    /// the sea state the robots start in (`AppConfig::environment`)
    pub environment: skimmer_proto::sea::Environment,
    /// the basemap of `--tiles` (`AppConfig::basemap`)
    pub basemap: Option<std::sync::Arc<crate::basemap::Basemap>>,
    /// hulls closer than this are a near miss [m] (`world::traffic`)
    pub safety_distance_m: f64,
    /// the dock's unloading berths (`fleet::dock`; 0: none)
    pub berths: usize,
    /// relay the traffic to the robots' collision avoidance (`fleet::traffic`)
    pub avoidance: bool,
    /// runs whose lanes come this near lanes being swept wait (`mission::swaths`) [m]
    pub sweep_clearance_m: f64,
    /// no robot is sent out while one setting out or under way is this near it
    /// (`mission::dispatch`) [m]
    pub departure_clearance_m: f64,
    /// robots on other hosts (`fleet::remote`; `None`: none)
    pub remote: Option<RemoteSetup>,
}

/// The remote workers a mothership takes, and where it listens for them.
#[derive(Debug, Clone)]
pub struct RemoteSetup {
    /// Zenoh endpoint to listen on
    pub listen: String,
    /// their key file
    pub keys: PathBuf,
    /// (worker id, robots): a one-robot worker's robot is named as it, else `ID-1` … `ID-N`
    pub workers: Vec<(String, usize)>,
    /// silent this long, a remote worker is lost [s of sim time]
    pub lost_after_s: f64,
}

impl RemoteSetup {
    /// The robots of remote worker `(id, n)`.
    pub fn robot_ids(id: &str, n: usize) -> Vec<String> {
        if n == 1 {
            vec![id.to_string()]
        } else {
            (1..=n).map(|k| format!("{id}-{k}")).collect()
        }
    }
}

/// The mothership's robots: `r1`…`rN` with the default spec.
pub fn default_robots(n: usize) -> Vec<RobotSpec> {
    (1..=n)
        .map(|i| RobotSpec {
            id: format!("r{i}"),
            ..RobotSpec::default()
        })
        .collect()
}

/// The mothership's robots: its own `r1`…`rN`, then the remote workers' robots.
fn fleet_robots(config: &ServerConfig) -> Vec<RobotSpec> {
    let mut robots = default_robots(config.robots);
    for (id, n) in config.remote.iter().flat_map(|r| &r.workers) {
        robots.extend(
            RemoteSetup::robot_ids(id, *n)
                .into_iter()
                .map(|id| RobotSpec {
                    id,
                    ..RobotSpec::default()
                }),
        );
    }
    robots
}

fn fleet_config(
    config: &ServerConfig,
    robots: &[RobotSpec],
    epoch_unix_ns: u64,
) -> fleet_shm::ShmFleetConfig {
    let (local, remote) = robots.split_at(config.robots.min(robots.len()));
    let mut cfg = fleet_shm::ShmFleetConfig::one_robot_per_worker(
        &config.instance,
        config.worker_bin.clone(),
        local,
        config.mothership,
        config.time_scale,
    );
    if config.robots_per_worker > 1 {
        let per = config.robots_per_worker;
        cfg.workers = local
            .chunks(per)
            .enumerate()
            .map(|(w, chunk)| fleet_shm::WorkerSpec {
                worker_id: format!("w{}", w + 1),
                robots: chunk.to_vec(),
                starts: (w * per..w * per + chunk.len())
                    .map(|i| fleet_shm::start_pose(config.mothership, i))
                    .collect(),
                link: fleet::Link::Local,
            })
            .collect();
    }
    if let Some(r) = &config.remote {
        let mut remote = remote.iter();
        let mut slot = local.len();
        for (id, n) in &r.workers {
            let robots: Vec<RobotSpec> = remote.by_ref().take(*n).cloned().collect();
            let starts = (slot..slot + n)
                .map(|i| fleet_shm::start_pose(config.mothership, i))
                .collect();
            slot += n;
            cfg.workers.push(fleet_shm::WorkerSpec {
                worker_id: id.clone(),
                robots,
                starts,
                link: fleet::Link::Remote,
            });
        }
        cfg.remote_lost_after = Duration::from_secs_f64(r.lost_after_s / config.time_scale);
    }
    cfg.worker_args = config.worker_args.clone();
    cfg.berths = config.berths;
    cfg.traffic_relay = config.avoidance;
    cfg.epoch_unix_ns = epoch_unix_ns;
    cfg
}

/// Runs the mothership on `listener` until `shutdown` completes: spawns and supervises the
/// workers, serves the API and the dashboard, then stops the workers.
pub async fn run(
    config: ServerConfig,
    listener: tokio::net::TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let addr: SocketAddr = listener.local_addr().context("listener address")?;
    let robots = fleet_robots(&config);
    let (handle, backend, mission_events) = fleet::channels(robots.clone());
    // before the workers start: they start in it
    handle
        .set_environment(config.environment)
        .context("the sea state")?;
    backend
        .world
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .separation =
        crate::world::traffic::Separation::new(robots.len(), config.safety_distance_m);
    let epoch_unix_ns = skimmer_proto::shm::unix_ns();
    let fleet_cfg = fleet_config(&config, &robots, epoch_unix_ns);
    let mut seen = std::collections::HashSet::new();
    for id in robots.iter().map(|r| &r.id).chain(
        fleet_cfg
            .workers
            .iter()
            .filter(|w| w.robots.len() > 1)
            .map(|w| &w.worker_id),
    ) {
        anyhow::ensure!(
            seen.insert(id.clone()),
            "{id:?} names two robots or workers (a --remote-worker must not be named like the \
             mothership's own r1…rN, or w1…wK with --robots-per-worker)"
        );
    }
    let remote_cfg = config.remote.as_ref().map(|r| fleet::remote::RemoteConfig {
        listen: r.listen.clone(),
        keys: r.keys.clone(),
        instance: config.instance.clone(),
        workers: fleet_cfg
            .workers
            .iter()
            .filter(|w| w.link == fleet::Link::Remote)
            .cloned()
            .collect(),
        time_scale: config.time_scale,
        epoch_unix_ns,
        lost_after: fleet_cfg.remote_lost_after,
        fleet: Some(handle.snapshot.clone()),
    });
    let fleet = tokio::task::spawn_blocking(move || fleet_shm::spawn(fleet_cfg, backend))
        .await
        .context("fleet start")??;
    // after the fleet thread: the remote workers' services are the fleet's
    let remote_link = match remote_cfg {
        Some(cfg) => {
            let stats = handle.link_stats.clone();
            Some(
                tokio::task::spawn_blocking(move || fleet::remote::spawn(cfg, stats))
                    .await
                    .context("remote link start")??,
            )
        }
        None => None,
    };
    let mut app_config = AppConfig::new(config.token.clone(), config.db_path.clone());
    app_config.retention = config.retention;
    app_config.max_concurrent_plans = config.max_concurrent_plans;
    app_config.berths = config.berths as u32;
    app_config.mission.sweep_clearance_m = config.sweep_clearance_m;
    app_config.mission.departure_clearance_m = config.departure_clearance_m;
    app_config.http = config.http.clone();
    app_config.environment = config.environment;
    app_config.basemap = config.basemap.clone();
    let (router, app) = app::build(app_config, handle.clone(), mission_events).await?;
    let url = format!("http://{addr}/");
    tracing::info!(%url, robots = config.robots, "mothership up");
    if config.demo {
        let missions = app.state.missions.clone();
        let mut snapshot = handle.snapshot.clone();
        let ids: Vec<String> = robots.iter().map(|r| r.id.clone()).collect();
        let url = url.clone();
        let berths = config.berths as u32;
        tokio::spawn(async move {
            // wait for every robot to report, then submit the demo map
            let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
            loop {
                let all_up = {
                    let s = snapshot.borrow_and_update();
                    !s.robots.is_empty() && s.robots.iter().all(|r| r.health == Health::Up)
                };
                if all_up {
                    break;
                }
                if tokio::time::timeout_at(deadline, snapshot.changed())
                    .await
                    .is_err()
                {
                    tracing::error!("demo: the robots did not come up within 60 s");
                    return;
                }
            }
            match submit_demo(&missions, robots, ids, berths).await {
                Ok(id) => println!("demo mission {id} submitted: watch it at {url}"),
                Err(e) => tracing::error!("demo: {e:#}"),
            }
        });
    }
    let served = app::serve(listener, router, app.serving(), shutdown).await;
    app.shutdown().await;
    tokio::task::spawn_blocking(move || {
        fleet.stop();
        drop(remote_link);
    })
    .await
    .context("fleet stop")?;
    served
}

async fn submit_demo(
    missions: &crate::mission::Missions,
    robots: Vec<RobotSpec>,
    ids: Vec<String>,
    berths: u32,
) -> anyhow::Result<u64> {
    let map = plan::load::map_from_str(DEMO_MAP)
        .context("the demo map")?
        .map;
    let req = PlanRequest {
        map,
        fleet: Fleet { robots },
        params: PlannerParams {
            berths: Some(berths),
            ..PlannerParams::default()
        },
    };
    let (req, p) = tokio::task::spawn_blocking(move || plan::plan(&req).map(|p| (req, p)))
        .await
        .context("planner task")?
        .context("planning the demo map")?;
    let s = missions
        .submit(req, p, ids)
        .await
        .context("storing the demo mission")?;
    Ok(s.id.0)
}

/// A new random API token (32 hex digits from the OS's random source).
pub fn random_token() -> anyhow::Result<String> {
    use std::io::Read;
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .context("reading /dev/urandom for a token")?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(s) => s,
                Err(e) => {
                    tracing::warn!("no SIGTERM handler: {e}");
                    let _ = ctrl_c.await;
                    return;
                }
            };
        tokio::select! {
            _ = ctrl_c => {},
            _ = term.recv() => {},
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
    tracing::info!("shutting down");
}
