//! The `sim-worker` command line (the binary's `main` only parses and calls [`run`]).

use crate::agent::AgentParams;
use crate::experiments::{bench, paper, plot, scenario, step_response, table2};
use crate::robot::RobotParams;
use crate::vessel::VesselParams;
use crate::worker::WorkerConfig;
use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The skimmer robot: Kim & Ha (2019)'s vessel model and PP/PI control loop.
#[derive(Debug, Parser)]
#[command(name = "sim-worker", version, about, long_about = None)]
pub struct Cli {
    /// what to do
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Reproduce one of the paper's §4 experiments (or all of them).
    Experiment(ExperimentArgs),
    /// Simulate a scenario file: any start, waypoints, algorithm and parameters.
    Simulate(SimulateArgs),
    /// Measure full control steps per second on one core.
    Bench(BenchArgs),
    /// Run robots as a worker process of the mothership (iceoryx2 shared memory).
    Run(Box<RunArgs>),
}

/// `run` arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// one robot per process: worker id = robot id = ID
    #[arg(long, value_name = "ID")]
    pub robot_id: Option<String>,
    /// host K robots (indices 0..K-1 in the state batch); needs --worker-id
    #[arg(long, value_name = "K")]
    pub robots: Option<u32>,
    /// the worker id when hosting several robots
    #[arg(long, value_name = "W")]
    pub worker_id: Option<String>,
    /// sim seconds per wall second: 1 real time (5 ms per step), 10 ten times faster, 0 as fast
    /// as the mothership acknowledges the state batches
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub time_scale: f64,
    /// iceoryx2 instance [default: env SKIMMER_IOX_INSTANCE, else `default`]
    #[arg(long, value_name = "NAME")]
    pub instance: Option<String>,
    /// start pose X,Y,THETA [m, m, rad]; once (several robots are spaced 10 m apart to its left)
    /// or once per robot
    #[arg(long, value_name = "X,Y,THETA", value_parser = crate::worker::parse_pose, allow_hyphen_values = true)]
    pub start: Vec<[f64; 3]>,
    /// silence from the mothership after which the link counts as lost [s of sim time]
    #[arg(long, value_name = "S", default_value_t = AgentParams::default().link_timeout_s)]
    pub link_timeout_s: f64,
    /// further silence, once the link is lost, before heading home [s of sim time]
    #[arg(long, value_name = "S", default_value_t = AgentParams::default().link_return_after_s)]
    pub link_return_after_s: f64,
    /// time spent unloading at the mothership [s of sim time]
    #[arg(long, value_name = "S", default_value_t = AgentParams::default().unload_time_s)]
    pub unload_time_s: f64,
    /// wall-clock silence the link must also have before it counts as lost [s]
    #[arg(long, value_name = "S", default_value_t = crate::worker::LINK_MIN_WALL_S)]
    pub link_min_wall_s: f64,
    /// publish a state batch every N control steps [default: 1 (every 5 ms step) at a time
    /// scale; 4 (every 20 ms of sim time) at time scale 0, where no one can watch each step and
    /// the batches would cost a quarter of the run]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub state_every: Option<u32>,
    /// SCHED_FIFO priority (1–99) of the control thread at time scales up to 1, so that a 5 ms
    /// step is not kept waiting behind the mothership's or anyone's bursts; 0 leaves it to the
    /// normal scheduler. Needs root or an RLIMIT_RTPRIO (`ulimit -r`) of at least N; without
    /// it the worker says so once and runs normally. Faster time scales and 0 never ask (a
    /// worker that falls behind there would take the whole core)
    #[arg(long, value_name = "N", default_value_t = crate::worker::RT_PRIORITY,
          value_parser = clap::value_parser!(u8).range(0..=99))]
    pub rt_priority: u8,
    /// the sim time the robots' clocks start at [s]: a worker the mothership restarts goes on
    /// from the fleet's time, so that its robots' states compare with the others' (time scale 0
    /// steps every worker in step with the slowest, `skimmer_proto::shm::Heartbeat`)
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub clock_start_s: f64,
    #[command(flatten)]
    pub sea: skimmer_proto::sea::SeaArgs,
    /// what the pursuit steers: `course` (the course over ground: holds the lane in a current)
    /// or `paper` (the heading, as the paper)
    #[arg(long, value_name = "LAW", default_value = "course")]
    pub guidance: crate::guidance::Law,
    /// join a mothership on another host over the network, at this Zenoh endpoint (e.g.
    /// tcp/192.168.1.10:7447; the mothership's --remote-listen), instead of over this host's
    /// shared memory. The time scale, the clock and (without --start) the start poses are the
    /// mothership's; the robots keep to this host's iceoryx2 instance [default: one of their
    /// own]. README "Robots on other hosts"
    #[arg(long, value_name = "ENDPOINT", requires = "keys")]
    pub remote: Option<String>,
    /// with --remote: the key file holding this worker's `ID:password` line
    /// (scripts/make-remote-keys.sh)
    #[arg(long, value_name = "FILE", requires = "remote")]
    pub keys: Option<std::path::PathBuf>,
    /// with --remote: states sent to the mothership per second of sim time (events go at once)
    #[arg(long, value_name = "HZ", default_value_t = crate::remote::STATE_HZ)]
    pub remote_state_hz: f64,
}

