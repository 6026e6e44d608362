//! One skimmer robot and its mission: the run's mode machine (which says when the intake is on:
//! mode `sweeping`), pause and link-loss station keeping, all on top of [`Robot`]'s control step.
//! The trash itself is not the robot's: the mothership's world (`skimmer_server::world`) takes
//! what the intake passes over from the robot's state stream, and keeps its hopper.
//!
//! No I/O, no clock, no allocation in [`SkimmerAgent::step`]: the worker loop feeds it commands
//! and the link's silence, and collects [`RobotState`]s and [`RobotEvent`]s. Time is the robot's
//! simulated time, advanced one control period per step.

use crate::guidance::{Algorithm, GuidanceParams};
use crate::robot::{Mode, Robot, RobotParams};
use crate::vessel::VesselState;
use skimmer_proto::shm::{
    Command, CommandKind, EventKind, INTENT_POINTS, MAX_RUN_WAYPOINTS, RobotEvent, RobotMode,
    RobotState,
};

/// A robot going to its parking spot is parked once within this of it [m] (the avoidance may
/// end its path off the spot: it goes again).
pub const PARK_WITHIN_M: f64 = 2.0;
/// A robot that tries again to park goes straight to its spot from within this of it [m]; from
/// further, by the dock's parking lane (half the lane's 25 m below the spots).
pub const PARK_STRAIGHT_WITHIN_M: f64 = 12.0;

/// Within this of its berth a robot coming in keeps to its path, slowing for others only [m]:
/// the way in from the berth's staging point (20 m) and a little.
pub const BERTH_LANE_M: f64 = 25.0;

/// Farther than this from the point it is to hold, a robot sails there on a path (with the
/// avoidance, under way); nearer, it keeps station by the robot's own controller
/// ([`Robot::set_station`]) [m].
pub const STATION_SAIL_M: f64 = 6.0;

/// Mission parameters of an agent (the control loops' come with [`RobotParams`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentParams {
    /// time spent at the mothership emptying the hopper [s of sim time]
    pub unload_time_s: f64,
    /// silence after which the link counts as lost [s]
    pub link_timeout_s: f64,
    /// further silence, once the link is lost, after which the robot heads home [s]
    pub link_return_after_s: f64,
    /// station keeping moves the robot back only when it is farther than this from its hold
    /// point [m]
    pub hold_radius_m: f64,
    /// guidance used to sail back to a hold point farther than [`STATION_SAIL_M`] (slow, and
    /// with l_min below the hold radius); its cruise speed is station keeping's speed back
    pub hold_guidance: GuidanceParams,
}

impl Default for AgentParams {
    fn default() -> Self {
        Self {
            unload_time_s: 10.0,
            link_timeout_s: 1.5,
            link_return_after_s: 30.0,
            hold_radius_m: 1.0,
            hold_guidance: GuidanceParams {
                algorithm: Algorithm::Improved,
                v_d_mps: 0.5,
                l_min_m: 0.5,
                l_max_m: 2.0,
                epsilon_m: 0.0,
                l_d_m: 0.5,
                law: crate::guidance::Law::Course,
            },
        }
    }
}

impl AgentParams {
    /// Checks every field; errors name it.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        use crate::config::{finite_positive, finite_positive_or_zero};
        finite_positive_or_zero("", "unload_time_s", self.unload_time_s)?;
        finite_positive("", "link_timeout_s", self.link_timeout_s)?;
        finite_positive_or_zero("", "link_return_after_s", self.link_return_after_s)?;
        finite_positive("", "hold_radius_m", self.hold_radius_m)?;
        self.hold_guidance.validate("hold_guidance")?;
        if self.hold_guidance.l_min_m >= self.hold_radius_m {
            return Err(crate::ConfigError::invalid(
                "hold_guidance",
                "l_min_m",
                "must be below hold_radius_m",
            ));
        }
        Ok(())
    }
}

/// The run being flown.
#[derive(Debug, Clone)]
struct Run {
    id: u64,
    /// waypoints[0] and the last are the mothership
    waypoints: Vec<[f64; 2]>,
    /// density on segment i → i+1 [kg/m²]
    density: Vec<f32>,
    /// index of the waypoint being headed for
    target: usize,
    /// first and last target index whose incoming segment is swept (None: nothing to sweep)
    swept: Option<(usize, usize)>,
    guidance: GuidanceParams,
}

impl Run {
    fn last(&self) -> usize {
        self.waypoints.len() - 1
    }

    fn mode(&self) -> RobotMode {
        let j = self.target;
        match self.swept {
            Some((_, last)) if j > last => RobotMode::Returning,
            Some((first, _)) if j >= first => RobotMode::Sweeping,
            Some(_) => RobotMode::Transiting,
            None if j == self.last() => RobotMode::Returning,
            None => RobotMode::Transiting,
        }
    }
}

/// What the robot works on when not interrupted by a pause or a lost link.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Task {
    Idle,
    /// following the run
    Run,
    /// going to `home` (ReturnHome), then unloading
    Home,
    /// emptying the hopper at the mothership
    Unload {
        remaining_s: f64,
    },
    /// back from the run, holding at a waiting point until the mothership gives a berth
    Wait([f64; 2]),
    /// unloaded at a berth: clearing it for its parking spot (mode idle: a run may come)
    Park([f64; 2]),
}

/// Where the mothership's dock wants the run to end ([`CommandKind::Dock`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct DockOrder {
    /// the berth or the waiting point [m]
    point: [f64; 2],
    /// a berth (unload there), else a waiting point
    berth: bool,
    /// where to go after unloading at a berth [m]
    park: [f64; 2],
    /// the way there (the first `via_len`) [m]
    via: [[f64; 2]; MAX_PARK_VIA],
    via_len: usize,
}

/// Most points on the way from a berth to the parking spot.
const MAX_PARK_VIA: usize = 3;

/// The link to the mothership as the agent sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Link {
    Up,
    Lost {
        hold: [f64; 2],
        /// heading home after `link_return_after_s`
        returning: bool,
        /// home reached while the link is still lost: hold there
        at_home: bool,
    },
}

/// What the robot's path is set up for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Plan {
    /// zero references
    Stop,
    /// the run's remaining waypoints
    FollowRun,
    /// straight to `home`
    GoHome,
    /// station keeping at a point
    Hold([f64; 2]),
    /// straight to a point at the run's speed, then stop (clearing a berth)
    GoTo([f64; 2]),
}

/// Why a command was refused (logged by the worker; the event carries the command's kind).
pub type Rejection = &'static str;

/// One robot and its mission state machine.
#[derive(Debug, Clone)]
pub struct SkimmerAgent {
    index: u32,
    params: AgentParams,
    robot: Robot,
    default_guidance: GuidanceParams,
    run: Option<Run>,
    /// the run's buffers, kept when no run is active so a new run reuses them
    spare: Option<(Vec<[f64; 2]>, Vec<f32>)>,
    run_id: u64,
    task: Task,
    paused: Option<[f64; 2]>,
    link: Link,
    /// where the mothership is (the last run's final waypoint or the ReturnHome point)
    home: Option<[f64; 2]>,
    plan: Plan,
    replan: bool,
    /// the robot's path starts with this many points that are not run waypoints
    lead_points: usize,
    /// hold plan: following a path back to the hold point
    hold_tracking: bool,
    /// where the run was left when interrupted: the run goes on from here
    resume_point: Option<[f64; 2]>,
    /// odometer [m] and thrust work [J] since the worker started
    distance_m: f64,
    energy_j: f64,
    /// unloads begun
    unloads: u32,
    scratch: Vec<[f64; 2]>,
    steps: u64,
    /// where it keeps station with nothing to do (idle or unloading): where it stopped
    station: [f64; 2],
    /// the sim time its clock started at [s] (the robot's own starts at 0)
    clock_start_s: f64,
    /// where the current run ends, when the mothership's dock said (else its last waypoint)
    dock: Option<DockOrder>,
    /// the dock's way to the parking spot (points, how many), and whether it was set out on
    park_via: ([[f64; 2]; MAX_PARK_VIA], usize, bool),
}

