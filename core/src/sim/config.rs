//! Settings of the closed-loop simulation.

use crate::limits::{self, Check, Checked, Range};
use serde::{Deserialize, Serialize};

/// Simulation settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// RK4 sub-steps of the plant per control period (collision checks at each).
    pub substeps: usize,
    /// Time limit (s).
    pub t_max: f64,
    /// The run ends once no obstacle distance decreased for this long (s).
    pub hold: f64,
    /// A distance counts as decreasing when it shrank by more than this over one control
    /// period (m): it absorbs rounding in parallel driving.
    pub eps: f64,
    /// The strict rule runs to this time (s) and counts every contact before it (the paper's
    /// rule ends a run once no distance decreased for `hold`).
    pub strict_until: f64,
    /// The paper's rule also waits for the ego's distances to the road's boundaries to stop
    /// decreasing (the paper's "surrounding obstacles" read as including the road structures),
    /// not only those to the obstacles and the other egos. Off by default (docs/scenarios.md).
    pub hold_includes_road: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            substeps: 10,
            t_max: 6.0,
            hold: 0.25,
            eps: 1e-6,
            strict_until: 3.0,
            hold_includes_road: false,
        }
    }
}

impl Checked for SimConfig {
    fn check(&self, c: &mut Check) {
        c.count("substeps", self.substeps, Range::new(1.0, 1000.0, ""));
        c.num("t_max", self.t_max, Range::new(0.01, limits::TIME.hi, "s"));
        // A run that ends after one quiet control period calls a collision about to happen a
        // success (Case I with hold = 0.05 s): at least 0.1 s.
        c.num("hold", self.hold, Range::new(0.1, 60.0, "s"));
        // More than rounding hides real approach (Case I with eps = 1 m is a "success").
        c.num("eps", self.eps, Range::new(0.0, 0.01, "m"));
        c.num("strict_until", self.strict_until, limits::TIME);
    }
}

limits::validate_method!(SimConfig);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_settings_that_turn_a_collision_into_success_are_refused() {
        // Regression (issue 15): eps = nan, eps = 1e9 and hold = 1e-9 made Case I a "success".
        assert_eq!(SimConfig::default().validate(), Ok(()));
        for (cfg, field) in [
            (
                SimConfig {
                    eps: f64::NAN,
                    ..SimConfig::default()
                },
                "eps",
            ),
            (
                SimConfig {
                    eps: 1e9,
                    ..SimConfig::default()
                },
                "eps",
            ),
            (
                SimConfig {
                    hold: 1e-9,
                    ..SimConfig::default()
                },
                "hold",
            ),
            (
                SimConfig {
                    t_max: 1e300,
                    ..SimConfig::default()
                },
                "t_max",
            ),
            (
                SimConfig {
                    t_max: 0.0,
                    ..SimConfig::default()
                },
                "t_max",
            ),
            (
                SimConfig {
                    substeps: 0,
                    ..SimConfig::default()
                },
                "substeps",
            ),
        ] {
            assert_eq!(cfg.validate().unwrap_err().field, field, "{cfg:?}");
        }
    }
}
