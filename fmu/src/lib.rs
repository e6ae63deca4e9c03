//! ecam's FMI 2.0 Co-Simulation FMUs, from one cdylib:
//!
//! - `ecam_controller`: the APF+MPC controller of ecam-core (inputs: ego and obstacle states;
//!   outputs: the first control of the plan, the predicted next state, energies, status);
//! - `ecam_vehicle`: the plant (unicycle or dynamic bicycle integrated by RK4).
//!
//! Layers: [`ffi`] only converts pointers and statuses (every body inside `catch_unwind`);
//! [`instance`] owns the FMI 2.0 state machine and the values; [`variables`] is the one table
//! of variables from which `modelDescription.xml`, its GUID, the documentation and the value
//! references all come. The same shared library is shipped under both model identifiers; an
//! instance picks its kind from the GUID passed to `fmi2Instantiate`.

pub mod ffi;
pub mod instance;
pub mod snapshot; // the FMU state and its byte format
pub mod variables;

pub use instance::{Instance, LifeState, Status};
pub use variables::{FmuKind, Var};
