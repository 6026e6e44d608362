//! The outer loop: pure-pursuit guidance (paper §3).
//!
//! [`conic`] holds the projective geometry (look-ahead circle as a conic matrix, the path
//! segment as a homogeneous line, their intersection, eq 23's "inside" test);
//! [`pure_pursuit`] the original algorithm (fixed look-ahead, constant speed) and the improved
//! one (adaptive look-ahead and velocity profile, eqs 18–22), with the angle measured from the
//! heading (the paper's law) or from the course over ground (the fleet's, [`Law`]);
//! [`avoid`] the collision avoidance between robots that biases it (COLREGs-style).

pub mod avoid;
pub mod brake;
pub mod conic;
pub mod pure_pursuit;

pub use pure_pursuit::{Algorithm, GuidanceOutput, GuidanceParams, Law, PurePursuit};
