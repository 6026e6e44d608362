//! skimmer-tests: helpers to run a real `mothership` with real `sim-worker` processes and talk to
//! it over HTTP and WebSocket, for the end-to-end tests in `tests/` and the load-test harness.
//!
//! Every [`Mothership`] gets its own iceoryx2 instance, database and port (chosen by the OS on
//! 127.0.0.1), so tests run in parallel; dropping it kills its processes and removes their
//! shared-memory files.

pub mod loadtest;
pub mod relay;
pub mod remote;
pub mod soak;

/// The runtime of the `loadtest` and `soak` commands: two worker threads (the machine has two
/// cores, and the fleet under test needs them more).
pub fn command_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
}

/// How the `loadtest` and `soak` commands end: the report printed (as JSON with `json`, else
/// as `text`), exit status 0 when `failures` is empty, 1 when a target was missed, 2 when the
/// test could not run.
pub fn command_exit<R: serde::Serialize>(
    result: Result<(R, String, usize)>,
    json: bool,
) -> std::process::ExitCode {
    use std::process::ExitCode;
    match result {
        Ok((report, text, failures)) => {
            if json {
                match serde_json::to_string_pretty(&report) {
                    Ok(s) => println!("{s}"),
                    Err(e) => eprintln!("error: {e}"),
                }
            } else {
                print!("{text}");
            }
            if failures == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

use anyhow::{Context, Result, bail};
use futures_util::StreamExt;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The write token every test mothership is started with.
/// Where robot `i` (0-based, in the fleet's order) of a mothership at the origin parks after
/// its runs, with the dock of the default `--berths 1`: its start pose, 10 m × (i + 1) east
/// (`skimmer_server::fleet::shm::start_pose`).
pub fn parking_spot(i: usize) -> [f64; 2] {
    [10.0 * (i + 1) as f64, 0.0]
}

/// The distance of robot state `s` (with `x`, `y`) from [`parking_spot`] `i` [m].
pub fn from_parking_spot(s: &Value, i: usize) -> f64 {
    let p = parking_spot(i);
    (num(s, "x") - p[0]).hypot(num(s, "y") - p[1])
}

pub const TOKEN: &str = "e2e-test-token";

/// The directory holding the workspace's binaries (`target/debug` or `target/release`), found
/// from the running test or harness executable.
pub fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("current executable")?;
    let mut dir = exe.parent().context("executable directory")?.to_path_buf();
    if dir.ends_with("deps") {
        dir.pop();
    }
    for name in ["mothership", "sim-worker"] {
        if !dir.join(name).is_file() {
            bail!(
                "{} missing: build the binaries first (`cargo build --workspace --bins`, as scripts/test.sh does)",
                dir.join(name).display()
            );
        }
    }
    Ok(dir)
}

/// A child's stderr: appended to `path`, or inherited.
pub fn stderr_to(path: Option<&Path>) -> Result<Stdio> {
    Ok(match path {
        Some(p) => std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(p)
            .with_context(|| format!("opening {}", p.display()))?
            .into(),
        None => Stdio::inherit(),
    })
}

/// A unique name for this process and call, usable as an iceoryx2 instance.
pub fn unique(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "{tag}{}x{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// How to start a mothership.
#[derive(Debug, Clone)]
pub struct Options {
    /// robots
    pub robots: usize,
    /// robots per worker process
    pub robots_per_worker: usize,
    /// worker time scale (0: as fast as the mothership keeps up)
    pub time_scale: f64,
    /// extra mothership arguments
    pub extra: Vec<String>,
    /// append the mothership's stderr (and its workers') to this file instead of inheriting it
    pub stderr: Option<PathBuf>,
    /// `RUST_LOG` for the mothership (default: the test's own, else `warn`)
    pub rust_log: Option<String>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            robots: 3,
            robots_per_worker: 1,
            time_scale: 0.0,
            extra: Vec::new(),
            stderr: None,
            rust_log: None,
        }
    }
}

/// A running `mothership` process with its workers.
#[derive(Debug)]
pub struct Mothership {
    child: Option<Child>,
    /// `http://127.0.0.1:PORT`
    pub base: String,
    /// iceoryx2 instance
    pub instance: String,
    /// its database
    pub db: PathBuf,
    /// its working directory (removed on drop)
    pub dir: PathBuf,
    /// the line the mothership printed when it started listening
    pub listening_line: String,
    options: Options,
    http: reqwest::Client,
}

impl Mothership {
    /// Starts a mothership in a fresh directory and waits until it listens.
    pub fn start(options: Options) -> Result<Self> {
        let instance = unique("e2e");
        let dir = std::env::temp_dir().join(format!("skimmer-{instance}"));
        std::fs::create_dir_all(&dir).context("test directory")?;
        let db = dir.join("mothership.db");
        let mut m = Self {
            child: None,
            base: String::new(),
            instance,
            db,
            dir,
            listening_line: String::new(),
            options,
            http: reqwest::Client::builder()
                .timeout(Duration::from_secs(30))
                .build()
                .context("HTTP client")?,
        };
        m.spawn(0)?;
        Ok(m)
    }

    /// (Re)starts the process on the same database and instance; `port` 0 lets the OS choose.
    pub fn spawn(&mut self, port: u16) -> Result<()> {
        let bin = bin_dir()?.join("mothership");
        let mut cmd = Command::new(&bin);
        cmd.arg("--port")
            .arg(port.to_string())
            .arg("--robots")
            .arg(self.options.robots.to_string())
            .arg("--robots-per-worker")
            .arg(self.options.robots_per_worker.to_string())
            .arg("--time-scale")
            .arg(self.options.time_scale.to_string())
            .arg("--db")
            .arg(&self.db)
            .arg("--instance")
            .arg(&self.instance)
            .arg("--token")
            .arg(TOKEN)
            .args(&self.options.extra)
            .current_dir(&self.dir)
            .env(
                "RUST_LOG",
                self.options
                    .rust_log
                    .clone()
                    .unwrap_or_else(|| std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into())),
            )
            .stdin(Stdio::null())
            .stdout(Stdio::piped());
        cmd.stderr(stderr_to(self.options.stderr.as_deref())?);
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting {}", bin.display()))?;
        let stdout = child.stdout.take().context("mothership stdout")?;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut sent = false;
            for line in BufReader::new(stdout)
                .lines()
                .map_while(std::io::Result::ok)
            {
                if !sent && let Some(rest) = line.split("listening on ").nth(1) {
                    let url = rest
                        .split_whitespace()
                        .next()
                        .unwrap_or("")
                        .trim_end_matches('/');
                    let _ = tx.send((url.to_string(), line.clone()));
                    sent = true;
                }
            }
        });
        let (base, line) = rx
            .recv_timeout(Duration::from_secs(60))
            .context("the mothership did not say where it listens within 60 s")?;
        self.base = base;
        self.listening_line = line;
        self.child = Some(child);
        Ok(())
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.base
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .unwrap_or(0)
    }

    /// The mothership's process id.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// `kill -9` the mothership (its workers live on).
    pub fn kill9(&mut self) -> Result<()> {
        if let Some(mut c) = self.child.take() {
            c.kill().context("kill -9 mothership")?;
            let _ = c.wait();
        }
        Ok(())
    }

    /// SIGTERM and wait for a clean exit (its workers are stopped by it).
    pub fn stop(&mut self) -> Result<std::process::ExitStatus> {
        let mut c = self.child.take().context("not running")?;
        signal(c.id(), "TERM")?;
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(s) = c.try_wait()? {
                return Ok(s);
            }
            if Instant::now() > deadline {
                let _ = c.kill();
                bail!("the mothership did not stop within 20 s of SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Process ids of this instance's workers.
    pub fn worker_pids(&self) -> Vec<u32> {
        pids_matching(&format!("sim-worker run --instance {} ", self.instance))
    }

    /// The process id of the worker hosting `worker_id` (for a one-robot worker, the robot id).
    pub fn worker_pid(&self, worker_id: &str) -> Option<u32> {
        let a = pids_matching(&format!("--instance {} ", self.instance));
        a.into_iter().find(|&pid| {
            cmdline(pid).is_some_and(|c| {
                c.contains("sim-worker")
                    && (c.contains(&format!("--robot-id {worker_id} "))
                        || c.ends_with(&format!("--robot-id {worker_id}"))
                        || c.contains(&format!("--worker-id {worker_id} ")))
            })
        })
    }

    /// GET `path` (e.g. `/api/v1/robots`) as JSON.
    pub async fn get(&self, path: &str) -> Result<Value> {
        let r = self.http.get(format!("{}{path}", self.base)).send().await?;
        let status = r.status();
        let v: Value = r
            .json()
            .await
            .with_context(|| format!("GET {path}: body"))?;
        if !status.is_success() {
            bail!("GET {path}: {status}: {v}");
        }
        Ok(v)
    }

    /// POST `body` to `path` with the token; returns the status and the JSON body.
    pub async fn post(&self, path: &str, body: &Value) -> Result<(u16, Value)> {
        let r = self
            .http
            .post(format!("{}{path}", self.base))
            .bearer_auth(TOKEN)
            .json(body)
            .send()
            .await?;
        let status = r.status().as_u16();
        let v = r.json().await.unwrap_or(Value::Null);
        Ok((status, v))
    }

    /// Waits until every robot reports health `up`.
    pub async fn wait_robots_up(&self, timeout: Duration) -> Result<Value> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Ok(v) = self.get("/api/v1/robots").await
                && let Some(a) = v.as_array()
                && a.len() == self.options.robots
                && a.iter().all(|r| r["health"] == "up")
            {
                return Ok(v);
            }
            if Instant::now() > deadline {
                bail!("robots not all up within {timeout:?}");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Polls `GET /missions/{id}` until its status is `status`.
    pub async fn wait_mission(&self, id: u64, status: &str, timeout: Duration) -> Result<Value> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Ok(v) = self.get(&format!("/api/v1/missions/{id}")).await
                && v["status"] == status
            {
                return Ok(v);
            }
            if Instant::now() > deadline {
                let last = self.get(&format!("/api/v1/missions/{id}")).await.ok();
                bail!("mission {id} not {status} within {timeout:?}; last: {last:?}");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// Waits for mission `id` to be done; returns it and its report (`GET /missions/{id}/report`).
    pub async fn finish(&self, id: u64, timeout: Duration) -> Result<(Value, Value)> {
        let done = self.wait_mission(id, "done", timeout).await?;
        let report = self.get(&format!("/api/v1/missions/{id}/report")).await?;
        Ok((done, report))
    }
}

/// The number `v[k]`, or a panic naming it (for the tests' reports).
pub fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

impl Drop for Mothership {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        for pid in self.worker_pids() {
            let _ = signal(pid, "KILL");
        }
        // give the killed processes a moment to go before removing their files
        std::thread::sleep(Duration::from_millis(50));
        skimmer_proto::shm::remove_instance_files(&self.instance);
        // SKIMMER_KEEP_TEST_DIRS=1 keeps the database and logs, to look into a failure
        if std::env::var_os("SKIMMER_KEEP_TEST_DIRS").is_none() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A WebSocket `/api/v1/telemetry` client recording every frame with its arrival time, in a
/// background task (so nothing is missed while the test does other things).
#[derive(Debug)]
pub struct Telemetry {
    frames: Arc<Mutex<Vec<(Instant, Value)>>>,
    task: tokio::task::JoinHandle<()>,
}

impl Telemetry {
    /// Connects to `m`'s telemetry at `hz` frames per second.
    pub async fn connect(m: &Mothership, hz: u32) -> Result<Self> {
        Self::connect_url(&m.base, hz).await
    }

    /// Connects to the telemetry of the mothership at `base` (`http://127.0.0.1:PORT`).
    pub async fn connect_url(base: &str, hz: u32) -> Result<Self> {
        let url = format!(
            "{}/api/v1/telemetry?hz={hz}",
            base.replacen("http://", "ws://", 1)
        );
        let (mut ws, _) = tokio_tungstenite::connect_async(&url)
            .await
            .with_context(|| format!("connecting {url}"))?;
        let frames = Arc::new(Mutex::new(Vec::new()));
        let f = frames.clone();
        let task = tokio::spawn(async move {
            while let Some(Ok(msg)) = ws.next().await {
                let now = Instant::now();
                let Ok(text) = msg.to_text() else { continue };
                if let Ok(v) = serde_json::from_str::<Value>(text) {
                    f.lock().unwrap_or_else(|e| e.into_inner()).push((now, v));
                }
            }
        });
        Ok(Self { frames, task })
    }

    /// Every frame so far, with its arrival time.
    pub fn frames(&self) -> Vec<(Instant, Value)> {
        self.frames
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Every event (the frames' `event` objects) so far, with arrival times.
    pub fn events(&self) -> Vec<(Instant, Value)> {
        self.frames()
            .into_iter()
            .filter(|(_, v)| v["type"] == "event")
            .map(|(t, v)| (t, v["event"].clone()))
            .collect()
    }

    /// The latest state of `robot` seen, if any.
    pub fn last_state(&self, robot: &str) -> Option<Value> {
        let frames = self.frames.lock().unwrap_or_else(|e| e.into_inner());
        frames.iter().rev().find_map(|(_, v)| {
            (v["type"] == "state")
                .then(|| {
                    v["robots"]
                        .as_array()?
                        .iter()
                        .find(|r| r["robot_id"] == robot)
                        .cloned()
                })
                .flatten()
        })
    }

    /// Waits for the first event (from frame index `from` of [`Telemetry::frames`] on) matching
    /// `pred`.
    pub async fn wait_event(
        &self,
        from: usize,
        pred: impl Fn(&Value) -> bool,
        timeout: Duration,
    ) -> Result<(Instant, Value)> {
        let deadline = Instant::now() + timeout;
        loop {
            {
                let frames = self.frames.lock().unwrap_or_else(|e| e.into_inner());
                if let Some((t, v)) = frames
                    .iter()
                    .skip(from)
                    .find(|(_, v)| v["type"] == "event" && pred(&v["event"]))
                {
                    return Ok((*t, v["event"].clone()));
                }
            }
            if Instant::now() > deadline {
                bail!("no matching event within {timeout:?}");
            }
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
    }

    /// Number of frames so far.
    pub fn len(&self) -> usize {
        self.frames.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// No frames yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl Drop for Telemetry {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// Sends signal `sig` (e.g. `KILL`, `TERM`, `STOP`, `CONT`) to `pid`.
pub fn signal(pid: u32, sig: &str) -> Result<()> {
    let s = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(pid.to_string())
        .status()
        .context("running kill")?;
    if !s.success() {
        bail!("kill -{sig} {pid} failed");
    }
    Ok(())
}

fn cmdline(pid: u32) -> Option<String> {
    let raw = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    let parts: Vec<String> = raw
        .split(|&b| b == 0)
        .filter(|p| !p.is_empty())
        .map(|p| String::from_utf8_lossy(p).into_owned())
        .collect();
    // argv[0] is a full path: keep its file name
    let mut out = parts.first().map(|p| {
        Path::new(p)
            .file_name()
            .map_or(p.clone(), |f| f.to_string_lossy().into_owned())
    })?;
    for p in &parts[1..] {
        out.push(' ');
        out.push_str(p);
    }
    Some(out)
}

/// Process ids whose command line (argv joined by spaces, argv[0] as a file name) contains
/// `needle`.
pub fn pids_matching(needle: &str) -> Vec<u32> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|&pid| cmdline(pid).is_some_and(|c| format!("{c} ").contains(needle)))
        .collect()
}

/// A small local-frame trash map: two rectangles near the mothership at the origin.
pub fn small_map() -> Value {
    serde_json::json!({
        "frame": "local",
        "mothership": [0.0, 0.0],
        "regions": [
            {"polygon": [[10, 10], [40, 10], [40, 22], [10, 22]], "density_kg_per_m2": 0.5},
            {"polygon": [[-40, 10], [-12, 10], [-12, 26], [-40, 26]], "holes": [[[-30, 15], [-24, 15], [-24, 20], [-30, 20]]], "density_kg_per_m2": 0.3}
        ]
    })
}

/// A map that is none of the repo's examples: two regions, the first with a hole; with
/// [`two_region_fleet`], 3 robots whose hoppers need several runs each.
pub fn two_region_map() -> Value {
    serde_json::json!({
        "frame": "local",
        "mothership": [0.0, 0.0],
        "regions": [
            {
                "polygon": [[10.0, 10.0], [60.0, 10.0], [60.0, 40.0], [10.0, 40.0]],
                "holes": [[[25.0, 20.0], [40.0, 20.0], [40.0, 30.0], [25.0, 30.0]]],
                "density_kg_per_m2": 0.05
            },
            {
                "polygon": [[70.0, 0.0], [100.0, 5.0], [95.0, 35.0], [72.0, 30.0]],
                "density_kg_per_m2": 0.08
            }
        ]
    })
}

/// Robots r1…r3 of 30 kg hoppers, for [`two_region_map`].
pub fn two_region_fleet() -> Value {
    (1..=3)
        .map(|i| serde_json::json!({"id": format!("r{i}"), "capacity_kg": 30.0}))
        .collect()
}
