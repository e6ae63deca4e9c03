//! The seam between the FMI layer and a model, as the Modelica Reference-FMUs separate
//! `fmi2Functions.c`/`cosimulation.c` from each model's code: the generic
//! [`crate::instance::Instance`] owns the state machine, the values and the checks common to
//! every variable (type, causality, finiteness, declared range); a [`Model`] builds itself
//! from its parameters, checks them with ecam-core's validation, computes its outputs in
//! initialization mode and in fmi2DoStep, and saves and restores its memory for the FMU state.

use crate::machine::Status;
use crate::variables::Table;
use std::ffi::CString;
use std::path::PathBuf;

/// The values of an FMU's variables, by value reference (only the slot of the variable's
/// type is meaningful).
#[derive(Clone, Debug, PartialEq)]
pub struct Values {
    pub reals: Vec<f64>,
    pub ints: Vec<i32>,
    pub bools: Vec<bool>,
    pub strings: Vec<CString>,
}

impl Values {
    pub fn new(n: usize) -> Values {
        Values {
            reals: vec![0.0; n],
            ints: vec![0; n],
            bools: vec![false; n],
            strings: vec![CString::default(); n],
        }
    }
    pub fn string(&self, i: usize) -> String {
        self.strings[i].to_string_lossy().into_owned()
    }
}

/// What a model may use from its instance while it builds or steps.
pub struct Env<'a> {
    /// The FMU's `resources/` folder (None when the importer gave no resource location).
    pub resources: Option<&'a std::path::Path>,
    /// The importer's logger (a warning is always delivered, information only with debug
    /// logging on).
    pub log: &'a dyn Fn(Status, &str),
    /// Whether information messages reach the logger (a model builds its step summary only
    /// then).
    pub verbose: bool,
}

impl std::fmt::Debug for Env<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Env").field("resources", &self.resources).finish_non_exhaustive()
    }
}

/// A parameter value refused by ecam-core's validation, named by its FMI variable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{variable} = {value}: {why}")]
pub struct ParamError {
    pub variable: String,
    pub value: String,
    pub why: String,
}

/// Why a model could not build, step, or restore its memory.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Parameter(#[from] ParamError),
    #[error("road_file = {file:?}: {why}")]
    Road { file: String, why: String },
    #[error(transparent)]
    Mpc(#[from] ecam_core::mpc::MpcError),
    #[error("the {what} became non-finite ({name} = {value})")]
    NonFinite {
        what: &'static str,
        name: &'static str,
        value: f64,
    },
    #[error("the FMU state: {0}")]
    State(#[from] crate::codec::FormatError),
    #[error("{0}")]
    Unsupported(String),
}

/// One model behind the generic FMI instance.
pub trait Model: Send + std::fmt::Debug {
    /// The model's variable table (static: the same for every instance of the kind).
    fn table(&self) -> &'static Table;
    /// The outputs before the first computation (the start values set the rest).
    fn initial_outputs(&self, v: &mut Values);
    /// Check the parameters as set now with ecam-core's validation. `changed` are the value
    /// references just set: an error about another variable (a combination that a later set
    /// may still make consistent) is left to the build.
    fn check_parameters(&self, v: &Values, changed: &[usize]) -> Result<(), ParamError>;
    /// Build the model from the parameters (a no-op when built and no parameter changed).
    fn build(&mut self, v: &Values, env: &Env) -> Result<(), ModelError>;
    /// A parameter changed: the model is rebuilt before it is used again.
    fn parameters_changed(&mut self);
    /// An input changed (in initialization mode the outputs may have to be recomputed).
    fn inputs_changed(&mut self);
    /// In initialization mode: make the outputs consistent with the parameters and inputs.
    fn initialize(&mut self, v: &mut Values, env: &Env) -> Result<(), ModelError>;
    /// One communication step of length `h` from the inputs in `v`; writes the outputs.
    /// Returns a one-line summary for the `logAll` category when `env.verbose`.
    fn do_step(&mut self, v: &mut Values, h: f64, env: &Env) -> Result<Option<String>, ModelError>;
    /// The model's memory between steps (what `fmi2GetFMUstate` must keep besides the values).
    fn save(&self) -> Result<Vec<u8>, ModelError>;
    /// Restore a memory saved by [`Model::save`] of a model built from the parameters `v`
    /// (already checked); rebuilds the model first. The memory is validated like a setter's
    /// value: nothing is changed when it is refused.
    fn restore(&mut self, v: &Values, env: &Env, memory: &[u8]) -> Result<(), ModelError>;
    /// Forget everything (fmi2Reset).
    fn reset(&mut self);
}

/// The resolved path of a file parameter: absolute, or relative to the FMU's resources
/// (None for a relative path when the importer gave no resource location).
pub fn resource_path(env: &Env, file: &str) -> Option<PathBuf> {
    let p = PathBuf::from(file);
    if p.is_absolute() {
        Some(p)
    } else {
        env.resources.map(|r| r.join(p))
    }
}
