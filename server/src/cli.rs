//! The `mothership` command line: the server (no subcommand) and `mothership plan`.

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use skimmer_proto::{Fleet, PlanRequest, PlannerParams};

use crate::plan;

/// The mothership of the skimmer fleet: plans coverage missions over a trash map, hands them to
/// its skimmer robots (one `sim-worker` process each, over iceoryx2 shared memory), and serves
/// REST, WebSocket telemetry and a dashboard. Without a subcommand it runs the server.
#[derive(Debug, Parser)]
#[command(
    name = "mothership",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// `plan`: plan a map and print it, without a server
    #[command(subcommand)]
    pub command: Option<Command>,
    /// server options
    #[command(flatten)]
    pub serve: ServeArgs,
}

/// The server's options.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// robots to spawn (r1…rN), each in its own sim-worker process (0: only --remote-worker's)
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(0..=4096))]
    pub robots: u16,
    /// robots hosted by one worker process (1: one process per robot)
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub robots_per_worker: u16,
    /// TCP port (0: any free port; the address is printed)
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// address to listen on; loopback unless you say otherwise
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: std::net::IpAddr,
    /// SQLite database (created if absent; missions survive restarts)
    #[arg(long, default_value = "mothership.db")]
    pub db: std::path::PathBuf,
    /// simulation speed of the workers: 1 real time, 10 ten times faster, 0 as fast as the
    /// mothership keeps up
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// submit the example trash map (examples/maps/demo.json) once the fleet is up
    #[arg(long)]
    pub demo: bool,
    /// the sim-worker executable (default: beside this one)
    #[arg(long)]
    pub worker_bin: Option<std::path::PathBuf>,
    /// bearer token for writes (default: $MOTHERSHIP_TOKEN, else generated and printed once)
    #[arg(long)]
    pub token: Option<String>,
    /// iceoryx2 instance name, isolating this fleet's shared memory (default:
    /// $SKIMMER_IOX_INSTANCE, else "mothership")
    #[arg(long)]
    pub instance: Option<String>,
    /// most plans computed at once (`POST /plan` and `POST /missions` together); past it, 503
    /// `busy` with `Retry-After` (default: the number of cores)
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub max_concurrent_plans: Option<u16>,
    /// unloading berths at the mothership: a robot coming back is given a free one, else waits
    /// in a queue at a waiting point (README "Robots that share the water"); 0: none, every
    /// robot unloads at the mothership's point, all at once where they arrive
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u16).range(0..=64))]
    pub berths: u16,
    /// whether the robots keep clear of one another: the mothership tells each worker, at 20 Hz,
    /// the robots near its robots, and their collision avoidance (COLREGs-style give-way) acts
    /// on it (README "Robots that share the water"). Off by default: it cuts contacts but not to
    /// none, and costs coverage (the README's figures)
    #[arg(long, value_name = "on|off", default_value = "off", value_parser = parse_on_off,
          action = clap::ArgAction::Set)]
    pub avoidance: bool,
    /// the distance between two robots' hulls below which an approach counts as a near miss [m]
    /// (`/metrics`, the mission report)
    #[arg(long, value_name = "M", default_value_t = skimmer_proto::traffic::DEFAULT_SAFETY_DISTANCE_M,
          value_parser = parse_safety_distance)]
    pub safety_distance_m: f64,
    /// no two robots sweep lanes closer than this at once: a run whose lanes come this near lanes
    /// another robot has still to sweep waits for them (README "Robots that share the water";
    /// default two hull radii, the safety distance and 1 m); 0: runs are sent regardless [m]
    #[arg(long, value_name = "M", default_value_t = skimmer_server_sweep_clearance(),
          value_parser = parse_clearance)]
    pub sweep_clearance_m: f64,
    /// no robot is sent out on a run while another robot setting out or under way is this near
    /// it, nor while it is itself under way this near the mothership: robots leaving
    /// neighbouring parking spots, and the dock, go one after another (README "Robots that
    /// share the water"); 0: sent regardless [m]
    #[arg(long, value_name = "M", default_value_t = crate::mission::dispatch::DEPARTURE_CLEARANCE_M,
          value_parser = parse_clearance)]
    pub departure_clearance_m: f64,
    /// listen for robots on other hosts at this Zenoh endpoint, e.g. tcp/0.0.0.0:7447 (off by
    /// default). Each of --remote-worker may join from anywhere that reaches it, with its key
    /// from --remote-keys (README "Robots on other hosts")
    #[arg(long, value_name = "ENDPOINT", requires_all = ["remote_keys", "remote_workers"])]
    pub remote_listen: Option<String>,
    /// a worker on another host that may join (`sim-worker run --remote`): ID, one robot named
    /// ID, or ID:N, N robots named ID-1 … ID-N (repeatable). Its robots are in the fleet from
    /// the start, `starting` until it joins
    #[arg(long = "remote-worker", value_name = "ID[:N]", requires = "remote_listen",
          value_parser = parse_remote_worker)]
    pub remote_workers: Vec<(String, u16)>,
    /// the remote workers' key file: one `ID:password` line each (scripts/make-remote-keys.sh)
    #[arg(long, value_name = "FILE", requires = "remote_listen")]
    pub remote_keys: Option<std::path::PathBuf>,
    /// a remote worker silent this long is lost, and its runs' remainders go to the others [s of
    /// sim time]. The default is just past its robots' own giving up (they hold after 1.5 s of
    /// silence and head home 30 s later), so that a shorter cut is ridden out
    #[arg(long, value_name = "S", default_value_t = 32.0, value_parser = positive_f64)]
    pub remote_lost_after_s: f64,
    /// an extra argument for every worker, e.g. --worker-arg=--link-return-after-s=60 (repeatable;
    /// not the sea state's flags, which the mothership passes itself)
    #[arg(long = "worker-arg", allow_hyphen_values = true)]
    pub worker_args: Vec<String>,
    /// retention: track samples of finished missions older than this are thinned to one per
    /// --thin-tracks-every-s per robot [h]
    #[arg(long, default_value_t = 24.0, value_parser = positive_f64)]
    pub thin_tracks_after_h: f64,
    /// retention: the spacing of thinned track samples [s of the robots' sim time]
    #[arg(long, default_value_t = 10.0, value_parser = positive_f64)]
    pub thin_tracks_every_s: f64,
    /// retention: track samples of finished missions older than this are dropped [days]
    #[arg(long, default_value_t = 30.0, value_parser = positive_f64)]
    pub keep_tracks_days: f64,
    /// retention: events older than this are dropped [days]
    #[arg(long, default_value_t = 90.0, value_parser = positive_f64)]
    pub keep_events_days: f64,
    /// a request head must be complete within this long of the server waiting for it [s]
    #[arg(long, default_value_t = crate::http::DEFAULT_HEADER_READ_TIMEOUT.as_secs_f64(), value_parser = seconds)]
    pub header_read_timeout_s: f64,
    /// a request body must arrive whole within this long of its handler reading it, else 408 [s]
    #[arg(long, default_value_t = crate::http::DEFAULT_BODY_READ_TIMEOUT.as_secs_f64(), value_parser = seconds)]
    pub body_read_timeout_s: f64,
    /// a connection with no request in a handler and no byte moving for this long is closed [s]
    #[arg(long, default_value_t = crate::http::DEFAULT_IDLE_TIMEOUT.as_secs_f64(), value_parser = seconds)]
    pub idle_timeout_s: f64,
    /// open connections at most (WebSockets included); past it new ones are closed at once
    #[arg(long, default_value_t = crate::http::DEFAULT_MAX_CONNECTIONS, value_parser = at_least_one)]
    pub max_connections: usize,
    /// WebSocket telemetry clients at most; past it 503 before the upgrade
    #[arg(long, default_value_t = crate::http::DEFAULT_MAX_WS_CLIENTS, value_parser = at_least_one)]
    pub max_ws_clients: usize,
    /// a chart for the dashboard to draw under missions planned in WGS 84 (GeoJSON maps): an XYZ
    /// tile URL template with {z}, {x} and {y} (e.g. https://tile.example.org/{z}/{x}/{y}.png),
    /// which the browser fetches itself, or a local MBTiles file of PNG, JPEG or WebP tiles, which
    /// the mothership serves at /api/v1/tiles/{z}/{x}/{y}; checked at start (default: none, the
    /// dashboard draws its grid only)
    #[arg(long, value_name = "URL_TEMPLATE|FILE")]
    pub tiles: Option<String>,
    /// the text shown with the tiles (their licence); replaces an MBTiles file's attribution
    #[arg(long, requires = "tiles", value_name = "TEXT")]
    pub tiles_attribution: Option<String>,
    /// the simulated sea state
    #[command(flatten)]
    pub sea: skimmer_proto::sea::SeaArgs,
}