impl SkimmerAgent {
    /// Puts the robot in sea state `env` (validated); `stream` tells its gusts from other
    /// robots' (its index in the fleet, say).
    pub fn set_environment(&mut self, env: crate::vessel::Environment, stream: u64) {
        self.robot.set_environment(env, stream);
    }

    /// Adds a current that varies in space (checked) to the sea the robot sails in.
    pub fn set_current_grid(
        &mut self,
        grid: Option<std::sync::Arc<skimmer_proto::sea::CurrentGrid>>,
    ) {
        self.robot.set_current_grid(grid);
    }

    /// An idle robot at rest at `start` = (x, y, θ). `robot` and `params` must have passed their
    /// `validate`. Allocates every buffer a run may need.
    pub fn new(index: u32, params: AgentParams, robot: RobotParams, start: [f64; 3]) -> Self {
        let mut r = Robot::new(robot, VesselState::at_rest(start[0], start[1], start[2]));
        // a run plus a side point, a resume point and the point where it rejoins its segment
        r.reserve_path(MAX_RUN_WAYPOINTS + 3);
        Self {
            index,
            params,
            default_guidance: robot.guidance,
            robot: r,
            run: None,
            spare: Some((
                Vec::with_capacity(MAX_RUN_WAYPOINTS),
                Vec::with_capacity(MAX_RUN_WAYPOINTS),
            )),
            run_id: 0,
            task: Task::Idle,
            paused: None,
            link: Link::Up,
            home: None,
            plan: Plan::Stop,
            replan: false,
            lead_points: 0,
            hold_tracking: false,
            resume_point: None,
            distance_m: 0.0,
            energy_j: 0.0,
            unloads: 0,
            scratch: Vec::with_capacity(MAX_RUN_WAYPOINTS + 3),
            steps: 0,
            station: [start[0], start[1]],
            clock_start_s: 0.0,
            dock: None,
            park_via: ([[0.0; 2]; MAX_PARK_VIA], 0, false),
        }
    }

    /// Starts its clock at `t_s` [s of sim time] (states and events carry `t_s` + the robot's
    /// own time): a restarted worker goes on from the fleet's time.
    pub fn set_clock_start(&mut self, t_s: f64) {
        self.clock_start_s = t_s;
    }

    /// The robots near this one, `t_s` on its robot's own clock ([`Robot::time_s`]), for its
    /// collision avoidance (copied; allocates nothing). An empty slice: none.
    pub fn set_traffic(&mut self, neighbours: &[crate::guidance::avoid::Neighbour]) {
        if neighbours.is_empty() {
            self.robot.clear_traffic();
        } else {
            self.robot.set_traffic(neighbours);
        }
    }

    /// Sim time [s].
    pub fn time_s(&self) -> f64 {
        self.clock_start_s + self.robot.time_s()
    }

