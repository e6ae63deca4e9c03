//! # ecam-ga
//!
//! The GA+APF baseline of the paper's section IV.B (Table 3): a seeded, reproducible NSGA-II
//! ([`nsga2`]) that tunes the potential function's parameters per case ([`apf`]), with the
//! paper's two objectives — the maximum potential energy of the whole ego along the path and
//! the maximum at the driver's position — both evaluated by running the APF+MPC closed loop.
//! See docs/ga.md.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod apf;
pub mod metrics;
pub mod nsga2;

/// The workspace's seeded generator, which lived here before it moved to `ecam_core::rng`
/// (re-exported for the code that still names it `ecam_ga::rng`).
pub use ecam_core::rng;

#[cfg(test)]
mod tests;
