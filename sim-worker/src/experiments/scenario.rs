//! `sim-worker simulate`: any start pose, waypoints, algorithm and parameters from JSON.

use super::trace::{self, Arrival, Sample};
use crate::ConfigError;
use crate::control::SpeedControlParams;
use crate::guidance::{Algorithm, GuidanceParams, Law};
use crate::robot::{Robot, RobotParams};
use crate::vessel::{Environment, VesselParams, VesselState};
use serde::{Deserialize, Serialize};

/// Longest simulation a scenario may ask for [s]: one hour is 720 000 samples of output.
pub const MAX_DURATION_S: f64 = 3600.0;

/// A start pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
}

/// The scenario file. Field names are short, as in the paper; units: metres, seconds, m/s, rad.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// start pose (default the origin, heading east)
    #[serde(default)]
    pub start: Start,
    /// W_1 … W_n [m]; at least one
    pub waypoints: Vec<[f64; 2]>,
    /// "improved" (default) or "original"
    #[serde(default)]
    pub algorithm: Algorithm,
    /// cruise speed [m/s] (default 2.0)
    pub v_d: Option<f64>,
    /// minimum look-ahead [m] (default 1.5)
    pub l_min: Option<f64>,
    /// maximum look-ahead [m] (default 8.0)
    pub l_max: Option<f64>,
    /// margin before W_k [m] (default 0)
    pub epsilon: Option<f64>,
    /// fixed look-ahead of the original algorithm [m] (default 1.5)
    pub l_d: Option<f64>,
    /// simulated time limit [s] (default 120)
    pub duration_s: Option<f64>,
    /// stop at the last waypoint instead of running to `duration_s` (default true)
    pub stop_at_finish: Option<bool>,
    /// vessel overrides (Table 1 for what is absent)
    #[serde(default)]
    pub vessel: VesselParams,
    /// speed-controller overrides
    #[serde(default)]
    pub speed_control: SpeedControlParams,
    /// control period [s] (default 0.005)
    pub control_period_s: Option<f64>,
    /// what the pursuit steers: "paper" (default: the heading) or "course" (over ground)
    #[serde(default)]
    pub guidance: Law,
    /// the sea state: `{"current": {"speed_mps", "to_deg"}, "wind": {"speed_mps", "from_deg"}}`
    /// (and optionally the tide and the gusts; default still water, no wind)
    #[serde(default)]
    pub environment: Environment,
}

/// The effective configuration a scenario ran with: every parameter, defaults included.
#[derive(Debug, Clone, Serialize)]
pub struct EffectiveConfig {
    /// start pose
    pub start: Start,
    /// W_1 … W_n [m]
    pub waypoints: Vec<[f64; 2]>,
    /// simulated time limit [s]
    pub duration_s: f64,
    /// whether the run stops at the last waypoint
    pub stop_at_finish: bool,
    /// vessel, controllers, guidance and control period
    pub robot: RobotParams,
    /// the sea state
    pub environment: Environment,
}

/// The output of `simulate --json`.
#[derive(Debug, Clone, Serialize)]
pub struct Output {
    /// what ran
    pub config: EffectiveConfig,
    /// every control step
    pub samples: Vec<Sample>,
    /// waypoint arrivals
    pub arrivals: Vec<Arrival>,
    /// whether the last waypoint was reached
    pub finished: bool,
}

impl Scenario {
    /// Parses a scenario; errors name the offending field by its JSON path.
    pub fn from_json(text: &str) -> Result<Self, ConfigError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            // serde_json appends "at line L column C"; keep it, it helps in a long file
            let mut message = inner.to_string();
            if message.starts_with("expected value") {
                message.push_str(" (JSON numbers are finite: no NaN or Infinity)");
            }
            ConfigError::Parse {
                what: if path == "." { "scenario".into() } else { path },
                message,
            }
        })
    }

    /// Resolves defaults and checks every value.
    pub fn resolve(&self) -> Result<EffectiveConfig, ConfigError> {
        use crate::config::finite;
        finite("start", "x", self.start.x)?;
        finite("start", "y", self.start.y)?;
        finite("start", "theta", self.start.theta)?;
        if self.waypoints.is_empty() {
            return Err(ConfigError::invalid(
                "",
                "waypoints",
                "needs at least one waypoint",
            ));
        }
        for (i, w) in self.waypoints.iter().enumerate() {
            finite("", &format!("waypoints[{i}][0]"), w[0])?;
            finite("", &format!("waypoints[{i}][1]"), w[1])?;
        }
        let d = GuidanceParams::default();
        let guidance = GuidanceParams {
            algorithm: self.algorithm,
            v_d_mps: self.v_d.unwrap_or(d.v_d_mps),
            l_min_m: self.l_min.unwrap_or(d.l_min_m),
            l_max_m: self.l_max.unwrap_or(d.l_max_m),
            epsilon_m: self.epsilon.unwrap_or(d.epsilon_m),
            l_d_m: self.l_d.unwrap_or(d.l_d_m),
            law: self.guidance,
        };
        // name the scenario's own fields, not the internal ones
        guidance.validate("").map_err(rename_guidance_error)?;
        let robot = RobotParams {
            vessel: self.vessel,
            speed_control: self.speed_control,
            guidance,
            control_period_s: self
                .control_period_s
                .unwrap_or(crate::robot::CONTROL_PERIOD_S),
        };
        robot.validate()?;
        let duration_s = self.duration_s.unwrap_or(120.0);
        crate::config::finite_positive("", "duration_s", duration_s)?;
        if duration_s > MAX_DURATION_S {
            return Err(ConfigError::invalid(
                "",
                "duration_s",
                format!("must not exceed {MAX_DURATION_S} s, got {duration_s}"),
            ));
        }
        Ok(EffectiveConfig {
            start: self.start,
            waypoints: self.waypoints.clone(),
            duration_s,
            stop_at_finish: self.stop_at_finish.unwrap_or(true),
            robot,
            environment: {
                self.environment.validate("environment")?;
                self.environment
            },
        })
    }
}