/// The experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Experiment {
    /// 1 m/s speed step: settling time and overshoot (§4.2)
    StepResponse,
    /// settling and overshoot against the error normalisation (SPEC §3)
    StepGainSweep,
    /// Table 2: tracking errors for l_min ∈ {0.1, 0.5, 1.0, 1.5, 2.0} (§4.4)
    Table2,
    /// Fig. 6: path, speeds, look-ahead on (20,0) → (20,5) → (30,5) (§4.2)
    Fig6,
    /// Fig. 7a: original pure pursuit, l_d ∈ {1.0, 1.5, 2.0} (§4.3)
    Fig7a,
    /// Fig. 7b: improved pure pursuit, l_min ∈ {0.1 … 2.0} (§4.3)
    Fig7b,
    /// Fig. 8: the collection mission (§4.5)
    Fig8,
    /// not in the paper: every guidance law on the same lanes in still water, cross, head and
    /// following current, and gusty wind (not part of `all`, which is the paper's)
    Current,
    /// every experiment, written as JSON and SVG into --out
    All,
}

/// `experiment` arguments.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// which experiment
    #[arg(value_enum)]
    pub name: Experiment,
    /// print the results (with the sampled series) as JSON instead of a summary
    #[arg(long)]
    pub json: bool,
    /// write a plot like the paper's figure to this SVG file
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// folder for `all`: one JSON and one SVG per experiment
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// vessel parameters (TOML, keys of Table 1; absent keys keep the paper's values)
    #[arg(long, value_name = "FILE.toml")]
    pub vessel: Option<PathBuf>,
}

/// `simulate` arguments.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// scenario JSON: {"start": {"x","y","theta"}, "waypoints": [[x,y],...], "algorithm", "v_d",
    /// "l_min", "l_max", "epsilon", "l_d", "duration_s", "vessel": {...}, "speed_control": {...}}
    #[arg(long, value_name = "FILE.json")]
    pub scenario: PathBuf,
    /// print config, every 5 ms sample and the arrivals as JSON
    #[arg(long)]
    pub json: bool,
    /// write the path and time series to this SVG file
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

