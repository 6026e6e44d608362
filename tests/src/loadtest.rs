//! The fleet load test (issue 7): a real mothership with N robots in P worker processes, missions
//! that keep them busy, C WebSocket clients at H Hz; measures deadline misses, latencies, ingest
//! rate, CPU and memory, and checks them against targets. The `loadtest` binary is a thin
//! command line over [`run`]; the smoke test calls [`run`] in-process with tiny numbers.

use crate::{Mothership, Options};
use anyhow::{Context, Result, bail};
use clap::Parser;
use futures_util::StreamExt;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Headless fleet load test: starts a mothership (release binaries beside this one) with
/// `--robots` robots in `--procs` worker processes, submits missions that keep every robot busy,
/// attaches `--clients` WebSocket clients at `--hz`, measures for `--duration` seconds, prints a
/// report and exits non-zero when a target is missed.
#[derive(Debug, Clone, Parser, Serialize)]
#[command(name = "loadtest", version)]
pub struct LoadConfig {
    /// robots in the fleet (r1…rN)
    #[arg(long, default_value_t = 200)]
    pub robots: usize,
    /// worker processes; each hosts ceil(robots/procs) robots (`--robots-per-worker`)
    #[arg(long, default_value_t = 4)]
    pub procs: usize,
    /// WebSocket telemetry clients
    #[arg(long, default_value_t = 5)]
    pub clients: usize,
    /// state-frame rate of every client [Hz] (1..=100)
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub hz: u32,
    /// measurement window [s] after the warm-up; with --until-done, the longest wait for the
    /// missions
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// warm-up after the missions are dispatched, not measured [s]
    #[arg(long, default_value_t = 5.0)]
    pub warmup: f64,
    /// worker time scale: 1 real time, 0 as fast as the mothership acknowledges
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// a state batch every N control steps (the workers' `--state-every`) [default: the
    /// worker's: 1 at a time scale, 4 at time scale 0]
    #[arg(long, value_name = "N")]
    pub state_every: Option<u32>,
    /// SCHED_FIFO priority of the workers' control threads (their `--rt-priority`; 0: the
    /// normal scheduler) [default: the worker's: 10]
    #[arg(long, value_name = "N")]
    pub rt_priority: Option<u8>,
    /// measure until every mission is done (headless throughput) instead of for --duration;
    /// reports the sim-time to wall-time ratio and checks it against --min-sim-ratio
    #[arg(long)]
    pub until_done: bool,
    /// robots per mission: the fleet is split into missions of this many robots, each over its
    /// own square trash map
    #[arg(long, default_value_t = 25)]
    pub mission_robots: usize,
    /// side of each mission's square trash map [m] (1000: 1 km²)
    #[arg(long, default_value_t = 400.0)]
    pub map_side_m: f64,
    /// trash density of the maps [kg/m²]
    #[arg(long, default_value_t = 0.05)]
    pub density: f64,
    /// hopper capacity given to every robot in the missions [kg] (smaller: more runs)
    #[arg(long, default_value_t = 100.0)]
    pub capacity_kg: f64,
    /// target: largest share of 5 ms control steps that are late [%]
    #[arg(long, default_value_t = 0.1)]
    pub max_miss_pct: f64,
    /// target: worker → server latency p99 [ms]
    #[arg(long, default_value_t = 1.0)]
    pub max_server_p99_ms: f64,
    /// target: worker → WebSocket client latency p99 may exceed one frame period by this [ms]
    #[arg(long, default_value_t = 10.0)]
    pub ws_slack_ms: f64,
    /// target with --until-done: smallest sim-time to wall-time ratio
    #[arg(long, default_value_t = 500.0)]
    pub min_sim_ratio: f64,
    /// longest wait for every robot to come up [s]
    #[arg(long, default_value_t = 120.0)]
    pub up_timeout: f64,
    /// print the report as JSON on stdout
    #[arg(long)]
    pub json: bool,
    /// a flood of slow clients during the window: N connections that each send a request
    /// head promising a 100 kB body and then nothing, each reconnecting 100 ms after the
    /// server closes it (0: none)
    #[arg(long, default_value_t = 0)]
    pub slow_clients: usize,
    /// the simulated sea: a surface current, SPEED_MPS@TO_DEG (passed to the mothership)
    #[arg(long, value_name = "SPEED_MPS@TO_DEG")]
    pub current: Option<String>,
    /// the simulated sea: the wind, SPEED_MPS@FROM_DEG (passed to the mothership)
    #[arg(long, value_name = "SPEED_MPS@FROM_DEG")]
    pub wind: Option<String>,
    /// an extra argument for the mothership, e.g. --mothership-arg=--berths=4 or
    /// --mothership-arg=--avoidance=off (repeatable)
    #[arg(
        long = "mothership-arg",
        value_name = "ARG",
        allow_hyphen_values = true
    )]
    pub mothership_args: Vec<String>,
    /// the robots run on "other hosts": `--procs` `sim-worker run --remote` processes, each in
    /// an iceoryx2 instance of its own, joining the mothership over Zenoh on 127.0.0.1 (README
    /// "Robots on other hosts"); needs a --time-scale above 0
    #[arg(long)]
    pub remote: bool,
}

