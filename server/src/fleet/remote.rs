//! Robots on other hosts: the mothership's end of the network link (Zenoh), on its own thread.
//!
//! The link stands in for each remote worker on this host's shared memory: it opens the
//! worker's side of the worker's iceoryx2 services ([`WorkerPorts`]), so the fleet thread
//! ([`super::shm`]) reads a remote worker's states and events, and sends it commands,
//! heartbeats and traffic, exactly as a local one's — the fleet code above does not know which
//! is which, but for supervising ([`super::supervisor::verdict_remote`]: a remote worker is
//! waited for, never started). Frames are [`skimmer_proto::wire`]; the Zenoh configuration,
//! the keys and the reliable stream are [`skimmer_proto::remote`].
//!
//! Up: a remote worker says [`Hello`](skimmer_proto::wire::Hello) until it is given its
//! [`Welcome`] (the fleet's clock and its robots' start poses), then sends its states (at its
//! own rate, 20 Hz by default) and its events (at once, reliably: each is taken once, in order,
//! and acknowledged in the heartbeats). Down: commands (reliably: kept and sent again until
//! acknowledged, dropped once older than the loss allowance, when their robot's runs have gone
//! to others), heartbeats and traffic (latest wins). A frame that does not decode, or does
//! not fit its worker, is dropped and counted ([`LinkStats`]), never a panic.

use super::shm::WorkerSpec;
use iceoryx2::prelude::*;
use skimmer_proto::remote::{Inbox, Outbox, RESEND_PERIOD};
use skimmer_proto::shm::{self, Command, WorkerPorts};
use skimmer_proto::wire::{self, Body, Kind, Welcome, WireError};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Frames waiting for the link thread, at most (past it they are dropped and counted).
const INBOX_FRAMES: usize = 16_384;
/// Commands kept for one remote worker, at most.
const OUTBOX_COMMANDS: usize = 256;

/// How the link runs.
#[derive(Debug, Clone)]
pub struct RemoteConfig {
    /// the Zenoh endpoint to listen on, e.g. `tcp/0.0.0.0:7447`
    pub listen: String,
    /// the key file: one `user:password` per remote worker (user = worker id)
    pub keys: PathBuf,
    /// this fleet's iceoryx2 instance
    pub instance: String,
    /// the remote workers
    pub workers: Vec<WorkerSpec>,
    /// the fleet's time scale (> 0)
    pub time_scale: f64,
    /// the wall clock at the fleet's sim time 0 [ns since the Unix epoch]
    pub epoch_unix_ns: u64,
    /// a remote worker silent this long is lost (its commands older than this are dropped)
    pub lost_after: Duration,
    /// the fleet's latest states: a worker that joins again (restarted) starts its robots where
    /// they were last seen, as a boat restarting its software is still where it was (and as
    /// the mothership restarts a local worker)
    pub fleet: Option<tokio::sync::watch::Receiver<Arc<super::FleetSnapshot>>>,
}

/// What the link counted (`/metrics`: `skimmer_remote_*`).
#[derive(Debug, Default)]
pub struct LinkStats {
    /// frames taken in
    pub frames_in: AtomicU64,
    /// frames sent
    pub frames_out: AtomicU64,
    /// dropped: not ours
    pub dropped_foreign: AtomicU64,
    /// dropped: a newer wire version
    pub dropped_too_new: AtomicU64,
    /// dropped: an older wire version
    pub dropped_too_old: AtomicU64,
    /// dropped: malformed, or not fitting the worker (robot count, direction)
    pub dropped_malformed: AtomicU64,
    /// dropped: more frames than the link thread could take
    pub dropped_overflow: AtomicU64,
    /// events that arrived again (a replay after a cut; taken once)
    pub events_replayed: AtomicU64,
    /// commands sent again, not yet acknowledged
    pub commands_resent: AtomicU64,
    /// commands dropped unacknowledged (older than the loss allowance, or no room)
    pub commands_expired: AtomicU64,
    /// remote worker sessions that joined (a worker started, or restarted)
    pub joins: AtomicU64,
}

