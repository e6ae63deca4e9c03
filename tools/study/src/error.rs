//! The study's errors: each names the flag, file or case, the value and what is wrong.

use ecam_core::scenario::ScenarioError;
use ecam_core::sim::SimError;
use ecam_ga::apf::GaApfError;
use ecam_hj::HjError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A setting of the plan that cannot be run: the setting (as its flag, `--jobs 0`) and why.
    #[error("{what}: {why}")]
    Invalid { what: String, why: String },
    /// A `--jobs` that cannot be run.
    #[error(transparent)]
    Jobs(#[from] ecam_batch::JobsError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The closed loop of a case failed: its controller refused the input (never a numerical
    /// failure: that is a status).
    #[error("{case}: {source}")]
    Run { case: String, source: SimError },
    /// The HJ value functions (cache) or a case they do not fit.
    #[error("{case}{}{source}", if case.is_empty() { "" } else { ": " })]
    Hj { case: String, source: HjError },
    #[error(transparent)]
    Ga(#[from] GaApfError),
    /// A file that cannot be read, written or created.
    #[error("{}: {what}: {source}", path.display())]
    Io {
        path: PathBuf,
        what: &'static str,
        source: std::io::Error,
    },
    /// An input file or output path that is not what the command needs (named, with why).
    #[error("{flag} {}: {why}", path.display())]
    Path { flag: String, path: PathBuf, why: String },
    /// A signal asked the work to stop before it ended ([`crate::plan::Plan::interrupt`]).
    #[error("interrupted by {signal}")]
    Interrupted { signal: String },
    /// A plot that could not be drawn.
    #[error("{}: cannot draw the plot: {why}", path.display())]
    Plot { path: PathBuf, why: String },
}

impl StudyError {
    pub(crate) fn invalid(what: impl Into<String>, why: impl Into<String>) -> Self {
        StudyError::Invalid {
            what: what.into(),
            why: why.into(),
        }
    }

    pub(crate) fn path(flag: &str, path: impl Into<PathBuf>, why: impl Into<String>) -> Self {
        StudyError::Path {
            flag: flag.into(),
            path: path.into(),
            why: why.into(),
        }
    }

    /// An I/O error on `path` while doing `what` ("cannot write", "cannot read", ...).
    pub fn io(path: impl Into<PathBuf>, what: &'static str) -> impl FnOnce(std::io::Error) -> StudyError {
        let path = path.into();
        move |source| StudyError::Io { path, what, source }
    }
}

impl From<HjError> for StudyError {
    fn from(source: HjError) -> Self {
        StudyError::Hj {
            case: String::new(),
            source,
        }
    }
}
