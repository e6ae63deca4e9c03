//! ecam's FMI 2.0 Co-Simulation FMUs, from one cdylib:
//!
//! - `ecam_controller`: the APF+MPC controller of ecam-core (inputs: the egos' and the
//!   obstacles' states; outputs: the first control of the plan, the predicted next state,
//!   energies, status), for one ego or, with `n_egos` > 1, several planned jointly;
//! - `ecam_vehicle`: the plant (unicycle or dynamic bicycle integrated by RK4).
//!
//! Layers, as the Modelica Reference-FMUs separate `fmi2Functions.c`/`cosimulation.c` from
//! each model's code:
//! - [`ffi`]: the 34 `extern "C"` functions; converts pointers and statuses only (every body
//!   inside `catch_unwind`);
//! - [`instance`]: one generic instance, the FMI 2.0 state machine ([`machine`]), the values,
//!   the checks of every setter and restored FMU state, the FMU states it hands out
//!   ([`snapshot`], in the byte format of [`codec`]);
//! - [`model`]: the trait a model implements (build from parameters, check them with
//!   ecam-core's validation, step, save and restore its memory), and [`models`]: the
//!   controller and the vehicle, each with its variable table ([`variables`]: the one table
//!   from which `modelDescription.xml`, its GUID, the documentation and the value references
//!   all come);
//! - [`kind`]: which models the binary holds; an instance picks its kind from the GUID
//!   passed to `fmi2Instantiate`.
//!
//! Imports go one way: ffi → instance → {snapshot, model, kind} → models → {params,
//! variables, codec, machine}; a test checks that no module imports one that imports it.

pub mod codec;
pub mod ffi;
pub mod instance;
pub mod kind;
pub mod machine;
pub mod model;
pub mod models;
pub mod snapshot;
pub mod variables;

pub use instance::Instance;
pub use kind::FmuKind;
pub use machine::{LifeState, Status};