impl Default for LoadConfig {
    fn default() -> Self {
        Self::parse_from(["loadtest"])
    }
}

/// What a do-nothing probe thread saw of the machine: it sleeps 1 ms at a time (under
/// SCHED_FIFO priority 20 when permitted, above the workers' 10) and records how late it woke.
/// Under SCHED_FIFO, a gap of more than 5 ms is time the machine itself (hypervisor, kernel)
/// did not run a ready real-time thread: a worker's 5 ms step waiting then is not the fleet's doing.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct StallProbe {
    /// whether the probe ran under SCHED_FIFO
    pub fifo: bool,
    /// wake-ups more than 5 ms after the previous one
    pub gaps_over_5ms: u64,
    /// the longest time between two wake-ups [ms]
    pub worst_gap_ms: f64,
}

/// Starts the probe; it stops and reports when `stop` is set.
fn stall_probe(stop: Arc<AtomicBool>) -> std::thread::JoinHandle<StallProbe> {
    std::thread::spawn(move || {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        };
        let fifo = ThreadPriorityValue::try_from(20u8).is_ok_and(|v| {
            thread_priority::set_thread_priority_and_policy(
                thread_priority::thread_native_id(),
                ThreadPriority::Crossplatform(v),
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            )
            .is_ok()
        });
        let mut p = StallProbe {
            fifo,
            ..StallProbe::default()
        };
        let mut last = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(1));
            let now = Instant::now();
            let gap_ms = now.duration_since(last).as_secs_f64() * 1e3;
            last = now;
            if gap_ms > 5.0 {
                p.gaps_over_5ms += 1;
            }
            p.worst_gap_ms = p.worst_gap_ms.max(gap_ms);
        }
        p
    })
}

/// p50, p99 and max of a latency [ms], with the sample count.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Latency {
    /// samples
    pub n: usize,
    /// median [ms]
    pub p50_ms: f64,
    /// 99th percentile [ms]
    pub p99_ms: f64,
    /// largest [ms]
    pub max_ms: f64,
}

impl Latency {
    fn of(mut ns: Vec<u64>) -> Self {
        if ns.is_empty() {
            return Self::default();
        }
        ns.sort_unstable();
        let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] as f64 / 1e6;
        Self {
            n: ns.len(),
            p50_ms: q(0.5),
            p99_ms: q(0.99),
            max_ms: q(1.0),
        }
    }
}

/// CPU and memory of a set of processes over the window.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ProcUse {
    /// processes
    pub processes: usize,
    /// CPU over the window, summed over the processes [% of one core]
    pub cpu_pct: f64,
    /// resident memory at the end, summed [MiB]
    pub rss_mib: f64,
    /// peak resident memory, summed [MiB]
    pub peak_rss_mib: f64,
}

/// What a load test measured.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Report {
    /// robots
    pub robots: usize,
    /// worker processes
    pub procs: usize,
    /// robots per worker process
    pub robots_per_worker: usize,
    /// WebSocket clients
    pub clients: usize,
    /// client rate [Hz]
    pub hz: u32,
    /// worker time scale
    pub time_scale: f64,
    /// measured wall time [s]
    pub window_s: f64,
    /// control steps in the window (summed over the workers)
    pub steps: u64,
    /// of which late
    pub deadline_misses: u64,
    /// late share [%]
    pub deadline_miss_pct: f64,
    /// late steps in each second of the window (where misses come in bursts, the machine stalled)
    pub misses_per_second: Vec<u64>,
    /// the machine's own stalls over the window, seen by a probe thread
    pub stall_probe: StallProbe,
    /// worker publish → server receipt (read from client 0's frames: each state once)
    pub worker_to_server: Latency,
    /// worker publish → WebSocket client receipt
    pub worker_to_ws: Latency,
    /// state batches ingested per second
    pub batches_per_s: f64,
    /// robot states ingested per second (batches × robots per batch)
    pub states_per_s: f64,
    /// state frames received per second, over all clients
    pub ws_frames_per_s: f64,
    /// mean sim time advanced per wall second (robot sim seconds / wall seconds)
    pub sim_to_wall: f64,
    /// growth of the mothership's database (file and WAL) over the window [bytes]
    pub db_growth_bytes: u64,
    /// that growth per robot and hour of wall time (track samples are taken in wall time, so
    /// at time scale 1 this is the size a day of work costs) [bytes]
    pub db_bytes_per_robot_hour: f64,
    /// missions submitted
    pub missions: usize,
    /// missions done at the end
    pub missions_done: usize,
    /// runs finished at the end
    pub runs_finished: usize,
    /// trash on the missions' maps, as the mothership's world holds it [kg]
    #[serde(default)]
    pub trash_initial_kg: f64,
    /// of it, what the robots' intakes took (measured in the world, from their state streams)
    /// [kg]
    #[serde(default)]
    pub trash_collected_kg: f64,
    /// collected / initial over the missions: the achieved coverage by mass
    #[serde(default)]
    pub covered_fraction: f64,
    /// the closest two robots' hulls came, from the mothership's start to the end [m]
    /// (measured from the state streams; `null`: none came within 13.7 m)
    #[serde(default)]
    pub min_separation_m: Option<f64>,
    /// episodes of two hulls closer than the mothership's safety distance (contacts included)
    #[serde(default)]
    pub near_misses: u64,
    /// episodes of two hulls touching
    #[serde(default)]
    pub contacts: u64,
    /// the mothership process
    pub server: ProcUse,
    /// the worker processes
    pub workers: ProcUse,
    /// this harness
    pub harness: ProcUse,
    /// the machine's 1-minute load average at the start and the end
    pub load_avg: [f64; 2],
    /// errors seen (lost robots, closed WebSockets, failed requests, ...)
    pub errors: Vec<String>,
    /// targets missed
    pub failures: Vec<String>,
    /// what the slow clients of `--slow-clients` saw
    #[serde(default)]
    pub flood: FloodStats,
}

