//! Nonlinear MPC with the potential energy as cost (paper section II.E):
//!
//! min Σ_{k=1..N} E(z_k)   s.t.  z_{k+1} = z_k + f(z_k, u_k)·T,  u_min ≤ u_k ≤ u_max,
//!
//! solved by sequential quadratic programming on the condensed (single-shooting) problem:
//! the inputs U = (u_0 … u_{N−1}) are the only variables, the states follow by rollout. Per
//! SQP iteration: rollout and Jacobians; exact stage gradients of the energy (forward-mode AD,
//! [`crate::Dual3`]) and stage Hessians (finite differences of those gradients, clipped to be
//! positive semidefinite: the potential is not convex, then damped BFGS); the gradient by an
//! adjoint sweep; the Hessian Σ S_kᵀ H_k S_k plus, by default (`dynamics_curvature`), the
//! dynamics' second derivatives weighted by the adjoint (clipped PSD per stage), and a
//! Levenberg–Marquardt term; a box-constrained QP for the step; an Armijo line search on the
//! merit (energy + ρ·collision penalty) that never moves a collision-free plan into collision.
//! Warm start: the previous plan shifted by one step.
//!
//! One engine (`engine.rs`: the step pipeline; `problem.rs`: values; `linearise.rs`: derivatives;
//! `qp.rs`: the QP seam; `hessian.rs`: curvature blocks; `workspace.rs`: buffers) solves the
//! stacked problem of K ≥ 1 egos; [`Controller`] is its one-ego view and [`CoopController`] its
//! K-ego view (`coop.rs`: the ego–ego energy, docs/cooperative.md).

pub mod boxqp;
mod clarabel_qp;
mod clock;
mod contact;
mod controller;
pub mod coop;
mod engine;
mod hessian;
mod linearise;
mod mitigation;
mod problem;
mod qp;
pub mod riccati;
pub mod settings;
mod workspace;

pub use contact::{ContactWith, PredictedContact};
pub use controller::{Controller, CoopController};
pub use coop::{CoopStepOutput, PairHessian};
pub use mitigation::Mode;
pub use settings::{MitigationSettings, MpcSettings, MpcSettingsBuilder, QpBackend, SettingsError};

use crate::model::{AnyModel, VehicleModel, NU};
use crate::scene::Obstacle;
use serde::{Deserialize, Serialize};

/// How a control step ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// The projected gradient (scaled inputs) fell below `tol`, or an accepted step changed the
    /// merit by less than 1e-7 relatively.
    Converged,
    /// `max_iter` SQP iterations were used; the plan is the best found (feasible inputs).
    IterationLimit,
    /// The wall-clock limit was hit; the plan is the best found so far.
    TimeLimit,
    /// No step decreased the merit (a local minimum at the QP model's resolution).
    Stalled,
    /// The solve failed numerically; the shifted previous plan was used.
    FallbackShifted,
    /// The solve failed numerically and no previous plan existed; full braking was used.
    FallbackBraking,
}

impl SolveStatus {
    /// Integer code (for the FMU and JSON): 0 converged, 1 iteration limit, 2 time limit,
    /// 3 stalled, 4 fallback shifted, 5 fallback braking.
    pub fn code(self) -> i32 {
        match self {
            SolveStatus::Converged => 0,
            SolveStatus::IterationLimit => 1,
            SolveStatus::TimeLimit => 2,
            SolveStatus::Stalled => 3,
            SolveStatus::FallbackShifted => 4,
            SolveStatus::FallbackBraking => 5,
        }
    }
    pub fn is_fallback(self) -> bool {
        matches!(self, SolveStatus::FallbackShifted | SolveStatus::FallbackBraking)
    }
}