/// `ID` or `ID:N` of `--remote-worker`.
fn parse_remote_worker(s: &str) -> Result<(String, u16), String> {
    let (id, n) = match s.split_once(':') {
        Some((id, n)) => (
            id,
            n.parse::<u16>()
                .ok()
                .filter(|n| (1..=skimmer_proto::shm::MAX_ROBOTS_PER_WORKER as u16).contains(n))
                .ok_or_else(|| {
                    format!(
                        "{s:?}: N must be 1 to {}",
                        skimmer_proto::shm::MAX_ROBOTS_PER_WORKER
                    )
                })?,
        ),
        None => (s, 1),
    };
    skimmer_proto::shm::check_worker_id(id).map_err(|e| e.0)?;
    Ok((id.to_string(), n))
}

fn positive_f64(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v < 1e6 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number below 1e6")),
    }
}

/// `mothership backup`
#[derive(Debug, Args)]
pub struct BackupArgs {
    /// the database to copy (a running mothership may be writing to it)
    #[arg(long, default_value = "mothership.db")]
    pub db: std::path::PathBuf,
    /// the new file to write (never overwritten)
    pub out: std::path::PathBuf,
}

/// A timeout in seconds: finite, > 0, at most a day.
fn seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 86_400.0 {
        Ok(v)
    } else {
        Err(format!(
            "must be a number of seconds in (0, 86400], got {s}"
        ))
    }
}

