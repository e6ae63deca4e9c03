//! ecam in real SUMO traffic: libsumo embedded through pyo3 (docs/sumo.md).
//!
//! - [`session`]: one SUMO simulation (start, step, close, typed calls, context subscriptions);
//! - [`options`]: SUMO's command line (the sumocfg's settings win unless the experiment sets them);
//! - [`coords`]: SUMO ↔ ecam poses (the only place where the conventions meet);
//! - [`scenario`]: experiment files (egos, rule breakers, triggers);
//! - [`ttc`]: the time-to-collision rule that engages the safe controller;
//! - [`control`]: ecam's controller, the one place it is used (a cooperative group, or one ego);
//! - [`handback`]: steering an ego back to its lane before SUMO drives it again;
//! - [`experiment`]: the closed loop (SUMO traffic, breakers, egos under ecam's MPC);
//! - [`temp`]: the bridge's own temporary files, removed however a run ends.
//!
//! libsumo is one simulation per process and not thread-safe: a [`session::Session`] is used on
//! the thread that made it, and parallel experiments run as separate processes.

pub mod control;
pub mod coords;
pub mod experiment;
pub mod handback;
pub mod options;
pub mod scenario;
pub mod session;
pub mod temp;
pub mod ttc;
