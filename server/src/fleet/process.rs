//! The worker processes: the mothership's record of each, spawning, restarting, killing (a child,
//! or a re-attached worker by its pid) and shutting them down.

use super::shm::{ShmFleetConfig, WorkerSpec};
use super::supervisor::Liveness;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use skimmer_proto::sea::{DEFAULT_LEEWAY, Environment};
use skimmer_proto::shm::{Command, CommandKind, ServerPorts};
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The mothership's record of one worker.
#[derive(Debug)]
pub(super) struct Worker {
    /// what it hosts
    pub spec: WorkerSpec,
    /// the process, when this mothership started it
    pub child: Option<Child>,
    /// pid of a worker re-attached after a mothership restart (not our child), from its batches
    pub adopted_pid: Option<u32>,
    /// its start and last state, as the supervisor judges them
    pub live: Liveness,
    /// newest batch seq received
    pub last_seq: u64,
    /// newest batch seq acknowledged
    pub acked_seq: u64,
    /// last heartbeat seq sent
    pub heartbeat_seq: u64,
    /// last command seq sent
    pub command_seq: u64,
    /// when the last heartbeat went out
    pub last_heartbeat: Instant,
    /// the sim-time limit of the last heartbeat (time scale 0; 0: none)
    pub sim_time_limit_s: f64,
    /// the newest sim time its robots reported (0: none since its start) [s]
    pub newest_sim_s: f64,
    /// the sim time its robots' clocks were started at, when we started it (`None`: a
    /// re-attached worker) [s]
    pub clock_start_s: Option<f64>,
    /// deadline misses, from its last batch
    pub deadline_misses: u64,
    /// control steps, from its last batch
    pub steps: u64,
    /// a batch with an unknown mode was logged (later ones are only counted)
    pub bad_mode_logged: bool,
    /// when it last woke the fleet thread (its notification)
    pub last_wake: Instant,
    /// its samples were found at a tick long after its last wake-up (logged once)
    pub missed_wake_logged: bool,
    /// the sea state its process sails in: the one it was started in or last sent (`None`: not
    /// known, a re-attached worker); the backend sends it the live one when they differ
    pub sea: Option<Environment>,
}

impl Worker {
    /// Worker `spec` (re)started or re-attached at `now`, owed a heartbeat at once.
    pub fn new(
        spec: WorkerSpec,
        child: Option<Child>,
        now: Instant,
        heartbeat_period: Duration,
    ) -> Self {
        Self {
            spec,
            child,
            adopted_pid: None,
            live: Liveness::new(now),
            last_seq: 0,
            acked_seq: 0,
            heartbeat_seq: 0,
            command_seq: 0,
            last_heartbeat: now.checked_sub(heartbeat_period).unwrap_or(now),
            sim_time_limit_s: 0.0,
            newest_sim_s: 0.0,
            clock_start_s: None,
            deadline_misses: 0,
            steps: 0,
            bad_mode_logged: false,
            last_wake: now,
            missed_wake_logged: false,
            sea: None,
        }
    }

    /// Its exit status, if our child has exited (never for a re-attached worker).
    pub fn exit_status(&mut self) -> Option<ExitStatus> {
        match self.child.as_mut().map(Child::try_wait) {
            Some(Ok(Some(status))) => Some(status),
            _ => None,
        }
    }