/// Errors of the controller (bad inputs; never a numerical failure, which is a status).
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error("state has {got} components, the {model} model needs {want}")]
    StateLength { got: usize, want: usize, model: &'static str },
    #[error("state component {index} ({name}) is {value}: must be finite")]
    StateNotFinite { index: usize, name: &'static str, value: f64 },
    #[error("{got} ego states given, the controller has {want} ego(s)")]
    EgoCount { got: usize, want: usize },
    #[error("controller memory: {why}")]
    Memory { why: String },
    #[error("obstacle {index}: {field} = {value}: {why}")]
    Obstacle {
        index: usize,
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

/// How the solve of a control step went, the same for one ego and for K (the system's
/// figures for K egos, ego–ego terms included).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolveReport {
    pub status: SolveStatus,
    /// SQP iterations.
    pub iterations: usize,
    /// QP-solver iterations summed over the SQP iterations (active-set iterations of the
    /// dense box-QP, interior-point iterations of the Riccati backend; 0 for Clarabel).
    #[serde(default)]
    pub qp_iterations: usize,
    /// Merit of the plan: Σ_k E(z_k) + ρ·penalty + regularisation.
    pub cost: f64,
    /// Σ_k E(z_k) of the plan (the paper's cost).
    pub energy: f64,
    /// Energy at the first predicted state E(z_1).
    pub energy_next: f64,
    /// Whether the returned plan still overlaps an obstacle, another ego or leaves the road
    /// somewhere on the horizon (an unavoidable collision as far as the optimiser could tell).
    pub predicted_collision: bool,
    /// Wall-clock solve time (s).
    pub solve_time: f64,
    /// The thread's CPU time of the solve (s): the wall time less the time the thread waited
    /// for a core; null where the platform has no thread clock.
    #[serde(default)]
    pub cpu_time: Option<f64>,
}

/// The outcome of one control step.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StepOutput {
    /// First input of the plan, to apply now.
    pub u: [f64; NU],
    /// How the solve went (in the JSON its fields stand beside `u`).
    #[serde(flatten)]
    pub solve: SolveReport,
    /// Predicted next state z_1.
    pub next_state: Vec<f64>,
    /// Avoidance, or mitigation (the collision is unavoidable; see `mitigation`).
    #[serde(default)]
    pub mode: Mode,
    /// The plan's first contact located by sub-stepping, when the plan predicts a collision.
    #[serde(default)]
    pub contact: Option<PredictedContact>,
}

/// Everything a controller remembers between steps (warm start, curvature memory, damping):
/// what an FMU must save and restore for `fmi2GetFMUstate`/`fmi2SetFMUstate` and serialise.
/// Per-ego and per-stage vectors are stacked ego-major (ego e's stage k at `e·(N+1) + k`, its
/// input k at `e·N + k`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerMemory {
    pub plan: Vec<[f64; NU]>,
    pub has_plan: bool,
    pub collision_predicted: bool,
    pub mu: f64,
    pub hk: Vec<[f64; 9]>,
    pub hk_valid: Vec<bool>,
    pub pose_prev: Vec<[f64; 3]>,
    pub g_prev: Vec<[f64; 3]>,
    /// Whether the last step was in mitigation mode, for any ego (the mode is decided afresh
    /// every step; it only decides whether the multi-start runs).
    #[serde(default)]
    pub mitigating: bool,
    /// The same per ego (empty in memories of older versions: `mitigating` holds).
    #[serde(default)]
    pub mitigating_egos: Vec<bool>,
    /// The ego pairs' 6×6 Hessian blocks and their BFGS memory (empty for one ego).
    #[serde(default)]
    pub hp: Vec<[[f64; 6]; 6]>,
    #[serde(default)]
    pub hp_valid: Vec<bool>,
    #[serde(default)]
    pub pp_prev: Vec<[f64; 6]>,
    #[serde(default)]
    pub gp_prev: Vec<[f64; 6]>,
}

/// The merit of a plan, as [`Controller::evaluate_plan`] computes it.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PlanMerit {
    /// Σ_k E(z_k) + ρ·penalty + input regularisation (the quantity the SQP minimises).
    pub merit: f64,
    /// Σ_k E(z_k) alone.
    pub energy: f64,
    /// Largest penetration into an obstacle or off the road over the horizon (m; ≤ 0 when clear).
    pub max_penetration: f64,
}

/// The state must have the model's length and be finite.
pub(crate) fn check_state(model: &AnyModel, x: &[f64]) -> Result<(), MpcError> {
    let nx = model.nx();
    if x.len() != nx {
        return Err(MpcError::StateLength {
            got: x.len(),
            want: nx,
            model: match model.kind() {
                crate::model::ModelKind::Unicycle => "unicycle",
                crate::model::ModelKind::Bicycle => "bicycle",
            },
        });
    }
    if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(MpcError::StateNotFinite {
            index: i,
            name: model.state_names()[i],
            value: *v,
        });
    }
    Ok(())
}

/// Obstacles must have finite states and inputs, positive sizes and non-negative weights.
pub(crate) fn check_obstacles(obstacles: &[Obstacle]) -> Result<(), MpcError> {
    for (i, o) in obstacles.iter().enumerate() {
        let bad = |field, value: String, why| MpcError::Obstacle {
            index: i,
            field,
            value,
            why,
        };
        if o.state.iter().chain(o.inputs.iter()).any(|v| !v.is_finite()) {
            return Err(bad("state/inputs", format!("{:?}/{:?}", o.state, o.inputs), "must be finite"));
        }
        if !(o.length > 0.0 && o.length.is_finite() && o.width > 0.0 && o.width.is_finite()) {
            return Err(bad("length/width", format!("{}/{}", o.length, o.width), "must be positive"));
        }
        if !(o.weight >= 0.0 && o.weight.is_finite()) {
            return Err(bad("weight", o.weight.to_string(), "must be finite and >= 0"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
