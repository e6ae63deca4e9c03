//! Settings of the closed-loop simulation.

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
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            substeps: 10,
            t_max: 6.0,
            hold: 0.25,
            eps: 1e-6,
            strict_until: 3.0,
        }
    }
}