/// `bench` arguments.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// control steps to time (at least 10⁶)
    #[arg(long, default_value_t = 5_000_000, value_parser = clap::value_parser!(u64).range(1_000_000..))]
    pub steps: u64,
    /// print the result as JSON
    #[arg(long)]
    pub json: bool,
    /// the guidance law stepped: `paper` (the paper's Fig. 8 robot) or `course` (the fleet's)
    #[arg(long, value_name = "LAW", default_value = "paper")]
    pub guidance: crate::guidance::Law,
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Experiment(a) => experiment(&a),
        Command::Simulate(a) => simulate(&a),
        Command::Run(a) => {
            init_logging();
            // a remote worker's robots keep to an iceoryx2 instance of their own
            let instance = match (&a.remote, &a.instance) {
                (Some(_), None) if std::env::var_os("SKIMMER_IOX_INSTANCE").is_none() => {
                    let id = a.robot_id.as_ref().or(a.worker_id.as_ref());
                    id.map(|id| format!("remote-{id}-{}", std::process::id()))
                }
                _ => a.instance,
            };
            let cfg = WorkerConfig::new(
                a.robot_id,
                a.worker_id,
                a.robots,
                instance,
                a.time_scale,
                &a.start,
                AgentParams {
                    unload_time_s: a.unload_time_s,
                    link_timeout_s: a.link_timeout_s,
                    link_return_after_s: a.link_return_after_s,
                    ..AgentParams::default()
                },
            )?;
            anyhow::ensure!(
                a.link_min_wall_s.is_finite() && a.link_min_wall_s >= 0.0,
                "--link-min-wall-s: must be a finite number ≥ 0"
            );
            anyhow::ensure!(
                a.clock_start_s.is_finite() && a.clock_start_s >= 0.0,
                "--clock-start-s: must be a finite number ≥ 0"
            );
            let mut robot = cfg.robot;
            robot.guidance.law = a.guidance;
            let cfg = crate::worker::WorkerConfig {
                link_min_wall_s: a.link_min_wall_s,
                state_every: a.state_every.unwrap_or(cfg.state_every),
                rt_priority: a.rt_priority,
                clock_start_s: a.clock_start_s,
                environment: a.sea.environment().map_err(anyhow::Error::msg)?,
                current_grid: a
                    .sea
                    .current_grid()
                    .map_err(anyhow::Error::msg)?
                    .map(std::sync::Arc::new),
                robot,
                ..cfg
            };
            match a.remote {
                None => crate::worker::run(&cfg),
                Some(endpoint) => {
                    let args = crate::remote::RemoteArgs {
                        endpoint,
                        keys: a.keys.unwrap_or_default(),
                        state_hz: a.remote_state_hz,
                    };
                    run_remote(cfg, &args, !a.start.is_empty())
                }
            }
        }
        Command::Bench(a) => {
            let r = bench::run(a.steps, a.guidance);
            if a.json {
                print_json(&r)
            } else {
                println!(
                    "{:.2} M steps/s ({:.0} ns/step) over {} steps, {:.0} s simulated in {:.2} s wall",
                    r.steps_per_second / 1e6,
                    r.ns_per_step,
                    r.steps,
                    r.simulated_s,
                    r.elapsed_s
                );
                Ok(())
            }
        }
    }
}

/// tracing to stderr, filtered by RUST_LOG (default `info`); iceoryx2's own level from
/// IOX2_LOG_LEVEL (default warn).
/// `run --remote`: joins the mothership, takes its clock (and start poses, unless `own_starts`),
/// and runs the worker with the bridge beside it.
fn run_remote(
    mut cfg: crate::worker::WorkerConfig,
    args: &crate::remote::RemoteArgs,
    own_starts: bool,
) -> Result<()> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, std::sync::Arc::clone(&stop))?;
    }
    let joined = crate::remote::join(args, &cfg.worker_id, cfg.starts.len() as u32, &stop)?;
    cfg.time_scale = joined.welcome.time_scale;
    cfg.clock_start_s = crate::remote::fleet_time_now_s(&joined.welcome);
    if !own_starts {
        cfg.starts = joined.starts.clone();
    }
    let bridge = crate::remote::Bridge::start(joined, cfg.instance.clone(), cfg.worker_id.clone())?;
    let ran = crate::worker::run(&cfg);
    let closed = bridge.stop();
    ran.and(closed)
}

fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = skimmer_proto::remote::QUIET_ZENOH.iter().fold(
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,zenoh=warn")),
        |f, d| f.add_directive(d.parse().expect("a directive")),
    );
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .try_init();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
}

fn print_json<T: Serialize>(v: &T) -> Result<()> {
    let out = std::io::stdout().lock();
    let mut w = std::io::BufWriter::new(out);
    serde_json::to_writer(&mut w, v)?;
    use std::io::Write;
    writeln!(w)?;
    Ok(())
}

fn robot_params(vessel: Option<&Path>) -> Result<RobotParams> {
    let mut p = RobotParams::default();
    if let Some(file) = vessel {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("cannot read vessel file {}", file.display()))?;
        p.vessel = VesselParams::from_toml_str(&text)
            .with_context(|| format!("vessel file {}", file.display()))?;
    }
    Ok(p)
}

