//! One robot: guidance → speed control → thrusters → dynamics, one call per control period.
//!
//! [`Robot::step`] allocates nothing and takes no lock; the path is copied in once by
//! [`Robot::set_path`], which reuses the robot's buffer, and the neighbours by
//! [`Robot::set_traffic`] into a fixed array.

use crate::control::{SpeedControlParams, SpeedController};
use crate::guidance::avoid::{
    self, AvoidParams, Avoidance, INTENT_POINTS, MAX_NEIGHBOURS, Neighbour, OwnShip,
};
use crate::guidance::{GuidanceOutput, GuidanceParams, PurePursuit, brake};
use crate::vessel::environment::{Environment, Gusts};
use crate::vessel::{BodyForces, VesselParams, VesselState, integrator::rk4_step_with_trig};
use serde::{Deserialize, Serialize};
use skimmer_proto::traffic::HullPose;

/// The paper's control period: 5 ms (§4.1).
pub const CONTROL_PERIOD_S: f64 = 0.005;

/// Everything a robot runs with; `Default` is the paper's setting.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// hull, hydrodynamics and thrusters (Table 1, eq 9)
    pub vessel: VesselParams,
    /// inner loop (eqs 10–12)
    pub speed_control: SpeedControlParams,
    /// outer loop (eqs 13–23)
    pub guidance: GuidanceParams,
    /// control period and integration step [s]
    pub control_period_s: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            vessel: VesselParams::default(),
            speed_control: SpeedControlParams::default(),
            guidance: GuidanceParams::default(),
            control_period_s: CONTROL_PERIOD_S,
        }
    }
}

impl RobotParams {
    /// The fleet's robots: the paper's setting, steering on the course over ground so that a
    /// current does not push them off their lanes ([`crate::guidance::Law::Course`]).
    pub fn fleet() -> Self {
        let mut p = Self::default();
        p.guidance.law = crate::guidance::Law::Course;
        p
    }

    /// Checks every parameter; errors name the field by its path.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        self.vessel.validate("vessel")?;
        self.speed_control.validate("speed_control")?;
        self.guidance.validate("guidance")?;
        crate::config::finite_positive("", "control_period_s", self.control_period_s)
    }
}

/// What a robot is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// no path: speed references are zero
    Idle,
    /// following W_{k−1} → W_k
    Tracking,
    /// arrived at the last waypoint: speed references are zero
    Finished,
    /// keeping station at a point by its own controller ([`Robot::set_station`]), not the pure
    /// pursuit
    Station,
}

/// One control step's record: the state at the start of the step and what was commanded over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// time at the start of the step [s]
    pub t_s: f64,
    /// state at the start of the step
    pub state: VesselState,
    /// the guidance's references (zero when not tracking)
    pub guidance: GuidanceOutput,
    /// left thruster input [%]
    pub u_left_pct: f64,
    /// right thruster input [%]
    pub u_right_pct: f64,
    /// index k of the target W_k after this step's arrival check (W_0 is the start)
    pub target: usize,
    /// W_k reached in this step (eq 23), if any
    pub arrived: Option<usize>,
    /// mode after the step
    pub mode: Mode,
    /// velocity over ground at the start of the step [m/s, east and north]
    pub ground_velocity: [f64; 2],
}

/// The course law's least speed reference, in multiples of the estimated current's speed (at
/// most v_d). The velocity profile slows to v_d·l_min/l_max near a waypoint; slower than about
/// three times the current, the crab angle has to change faster than the yaw loop turns the
/// hull, and the water sets the boat off the lane (`experiment current`: 0.09 m RMS in 0.5 m/s
/// across at 1.5×, 0.053 m at 2.5×, 0.034 m at 3×). The price: turns taken faster in a current.
pub const CURRENT_SPEED_FLOOR: f64 = 3.0;

/// Time constant of the robot's estimate of the current [s] (10 s left 0.15 m RMS of cross-track
/// in `experiment current` after a standing start, 2 s 0.09 m: a simulated GNSS is exact; a real
/// one's 5 cm/s of velocity noise would want more).
pub const CURRENT_ESTIMATE_TAU_S: f64 = 2.0;