/// What the slow clients of `--slow-clients` saw, summed over them.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct FloodStats {
    /// slow clients
    pub clients: usize,
    /// connections opened
    pub connections: u64,
    /// closed by the server after a 408 (the body read timeout)
    pub answered_408: u64,
    /// closed by the server after a 503 (the connection limit)
    pub answered_503: u64,
    /// closed by the server without an answer (the limit, when the 503 was lost)
    pub closed_silently: u64,
    /// connect or send failed
    pub failed: u64,
    /// the longest any connection stayed open [s]
    pub longest_open_s: f64,
}

/// One slow client: connects, promises a body, waits for the server to close, again.
async fn slow_client(addr: String, stop: Arc<AtomicBool>) -> FloodStats {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    const HEAD: &[u8] = b"POST /api/v1/plan HTTP/1.1\r\nhost: x\r\n\
content-type: application/json\r\ncontent-length: 100000\r\n\r\n";
    let mut st = FloodStats {
        clients: 1,
        ..FloodStats::default()
    };
    while !stop.load(Ordering::Relaxed) {
        st.connections += 1;
        let opened = Instant::now();
        let connect = tokio::net::TcpStream::connect(&addr);
        let mut s = match tokio::time::timeout(Duration::from_secs(2), connect).await {
            Ok(Ok(s)) => s,
            _ => {
                st.failed += 1;
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        if s.write_all(HEAD).await.is_err() {
            st.failed += 1;
            tokio::time::sleep(Duration::from_millis(100)).await;
            continue;
        }
        let mut got = Vec::new();
        let mut buf = [0u8; 1024];
        loop {
            if stop.load(Ordering::Relaxed) {
                return st;
            }
            match tokio::time::timeout(Duration::from_millis(250), s.read(&mut buf)).await {
                Err(_) => continue,
                Ok(Ok(0) | Err(_)) => break,
                Ok(Ok(n)) => got.extend_from_slice(&buf[..n.min(64)]),
            }
        }
        st.longest_open_s = st.longest_open_s.max(opened.elapsed().as_secs_f64());
        if got.starts_with(b"HTTP/1.1 408") {
            st.answered_408 += 1;
        } else if got.starts_with(b"HTTP/1.1 503") {
            st.answered_503 += 1;
        } else {
            st.closed_silently += 1;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    st
}

impl Report {
    /// Checks the targets of `cfg`; fills and returns [`Report::failures`].
    pub fn check(&mut self, cfg: &LoadConfig) -> &[String] {
        let mut f = Vec::new();
        if self.steps == 0 {
            f.push("no control steps measured".to_string());
        }
        if self.deadline_miss_pct >= cfg.max_miss_pct && cfg.time_scale > 0.0 {
            f.push(format!(
                "deadline misses {:.4} % ≥ {} %",
                self.deadline_miss_pct, cfg.max_miss_pct
            ));
        }
        // the server's receipt times are read from the clients' frames: none without clients
        if self.worker_to_server.n == 0 && cfg.clients > 0 {
            f.push("no worker → server latency samples".into());
        } else if self.worker_to_server.n > 0
            && self.worker_to_server.p99_ms >= cfg.max_server_p99_ms
            && cfg.time_scale > 0.0
        {
            f.push(format!(
                "worker → server p99 {:.3} ms ≥ {} ms",
                self.worker_to_server.p99_ms, cfg.max_server_p99_ms
            ));
        }
        let ws_limit = 1000.0 / f64::from(cfg.hz) + cfg.ws_slack_ms;
        if cfg.clients > 0 {
            if self.worker_to_ws.n == 0 {
                f.push("no worker → WebSocket latency samples".into());
            } else if self.worker_to_ws.p99_ms >= ws_limit && cfg.time_scale > 0.0 {
                f.push(format!(
                    "worker → WebSocket p99 {:.2} ms ≥ {ws_limit} ms",
                    self.worker_to_ws.p99_ms
                ));
            }
        }
        if cfg.until_done {
            if self.missions_done < self.missions {
                f.push(format!(
                    "{} of {} missions done",
                    self.missions_done, self.missions
                ));
            }
            if self.sim_to_wall < cfg.min_sim_ratio {
                f.push(format!(
                    "sim/wall {:.0}× < {}×",
                    self.sim_to_wall, cfg.min_sim_ratio
                ));
            }
        }
        if !self.errors.is_empty() {
            f.push(format!("{} errors", self.errors.len()));
        }
        self.failures = f;
        &self.failures
    }

    /// A human-readable summary.
    pub fn text(&self) -> String {
        let l = |x: &Latency| {
            format!(
                "p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms ({} samples)",
                x.p50_ms, x.p99_ms, x.max_ms, x.n
            )
        };
        let p = |x: &ProcUse| {
            format!(
                "{:.1} % CPU, RSS {:.1} MiB (peak {:.1}) in {} process(es)",
                x.cpu_pct, x.rss_mib, x.peak_rss_mib, x.processes
            )
        };
        let mut s = format!(
            "{} robots in {} worker process(es) ({} each), {} client(s) at {} Hz, time scale {}, \
             {:.1} s measured, load {:.2} → {:.2}\n",
            self.robots,
            self.procs,
            self.robots_per_worker,
            self.clients,
            self.hz,
            self.time_scale,
            self.window_s,
            self.load_avg[0],
            self.load_avg[1]
        );
        s += &format!(
            "  deadline misses   {} of {} steps ({:.4} %)\n",
            self.deadline_misses, self.steps, self.deadline_miss_pct
        );
        if self.deadline_misses > 0 {
            let busy: Vec<String> = self
                .misses_per_second
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(i, n)| format!("{n}@{}s", i + 1))
                .collect();
            s += &format!("    late steps by second: {}\n", busy.join(" "));
        }
        s += &format!(
            "  machine stalls    {} probe wake-ups > 5 ms late, worst {:.1} ms ({})\n",
            self.stall_probe.gaps_over_5ms,
            self.stall_probe.worst_gap_ms,
            if self.stall_probe.fifo {
                "SCHED_FIFO probe"
            } else {
                "normal-priority probe: includes CPU contention"
            }
        );
        s += &format!("  worker → server   {}\n", l(&self.worker_to_server));
        s += &format!("  worker → ws       {}\n", l(&self.worker_to_ws));
        s += &format!(
            "  ingest            {:.0} batches/s, {:.0} robot states/s; {:.1} ws frames/s\n",
            self.batches_per_s, self.states_per_s, self.ws_frames_per_s
        );
        s += &format!("  sim/wall          {:.1}×\n", self.sim_to_wall);
        if self.flood.clients > 0 {
            let f = &self.flood;
            s += &format!(
                "  slow clients      {} promising 100 kB bodies: {} connections, {} answered 408, \
                 {} answered 503, {} closed silently, {} failed; longest open {:.1} s\n",
                f.clients,
                f.connections,
                f.answered_408,
                f.answered_503,
                f.closed_silently,
                f.failed,
                f.longest_open_s
            );
        }
        s += &format!(
            "  database          +{:.2} MB in the window, {:.0} kB per robot-hour\n",
            self.db_growth_bytes as f64 / 1e6,
            self.db_bytes_per_robot_hour / 1e3
        );
        s += &format!(
            "  missions          {} of {} done, {} runs finished\n",
            self.missions_done, self.missions, self.runs_finished
        );
        s += &format!(
            "  trash             {:.1} of {:.1} kg collected: covered {:.2} % by mass\n",
            self.trash_collected_kg,
            self.trash_initial_kg,
            self.covered_fraction * 100.0
        );
        s += &format!(
            "  separation        closest hulls {}, {} near misses, {} contacts\n",
            self.min_separation_m
                .map_or("> 13.7 m".to_string(), |m| format!("{m:.2} m")),
            self.near_misses,
            self.contacts
        );
        s += &format!("  server            {}\n", p(&self.server));
        s += &format!("  workers           {}\n", p(&self.workers));
        s += &format!("  harness           {}\n", p(&self.harness));
        for e in &self.errors {
            s += &format!("  error: {e}\n");
        }
        if self.failures.is_empty() {
            s += "  targets: all met\n";
        } else {
            for f in &self.failures {
                s += &format!("  MISSED: {f}\n");
            }
        }
        s
    }
}

/// The 1-minute load average.
pub fn load_avg() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN)
}

/// (utime + stime [ticks], VmRSS [kB], VmHWM [kB]) of `pid`.
pub(crate) fn proc_sample(pid: u32) -> Option<(u64, u64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // fields after the command name, which is in parentheses and may hold spaces
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // rest[0] is field 3 (state): utime is field 14, stime 15
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    Some((ticks, kb("VmRSS:"), kb("VmHWM:")))
}

fn clk_tck() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse().ok())
        .unwrap_or(100.0)
}

