//! One FMU instance: the FMI 2.0 Co-Simulation state machine ([`crate::machine`]), the
//! variable values, the checks every setter and every restored FMU state goes through, and the
//! FMU states handed out to the importer. The model behind it ([`crate::model::Model`]) is
//! called through its trait only: nothing here depends on which FMU this is. Nothing here
//! knows about C pointers either: [`crate::ffi`] converts them to slices and strings.
//!
//! After fmi2Error the instance is Terminated (Get*, the FMU-state functions, Reset and
//! FreeInstance remain); after fmi2Fatal (a panic) only FreeInstance.

use crate::kind::FmuKind;
use crate::machine::{Call, LifeState, Status, StatusKind, StatusValue, LOG_ALL, LOG_CATEGORIES};
use crate::model::{Env, Model, Values};
use crate::snapshot::Snapshot;
use crate::variables::{Causality, Start, Table, Type, Var, Variability};
use std::ffi::CString;
use std::path::PathBuf;

/// Where log messages go: (status, category, message).
pub type LogFn = Box<dyn Fn(Status, &str, &str) + Send>;

/// Magic number at the start of every instance (catches some stale or foreign pointers).
pub const MAGIC: u64 = 0xecac_0f00_2000_0002;

/// Why `fmi2Instantiate` failed (logged by the caller, which then returns NULL).
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum InstantiateError {
    #[error("fmi2Instantiate: the instance name is empty")]
    EmptyName,
    #[error("fmi2Instantiate: GUID {guid:?} matches none of this binary's FMUs ({known})")]
    UnknownGuid { guid: String, known: String },
    #[error("fmi2Instantiate: {0} is a Co-Simulation FMU; fmi2ModelExchange is not supported")]
    ModelExchange(&'static str),
    #[error("fmi2Instantiate: resource location {uri:?} {why}")]
    ResourceLocation { uri: String, why: &'static str },
}

/// Decode a `file://` URI (percent-encoded) to a path. Accepts `file:///p`,
/// `file://localhost/p`, `file:/p`; anything else (another host included) is an error.
pub fn uri_to_path(uri: &str) -> Result<PathBuf, InstantiateError> {
    let bad = |why| InstantiateError::ResourceLocation { uri: uri.to_string(), why };
    let rest = ["file://localhost/", "file:///", "file:/"]
        .iter()
        .find_map(|p| uri.strip_prefix(p))
        .ok_or_else(|| bad("is not a file:// URI"))?;
    if uri.starts_with("file://") && !uri.starts_with("file:///") && !uri.starts_with("file://localhost/") {
        return Err(bad(
            "names a host: only local files are read (file:///path or file://localhost/path)",
        ));
    }
    let b = rest.as_bytes();
    let mut out = vec![b'/'];
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            out.push(
                hex.and_then(|h| u8::from_str_radix(h, 16).ok())
                    .ok_or_else(|| bad("has a bad percent escape"))?,
            );
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out)
        .map(PathBuf::from)
        .map_err(|_| bad("is not UTF-8 after decoding"))
}

/// One FMU instance.
pub struct Instance {
    pub magic: u64,
    pub name: String,
    pub kind: FmuKind,
    table: &'static Table,
    model: Box<dyn Model>,
    log: LogFn,
    /// Debug logging: None when off, else the categories enabled (empty = all).
    debug: Option<Vec<String>>,
    resources: Option<PathBuf>,
    pub state: LifeState,
    /// Current communication point.
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// Last step size (s).
    pub last_h: f64,
    pub values: Values,
    /// The FMU states handed out and not freed yet: owned here, so they are freed with the
    /// instance; the importer's `fmi2FMUstate` is the address of one of them (boxed: the
    /// address must not move when the vector grows).
    #[allow(clippy::vec_box)]
    fmu_states: Vec<Box<Snapshot>>,
    /// The model logged a warning in the last call that ran it (the call then returns
    /// fmi2Warning rather than fmi2Ok).
    model_warned: bool,
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("kind", &self.kind)
            .field("name", &self.name)
            .field("state", &self.state)
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

/// Whether information messages are sent: debug logging on for all categories or `logAll`.
fn verbose(debug: &Option<Vec<String>>) -> bool {
    debug.as_ref().is_some_and(|c| c.is_empty() || c.iter().any(|c| c == LOG_ALL))
}

/// Send a message to the logger: errors and warnings always, information only when verbose.
fn emit(log: &LogFn, debug: &Option<Vec<String>>, status: Status, msg: &str) {
    if status >= Status::Warning && status != Status::Pending || verbose(debug) {
        log(status, status.category(), msg);
    }
}

/// Why a value cannot be set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValueError {
    #[error("{0}: must be finite")]
    NotFinite(f64),
    #[error("{x}: outside [{lo}, {hi}]")]
    OutOfRange { x: f64, lo: f64, hi: f64 },
    #[error("the value is a NULL pointer")]
    Null,
}

/// The value check every Real and Integer goes through (setters and restored FMU states).
fn check_number(v: &Var, x: f64) -> Result<(), ValueError> {
    let (lo, hi) = (v.min.unwrap_or(f64::NEG_INFINITY), v.max.unwrap_or(f64::INFINITY));
    if !x.is_finite() {
        Err(ValueError::NotFinite(x))
    } else if x < lo || x > hi {
        Err(ValueError::OutOfRange { x, lo, hi })
    } else {
        Ok(())
    }
}

impl Instance {
    /// `fmi2Instantiate` after the pointers were converted. `cosimulation` is whether the
    /// importer asked for fmi2CoSimulation.
    pub fn new(
        name: &str,
        cosimulation: bool,
        guid: &str,
        resource_location: Option<&str>,
        log: LogFn,
        logging_on: bool,
    ) -> Result<Instance, InstantiateError> {
        if name.is_empty() {
            return Err(InstantiateError::EmptyName);
        }
        let kind = FmuKind::from_guid(guid).ok_or_else(|| InstantiateError::UnknownGuid {
            guid: guid.to_string(),
            known: FmuKind::ALL
                .iter()
                .map(|k| format!("{} {}", k.model_identifier(), k.guid()))
                .collect::<Vec<_>>()
                .join(", "),
        })?;
        if !cosimulation {
            return Err(InstantiateError::ModelExchange(kind.model_identifier()));
        }
        let resources = match resource_location {
            None | Some("") => None,
            Some(uri) => Some(uri_to_path(uri)?),
        };
        let table = kind.table();
        let mut inst = Instance {
            magic: MAGIC,
            name: name.to_string(),
            kind,
            table,
            model: kind.new_model(),
            log,
            debug: logging_on.then(Vec::new),
            resources,
            state: LifeState::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            last_h: 0.0,
            values: Values::new(table.vars.len()),
            fmu_states: vec![],
            model_warned: false,
        };
        inst.set_start_values();
        Ok(inst)
    }

    pub fn table(&self) -> &'static Table {
        self.table
    }

    fn set_start_values(&mut self) {
        let v = &mut self.values;
        for (i, var) in self.table.vars.iter().enumerate() {
            v.reals[i] = 0.0;
            v.ints[i] = 0;
            v.bools[i] = false;
            match &var.start {
                Start::Real(x) => v.reals[i] = *x,
                Start::Integer(x) => v.ints[i] = *x,
                Start::Boolean(x) => v.bools[i] = *x,
                Start::String(s) => v.strings[i] = CString::new(s.as_str()).unwrap_or_default(),
                Start::None => {}
            }
        }
        self.model.initial_outputs(&mut self.values);
    }

    // ---------------------------------------------------------------------------------
    // logging and errors

    pub fn log(&self, status: Status, msg: &str) {
        emit(&self.log, &self.debug, status, msg);
    }

    /// Log an error; the instance is Terminated afterwards (see the module doc).
    pub fn error(&mut self, msg: &str) -> Status {
        self.log(Status::Error, msg);
        if self.state != LifeState::Fatal {
            self.state = LifeState::Terminated;
        }
        Status::Error
    }

    /// A panic was caught: log it, and only FreeInstance remains.
    pub fn fatal(&mut self, msg: &str) -> Status {
        self.log(Status::Fatal, msg);
        self.state = LifeState::Fatal;
        Status::Fatal
    }

    /// Check the state machine; on failure log "illegal call sequence" and return false.
    pub fn check(&mut self, call: Call, fname: &str) -> bool {
        if call.allowed_in(self.state) {
            return true;
        }
        let msg = if call == Call::CancelStep {
            format!(
                "{fname}: illegal call sequence: {} runs synchronously, no step is in progress to cancel (state {:?})",
                self.name, self.state
            )
        } else {
            format!("{fname}: illegal call sequence: not allowed in state {:?}", self.state)
        };
        if self.state == LifeState::Fatal {
            self.log(Status::Error, &msg);
        } else {
            self.error(&msg);
        }
        false
    }

    /// Run a model function with the values and the environment.
    fn with_model<R>(&mut self, f: impl FnOnce(&mut dyn Model, &mut Values, &Env) -> R) -> R {
        let (log, debug) = (&self.log, &self.debug);
        let warned = std::cell::Cell::new(false);
        let emit = |s: Status, m: &str| {
            warned.set(warned.get() || s == Status::Warning);
            emit(log, debug, s, m)
        };
        let env = Env {
            resources: self.resources.as_deref(),
            log: &emit,
            verbose: verbose(debug),
        };
        let r = f(self.model.as_mut(), &mut self.values, &env);
        self.model_warned = warned.get();
        r
    }

    /// fmi2Ok, or fmi2Warning when the model warned in the call.
    fn ok_or_warning(&self) -> Status {
        if self.model_warned {
            Status::Warning
        } else {
            Status::Ok
        }
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        if !self.check(Call::SetDebugLogging, "fmi2SetDebugLogging") {
            return Status::Error;
        }
        if let Some(c) = categories.iter().find(|c| !LOG_CATEGORIES.iter().any(|(n, _)| n == c)) {
            return self.error(&format!("fmi2SetDebugLogging: unknown log category {c:?}"));
        }
        self.debug = on.then(|| categories.to_vec());
        Status::Ok
    }

    // ---------------------------------------------------------------------------------
    // life cycle

    pub fn setup_experiment(&mut self, tol: Option<f64>, start: f64, stop: Option<f64>) -> Status {
        let f = "fmi2SetupExperiment";
        if !self.check(Call::SetupExperiment, f) {
            return Status::Error;
        }
        if !start.is_finite() {
            return self.error(&format!("{f}: start time {start} is not finite"));
        }
        if let Some(t) = tol.filter(|t| !(t.is_finite() && *t >= 0.0)) {
            return self.error(&format!("{f}: tolerance {t} must be finite and >= 0"));
        }
        if let Some(s) = stop.filter(|s| !(s.is_finite() && *s >= start)) {
            return self.error(&format!("{f}: stop time {s} must be finite and >= the start time {start}"));
        }
        self.start_time = start;
        self.time = start;
        self.stop_time = stop;
        self.log(Status::Ok, &format!("{f}: start {start}, stop {stop:?}"));
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        if !self.check(Call::EnterInitializationMode, "fmi2EnterInitializationMode") {
            return Status::Error;
        }
        self.time = self.start_time;
        self.state = LifeState::InitializationMode;
        self.log(Status::Ok, "fmi2EnterInitializationMode");
        Status::Ok
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        let f = "fmi2ExitInitializationMode";
        if !self.check(Call::ExitInitializationMode, f) {
            return Status::Error;
        }
        let r = self.with_model(|m, v, env| m.build(v, env).and_then(|()| m.initialize(v, env)));
        if let Err(e) = r {
            return self.error(&format!("{f}: {e}"));
        }
        self.state = LifeState::StepComplete;
        self.log(Status::Ok, &format!("{f}: {} initialised at t = {}", self.name, self.time));
        self.ok_or_warning()
    }

    pub fn terminate(&mut self) -> Status {
        if !self.check(Call::Terminate, "fmi2Terminate") {
            return Status::Error;
        }
        self.state = LifeState::Terminated;
        self.log(Status::Ok, &format!("fmi2Terminate at t = {}", self.time));
        Status::Ok
    }

    pub fn reset(&mut self) -> Status {
        if !self.check(Call::Reset, "fmi2Reset") {
            return Status::Error;
        }
        self.state = LifeState::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.last_h = 0.0;
        self.model.reset();
        self.set_start_values();
        self.log(Status::Ok, "fmi2Reset");
        Status::Ok
    }

    // ---------------------------------------------------------------------------------
    // stepping

    pub fn do_step(&mut self, t: f64, h: f64, _no_set_prior: bool) -> Status {
        let f = "fmi2DoStep";
        if !self.check(Call::DoStep, f) {
            return Status::Error;
        }
        if !(h > 0.0 && h.is_finite()) {
            return self.error(&format!("{f}: communication step size {h} must be > 0 and finite"));
        }
        let tol = 1e-9 * self.time.abs().max(1.0);
        if !t.is_finite() || (t - self.time).abs() > tol {
            return self.error(&format!(
                "{f}: communication point {t} does not match the instance's time {} (the end of the last step)",
                self.time
            ));
        }
        if let Some(stop) = self.stop_time.filter(|s| t + h > s + 1e-9 * s.abs().max(1.0)) {
            return self.error(&format!("{f}: the step to {} passes the stop time {stop}", t + h));
        }
        match self.with_model(|m, v, env| m.do_step(v, h, env)) {
            Ok(summary) => {
                self.time = t + h;
                self.last_h = h;
                if let Some(summary) = summary {
                    self.log(Status::Ok, &format!("{f}(t = {t}, h = {h}): {summary}"));
                }
                self.ok_or_warning()
            }
            Err(e) => {
                self.log(Status::Discard, &format!("{f} at t = {t}: {e}; the step was not taken"));
                self.state = LifeState::StepFailed;
                Status::Discard
            }
        }
    }

    pub fn cancel_step(&mut self) -> Status {
        self.check(Call::CancelStep, "fmi2CancelStep");
        Status::Error
    }

    // ---------------------------------------------------------------------------------
    // get and set

    /// Check the value references of a get/set of type `ty`.
    fn lookup(&mut self, fname: &str, vrs: &[u32], ty: Type) -> Option<Vec<usize>> {
        let mut out = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            match self.table.get(vr) {
                Some(v) if v.ty == ty => out.push(vr as usize),
                Some(v) => {
                    let msg = format!("{fname}: value reference {vr} is {} ({:?}), not a {ty:?}", v.name, v.ty);
                    self.error(&msg);
                    return None;
                }
                None => {
                    self.error(&format!("{fname}: unknown value reference {vr}"));
                    return None;
                }
            }
        }
        Some(out)
    }

    fn before_get(&mut self, fname: &str, vrs: &[u32], ty: Type) -> Option<Vec<usize>> {
        if !self.check(Call::Get, fname) {
            return None;
        }
        let ix = self.lookup(fname, vrs, ty)?;
        // in Initialization Mode the outputs are computed from the values set so far; a get of
        // parameters and inputs alone reads them back, so that a combination still to be
        // completed by later sets is left to fmi2ExitInitializationMode
        let outputs = || {
            ix.iter()
                .any(|&i| self.table.get(i as u32).is_some_and(|v| v.causality == Causality::Output))
        };
        if self.state == LifeState::InitializationMode && outputs() {
            if let Err(e) = self.with_model(|m, v, env| m.initialize(v, env)) {
                self.error(&format!("{fname}: {e}"));
                return None;
            }
        }
        Some(ix)
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        let Some(ix) = self.before_get("fmi2GetReal", vrs, Type::Real) else {
            return Status::Error;
        };
        for (i, o) in ix.iter().zip(out.iter_mut()) {
            *o = self.values.reals[*i];
        }
        Status::Ok
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        let Some(ix) = self.before_get("fmi2GetInteger", vrs, Type::Integer) else {
            return Status::Error;
        };
        for (i, o) in ix.iter().zip(out.iter_mut()) {
            *o = self.values.ints[*i];
        }
        Status::Ok
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Status {
        let Some(ix) = self.before_get("fmi2GetBoolean", vrs, Type::Boolean) else {
            return Status::Error;
        };
        for (i, o) in ix.iter().zip(out.iter_mut()) {
            *o = self.values.bools[*i];
        }
        Status::Ok
    }

    /// The string values (pointers stay valid until the next call that changes them).
    pub fn get_string(&mut self, vrs: &[u32]) -> Option<Vec<&CString>> {
        let ix = self.before_get("fmi2GetString", vrs, Type::String)?;
        Some(ix.iter().map(|&i| &self.values.strings[i]).collect())
    }

    /// Why variable `v` may not be set in `state`, if it may not.
    fn not_settable(v: &Var, state: LifeState) -> Option<String> {
        match v.causality {
            Causality::Output => Some("it is an output".into()),
            Causality::Input => None,
            Causality::Parameter => (v.variability == Variability::Fixed
                && !matches!(state, LifeState::Instantiated | LifeState::InitializationMode))
            .then(|| format!("it is a fixed parameter and the instance is in state {state:?}")),
        }
    }

    /// The body of every setter: check the state, the value references, each variable and
    /// value, then the parameters with the model (ecam-core's validation); a refused call
    /// changes nothing.
    fn set<T>(
        &mut self,
        fname: &str,
        vrs: &[u32],
        vals: &[T],
        ty: Type,
        check: impl Fn(&Var, &T) -> Result<(), ValueError>,
        write: impl Fn(&mut Values, usize, &T),
    ) -> Status {
        if !self.check(Call::Set, fname) {
            return Status::Error;
        }
        let Some(ix) = self.lookup(fname, vrs, ty) else {
            return Status::Error;
        };
        let mut params = vec![];
        for (&i, x) in ix.iter().zip(vals) {
            let v = &self.table.vars[i];
            if let Some(why) = Self::not_settable(v, self.state) {
                return self.error(&format!("{fname}: cannot set {} (value reference {}): {why}", v.name, v.vr));
            }
            match check(v, x) {
                Ok(()) => {}
                Err(ValueError::Null) => return self.error(&format!("{fname}: {}: {}", v.name, ValueError::Null)),
                Err(why) => return self.error(&format!("{fname}: {} = {why}", v.name)),
            }
            if v.causality == Causality::Parameter {
                params.push(i);
            }
        }
        if params.is_empty() {
            for (&i, x) in ix.iter().zip(vals) {
                write(&mut self.values, i, x);
            }
            self.model.inputs_changed();
            return Status::Ok;
        }
        let mut trial = self.values.clone();
        for (&i, x) in ix.iter().zip(vals) {
            write(&mut trial, i, x);
        }
        if let Err(e) = self.model.check_parameters(&trial, &params) {
            return self.error(&format!("{fname}: {e}"));
        }
        self.values = trial;
        self.model.parameters_changed();
        Status::Ok
    }

    pub fn set_real(&mut self, vrs: &[u32], vals: &[f64]) -> Status {
        let check = |v: &Var, x: &f64| check_number(v, *x);
        self.set("fmi2SetReal", vrs, vals, Type::Real, check, |v, i, x| v.reals[i] = *x)
    }

    pub fn set_integer(&mut self, vrs: &[u32], vals: &[i32]) -> Status {
        let check = |v: &Var, x: &i32| check_number(v, *x as f64);
        self.set("fmi2SetInteger", vrs, vals, Type::Integer, check, |v, i, x| v.ints[i] = *x)
    }

    pub fn set_boolean(&mut self, vrs: &[u32], vals: &[bool]) -> Status {
        self.set("fmi2SetBoolean", vrs, vals, Type::Boolean, |_, _| Ok(()), |v, i, x| v.bools[i] = *x)
    }

    /// `vals[k]` is None for a NULL string pointer.
    pub fn set_string(&mut self, vrs: &[u32], vals: &[Option<String>]) -> Status {
        let check = |_: &Var, x: &Option<String>| x.as_ref().map(|_| ()).ok_or(ValueError::Null);
        let write =
            |v: &mut Values, i: usize, x: &Option<String>| v.strings[i] = CString::new(x.clone().unwrap_or_default()).unwrap_or_default();
        self.set("fmi2SetString", vrs, vals, Type::String, check, write)
    }

    // ---------------------------------------------------------------------------------
    // status

    pub fn get_status(&mut self, fname: &str, kind: StatusKind) -> (Status, StatusValue) {
        if !self.check(Call::GetStatus, fname) {
            return (Status::Error, StatusValue::None);
        }
        match (fname, kind) {
            ("fmi2GetRealStatus", StatusKind::LastSuccessfulTime) => (Status::Ok, StatusValue::Real(self.time)),
            ("fmi2GetBooleanStatus", StatusKind::Terminated) => (
                Status::Ok,
                StatusValue::Boolean(matches!(self.state, LifeState::StepFailed | LifeState::Terminated)),
            ),
            _ => {
                let msg = format!(
                    "{fname}({kind:?}): not available: {} runs synchronously (fmi2DoStep never returns fmi2Pending)",
                    self.name
                );
                // a routine answer, not a fault: information (sent with debug logging only)
                self.log(Status::Ok, &msg);
                (Status::Discard, StatusValue::None)
            }
        }
    }

    pub fn directional_derivative(&mut self) -> Status {
        if !self.check(Call::DirectionalDerivative, "fmi2GetDirectionalDerivative") {
            return Status::Error;
        }
        self.error("fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=\"false\")")
    }
}

mod states;
pub use states::StateId;

#[cfg(test)]
mod tests;