    /// The mode shown to the mothership.
    pub fn mode(&self) -> RobotMode {
        match self.link {
            Link::Lost {
                returning: true,
                at_home: false,
                ..
            } if self.home.is_some() => return RobotMode::Returning,
            Link::Lost { .. } => return RobotMode::LinkLost,
            Link::Up => {}
        }
        if self.paused.is_some() {
            return RobotMode::Paused;
        }
        match self.task {
            Task::Idle | Task::Park(_) => RobotMode::Idle,
            Task::Home => RobotMode::Returning,
            Task::Unload { .. } => RobotMode::Unloading,
            Task::Wait(_) => RobotMode::Waiting,
            Task::Run => self.run.as_ref().map_or(RobotMode::Idle, Run::mode),
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Position (x, y) [m].
    pub fn position(&self) -> [f64; 2] {
        let s = self.robot.state();
        [s.x, s.y]
    }

    fn event(&self, kind: EventKind, waypoint: u32, value: f64) -> RobotEvent {
        let s = self.robot.state();
        RobotEvent {
            seq: 0,
            kind: kind as u32,
            robot_index: self.index,
            run_id: self.run_id,
            sim_time_s: self.time_s(),
            waypoint,
            _pad: 0,
            value,
            x: s.x,
            y: s.y,
        }
    }

    fn reject(&self, kind: u32, why: Rejection, out: &mut impl FnMut(RobotEvent)) -> Rejection {
        out(self.event(EventKind::CommandRejected, 0, f64::from(kind)));
        why
    }

    /// Handles a command for this robot; a refused one gives a CommandRejected event and the
    /// reason. `Shutdown` is the worker's business and is refused here.
    pub fn command(
        &mut self,
        c: &Command,
        out: &mut impl FnMut(RobotEvent),
    ) -> Result<(), Rejection> {
        let Some(kind) = CommandKind::from_u32(c.kind) else {
            return Err(self.reject(c.kind, "unknown command kind", out));
        };
        match kind {
            CommandKind::StartRun => {
                if let Err(why) = check_start_run(c) {
                    return Err(self.reject(c.kind, why, out));
                }
                self.start_run(c);
                out(self.event(EventKind::RunStarted, c.first_waypoint, 0.0));
            }
            CommandKind::Pause => {
                if self.task == Task::Idle {
                    return Err(self.reject(c.kind, "nothing to pause", out));
                }
                if self.paused.is_some() {
                    return Err(self.reject(c.kind, "already paused", out));
                }
                self.paused = Some(self.position());
                out(self.event(EventKind::Paused, self.target_index(), 0.0));
            }
            CommandKind::Resume => {
                if self.paused.is_none() {
                    return Err(self.reject(c.kind, "not paused", out));
                }
                self.paused = None;
                out(self.event(EventKind::Resumed, self.target_index(), 0.0));
            }
            CommandKind::Abort => {
                if self.task == Task::Idle {
                    return Err(self.reject(c.kind, "nothing to abort", out));
                }
                out(self.event(EventKind::Aborted, self.target_index(), 0.0));
                self.drop_run();
                self.run_id = 0;
                self.task = Task::Idle;
                self.station = self.position();
                self.paused = None;
                self.replan = true;
            }
            CommandKind::ReturnHome => {
                let home = if c.waypoint_count >= 1 {
                    let w = c.waypoints[0];
                    if !(w[0].is_finite() && w[1].is_finite()) {
                        return Err(self.reject(c.kind, "non-finite mothership position", out));
                    }
                    Some(w)
                } else {
                    self.run
                        .as_ref()
                        .map(|r| r.waypoints[r.last()])
                        .or(self.home)
                };
                let Some(home) = home else {
                    return Err(self.reject(c.kind, "no mothership position known", out));
                };
                if let Some(r) = &self.run {
                    self.default_guidance = r.guidance;
                }
                self.drop_run();
                self.home = Some(home);
                self.task = Task::Home;
                self.paused = None;
                self.replan = true;
            }
            CommandKind::Dock => {
                // [berth or waiting point, the way to the parking spot..., the parking spot]
                let n = c.waypoint_count as usize;
                if !(2..=2 + MAX_PARK_VIA).contains(&n)
                    || !c.waypoints[..n].iter().flatten().all(|v| v.is_finite())
                {
                    return Err(self.reject(
                        c.kind,
                        "a dock order needs 2 to 5 finite points",
                        out,
                    ));
                }
                let mut via = [[0.0; 2]; MAX_PARK_VIA];
                via[..n - 2].copy_from_slice(&c.waypoints[1..n - 1]);
                let order = DockOrder {
                    point: c.waypoints[0],
                    berth: c.first_waypoint == 1,
                    park: c.waypoints[n - 1],
                    via,
                    via_len: n - 2,
                };
                match self.task {
                    Task::Run => {
                        self.dock = Some(order);
                        self.replan = true;
                    }
                    // waiting: called in from the waiting point to the staging point
                    Task::Wait(_) if !order.berth => {
                        self.dock = Some(order);
                        self.task = Task::Wait(order.point);
                        self.replan = true;
                    }
                    // waiting, or on the way to a berth already: to this berth now
                    Task::Wait(_) | Task::Home if order.berth => {
                        self.dock = Some(order);
                        self.home = Some(order.point);
                        self.task = Task::Home;
                        self.replan = true;
                    }
                    _ => return Err(self.reject(c.kind, "no run to end at a dock", out)),
                }
            }
            CommandKind::Shutdown | CommandKind::SetEnvironment => {
                return Err(self.reject(c.kind, "that command is for the worker", out));
            }
        }
        Ok(())
    }

    fn target_index(&self) -> u32 {
        self.run.as_ref().map_or(0, |r| r.target as u32)
    }

    fn drop_run(&mut self) {
        if let Some(r) = self.run.take() {
            self.spare = Some((r.waypoints, r.density));
        }
        self.resume_point = None;
    }

    fn start_run(&mut self, c: &Command) {
        self.drop_run();
        let (mut waypoints, mut density) = self.spare.take().unwrap_or_default();
        waypoints.clear();
        waypoints.extend_from_slice(c.waypoints());
        density.clear();
        density.extend_from_slice(&c.density_kg_per_m2[..waypoints.len()]);
        // targets j whose incoming segment j-1 → j is swept
        let swept_targets = || (1..waypoints.len()).filter(|&j| density[j - 1] > 0.0);
        let swept = swept_targets().next().zip(swept_targets().next_back());
        let guidance = GuidanceParams {
            algorithm: Algorithm::Improved,
            v_d_mps: c.v_d_mps,
            l_min_m: c.l_min_m,
            l_max_m: c.l_max_m,
            ..self.default_guidance
        };
        self.home = waypoints.last().copied();
        if c.drift_set != 0 {
            self.robot.set_drift(c.drift_origin_m);
        }
        self.robot.set_drifter(c.drifter_m);
        self.run = Some(Run {
            id: c.run_id,
            target: c.first_waypoint as usize,
            swept,
            guidance,
            waypoints,
            density,
        });
        self.run_id = c.run_id;
        self.task = Task::Run;
        self.dock = None;
        self.paused = None;
        self.replan = true;
    }

    /// Tells the agent how long the mothership has been silent: `None` while no heartbeat has
    /// ever been heard (the link is not established yet, so it cannot be lost), else the time
    /// since the last heartbeat [s]. Call it before each step and whenever the link is checked.
    pub fn update_link(&mut self, silence_s: Option<f64>, out: &mut impl FnMut(RobotEvent)) {
        let Some(silence) = silence_s else { return };
        let p = self.params;
        match self.link {
            Link::Up if silence >= p.link_timeout_s => {
                self.link = Link::Lost {
                    hold: self.position(),
                    returning: false,
                    at_home: false,
                };
                out(self.event(EventKind::LinkLost, self.target_index(), silence));
            }
            Link::Lost { .. } if silence < p.link_timeout_s => {
                self.link = Link::Up;
                out(self.event(EventKind::LinkRestored, self.target_index(), silence));
            }
            Link::Lost {
                hold,
                returning: false,
                at_home,
            } if self.home.is_some() && silence >= p.link_timeout_s + p.link_return_after_s => {
                self.link = Link::Lost {
                    hold,
                    returning: true,
                    at_home,
                };
            }
            _ => {}
        }
    }

    fn desired_plan(&self) -> Plan {
        match self.link {
            Link::Lost {
                returning: true,
                at_home: false,
                ..
            } if self.home.is_some() => return Plan::GoHome,
            Link::Lost {
                returning: true,
                at_home: true,
                ..
            } => return Plan::Hold(self.home.unwrap_or_else(|| self.position())),
            Link::Lost { hold, .. } => return Plan::Hold(hold),
            Link::Up => {}
        }
        if let Some(p) = self.paused {
            return Plan::Hold(p);
        }
        match self.task {
            Task::Idle | Task::Unload { .. } => self.rest_plan(),
            Task::Run => Plan::FollowRun,
            Task::Home => Plan::GoHome,
            Task::Wait(p) => Plan::Hold(p),
            Task::Park(p) => Plan::GoTo(p),
        }
    }

    /// With nothing to do: stop, or at sea keep station where it stopped (a current or a wind
    /// would carry it off; in still water it stays put anyway).
    fn rest_plan(&self) -> Plan {
        if self.robot.in_still_water() {
            Plan::Stop
        } else {
            Plan::Hold(self.station)
        }
    }

    /// Prepends a point beside the robot when `first` lies behind it: pure pursuit cannot turn
    /// round for a point dead astern (ω_ref ∝ its lateral offset, which is then zero). The point
    /// is on the side `first` lies, so that it comes round the short way; dead astern, to
    /// starboard (always to port, a robot at its run's end turned round across the robot on the
    /// next lane to port, waiting to pass astern of it: a contact of the 10-robot mission).
    fn push_side_point(&mut self, first: [f64; 2], l_min_m: f64) {
        let s = *self.robot.state();
        let (sin, cos) = s.theta.sin_cos();
        let (dx, dy) = (first[0] - s.x, first[1] - s.y);
        let ahead = cos * dx + sin * dy;
        if ahead < 0.0 && dx * dx + dy * dy > l_min_m * l_min_m {
            let to_port = cos * dy - sin * dx > 0.0;
            let r = (2.0 * l_min_m).max(3.0) * if to_port { 1.0 } else { -1.0 };
            self.scratch.push([s.x - sin * r, s.y + cos * r]);
        }
    }

    /// From rest (a parking spot, a berth), with the first point not ahead: first
    /// [`LEAD_OUT_M`] straight ahead, clear of the robots parked abreast, then (when the point
    /// lies behind that) a point to the left, as [`Self::push_side_point`] does for a point astern
    /// to port. Returns whether it did.
    fn push_lead_out(&mut self, first: [f64; 2], l_min_m: f64) -> bool {
        let s = *self.robot.state();
        let (sin, cos) = s.theta.sin_cos();
        let (dx, dy) = (first[0] - s.x, first[1] - s.y);
        let d = (dx * dx + dy * dy).sqrt();
        let at_rest = s.v_x.abs() < 0.3 && s.v_y.abs() < 0.3;
        if !at_rest || d < 2.0 * LEAD_OUT_M || cos * dx + sin * dy > d * LEAD_OUT_COS {
            return false;
        }
        let out = [s.x + cos * LEAD_OUT_M, s.y + sin * LEAD_OUT_M];
        self.scratch.push(out);
        let (dx, dy) = (first[0] - out[0], first[1] - out[1]);
        if cos * dx + sin * dy < 0.0 && dx * dx + dy * dy > l_min_m * l_min_m {
            let r = (2.0 * l_min_m).max(3.0);
            self.scratch.push([out[0] - sin * r, out[1] + cos * r]);
        }
        true
    }

    fn enter(&mut self, plan: Plan) {
        if self.plan == Plan::FollowRun && self.lead_points == 0 {
            // in the trash's frame, as the run's waypoints
            self.resume_point = Some(self.robot.in_frame(self.position()));
        }
        self.plan = plan;
        self.scratch.clear();
        self.hold_tracking = false;
        self.lead_points = 0;
        match plan {
            Plan::Stop | Plan::Hold(_) => self.robot.set_path(&[]),
            Plan::FollowRun => {
                let Some(run) = self.run.take() else {
                    self.robot.set_path(&[]);
                    return;
                };
                // on the way home there is no lane to get back onto: straight for the run's end
                // from where it is (back onto the way home first, a robot called in from the
                // way to its waiting point ran back to the mothership: 10-robot mission)
                let home_leg = run.target == run.last();
                if home_leg {
                    self.resume_point = None;
                }
                // the run's waypoints but the last (the mothership) are in the trash's frame,
                // and so is everything put before them here
                let first = self.resume_point.unwrap_or(run.waypoints[run.target]);
                let first_og = match self.dock {
                    Some(d) if home_leg => d.point,
                    _ if home_leg => first,
                    _ => self.robot.over_ground(first),
                };
                if self.resume_point.is_some()
                    || !self.push_lead_out(first_og, run.guidance.l_min_m)
                {
                    self.push_side_point(first_og, run.guidance.l_min_m);
                }
                for i in 0..self.scratch.len() {
                    self.scratch[i] = self.robot.in_frame(self.scratch[i]);
                }
                if let Some(r) = self.resume_point {
                    self.scratch.push(r);
                    // back onto the segment it was on before heading on: from a point off it
                    // (a pause mid-turn), the straight line to the target would cut across
                    // the lane it is to sweep
                    let (mut a, b) = (run.waypoints[run.target - 1], run.waypoints[run.target]);
                    if run.target == 1 {
                        // from the mothership, which does not drift
                        a = self.robot.in_frame(a);
                    }
                    let q = nearest_on_segment(r, a, b);
                    if (q[0] - r[0]).hypot(q[1] - r[1]) > REJOIN_M {
                        self.scratch.push(q);
                    }
                }
                self.lead_points = self.scratch.len();
                self.scratch.extend_from_slice(&run.waypoints[run.target..]);
                if let (Some(d), Some(last)) = (self.dock, self.scratch.last_mut()) {
                    // the dock's point instead of the mothership's (both over ground)
                    *last = d.point;
                }
                self.robot.set_guidance(run.guidance);
                self.robot
                    .set_drifting_path(&self.scratch, self.scratch.len() - 1);
                self.run = Some(run);
            }
            Plan::GoTo(point) => {
                // to the parking spot the dock's way; a second try (its path ended off the spot)
                // goes straight when close, else by the way's last point, on the lane below the
                // parked robots (straight from half-way along, it ran through their line)
                let (all, n, set_out) = self.park_via;
                let [x, y] = self.position();
                let via = if !set_out {
                    &all[..n]
                } else if n > 0 && (point[0] - x).hypot(point[1] - y) > PARK_STRAIGHT_WITHIN_M {
                    &all[n - 1..n]
                } else {
                    &all[..0]
                };
                let first = via.first().copied().unwrap_or(point);
                self.push_side_point(first, self.default_guidance.l_min_m);
                self.lead_points = self.scratch.len();
                self.scratch.extend_from_slice(via);
                self.park_via.2 = true;
                self.scratch.push(point);
                self.robot.set_guidance(self.default_guidance);
                self.robot.set_path(&self.scratch);
            }
            Plan::GoHome => {
                let home = self.home.unwrap_or_else(|| self.position());
                let g = self
                    .run
                    .as_ref()
                    .map_or(self.default_guidance, |r| r.guidance);
                self.push_side_point(home, g.l_min_m);
                self.lead_points = self.scratch.len();
                self.scratch.push(home);
                self.robot.set_guidance(g);
                self.robot.set_path(&self.scratch);
            }
        }
    }

    /// Station keeping: head back (slowly) only when farther than the hold radius.
    fn keep_station(&mut self, point: [f64; 2]) {
        if self.hold_tracking {
            return;
        }
        let [x, y] = self.position();
        let (dx, dy) = (point[0] - x, point[1] - y);
        if dx * dx + dy * dy > STATION_SAIL_M * STATION_SAIL_M {
            let g = self.params.hold_guidance;
            self.scratch.clear();
            self.push_side_point(point, g.l_min_m);
            self.lead_points = self.scratch.len();
            self.scratch.push(point);
            self.robot.set_guidance(g);
            self.robot.set_path(&self.scratch);
            self.hold_tracking = true;
        } else if self.robot.station() != Some(point) {
            let p = &self.params;
            self.robot
                .set_station(point, p.hold_radius_m, p.hold_guidance.v_d_mps);
        }
    }

    /// One control period: re-plans if the mode changed, steps the robot, keeps its odometer and
    /// thrust work, handles arrivals and unloading. Events go to `out`.
    pub fn step(&mut self, out: &mut impl FnMut(RobotEvent)) -> RobotState {
        let want = self.desired_plan();
        if want != self.plan || self.replan {
            self.replan = false;
            self.enter(want);
        }
        if let Plan::Hold(p) = self.plan {
            self.keep_station(p);
        }
        // others keep clear of a robot that sweeps, unloads, waits or keeps station; one on its
        // way to its parking spot (idle for the missions) or to a point to wait at (waiting for
        // them) is under way like any other (two robots sailing to their waiting points, each
        // taking the other for one holding station, kept their courses into each other)
        let mode = self.mode();
        let sailing_to_hold = match self.plan {
            Plan::Hold(p) if self.hold_tracking => {
                let [x, y] = self.position();
                let r = 2.0 * self.params.hold_radius_m;
                (p[0] - x).powi(2) + (p[1] - y).powi(2) > r * r
            }
            _ => false,
        };
        self.robot.set_restricted(
            !matches!(mode, RobotMode::Transiting | RobotMode::Returning)
                && !matches!(self.task, Task::Park(_))
                && !sailing_to_hold,
        );
        // on a lane it only slows for others: a shift would leave a strip unswept; so on the
        // dock's own lanes, out of the berth to the parking spot and the last stretch into the
        // berth: shifted there, a robot leaving the berth ran its lane 12 m over, was then past
        // the lane's corner and circled back through the robots parked (50-robot loadtest), and
        // one coming in ended its path a shift off the berth
        let into_berth = matches!(self.task, Task::Home | Task::Run)
            && self.dock.is_some_and(|d| {
                let [x, y] = self.position();
                let (dx, dy) = (d.point[0] - x, d.point[1] - y);
                d.berth && dx * dx + dy * dy < BERTH_LANE_M * BERTH_LANE_M
            });
        self.robot.set_keep_track(
            mode == RobotMode::Sweeping || matches!(self.task, Task::Park(_)) || into_berth,
        );
        let rec = self.robot.step();
        self.steps += 1;
        self.account(&rec);
        if rec.arrived.is_some() {
            self.arrived(rec.mode, out);
        }
        if let Task::Unload { remaining_s } = self.task
            && self.plan == self.rest_plan()
        {
            let dt = self.robot.params().control_period_s;
            let left = remaining_s - dt;
            if left <= 0.0 {
                out(self.event(EventKind::RunFinished, self.target_index(), 0.0));
                self.drop_run();
                self.run_id = 0;
                // a berth is for unloading: clear it for the next robot
                self.task = match self.dock.take() {
                    Some(d) if d.berth => {
                        self.park_via = (d.via, d.via_len, false);
                        Task::Park(d.park)
                    }
                    _ => Task::Idle,
                };
            } else {
                self.task = Task::Unload { remaining_s: left };
            }
        }
        self.state(&rec)
    }

    /// Adds the step's travel over ground and thrust work (∫ (T_l + T_r)·v_x dt with v_x through
    /// the water, the power the thrusters put into surge; negative while braking) to the robot's
    /// counters.
    fn account(&mut self, rec: &crate::StepRecord) {
        let dt = self.robot.params().control_period_s;
        let th = &self.robot.params().vessel.thruster;
        let thrust_n = th.thrust_n(rec.u_left_pct) + th.thrust_n(rec.u_right_pct);
        let s = self.robot.state();
        let v = rec.ground_velocity;
        // a plain square root: `hypot`'s care for overflow costs here as in the guidance
        self.distance_m += (v[0] * v[0] + v[1] * v[1]).sqrt() * dt;
        self.energy_j += thrust_n * s.v_x * dt;
    }

    fn arrived(&mut self, robot_mode: Mode, out: &mut impl FnMut(RobotEvent)) {
        if self.lead_points > 0 {
            self.lead_points -= 1;
            if self.lead_points == 0 && self.plan == Plan::FollowRun {
                self.resume_point = None;
            }
            return;
        }
        match self.plan {
            Plan::FollowRun => {
                let Some(run) = &mut self.run else { return };
                let reached = run.target;
                let last = reached == run.last();
                if !last {
                    run.target += 1;
                }
                out(self.event(EventKind::WaypointReached, reached as u32, 0.0));
                if last {
                    match self.dock {
                        Some(d) if !d.berth => {
                            self.task = Task::Wait(d.point);
                            self.replan = true;
                        }
                        _ => self.start_unloading(),
                    }
                }
            }
            Plan::GoHome if robot_mode == Mode::Finished => match self.link {
                Link::Lost {
                    hold, returning, ..
                } => {
                    self.link = Link::Lost {
                        hold,
                        returning,
                        at_home: true,
                    }
                }
                Link::Up => self.start_unloading(),
            },
            Plan::Hold(_) if robot_mode == Mode::Finished => {
                self.hold_tracking = false;
                self.robot.set_path(&[]);
            }
            Plan::GoTo(point) if robot_mode == Mode::Finished => {
                // a path shifted to keep clear of another robot ends where it passes the point,
                // up to a shift's width off it: go again from there until parked
                let [x, y] = self.position();
                if (point[0] - x).hypot(point[1] - y) > PARK_WITHIN_M {
                    self.replan = true;
                } else {
                    self.station = point;
                    self.task = Task::Idle;
                }
            }
            _ => {}
        }
    }

    fn start_unloading(&mut self) {
        self.station = self.position();
        self.task = Task::Unload {
            remaining_s: self.params.unload_time_s,
        };
        self.unloads += 1;
    }

    fn state(&self, rec: &crate::StepRecord) -> RobotState {
        let s = self.robot.state();
        let intent = self.robot.intent();
        let (waypoint_index, waypoint_count) = self
            .run
            .as_ref()
            .map_or((0, 0), |r| (r.target as u32, r.waypoints.len() as u32));
        RobotState {
            robot_index: self.index,
            mode: self.mode() as u32,
            step: self.steps,
            sim_time_s: self.time_s(),
            x: s.x,
            y: s.y,
            theta: s.theta,
            v_x: s.v_x,
            v_y: s.v_y,
            omega: s.omega,
            v_ref: rec.guidance.v_ref_mps,
            omega_ref: rec.guidance.omega_ref_rad_s,
            l_d: rec.guidance.l_d_m,
            lookahead_x: rec.guidance.lookahead[0],
            lookahead_y: rec.guidance.lookahead[1],
            u_left: rec.u_left_pct,
            u_right: rec.u_right_pct,
            distance_m: self.distance_m,
            energy_j: self.energy_j,
            run_id: self.run.as_ref().map_or(self.run_id, |r| r.id),
            waypoint_index,
            waypoint_count,
            unloads: self.unloads,
            has_intent: u32::from(intent.is_some()),
            drift_x_m: self.robot.drift()[0],
            drift_y_m: self.robot.drift()[1],
            current_est_x_mps: self.robot.current_estimate()[0],
            current_est_y_mps: self.robot.current_estimate()[1],
            intent_m: intent.unwrap_or([[s.x, s.y]; INTENT_POINTS]),
        }
    }
}

/// A run started from rest with its first point not within 45° of the bow goes this far straight
/// ahead first [m]: robots park abreast 10 m apart, and a turn on the spot swings a 6 m hull
/// into the neighbour's water (the departures' contacts of the separation monitor).
const LEAD_OUT_M: f64 = 10.0;
/// cos 45°
const LEAD_OUT_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// A resume point farther than this from the segment it was on rejoins it first [m].
const REJOIN_M: f64 = 0.25;

/// The point of segment `a`–`b` nearest `p`.
fn nearest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    if l2 == 0.0 {
        return a;
    }
    let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
    [a[0] + t * dx, a[1] + t * dy]
}

/// A StartRun the agent can fly, or why not.
fn check_start_run(c: &Command) -> Result<(), Rejection> {
    let n = c.waypoint_count as usize;
    if !(2..=MAX_RUN_WAYPOINTS).contains(&n) {
        return Err("a run needs 2 to 1024 waypoints");
    }
    if c.run_id == 0 {
        return Err("run_id 0 is reserved for no run");
    }
    if !(c.drifter_m[0].is_finite() && c.drifter_m[1].is_finite())
        || (c.drift_set != 0
            && !(c.drift_origin_m[0].is_finite() && c.drift_origin_m[1].is_finite()))
    {
        return Err("non-finite drift origin or drifter");
    }
    if c.waypoints[..n]
        .iter()
        .any(|w| !(w[0].is_finite() && w[1].is_finite()))
    {
        return Err("non-finite waypoint");
    }
    if c.density_kg_per_m2[..n]
        .iter()
        .any(|d| !d.is_finite() || *d < 0.0)
    {
        return Err("densities must be finite and >= 0");
    }
    if c.first_waypoint == 0 || c.first_waypoint as usize >= n {
        return Err("first_waypoint must be in 1..waypoint_count");
    }
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if !pos(c.v_d_mps) {
        return Err("v_d must be finite and > 0");
    }
    if !pos(c.l_min_m) || !pos(c.l_max_m) || c.l_min_m > c.l_max_m {
        return Err("need 0 < l_min <= l_max, finite");
    }
    Ok(())
}

/// Writes into `c` the small zigzag run the tests fly: mothership (0,0) → lane (10,10)→(40,10)
/// → (40,14)→(10,14) → (0,0), the lanes marked swept (density 0.05 kg/m²), 2 m/s, look-ahead
/// 1–8 m. Every field a StartRun reads is set, so `c` may be a reused or freshly loaned sample.
pub fn example_zigzag_run(c: &mut Command, robot_index: u32, run_id: u64) {
    let rho = 0.05;
    c.kind = CommandKind::StartRun as u32;
    c.robot_index = robot_index;
    c.run_id = run_id;
    c.v_d_mps = 2.0;
    c.l_min_m = 1.0;
    c.l_max_m = 8.0;
    c.first_waypoint = 1;
    c.set_path(
        &[
            [0.0, 0.0],
            [10.0, 10.0],
            [40.0, 10.0],
            [40.0, 14.0],
            [10.0, 14.0],
            [0.0, 0.0],
        ],
        &[0.0, rho, 0.0, rho, 0.0, 0.0],
    )
    .expect("6 waypoints fit a Command");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guidance::avoid::Neighbour;

    const DT: f64 = crate::robot::CONTROL_PERIOD_S;

    /// [`example_zigzag_run`] for robot 0 as run 7
    fn zigzag() -> Box<Command> {
        let mut c = Box::<Command>::default();
        example_zigzag_run(&mut c, 0, 7);
        c
    }

    fn agent() -> SkimmerAgent {
        SkimmerAgent::new(
            0,
            AgentParams::default(),
            RobotParams::default(),
            [0.0, 0.0, 0.0],
        )
    }

    /// Distance from `p` to the segment `a`–`b` [m].
    fn seg_dist_m(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let q = nearest_on_segment(p, a, b);
        (p[0] - q[0]).hypot(p[1] - q[1])
    }

    fn kinds(ev: &[RobotEvent]) -> Vec<EventKind> {
        ev.iter()
            .filter_map(|e| EventKind::from_u32(e.kind))
            .collect()
    }

    /// Steps until idle (or `max_s`), with the link up; returns the modes in order of appearance.
    fn fly(a: &mut SkimmerAgent, ev: &mut Vec<RobotEvent>, max_s: f64) -> Vec<RobotMode> {
        let mut modes = vec![a.mode()];
        for _ in 0..(max_s / DT) as usize {
            a.update_link(Some(0.0), &mut |e| ev.push(e));
            let s = a.step(&mut |e| ev.push(e));
            let m = RobotMode::try_from(s.mode).expect("a mode this build knows");
            if modes.last() != Some(&m) {
                modes.push(m);
            }
            if m == RobotMode::Idle {
                break;
            }
        }
        modes
    }

    #[test]
    fn for_a_point_astern_it_comes_round_the_short_way_and_to_starboard_when_dead_astern() {
        // heading east at the origin: the side point is 3 m abeam, on the side the point lies
        for (first, side_y) in [
            ([-50.0, 5.0], 3.0),
            ([-50.0, -5.0], -3.0),
            ([-50.0, 0.0], -3.0),
        ] {
            let mut a = agent();
            a.push_side_point(first, 1.0);
            assert_eq!(a.scratch.len(), 1, "{first:?}");
            let p = a.scratch[0];
            assert!(
                p[0].abs() < 1e-12 && (p[1] - side_y).abs() < 1e-12,
                "{first:?}: {p:?}"
            );
        }
        // ahead: none
        let mut a = agent();
        a.push_side_point([50.0, -5.0], 1.0);
        assert!(a.scratch.is_empty());
    }

    #[test]
    fn zigzag_run_modes_waypoints_odometer_and_thrust_work() {
        let mut a = agent();
        let mut ev = Vec::new();
        a.command(&zigzag(), &mut |e| ev.push(e)).unwrap();
        let modes = fly(&mut a, &mut ev, 300.0);
        use RobotMode::*;
        assert_eq!(modes, [Transiting, Sweeping, Returning, Unloading, Idle]);
        let reached: Vec<u32> = ev
            .iter()
            .filter(|e| e.kind == EventKind::WaypointReached as u32)
            .map(|e| e.waypoint)
            .collect();
        assert_eq!(reached, [1, 2, 3, 4, 5]);
        // the path is 14.1 + 30 + 4 + 30 + 10 = 88.1 m; the robot cuts corners (arrival l_min
        // short of each waypoint) and turns wide
        let s = a.step(&mut |e| ev.push(e));
        let fin = ev
            .iter()
            .find(|e| e.kind == EventKind::RunFinished as u32)
            .unwrap();
        assert!(
            (80.0..100.0).contains(&s.distance_m),
            "odometer {} m",
            s.distance_m
        );
        // thrust work: the drag at 2 m/s over ~90 m is some kJ, and it is positive
        assert!(
            s.energy_j > 1e3 && s.energy_j.is_finite(),
            "{} J",
            s.energy_j
        );
        let [x, y] = a.position();
        assert!(x.hypot(y) < 1.0, "back at the mothership: ({x}, {y})");
        assert_eq!(kinds(&ev)[0], EventKind::RunStarted);
        // unloading lasts unload_time_s
        let reach5 = ev.iter().find(|e| e.waypoint == 5).unwrap().sim_time_s;
        assert!((fin.sim_time_s - reach5 - 10.0).abs() < 2.0 * DT);
    }

    #[test]
    fn out_of_the_berth_it_keeps_to_the_dock_s_way_with_robots_about() {
        // the run ends at a berth 15 m west of the mothership; unloaded, the robot goes by the
        // dock's way (east, south, east, north) to its parking spot, with the robot that parked
        // before it on the lane ahead and one parked by the way: shifted for those, a robot ran
        // its lane 10 m over and circled back through the parked ones (50-robot loadtest)
        let mut a = agent();
        let mut ev = Vec::new();
        // a run that comes back from the north, so that the robot lies at the berth heading
        // south with the staging point on its starboard side
        let mut run = zigzag();
        run.set_path(
            &[[0.0, 0.0], [-5.0, 22.0], [-4.0, 22.0], [0.0, 0.0]],
            &[0.0; 4],
        )
        .unwrap();
        a.command(&run, &mut |e| ev.push(e)).unwrap();
        let berth = [-15.0, 0.0];
        let way = [
            berth,
            [-5.0, 0.0],
            [-5.0, -25.0],
            [40.0, -25.0],
            [40.0, 0.0],
        ];
        let mut dock = Box::<Command>::default();
        dock.kind = CommandKind::Dock as u32;
        dock.first_waypoint = 1;
        dock.set_path(&way, &[0.0; 5]).unwrap();
        a.command(&dock, &mut |e| ev.push(e)).unwrap();
        // the robot that parked before it, on the lane ahead, and one parked by the way
        let mut ahead = Neighbour {
            key: 2,
            x: -4.0,
            y: -25.0,
            vx_mps: 2.0,
            ..Neighbour::default()
        };
        let parked_by = Neighbour {
            key: 3,
            x: 10.4,
            y: -1.5,
            theta: std::f64::consts::FRAC_PI_2,
            restricted: true,
            ..Neighbour::default()
        };
        let mut worst_m = 0.0f64;
        let mut parked = false;
        for k in 0..(400.0 / DT) as usize {
            a.update_link(Some(0.0), &mut |e| ev.push(e));
            let parking = matches!(a.task, Task::Park(_));
            if parking && k % 10 == 0 {
                ahead.t_s = a.time_s();
                ahead.x += ahead.vx_mps * 10.0 * DT;
                let mut p = parked_by;
                p.t_s = a.time_s();
                a.set_traffic(&[ahead, p]);
            }
            a.step(&mut |e| ev.push(e));
            if parking {
                let p = a.position();
                let off = way
                    .windows(2)
                    .map(|w| seg_dist_m(p, w[0], w[1]))
                    .fold(f64::INFINITY, f64::min);
                worst_m = worst_m.max(off);
            }
            if parking && matches!(a.task, Task::Idle) {
                parked = true;
                break;
            }
        }
        assert!(parked, "never parked");
        let [x, y] = a.position();
        assert!((x - 40.0).hypot(y) <= PARK_WITHIN_M, "parked at ({x}, {y})");
        // corners cut by the pursuit's look-ahead, nothing like a shift
        assert!(worst_m < 3.0, "{worst_m:.2} m off the dock's way");
    }

    #[test]
    fn called_in_on_its_way_to_a_waiting_point_it_heads_straight_for_the_new_one() {
        // on the way home the dock sends the robot to a waiting point, then, before it is
        // there, calls it in to the staging point: it turns for the staging point. (It went
        // back onto its run's way home first, to the mothership, and ran into the robot
        // leaving the berth: 10-robot mission.)
        let mut a = agent();
        let mut ev = Vec::new();
        let mut run = zigzag();
        run.set_path(
            &[[0.0, 0.0], [60.0, 60.0], [100.0, 60.0], [0.0, 0.0]],
            &[0.0, 0.05, 0.0, 0.0],
        )
        .unwrap();
        a.command(&run, &mut |e| ev.push(e)).unwrap();
        let dock_wait = |point: [f64; 2]| {
            let mut c = Box::<Command>::default();
            c.kind = CommandKind::Dock as u32;
            c.set_path(&[point, point], &[0.0; 2]).unwrap();
            c
        };
        let step = |a: &mut SkimmerAgent, ev: &mut Vec<RobotEvent>| {
            a.update_link(Some(0.0), &mut |e| ev.push(e));
            a.step(&mut |e| ev.push(e));
        };
        while a.mode() != RobotMode::Returning && a.time_s() < 300.0 {
            step(&mut a, &mut ev);
        }
        assert_eq!(a.mode(), RobotMode::Returning);
        // a waiting point south-east, off the way home
        a.command(&dock_wait([220.0, 20.0]), &mut |e| ev.push(e))
            .unwrap();
        for _ in 0..(40.0 / DT) as usize {
            step(&mut a, &mut ev);
        }
        let staging = [-35.0, 0.0];
        a.command(&dock_wait(staging), &mut |e| ev.push(e)).unwrap();
        let from = a.position();
        let lane_end = [100.0, 60.0];
        let mut back_m = f64::INFINITY;
        while a.mode() != RobotMode::Waiting && a.time_s() < 500.0 {
            step(&mut a, &mut ev);
            let [x, y] = a.position();
            back_m = back_m.min((x - lane_end[0]).hypot(y - lane_end[1]));
        }
        assert_eq!(a.mode(), RobotMode::Waiting, "never got there");
        let [x, y] = a.position();
        assert!(
            (x - staging[0]).hypot(y - staging[1]) < 2.0,
            "waits at ({x}, {y})"
        );
        // from where it was called, not back by where its way home began (its straight way
        // passes 30 m from there)
        let line_m = seg_dist_m(lane_end, from, staging);
        assert!(
            back_m > line_m - 10.0,
            "from {from:?}: {back_m:.1} m from the lane's end (the straight way {line_m:.1} m)"
        );
    }

    #[test]
    fn an_idle_robot_keeps_station_in_a_current_and_a_wind() {
        // set at its spot heading north, across the current: it turns into it and stays
        let mut a = SkimmerAgent::new(
            0,
            AgentParams::default(),
            RobotParams::default(),
            [10.0, 0.0, std::f64::consts::FRAC_PI_2],
        );
        a.set_environment(current_and_wind(), 1);
        let mut worst_m: f64 = 0.0;
        for _ in 0..(600.0 / DT) as usize {
            a.update_link(Some(0.0), &mut |_| {});
            a.step(&mut |_| {});
            let [x, y] = a.position();
            worst_m = worst_m.max((x - 10.0).hypot(y));
        }
        eprintln!("alone: at most {worst_m:.2} m off its station");
        // 7.6 m when the pure pursuit brought it back, circling for a point behind it
        assert!(worst_m < 2.0, "drifted {worst_m:.1} m off its station");
    }

    /// The sea of README's traffic runs in a current: 0.3 m/s towards 060°, 6 m/s from 200°.
    fn current_and_wind() -> crate::vessel::Environment {
        crate::vessel::Environment {
            current: skimmer_proto::sea::Current {
                speed_mps: 0.3,
                to_deg: 60.0,
                ..Default::default()
            },
            wind: skimmer_proto::sea::Wind {
                speed_mps: 6.0,
                from_deg: 200.0,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn idle_robots_abreast_keep_their_stations_and_their_distance_in_a_current_and_a_wind() {
        use skimmer_proto::traffic::{HullPose, hull_distance_m};
        // parked as the fleet parks them, abreast 10 m apart, but heading three ways across
        // the current; told of each other at 20 Hz as the mothership relays them (234.9 m off
        // when the pure pursuit brought them back; 1.47 m now, hulls 2.63 m apart)
        let spots = [[10.0, 0.0], [20.0, 0.0], [30.0, 0.0]];
        let headings_deg: [f64; 3] = [90.0, 30.0, 150.0];
        let mut fleet: Vec<SkimmerAgent> = spots
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut a = SkimmerAgent::new(
                    i as u32,
                    AgentParams::default(),
                    RobotParams::default(),
                    [p[0], p[1], headings_deg[i].to_radians()],
                );
                a.set_environment(current_and_wind(), i as u64 + 1);
                a
            })
            .collect();
        let (mut worst_m, mut least_gap_m) = (0.0_f64, f64::INFINITY);
        let hull = |a: &SkimmerAgent| {
            let s = a.robot.state();
            HullPose {
                x: s.x,
                y: s.y,
                theta: s.theta,
            }
        };
        for step in 0..(900.0 / DT) as usize {
            if step % 10 == 0 {
                let all: Vec<Neighbour> = fleet
                    .iter()
                    .enumerate()
                    .map(|(i, a)| a.robot.as_neighbour(i as u32 + 1, true))
                    .collect();
                for (i, a) in fleet.iter_mut().enumerate() {
                    let others: Vec<Neighbour> = all
                        .iter()
                        .filter(|n| n.key != i as u32 + 1)
                        .copied()
                        .collect();
                    a.set_traffic(&others);
                }
            }
            for a in &mut fleet {
                a.update_link(Some(0.0), &mut |_| {});
                a.step(&mut |_| {});
            }
            for (i, a) in fleet.iter().enumerate() {
                let [x, y] = a.position();
                worst_m = worst_m.max((x - spots[i][0]).hypot(y - spots[i][1]));
                for b in &fleet[i + 1..] {
                    least_gap_m = least_gap_m.min(hull_distance_m(&hull(a), &hull(b)));
                }
            }
        }
        eprintln!("worst {worst_m:.2} m off a station, hulls {least_gap_m:.2} m apart at least");
        assert!(worst_m < 2.0, "drifted {worst_m:.1} m off its station");
        assert!(least_gap_m >= 2.0, "hulls came {least_gap_m:.2} m apart");
    }

    #[test]
    fn pause_holds_then_resume_finishes() {
        let mut a = agent();
        let mut ev = Vec::new();
        a.command(&zigzag(), &mut |e| ev.push(e)).unwrap();
        // well into the first lane, at speed
        for _ in 0..(25.0 / DT) as usize {
            a.step(&mut |e| ev.push(e));
        }
        assert_eq!(a.mode(), RobotMode::Sweeping, "{:?} {:?}", a.position(), ev);
        let pause = Command {
            kind: CommandKind::Pause as u32,
            ..Command::default()
        };
        a.command(&pause, &mut |e| ev.push(e)).unwrap();
        let hold = a.position();
        let mut worst: f64 = 0.0;
        for _ in 0..(40.0 / DT) as usize {
            let s = a.step(&mut |e| ev.push(e));
            assert_eq!(s.mode, RobotMode::Paused as u32);
            worst = worst.max((s.x - hold[0]).hypot(s.y - hold[1]));
        }
        eprintln!("paused: at most {worst:.3} m from the hold point");
        assert!(worst < 2.0, "drifted {worst} m from the hold point");
        // a second pause is refused
        assert!(a.command(&pause, &mut |e| ev.push(e)).is_err());
        let resume = Command {
            kind: CommandKind::Resume as u32,
            ..Command::default()
        };
        a.command(&resume, &mut |e| ev.push(e)).unwrap();
        let modes = fly(&mut a, &mut ev, 300.0);
        assert!(
            modes.contains(&RobotMode::Sweeping),
            "the run went on: {modes:?}"
        );
        assert!(kinds(&ev).contains(&EventKind::RunFinished));
        let reached: Vec<u32> = ev
            .iter()
            .filter(|e| e.kind == EventKind::WaypointReached as u32)
            .map(|e| e.waypoint)
            .collect();
        assert_eq!(reached, [1, 2, 3, 4, 5]);
        println!("pause: worst distance from hold point over 60 s: {worst:.3} m");
    }

    #[test]
    fn link_loss_holds_returns_and_resumes() {
        let mut a = agent();
        let mut ev = Vec::new();
        let mut silence = None;
        // no heartbeat yet: never lost
        a.command(&zigzag(), &mut |e| ev.push(e)).unwrap();
        for _ in 0..(20.0 / DT) as usize {
            a.update_link(silence, &mut |e| ev.push(e));
            a.step(&mut |e| ev.push(e));
        }
        assert!(!kinds(&ev).contains(&EventKind::LinkLost));
        // a heartbeat, then silence
        let mut t_lost = None;
        let mut went_home = false;
        let mut hold = [0.0; 2];
        for i in 0..(40.0 / DT) as usize {
            silence = Some(i as f64 * DT);
            a.update_link(silence, &mut |e| ev.push(e));
            if t_lost.is_none() && a.mode() == RobotMode::LinkLost {
                t_lost = silence;
                hold = a.position();
            }
            let s = a.step(&mut |e| ev.push(e));
            if s.mode == RobotMode::Returning as u32 {
                went_home = true;
            }
            if s.mode == RobotMode::LinkLost as u32 {
                assert!((s.x - hold[0]).hypot(s.y - hold[1]) < 2.0);
            }
        }
        let t_lost = t_lost.unwrap();
        assert!((1.5..1.5 + 2.0 * DT).contains(&t_lost), "{t_lost}");
        assert!(went_home, "returning after 1.5 + 30 s of silence");
        a.update_link(Some(0.0), &mut |e| ev.push(e));
        assert!(kinds(&ev).contains(&EventKind::LinkRestored));
        fly(&mut a, &mut ev, 400.0);
        assert!(kinds(&ev).contains(&EventKind::RunFinished));
        let reached: Vec<u32> = ev
            .iter()
            .filter(|e| e.kind == EventKind::WaypointReached as u32)
            .map(|e| e.waypoint)
            .collect();
        assert_eq!(reached, [1, 2, 3, 4, 5]);
    }

    #[test]
    fn invalid_start_runs_are_rejected() {
        let bad: [fn(&mut Command); 6] = [
            |c| c.waypoint_count = 1,
            |c| c.waypoints[2][0] = f64::NAN,
            |c| c.first_waypoint = 6,
            |c| c.l_min_m = 0.0,
            |c| c.l_min_m = 9.0,
            |c| c.v_d_mps = f64::INFINITY,
        ];
        for f in bad {
            let mut a = agent();
            let mut ev = Vec::new();
            let mut c = zigzag();
            f(&mut c);
            assert!(a.command(&c, &mut |e| ev.push(e)).is_err());
            assert_eq!(kinds(&ev), [EventKind::CommandRejected]);
            assert_eq!(ev[0].value, f64::from(CommandKind::StartRun as u32));
            assert_eq!(a.mode(), RobotMode::Idle);
        }
    }

    #[test]
    fn abort_and_return_home() {
        let mut a = agent();
        let mut ev = Vec::new();
        a.command(&zigzag(), &mut |e| ev.push(e)).unwrap();
        for _ in 0..(15.0 / DT) as usize {
            a.step(&mut |e| ev.push(e));
        }
        let home = Command {
            kind: CommandKind::ReturnHome as u32,
            ..Command::default()
        };
        a.command(&home, &mut |e| ev.push(e)).unwrap();
        assert_eq!(a.mode(), RobotMode::Returning);
        let modes = fly(&mut a, &mut ev, 200.0);
        assert_eq!(
            modes,
            [RobotMode::Returning, RobotMode::Unloading, RobotMode::Idle]
        );
        let [x, y] = a.position();
        assert!(x.hypot(y) < 1.0);
        a.command(&zigzag(), &mut |e| ev.push(e)).unwrap();
        for _ in 0..(15.0 / DT) as usize {
            a.step(&mut |e| ev.push(e));
        }
        let abort = Command {
            kind: CommandKind::Abort as u32,
            ..Command::default()
        };
        a.command(&abort, &mut |e| ev.push(e)).unwrap();
        assert_eq!(a.mode(), RobotMode::Idle);
        assert_eq!(*kinds(&ev).last().unwrap(), EventKind::Aborted);
        assert!(a.command(&abort, &mut |e| ev.push(e)).is_err());
    }

    /// Distance from `p` to the nearest of the zigzag's two lanes [m].
    fn off_lanes(p: [f64; 2]) -> f64 {
        let lanes = [([10.0, 10.0], [40.0, 10.0]), ([40.0, 14.0], [10.0, 14.0])];
        lanes
            .iter()
            .map(|&(a, b)| {
                let q = nearest_on_segment(p, a, b);
                (p[0] - q[0]).hypot(p[1] - q[1])
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn a_drifting_run_is_swept_in_the_frame_of_the_trash_and_ends_at_the_mothership() {
        // 0.3 m/s to 60°, and 3 % of a 6 m/s wind from 200°: the lanes drift 0.48 m/s
        let env = skimmer_proto::sea::Environment::from_flags(
            Some((0.3, 60.0)),
            None,
            Some((6.0, 200.0)),
            None,
            1,
            0.03,
        )
        .unwrap();
        let mut a = SkimmerAgent::new(
            0,
            AgentParams::default(),
            RobotParams::fleet(),
            [0.0, 0.0, 0.0],
        );
        a.set_environment(env, 0);
        let mut c = zigzag();
        c.drift_set = 1;
        c.drift_origin_m = [2.0, -1.0];
        let mut ev = Vec::new();
        a.command(&c, &mut |e| ev.push(e)).unwrap();
        let (mut worst, mut sum2, mut n) = (0.0f64, 0.0, 0);
        let mut last = RobotState::default();
        for _ in 0..(300.0 / DT) as usize {
            a.update_link(Some(0.0), &mut |e| ev.push(e));
            let s = a.step(&mut |e| ev.push(e));
            let p = [s.x - s.drift_x_m, s.y - s.drift_y_m];
            // mid-lane (away from the turns, which the robot cuts by design)
            if s.mode == RobotMode::Sweeping as u32 && (15.0..35.0).contains(&p[0]) {
                let e = off_lanes(p);
                (worst, sum2, n) = (worst.max(e), sum2 + e * e, n + 1);
            }
            last = s;
            if s.mode == RobotMode::Idle as u32 {
                break;
            }
        }
        // without the frame it would sweep where the lanes were planned, metres off; in it, the
        // turns' transients are what is left: 0.14 m at worst, 0.08 m RMS (still water: 0.10 m
        // and 0.05 m on the same short lanes; with the speed held over ground instead of
        // through the frame, 0.38 m and 0.16 m: the U-turn taken at 1.7 m/s through the frame
        // one way and 2.3 the other)
        let rms = (sum2 / f64::from(n)).sqrt();
        assert!(n > 1000, "{n} states mid-lane");
        assert!(
            worst < 0.2 && rms < 0.1,
            "{worst} m at worst, {rms} m RMS off the lanes"
        );
        assert!(
            kinds(&ev).contains(&EventKind::RunFinished),
            "{:?}",
            kinds(&ev)
        );
        // the mothership does not drift: the robot ends there, over ground
        let [x, y] = a.position();
        assert!(x.hypot(y) < 1.5, "back at the mothership: ({x}, {y})");
        // the frame drifted from its origin at the trash's velocity for the run's time
        let v = env.drift_velocity(0.0);
        let t = last.sim_time_s;
        let want = [2.0 + v[0] * t, -1.0 + v[1] * t];
        let got = [last.drift_x_m, last.drift_y_m];
        assert!(
            (got[0] - want[0]).hypot(got[1] - want[1]) < 0.05,
            "{got:?} against {want:?}"
        );
        // and the robot's own estimate of the current is the current
        let c = [last.current_est_x_mps, last.current_est_y_mps];
        let cv = env.current.velocity(0.0);
        assert!(
            (c[0] - cv[0]).hypot(c[1] - cv[1]) < 0.05,
            "{c:?} against {cv:?}"
        );
    }

    #[test]
    fn in_a_current_that_varies_in_space_the_lanes_drift_with_the_water_at_the_drifter() {
        use skimmer_proto::sea::CurrentGrid;
        // 0.3 m/s east in the south, 0.1 m/s in the north (nodes 100 m apart), 0.2 m/s north
        // everywhere; no uniform current, no wind
        let grid = CurrentGrid {
            origin_m: [-100.0, -100.0],
            cell_m: 100.0,
            nx: 3,
            ny: 3,
            east_mps: vec![0.3, 0.3, 0.3, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1],
            north_mps: vec![0.2; 9],
        };
        grid.validate().unwrap();
        let mut a = SkimmerAgent::new(
            0,
            AgentParams::default(),
            RobotParams::fleet(),
            [0.0, 0.0, 0.0],
        );
        a.set_current_grid(Some(std::sync::Arc::new(grid.clone())));
        let mut c = zigzag();
        c.drift_set = 1;
        c.drifter_m = [25.0, 12.0];
        let mut ev = Vec::new();
        a.command(&c, &mut |e| ev.push(e)).unwrap();
        let (mut worst, mut n) = (0.0f64, 0);
        let (mut drifter, mut last) = ([25.0, 12.0], RobotState::default());
        for _ in 0..(300.0 / DT) as usize {
            a.update_link(Some(0.0), &mut |e| ev.push(e));
            let s = a.step(&mut |e| ev.push(e));
            // a drifter of our own, carried by the grid's water (Euler is plenty at 5 ms)
            let v = grid.sample(drifter);
            drifter = [drifter[0] + v[0] * DT, drifter[1] + v[1] * DT];
            let p = [s.x - s.drift_x_m, s.y - s.drift_y_m];
            if s.mode == RobotMode::Sweeping as u32 && (15.0..35.0).contains(&p[0]) {
                worst = worst.max(off_lanes(p));
                n += 1;
            }
            last = s;
            if s.mode == RobotMode::Idle as u32 {
                break;
            }
        }
        assert!(
            kinds(&ev).contains(&EventKind::RunFinished),
            "{:?}",
            kinds(&ev)
        );
        assert!(n > 1000, "{n} states mid-lane");
        assert!(worst < 0.2, "{worst} m off the drifting lanes");
        // the frame went where the water took the drifter
        let frame = [25.0 + last.drift_x_m, 12.0 + last.drift_y_m];
        let gap = (frame[0] - drifter[0]).hypot(frame[1] - drifter[1]);
        assert!(
            gap < 0.05,
            "frame's drifter at {frame:?}, the water's at {drifter:?}"
        );
        assert!(last.drift_y_m > 10.0, "{last:?}");
        // back at the mothership, over ground, and its estimate is the water there
        let [x, y] = a.position();
        assert!(x.hypot(y) < 1.5, "back at the mothership: ({x}, {y})");
        let (want, est) = (
            grid.sample([x, y]),
            [last.current_est_x_mps, last.current_est_y_mps],
        );
        assert!(
            (want[0] - est[0]).hypot(want[1] - est[1]) < 0.05,
            "{est:?} against {want:?}"
        );
    }
}
