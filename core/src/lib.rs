//! # ecam-core
//!
//! Emergency collision avoidance and mitigation by model predictive control whose cost is the
//! potential energy of a line-charged ego vehicle in the field of line-charged obstacles and
//! road structures (Shang & Eskandarian, IEEE T-ITS 2023, "Emergency Collision Avoidance and
//! Mitigation Using Model Predictive Control and Artificial Potential Function").
//!
//! SI units everywhere: m, s, rad, m/s, N. Angles counter-clockwise from the +X axis.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod ad;
pub mod charge;
pub mod geometry;
pub mod limits;
pub mod model;
pub mod mpc;
pub mod output;
pub mod rng;
pub mod scenario;
pub mod scene;
pub mod sim;

pub use ad::{Dual3, Real};
pub use geometry::{v2, V2};

/// The README's code, compiled by `cargo test --doc` so that it keeps up with the API.
#[doc = include_str!("../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