fn proc_use(pids: &[u32], before: &HashMap<u32, u64>, window_s: f64, tck: f64) -> ProcUse {
    let mut u = ProcUse {
        processes: pids.len(),
        ..ProcUse::default()
    };
    for &pid in pids {
        if let Some((ticks, rss, hwm)) = proc_sample(pid) {
            let t0 = before.get(&pid).copied().unwrap_or(ticks);
            u.cpu_pct += ticks.saturating_sub(t0) as f64 / tck / window_s.max(1e-9) * 100.0;
            u.rss_mib += rss as f64 / 1024.0;
            u.peak_rss_mib += hwm as f64 / 1024.0;
        }
    }
    u
}

fn ticks_of(pids: &[u32]) -> HashMap<u32, u64> {
    pids.iter()
        .filter_map(|&p| proc_sample(p).map(|s| (p, s.0)))
        .collect()
}

/// The counters of `/api/v1/metrics` this test reads.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Counters {
    pub(crate) steps: f64,
    pub(crate) misses: f64,
    pub(crate) batches: f64,
    pub(crate) lost: f64,
    pub(crate) stalled: f64,
    /// NaN while no two hulls came within the measured range
    pub(crate) min_separation_m: f64,
    pub(crate) near_misses: f64,
    pub(crate) contacts: f64,
}