fn rename_guidance_error(e: ConfigError) -> ConfigError {
    match e {
        ConfigError::Invalid { field, problem } => {
            let field = match field.as_str() {
                "v_d_mps" => "v_d",
                "l_min_m" => "l_min",
                "l_max_m" => "l_max",
                "epsilon_m" => "epsilon",
                "l_d_m" => "l_d",
                other => other,
            };
            let problem = problem
                .replace("l_max_m", "l_max")
                .replace("l_min_m", "l_min");
            ConfigError::Invalid {
                field: field.to_string(),
                problem,
            }
        }
        other => other,
    }
}

/// Runs a resolved configuration.
pub fn run(config: EffectiveConfig) -> Output {
    let mut robot = Robot::new(
        config.robot,
        VesselState::at_rest(config.start.x, config.start.y, config.start.theta),
    );
    robot.set_environment(config.environment, 0);
    robot.set_path(&config.waypoints);
    let t = trace::run(&mut robot, config.duration_s, config.stop_at_finish);
    Output {
        config,
        samples: t.samples,
        arrivals: t.arrivals,
        finished: t.finished,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(json: &str) -> String {
        match Scenario::from_json(json).and_then(|s| s.resolve()) {
            Ok(_) => panic!("accepted: {json}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn bad_input_names_the_field() {
        assert!(err(r#"{"waypoints": []}"#).starts_with("waypoints: needs at least one"));
        assert!(
            err(r#"{"waypoints": [[1, 2]], "l_min": -1}"#).starts_with("l_min: must be positive")
        );
        assert!(
            err(r#"{"waypoints": [[1, 2]], "l_min": 9}"#)
                .starts_with("l_min: must not exceed l_max")
        );
        assert!(err(r#"{"waypoints": [[1, 2]], "bogus": 1}"#).contains("unknown field `bogus`"));
        assert!(
            err(r#"{"waypoints": [[1, 2]], "vessel": {"m11": 1}}"#)
                .starts_with("vessel.m11: unknown field `m11`")
        );
        assert!(err(r#"{"waypoints": [[1, 2]], "v_d": 1e999}"#).starts_with("v_d:"));
        assert!(err(r#"{"waypoints": [[1, NaN]]}"#).starts_with("waypoints[0][1]: expected value"));
        assert!(err(r#"{"waypoints": [[1, NaN]]}"#).contains("no NaN"));
        assert!(
            err(r#"{"waypoints": [[1, 2]], "vessel": {"m11_kg": -3}}"#)
                .starts_with("vessel.m11_kg: must be positive")
        );
        assert!(
            err(r#"{"waypoints": [[1, 2]], "duration_s": 1e9}"#)
                .starts_with("duration_s: must not exceed")
        );
        assert!(
            err(r#"{"waypoints": [[1, 2]"#).starts_with("scenario:")
                || err(r#"{"waypoints": [[1, 2]"#).contains("EOF")
        );
    }

    #[test]
    fn defaults_are_the_papers() {
        let c = Scenario::from_json(r#"{"waypoints": [[10, 0]]}"#)
            .unwrap()
            .resolve()
            .unwrap();
        assert_eq!(c.robot, RobotParams::default());
        assert_eq!(c.duration_s, 120.0);
    }

    #[test]
    fn overrides_apply() {
        let c = Scenario::from_json(
            r#"{"start": {"x": 1, "y": 2, "theta": 0.5}, "waypoints": [[10, 0]], "algorithm": "original",
                "l_d": 2.5, "vessel": {"m11_kg": 300}, "speed_control": {"gains": {"kp": 2}}}"#,
        )
        .unwrap()
        .resolve()
        .unwrap();
        assert_eq!(c.robot.guidance.algorithm, Algorithm::Original);
        assert_eq!(c.robot.guidance.l_d_m, 2.5);
        assert_eq!(c.robot.vessel.m11_kg, 300.0);
        assert_eq!(c.robot.vessel.m22_kg, 2620.0);
        assert_eq!(c.robot.speed_control.gains.kp, 2.0);
        assert_eq!(c.robot.speed_control.gains.ki_per_s, 3.0);
    }
}