/// A limit: an integer ≥ 1.
fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("must be an integer ≥ 1, got {s}")),
    }
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plan coverage runs for a trash map and print them
    Plan(PlanArgs),
    /// Copy the database, consistently, while a mothership may be running on it (SQLite's online
    /// backup), and check the copy
    Backup(BackupArgs),
}

/// `mothership plan`
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// trash map: local JSON (`"frame": "local"`) or GeoJSON FeatureCollection
    #[arg(long)]
    pub map: String,
    /// fleet JSON (`{"robots": [...]}`); default: the mothership's 3 robots of 500 kg
    #[arg(long)]
    pub fleet: Option<String>,
    /// print the Plan as JSON instead of a summary
    #[arg(long)]
    pub json: bool,
    /// also draw the plan into this SVG file
    #[arg(long)]
    pub plot: Option<String>,
    /// minimum look-ahead of the robots' pure pursuit, for the time estimate [m]
    #[arg(long, default_value_t = PlannerParams::default().l_min_m)]
    pub l_min: f64,
    /// maximum look-ahead, for the time estimate [m]
    #[arg(long, default_value_t = PlannerParams::default().l_max_m)]
    pub l_max: f64,
    /// overlap of adjacent lanes' swaths [m]
    #[arg(long, default_value_t = PlannerParams::DEFAULT_LANE_OVERLAP_M)]
    pub lane_overlap: f64,
    /// how far lanes run on past the region's edge [m] (default: 2 × l_min)
    #[arg(long)]
    pub lane_extension: Option<f64>,
    /// unloading berths the schedule queues the runs' ends for (the makespan counts the wait)
    #[arg(long, default_value_t = PlannerParams::DEFAULT_BERTHS,
          value_parser = clap::value_parser!(u32).range(0..=64))]
    pub berths: u32,
    /// time a robot takes to unload [s]
    #[arg(long, default_value_t = PlannerParams::DEFAULT_UNLOAD_TIME_S)]
    pub unload_time: f64,
}

