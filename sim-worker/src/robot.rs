//! One robot: guidance → speed control → thrusters → dynamics, one call per control period.
//!
//! [`Robot::step`] allocates nothing and takes no lock; the path is copied in once by
//! [`Robot::set_path`], which reuses the robot's buffer.

use crate::control::{SpeedControlParams, SpeedController};
use crate::guidance::{GuidanceOutput, GuidanceParams, PurePursuit};
use crate::vessel::{BodyForces, VesselParams, VesselState, integrator::rk4_step_with_trig};
use serde::{Deserialize, Serialize};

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
        }
    }

    /// Follow `waypoints` from the current position (which becomes W_0). An empty list idles.
    pub fn set_path(&mut self, waypoints: &[[f64; 2]]) {
        self.path.clear();
        self.path.push([self.state.x, self.state.y]);
        self.path.extend_from_slice(waypoints);
        self.target = 1;
        self.mode = if waypoints.is_empty() {
            Mode::Idle
        } else {
            Mode::Tracking
        };
    }

    /// Makes room for paths of up to `waypoints` waypoints, so that later [`Robot::set_path`]
    /// calls of that length do not allocate (the worker re-plans inside its control step).
    pub fn reserve_path(&mut self, waypoints: usize) {
        self.path
            .reserve((waypoints + 1).saturating_sub(self.path.len()));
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
        let mut arrived = None;
        let mut g = GuidanceOutput::default();
        if self.mode == Mode::Tracking {
            g = self.guide(pose, trig, s.v_x);
            if g.arrived {
                arrived = Some(self.target);
                if self.target + 1 < self.path.len() {
                    self.target += 1;
                    g = self.guide(pose, trig, s.v_x);
                } else {
                    self.mode = Mode::Finished;
                    g = GuidanceOutput {
                        arrived: true,
                        ..GuidanceOutput::default()
                    };
                }
            }
        }
        let (u_l, u_r) = self
            .speed
            .step(g.v_ref_mps, g.omega_ref_rad_s, s.v_x, s.omega, dt);
        let th = &self.params.vessel.thruster;
        let forces = BodyForces::from_thrusts(
            th.thrust_n(u_l),
            th.thrust_n(u_r),
            self.params.vessel.shaft_distance_m,
        );
        self.state = rk4_step_with_trig(&self.params.vessel, &s, &forces, dt, trig);
        let record = StepRecord {
            t_s: self.t_s,
            state: s,
            guidance: g,
            u_left_pct: u_l,
            u_right_pct: u_r,
            target: self.target,
            arrived,
            mode: self.mode,
        };
        self.t_s += dt;
        record
    }

    #[inline]
    fn guide(&self, pose: (f64, f64, f64), trig: (f64, f64), v_x: f64) -> GuidanceOutput {
        self.guidance.step_with_trig(
            pose,
            trig,
            v_x,
            self.path[self.target - 1],
            self.path[self.target],
        )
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
}
