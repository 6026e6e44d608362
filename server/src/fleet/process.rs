//! The worker processes: the mothership's record of each, spawning, restarting, killing (a child,
//! or a re-attached worker by its pid) and shutting them down.

use super::shm::{ShmFleetConfig, WorkerSpec};
use super::supervisor::Liveness;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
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
    /// deadline misses, from its last batch
    pub deadline_misses: u64,
    /// control steps, from its last batch
    pub steps: u64,
    /// a batch with an unknown mode was logged (later ones are only counted)
    pub bad_mode_logged: bool,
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
            deadline_misses: 0,
            steps: 0,
            bad_mode_logged: false,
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
    /// new one with its robots at `starts`.
    pub fn restart(
        &mut self,
        config: &ShmFleetConfig,
        starts: &[[f64; 3]],
        node: &Node<ipc::Service>,
    ) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        } else if let Some(pid) = self.adopted_pid.take() {
            kill_adopted(&config.instance, pid);
            let _ = node.try_cleanup_dead_nodes();
        }
        match spawn(config, &self.spec, starts) {
            Ok(c) => self.child = Some(c),
            Err(e) => tracing::error!(worker = %self.spec.worker_id, "restart failed: {e}"),
        }
        self.live.on_restart(Instant::now());
        self.last_seq = 0;
        self.acked_seq = 0;
    }
}

/// Starts `sim-worker run` for `spec`, its robots at `starts`.
pub(super) fn spawn(
    config: &ShmFleetConfig,
    spec: &WorkerSpec,
    starts: &[[f64; 3]],
) -> std::io::Result<Child> {
    let mut cmd = std::process::Command::new(&config.worker_bin);
    cmd.arg("run")
        .arg("--instance")
        .arg(&config.instance)
        .arg("--time-scale")
        .arg(config.time_scale.to_string());
    if spec.robots.len() == 1 {
        cmd.arg("--robot-id").arg(&spec.worker_id);
        let s = starts[0];
        cmd.arg("--start")
            .arg(format!("{},{},{}", s[0], s[1], s[2]));
    } else {
        cmd.arg("--worker-id")
            .arg(&spec.worker_id)
            .arg("--robots")
            .arg(spec.robots.len().to_string());
        if let Some(s) = starts.first() {
            cmd.arg("--start")
                .arg(format!("{},{},{}", s[0], s[1], s[2]));
        }
    }
    cmd.args(&config.worker_args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    cmd.spawn()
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
    for (w, p) in workers.iter_mut().zip(ports) {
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