impl LinkStats {
    fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }

    fn dropped(&self, e: &WireError) {
        Self::add(
            match e {
                WireError::Foreign => &self.dropped_foreign,
                WireError::TooNew(_) => &self.dropped_too_new,
                WireError::TooOld(_) => &self.dropped_too_old,
                WireError::Malformed { .. } => &self.dropped_malformed,
            },
            1,
        );
    }

    /// Frames dropped, all reasons.
    pub fn dropped_total(&self) -> u64 {
        [
            &self.dropped_foreign,
            &self.dropped_too_new,
            &self.dropped_too_old,
            &self.dropped_malformed,
            &self.dropped_overflow,
        ]
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .sum()
    }
}

/// The running link; dropping it stops it.
#[derive(Debug)]
pub struct RemoteLink {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for RemoteLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Opens the hub and every remote worker's ports, then runs the link on its own thread.
pub fn spawn(cfg: RemoteConfig, stats: Arc<LinkStats>) -> anyhow::Result<RemoteLink> {
    anyhow::ensure!(
        cfg.time_scale > 0.0,
        "remote workers need a time scale above 0 (they cannot join the headless lockstep)"
    );
    let keys = skimmer_proto::remote::read_keys(&cfg.keys)?;
    for w in &cfg.workers {
        anyhow::ensure!(
            w.starts.len() == w.robots.len(),
            "remote worker {:?}: {} start poses for {} robots (one each)",
            w.worker_id,
            w.starts.len(),
            w.robots.len()
        );
        anyhow::ensure!(
            keys.iter().any(|(u, _)| u == &w.worker_id),
            "the key file {} has no key for remote worker {:?} (scripts/make-remote-keys.sh)",
            cfg.keys.display(),
            w.worker_id
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<anyhow::Result<()>>();
    let thread_stop = stop.clone();
    let thread = std::thread::Builder::new()
        .name("fleet-remote".into())
        .spawn(move || {
            let stop = thread_stop;
            match Link::open(&cfg, stats) {
                Ok(mut link) => {
                    let _ = ready_tx.send(Ok(()));
                    link.run(&stop);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            }
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(RemoteLink {
            stop,
            thread: Some(thread),
        }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(_) => {
            let _ = thread.join();
            anyhow::bail!("the remote link thread ended during start")
        }
    }
}

/// Puts one encoded frame on a downlink, counting it.
fn put(down: &zenoh::pubsub::Publisher<'static>, frame: &[u8], stats: &LinkStats) {
    if down.put(frame).wait().is_ok() {
        LinkStats::add(&stats.frames_out, 1);
    }
}

/// One remote worker, as the link sees it.
struct Peer {
    spec: WorkerSpec,
    ports: WorkerPorts,
    down: zenoh::pubsub::Publisher<'static>,
    _up: zenoh::pubsub::Subscriber<()>,
    /// its events, taken once each; its session (0: never heard)
    events: Inbox,
    /// commands to it not yet acknowledged, with when each came from the fleet
    commands: Outbox<(Instant, Box<Command>)>,
    last_resend: Instant,
    /// a mismatch was logged (later ones only counted)
    warned: bool,
}

struct Link<'a> {
    cfg: &'a RemoteConfig,
    stats: Arc<LinkStats>,
    _session: zenoh::Session,
    _node: Node<ipc::Service>,
    peers: Vec<Peer>,
    rx: std::sync::mpsc::Receiver<(usize, Vec<u8>)>,
    /// this end's session
    me: u64,
    buf: Vec<u8>,
}

impl<'a> Link<'a> {
    fn open(cfg: &'a RemoteConfig, stats: Arc<LinkStats>) -> anyhow::Result<Self> {
        let ids: Vec<String> = cfg.workers.iter().map(|w| w.worker_id.clone()).collect();
        let zcfg = skimmer_proto::remote::hub_config(&cfg.listen, &cfg.keys, &ids)
            .map_err(anyhow::Error::msg)?;
        let session = zenoh::open(zcfg)
            .wait()
            .map_err(|e| anyhow::anyhow!("cannot listen on {}: {e}", cfg.listen))?;
        let iox = shm::config(&cfg.instance).map_err(|e| anyhow::anyhow!(e))?;
        let node = shm::node(&iox, "mothership-remote").map_err(|e| anyhow::anyhow!(e))?;
        let (tx, rx) = std::sync::mpsc::sync_channel(INBOX_FRAMES);
        let mut peers = Vec::with_capacity(cfg.workers.len());
        for (i, spec) in cfg.workers.iter().enumerate() {
            let ports = WorkerPorts::open(&node, &spec.worker_id, spec.robots.len())
                .map_err(|e| anyhow::anyhow!(e))?;
            let tx = tx.clone();
            let overflow = stats.clone();
            let up = session
                .declare_subscriber(wire::up_key(&spec.worker_id))
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes().into_owned();
                    if tx.try_send((i, bytes)).is_err() {
                        LinkStats::add(&overflow.dropped_overflow, 1);
                    }
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("subscriber: {e}"))?;
            let down = session
                .declare_publisher(wire::down_key(&spec.worker_id))
                .express(true)
                .congestion_control(zenoh::qos::CongestionControl::Drop)
                .wait()
                .map_err(|e| anyhow::anyhow!("publisher: {e}"))?;
            peers.push(Peer {
                spec: spec.clone(),
                ports,
                down,
                _up: up,
                events: Inbox::default(),
                commands: Outbox::new(OUTBOX_COMMANDS),
                last_resend: Instant::now(),
                warned: false,
            });
        }
        tracing::info!(listen = %cfg.listen, workers = ?ids, "remote link up");
        Ok(Self {
            cfg,
            stats,
            _session: session,
            _node: node,
            peers,
            rx,
            me: skimmer_proto::remote::new_session(),
            buf: Vec::with_capacity(32 * 1024),
        })
    }

    fn run(&mut self, stop: &AtomicBool) {
        while !stop.load(Ordering::Relaxed) {
            // up: what arrived (wait up to 1 ms for it: the downlink is polled as often)
            if let Ok((i, bytes)) = self.rx.recv_timeout(Duration::from_millis(1)) {
                self.take(i, &bytes);
                while let Ok((i, bytes)) = self.rx.try_recv() {
                    self.take(i, &bytes);
                }
            }
            // down: what the fleet thread sent each remote worker
            let now = Instant::now();
            for i in 0..self.peers.len() {
                self.forward_down(i, now);
            }
        }
    }

    fn send(&mut self, i: usize, body: &Body) {
        let p = &self.peers[i];
        wire::encode(self.me, p.events.last, body, &mut self.buf);
        put(&p.down, &self.buf, &self.stats);
    }

    /// Takes in one frame from remote worker `i`.
    fn take(&mut self, i: usize, bytes: &[u8]) {
        LinkStats::add(&self.stats.frames_in, 1);
        let (h, body) = match wire::decode(bytes) {
            Ok(f) => f,
            Err(e) => {
                self.stats.dropped(&e);
                let p = &mut self.peers[i];
                if !p.warned {
                    p.warned = true;
                    tracing::warn!(worker = %p.spec.worker_id, "remote frame dropped: {e} (later ones are counted, not logged)");
                }
                return;
            }
        };
        let n = self.peers[i].spec.robots.len();
        let p = &mut self.peers[i];
        let before = p.events.session;
        if p.events.saw(h.session) {
            if before != 0 {
                // the worker restarted: what it was sent before means nothing to it now
                let stale = p.commands.len() as u64;
                p.commands.retain(|_| false);
                LinkStats::add(&self.stats.commands_expired, stale);
            }
            LinkStats::add(&self.stats.joins, 1);
            tracing::info!(worker = %p.spec.worker_id, "remote worker session begun");
        }
        self.peers[i].commands.ack(h.ack);
        match body {
            Body::Hello(hello) if hello.robots as usize == n => {
                let welcome = Welcome {
                    time_scale: self.cfg.time_scale,
                    epoch_unix_ns: self.cfg.epoch_unix_ns,
                };
                let starts = self.starts(i);
                self.send(i, &Body::Welcome(welcome, starts));
            }
            Body::State(batch, states) if states.len() == n => {
                let p = &self.peers[i];
                let Ok(sample) = p.ports.state.loan_slice_uninit(n) else {
                    return;
                };
                let mut sample = sample;
                *sample.user_header_mut() = batch;
                let sample = sample.write_from_fn(|k| states[k]);
                if sample.send().is_ok() {
                    let _ = p.ports.to_server.notify();
                }
            }
            Body::Events(evs) => {
                let p = &mut self.peers[i];
                let mut taken = 0;
                for ev in evs {
                    if p.events.accept(h.session, ev.seq) {
                        if (ev.robot_index as usize) < n && p.ports.events.send_copy(ev).is_ok() {
                            taken += 1;
                        }
                    } else {
                        LinkStats::add(&self.stats.events_replayed, 1);
                    }
                }
                if taken > 0 {
                    let _ = p.ports.to_server.notify();
                }
            }
            other => {
                LinkStats::add(&self.stats.dropped_malformed, 1);
                let p = &mut self.peers[i];
                if !p.warned {
                    p.warned = true;
                    tracing::warn!(
                        worker = %p.spec.worker_id,
                        kind = ?other.kind(),
                        robots = n,
                        "remote frame does not fit its worker (kind, or robot count); dropped"
                    );
                }
            }
        }
    }

    /// Where worker `i`'s robots start (one pose each, [`spawn`] checks): where each was last
    /// seen if it has been up before, else its start pose.
    fn starts(&self, i: usize) -> Vec<[f64; 3]> {
        let spec = &self.peers[i].spec;
        let mut poses = spec.starts.clone();
        if let Some(snap) = &self.cfg.fleet {
            let snap = snap.borrow();
            for (pose, r) in poses.iter_mut().zip(&spec.robots) {
                if let Some(t) = snap
                    .robots
                    .iter()
                    .find(|t| t.robot_id == r.id && t.sim_time_s > 0.0)
                {
                    *pose = [t.x, t.y, t.theta];
                }
            }
        }
        poses
    }

    /// Sends remote worker `i` what the fleet thread gave it since the last turn.
    fn forward_down(&mut self, i: usize, now: Instant) {
        let _ = self.peers[i].ports.to_worker.try_wait(|_| {});
        let mut new_commands = 0;
        while let Ok(Some(c)) = self.peers[i].ports.commands.receive() {
            let c = *c;
            self.peers[i].commands.push(c.seq, (now, Box::new(c)));
            new_commands += 1;
        }
        let lost_after = self.cfg.lost_after;
        let p = &mut self.peers[i];
        let before = p.commands.len();
        p.commands
            .retain(|(at, _)| now.saturating_duration_since(*at) <= lost_after);
        LinkStats::add(
            &self.stats.commands_expired,
            (before - p.commands.len()) as u64,
        );
        if new_commands > 0
            || (!p.commands.is_empty() && now.duration_since(p.last_resend) >= RESEND_PERIOD)
        {
            p.last_resend = now;
            let resent = p.commands.len().saturating_sub(new_commands) as u64;
            LinkStats::add(&self.stats.commands_resent, resent);
            for (_, c) in p.commands.pending() {
                let none: &[u8] = &[];
                wire::encode_parts(
                    self.me,
                    p.events.last,
                    Kind::Command,
                    &**c,
                    none,
                    &mut self.buf,
                );
                put(&p.down, &self.buf, &self.stats);
            }
        }
        let mut heartbeat = None;
        while let Ok(Some(h)) = p.ports.heartbeats.receive() {
            heartbeat = Some(*h);
        }
        if let Some(h) = heartbeat {
            self.send(i, &Body::Heartbeat(h));
        }
        // the newest traffic batch, encoded from shared memory as it is
        let p = &self.peers[i];
        let mut traffic = None;
        while let Ok(Some(t)) = p.ports.traffic.receive() {
            traffic = Some(t);
        }
        if let Some(t) = traffic {
            let (h, v) = (t.user_header(), t.payload());
            wire::encode_parts(self.me, p.events.last, Kind::Traffic, h, v, &mut self.buf);
            put(&p.down, &self.buf, &self.stats);
        }
    }
}