fn experiment(a: &ExperimentArgs) -> Result<()> {
    let robot = robot_params(a.vessel.as_deref())?;
    if a.name == Experiment::All {
        if a.plot.is_some() || a.json {
            bail!(
                "`all` writes JSON and SVG files into --out; --json and --plot are for one experiment"
            );
        }
        std::fs::create_dir_all(&a.out)
            .with_context(|| format!("cannot create {}", a.out.display()))?;
        for e in [
            Experiment::StepResponse,
            Experiment::StepGainSweep,
            Experiment::Table2,
            Experiment::Fig6,
            Experiment::Fig7a,
            Experiment::Fig7b,
            Experiment::Fig8,
        ] {
            let name = e
                .to_possible_value()
                .map(|v| v.get_name().to_string())
                .unwrap_or_default();
            let json = a.out.join(format!("{name}.json"));
            let svg = a.out.join(format!("{name}.svg"));
            println!("== {name} → {} , {}", json.display(), svg.display());
            let file = std::fs::File::create(&json)
                .with_context(|| format!("cannot create {}", json.display()))?;
            one(
                e,
                &robot,
                Some(&svg),
                Output::Both(std::io::BufWriter::new(file)),
            )?;
        }
        return Ok(());
    }
    let out = if a.json {
        Output::Json
    } else {
        Output::Summary
    };
    one(a.name, &robot, a.plot.as_deref(), out)
}

enum Output {
    Json,
    Summary,
    /// summary on stdout, JSON into the file
    Both(std::io::BufWriter<std::fs::File>),
}

impl Output {
    fn emit<T: Serialize>(self, v: &T, summary: impl FnOnce()) -> Result<()> {
        match self {
            Output::Json => print_json(v),
            Output::Summary => {
                summary();
                Ok(())
            }
            Output::Both(mut w) => {
                serde_json::to_writer(&mut w, v)?;
                summary();
                Ok(())
            }
        }
    }
}

