//! `sim-worker run`: the robot worker process. One thread steps every hosted robot, paced by a
//! WaitSet interval (or by the mothership's acks at time scale 0), and talks to the mothership
//! over the iceoryx2 services of [`skimmer_proto::shm`].

use crate::agent::{AgentParams, SkimmerAgent};
use crate::guidance::avoid::{MAX_NEIGHBOURS, Neighbour};
use crate::robot::RobotParams;
use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::prelude::*;
use skimmer_proto::shm::{
    self, CommandKind, EventKind, MAX_ROBOTS_PER_WORKER, RobotEvent, WorkerPorts,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// At time scale 0, how many state batches the worker may run ahead of the newest ack.
pub const FLOW_WINDOW_BATCHES: u64 = 64;
/// Most control steps run in one wake before going back to the WaitSet to read commands.
pub const MAX_STEPS_PER_WAKE: u64 = 64;
/// Longest WaitSet wait: bounds how late a signal, a shutdown or a link timeout is noticed.
const MAX_WAIT: Duration = Duration::from_millis(50);
/// Spacing of the start poses when one `--start` is given for several robots [m].
pub const START_SPACING_M: f64 = 10.0;

/// Everything `sim-worker run` needs, checked.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    /// the iceoryx2 services' worker id
    pub worker_id: String,
    /// iceoryx2 instance
    pub instance: String,
    /// sim seconds per wall second; 0: as fast as the mothership acks
    pub time_scale: f64,
    /// one start pose (x, y, θ) per robot
    pub starts: Vec<[f64; 3]>,
    /// mission parameters
    pub agent: AgentParams,
    /// control parameters
    pub robot: RobotParams,
    /// the sea state the robots sail in
    pub environment: crate::vessel::Environment,
    /// a current that varies in space, added to the environment's uniform one
    pub current_grid: Option<std::sync::Arc<skimmer_proto::sea::CurrentGrid>>,
    /// wall-clock silence the link must also have before it counts as lost [s]: at high time
    /// scales 1.5 s of simulated silence is only tens of ms of wall time, which a scheduler
    /// hiccup on a loaded machine can produce
    pub link_min_wall_s: f64,
    /// control steps per state batch: every robot steps every 5 ms of sim time, its state is
    /// published every `state_every` steps (events always at once)
    pub state_every: u32,
    /// SCHED_FIFO priority of the control thread at time scales in (0, 1]; 0: normal scheduling
    pub rt_priority: u8,
    /// the sim time the robots' clocks start at [s] (a restarted worker goes on from the
    /// fleet's time)
    pub clock_start_s: f64,
}

/// Default of [`WorkerConfig::rt_priority`]: low among real-time priorities (kernel threads and
/// audio use 50 and up), above every normal thread.
pub const RT_PRIORITY: u8 = 10;

/// Default of [`WorkerConfig::link_min_wall_s`] [s].
pub const LINK_MIN_WALL_S: f64 = 0.5;
/// Default of [`WorkerConfig::state_every`] at time scale 0 (1 at a time scale): 50 states per
/// second of sim time. Headless, nobody watches each 5 ms step, and publishing and ingesting
/// every one cost about a quarter of the machine (BENCHMARKS.md, headless section).
pub const STATE_EVERY_HEADLESS: u32 = 4;