pub(crate) async fn counters(m: &Mothership) -> Result<Counters> {
    let text = m
        .http
        .get(format!("{}/api/v1/metrics", m.base))
        .send()
        .await?
        .text()
        .await?;
    let mut c = Counters::default();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let Some((name, v)) = line.rsplit_once(' ') else {
            continue;
        };
        let (v, raw): (f64, &str) = (v.parse().unwrap_or(0.0), v);
        match name {
            "skimmer_control_steps_total" => c.steps = v,
            "skimmer_control_deadline_misses_total" => c.misses = v,
            "skimmer_states_received_total" => c.batches = v,
            "skimmer_robots{health=\"lost\"}" => c.lost = v,
            "skimmer_ws_clients_stalled_total" => c.stalled = v,
            "skimmer_fleet_min_separation_m" => {
                c.min_separation_m = raw.parse().unwrap_or(f64::NAN)
            }
            "skimmer_fleet_near_misses_total" => c.near_misses = v,
            "skimmer_fleet_contacts_total" => c.contacts = v,
            _ => {}
        }
    }
    Ok(c)
}

/// A state frame, only the fields this test reads.
#[derive(Deserialize)]
struct Frame {
    #[serde(default)]
    robots: Vec<FrameRobot>,
}

#[derive(Deserialize)]
struct FrameRobot {
    publish_unix_ns: u64,
    receive_unix_ns: u64,
}

/// What the WebSocket clients collect.
#[derive(Debug, Default)]
struct Collected {
    /// worker → server [ns], each state once (from client 0)
    server: Vec<u64>,
    /// worker → client [ns], every robot of every frame of every client
    ws: Vec<u64>,
    frames: u64,
    errors: Vec<String>,
}

async fn ws_client(
    url: String,
    index: usize,
    measuring: Arc<std::sync::atomic::AtomicBool>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    out: Arc<Mutex<Collected>>,
) {
    use std::sync::atomic::Ordering;
    let (mut ws, _) = match tokio_tungstenite::connect_async(&url).await {
        Ok(x) => x,
        Err(e) => {
            lock(&out)
                .errors
                .push(format!("client {index}: connect: {e}"));
            return;
        }
    };
    let mut last_pub: Vec<u64> = Vec::new();
    let mut server = Vec::new();
    let mut lat = Vec::new();
    let mut frames = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let msg = match tokio::time::timeout(Duration::from_millis(500), ws.next()).await {
            Err(_) => continue,
            Ok(None) => {
                lock(&out).errors.push(format!("client {index}: closed"));
                break;
            }
            Ok(Some(Err(e))) => {
                lock(&out).errors.push(format!("client {index}: {e}"));
                break;
            }
            Ok(Some(Ok(m))) => m,
        };
        let arrived = skimmer_proto::shm::unix_ns();
        let Ok(text) = msg.to_text() else { continue };
        if !text.starts_with("{\"type\":\"state\"") || !measuring.load(Ordering::Relaxed) {
            continue;
        }
        let Ok(f) = serde_json::from_str::<Frame>(text) else {
            lock(&out)
                .errors
                .push(format!("client {index}: unparsable state frame"));
            continue;
        };
        frames += 1;
        if last_pub.len() < f.robots.len() {
            last_pub.resize(f.robots.len(), 0);
        }
        for (i, r) in f.robots.iter().enumerate() {
            if r.publish_unix_ns == 0 {
                continue; // not up yet
            }
            lat.push(arrived.saturating_sub(r.publish_unix_ns));
            if index == 0 && last_pub[i] != r.publish_unix_ns {
                last_pub[i] = r.publish_unix_ns;
                server.push(r.receive_unix_ns.saturating_sub(r.publish_unix_ns));
            }
        }
    }
    let _ = ws.close(None).await;
    let mut o = lock(&out);
    o.server.extend(server);
    o.ws.extend(lat);
    o.frames += frames;
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The missions: the fleet in groups of `mission_robots`, each over its own square map north of
/// the mothership.
fn missions(cfg: &LoadConfig, ids: &[String]) -> Vec<Value> {
    let l = cfg.map_side_m;
    let (x0, y0) = (-l / 2.0, 10.0);
    ids.chunks(cfg.mission_robots.max(1))
        .map(|group| {
            let fleet: Vec<Value> = group
                .iter()
                .map(|id| json!({"id": id, "capacity_kg": cfg.capacity_kg}))
                .collect();
            json!({
                "map": {
                    "frame": "local",
                    "mothership": [0.0, 0.0],
                    "regions": [{
                        "polygon": [[x0, y0], [x0 + l, y0], [x0 + l, y0 + l], [x0, y0 + l]],
                        "density_kg_per_m2": cfg.density
                    }]
                },
                "fleet": fleet
            })
        })
        .collect()
}

