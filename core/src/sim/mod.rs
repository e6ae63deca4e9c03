//! Closed-loop simulation: a policy (the MPC, or a baseline) decides every control period T,
//! the plant integrates the same model with finer RK4 sub-steps (inputs held), obstacles follow
//! their known inputs, and collisions are detected at every sub-step. One loop serves one ego
//! and K cooperating egos ([`run`], [`run_egos`]).
//!
//! Termination (paper section III.A): the run ends when the distances from the egos to all
//! obstacles (and to each other) have stopped decreasing — here: none decreased over the last
//! `hold` seconds — or at a collision, or at `t_max`.

pub mod bound;
mod closed_loop;
mod collision;
mod config;
mod motion;
mod outcome;
mod policy;

pub use closed_loop::{run, run_egos, CoopRunResult, CoopSample, RunResult, Sample, SimError, Start};
pub use collision::{check_collision, impact_speed};
pub use config::SimConfig;
pub use motion::SWEEP_STEP;
pub use outcome::{EndReason, Hit, Outcome};
pub use policy::{Decision, Plant, Policy, PolicyError, Prefixed, SolverReport};
