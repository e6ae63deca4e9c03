//! HJ reachability baseline (paper section II.F and Appendix A).
//!
//! * [`grid`], [`solver`]: a level-set solver for the HJI variational inequality
//!   `D_t v + min[0, H(x, D_x v)] = 0`, `v(x, 0) = g(x)`, on a uniform N-D grid (N ≤ 6), with
//!   hj_reachability's conventions (backward reachable *tube* through the min with 0, Lax–Friedrichs
//!   dissipation from per-state partial bounds, CFL 0.75, periodic angles, extrapolation away from
//!   zero elsewhere).
//! * [`systems`]: Air3D, and the paper's decomposition: the 6D relative ego–obstacle game and the
//!   4D ego-vs-road problem.
//! * [`sdf`]: the avoid sets' signed distances (rectangle overlap, road departure).
//! * [`cache`]: the on-disk value-function format (header + f32 data) with staleness checks.
//! * [`interp`]: multilinear interpolation and gradients of a stored value function.
//! * [`set`]: the cached value functions of the decomposition ([`set::ValueSet`]) and their specs.
//! * [`controller`]: `HjController`, an `ecam_core::sim::Policy`.
//! * [`error`]: [`HjError`], the crate's errors.

pub mod cache;
pub mod controller;
pub mod error;
pub mod grid;
pub mod interp;
pub mod problems;
pub mod sdf;
pub mod set;
pub mod solver;
pub mod systems;

pub use error::HjError;
pub use grid::Grid;
pub use solver::{Dissipation, Dynamics, Scheme, Settings, Solver, TimeIntegrator};
