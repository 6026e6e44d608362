//! `sim-worker run --remote`: a worker on another host than its mothership's, over the network.
//!
//! The worker itself is unchanged: its robots and their 5 ms loop talk to this host's shared
//! memory (an iceoryx2 instance of their own) as always. A bridge thread here takes the
//! mothership's side of those services and carries them over Zenoh (frames:
//! [`skimmer_proto::wire`]; configuration, keys and the reliable stream:
//! [`skimmer_proto::remote`]): the robots' states up at `--remote-state-hz` (per second of
//! sim time, so that the mothership sees the same instants at any time scale) and their events
//! at once, kept and sent again until the mothership acknowledges them; commands, heartbeats
//! and traffic down. When the link drops, the heartbeats stop, and the worker's own failsafe
//! acts (hold after `--link-timeout-s`, home after `--link-return-after-s`); when it comes
//! back, what was not acknowledged is sent again and nothing is taken twice.

use anyhow::{Context, Result, anyhow, bail};
use skimmer_proto::remote::{Inbox, Outbox, RESEND_PERIOD};
use skimmer_proto::shm::{self, BatchHeader, RobotEvent, RobotState, ServerPorts};
use skimmer_proto::wire::{self, Body, Hello, Kind, Welcome};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;

/// Default `--remote-state-hz` [per s of sim time].
pub const STATE_HZ: f64 = 20.0;
/// A hello goes out this often until the mothership answers.
const HELLO_PERIOD: Duration = Duration::from_millis(500);
/// Events kept for the mothership, at most (past it the oldest are lost, and logged).
const OUTBOX_EVENTS: usize = 65_536;
/// Most events in one frame.
const EVENTS_PER_FRAME: usize = 1024;

/// How to reach the mothership.
#[derive(Debug, Clone)]
pub struct RemoteArgs {
    /// its Zenoh endpoint, e.g. `tcp/192.168.1.10:7447`
    pub endpoint: String,
    /// the key file with this worker's `user:password` line (user = worker id)
    pub keys: PathBuf,
    /// states sent per second of sim time
    pub state_hz: f64,
}

/// A worker the mothership has welcomed: the link, and what it was told.
pub struct Joined {
    session: zenoh::Session,
    up: Publisher<'static>,
    down: Subscriber<FifoChannelHandler<Sample>>,
    /// the fleet's clock
    pub welcome: Welcome,
    /// where its robots start
    pub starts: Vec<[f64; 3]>,
    me: u64,
    state_hz: f64,
    endpoint: String,
}

impl std::fmt::Debug for Joined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Joined")
            .field("welcome", &self.welcome)
            .field("starts", &self.starts)
            .finish_non_exhaustive()
    }
}