/// Station keeping ([`Robot::set_station`]): the yaw-rate reference per radian of heading error
/// [1/s], and its bound [rad/s] (as the brake's turn on the spot).
const STATION_YAW_GAIN_PER_S: f64 = 0.8;
const STATION_YAW_RATE_RAD_S: f64 = 0.3;
/// Station keeping's speed reference per metre of the point ahead [1/s], and the most it backs
/// off at [m/s].
const STATION_SPEED_GAIN_PER_S: f64 = 0.5;
const STATION_ASTERN_MPS: f64 = 0.2;
/// A point farther off the bow than this is turned to on the spot first [rad] (60°, as a
/// skid-steer rover's pivot turn: ArduPilot Rover's `WP_PIVOT_ANGLE`).
const STATION_PIVOT_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// Below this estimated current the robot keeps its heading at its station [m/s].
const STATION_STILL_WATER_MPS: f64 = 0.05;

/// Where a robot keeps station, and how ([`Robot::set_station`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Station {
    point: [f64; 2],
    /// set off farther than this, it heads back for the point [m]
    radius_m: f64,
    /// its speed back [m/s]
    speed_mps: f64,
    /// heading back (until within half the radius)
    returning: bool,
}

/// A skimmer robot: its vessel state and its two control loops.
#[derive(Debug, Clone)]
pub struct Robot {
    params: RobotParams,
    state: VesselState,
    speed: SpeedController,
    guidance: PurePursuit,
    /// W_0 (where the path was set) followed by the waypoints
    path: Vec<[f64; 2]>,
    target: usize,
    mode: Mode,
    t_s: f64,
    env: Environment,
    /// the unit vector the current flows along (kept: one `sin_cos` per sea state)
    current_to: [f64; 2],
    gusts: Gusts,
    /// the current as the robot estimates it from its own motion: ground velocity (GNSS) less
    /// velocity through the water (a speed log), low-passed [m/s, east and north]
    current_estimate: [f64; 2],
    /// the last step's speed reference [m/s]
    last_v_ref_mps: f64,
    /// how far the frame of floating trash has drifted since it was set [m, east and north]
    drift: [f64; 2],
    /// the leeway's part of the trash's drift: leeway × the mean wind (kept per sea state)
    /// [m/s]
    drift_wind: [f64; 2],
    /// a current that varies in space, added to the uniform one
    grid: Option<std::sync::Arc<skimmer_proto::sea::CurrentGrid>>,
    /// where the trash's drifter was released, in the trash's frame [m]: with a grid, the frame
    /// drifts with the water at the drifter (now at `drifter + drift` over ground)
    drifter: [f64; 2],
    /// path points `0..drifting` are in the trash's frame (at `point + drift` over ground), the
    /// rest over ground ([`Robot::set_drifting_path`])
    drifting: usize,
    /// the robots nearby, `traffic[..traffic_len]` ([`Robot::set_traffic`])
    traffic: [Neighbour; MAX_NEIGHBOURS],
    traffic_len: usize,
    /// the yaw rate it turned on the spot at last step, stopped by the brake beside a hull
    /// (0: it was not) [rad/s]
    stall_turn_rad_s: f64,
    /// and the gap its swing may close to meanwhile ([`brake::stall_floor_m`]) [m]
    stall_floor_m: f64,
    /// sim time of the brake's last debug line for a hull inside the safety distance [s]
    brake_logged_s: f64,
    /// whether this robot is restricted in its ability to manoeuvre (others keep clear)
    restricted: bool,
    /// the avoidance only slows it, never shifts its path ([`Robot::set_keep_track`])
    keep_track: bool,
    avoid: Avoidance,
    /// the station it keeps in [`Mode::Station`]
    station: Station,
}

impl Robot {
    /// A robot at rest in `state`, idle. `params` must have passed [`RobotParams::validate`].
    pub fn new(params: RobotParams, state: VesselState) -> Self {
        Self {
            params,
            state,
            speed: SpeedController::new(params.speed_control, params.vessel.shaft_distance_m),
            guidance: PurePursuit::new(params.guidance),
            path: Vec::with_capacity(64),
            target: 0,
            mode: Mode::Idle,
            t_s: 0.0,
            env: Environment::default(),
            current_to: [0.0; 2],
            gusts: Gusts::new(&Default::default(), 0, params.control_period_s),
            current_estimate: [0.0; 2],
            last_v_ref_mps: 0.0,
            drift: [0.0; 2],
            drift_wind: [0.0; 2],
            grid: None,
            drifter: [0.0; 2],
            drifting: 0,
            traffic: [Neighbour::default(); MAX_NEIGHBOURS],
            traffic_len: 0,
            stall_turn_rad_s: 0.0,
            stall_floor_m: 0.0,
            brake_logged_s: f64::NEG_INFINITY,
            restricted: false,
            keep_track: false,
            avoid: Avoidance::new(AvoidParams::default()),
            station: Station::default(),
        }
    }