impl WorkerConfig {
    /// From the command line's values: `robots` None is the one-robot form (`--robot-id`).
    pub fn new(
        robot_id: Option<String>,
        worker_id: Option<String>,
        robots: Option<u32>,
        instance: Option<String>,
        time_scale: f64,
        starts: &[[f64; 3]],
        agent: AgentParams,
    ) -> Result<Self> {
        let (worker_id, count) = match (robots, robot_id, worker_id) {
            (None, Some(id), None) => (id, 1),
            (None, Some(id), Some(w)) if w == id => (id, 1),
            (None, Some(_), Some(_)) => bail!("--worker-id differs from --robot-id"),
            (None, None, _) => bail!("give --robot-id ID, or --robots K with --worker-id W"),
            (Some(k), None, Some(w)) => (w, k as usize),
            (Some(_), None, None) => bail!("--robots needs --worker-id"),
            (Some(_), Some(_), _) => {
                bail!("--robot-id is for a one-robot worker; with --robots use --worker-id")
            }
        };
        shm::check_worker_id(&worker_id).map_err(|e| anyhow!(e))?;
        if !(1..=MAX_ROBOTS_PER_WORKER).contains(&count) {
            bail!("--robots must be 1 to {MAX_ROBOTS_PER_WORKER}");
        }
        if !time_scale.is_finite() || time_scale < 0.0 {
            bail!("--time-scale must be a finite number >= 0");
        }
        let instance = instance
            .or_else(|| std::env::var("SKIMMER_IOX_INSTANCE").ok())
            .unwrap_or_else(|| "default".to_string());
        shm::config(&instance).map_err(|e| anyhow!(e))?;
        agent.validate().context("worker parameters")?;
        let starts = match starts {
            [] => spaced([0.0, 0.0, 0.0], count),
            [one] => spaced(*one, count),
            many if many.len() == count => many.to_vec(),
            many => bail!("{} --start poses for {count} robots", many.len()),
        };
        if starts.iter().flatten().any(|v| !v.is_finite()) {
            bail!("--start must be finite");
        }
        Ok(Self {
            worker_id,
            instance,
            time_scale,
            starts,
            agent,
            robot: RobotParams::fleet(),
            environment: Default::default(),
            current_grid: None,
            link_min_wall_s: LINK_MIN_WALL_S,
            state_every: if time_scale == 0.0 {
                STATE_EVERY_HEADLESS
            } else {
                1
            },
            rt_priority: RT_PRIORITY,
            clock_start_s: 0.0,
        })
    }
}

/// `count` poses from `first`, [`START_SPACING_M`] apart to the left of its heading.
fn spaced(first: [f64; 3], count: usize) -> Vec<[f64; 3]> {
    let (sin, cos) = first[2].sin_cos();
    (0..count)
        .map(|i| {
            let d = i as f64 * START_SPACING_M;
            [first[0] - sin * d, first[1] + cos * d, first[2]]
        })
        .collect()
}

/// Parses `X,Y,THETA`.
pub fn parse_pose(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}"))?;
    match v[..] {
        [x, y, t] => Ok([x, y, t]),
        _ => Err(format!("{s:?}: want X,Y,THETA")),
    }
}

/// Numbers events and publishes them at once (they must not wait for the end of the wake:
/// the batch that shows their effect follows them).
struct EventOut<'a> {
    publisher: &'a iceoryx2::port::publisher::Publisher<ipc::Service, RobotEvent, ()>,
    seq: u64,
    sent: u64,
    /// the latest run-lifecycle events, replayed to a new mothership
    recent: std::collections::VecDeque<RobotEvent>,
}

/// Run-lifecycle events kept for a new mothership (a crashed one may have lost them before
/// storing them). Replaying them is harmless: the mothership applies each at most once.
const REPLAYED_EVENTS: usize = 256;

impl EventOut<'_> {
    fn publish(&mut self, mut e: RobotEvent) {
        self.seq += 1;
        e.seq = self.seq;
        if matches!(
            EventKind::from_u32(e.kind),
            Some(
                EventKind::RunStarted
                    | EventKind::WaypointReached
                    | EventKind::RunFinished
                    | EventKind::Aborted
            )
        ) {
            if self.recent.len() == REPLAYED_EVENTS {
                self.recent.pop_front();
            }
            self.recent.push_back(e);
        }
        self.send(e);
    }

    fn send(&mut self, e: RobotEvent) {
        match self.publisher.send_copy(e) {
            Ok(_) => self.sent += 1,
            Err(err) => tracing::warn!(?err, kind = e.kind, "event not sent"),
        }
    }

    /// Sends the kept lifecycle events again, with their original sequence numbers.
    fn replay(&mut self) {
        let recent: Vec<RobotEvent> = self.recent.iter().copied().collect();
        tracing::info!(
            events = recent.len(),
            "new mothership: replaying run events"
        );
        for e in recent {
            self.send(e);
        }
    }
}

/// Robot `i`'s own stream of gusts: its index, and the worker's id.
fn gust_stream(worker_id: &str, i: usize) -> u64 {
    worker_id.bytes().fold(i as u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3)
    })
}

