//! `say!`: print a line on stdout; a closed stdout (e.g. `| head`) is not an error worth a panic.

macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}
pub(crate) use say;

/// A command that a signal cut short, once what ended is written: the process exits with 128 +
/// the signal's number (130 for SIGINT, 143 for SIGTERM), as the shells report a process the
/// signal ended, so that a script tells it from a refused input (exit 2). A second signal ends
/// the process with the same code before anything is written: the outputs' `interrupted`
/// field tells the two apart.
#[derive(Debug)]
pub struct Interrupted {
    /// "SIGINT" or "SIGTERM".
    pub signal: String,
    pub message: String,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Interrupted {}

/// The error of a command `signal` cut short (see [`Interrupted`]).
pub fn interrupted(signal: &str, message: String) -> anyhow::Error {
    anyhow::Error::new(Interrupted {
        signal: signal.into(),
        message,
    })
}

/// The exit code of a failed command: 128 + the signal's number when a signal cut it short
/// ([`Interrupted`], or a study's `StudyError::Interrupted`), else 2.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    let signal = e
        .downcast_ref::<Interrupted>()
        .map(|i| i.signal.as_str())
        .or_else(|| match e.downcast_ref() {
            Some(ecam_study::StudyError::Interrupted { signal }) => Some(signal.as_str()),
            _ => None,
        });
    signal.and_then(ecam_batch::signal_number).map_or(2, |n| 128 + n as u8)
}