    /// Puts the robot (index `index` in its fleet, for its own gusts) in sea state `env` from
    /// the next step on. `env` must have passed [`Environment::validate`].
    pub fn set_environment(&mut self, env: Environment, index: u64) {
        // the gusts start again from their seed: the same sea state gives the same run
        self.gusts = Gusts::new(&env.wind, index, self.params.control_period_s);
        self.current_to = env.current.direction();
        let w = env.wind.mean_velocity();
        self.drift_wind = [env.leeway * w[0], env.leeway * w[1]];
        self.env = env;
    }

    /// Sets how far the trash's frame has drifted [m] (it drifts on with the sea from here).
    pub fn set_drift(&mut self, drift_m: [f64; 2]) {
        self.drift = drift_m;
    }

    /// Adds a current that varies in space to the uniform one (`None`: none; checked by
    /// [`skimmer_proto::sea::CurrentGrid::validate`]).
    pub fn set_current_grid(
        &mut self,
        grid: Option<std::sync::Arc<skimmer_proto::sea::CurrentGrid>>,
    ) {
        self.grid = grid;
    }

    /// Sets where the trash's drifter was released, in the trash's frame [m] (the point whose
    /// water the frame drifts with, when the current varies in space).
    pub fn set_drifter(&mut self, drifter_m: [f64; 2]) {
        self.drifter = drifter_m;
    }