/// Connects to the mothership as `worker_id` with `robots` robots and waits, saying so every
/// 5 s, until it is welcomed (or `stop` is set).
pub fn join(args: &RemoteArgs, worker_id: &str, robots: u32, stop: &AtomicBool) -> Result<Joined> {
    anyhow::ensure!(
        args.state_hz.is_finite() && args.state_hz > 0.0,
        "--remote-state-hz: must be above 0"
    );
    let keys = skimmer_proto::remote::read_keys(&args.keys)?;
    let Some((user, password)) = keys.iter().find(|(u, _)| u == worker_id) else {
        bail!(
            "{} has no key for {worker_id:?} (a line `{worker_id}:password`; \
             scripts/make-remote-keys.sh makes them)",
            args.keys.display()
        );
    };
    let cfg = skimmer_proto::remote::worker_config(&args.endpoint, user, password)
        .map_err(anyhow::Error::msg)?;
    let session = zenoh::open(cfg)
        .wait()
        .map_err(|e| anyhow!("zenoh session to {}: {e}", args.endpoint))?;
    let up = session
        .declare_publisher(wire::up_key(worker_id))
        .express(true)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .map_err(|e| anyhow!("publisher: {e}"))?;
    let down = session
        .declare_subscriber(wire::down_key(worker_id))
        .wait()
        .map_err(|e| anyhow!("subscriber: {e}"))?;
    let me = skimmer_proto::remote::new_session();
    let hello = Body::Hello(Hello {
        robots,
        pid: std::process::id(),
        state_hz: args.state_hz,
    });
    let mut buf = Vec::new();
    wire::encode(me, 0, &hello, &mut buf);
    let t0 = Instant::now();
    let mut said = t0;
    let mut last_hello: Option<Instant> = None;
    tracing::info!(worker = worker_id, endpoint = %args.endpoint, "joining the mothership");
    while !stop.load(Ordering::Relaxed) {
        if last_hello.is_none_or(|t| t.elapsed() >= HELLO_PERIOD) {
            let _ = up.put(buf.as_slice()).wait();
            last_hello = Some(Instant::now());
        }
        if said.elapsed() >= Duration::from_secs(5) {
            said = Instant::now();
            tracing::info!(
                endpoint = %args.endpoint,
                "no answer from the mothership for {:.0} s (not reachable, a wrong key, or this \
                 worker is not in its --remote-worker list); still trying",
                t0.elapsed().as_secs_f64()
            );
        }
        let Ok(Some(sample)) = down.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        match wire::decode(&sample.payload().to_bytes()) {
            Ok((_, Body::Welcome(welcome, starts))) if starts.len() == robots as usize => {
                tracing::info!(
                    worker = worker_id,
                    time_scale = welcome.time_scale,
                    "welcomed by the mothership after {:.1} s",
                    t0.elapsed().as_secs_f64()
                );
                return Ok(Joined {
                    session,
                    up,
                    down,
                    welcome,
                    starts,
                    me,
                    state_hz: args.state_hz,
                    endpoint: args.endpoint.clone(),
                });
            }
            Ok((_, Body::Welcome(_, starts))) => bail!(
                "the mothership has {} robots for {worker_id:?}, this worker {robots} \
                 (--robots must match its --remote-worker {worker_id}:N)",
                starts.len()
            ),
            Ok(_) => {}
            Err(e) => tracing::warn!("frame from the mothership dropped: {e}"),
        }
    }
    bail!("stopped before the mothership answered")
}

/// The sim time the fleet's clock reads now, by the mothership's welcome [s].
pub fn fleet_time_now_s(w: &Welcome) -> f64 {
    let since = shm::unix_ns().saturating_sub(w.epoch_unix_ns);
    since as f64 * 1e-9 * w.time_scale
}

/// The running bridge; [`Bridge::stop`] ends it once what the mothership has not yet
/// acknowledged is acknowledged (for at most a second).
#[derive(Debug)]
pub struct Bridge {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Result<()>>>,
}

impl Bridge {
    /// Starts it on its own thread, on instance `instance`'s services of `worker_id`.
    pub fn start(joined: Joined, instance: String, worker_id: String) -> Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::Builder::new()
            .name("remote-link".into())
            .spawn(move || bridge(joined, &instance, &worker_id, &s))
            .context("remote link thread")?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    /// Stops it.
    pub fn stop(mut self) -> Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => bail!("the remote link thread panicked"),
            None => Ok(()),
        }
    }
}

struct State {
    header: BatchHeader,
    robots: Vec<RobotState>,
}