fn one(e: Experiment, robot: &RobotParams, plot_file: Option<&Path>, out: Output) -> Result<()> {
    let dt = robot.control_period_s;
    match e {
        Experiment::StepResponse => {
            let r = step_response::run(&robot.vessel, &robot.speed_control, 1.0, 2.0, dt);
            if let Some(f) = plot_file {
                plot_step(f, &r)?;
            }
            out.emit(&r, || {
                println!(
                    "1 m/s step, error normalisation {} %/(m/s): settling (±2 %) {:.3} s, overshoot {:.3} %, rise 10–90 % {:.3} s, v after {} s {:.4} m/s",
                    r.error_gain_pct_per_mps, r.settling_time_s, r.overshoot_pct, r.rise_time_s, r.duration_s, r.final_speed_mps
                )
            })
        }
        Experiment::StepGainSweep => {
            let gains: Vec<f64> = (1..=120).map(|i| f64::from(i) * 5.0).collect();
            let rows = step_response::sweep(&robot.vessel, &robot.speed_control, &gains, dt);
            if let Some(f) = plot_file {
                plot_sweep(f, &rows)?;
            }
            let ok: Vec<f64> = rows
                .iter()
                .filter(|r| r.meets_paper)
                .map(|r| r.error_gain_pct_per_mps)
                .collect();
            #[derive(Serialize)]
            struct Sweep<'a> {
                rows: &'a [step_response::SweepRow],
                meets_paper_min: Option<f64>,
                meets_paper_max: Option<f64>,
            }
            let s = Sweep {
                rows: &rows,
                meets_paper_min: ok.first().copied(),
                meets_paper_max: ok.last().copied(),
            };
            out.emit(&s, || {
                println!("error normalisation [%/(m/s)]   settling [s]   overshoot [%]   paper's claim");
                for r in rows.iter().filter(|r| r.error_gain_pct_per_mps % 25.0 == 0.0) {
                    println!(
                        "{:>30.0} {:>14.3} {:>15.3}   {}",
                        r.error_gain_pct_per_mps,
                        r.settling_time_s,
                        r.overshoot_pct,
                        if r.meets_paper { "holds" } else { "-" }
                    );
                }
                match (s.meets_paper_min, s.meets_paper_max) {
                    (Some(a), Some(b)) => println!("settling < 0.2 s with overshoot < 0.5 % for {a}…{b} %/(m/s) (5 %/(m/s) grid)"),
                    _ => println!("no normalisation on the grid meets the paper's claim"),
                }
            })
        }
        Experiment::Table2 => {
            let rows = table2::table(robot);
            if rows.iter().any(Option::is_none) {
                bail!(
                    "a Table 2 run never reached W_2 within {} s",
                    table2::TIME_LIMIT_S
                );
            }
            let rows: Vec<table2::Row> = rows.into_iter().flatten().collect();
            if let Some(f) = plot_file {
                paper::plot_corner(f, "Fig. 7b (Table 2 runs)", &paper::fig7b(robot))?;
            }
            #[derive(Serialize)]
            struct T2<'a> {
                rows: &'a [table2::Row],
                sse_definition: &'static str,
            }
            let t = T2 {
                rows: &rows,
                sse_definition: "mean |y - 6| over the last 1 s before arrival at W_2",
            };
            out.emit(&t, || {
                println!("l_min   MAE (paper)        SSE (paper)        max (paper)");
                for (r, p) in rows.iter().zip(table2::PAPER_TABLE2) {
                    println!(
                        "{:4.1}   {:.4} ({:.4})   {:.4} ({:.4})   {:.4} ({:.4})",
                        r.l_min, r.mae, p.1, r.sse, p.2, r.max, p.3
                    );
                }
                println!("SSE: {}", t.sse_definition);
            })
        }
        Experiment::Fig6 | Experiment::Fig8 => {
            let (fig, title) = if e == Experiment::Fig6 {
                (
                    paper::fig6(robot),
                    "Fig. 6: improved pure pursuit, v_d 4 m/s",
                )
            } else {
                (paper::fig8(robot), "Fig. 8")
            };
            if let Some(f) = plot_file {
                if e == Experiment::Fig6 {
                    paper::plot_run(f, title, &fig)?;
                } else {
                    paper::plot_fig8(f, &fig)?;
                }
            }
            out.emit(&fig, || {
                let end = fig.trace.samples.last().map_or(0.0, |s| s.t);
                println!(
                    "{title}: {} waypoints, finished {} at t = {end:.2} s, max |v − v_ref| after 1 s {:.3} m/s",
                    fig.setting.waypoints.len(),
                    fig.trace.finished,
                    fig.max_speed_tracking_error_mps
                );
                println!("segment  turn [deg]  max |xte| [m]  mean |xte| [m]  overshoot [m]  min v_ref [m/s]  max v_x [m/s]");
                for s in &fig.segments {
                    println!(
                        "W{:<2}→W{:<2} {:>9.2} {:>14.3} {:>15.3} {:>14.3} {:>16.3} {:>14.3}",
                        s.target - 1,
                        s.target,
                        s.turn_deg,
                        s.max_cross_track_m,
                        s.mean_cross_track_m,
                        s.overshoot_m,
                        s.min_v_ref_mps,
                        s.max_v_x_mps
                    );
                }
            })
        }
        Experiment::Fig7a | Experiment::Fig7b => {
            let (fig, title) = if e == Experiment::Fig7a {
                (paper::fig7a(robot), "Fig. 7a: original pure pursuit")
            } else {
                (paper::fig7b(robot), "Fig. 7b: improved pure pursuit")
            };
            if let Some(f) = plot_file {
                paper::plot_corner(f, title, &fig)?;
            }
            out.emit(&fig, || {
                println!("{title}");
                println!(
                    "{:>6}  overshoot [m]  MAE [m]  weaving crossings  settle to 5 cm [s]",
                    fig.parameter
                );
                for r in &fig.runs {
                    println!(
                        "{:>6.1} {:>14.3} {:>8.4} {:>18} {:>19.2}",
                        r.value, r.overshoot_m, r.mae_m, r.crossings, r.settle_5cm_s
                    );
                }
            })
        }
        Experiment::Current => {
            let r = crate::experiments::current::run(robot);
            if let Some(f) = plot_file {
                crate::experiments::current::plot(f, &r)?;
            }
            out.emit(&r, || {
                println!("guidance  sea                                          xte rms [m]  xte max [m]  arrived  time [s]  energy [kJ]");
                for c in &r.cases {
                    println!(
                        "{:<8}  {:<44} {:>11.3} {:>12.3} {:>8} {:>9.1} {:>12.1}",
                        c.guidance,
                        c.sea,
                        c.cross_track_rms_m,
                        c.cross_track_max_m,
                        c.arrived,
                        c.time_s,
                        c.energy_j / 1e3
                    );
                }
                println!("cross-track on both lanes from {} m along each", r.settle_m);
            })
        }
        Experiment::All => unreachable!("handled by the caller"),
    }
}