    /// Kills the worker's process (our child, or the re-attached one by its pid) and starts a
    /// new one with its robots at `starts`, in sea state `sea` (the live one).
    pub fn restart(
        &mut self,
        config: &ShmFleetConfig,
        starts: &[[f64; 3]],
        clock_s: f64,
        node: &Node<ipc::Service>,
        sea: &Environment,
    ) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        } else if let Some(pid) = self.adopted_pid.take() {
            kill_adopted(&config.instance, pid);
            let _ = node.try_cleanup_dead_nodes();
        }
        match spawn(config, &self.spec, starts, clock_s, sea) {
            Ok(c) => {
                self.child = Some(c);
                self.sea = Some(*sea);
                self.clock_start_s = Some(clock_s);
            }
            Err(e) => tracing::error!(worker = %self.spec.worker_id, "restart failed: {e}"),
        }
        self.live.on_restart(Instant::now());
        self.last_seq = 0;
        self.acked_seq = 0;
        self.sim_time_limit_s = 0.0;
        self.newest_sim_s = 0.0;
    }

    /// Time scale 0: a worker we started that has sent no state yet, within its start's grace: the
    /// sim time its robots start at, which the others wait at (they would run ahead of it
    /// while it starts: 12 s of sim time in the first 50 ms of wall time, `fleet_shm`'s lockstep
    /// test).
    pub fn starting_at(&self, now: Instant) -> Option<f64> {
        (self.live.last_state.is_none()
            && now.saturating_duration_since(self.live.started) < super::supervisor::START_GRACE)
            .then_some(self.clock_start_s)
            .flatten()
    }

    /// Time scale 0: its robots have stepped to the sim-time limit it was given and wait for the
    /// next: it is silent because of us, not hung.
    pub fn held(&self) -> bool {
        self.sim_time_limit_s > 0.0 && self.newest_sim_s >= self.sim_time_limit_s - HELD_WITHIN_S
    }
}

/// A worker whose robots have reported a sim time this close to its limit is held there [s]:
/// more than a state batch's span (4 steps of 5 ms headless), well under the lockstep's window.
const HELD_WITHIN_S: f64 = 0.1;