/// Runs the worker until SIGINT, SIGTERM or a Shutdown command.
pub fn run(cfg: &WorkerConfig) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("signal handler")?;
    }
    let iox = shm::config(&cfg.instance).map_err(|e| anyhow!(e))?;
    let node = shm::node(&iox, &shm::names::node(&cfg.worker_id)).map_err(|e| anyhow!(e))?;
    let ports =
        WorkerPorts::open(&node, &cfg.worker_id, cfg.starts.len()).map_err(|e| anyhow!(e))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _wake = waitset
        .attach_notification(&ports.to_worker)
        .map_err(|e| anyhow!("attach to-worker listener: {e:?}"))?;
    let dt = cfg.robot.control_period_s;
    let period = (cfg.time_scale > 0.0).then(|| Duration::from_secs_f64(dt / cfg.time_scale));
    let _tick = match period {
        Some(p) => Some(
            waitset
                .attach_interval(p)
                .map_err(|e| anyhow!("attach interval: {e:?}"))?,
        ),
        None => None,
    };

    let mut agents: Vec<SkimmerAgent> = cfg
        .starts
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut a = SkimmerAgent::new(i as u32, cfg.agent, cfg.robot, *s);
            a.set_clock_start(cfg.clock_start_s);
            a.set_environment(cfg.environment, gust_stream(&cfg.worker_id, i));
            a.set_current_grid(cfg.current_grid.clone());
            a
        })
        .collect();
    let mut events = EventOut {
        publisher: &ports.events,
        seq: 0,
        sent: 0,
        recent: std::collections::VecDeque::with_capacity(REPLAYED_EVENTS),
    };
    let pid = std::process::id();
    let scheduling = realtime(cfg);
    events.publish(RobotEvent {
        kind: EventKind::WorkerReady as u32,
        value: agents.len() as f64,
        ..RobotEvent::default()
    });
    notify(&ports)?;
    tracing::info!(
        worker = %cfg.worker_id, robots = agents.len(), time_scale = cfg.time_scale,
        instance = %cfg.instance, pid, scheduling, "worker ready"
    );

    let t0 = Instant::now();
    let mut steps: u64 = 0;
    let mut misses: u64 = 0;
    let mut batch_seq: u64 = 0;
    let mut acked: u64 = 0;
    // when the last heartbeat came: wall clock, and the worker's step count then
    let mut last_heartbeat: Option<(Instant, u64)> = None;
    let mut heartbeat_seq: u64 = 0;
    // time scale 0: the sim time the mothership lets the robots step to (it keeps every worker
    // near the slowest); none until it says
    let mut sim_limit_s = f64::INFINITY;
    let mut traffic = Traffic::default();
    let due = |k: u64| period.map(|p| t0 + p.mul_f64(k as f64));
    // whether step `k + 1` would take the robots past the limit (time scale 0)
    let held = |k: u64, limit: f64| cfg.clock_start_s + (k + 1) as f64 * dt > limit;

    'main: loop {
        let now = Instant::now();
        let at_window = period.is_none()
            && (batch_seq >= acked + FLOW_WINDOW_BATCHES || held(steps, sim_limit_s));
        let timeout = match due(steps) {
            Some(d) => d.saturating_duration_since(now).min(MAX_WAIT),
            None if at_window => MAX_WAIT,
            None => Duration::ZERO,
        };
        waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
            .map_err(|e| anyhow!("waitset wait: {e:?}"))?;
        // drain the wake-ups, or the WaitSet reports them again at once
        ports
            .to_worker
            .try_wait(|_| {})
            .map_err(|e| anyhow!("to-worker listener: {e:?}"))?;
        while let Some(h) = ports
            .heartbeats
            .receive()
            .map_err(|e| anyhow!("heartbeat receive: {e:?}"))?
        {
            last_heartbeat = Some((Instant::now(), steps));
            if h.seq <= heartbeat_seq {
                // a new mothership (restarted, re-attaching to us: its heartbeats count from 1
                // again). It has seen none of our batches, so open a fresh flow-control window
                // (at time scale 0 neither side would send again otherwise), and replay the run
                // events its predecessor may have died before storing.
                acked = batch_seq;
                events.replay();
                notify(&ports)?;
            } else {
                acked = acked.max(h.acked_state_seq);
            }
            // 0: no limit (a mothership that does not yet know the fleet's time)
            sim_limit_s = if h.sim_time_limit_s > 0.0 {
                h.sim_time_limit_s
            } else {
                f64::INFINITY
            };
            heartbeat_seq = h.seq;
        }
        // at a time scale: the worker's own simulated time since the heartbeat (its steps), so
        // a worker that falls behind the clock still waits 1.5 s of its time; at 0: wall time
        // (sim time then stalls with the acks)
        let silence_s = last_heartbeat.map(|(t, at_step)| {
            let wall = t.elapsed().as_secs_f64();
            if wall < cfg.link_min_wall_s {
                0.0
            } else if cfg.time_scale > 0.0 {
                (steps - at_step) as f64 * dt
            } else {
                wall
            }
        });
        for a in &mut agents {
            a.update_link(silence_s, &mut |e| events.publish(e));
        }
        traffic.read(&ports, &mut agents, steps, dt)?;
        while let Some(c) = ports
            .commands
            .receive()
            .map_err(|e| anyhow!("command receive: {e:?}"))?
        {
            if c.kind == CommandKind::Shutdown as u32 {
                tracing::info!(seq = c.seq, "shutdown command");
                break 'main;
            }
            if c.kind == CommandKind::SetEnvironment as u32 {
                match c.sea.validate("environment") {
                    Ok(()) => {
                        tracing::info!(seq = c.seq, sea = ?c.sea, "sea state changed");
                        for (i, a) in agents.iter_mut().enumerate() {
                            a.set_environment(c.sea, gust_stream(&cfg.worker_id, i));
                        }
                    }
                    Err(e) => {
                        tracing::warn!(seq = c.seq, "sea state refused: {e}");
                        events.publish(RobotEvent {
                            kind: EventKind::CommandRejected as u32,
                            robot_index: c.robot_index,
                            value: f64::from(c.kind),
                            ..RobotEvent::default()
                        });
                    }
                }
                continue;
            }
            match agents.get_mut(c.robot_index as usize) {
                Some(a) => {
                    if let Err(why) = a.command(&c, &mut |e| events.publish(e)) {
                        tracing::warn!(
                            seq = c.seq,
                            kind = c.kind,
                            robot = c.robot_index,
                            why,
                            "command rejected"
                        );
                    }
                }
                None => {
                    tracing::warn!(seq = c.seq, robot = c.robot_index, "command for no robot");
                    events.publish(RobotEvent {
                        kind: EventKind::CommandRejected as u32,
                        robot_index: c.robot_index,
                        value: f64::from(c.kind),
                        ..RobotEvent::default()
                    });
                }
            }
        }
        if stop.load(Ordering::Relaxed) {
            tracing::info!("signal: stopping");
            break;
        }

        let sent_before = (batch_seq, events.sent);
        let mut n = 0;
        while n < MAX_STEPS_PER_WAKE {
            match due(steps) {
                Some(d) => {
                    let now = Instant::now();
                    if d > now {
                        break;
                    }
                    if let Some(p) = period
                        && now.duration_since(d) > p
                    {
                        misses += 1;
                    }
                }
                None if batch_seq >= acked + FLOW_WINDOW_BATCHES || held(steps, sim_limit_s) => {
                    break;
                }
                None => {}
            }
            steps += 1;
            if steps.is_multiple_of(u64::from(cfg.state_every.max(1))) {
                batch_seq += 1;
                publish_batch(
                    &ports,
                    &mut agents,
                    &mut events,
                    batch_seq,
                    steps,
                    misses,
                    pid,
                )?;
            } else {
                for a in &mut agents {
                    a.step(&mut |e| events.publish(e));
                }
            }
            n += 1;
        }
        if (batch_seq, events.sent) != sent_before {
            notify(&ports)?;
        }
    }
    tracing::info!(steps, misses, batches = batch_seq, "worker stopped");
    // the guards, the WaitSet, the ports and the node drop here, in that order
    Ok(())
}

