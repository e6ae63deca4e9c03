//! `say!`: print a line on stdout; a closed stdout (e.g. `| head`) is not an error worth a panic.

macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}
pub(crate) use say;
