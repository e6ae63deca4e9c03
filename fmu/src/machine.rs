//! The vocabulary of the FMI 2.0 Co-Simulation state machine: statuses, life states, the calls
//! and which state allows which call. No other module of the crate is imported here, so the
//! instance, the FMU state and the models can all use it without importing each other.
//!
//! | call | allowed in |
//! |---|---|
//! | SetupExperiment, EnterInitializationMode | Instantiated |
//! | ExitInitializationMode | InitializationMode |
//! | DoStep | StepComplete |
//! | CancelStep | never (synchronous FMU) |
//! | Terminate | StepComplete, StepFailed |
//! | Get* | InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated |
//! | Set* | Instantiated, InitializationMode, StepComplete (fixed parameters: not in StepComplete) |
//! | Get*Status | StepComplete, StepFailed, Terminated |
//! | FMU-state functions, Reset, SetDebugLogging, FreeInstance | any live state |

/// fmi2Status.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[repr(i32)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

impl Status {
    /// The log category a message of this status is sent under.
    pub fn category(self) -> &'static str {
        match self {
            Status::Ok | Status::Pending => LOG_ALL,
            Status::Warning => LOG_WARNING,
            Status::Discard => LOG_DISCARD,
            _ => LOG_ERROR,
        }
    }
}

/// Log category of errors (always sent to the importer's logger).
pub const LOG_ERROR: &str = "logStatusError";
/// Log category of warnings (always sent).
pub const LOG_WARNING: &str = "logStatusWarning";
/// Log category of discarded calls: a step not taken (always sent).
pub const LOG_DISCARD: &str = "logStatusDiscard";
/// Log category of the information messages: one per life-cycle call and one per fmi2DoStep,
/// sent only while debug logging is on for it.
pub const LOG_ALL: &str = "logAll";

/// The log categories of modelDescription.xml, with their descriptions.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        LOG_ERROR,
        "errors: bad arguments, illegal call sequences, failed steps (always logged)",
    ),
    (LOG_WARNING, "warnings (always logged)"),
    (LOG_DISCARD, "a step not taken, fmi2Discard (always logged)"),
    (
        LOG_ALL,
        "one message per life-cycle call and one per fmi2DoStep with the step's result (only with debug logging on for this category)",
    ),
];

/// The instance's place in the FMI 2.0 Co-Simulation state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LifeState {
    Instantiated = 0,
    InitializationMode = 1,
    StepComplete = 2,
    StepFailed = 3,
    StepCanceled = 4,
    Terminated = 5,
    Fatal = 6,
}

impl LifeState {
    pub fn from_code(c: u8) -> Option<LifeState> {
        Some(match c {
            0 => LifeState::Instantiated,
            1 => LifeState::InitializationMode,
            2 => LifeState::StepComplete,
            3 => LifeState::StepFailed,
            4 => LifeState::StepCanceled,
            5 => LifeState::Terminated,
            6 => LifeState::Fatal,
            _ => return None,
        })
    }
}

/// The calls of the state-machine table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    DoStep,
    CancelStep,
    Terminate,
    Get,
    Set,
    GetStatus,
    StateFunctions,
    Reset,
    SetDebugLogging,
    DirectionalDerivative,
}

impl Call {
    /// Whether `self` is allowed in state `s`.
    pub fn allowed_in(self, s: LifeState) -> bool {
        use LifeState::*;
        match self {
            Call::SetupExperiment | Call::EnterInitializationMode => s == Instantiated,
            Call::ExitInitializationMode => s == InitializationMode,
            Call::DoStep => s == StepComplete,
            Call::CancelStep => false,
            Call::Terminate => matches!(s, StepComplete | StepFailed),
            Call::Get | Call::DirectionalDerivative => {
                matches!(s, InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated)
            }
            Call::Set => matches!(s, Instantiated | InitializationMode | StepComplete),
            Call::GetStatus => matches!(s, StepComplete | StepFailed | Terminated),
            Call::StateFunctions | Call::Reset | Call::SetDebugLogging => s != Fatal,
        }
    }
}

/// fmi2StatusKind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
    Unknown(i32),
}

impl StatusKind {
    pub fn from_c(k: i32) -> StatusKind {
        match k {
            0 => StatusKind::DoStepStatus,
            1 => StatusKind::PendingStatus,
            2 => StatusKind::LastSuccessfulTime,
            3 => StatusKind::Terminated,
            o => StatusKind::Unknown(o),
        }
    }
}

/// The value of a Get*Status call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StatusValue {
    None,
    Real(f64),
    Boolean(bool),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_machine_table() {
        use LifeState::*;
        let all = [
            Instantiated,
            InitializationMode,
            StepComplete,
            StepFailed,
            StepCanceled,
            Terminated,
            Fatal,
        ];
        let allowed = |c: Call| all.iter().copied().filter(|s| c.allowed_in(*s)).collect::<Vec<_>>();
        assert_eq!(allowed(Call::DoStep), vec![StepComplete]);
        assert_eq!(allowed(Call::ExitInitializationMode), vec![InitializationMode]);
        assert_eq!(allowed(Call::Terminate), vec![StepComplete, StepFailed]);
        assert_eq!(allowed(Call::CancelStep), vec![]);
        assert!(!Call::Get.allowed_in(Instantiated));
        assert!(Call::Get.allowed_in(Terminated));
        assert!(!Call::Set.allowed_in(Terminated));
        assert!(!Call::Reset.allowed_in(Fatal));
        for s in all {
            assert_eq!(LifeState::from_code(s as u8), Some(s));
        }
        assert_eq!(LifeState::from_code(7), None);
    }
}
