//! The inner loop: speed control of the two thrusters (paper §2.3).

pub mod speed;

pub use speed::{AntiWindupPi, PiGains, SpeedControlParams, SpeedController, WheelSpeeds};
