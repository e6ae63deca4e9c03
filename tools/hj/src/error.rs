//! The errors of the HJ baseline, each naming what is wrong and where.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum HjError {
    /// A grid, solver setting or problem the solver cannot take: what (the field and its value)
    /// and why.
    #[error("{what}: {why}")]
    Setup { what: String, why: String },
    /// A value-function file that cannot be read or written.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// A value-function file that is not the one asked for (magic, version, hash, spec, data).
    #[error("{}: {why}", path.display())]
    Cache { path: PathBuf, why: String },
    /// What the HJ controller does not support: the model, a road boundary, or a case whose
    /// physics differ from the cached value functions'.
    #[error("{0}")]
    Unsupported(String),
}

impl HjError {
    pub(crate) fn setup(what: impl Into<String>, why: impl Into<String>) -> Self {
        HjError::Setup {
            what: what.into(),
            why: why.into(),
        }
    }
}