fn simulate(a: &SimulateArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.scenario)
        .with_context(|| format!("cannot read scenario {}", a.scenario.display()))?;
    let config = scenario::Scenario::from_json(&text)?.resolve()?;
    let out = scenario::run(config);
    if let Some(f) = &a.plot {
        let fig = paper::RunFigure {
            setting: paper::Setting {
                start: [
                    out.config.start.x,
                    out.config.start.y,
                    out.config.start.theta,
                ],
                waypoints: out.config.waypoints.clone(),
                guidance: out.config.robot.guidance,
            },
            segments: Vec::new(),
            max_speed_tracking_error_mps: 0.0,
            trace: crate::experiments::trace::Trace {
                samples: out.samples.clone(),
                arrivals: out.arrivals.clone(),
                finished: out.finished,
            },
        };
        paper::plot_run(f, &format!("simulate {}", a.scenario.display()), &fig)?;
    }
    if a.json {
        return print_json(&out);
    }
    let end = out.samples.last().map_or(0.0, |s| s.t);
    println!(
        "{} samples, {} of {} waypoints reached, finished {}, t = {end:.2} s",
        out.samples.len(),
        out.arrivals.len(),
        out.config.waypoints.len(),
        out.finished
    );
    for arr in &out.arrivals {
        println!("  W{} at t = {:.3} s", arr.waypoint, arr.t);
    }
    Ok(())
}

fn plot_step(file: &Path, r: &step_response::StepResponse) -> Result<()> {
    let pts = |f: fn(&step_response::StepSample) -> f64| -> Vec<(f64, f64)> {
        r.samples.iter().map(|s| (s.t, f(s))).collect()
    };
    let charts = [
        plot::Chart {
            title: format!(
                "1 m/s step: settling {:.3} s, overshoot {:.2} % (error gain {} %/(m/s))",
                r.settling_time_s, r.overshoot_pct, r.error_gain_pct_per_mps
            ),
            x_label: "t [s]".into(),
            y_label: "v [m/s]".into(),
            lines: vec![
                plot::Line::solid("v_x", 0, pts(|s| s.v_x)),
                plot::Line::dashed("v_ref", 1, pts(|s| s.v_ref)),
                plot::Line::dashed("±2 % band", 2, vec![(0.0, 0.98), (r.duration_s, 0.98)]),
                plot::Line::dashed("", 2, vec![(0.0, 1.02), (r.duration_s, 1.02)]),
            ],
            bounds: Some([0.0, 0.5, 0.0, 1.1]),
            ..plot::Chart::default()
        },
        plot::Chart {
            title: "thruster inputs".into(),
            x_label: "t [s]".into(),
            y_label: "u [%]".into(),
            lines: vec![plot::Line::solid("u_left = u_right", 3, pts(|s| s.u_left))],
            bounds: Some([0.0, 0.5, -5.0, 105.0]),
            ..plot::Chart::default()
        },
    ];
    plot::write_svg(file, (900, 700), plot::Layout::Column, &charts)?;
    Ok(())
}

fn plot_sweep(file: &Path, rows: &[step_response::SweepRow]) -> Result<()> {
    let charts = [
        plot::Chart {
            title: "settling time (±2 %) against the error normalisation".into(),
            x_label: "error normalisation [%/(m/s)]".into(),
            y_label: "settling [s]".into(),
            lines: vec![
                plot::Line::solid(
                    "settling time",
                    0,
                    rows.iter()
                        .filter(|r| r.settling_time_s.is_finite())
                        .map(|r| (r.error_gain_pct_per_mps, r.settling_time_s.min(2.0)))
                        .collect(),
                ),
                plot::Line::dashed("0.2 s", 1, vec![(0.0, 0.2), (600.0, 0.2)]),
            ],
            bounds: Some([0.0, 600.0, 0.0, 2.0]),
            ..plot::Chart::default()
        },
        plot::Chart {
            title: "overshoot".into(),
            x_label: "error normalisation [%/(m/s)]".into(),
            y_label: "overshoot [%]".into(),
            lines: vec![
                plot::Line::solid(
                    "overshoot",
                    0,
                    rows.iter()
                        .map(|r| (r.error_gain_pct_per_mps, r.overshoot_pct.min(20.0)))
                        .collect(),
                ),
                plot::Line::dashed("0.5 %", 1, vec![(0.0, 0.5), (600.0, 0.5)]),
            ],
            bounds: Some([0.0, 600.0, 0.0, 5.0]),
            ..plot::Chart::default()
        },
    ];
    plot::write_svg(file, (900, 700), plot::Layout::Column, &charts)?;
    Ok(())
}
