//! What the fleet thread sends a worker: heartbeats (liveness, flow control, the headless
//! lockstep), commands, the sea state and the dock's orders, each as one iceoryx2 sample and a
//! wake-up.

use super::FleetCommand;
use super::dock::DockOrder;
use super::process::Worker;
use super::shm::LOCKSTEP_WINDOW_S;
use skimmer_proto::RobotSpec;
use skimmer_proto::sea::Environment;
use skimmer_proto::shm::{self, CommandKind, ServerPorts};
use std::time::Instant;

/// A heartbeat to `w`, acknowledging its batches; with the fleet's `common_s`, its robots may
/// step to [`LOCKSTEP_WINDOW_S`] past it (only time scale 0 workers heed that).
pub(super) fn send_heartbeat(w: &mut Worker, p: &ServerPorts, common_s: Option<f64>) {
    w.heartbeat_seq += 1;
    let limit = common_s.map_or(0.0, |c| c + LOCKSTEP_WINDOW_S);
    let hb = shm::Heartbeat {
        seq: w.heartbeat_seq,
        send_unix_ns: shm::unix_ns(),
        acked_state_seq: w.last_seq,
        sim_time_limit_s: limit,
    };
    if p.heartbeats.send_copy(hb).is_ok() {
        let _ = p.to_worker.notify();
        w.acked_seq = w.last_seq;
        w.last_heartbeat = Instant::now();
        w.sim_time_limit_s = limit;
    }
}

pub(super) fn send_command(
    w: &mut Worker,
    p: &ServerPorts,
    robot_index: u32,
    spec: &RobotSpec,
    cmd: &FleetCommand,
) -> Result<(), String> {
    send(w, p, |c| {
        c.robot_index = robot_index;
        c.v_d_mps = spec.v_d;
        c.kind = match cmd {
            FleetCommand::StartRun { run, .. } => {
                c.run_id = run.run_id.0;
                c.v_d_mps = run.v_d_mps;
                c.l_min_m = run.l_min_m;
                c.l_max_m = run.l_max_m;
                c.first_waypoint = run.first_waypoint;
                c.drift_set = u32::from(run.drift_origin_m.is_some());
                c.drift_origin_m = run.drift_origin_m.unwrap_or_default();
                c.drifter_m = run.drifter_m;
                c.set_path(&run.waypoints, &run.density_kg_per_m2)
                    .map_err(|e| e.to_string())?;
                CommandKind::StartRun
            }
            FleetCommand::Pause { .. } => CommandKind::Pause,
            FleetCommand::Resume { .. } => CommandKind::Resume,
            FleetCommand::Abort { .. } => CommandKind::Abort,
            FleetCommand::ReturnHome { .. } => CommandKind::ReturnHome,
        } as u32;
        Ok(())
    })
}

/// Sends sea state `env` to worker `w` (one `SetEnvironment` command: the worker applies it to
/// every robot it hosts).
pub(super) fn send_environment(
    w: &mut Worker,
    p: &ServerPorts,
    env: &Environment,
) -> Result<(), String> {
    send(w, p, |c| {
        c.kind = CommandKind::SetEnvironment as u32;
        c.sea = *env;
        Ok(())
    })
}

/// Loans a command sample, numbers it, lets `fill` write it (the fields its kind reads: a
/// loaned sample may hold an earlier command's), sends it and wakes the worker.
fn send(
    w: &mut Worker,
    p: &ServerPorts,
    fill: impl FnOnce(&mut shm::Command) -> Result<(), String>,
) -> Result<(), String> {
    let mut sample = p.commands.loan().map_err(|e| format!("{e:?}"))?;
    let c = sample.payload_mut();
    w.command_seq += 1;
    c.seq = w.command_seq;
    fill(c)?;
    sample.send().map_err(|e| format!("{e:?}"))?;
    p.to_worker.notify().map_err(|e| format!("{e:?}"))?;
    Ok(())
}

/// Sends robot `robot_index` of `w` the dock's `order` (where its run ends).
pub(super) fn send_dock(
    w: &mut Worker,
    p: &ServerPorts,
    robot_index: u32,
    order: &DockOrder,
) -> Result<(), String> {
    send(w, p, |c| {
        c.kind = CommandKind::Dock as u32;
        c.robot_index = robot_index;
        // [the berth or waiting point, the way to the parking spot..., the parking spot]
        match *order {
            DockOrder::Berth { point, park, via } => {
                c.set_path(&[point, via[0], via[1], via[2], park], &[0.0; 5])
                    .map_err(|e| e.to_string())?;
                c.first_waypoint = 1;
            }
            DockOrder::Wait { point } => {
                c.set_path(&[point, point], &[0.0; 2])
                    .map_err(|e| e.to_string())?;
                c.first_waypoint = 0;
            }
        }
        Ok(())
    })
}