/// Runs the parsed command line; errors are printed on one line.
pub fn main(cli: Cli) -> ExitCode {
    match cli.command {
        None => match serve(cli.serve) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        Some(Command::Plan(args)) => match run_plan(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        Some(Command::Backup(args)) => match run_backup(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

/// `mothership backup`: copies the database, showing progress on stderr.
fn run_backup(args: &BackupArgs) -> anyhow::Result<()> {
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} pages")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let done = crate::store::backup(&args.db, &args.out, |remaining, total| {
        bar.set_length(total);
        bar.set_position(total - remaining.min(total));
    })
    .with_context(|| format!("backing up {}", args.db.display()))?;
    bar.finish_and_clear();
    println!(
        "backed up {} to {}: {} pages, {:.1} MB, {:.2} s, integrity ok",
        args.db.display(),
        args.out.display(),
        done.pages,
        done.bytes as f64 / 1e6,
        done.took.as_secs_f64()
    );
    Ok(())
}

/// The server: resolve the options, bind, run until SIGINT/SIGTERM.
pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let filter = skimmer_proto::remote::QUIET_ZENOH.iter().fold(
        tracing_subscriber::EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        |f, d| f.add_directive(d.parse().expect("a directive")),
    );
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    anyhow::ensure!(
        args.time_scale.is_finite() && args.time_scale >= 0.0,
        "--time-scale: must be a finite number ≥ 0, got {}",
        args.time_scale
    );
    let environment = args.sea.environment().map_err(anyhow::Error::msg)?;
    anyhow::ensure!(
        args.robots > 0 || !args.remote_workers.is_empty(),
        "--robots 0 needs robots on other hosts (--remote-worker)"
    );
    let remote = match (&args.remote_listen, &args.remote_keys) {
        (Some(listen), Some(keys)) => {
            anyhow::ensure!(
                args.time_scale > 0.0,
                "--remote-listen needs a --time-scale above 0 (remote workers keep the fleet's \
                 clock; they cannot join the headless lockstep)"
            );
            Some(crate::run::RemoteSetup {
                listen: listen.clone(),
                keys: keys.clone(),
                workers: args
                    .remote_workers
                    .iter()
                    .map(|(id, n)| (id.clone(), usize::from(*n)))
                    .collect(),
                lost_after_s: args.remote_lost_after_s,
            })
        }
        _ => None,
    };
    let mut worker_args = args.worker_args.clone();
    if let Some(path) = &args.sea.current_grid {
        // checked here, once, so a bad file is this one line and not a crash-looping fleet
        args.sea.current_grid().map_err(anyhow::Error::msg)?;
        let abs = std::fs::canonicalize(path).context("--current-grid")?;
        worker_args.push(format!("--current-grid={}", abs.display()));
    }
    let (retention, http) = (retention(&args), http_limits(&args));
    // checked here, before the fleet starts, so a bad file or template is this one line
    let basemap = match &args.tiles {
        Some(t) => {
            let b = crate::basemap::Basemap::open(t, args.tiles_attribution.clone())?;
            tracing::info!("basemap: {}", b.describe());
            Some(std::sync::Arc::new(b))
        }
        None => None,
    };
    let worker_bin = match args.worker_bin {
        Some(p) => p,
        None => std::env::current_exe()
            .context("locating this executable")?
            .with_file_name("sim-worker"),
    };
    let (token, generated) = match args
        .token
        .or_else(|| std::env::var("MOTHERSHIP_TOKEN").ok())
    {
        Some(t) if !t.is_empty() => (t, false),
        _ => (crate::run::random_token()?, true),
    };
    let instance = args
        .instance
        .or_else(|| std::env::var("SKIMMER_IOX_INSTANCE").ok())
        .unwrap_or_else(|| "mothership".into());
    let config = crate::run::ServerConfig {
        robots: usize::from(args.robots),
        robots_per_worker: usize::from(args.robots_per_worker),
        token: token.clone(),
        db_path: args.db,
        time_scale: args.time_scale,
        worker_bin,
        instance,
        mothership: [0.0, 0.0],
        demo: args.demo,
        worker_args,
        retention,
        max_concurrent_plans: args
            .max_concurrent_plans
            .map_or_else(crate::app::default_max_concurrent_plans, usize::from),
        http,
        environment,
        basemap,
        safety_distance_m: args.safety_distance_m,
        berths: usize::from(args.berths),
        avoidance: args.avoidance,
        sweep_clearance_m: args.sweep_clearance_m,
        departure_clearance_m: args.departure_clearance_m,
        remote,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async move {
        let addr = std::net::SocketAddr::new(args.bind, args.port);
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .with_context(|| format!("binding {addr}"))?;
        let local = listener.local_addr().context("listener address")?;
        let scope = if local.ip().is_loopback() {
            "loopback only; --bind to listen elsewhere"
        } else {
            "NOT loopback: reachable from the network"
        };
        let mut out = std::io::stdout().lock();
        writeln!(out, "mothership listening on http://{local}/ ({scope})")?;
        if generated {
            // printed once, here, and never logged
            writeln!(
                out,
                "write token: {token}  (send it as `Authorization: Bearer {token}`)"
            )?;
        }
        out.flush()?;
        drop(out);
        crate::run::run(config, listener, crate::run::shutdown_signal()).await
    })
}

