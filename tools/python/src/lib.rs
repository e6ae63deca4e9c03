//! `ecam._ecam`: the native half of the Python package `ecam` (docs/python.md). A thin layer:
//! every behaviour is `ecam-core`'s or `ecam-study`'s; errors become `ecam.EcamError` with the
//! message the CLI prints; solves and runs release the GIL. Structured results cross as JSON
//! (the crates' own serialisation), which `ecam/__init__.py` turns into numpy arrays.

mod controller;
mod scenario;
mod study;

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(
    _ecam,
    EcamError,
    PyValueError,
    "An ecam error: bad input (named with its field and value) or a failed run, with the CLI's message."
);

/// An error of the libraries as `EcamError`, with their message.
pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    EcamError::new_err(e.to_string())
}

/// A value as JSON text (the crates' own serialisation).
pub(crate) fn json(v: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(err)
}

#[pymodule]
fn _ecam(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EcamError", m.py().get_type::<EcamError>())?;
    controller::register(m)?;
    scenario::register(m)?;
    study::register(m)?;
    Ok(())
}
