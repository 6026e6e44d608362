//! The soak test: a mothership kept busy for a long time — missions submitted without pause,
//! WebSocket clients connecting and leaving — sampled every `--sample-s`: the server's resident
//! memory and open file descriptors, the workers' memory, the database's size, deadline misses.
//! It fails when memory or descriptors grow past their bands (compared between the first and the
//! last third of the samples) or robots are lost.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::loadtest::{counters, db_bytes, proc_sample};
use crate::{Mothership, Options, Telemetry};

/// Soak test: a busy mothership sampled over time (see the module docs).
#[derive(Debug, Clone, Parser)]
#[command(name = "soak", version)]
pub struct SoakConfig {
    /// robots in the fleet
    #[arg(long, default_value_t = 200)]
    pub robots: usize,
    /// worker processes
    #[arg(long, default_value_t = 4)]
    pub procs: usize,
    /// worker time scale (1: real time, where the deadline figures mean something)
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// how long [min]
    #[arg(long, default_value_t = 60.0)]
    pub duration_min: f64,
    /// time between samples [s]
    #[arg(long, default_value_t = 60.0)]
    pub sample_s: f64,
    /// missions kept submitted (a new one as soon as one is done)
    #[arg(long, default_value_t = 2)]
    pub missions_in_flight: usize,
    /// side of each mission's square map [m] (default: about 5 min of work for the fleet)
    #[arg(long)]
    pub map_side_m: Option<f64>,
    /// the mothership's unloading berths (`mothership --berths`): with one, a fleet on a small
    /// map spends most of its time in the dock's queue
    #[arg(long, default_value_t = 1)]
    pub berths: usize,
    /// WebSocket clients, each connecting for 5 s, leaving for 1 s, and again
    #[arg(long, default_value_t = 3)]
    pub clients: usize,
    /// band: the server's resident memory may grow this much from the first to the last third [%]
    #[arg(long, default_value_t = 25.0)]
    pub max_rss_growth_pct: f64,
    /// band: the server's open descriptors may differ this much between samples
    #[arg(long, default_value_t = 32)]
    pub max_fd_spread: u64,
    /// print the report as JSON
    #[arg(long)]
    pub json: bool,
}

/// One sample.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Sample {
    /// since the start [s]
    pub t_s: f64,
    /// server resident memory [MiB]
    pub server_rss_mib: f64,
    /// server open file descriptors
    pub server_fds: u64,
    /// workers' resident memory, summed [MiB]
    pub workers_rss_mib: f64,
    /// database size (pages in use) [MB]
    pub db_mb: f64,
    /// late control steps since the last sample [%]
    pub miss_pct: f64,
    /// missions done so far
    pub missions_done: usize,
    /// WebSocket connections made so far
    pub ws_connections: u64,
}

/// What the soak measured.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct SoakReport {
    /// robots
    pub robots: usize,
    /// worker time scale
    pub time_scale: f64,
    /// the samples
    pub samples: Vec<Sample>,
    /// server RSS, median of the last third against the first third [%]
    pub rss_growth_pct: f64,
    /// largest minus smallest descriptor count
    pub fd_spread: u64,
    /// database growth per robot and wall hour [kB]
    pub db_kb_per_robot_hour: f64,
    /// late control steps over the whole run [%]
    pub miss_pct: f64,
    /// missions done
    pub missions_done: usize,
    /// problems (bands exceeded, robots lost, failed requests)
    pub failures: Vec<String>,
}

impl SoakReport {
    /// The report as a table, one line per sample.
    pub fn text(&self) -> String {
        let mut s = format!(
            "soak: {} robots at time scale {}\n     t    rss MiB  fds  workers MiB   db MB  miss %  done  ws\n",
            self.robots, self.time_scale
        );
        for x in &self.samples {
            s += &format!(
                "{:6.0}s {:8.1} {:4} {:12.1} {:7.2} {:7.4} {:5} {:3}\n",
                x.t_s,
                x.server_rss_mib,
                x.server_fds,
                x.workers_rss_mib,
                x.db_mb,
                x.miss_pct,
                x.missions_done,
                x.ws_connections
            );
        }
        s += &format!(
            "rss growth {:.1} %, fd spread {}, database {:.0} kB per robot-hour, misses {:.4} %, \
             {} missions done\n",
            self.rss_growth_pct,
            self.fd_spread,
            self.db_kb_per_robot_hour,
            self.miss_pct,
            self.missions_done
        );
        for f in &self.failures {
            s += &format!("FAILED: {f}\n");
        }
        s
    }
}

fn mission(cfg: &SoakConfig) -> Value {
    // lanes 2 m apart at 2 m/s: a side of sqrt(1200 × robots) m is about 5 min of work
    let l = cfg
        .map_side_m
        .unwrap_or_else(|| (1200.0 * cfg.robots as f64).sqrt());
    json!({"map": {"frame": "local", "mothership": [0.0, 0.0], "regions": [{
        "polygon": [[-l / 2.0, 10.0], [l / 2.0, 10.0], [l / 2.0, 10.0 + l], [-l / 2.0, 10.0 + l]],
        "density_kg_per_m2": 0.01}]}})
}