/// The retention policy the flags ask for.
fn retention(args: &ServeArgs) -> crate::store::Retention {
    crate::store::Retention {
        thin_tracks_after: Duration::from_secs_f64(args.thin_tracks_after_h * 3600.0),
        thin_tracks_every: Duration::from_secs_f64(args.thin_tracks_every_s),
        keep_tracks: Duration::from_secs_f64(args.keep_tracks_days * 86_400.0),
        keep_events: Duration::from_secs_f64(args.keep_events_days * 86_400.0),
    }
}

/// The limits on slow and many clients the flags ask for.
fn http_limits(args: &ServeArgs) -> crate::http::HttpLimits {
    crate::http::HttpLimits {
        header_read_timeout: Duration::from_secs_f64(args.header_read_timeout_s),
        body_read_timeout: Duration::from_secs_f64(args.body_read_timeout_s),
        idle_timeout: Duration::from_secs_f64(args.idle_timeout_s),
        max_connections: args.max_connections,
        max_ws_clients: args.max_ws_clients,
    }
}

/// `mothership plan`: load, plan, print, plot.
pub fn run_plan(args: &PlanArgs) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(&args.map).with_context(|| format!("reading {}", args.map))?;
    let loaded = plan::load::map_from_str(&text).with_context(|| args.map.clone())?;
    let fleet = match &args.fleet {
        Some(f) => {
            let t = std::fs::read_to_string(f).with_context(|| format!("reading {f}"))?;
            plan::load::fleet_from_str(&t).with_context(|| f.clone())?
        }
        None => Fleet::default(),
    };
    let req = PlanRequest {
        map: loaded.map.clone(),
        fleet,
        params: PlannerParams {
            l_min_m: args.l_min,
            l_max_m: args.l_max,
            lane_overlap_m: args.lane_overlap,
            lane_extension_m: args.lane_extension,
            berths: Some(args.berths),
            unload_time_s: args.unload_time,
        },
    };
    let planned =
        plan::plan_detailed(&req, &|i| loaded.label(i)).with_context(|| args.map.clone())?;
    let p = &planned.plan;
    if let Some(svg) = &args.plot {
        plan::plot::plot_svg(&req.map, p, svg)?;
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, p)?;
        writeln!(out)?;
    } else {
        let t = &p.totals;
        writeln!(
            out,
            "{} regions, {:.0} m² of trash, {:.1} kg; {} runs, {} lanes, {:.0} m in all",
            req.map.regions.len(),
            t.area_m2,
            t.trash_kg,
            t.run_count,
            t.lane_count,
            t.total_length_m
        )?;
        writeln!(
            out,
            "covered {:.2} % of the trash area; makespan {:.0} s (greedy longest-first: {:.0} s)",
            100.0 * t.covered_fraction,
            t.makespan_s,
            planned.greedy_makespan_s
        )?;
        for r in &p.robots {
            let kg: f64 = r.runs.iter().map(|x| x.trash_kg).sum();
            writeln!(
                out,
                "  {}: {} runs, {:.1} kg, {:.0} m, back after {:.0} s",
                r.robot_id,
                r.runs.len(),
                kg,
                r.length_m,
                r.time_s
            )?;
        }
    }
    Ok(())
}