    /// Point `p` over ground, in the trash's frame [m].
    #[inline]
    pub fn in_frame(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] - self.drift[0], p[1] - self.drift[1]]
    }

    /// Point `p` of the trash's frame, over ground [m].
    #[inline]
    pub fn over_ground(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] + self.drift[0], p[1] + self.drift[1]]
    }

    /// Whether the sea is still: no current (uniform or from a grid) and no wind.
    pub fn in_still_water(&self) -> bool {
        self.env.current.is_still() && self.env.wind.is_calm() && self.grid.is_none()
    }

    /// How far the trash's frame has drifted [m, east and north].
    pub fn drift(&self) -> [f64; 2] {
        self.drift
    }

    /// The current as the robot estimates it from its own motion [m/s, east and north].
    pub fn current_estimate(&self) -> [f64; 2] {
        self.current_estimate
    }

    /// Follow `waypoints` from the current position (which becomes W_0). An empty list idles.
    pub fn set_path(&mut self, waypoints: &[[f64; 2]]) {
        self.set_drifting_path(waypoints, 0);
    }

    /// Follow `waypoints` from the current position (which becomes W_0), the first `drifting`
    /// of them in the frame of the floating trash (they drift with it: pure pursuit on points
    /// that move with the water, so a drifting patch is swept as if it were still), the rest
    /// over ground (the mothership). An empty list idles.
    pub fn set_drifting_path(&mut self, waypoints: &[[f64; 2]], drifting: usize) {
        self.path.clear();
        self.drifting = if drifting > 0 {
            self.path.push(self.in_frame([self.state.x, self.state.y]));
            drifting.min(waypoints.len()) + 1
        } else {
            self.path.push([self.state.x, self.state.y]);
            0
        };
        self.path.extend_from_slice(waypoints);
        self.target = 1;
        self.mode = if waypoints.is_empty() {
            Mode::Idle
        } else {
            Mode::Tracking
        };
    }

    /// Keep station at `point` (over ground) from the next step on, by a controller of its own
    /// rather than the pure pursuit, after ArduPilot Rover's loiter for boats: inside `radius_m`
    /// it faces into the estimated current and holds its speed over ground at what brings it
    /// back along its axis (in still water, at rest, its heading kept); set off farther, it
    /// turns to the point (on the spot when the point is more than 60° off its bow) and comes
    /// back at up to `speed_mps`, until within half the radius. Others' hulls are kept clear of
    /// by the brake alone (no path to shift). Why: a drift-and-return by the pure pursuit in a
    /// current left the robot broadside, set off sideways, then circling for a point behind it:
    /// three idle robots 10 m apart in 0.3 m/s and a 6 m/s wind strayed 234.9 m
    /// (`agent` test `idle_robots_abreast_keep_their_stations_and_their_distance_in_a_current_and_a_wind`).
    pub fn set_station(&mut self, point: [f64; 2], radius_m: f64, speed_mps: f64) {
        let returning = self.mode == Mode::Station && self.station.returning;
        // no path (as `set_path(&[])`), then its own mode
        self.set_path(&[]);
        self.mode = Mode::Station;
        self.station = Station {
            point,
            radius_m,
            speed_mps,
            returning,
        };
    }

    /// The point it keeps station at, in [`Mode::Station`].
    pub fn station(&self) -> Option<[f64; 2]> {
        (self.mode == Mode::Station).then_some(self.station.point)
    }

    /// The station keeping's references ([`Robot::set_station`]) at `pose`.
    fn station_guidance(
        &mut self,
        pose: (f64, f64, f64),
        (sin, cos): (f64, f64),
    ) -> GuidanceOutput {
        let st = &mut self.station;
        let (dx, dy) = (st.point[0] - pose.0, st.point[1] - pose.1);
        let d2 = dx * dx + dy * dy;
        if d2 > st.radius_m * st.radius_m {
            st.returning = true;
        } else if d2 < 0.25 * st.radius_m * st.radius_m {
            st.returning = false;
        }
        // the way it is to face: to the point, or into the current; none in still water
        let c = self.current_estimate;
        let still = c[0] * c[0] + c[1] * c[1] <= STATION_STILL_WATER_MPS * STATION_STILL_WATER_MPS;
        let error = match (st.returning, still) {
            (true, _) => avoid::bearing([cos, sin], [dx, dy]),
            (false, false) => avoid::bearing([cos, sin], [-c[0], -c[1]]),
            (false, true) => 0.0,
        };
        let omega =
            (STATION_YAW_GAIN_PER_S * error).clamp(-STATION_YAW_RATE_RAD_S, STATION_YAW_RATE_RAD_S);
        let ahead_m = cos * dx + sin * dy;
        let v = if st.returning && error.abs() > STATION_PIVOT_RAD {
            0.0
        } else {
            (STATION_SPEED_GAIN_PER_S * ahead_m).clamp(-STATION_ASTERN_MPS, st.speed_mps)
        };
        GuidanceOutput {
            l_d_m: 0.0,
            v_ref_mps: v,
            omega_ref_rad_s: omega,
            lookahead: st.point,
            on_path: true,
            arrived: false,
        }
    }

    /// Makes room for paths of up to `waypoints` waypoints, so that later [`Robot::set_path`]
    /// calls of that length do not allocate (the worker re-plans inside its control step).
    pub fn reserve_path(&mut self, waypoints: usize) {
        self.path
            .reserve((waypoints + 1).saturating_sub(self.path.len()));
    }

    /// The robots nearby, to keep clear of from the next step on: the [`MAX_NEIGHBOURS`]
    /// nearest of those with finite numbers, copied (allocates nothing). `t_s` on this robot's
    /// clock; this robot itself must not be among them.
    pub fn set_traffic(&mut self, neighbours: &[Neighbour]) {
        let here = [self.state.x, self.state.y];
        let d2 = |n: &Neighbour| (n.x - here[0]).powi(2) + (n.y - here[1]).powi(2);
        self.traffic_len = 0;
        for n in neighbours.iter().filter(|n| n.is_finite()) {
            // insertion into the nearest so far, ties in the order given
            let mut i = self.traffic_len;
            while i > 0 && d2(&self.traffic[i - 1]) > d2(n) {
                if i < MAX_NEIGHBOURS {
                    self.traffic[i] = self.traffic[i - 1];
                }
                i -= 1;
            }
            if i < MAX_NEIGHBOURS {
                self.traffic[i] = *n;
                self.traffic_len = (self.traffic_len + 1).min(MAX_NEIGHBOURS);
            }
        }
    }

    /// No robots nearby (a manoeuvre under way is ramped out).
    pub fn clear_traffic(&mut self) {
        self.traffic_len = 0;
    }

    /// Whether this robot is restricted in its ability to manoeuvre (sweeping, unloading,
    /// holding station): it then stands on for robots that are not.
    pub fn set_restricted(&mut self, restricted: bool) {
        self.restricted = restricted;
    }

    /// Whether the avoidance must keep the robot on its path (slowing down only): set while it
    /// sweeps a lane, where a shift would leave a strip unswept.
    pub fn set_keep_track(&mut self, keep_track: bool) {
        self.keep_track = keep_track;
    }

    /// Changes the collision-avoidance parameters (must have passed
    /// [`AvoidParams::validate`]); an encounter under way starts again.
    pub fn set_avoidance(&mut self, params: AvoidParams) {
        self.avoid = Avoidance::new(params);
    }

    /// The collision avoidance: its encounters and what it applies.
    pub fn avoidance(&self) -> &Avoidance {
        &self.avoid
    }

    /// Changes the guidance parameters (e.g. the cruise speed) from the next step on.
    pub fn set_guidance(&mut self, params: GuidanceParams) {
        self.params.guidance = params;
        self.guidance = PurePursuit::new(params);
    }

    /// Advances one control period.
    #[inline]
    pub fn step(&mut self) -> StepRecord {
        let dt = self.params.control_period_s;
        let s = self.state;
        let pose = (s.x, s.y, s.theta);
        // one sin_cos for the guidance and the integrator's first stage
        let trig = s.theta.sin_cos();
        let (sin, cos) = trig;
        // the water's velocity now, and over the step (for the kinematics; the same unless tidal);
        // and, where the current varies in space, that at the trash's drifter
        let still = self.env.current.is_still() && self.grid.is_none();
        let (v_c, v_c_mid, mut frame_water, mut frame_water_mid) = if still {
            ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2])
        } else {
            let (c, d) = (&self.env.current, self.current_to);
            let (now, mid) = (c.speed(self.t_s), c.speed(self.t_s + 0.5 * dt));
            let (mut v, mut m) = ([now * d[0], now * d[1]], [mid * d[0], mid * d[1]]);
            let (mut fv, mut fm) = (v, m);
            if let Some(g) = &self.grid {
                let here = g.sample([s.x, s.y]);
                let p = [
                    self.drifter[0] + self.drift[0],
                    self.drifter[1] + self.drift[1],
                ];
                let there = g.sample(p);
                for k in 0..2 {
                    (v[k], m[k]) = (v[k] + here[k], m[k] + here[k]);
                    (fv[k], fm[k]) = (fv[k] + there[k], fm[k] + there[k]);
                }
            }
            (v, m, fv, fm)
        };
        // through the water (a speed log) and over ground (GNSS; what the speed loop and the
        // guidance use)
        let through = [s.v_x * cos - s.v_y * sin, s.v_x * sin + s.v_y * cos];
        let v_ground = [through[0] + v_c[0], through[1] + v_c[1]];
        let surge_og = if still {
            s.v_x
        } else {
            s.v_x + cos * v_c[0] + sin * v_c[1]
        };
        // the estimate: ground velocity less velocity through the water; in still water that
        // is exactly zero, and so is the estimate, without the arithmetic
        if !still || self.current_estimate != [0.0; 2] {
            let k = dt / CURRENT_ESTIMATE_TAU_S;
            for ((e, g), w) in self.current_estimate.iter_mut().zip(v_ground).zip(through) {
                *e += k * (g - w - *e);
            }
        }
        // the trash's frame moves at the current plus the wind's leeway
        for k in 0..2 {
            frame_water[k] += self.drift_wind[k];
            frame_water_mid[k] += self.drift_wind[k];
        }
        let v_frame = frame_water;
        let mut arrived = None;
        let mut g = GuidanceOutput::default();
        if self.mode == Mode::Tracking {
            g = self.guide(pose, trig, v_frame, surge_og, s.v_y);
            if g.arrived {
                arrived = Some(self.target);
                if self.target + 1 < self.path.len() {
                    self.target += 1;
                    g = self.guide(pose, trig, v_frame, surge_og, s.v_y);
                } else {
                    self.mode = Mode::Finished;
                    g = GuidanceOutput {
                        arrived: true,
                        ..GuidanceOutput::default()
                    };
                }
            }
        }
        if self.mode == Mode::Station {
            g = self.station_guidance(pose, trig);
            if self.traffic_len > 0 {
                g = self.brake(g, pose, v_ground, s.omega);
            }
        }
        if self.mode == Mode::Tracking {
            if self.traffic_len > 0 || self.avoid.is_active() {
                g = self.keep_clear(g, pose, trig, v_ground, s.omega);
            }
        } else if self.avoid.is_active() {
            // no path to keep clear of others on
            self.avoid.reset();
        }
        self.last_v_ref_mps = g.v_ref_mps;
        let surge = if self.mode == Mode::Tracking && self.target < self.drifting {
            surge_og - (cos * v_frame[0] + sin * v_frame[1])
        } else {
            surge_og
        };
        let (u_l, u_r) = self
            .speed
            .step(g.v_ref_mps, g.omega_ref_rad_s, surge, s.omega, dt);
        let vessel = &self.params.vessel;
        let th = &vessel.thruster;
        let mut forces =
            BodyForces::from_thrusts(th.thrust_n(u_l), th.thrust_n(u_r), vessel.shaft_distance_m);
        if !self.env.wind.is_calm() {
            // the wind relative to the moving hull, held over the step as the thrust is
            let w = self.gusts.step();
            let a = [w[0] - v_ground[0], w[1] - v_ground[1]];
            let (a_x, a_y) = (cos * a[0] + sin * a[1], -sin * a[0] + cos * a[1]);
            let (x, y, n) = vessel.windage.force(vessel.length_m, a_x, a_y);
            forces.surge_n += x;
            forces.sway_n += y;
            forces.yaw_nm += n;
        }
        self.state = rk4_step_with_trig(vessel, &s, &forces, dt, trig);
        if !still {
            // the water carries the vessel (the relative-velocity form's kinematics)
            self.state.x += v_c_mid[0] * dt;
            self.state.y += v_c_mid[1] * dt;
        }
        if !still || self.drift_wind != [0.0; 2] {
            // and the floating trash with its leeway
            self.drift[0] += frame_water_mid[0] * dt;
            self.drift[1] += frame_water_mid[1] * dt;
        }
        let record = StepRecord {
            t_s: self.t_s,
            state: s,
            guidance: g,
            u_left_pct: u_l,
            u_right_pct: u_r,
            target: self.target,
            arrived,
            mode: self.mode,
            ground_velocity: v_ground,
        };
        self.t_s += dt;
        record
    }

    /// The collision avoidance's step: it judges the traffic against the path and slows the
    /// guidance `g` down; the shift of the path it chooses acts in [`Robot::guide`] from the
    /// next step on. Then the brake caps what is left of the speed and the swing towards any
    /// hull near enough to matter.
    fn keep_clear(
        &mut self,
        mut g: GuidanceOutput,
        pose: (f64, f64, f64),
        (sin, cos): (f64, f64),
        v_ground: [f64; 2],
        omega_rad_s: f64,
    ) -> GuidanceOutput {
        let (a, b) = self.segment_over_ground();
        let position = [pose.0, pose.1];
        let (path_point, path_dir) = avoid::abreast(position, a, b, [cos, sin]);
        let own = OwnShip {
            t_s: self.t_s,
            position,
            path_point,
            path_dir,
            lookahead_m: g.l_d_m,
            speed_mps: self.params.guidance.v_d_mps,
            restricted: self.restricted,
            keep_track: self.keep_track,
        };
        let dt = self.params.control_period_s;
        let traffic = &self.traffic[..self.traffic_len];
        self.avoid.update(&own, traffic, dt);
        let k = self.avoid.speed_factor();
        g.v_ref_mps *= k;
        g.omega_ref_rad_s *= k;
        if self.traffic_len > 0 {
            g = self.brake(g, pose, v_ground, omega_rad_s);
        }
        g
    }

    /// The brake's step ([`brake`]): caps the speed and the swing of `g` towards any hull near
    /// enough to matter, backs off or turns on the spot when stopped inside its floor.
    fn brake(
        &mut self,
        mut g: GuidanceOutput,
        pose: (f64, f64, f64),
        v_ground: [f64; 2],
        omega_rad_s: f64,
    ) -> GuidanceOutput {
        let traffic = &self.traffic[..self.traffic_len];
        let motion = brake::Motion {
            t_s: self.t_s,
            pose: HullPose {
                x: pose.0,
                y: pose.1,
                theta: pose.2,
            },
            v_ref_mps: g.v_ref_mps,
            omega_ref_rad_s: g.omega_ref_rad_s,
            v_ground,
            current_mps: self.current_estimate,
            omega_rad_s,
            swing_floor_m: brake::swing_floor_m(self.avoid.params()),
        };
        let caps = brake::caps(self.avoid.params(), &motion, traffic);
        g.v_ref_mps = if caps.astern_mps > 0.0 {
            -caps.astern_mps
        } else {
            g.v_ref_mps * caps.speed
        };
        let p = self.avoid.params();
        if self.stall_turn_rad_s == 0.0 {
            self.stall_floor_m = brake::stall_floor_m(p, &caps);
        }
        let last = (self.stall_turn_rad_s, self.stall_floor_m);
        let stalled = brake::stalled(p, &motion, traffic, &caps, last);
        self.stall_turn_rad_s = stalled.unwrap_or(0.0);
        g.omega_ref_rad_s = stalled.unwrap_or(g.omega_ref_rad_s * caps.yaw_rate);
        // what the brake saw and did with a hull inside the safety distance, at most once a
        // second of sim time: the robot's side of the mothership's "near miss" lines
        if caps.nearest_gap_m < p.safety_distance_m
            && self.t_s - self.brake_logged_s >= 1.0
            && tracing::enabled!(tracing::Level::DEBUG)
        {
            self.brake_logged_s = self.t_s;
            let seen: [(f64, f64, f64, f64, f64, f64); 2] = std::array::from_fn(|i| {
                traffic
                    .get(i)
                    .map_or((f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0), |n| {
                        let at = n.pose_at(self.t_s, p.max_extrapolation_s);
                        (self.t_s - n.t_s, at.x, at.y, at.theta, n.vx_mps, n.vy_mps)
                    })
            });
            tracing::debug!(
                t_s = self.t_s,
                at = ?motion.pose,
                v_ground = ?v_ground,
                omega_rad_s,
                asked = ?(motion.v_ref_mps, motion.omega_ref_rad_s),
                sent = ?(g.v_ref_mps, g.omega_ref_rad_s),
                ?caps,
                stall_turn_rad_s = self.stall_turn_rad_s,
                neighbours = self.traffic_len,
                nearest_two = ?seen,
                "brake inside the safety distance (neighbours: age s, x, y, heading, vx, vy)"
            );
        }
        g
    }

    /// The segment being followed, W_{k−1} → W_k, over ground.
    fn segment_over_ground(&self) -> ([f64; 2], [f64; 2]) {
        let k = self.target;
        let (a, b) = (self.path[k - 1], self.path[k]);
        let ground = |i: usize, p: [f64; 2]| {
            if i < self.drifting {
                self.over_ground(p)
            } else {
                p
            }
        };
        (ground(k - 1, a), ground(k, b))
    }

    /// The guidance towards the target: in the trash's frame when the target drifts (the pose,
    /// the surge speed `surge_og` and the estimated current taken relative to the frame, which
    /// moves at `v_frame`; the speed loop then holds the speed through the frame, so that the
    /// turns between lanes are the same both ways), else over ground.
    #[inline]
    fn guide(
        &self,
        pose: (f64, f64, f64),
        heading_trig: (f64, f64),
        v_frame: [f64; 2],
        surge_og: f64,
        sway_mps: f64,
    ) -> GuidanceOutput {
        let k = self.target;
        let (mut a, b) = (self.path[k - 1], self.path[k]);
        let (mut pose, mut c, mut v_x) = (pose, self.current_estimate, surge_og);
        let (sin, cos) = heading_trig;
        if k < self.drifting {
            let d = self.drift;
            pose = (pose.0 - d[0], pose.1 - d[1], pose.2);
            c = [c[0] - v_frame[0], c[1] - v_frame[1]];
            v_x -= cos * v_frame[0] + sin * v_frame[1];
        } else if k - 1 < self.drifting {
            // from the last drifting point to the first fixed one (the lanes' end to home)
            a = self.over_ground(a);
        }
        let reference = if self.params.guidance.law == crate::guidance::Law::Course {
            // the velocity it will have at the commanded speed (the last step's) with the
            // estimated current across the heading and the sway measured through the water,
            // so that a change of speed or current is steered for before it shows
            let along = c[0] * cos + c[1] * sin;
            let v = self.last_v_ref_mps;
            let predicted = [
                v * cos + (c[0] - along * cos) - sway_mps * sin,
                v * sin + (c[1] - along * sin) + sway_mps * cos,
            ];
            self.guidance.reference_direction(heading_trig, predicted)
        } else {
            heading_trig
        };
        let offset = self.avoid.offset_m();
        // keeping clear of a neighbour: the segment shifted to starboard (port if negative)
        let (a, b) = if offset != 0.0 {
            avoid::shift(a, b, offset)
        } else {
            (a, b)
        };
        let mut g = self.guidance.step_with_trig(pose, reference, v_x, a, b);
        if k < self.drifting {
            // the look-ahead point over ground, as the telemetry shows it
            g.lookahead = self.over_ground(g.lookahead);
        }
        if self.params.guidance.law == crate::guidance::Law::Course
            && g.v_ref_mps > 0.0
            && c != [0.0; 2]
        {
            // the velocity profile slows to v_d·l_min/l_max near a waypoint (0.25 m/s for the
            // fleet): slower than a current, the water would have the boat. Not below
            // CURRENT_SPEED_FLOOR × the estimated current (nor above v_d), the same curvature.
            let floor = (CURRENT_SPEED_FLOOR * (c[0] * c[0] + c[1] * c[1]).sqrt())
                .min(self.params.guidance.v_d_mps);
            if g.v_ref_mps < floor {
                g.omega_ref_rad_s *= floor / g.v_ref_mps;
                g.v_ref_mps = floor;
            }
        }
        g
    }

    /// The current state.
    pub fn state(&self) -> &VesselState {
        &self.state
    }

    /// The parameters.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Index k of the current target W_k (W_0 is where the path was set).
    pub fn target(&self) -> usize {
        self.target
    }

    /// Simulated time [s].
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// This robot as a neighbour of others ([`Robot::set_traffic`]), as the mothership relays it
    /// (`skimmer_server::fleet::traffic`): its pose, its yaw rate, and its velocity over ground as its
    /// surge and sway turned into the world frame plus its estimate of the current.
    pub fn as_neighbour(&self, key: u32, restricted: bool) -> Neighbour {
        let s = &self.state;
        let (sin, cos) = s.theta.sin_cos();
        let c = self.current_estimate;
        Neighbour {
            key,
            t_s: self.t_s,
            x: s.x,
            y: s.y,
            theta: s.theta,
            omega_rad_s: s.omega,
            vx_mps: s.v_x * cos - s.v_y * sin + c[0],
            vy_mps: s.v_x * sin + s.v_y * cos + c[1],
            restricted,
            intent: self.intent(),
        }
    }

    /// Where the robot is headed, over ground: the point it steers for (its target waypoint,
    /// shifted as its avoidance shifts the segment) and the waypoints after it (the last
    /// repeated at the path's end); `None` unless it is tracking a path. Its neighbours predict
    /// it along them.
    pub fn intent(&self) -> Option<[[f64; 2]; INTENT_POINTS]> {
        if self.mode != Mode::Tracking {
            return None;
        }
        let (a, b) = self.segment_over_ground();
        let offset = self.avoid.offset_m();
        let mut points = [b; INTENT_POINTS];
        if offset != 0.0 {
            points[0] = avoid::shift(a, b, offset).1;
        }
        for (i, k) in (self.target + 1..self.path.len())
            .take(INTENT_POINTS - 1)
            .enumerate()
        {
            let p = self.path[k];
            let p = if k < self.drifting {
                self.over_ground(p)
            } else {
                p
            };
            points[i + 1..].fill(p);
        }
        Some(points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// Collects what a `tracing` subscriber writes.
    #[derive(Clone, Default)]
    struct Sink(Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Sink {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_brake_logs_a_hull_inside_the_safety_distance_once_a_second() {
        let sink = Sink::default();
        let writer = sink.clone();
        let subscriber = tracing_subscriber::fmt()
            .with_max_level(tracing::Level::DEBUG)
            .with_ansi(false)
            .with_writer(move || writer.clone())
            .finish();
        let mut r = Robot::new(RobotParams::default(), VesselState::default());
        r.set_path(&[[0.0, 0.0], [60.0, 0.0]]);
        // a hull held still abeam to port, 1.5 m off (the safety distance is 2 m)
        let beside = Neighbour {
            key: 1,
            y: 3.5,
            ..Neighbour::default()
        };
        tracing::subscriber::with_default(subscriber, || {
            for _ in 0..500 {
                r.set_traffic(&[beside]);
                r.step();
            }
        });
        let log = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        let lines = log.matches("brake inside the safety distance").count();
        // 2.5 s of sim time: at its first step, 1 s and 2 s on
        assert_eq!(lines, 3, "{log}");
        assert!(log.contains("neighbours=1"), "{log}");
    }
}