/// The mothership's traffic batches, handed to the robots' collision avoidance.
#[derive(Debug, Default)]
struct Traffic {
    /// the worker's step count when the last batch came (None: none yet)
    at_step: Option<u64>,
    buf: [Neighbour; MAX_NEIGHBOURS],
}

/// Neighbours not refreshed for this long are dropped [s of sim time] (the mothership sends
/// them at 20 Hz).
const TRAFFIC_STALE_S: f64 = 1.0;

impl Traffic {
    /// Takes the newest traffic batch, if any, into the robots (each gets its own entries, or
    /// none); drops them all once no batch has come for [`TRAFFIC_STALE_S`].
    fn read(
        &mut self,
        ports: &WorkerPorts,
        agents: &mut [SkimmerAgent],
        steps: u64,
        dt: f64,
    ) -> Result<()> {
        let mut newest = None;
        while let Some(b) = ports
            .traffic
            .receive()
            .map_err(|e| anyhow!("traffic receive: {e:?}"))?
        {
            newest = Some(b);
        }
        let Some(batch) = newest else {
            if let Some(at) = self.at_step
                && (steps - at) as f64 * dt > TRAFFIC_STALE_S
            {
                self.at_step = None;
                for a in agents.iter_mut() {
                    a.set_traffic(&[]);
                }
            }
            return Ok(());
        };
        self.at_step = Some(steps);
        let entries = batch.payload();
        let mut k = 0;
        for (i, a) in agents.iter_mut().enumerate() {
            let mut n = 0;
            let now = a.robot().time_s();
            while k < entries.len() && entries[k].robot_index as usize == i {
                let e = &entries[k];
                if n < MAX_NEIGHBOURS {
                    self.buf[n] = Neighbour {
                        key: e.key,
                        t_s: now - e.age_s,
                        x: e.x,
                        y: e.y,
                        theta: e.theta,
                        omega_rad_s: e.omega_rad_s,
                        vx_mps: e.vx_mps,
                        vy_mps: e.vy_mps,
                        restricted: e.restricted != 0,
                        intent: (e.has_intent != 0).then_some(e.intent_m),
                    };
                    n += 1;
                }
                k += 1;
            }
            // entries for a robot this worker does not have (a batch out of order) are skipped
            while k < entries.len() && (entries[k].robot_index as usize) < i {
                k += 1;
            }
            a.set_traffic(&self.buf[..n]);
        }
        Ok(())
    }
}