fn bridge(j: Joined, instance: &str, worker_id: &str, stop: &AtomicBool) -> Result<()> {
    let iox = shm::config(instance).map_err(|e| anyhow!(e))?;
    let node = shm::node(&iox, &format!("{worker_id}-remote-link")).map_err(|e| anyhow!(e))?;
    let ports = ServerPorts::open(&node, worker_id).map_err(|e| anyhow!(e))?;
    let mut commands = Inbox::default();
    let mut events: Outbox<RobotEvent> = Outbox::new(OUTBOX_EVENTS);
    let mut events_sent: u64 = 0;
    // what is not acknowledged, contiguous for a frame (reused)
    let mut pending: Vec<RobotEvent> = Vec::new();
    let mut last_resend = Instant::now();
    let mut buf = Vec::with_capacity(32 * 1024);
    let mut latest: Option<State> = None;
    let mut next_state_s = f64::NEG_INFINITY;
    let state_period_s = 1.0 / j.state_hz;
    let mut connected = true;
    let mut checked = Instant::now();
    let mut stopping: Option<Instant> = None;
    let put = |buf: &[u8]| {
        let _ = j.up.put(buf).wait();
    };
    loop {
        if stop.load(Ordering::Relaxed) && stopping.is_none() {
            stopping = Some(Instant::now());
        }
        if let Some(t) = stopping
            && (events.is_empty() || t.elapsed() >= Duration::from_secs(1))
        {
            break;
        }
        // down: what the mothership sent
        let mut first = j.down.recv_timeout(Duration::from_millis(1)).ok().flatten();
        while let Some(sample) = first.take().or_else(|| j.down.try_recv().ok().flatten()) {
            let (h, body) = match wire::decode(&sample.payload().to_bytes()) {
                Ok(f) => f,
                Err(e) => {
                    tracing::warn!("frame from the mothership dropped: {e}");
                    continue;
                }
            };
            events.ack(h.ack);
            commands.saw(h.session);
            match body {
                Body::Command(c) => {
                    if commands.accept(h.session, c.seq) && ports.commands.send_copy(*c).is_ok() {
                        let _ = ports.to_worker.notify();
                    }
                }
                Body::Heartbeat(hb) => {
                    if ports.heartbeats.send_copy(hb).is_ok() {
                        let _ = ports.to_worker.notify();
                    }
                }
                Body::Traffic(th, v) => {
                    if let Ok(sample) = ports.traffic.loan_slice_uninit(v.len()) {
                        let mut sample = sample;
                        *sample.user_header_mut() = th;
                        if sample.write_from_fn(|k| v[k]).send().is_ok() {
                            let _ = ports.to_worker.notify();
                        }
                    }
                }
                Body::Welcome(..) => {}
                other => {
                    tracing::warn!(kind = ?other.kind(), "unexpected frame from the mothership")
                }
            }
        }
        // up: the worker's states (the newest, at the state rate) and events (all, at once)
        let _ = ports.to_server.try_wait(|_| {});
        while let Ok(Some(s)) = ports.state.receive() {
            let st = latest.get_or_insert_with(|| State {
                header: BatchHeader::default(),
                robots: Vec::new(),
            });
            st.header = *s.user_header();
            st.robots.clear();
            st.robots.extend_from_slice(s.payload());
        }
        if let Some(st) = latest.as_ref()
            && let Some(t) = st.robots.first().map(|r| r.sim_time_s)
            && t >= next_state_s
        {
            next_state_s = if t - next_state_s > state_period_s {
                t + state_period_s
            } else {
                next_state_s + state_period_s
            };
            let (h, v) = (&st.header, &st.robots[..]);
            wire::encode_parts(j.me, commands.last, Kind::State, h, v, &mut buf);
            put(&buf);
        }
        let mut new_events = false;
        while let Ok(Some(e)) = ports.events.receive() {
            events.push(e.seq, *e);
            new_events = true;
        }
        if new_events || (!events.is_empty() && last_resend.elapsed() >= RESEND_PERIOD) {
            last_resend = Instant::now();
            pending.clear();
            pending.extend(events.pending().copied());
            for chunk in pending.chunks(EVENTS_PER_FRAME) {
                wire::encode_parts(j.me, commands.last, Kind::Events, &(), chunk, &mut buf);
                put(&buf);
            }
            events_sent += u64::from(new_events);
        }
        if checked.elapsed() >= Duration::from_millis(500) {
            checked = Instant::now();
            let now = j.up.matching_status().wait().is_ok_and(|m| m.matching());
            if now != connected {
                connected = now;
                if now {
                    tracing::info!(endpoint = %j.endpoint, "link to the mothership back");
                } else {
                    tracing::warn!(endpoint = %j.endpoint, "link to the mothership lost; its events are kept until it is back");
                }
            }
        }
    }
    if events.dropped > 0 {
        tracing::error!(lost = events.dropped, "events given up for lack of room");
    }
    tracing::info!(
        frames_with_new_events = events_sent,
        unacknowledged_events = events.len(),
        "remote link closed"
    );
    let _ = j.session.close().wait();
    Ok(())
}
