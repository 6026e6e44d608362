//! The skimmer's 3-DOF surge–sway–yaw model (paper §2.1–2.2, Table 1).
//!
//! [`VesselParams`] holds Table 1, [`dynamics::derivative`] the equations of motion (eqs 1–8),
//! [`thruster`] the dead-zone/saturation thruster (eq 9) and [`integrator`] the RK4 step that
//! advances the state by one control period with the thrust held constant (zero-order hold).
//! [`environment`] is the sea state (current and wind, not in the paper) and the wind's force.

pub mod dynamics;
pub mod environment;
pub mod integrator;
pub mod thruster;

use serde::{Deserialize, Serialize};

pub use dynamics::{BodyForces, VesselState};
pub use environment::{Environment, Windage};
pub use thruster::ThrusterParams;

/// Hull and hydrodynamic parameters; `Default` is the paper's Table 1.
///
/// The masses include added mass (paper §2.1). The damping terms are
/// `d_i · sgn(v)·|v|^α_i` (eqs 4–6; the paper prints `d1 v_x^α1` for surge, which with a real
/// exponent only makes sense as the signed power, as for sway and yaw).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VesselParams {
    /// hull length [m] (Table 1; used for drawing and intake geometry, not in the dynamics)
    pub length_m: f64,
    /// beam [m] (Table 1)
    pub beam_m: f64,
    /// draft [m] (Table 1)
    pub draft_m: f64,
    /// surge mass incl. added mass, m11 [kg] (eq 4)
    pub m11_kg: f64,
    /// sway mass incl. added mass, m22 [kg] (eq 5)
    pub m22_kg: f64,
    /// yaw inertia incl. added inertia, m33 [kg·m²] (eq 6)
    pub m33_kg_m2: f64,
    /// surge damping coefficient d1 [N/(m/s)^α1] (eq 4)
    pub d1: f64,
    /// sway damping coefficient d2 [N/(m/s)^α2] (eq 5)
    pub d2: f64,
    /// yaw damping coefficient d3 [N·m/(rad/s)^α3] (eq 6)
    pub d3: f64,
    /// surge damping exponent α1 [-]
    pub alpha1: f64,
    /// sway damping exponent α2 [-]
    pub alpha2: f64,
    /// yaw damping exponent α3 [-]
    pub alpha3: f64,
    /// distance between the two propeller shafts, D [m] (eqs 8 and 10). Not given by the paper;
    /// defaults to the beam.
    pub shaft_distance_m: f64,
    /// the two thrusters (eq 9)
    pub thruster: ThrusterParams,
    /// the hull above water, for the wind's force (not in the paper)
    pub windage: Windage,
}

impl Default for VesselParams {
    fn default() -> Self {
        Self {
            length_m: 6.0,
            beam_m: 2.0,
            draft_m: 0.5,
            m11_kg: 210.0,
            m22_kg: 2.62e3,
            m33_kg_m2: 7.94e3,
            d1: 971.43,
            d2: 5025.00,
            d3: 21.23,
            alpha1: 1.68,
            alpha2: 1.79,
            alpha3: 1.58,
            shaft_distance_m: 2.0,
            thruster: ThrusterParams::default(),
            windage: Windage::default(),
        }
    }
}

impl VesselParams {
    /// Reads parameters from a TOML file; absent keys keep the Table 1 defaults.
    pub fn from_toml_str(text: &str) -> Result<Self, crate::ConfigError> {
        let p: Self = toml::from_str(text).map_err(|e| crate::ConfigError::Parse {
            what: "vessel TOML".into(),
            message: e.message().to_string(),
        })?;
        p.validate("vessel")?;
        Ok(p)
    }

    /// Checks every field is finite and physically meaningful; `prefix` names the object in
    /// the error (e.g. `vessel`).
    pub fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        use crate::config::{finite_positive, finite_positive_or_zero};
        finite_positive(prefix, "length_m", self.length_m)?;
        finite_positive(prefix, "beam_m", self.beam_m)?;
        finite_positive(prefix, "draft_m", self.draft_m)?;
        finite_positive(prefix, "m11_kg", self.m11_kg)?;
        finite_positive(prefix, "m22_kg", self.m22_kg)?;
        finite_positive(prefix, "m33_kg_m2", self.m33_kg_m2)?;
        finite_positive_or_zero(prefix, "d1", self.d1)?;
        finite_positive_or_zero(prefix, "d2", self.d2)?;
        finite_positive_or_zero(prefix, "d3", self.d3)?;
        finite_positive(prefix, "alpha1", self.alpha1)?;
        finite_positive(prefix, "alpha2", self.alpha2)?;
        finite_positive(prefix, "alpha3", self.alpha3)?;
        finite_positive(prefix, "shaft_distance_m", self.shaft_distance_m)?;
        self.thruster.validate(&format!("{prefix}.thruster"))?;
        self.windage.validate(&format!("{prefix}.windage"))
    }
}
