//! The thruster model of eq 9: input u in percent, a dead zone, linear range and saturation.

use serde::{Deserialize, Serialize};

/// Thruster parameters; `Default` is the paper's (§2.2): 5 % dead zone, saturation at 100 %,
/// K = 100 N/% so that 100 % gives 10 kN.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThrusterParams {
    /// dead-zone threshold u_min [%]: no thrust for |u| < u_min
    pub u_min_pct: f64,
    /// saturation threshold u_max [%]
    pub u_max_pct: f64,
    /// proportional constant K [N/%]: full thrust is K·u_max
    pub gain_n_per_pct: f64,
}

impl Default for ThrusterParams {
    fn default() -> Self {
        Self {
            u_min_pct: 5.0,
            u_max_pct: 100.0,
            gain_n_per_pct: 100.0,
        }
    }
}

impl ThrusterParams {
    /// Thrust [N] for input `u_pct` [%] (eq 9). Odd, monotone, bounded by K·u_max, zero in the
    /// dead zone and continuous at both thresholds.
    #[inline]
    pub fn thrust_n(&self, u_pct: f64) -> f64 {
        let a = u_pct.abs();
        if a < self.u_min_pct {
            0.0
        } else if a > self.u_max_pct {
            (self.gain_n_per_pct * self.u_max_pct).copysign(u_pct)
        } else {
            (self.gain_n_per_pct * self.u_max_pct * (a - self.u_min_pct)
                / (self.u_max_pct - self.u_min_pct))
                .copysign(u_pct)
        }
    }

    /// Largest thrust one thruster gives [N].
    pub fn max_thrust_n(&self) -> f64 {
        self.gain_n_per_pct * self.u_max_pct
    }

    pub(crate) fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        use crate::config::{finite_positive, finite_positive_or_zero};
        finite_positive_or_zero(prefix, "u_min_pct", self.u_min_pct)?;
        finite_positive(prefix, "u_max_pct", self.u_max_pct)?;
        finite_positive(prefix, "gain_n_per_pct", self.gain_n_per_pct)?;
        if self.u_min_pct >= self.u_max_pct {
            return Err(crate::ConfigError::invalid(
                prefix,
                "u_min_pct",
                "must be below u_max_pct",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn hand_worked_values() {
        let t = ThrusterParams::default();
        assert_eq!(t.thrust_n(0.0), 0.0);
        assert_eq!(t.thrust_n(4.99), 0.0);
        assert_eq!(t.thrust_n(-4.99), 0.0);
        assert_eq!(t.thrust_n(5.0), 0.0);
        // 100·100·(52.5−5)/95 = 5000 N
        assert!((t.thrust_n(52.5) - 5000.0).abs() < 1e-9);
        assert!((t.thrust_n(-52.5) + 5000.0).abs() < 1e-9);
        assert_eq!(t.thrust_n(100.0), 10_000.0);
        assert_eq!(t.thrust_n(250.0), 10_000.0);
        assert_eq!(t.thrust_n(-250.0), -10_000.0);
    }

    proptest! {
        #[test]
        fn odd_monotone_bounded(a in -300.0f64..300.0, b in -300.0f64..300.0) {
            let t = ThrusterParams::default();
            prop_assert_eq!(t.thrust_n(-a), -t.thrust_n(a));
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            prop_assert!(t.thrust_n(lo) <= t.thrust_n(hi));
            prop_assert!(t.thrust_n(a).abs() <= t.max_thrust_n());
        }
    }
}