/// (missions done, runs finished) of the missions `ids`.
async fn mission_progress(m: &Mothership, ids: &[u64]) -> Result<(usize, usize)> {
    let v = m.get("/api/v1/missions").await?;
    let mut done = 0;
    let mut runs = 0;
    for s in v.as_array().context("missions list")? {
        if s["id"].as_u64().is_some_and(|id| ids.contains(&id)) {
            done += usize::from(s["status"] == "done");
            runs += s["runs_finished"].as_u64().unwrap_or(0) as usize;
        }
    }
    Ok((done, runs))
}

/// (initial, collected) trash [kg] of the missions `ids`, from their reports.
async fn mission_trash(m: &Mothership, ids: &[u64]) -> Result<(f64, f64)> {
    let (mut initial, mut collected) = (0.0, 0.0);
    for id in ids {
        let r = m.get(&format!("/api/v1/missions/{id}/report")).await?;
        initial += r["initial_kg"].as_f64().context("initial_kg")?;
        collected += r["collected_kg"].as_f64().context("collected_kg")?;
    }
    Ok((initial, collected))
}

/// Progress reporting: an indicatif bar on a terminal, nothing otherwise.
pub trait Progress {
    /// a new phase with `len` steps
    fn phase(&self, msg: &str, len: u64);
    /// position in the phase
    fn set(&self, pos: u64);
}

/// No progress output.
#[derive(Debug)]
pub struct Quiet;

impl Progress for Quiet {
    fn phase(&self, _msg: &str, _len: u64) {}
    fn set(&self, _pos: u64) {}
}