/// Puts this (the control) thread under SCHED_FIFO at `cfg.rt_priority` when the time scale is
/// in (0, 1], as robot control loops are run (ros2_control does the same): a step then does not
/// wait behind other threads' bursts (BENCHMARKS.md: 1000 robots in 8 workers, median 0.98 % of
/// steps late without, 0.14 % with). Returns what the thread runs under, for the log.
fn realtime(cfg: &WorkerConfig) -> &'static str {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    };
    if cfg.rt_priority == 0 || !(cfg.time_scale > 0.0 && cfg.time_scale <= 1.0) {
        return "normal";
    }
    let Ok(value) = ThreadPriorityValue::try_from(cfg.rt_priority) else {
        return "normal";
    };
    match thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        Ok(()) => "SCHED_FIFO",
        Err(e) => {
            tracing::warn!(
                priority = cfg.rt_priority,
                "control thread stays under the normal scheduler: SCHED_FIFO refused ({e:?}); \
                 run as root or raise `ulimit -r`, or pass --rt-priority 0 to not ask"
            );
            "normal"
        }
    }
}

fn notify(ports: &WorkerPorts) -> Result<()> {
    ports
        .to_server
        .notify()
        .map_err(|e| anyhow!("to-server notify: {e:?}"))?;
    Ok(())
}

fn publish_batch(
    ports: &WorkerPorts,
    agents: &mut [SkimmerAgent],
    events: &mut EventOut<'_>,
    seq: u64,
    steps: u64,
    misses: u64,
    pid: u32,
) -> Result<()> {
    // the slice is written once, robot by robot as each steps: no zero-fill of the loan
    let mut sample = ports
        .state
        .loan_slice_uninit(agents.len())
        .map_err(|e| anyhow!("state loan: {e:?}"))?;
    let h = sample.user_header_mut();
    h.seq = seq;
    h.steps = steps;
    h.deadline_misses = misses;
    h.pid = pid;
    let mut sample = sample.write_from_fn(|i| agents[i].step(&mut |e| events.publish(e)));
    sample.user_header_mut().publish_unix_ns = shm::unix_ns();
    sample.send().map_err(|e| anyhow!("state send: {e:?}"))?;
    Ok(())
}
