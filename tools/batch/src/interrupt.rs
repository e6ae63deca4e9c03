//! SIGINT and SIGTERM as a request: the first asks the work to start nothing new and to
//! write what it has; a second ends the process at once (exit 128 + the signal's number).

use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// Whether (and by which signal) the work was asked to stop. Clones share the request.
#[derive(Clone, Debug, Default)]
pub struct Interrupt {
    signal: Arc<AtomicUsize>,
}

impl Interrupt {
    /// An interrupt that SIGINT and SIGTERM set from now on (for the rest of the process).
    pub fn catch() -> Interrupt {
        let me = Interrupt::default();
        let armed = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // the shutdown goes first: it ends the process only once the first signal armed it.
            // Registration fails only for the forbidden signals (SIGKILL, ...), not these two.
            let _ = signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&armed));
            let _ = signal_hook::flag::register(sig, Arc::clone(&armed));
            let _ = signal_hook::flag::register_usize(sig, Arc::clone(&me.signal), sig as usize);
        }
        me
    }

    /// The name of the signal that asked the work to stop ("SIGINT", "SIGTERM"), if one did.
    pub fn signal(&self) -> Option<&'static str> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(signal_name(s)),
        }
    }

    /// Ask the work to stop as signal `sig` would (for callers with a stop of their own).
    pub fn raise(&self, sig: usize) {
        self.signal.store(sig, Ordering::SeqCst);
    }
}

/// The signals caught, with their names.
const SIGNALS: [(i32, &str); 2] = [(SIGINT, "SIGINT"), (SIGTERM, "SIGTERM")];

/// The name of a signal number.
pub fn signal_name(sig: usize) -> &'static str {
    SIGNALS
        .iter()
        .find(|(n, _)| *n as usize == sig)
        .map_or("a signal", |(_, name)| name)
}

/// The number of a signal caught here, by its name ("SIGINT", "SIGTERM").
pub fn signal_number(name: &str) -> Option<i32> {
    SIGNALS.iter().find(|(_, n)| *n == name).map(|(sig, _)| *sig)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An interrupt is unset until raised, names its signal, and its clones see it.
    #[test]
    fn an_interrupt_names_its_signal_and_is_shared_by_its_clones() {
        let i = Interrupt::default();
        let seen = i.clone();
        assert_eq!(seen.signal(), None);
        i.raise(SIGTERM as usize);
        assert_eq!(seen.signal(), Some("SIGTERM"));
        assert_eq!(signal_name(SIGINT as usize), "SIGINT");
        assert_eq!(signal_number("SIGTERM"), Some(SIGTERM));
        assert_eq!(signal_number("a signal"), None);
    }
}