/// Starts `sim-worker run` for `spec`, its robots at `starts` with their clocks at `clock_s`
/// [s of sim time], in sea state `sea`.
pub(super) fn spawn(
    config: &ShmFleetConfig,
    spec: &WorkerSpec,
    starts: &[[f64; 3]],
    clock_s: f64,
    sea: &Environment,
) -> std::io::Result<Child> {
    let mut cmd = std::process::Command::new(&config.worker_bin);
    cmd.arg("run")
        .arg("--instance")
        .arg(&config.instance)
        .arg("--time-scale")
        .arg(config.time_scale.to_string());
    if spec.robots.len() == 1 {
        cmd.arg("--robot-id").arg(&spec.worker_id);
    } else {
        cmd.arg("--worker-id")
            .arg(&spec.worker_id)
            .arg("--robots")
            .arg(spec.robots.len().to_string());
    }
    // one for each robot (a restart puts each where it was), or one the worker spaces from
    for s in starts {
        cmd.arg("--start")
            .arg(format!("{},{},{}", s[0], s[1], s[2]));
    }
    if clock_s > 0.0 {
        cmd.arg("--clock-start-s").arg(clock_s.to_string());
    }
    cmd.args(sea_args(sea))
        .args(&config.worker_args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    cmd.spawn()
}

/// The worker's flags for sea state `env` (`sim-worker run`'s `--current`, `--tide`, `--wind`,
/// `--gusts`, `--wind-seed`, `--leeway`): only those that differ from the worker's defaults,
/// so still water starts a worker exactly as before there was a sea. The numbers are written
/// in Rust's shortest round-trip form, so the worker reads back the very same values; the
/// seed only when there are gusts (it seeds nothing else) and it is not the worker's 1.
pub(super) fn sea_args(env: &Environment) -> Vec<String> {
    /// `sim-worker run --wind-seed` when not given
    const WORKER_WIND_SEED: u64 = 1;
    let (c, w) = (&env.current, &env.wind);
    let mut args = Vec::new();
    let mut pair = |flag: &str, a: f64, b: f64| {
        if a != 0.0 || b != 0.0 {
            args.push(format!("--{flag}={a}@{b}"));
        }
    };
    pair("current", c.speed_mps, c.to_deg);
    pair("tide", c.tidal_amplitude_mps, c.tidal_period_s);
    pair("wind", w.speed_mps, w.from_deg);
    pair("gusts", w.gust_std_mps, w.gust_tau_s);
    if w.gust_std_mps > 0.0 && w.seed != WORKER_WIND_SEED {
        args.push(format!("--wind-seed={}", w.seed));
    }
    if env.leeway != DEFAULT_LEEWAY {
        args.push(format!("--leeway={}", env.leeway));
    }
    args
}

/// Names of the worker nodes iceoryx2 reports alive, and cleans up the dead ones.
pub(super) fn node_states(cfg: &iceoryx2::config::Config) -> (Vec<String>, Vec<String>) {
    let mut alive = Vec::new();
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        match state {
            NodeState::Alive(v) => {
                if let Some(d) = v.details() {
                    alive.push(d.name().as_str().to_string());
                }
            }
            NodeState::Dead(v) => {
                if let Some(d) = v.details() {
                    dead.push(d.name().as_str().to_string());
                }
                let _ = v.try_remove_stale_resources();
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    });
    (alive, dead)
}

/// Kills a hung worker this mothership re-attached to but did not start, and waits up to 1 s
/// for it to go (its node must be dead before its successor can take the name). The pid came from
/// the worker's own batches; it is only killed if its command line is still a sim-worker of this
/// instance, so a reused pid is never hit.
pub(super) fn kill_adopted(instance: &str, pid: u32) {
    let is_ours = |pid: u32| {
        std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|raw| {
            let args: Vec<&[u8]> = raw.split(|&b| b == 0).collect();
            args.first().is_some_and(|a0| a0.ends_with(b"sim-worker"))
                && args
                    .windows(2)
                    .any(|w| w[0] == b"--instance" && w[1] == instance.as_bytes())
        })
    };
    let Some(p) = rustix::process::Pid::from_raw(pid as i32) else {
        return;
    };
    if !is_ours(pid) {
        tracing::warn!(
            pid,
            "adopted worker's pid is no longer a worker of ours; not killed"
        );
        return;
    }
    match rustix::process::kill_process(p, rustix::process::Signal::KILL) {
        Ok(()) => tracing::warn!(pid, "killed a hung re-attached worker"),
        Err(e) => tracing::warn!(pid, "cannot kill the re-attached worker: {e}"),
    }
    let deadline = Instant::now() + Duration::from_secs(1);
    // a zombie (killed, not yet reaped by its parent) has an empty command line
    while is_ours(pid) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Shuts the workers down: a Shutdown command to each, then kills what of our children still
/// runs after 2 s (re-attached workers, not our children, are only asked).
pub(super) fn shutdown(workers: &mut [Worker], ports: &[ServerPorts]) {
    // a remote worker is a boat on its own: it is not stopped with the mothership (its link
    // failsafe holds it, then brings it home)
    for (w, p) in workers
        .iter_mut()
        .zip(ports)
        .filter(|(w, _)| w.spec.link == super::Link::Local)
    {
        let mut c = Command {
            kind: CommandKind::Shutdown as u32,
            ..Command::default()
        };
        w.command_seq += 1;
        c.seq = w.command_seq;
        let _ = p.commands.send_copy(c);
        let _ = p.to_worker.notify();
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    for w in workers {
        if let Some(mut c) = w.child.take() {
            loop {
                match c.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    _ => {
                        let _ = c.kill();
                        let _ = c.wait();
                        break;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn still_water_adds_no_flag_and_any_sea_state_comes_back_whole() {
        assert!(sea_args(&Environment::default()).is_empty());
        let mut seeded = Environment::default();
        seeded.wind.seed = 99; // the seed seeds only gusts
        assert!(sea_args(&seeded).is_empty());
        let env = Environment::from_flags(
            Some((0.3, -60.5)),
            Some((0.2, 44714.0)),
            Some((6.0, 200.0)),
            Some((1.5, 4.0)),
            7,
            0.05 / 3.0, // no short decimal: must come back to the last bit
        )
        .unwrap();
        let args = sea_args(&env);
        assert_eq!(
            args[..5],
            [
                "--current=0.3@-60.5",
                "--tide=0.2@44714",
                "--wind=6@200",
                "--gusts=1.5@4",
                "--wind-seed=7",
            ]
        );
        assert!(args[5].starts_with("--leeway=0.01666"), "{args:?}");
        // the worker's flags are the mothership's: they read back as the same sea state
        let cli =
            crate::cli::Cli::try_parse_from(std::iter::once("mothership".to_string()).chain(args))
                .unwrap();
        assert_eq!(cli.serve.sea.environment().unwrap(), env);
        let only_wind =
            Environment::from_flags(None, None, Some((6.0, 0.0)), None, 1, 0.03).unwrap();
        assert_eq!(sea_args(&only_wind), ["--wind=6@0"]);
    }
}