/// `on` or `off`.
fn parse_on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("{s:?}: give on or off")),
    }
}

/// `--safety-distance-m`: a finite number in (0, 100] m.
fn skimmer_server_sweep_clearance() -> f64 {
    crate::mission::swaths::SWEEP_CLEARANCE_M
}

fn parse_clearance(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=200.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: give a distance in metres, from 0 to 200")),
    }
}

fn parse_safety_distance(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 100.0 => Ok(v),
        _ => Err(format!(
            "{s:?}: give a distance in metres, more than 0 and at most 100"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skimmer_proto::sea::Environment;

    fn sea(args: &[&str]) -> Result<Environment, String> {
        let cli = Cli::try_parse_from(std::iter::once("mothership").chain(args.iter().copied()))
            .map_err(|e| e.to_string())?;
        cli.serve.sea.environment()
    }

    #[test]
    fn the_sea_flags_give_the_sea_state_in_the_field_s_conventions() {
        assert_eq!(sea(&[]).unwrap(), {
            let mut still = Environment::default();
            still.wind.seed = 1;
            still
        });
        let e = sea(&[
            "--current",
            "0.3@60",
            "--tide",
            "0.2@44714",
            "--wind",
            "6@200",
            "--gusts",
            "1.5@4",
            "--wind-seed",
            "7",
            "--leeway",
            "0.02",
        ])
        .unwrap();
        assert_eq!(
            (e.current.speed_mps, e.current.to_deg),
            (0.3, 60.0),
            "{e:?}"
        );
        assert_eq!(
            (e.current.tidal_amplitude_mps, e.current.tidal_period_s),
            (0.2, 44714.0)
        );
        assert_eq!((e.wind.speed_mps, e.wind.from_deg), (6.0, 200.0));
        assert_eq!(
            (e.wind.gust_std_mps, e.wind.gust_tau_s, e.wind.seed),
            (1.5, 4.0, 7)
        );
        assert_eq!(e.leeway, 0.02);
        // the current flows to 60°: east-north-east; the wind from 200° blows north-north-east
        let v = e.current.velocity(0.0);
        assert!(v[0] > v[1] && v[1] > 0.0, "{v:?}");
        let w = e.wind.mean_velocity();
        assert!(w[1] > w[0] && w[0] > 0.0, "{w:?}");
    }

    #[test]
    fn out_of_range_sea_flags_are_one_line_naming_the_flag_and_the_field() {
        for (args, want) in [
            (
                &["--current", "-1@0"][..],
                "--current: environment.current.speed_mps: must not be negative, got -1",
            ),
            (
                &["--current", "2.5@0", "--tide", "1@600"][..],
                "--current/--tide: environment.current.speed_mps: with the tide must not exceed 3 m/s",
            ),
            (
                &["--tide", "0.2@0"][..],
                "--tide: environment.current.tidal_period_s: must be positive when tidal_amplitude_mps is",
            ),
            (
                &["--wind", "30@0", "--gusts", "4@3"][..],
                "--wind/--gusts: environment.wind.speed_mps: with 3 gust deviations must not exceed 40 m/s",
            ),
            (
                &["--gusts", "1@0"][..],
                "--gusts: environment.wind.gust_tau_s: must be positive when gust_std_mps is",
            ),
            (
                &["--leeway", "-0.1"][..],
                "--leeway: environment.leeway: must be within 0–0.1",
            ),
            (
                &["--leeway", "inf"][..],
                "--leeway: environment.leeway: must be a finite number, got inf",
            ),
        ] {
            let got = sea(args).unwrap_err();
            assert_eq!(got, want, "{args:?}");
            assert!(!got.contains('\n'));
        }
        // not a pair: clap names the flag
        let e = sea(&["--current", "0.3"]).unwrap_err();
        assert!(e.contains("--current") && e.contains("A@B"), "{e}");
        let e = sea(&["--wind", "6@north"]).unwrap_err();
        assert!(
            e.contains("--wind") && e.contains("not a finite number"),
            "{e}"
        );
    }
}