fn fds(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count() as u64)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Runs the soak; `on_sample` sees each sample as it is taken.
pub async fn run(cfg: &SoakConfig, mut on_sample: impl FnMut(&Sample)) -> Result<SoakReport> {
    let per = cfg.robots.div_ceil(cfg.procs.max(1));
    let m = Mothership::start(Options {
        robots: cfg.robots,
        robots_per_worker: per,
        time_scale: cfg.time_scale,
        extra: vec!["--berths".into(), cfg.berths.to_string()],
        ..Options::default()
    })?;
    m.wait_robots_up(Duration::from_secs(180)).await?;
    let server = m.pid().context("mothership pid")?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let connections = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let mut clients = Vec::new();
    for _ in 0..cfg.clients {
        let (stop, connections, base) = (stop.clone(), connections.clone(), m.base.clone());
        clients.push(tokio::spawn(async move {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok(t) = Telemetry::connect_url(&base, 20).await {
                    connections.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    tokio::time::sleep(Duration::from_secs(5)).await;
                    drop(t);
                }
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }));
    }
    let body = mission(cfg);
    let mut failures = Vec::new();
    let mut open: Vec<u64> = Vec::new();
    let mut done = 0;
    let (start, db0, c0) = (Instant::now(), db_bytes(&m.db), counters(&m).await?);
    let (mut last, mut next_sample) = (counters(&m).await?, 0.0);
    let mut samples = Vec::new();
    let end = cfg.duration_min * 60.0;
    while start.elapsed().as_secs_f64() < end {
        for id in std::mem::take(&mut open) {
            match m.get(&format!("/api/v1/missions/{id}")).await {
                Ok(v) if v["status"] == "done" => done += 1,
                Ok(_) => open.push(id),
                Err(e) => failures.push(format!("mission {id}: {e:#}")),
            }
        }
        while open.len() < cfg.missions_in_flight {
            match m.post("/api/v1/missions", &body).await {
                Ok((201, v)) => open.extend(v["id"].as_u64()),
                Ok((s, v)) => {
                    failures.push(format!("submit: HTTP {s}: {v}"));
                    break;
                }
                Err(e) => {
                    failures.push(format!("submit: {e:#}"));
                    break;
                }
            }
        }
        let t_s = start.elapsed().as_secs_f64();
        if t_s >= next_sample {
            next_sample += cfg.sample_s;
            let c = counters(&m).await?;
            let rss = |pid| proc_sample(pid).map_or(0.0, |p| p.1 as f64 / 1024.0);
            let steps = (c.steps - last.steps).max(1.0);
            let s = Sample {
                t_s,
                server_rss_mib: rss(server),
                server_fds: fds(server),
                workers_rss_mib: m.worker_pids().into_iter().map(rss).sum(),
                db_mb: db_bytes(&m.db) as f64 / 1e6,
                miss_pct: (c.misses - last.misses).max(0.0) / steps * 100.0,
                missions_done: done,
                ws_connections: connections.load(std::sync::atomic::Ordering::Relaxed),
            };
            if c.lost > 0.0 {
                failures.push(format!("{} robots lost at {t_s:.0} s", c.lost));
            }
            on_sample(&s);
            samples.push(s);
            last = c;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for c in clients {
        let _ = c.await;
    }
    let c1 = counters(&m).await?;
    let hours = start.elapsed().as_secs_f64() / 3600.0;
    let third = (samples.len() / 3).max(1);
    let rss_of = |s: &[Sample]| median(s.iter().map(|x| x.server_rss_mib).collect());
    let first = rss_of(&samples[..third.min(samples.len())]);
    let lastv = rss_of(&samples[samples.len().saturating_sub(third)..]);
    let fd_min = samples.iter().map(|s| s.server_fds).min().unwrap_or(0);
    let fd_max = samples.iter().map(|s| s.server_fds).max().unwrap_or(0);
    let mut report = SoakReport {
        robots: cfg.robots,
        time_scale: cfg.time_scale,
        rss_growth_pct: if first > 0.0 {
            (lastv / first - 1.0) * 100.0
        } else {
            0.0
        },
        fd_spread: fd_max - fd_min,
        db_kb_per_robot_hour: db_bytes(&m.db).saturating_sub(db0) as f64
            / 1e3
            / cfg.robots as f64
            / hours,
        miss_pct: (c1.misses - c0.misses).max(0.0) / (c1.steps - c0.steps).max(1.0) * 100.0,
        missions_done: done,
        samples,
        failures,
    };
    if report.rss_growth_pct > cfg.max_rss_growth_pct {
        let msg = format!(
            "server RSS grew {:.1} % > {} %",
            report.rss_growth_pct, cfg.max_rss_growth_pct
        );
        report.failures.push(msg);
    }
    if report.fd_spread > cfg.max_fd_spread {
        let msg = format!(
            "descriptors spread {} > {}",
            report.fd_spread, cfg.max_fd_spread
        );
        report.failures.push(msg);
    }
    Ok(report)
}