/// Runs the load test and checks its targets (the report's `failures`).
pub async fn run(cfg: &LoadConfig, progress: &dyn Progress) -> Result<Report> {
    use std::sync::atomic::{AtomicBool, Ordering};
    if cfg.robots == 0 || cfg.procs == 0 {
        bail!("--robots and --procs must be at least 1");
    }
    if !cfg.duration.is_finite() || cfg.duration <= 0.0 || !cfg.warmup.is_finite() {
        bail!("--duration must be > 0");
    }
    let per = cfg.robots.div_ceil(cfg.procs);
    if per > 256 {
        bail!("{per} robots per process: at most 256 (use more --procs)");
    }
    let procs = cfg.robots.div_ceil(per);
    let load0 = load_avg();
    progress.phase("starting the fleet", cfg.robots as u64);
    let worker_flags: Vec<String> = [
        cfg.state_every.map(|n| format!("--state-every={n}")),
        cfg.rt_priority.map(|n| format!("--rt-priority={n}")),
    ]
    .into_iter()
    .flatten()
    .collect();
    // remote: the workers' sizes (the last may host fewer), their keys and the hub's port
    let remote_workers: Vec<(String, usize)> = if cfg.remote {
        if cfg.time_scale <= 0.0 {
            bail!("--remote needs a --time-scale above 0");
        }
        (0..procs)
            .map(|k| (format!("w{}", k + 1), per.min(cfg.robots - k * per)))
            .collect()
    } else {
        Vec::new()
    };
    // (removed when the run ends)
    let ids: Vec<&str> = remote_workers.iter().map(|(w, _)| w.as_str()).collect();
    let keys = match cfg.remote {
        true => Some(crate::remote::Keys::make("loadtest", &ids)?),
        false => None,
    };
    let hub_port = crate::remote::free_port()?;
    let remote_flags = if let Some(keys) = &keys {
        let sizes: Vec<(&str, usize)> = remote_workers
            .iter()
            .map(|(w, n)| (w.as_str(), *n))
            .collect();
        crate::remote::mothership_args(hub_port, &sizes, &keys.mothership, 32.0)
    } else {
        Vec::new()
    };
    let m = Mothership::start(Options {
        robots: if cfg.remote { 0 } else { cfg.robots },
        robots_per_worker: per,
        time_scale: cfg.time_scale,
        extra: worker_flags
            .iter()
            .map(|a| format!("--worker-arg={a}"))
            .chain(remote_flags)
            .chain(cfg.current.iter().map(|c| format!("--current={c}")))
            .chain(cfg.wind.iter().map(|w| format!("--wind={w}")))
            .chain(cfg.mothership_args.iter().cloned())
            .collect(),
        ..Options::default()
    })?;
    eprintln!("loadtest: mothership at {}", m.base);
    let endpoint = format!("tcp/127.0.0.1:{hub_port}");
    let remotes = match &keys {
        Some(keys) => remote_workers
            .iter()
            .map(|(w, n)| {
                crate::remote::RemoteWorker::spawn(w, *n, &endpoint, &keys.dir, &worker_flags, None)
            })
            .collect::<Result<Vec<_>>>()?,
        None => Vec::new(),
    };
    let worker_pids_now = || -> Vec<u32> {
        if cfg.remote {
            remotes
                .iter()
                .filter_map(crate::remote::RemoteWorker::pid)
                .collect()
        } else {
            m.worker_pids()
        }
    };
    let up_deadline = Instant::now() + Duration::from_secs_f64(cfg.up_timeout);
    loop {
        let v = m.get("/api/v1/robots").await.unwrap_or(Value::Null);
        let up = v
            .as_array()
            .map_or(0, |a| a.iter().filter(|r| r["health"] == "up").count());
        progress.set(up as u64);
        if up == cfg.robots {
            break;
        }
        if Instant::now() > up_deadline {
            bail!(
                "{up} of {} robots up after {} s",
                cfg.robots,
                cfg.up_timeout
            );
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }

    // the clients first, then the missions
    let measuring = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    let collected = Arc::new(Mutex::new(Collected::default()));
    let url = format!("ws://127.0.0.1:{}/api/v1/telemetry?hz={}", m.port(), cfg.hz);
    let clients: Vec<_> = (0..cfg.clients)
        .map(|i| {
            tokio::spawn(ws_client(
                url.clone(),
                i,
                measuring.clone(),
                stop.clone(),
                collected.clone(),
            ))
        })
        .collect();

    let mut errors = Vec::new();
    let mut ids = Vec::new();
    let fleet_ids: Vec<String> = m
        .get("/api/v1/robots")
        .await?
        .as_array()
        .context("robots list")?
        .iter()
        .filter_map(|r| r["id"].as_str().map(String::from))
        .collect();
    let bodies = missions(cfg, &fleet_ids);
    progress.phase("submitting missions", bodies.len() as u64);
    for (i, body) in bodies.iter().enumerate() {
        match m.post("/api/v1/missions", body).await {
            Ok((201, v)) => ids.extend(v["id"].as_u64()),
            Ok((s, v)) => errors.push(format!("mission {i}: HTTP {s}: {v}")),
            Err(e) => errors.push(format!("mission {i}: {e:#}")),
        }
        progress.set(i as u64 + 1);
    }
    if !cfg.until_done && cfg.warmup > 0.0 {
        progress.phase("warm-up", (cfg.warmup * 10.0) as u64);
        let t = Instant::now();
        while t.elapsed().as_secs_f64() < cfg.warmup {
            tokio::time::sleep(Duration::from_millis(100)).await;
            progress.set((t.elapsed().as_secs_f64() * 10.0) as u64);
        }
    }

    // the window
    let tck = clk_tck();
    let server_pids: Vec<u32> = m.pid().into_iter().collect();
    let worker_pids = worker_pids_now();
    let me = vec![std::process::id()];
    let (s0, w0, h0) = (
        ticks_of(&server_pids),
        ticks_of(&worker_pids),
        ticks_of(&me),
    );
    let c0 = counters(&m).await?;
    let db0 = db_bytes(&m.db);
    measuring.store(true, Ordering::Relaxed);
    let t0 = Instant::now();
    // the flood starts with the window: the harness's own pooled connection (used every
    // second below) keeps its slot, so /metrics stays readable past the connection limit
    let flood: Vec<_> = (0..cfg.slow_clients)
        .map(|_| tokio::spawn(slow_client(format!("127.0.0.1:{}", m.port()), stop.clone())))
        .collect();
    let probe_stop = Arc::new(AtomicBool::new(false));
    let probe = stall_probe(Arc::clone(&probe_stop));
    let mut misses_per_second = Vec::new();
    let (mut last_misses, mut next_second) = (c0.misses, 1.0);
    progress.phase(
        if cfg.until_done {
            "missions"
        } else {
            "measuring"
        },
        if cfg.until_done {
            ids.len() as u64
        } else {
            cfg.duration.ceil() as u64
        },
    );
    let mut done_runs = (0, 0);
    loop {
        tokio::time::sleep(Duration::from_millis(250)).await;
        let el = t0.elapsed().as_secs_f64();
        if el >= next_second {
            next_second += 1.0;
            if let Ok(c) = counters(&m).await {
                misses_per_second.push((c.misses - last_misses).max(0.0) as u64);
                last_misses = c.misses;
            }
        }
        if cfg.until_done {
            match mission_progress(&m, &ids).await {
                Ok(p) => done_runs = p,
                Err(e) => errors.push(format!("missions: {e:#}")),
            }
            progress.set(done_runs.0 as u64);
            if done_runs.0 == ids.len() || el >= cfg.duration {
                break;
            }
        } else {
            progress.set(el as u64);
            if el >= cfg.duration {
                break;
            }
        }
    }
    let window_s = t0.elapsed().as_secs_f64();
    // under --slow-clients the server may be full: a few tries
    let mut c1 = counters(&m).await;
    for _ in 0..20 {
        if c1.is_ok() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        c1 = counters(&m).await;
    }
    let c1 = c1?;
    let db_growth_bytes = db_bytes(&m.db).saturating_sub(db0);
    probe_stop.store(true, Ordering::Relaxed);
    let stall_probe = probe.join().unwrap_or_default();
    measuring.store(false, Ordering::Relaxed);
    let server = proc_use(&server_pids, &s0, window_s, tck);
    let workers = proc_use(&worker_pids, &w0, window_s, tck);
    let harness = proc_use(&me, &h0, window_s, tck);
    if !cfg.until_done {
        match mission_progress(&m, &ids).await {
            Ok(p) => done_runs = p,
            Err(e) => errors.push(format!("missions: {e:#}")),
        }
    }
    let (trash_initial_kg, trash_collected_kg) = match mission_trash(&m, &ids).await {
        Ok(t) => t,
        Err(e) => {
            errors.push(format!("mission reports: {e:#}"));
            (0.0, 0.0)
        }
    };
    stop.store(true, Ordering::Relaxed);
    for c in clients {
        let _ = c.await;
    }
    let mut flood_stats = FloodStats::default();
    for f in flood {
        if let Ok(f) = f.await {
            flood_stats.clients += f.clients;
            flood_stats.connections += f.connections;
            flood_stats.answered_408 += f.answered_408;
            flood_stats.answered_503 += f.answered_503;
            flood_stats.closed_silently += f.closed_silently;
            flood_stats.failed += f.failed;
            flood_stats.longest_open_s = flood_stats.longest_open_s.max(f.longest_open_s);
        }
    }
    let col = std::mem::take(&mut *lock(&collected));
    errors.extend(col.errors);
    if c1.lost > 0.0 {
        errors.push(format!("{} robots lost", c1.lost));
    }
    if c1.stalled > c0.stalled {
        errors.push(format!(
            "{} WebSocket clients closed for stalling",
            c1.stalled - c0.stalled
        ));
    }
    let live_workers = worker_pids_now()
        .iter()
        .filter(|pid| std::path::Path::new(&format!("/proc/{pid}")).exists())
        .count();
    if live_workers != procs {
        errors.push(format!("{live_workers} of {procs} worker processes alive"));
    }
    let steps = (c1.steps - c0.steps).max(0.0) as u64;
    let misses = (c1.misses - c0.misses).max(0.0) as u64;
    let batches_per_s = (c1.batches - c0.batches) / window_s;
    let mut report = Report {
        robots: cfg.robots,
        procs,
        robots_per_worker: per,
        clients: cfg.clients,
        hz: cfg.hz,
        time_scale: cfg.time_scale,
        window_s,
        steps,
        deadline_misses: misses,
        deadline_miss_pct: if steps > 0 {
            misses as f64 / steps as f64 * 100.0
        } else {
            0.0
        },
        misses_per_second,
        stall_probe,
        worker_to_server: Latency::of(col.server),
        worker_to_ws: Latency::of(col.ws),
        batches_per_s,
        states_per_s: batches_per_s * cfg.robots as f64 / procs as f64,
        ws_frames_per_s: col.frames as f64 / window_s,
        // each worker step advances its robots by one 5 ms control period
        sim_to_wall: steps as f64 * 0.005 / procs as f64 / window_s,
        db_growth_bytes,
        db_bytes_per_robot_hour: db_growth_bytes as f64 / cfg.robots as f64 / (window_s / 3600.0),
        missions: ids.len(),
        missions_done: done_runs.0,
        runs_finished: done_runs.1,
        trash_initial_kg,
        trash_collected_kg,
        covered_fraction: if trash_initial_kg > 0.0 {
            trash_collected_kg / trash_initial_kg
        } else {
            1.0
        },
        min_separation_m: (!c1.min_separation_m.is_nan()).then_some(c1.min_separation_m),
        near_misses: c1.near_misses as u64,
        contacts: c1.contacts as u64,
        server,
        workers,
        harness,
        load_avg: [load0, load_avg()],
        errors,
        failures: Vec::new(),
        flood: flood_stats,
    };
    report.check(cfg);
    drop(m);
    Ok(report)
}

/// Logical size of the database `db` [bytes]: its pages, those still in the WAL included (the
/// files' sizes would count the WAL's reused space twice). 0 if it cannot be read.
pub(crate) fn db_bytes(db: &std::path::Path) -> u64 {
    let flags = rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY;
    rusqlite::Connection::open_with_flags(db, flags)
        .and_then(|c| {
            c.query_row(
                "SELECT page_count * page_size FROM pragma_page_count(), pragma_page_size()",
                [],
                |r| r.get::<_, i64>(0),
            )
        })
        .map_or(0, |v| v.max(0) as u64)
}
