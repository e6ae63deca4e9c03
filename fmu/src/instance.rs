//! One FMU instance: the FMI 2.0 Co-Simulation state machine, the variable values and the
//! model behind them (the ecam-core controller or the vehicle plant). Nothing here knows
//! about C pointers: [`crate::ffi`] converts them to slices and strings.
//!
//! State machine (FMI 2.0 CS, as in the standard and its reference FMUs; a synchronous FMU,
//! so never StepInProgress):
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
//! | FMU-state functions, Reset, FreeInstance | any live state |
//!
//! Anything else is logged as an illegal call sequence and returns fmi2Error. After fmi2Error
//! the instance is Terminated (Get*, the FMU-state functions, Reset and FreeInstance remain);
//! after fmi2Fatal (a panic) only FreeInstance.

use crate::snapshot::{Snapshot, SnapshotError};
use crate::variables::{Causality, FmuKind, Start, Table, Type, Variability, N_OBS};
use ecam_core::model::{AnyModel, ModelKind, VehicleModel};
use ecam_core::mpc::{Controller, ControllerMemory, MpcSettings, StepOutput};
use ecam_core::scene::{Boundary, ChargeParams, EgoBody, Obstacle, Road, Side};
use std::ffi::CString;
use std::path::PathBuf;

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
            Call::Get => matches!(s, InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated),
            Call::Set => matches!(s, Instantiated | InitializationMode | StepComplete),
            Call::GetStatus => matches!(s, StepComplete | StepFailed | Terminated),
            Call::StateFunctions | Call::Reset | Call::SetDebugLogging => s != Fatal,
            Call::DirectionalDerivative => matches!(s, InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated),
        }
    }
}

/// Where log messages go: (status, category, message).
pub type LogFn = Box<dyn Fn(Status, &str, &str) + Send>;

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

/// Magic number at the start of every instance (catches some stale or foreign pointers).
pub const MAGIC: u64 = 0xecac_0f00_2000_0001;

/// One FMU instance.
pub struct Instance {
    pub magic: u64,
    pub kind: FmuKind,
    pub name: String,
    table: &'static Table,
    log: LogFn,
    logging_on: bool,
    resources: Option<PathBuf>,
    pub state: LifeState,
    /// Current communication point.
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// Values by value reference (only the slot of the variable's type is meaningful).
    pub reals: Vec<f64>,
    pub ints: Vec<i32>,
    pub bools: Vec<bool>,
    pub strings: Vec<CString>,
    /// The controller (built at the end of initialisation from the parameters).
    ctrl: Option<Controller>,
    /// A fresh controller's memory (restored before each tentative solve in initialization mode).
    mem0: Option<ControllerMemory>,
    /// compensate_lag: whether the outputs of initialization mode must be recomputed.
    init_dirty: bool,
    /// The vehicle model and state.
    plant: Option<AnyModel>,
    pub z: Vec<f64>,
    warned_dt: bool,
    /// Last step size (s).
    pub last_h: f64,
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

/// Why `fmi2Instantiate` failed (logged by the caller, which then returns NULL).
#[derive(Debug, PartialEq, Eq)]
pub struct InstantiateError(pub String);

/// Decode a `file://` URI (percent-encoded) to a path. Accepts `file:///p`, `file://localhost/p`,
/// `file:/p`; anything else is an error.
pub fn uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let rest = if let Some(r) = uri.strip_prefix("file://localhost/") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:///") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:/") {
        format!("/{r}")
    } else {
        return Err(format!("resource location {uri:?} is not a file:// URI"));
    };
    let b = rest.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                Some(v) => {
                    out.push(v);
                    i += 3;
                }
                None => return Err(format!("resource location {uri:?}: bad percent escape at byte {i}")),
            }
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    let s = String::from_utf8(out).map_err(|_| format!("resource location {uri:?} is not UTF-8 after decoding"))?;
    Ok(PathBuf::from(s))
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
            return Err(InstantiateError("fmi2Instantiate: the instance name is empty".into()));
        }
        let kind = FmuKind::from_guid(guid).ok_or_else(|| {
            InstantiateError(format!(
                "fmi2Instantiate: GUID {guid:?} matches neither {} ({}) nor {} ({})",
                FmuKind::Controller.model_identifier(),
                FmuKind::Controller.guid(),
                FmuKind::Vehicle.model_identifier(),
                FmuKind::Vehicle.guid()
            ))
        })?;
        if !cosimulation {
            return Err(InstantiateError(format!(
                "fmi2Instantiate: {} is a Co-Simulation FMU; fmi2ModelExchange is not supported",
                kind.model_identifier()
            )));
        }
        let resources = match resource_location {
            None | Some("") => None,
            Some(uri) => Some(uri_to_path(uri).map_err(|e| InstantiateError(format!("fmi2Instantiate: {e}")))?),
        };
        let table = kind.table();
        let n = table.vars.len();
        let mut inst = Instance {
            magic: MAGIC,
            kind,
            name: name.to_string(),
            table,
            log,
            logging_on,
            resources,
            state: LifeState::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            reals: vec![0.0; n],
            ints: vec![0; n],
            bools: vec![false; n],
            strings: vec![CString::default(); n],
            ctrl: None,
            mem0: None,
            init_dirty: true,
            plant: None,
            z: vec![],
            warned_dt: false,
            last_h: 0.0,
        };
        inst.set_start_values();
        Ok(inst)
    }

    pub fn table(&self) -> &'static Table {
        self.table
    }

    fn set_start_values(&mut self) {
        for (i, v) in self.table.vars.iter().enumerate() {
            match &v.start {
                Start::Real(x) => self.reals[i] = *x,
                Start::Integer(x) => self.ints[i] = *x,
                Start::Boolean(x) => self.bools[i] = *x,
                Start::String(s) => self.strings[i] = CString::new(s.as_str()).unwrap_or_default(),
                Start::None => {
                    self.reals[i] = 0.0;
                    self.ints[i] = 0;
                    self.bools[i] = false;
                }
            }
        }
        if self.kind == FmuKind::Controller {
            self.ints[self.table.ctrl.status] = -1;
        }
    }

    // ---------------------------------------------------------------------------------
    // logging and errors

    pub fn log(&self, status: Status, msg: &str) {
        let cat = match status {
            Status::Ok | Status::Pending => "logAll",
            Status::Warning => "logStatusWarning",
            _ => "logStatusError",
        };
        if status >= Status::Warning || self.logging_on {
            (self.log)(status, cat, msg);
        }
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
            true
        } else {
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
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        if !self.check(Call::SetDebugLogging, "fmi2SetDebugLogging") {
            return Status::Error;
        }
        for c in categories {
            if !crate::variables::LOG_CATEGORIES.iter().any(|(n, _)| n == c) {
                return self.error(&format!("fmi2SetDebugLogging: unknown log category {c:?}"));
            }
        }
        self.logging_on = on;
        Status::Ok
    }

    // ---------------------------------------------------------------------------------
    // life cycle

    pub fn setup_experiment(&mut self, tol: Option<f64>, start: f64, stop: Option<f64>) -> Status {
        if !self.check(Call::SetupExperiment, "fmi2SetupExperiment") {
            return Status::Error;
        }
        if !start.is_finite() {
            return self.error(&format!("fmi2SetupExperiment: start time {start} is not finite"));
        }
        if let Some(t) = tol {
            if !(t.is_finite() && t >= 0.0) {
                return self.error(&format!("fmi2SetupExperiment: tolerance {t} must be finite and >= 0"));
            }
        }
        if let Some(s) = stop {
            if !(s.is_finite() && s >= start) {
                return self.error(&format!(
                    "fmi2SetupExperiment: stop time {s} must be finite and >= the start time {start}"
                ));
            }
        }
        self.start_time = start;
        self.time = start;
        self.stop_time = stop;
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        if !self.check(Call::EnterInitializationMode, "fmi2EnterInitializationMode") {
            return Status::Error;
        }
        self.time = self.start_time;
        self.state = LifeState::InitializationMode;
        self.init_dirty = true;
        Status::Ok
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        if !self.check(Call::ExitInitializationMode, "fmi2ExitInitializationMode") {
            return Status::Error;
        }
        if let Err(e) = self.build() {
            return self.error(&format!("fmi2ExitInitializationMode: {e}"));
        }
        if let Err(e) = self.refresh_init() {
            return self.error(&format!("fmi2ExitInitializationMode: {e}"));
        }
        self.state = LifeState::StepComplete;
        self.log(Status::Ok, &format!("{}: initialised at t = {}", self.name, self.time));
        Status::Ok
    }

    pub fn terminate(&mut self) -> Status {
        if !self.check(Call::Terminate, "fmi2Terminate") {
            return Status::Error;
        }
        self.state = LifeState::Terminated;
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
        self.ctrl = None;
        self.mem0 = None;
        self.plant = None;
        self.z.clear();
        self.init_dirty = true;
        self.warned_dt = false;
        self.last_h = 0.0;
        self.set_start_values();
        Status::Ok
    }

    // ---------------------------------------------------------------------------------
    // building the model from the parameters

    fn model_of(&self, code: i32) -> Result<AnyModel, String> {
        match code {
            0 => Ok(AnyModel::default_of(ModelKind::Unicycle)),
            1 => Ok(AnyModel::default_of(ModelKind::Bicycle)),
            o => Err(format!("model = {o}: expected 0 (unicycle) or 1 (bicycle)")),
        }
    }

    fn road(&self) -> Result<Road, String> {
        let ix = &self.table.ctrl;
        let file = self.strings[ix.road_file].to_string_lossy().into_owned();
        let mut road = if file.is_empty() {
            Road::new("fmu", vec![]).map_err(|e| e.to_string())?
        } else {
            let p = PathBuf::from(&file);
            let path = if p.is_absolute() {
                p
            } else {
                match &self.resources {
                    Some(r) => r.join(p),
                    None => {
                        return Err(format!(
                            "road_file = {file:?} is relative, but the importer gave no resource location"
                        ))
                    }
                }
            };
            Road::from_file(&path).map_err(|e| format!("road_file = {file:?}: {e}"))?
        };
        for (l, li) in ix.lines.iter().enumerate() {
            if !self.bools[li[0]] {
                continue;
            }
            let a = [self.reals[li[1]], self.reals[li[2]]];
            let b = [self.reals[li[3]], self.reals[li[4]]];
            if a == b {
                return Err(format!("road.line{l}: points a and b coincide ({a:?})"));
            }
            road.boundaries.push(Boundary::Line {
                a,
                b,
                offroad: if self.bools[li[5]] { Side::Left } else { Side::Right },
            });
        }
        road.prepare();
        Ok(road)
    }

    /// Settings, body and road of the controller from the parameters.
    pub fn controller_config(&self) -> Result<(AnyModel, MpcSettings, EgoBody, Road), String> {
        let ix = &self.table.ctrl;
        let model = self.model_of(self.ints[ix.model])?;
        let lambda = self.reals[ix.lambda];
        let settings = MpcSettings {
            horizon: self.ints[ix.horizon].max(0) as usize,
            dt: self.reals[ix.dt],
            max_iter: self.ints[ix.max_iter].max(0) as usize,
            time_limit: self.reals[ix.time_limit],
            penalty_weight: self.reals[ix.penalty_weight],
            input_weight: self.reals[ix.input_weight],
            multi_start: self.bools[ix.multi_start],
            charges: ChargeParams {
                lambda_ego: lambda,
                lambda_obstacle: lambda,
                lambda_road: lambda,
                q_driver: if self.bools[ix.protection] { self.reals[ix.q] } else { 0.0 },
                w_obstacle: self.reals[ix.w_obstacle],
                w_road: self.reals[ix.w_road],
                ..ChargeParams::default()
            },
            ..MpcSettings::default()
        };
        settings.validate().map_err(|e| e.to_string())?;
        let body = EgoBody {
            length: self.reals[ix.ego_length],
            width: self.reals[ix.ego_width],
            ..EgoBody::default()
        };
        Ok((model, settings, body, self.road()?))
    }

    /// Build the controller or the plant from the parameters (if not built yet).
    fn build(&mut self) -> Result<(), String> {
        match self.kind {
            FmuKind::Controller => {
                if self.ctrl.is_none() {
                    let (model, settings, body, road) = self.controller_config()?;
                    let c = Controller::new(model, settings, body, road).map_err(|e| e.to_string())?;
                    self.mem0 = Some(c.memory());
                    self.ctrl = Some(c);
                }
            }
            FmuKind::Vehicle => {
                if self.plant.is_none() {
                    let m = self.model_of(self.ints[self.table.veh.model])?;
                    self.z = vec![0.0; m.nx()];
                    self.plant = Some(m);
                }
            }
        }
        Ok(())
    }

    /// In initialization mode: make the outputs consistent with the parameters and inputs
    /// (vehicle: the initial state; controller with compensate_lag: the first control).
    fn refresh_init(&mut self) -> Result<(), String> {
        if self.state != LifeState::InitializationMode {
            return Ok(());
        }
        match self.kind {
            FmuKind::Vehicle => {
                self.build()?;
                let v = &self.table.veh;
                let n = self.z.len();
                for i in 0..n {
                    self.z[i] = self.reals[v.x0[i]];
                }
                self.write_vehicle_outputs();
            }
            FmuKind::Controller => {
                if self.bools[self.table.ctrl.compensate_lag] && self.init_dirty {
                    self.build()?;
                    if let (Some(c), Some(m)) = (self.ctrl.as_mut(), self.mem0.as_ref()) {
                        c.restore_memory(m).map_err(|e| e.to_string())?;
                    }
                    let (x0, obs) = self.controller_inputs();
                    self.solve(&x0, &obs)?;
                    self.init_dirty = false;
                }
            }
        }
        Ok(())
    }

    fn write_vehicle_outputs(&mut self) {
        let v = &self.table.veh;
        for i in 0..6 {
            self.reals[v.x[i]] = self.z.get(i).copied().unwrap_or(0.0);
        }
    }

    /// The ego state (model's length) and the active obstacles from the inputs.
    fn controller_inputs(&self) -> (Vec<f64>, Vec<Obstacle>) {
        let ix = &self.table.ctrl;
        let nx = self.ctrl.as_ref().map(|c| c.model().nx()).unwrap_or(4);
        let x0: Vec<f64> = ix.ego[..nx].iter().map(|&i| self.reals[i]).collect();
        let mut obs = Vec::with_capacity(N_OBS);
        for o in &ix.obs {
            if self.bools[o[9]] {
                obs.push(Obstacle {
                    state: [self.reals[o[0]], self.reals[o[1]], self.reals[o[2]], self.reals[o[3]]],
                    inputs: [self.reals[o[4]], self.reals[o[5]]],
                    length: self.reals[o[6]],
                    width: self.reals[o[7]],
                    weight: self.reals[o[8]],
                });
            }
        }
        for o in &ix.others {
            if self.bools[o[6]] {
                obs.push(Obstacle {
                    state: [self.reals[o[0]], self.reals[o[1]], self.reals[o[2]], self.reals[o[3]]],
                    inputs: [self.reals[o[4]], self.reals[o[5]]],
                    length: self.reals[ix.ego_length],
                    width: self.reals[ix.ego_width],
                    weight: 1.0,
                });
            }
        }
        (x0, obs)
    }

    /// One MPC step; writes the outputs.
    fn solve(&mut self, x0: &[f64], obs: &[Obstacle]) -> Result<(), String> {
        let c = self.ctrl.as_mut().ok_or("the controller is not built")?;
        let out = c.step(x0, obs).map_err(|e| e.to_string())?;
        let bicycle = c.model().kind() == ModelKind::Bicycle;
        self.write_controller_outputs(&out, bicycle);
        Ok(())
    }

    fn write_controller_outputs(&mut self, out: &StepOutput, bicycle: bool) {
        let ix = &self.table.ctrl;
        let (a, b) = if bicycle { (2, 0) } else { (0, 2) };
        self.reals[ix.u[a]] = out.u[0];
        self.reals[ix.u[a + 1]] = out.u[1];
        self.reals[ix.u[b]] = 0.0;
        self.reals[ix.u[b + 1]] = 0.0;
        for i in 0..6 {
            self.reals[ix.pred[i]] = out.next_state.get(i).copied().unwrap_or(0.0);
        }
        self.reals[ix.energy] = out.energy;
        self.reals[ix.energy_next] = out.energy_next;
        self.reals[ix.cost] = out.cost;
        self.ints[ix.status] = out.status.code();
        self.ints[ix.iterations] = out.iterations as i32;
        self.reals[ix.solve_time] = out.solve_time;
        self.bools[ix.predicted_collision] = out.predicted_collision;
    }

    // ---------------------------------------------------------------------------------
    // stepping

    pub fn do_step(&mut self, t: f64, h: f64, _no_set_prior: bool) -> Status {
        if !self.check(Call::DoStep, "fmi2DoStep") {
            return Status::Error;
        }
        if !(h > 0.0 && h.is_finite()) {
            return self.error(&format!("fmi2DoStep: communication step size {h} must be > 0 and finite"));
        }
        let tol = 1e-9 * self.time.abs().max(1.0);
        if !t.is_finite() || (t - self.time).abs() > tol {
            return self.error(&format!(
                "fmi2DoStep: communication point {t} does not match the instance's time {} (the end of the last step)",
                self.time
            ));
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop + 1e-9 * stop.abs().max(1.0) {
                return self.error(&format!("fmi2DoStep: the step to {} passes the stop time {stop}", t + h));
            }
        }
        let r = match self.kind {
            FmuKind::Controller => self.step_controller(h),
            FmuKind::Vehicle => self.step_vehicle(h),
        };
        match r {
            Ok(()) => {
                self.time = t + h;
                self.last_h = h;
                Status::Ok
            }
            Err(e) => {
                self.log(Status::Discard, &format!("fmi2DoStep at t = {t}: {e}; the step was not taken"));
                self.state = LifeState::StepFailed;
                Status::Discard
            }
        }
    }

    fn step_controller(&mut self, h: f64) -> Result<(), String> {
        let ix = &self.table.ctrl;
        let dt = self.reals[ix.dt];
        if !self.warned_dt && (h - dt).abs() > 1e-12 * dt.max(1.0) {
            self.warned_dt = true;
            self.log(
                Status::Warning,
                &format!("fmi2DoStep: the communication step {h} s differs from the MPC step T = {dt} s: one MPC step is taken per communication step"),
            );
        }
        let (mut x0, mut obs) = self.controller_inputs();
        if self.bools[ix.compensate_lag] {
            // predict the ego under the control being applied now, and the obstacles, to t + h
            let c = self.ctrl.as_ref().ok_or("the controller is not built")?;
            let bicycle = c.model().kind() == ModelKind::Bicycle;
            let u = if bicycle {
                [self.reals[ix.u[2]], self.reals[ix.u[3]]]
            } else {
                [self.reals[ix.u[0]], self.reals[ix.u[1]]]
            };
            let n = self.ints[ix.substeps].max(1) as usize;
            c.model().rk4(&mut x0, &u, h, n);
            for o in obs.iter_mut() {
                o.advance(h, n);
            }
        }
        self.solve(&x0, &obs)
    }

    fn step_vehicle(&mut self, h: f64) -> Result<(), String> {
        let v = &self.table.veh;
        let m = self.plant.as_ref().ok_or("the vehicle is not built")?;
        let u = match m.kind() {
            ModelKind::Unicycle => [self.reals[v.u[0]], self.reals[v.u[1]]],
            ModelKind::Bicycle => [self.reals[v.u[2]], self.reals[v.u[3]]],
        };
        let mut z = self.z.clone();
        m.rk4(&mut z, &u, h, self.ints[v.substeps].max(1) as usize);
        if let Some(i) = z.iter().position(|x| !x.is_finite()) {
            return Err(format!("the state became non-finite ({} = {})", m.state_names()[i], z[i]));
        }
        self.z = z;
        self.write_vehicle_outputs();
        Ok(())
    }

    pub fn cancel_step(&mut self) -> Status {
        self.check(Call::CancelStep, "fmi2CancelStep");
        Status::Error
    }

    // ---------------------------------------------------------------------------------
    // get and set

    /// Check the value references of a get/set of type `ty`; returns the indices.
    fn lookup(&mut self, fname: &str, vrs: &[u32], ty: Type) -> Option<Vec<usize>> {
        let mut out = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            match self.table.get(vr) {
                Some(v) if v.ty == ty => out.push(vr as usize),
                Some(v) => {
                    self.error(&format!("{fname}: value reference {vr} is {} ({:?}), not a {ty:?}", v.name, v.ty));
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

    fn before_get(&mut self, fname: &str) -> bool {
        if !self.check(Call::Get, fname) {
            return false;
        }
        if let Err(e) = self.refresh_init() {
            self.error(&format!("{fname}: {e}"));
            return false;
        }
        true
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        if !self.before_get("fmi2GetReal") {
            return Status::Error;
        }
        // fast path: no allocation
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            match self.table.get(vr) {
                Some(v) if v.ty == Type::Real => *o = self.reals[vr as usize],
                _ => {
                    self.lookup("fmi2GetReal", &[vr], Type::Real);
                    return Status::Error;
                }
            }
        }
        Status::Ok
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        if !self.before_get("fmi2GetInteger") {
            return Status::Error;
        }
        let Some(ix) = self.lookup("fmi2GetInteger", vrs, Type::Integer) else {
            return Status::Error;
        };
        for (i, o) in ix.iter().zip(out.iter_mut()) {
            *o = self.ints[*i];
        }
        Status::Ok
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Status {
        if !self.before_get("fmi2GetBoolean") {
            return Status::Error;
        }
        let Some(ix) = self.lookup("fmi2GetBoolean", vrs, Type::Boolean) else {
            return Status::Error;
        };
        for (i, o) in ix.iter().zip(out.iter_mut()) {
            *o = self.bools[*i];
        }
        Status::Ok
    }

    /// The string values (pointers stay valid until the next call that changes them).
    pub fn get_string(&mut self, vrs: &[u32]) -> Option<Vec<&CString>> {
        if !self.before_get("fmi2GetString") {
            return None;
        }
        let ix = self.lookup("fmi2GetString", vrs, Type::String)?;
        Some(ix.iter().map(|&i| &self.strings[i]).collect())
    }

    /// Whether variable `i` may be set now.
    fn settable(&mut self, fname: &str, i: usize) -> bool {
        let v = &self.table.vars[i];
        let ok = match v.causality {
            Causality::Output => false,
            Causality::Input => true,
            Causality::Parameter => {
                v.variability != Variability::Fixed || matches!(self.state, LifeState::Instantiated | LifeState::InitializationMode)
            }
        };
        if !ok {
            let why = if v.causality == Causality::Output {
                "it is an output".to_string()
            } else {
                format!("it is a fixed parameter and the instance is in state {:?}", self.state)
            };
            self.error(&format!("{fname}: cannot set {} (value reference {}): {why}", v.name, v.vr));
        }
        ok
    }

    fn range_ok(&mut self, fname: &str, i: usize, x: f64) -> bool {
        let v = &self.table.vars[i];
        let lo = v.min.unwrap_or(f64::NEG_INFINITY);
        let hi = v.max.unwrap_or(f64::INFINITY);
        if !x.is_finite() {
            self.error(&format!("{fname}: {} = {x}: must be finite", v.name));
            false
        } else if x < lo || x > hi {
            self.error(&format!("{fname}: {} = {x}: outside [{lo}, {hi}]", v.name));
            false
        } else {
            true
        }
    }

    fn after_set(&mut self, changed_param: bool) {
        if changed_param {
            // the model is rebuilt from the parameters at the end of initialisation
            self.ctrl = None;
            self.mem0 = None;
            self.plant = None;
        }
        self.init_dirty = true;
    }

    pub fn set_real(&mut self, vrs: &[u32], vals: &[f64]) -> Status {
        if !self.check(Call::Set, "fmi2SetReal") {
            return Status::Error;
        }
        let Some(ix) = self.lookup("fmi2SetReal", vrs, Type::Real) else {
            return Status::Error;
        };
        // validate all first, then write (a failed call changes nothing)
        let mut param = false;
        for (&i, &x) in ix.iter().zip(vals) {
            if !self.settable("fmi2SetReal", i) || !self.range_ok("fmi2SetReal", i, x) {
                return Status::Error;
            }
            param |= self.table.vars[i].causality == Causality::Parameter;
        }
        for (&i, &x) in ix.iter().zip(vals) {
            self.reals[i] = x;
        }
        self.after_set(param);
        Status::Ok
    }

    pub fn set_integer(&mut self, vrs: &[u32], vals: &[i32]) -> Status {
        if !self.check(Call::Set, "fmi2SetInteger") {
            return Status::Error;
        }
        let Some(ix) = self.lookup("fmi2SetInteger", vrs, Type::Integer) else {
            return Status::Error;
        };
        let mut param = false;
        for (&i, &x) in ix.iter().zip(vals) {
            if !self.settable("fmi2SetInteger", i) || !self.range_ok("fmi2SetInteger", i, x as f64) {
                return Status::Error;
            }
            param |= self.table.vars[i].causality == Causality::Parameter;
        }
        for (&i, &x) in ix.iter().zip(vals) {
            self.ints[i] = x;
        }
        self.after_set(param);
        Status::Ok
    }

    pub fn set_boolean(&mut self, vrs: &[u32], vals: &[bool]) -> Status {
        if !self.check(Call::Set, "fmi2SetBoolean") {
            return Status::Error;
        }
        let Some(ix) = self.lookup("fmi2SetBoolean", vrs, Type::Boolean) else {
            return Status::Error;
        };
        let mut param = false;
        for &i in &ix {
            if !self.settable("fmi2SetBoolean", i) {
                return Status::Error;
            }
            param |= self.table.vars[i].causality == Causality::Parameter;
        }
        for (&i, &x) in ix.iter().zip(vals) {
            self.bools[i] = x;
        }
        self.after_set(param);
        Status::Ok
    }

    /// `vals[k]` is None for a NULL string pointer.
    pub fn set_string(&mut self, vrs: &[u32], vals: &[Option<String>]) -> Status {
        if !self.check(Call::Set, "fmi2SetString") {
            return Status::Error;
        }
        let Some(ix) = self.lookup("fmi2SetString", vrs, Type::String) else {
            return Status::Error;
        };
        for (k, &i) in ix.iter().enumerate() {
            if !self.settable("fmi2SetString", i) {
                return Status::Error;
            }
            if vals.get(k).is_none_or(|v| v.is_none()) {
                return self.error(&format!(
                    "fmi2SetString: value {k} (for {}) is a NULL pointer",
                    self.table.vars[i].name
                ));
            }
        }
        for (&i, v) in ix.iter().zip(vals) {
            self.strings[i] = CString::new(v.clone().unwrap_or_default()).unwrap_or_default();
        }
        self.after_set(true);
        Status::Ok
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
                self.log(
                    Status::Discard,
                    &format!(
                        "{fname}({kind:?}): not available: {} runs synchronously (fmi2DoStep never returns fmi2Pending)",
                        self.name
                    ),
                );
                (Status::Discard, StatusValue::None)
            }
        }
    }

    // ---------------------------------------------------------------------------------
    // FMU state

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            kind: self.kind,
            state: self.state,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            last_h: self.last_h,
            init_dirty: self.init_dirty,
            warned_dt: self.warned_dt,
            reals: self.reals.clone(),
            ints: self.ints.clone(),
            bools: self.bools.clone(),
            strings: self.strings.iter().map(|s| s.to_bytes().to_vec()).collect(),
            built: self.ctrl.is_some() || self.plant.is_some(),
            memory: self.ctrl.as_ref().map(|c| c.memory()),
            z: self.z.clone(),
        }
    }

    pub fn get_fmu_state(&mut self) -> Option<Snapshot> {
        if !self.check(Call::StateFunctions, "fmi2GetFMUstate") {
            return None;
        }
        Some(self.snapshot())
    }

    pub fn set_fmu_state(&mut self, s: &Snapshot) -> Status {
        if !self.check(Call::StateFunctions, "fmi2SetFMUstate") {
            return Status::Error;
        }
        match self.restore(s) {
            Ok(()) => Status::Ok,
            Err(e) => self.error(&format!("fmi2SetFMUstate: {e}")),
        }
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), SnapshotError> {
        let n = self.table.vars.len();
        if s.kind != self.kind {
            return Err(SnapshotError(format!(
                "the state belongs to a {:?} FMU, this is a {:?}",
                s.kind, self.kind
            )));
        }
        if s.reals.len() != n || s.ints.len() != n || s.bools.len() != n || s.strings.len() != n {
            return Err(SnapshotError("the state has the wrong number of variables".into()));
        }
        if s.state == LifeState::Fatal {
            return Err(SnapshotError("the state was taken from an instance in the Fatal state".into()));
        }
        let strings: Vec<CString> = s
            .strings
            .iter()
            .map(|b| CString::new(b.clone()))
            .collect::<Result<_, _>>()
            .map_err(|_| SnapshotError("a string value contains NUL".into()))?;
        // rebuild the model from the saved parameters, then restore its memory
        let mut trial = Instance {
            magic: MAGIC,
            kind: self.kind,
            name: self.name.clone(),
            table: self.table,
            log: Box::new(|_, _, _| {}),
            logging_on: false,
            resources: self.resources.clone(),
            state: s.state,
            time: s.time,
            start_time: s.start_time,
            stop_time: s.stop_time,
            reals: s.reals.clone(),
            ints: s.ints.clone(),
            bools: s.bools.clone(),
            strings,
            ctrl: None,
            mem0: None,
            init_dirty: s.init_dirty,
            plant: None,
            z: vec![],
            warned_dt: s.warned_dt,
            last_h: s.last_h,
        };
        if s.built {
            trial.build().map_err(SnapshotError)?;
            if let (Some(c), Some(m)) = (trial.ctrl.as_mut(), s.memory.as_ref()) {
                c.restore_memory(m).map_err(|e| SnapshotError(e.to_string()))?;
            }
            if trial.plant.is_some() {
                if s.z.len() != trial.z.len() {
                    return Err(SnapshotError(format!(
                        "vehicle state of length {} for a model with {}",
                        s.z.len(),
                        trial.z.len()
                    )));
                }
                trial.z = s.z.clone();
            }
        }
        self.state = trial.state;
        self.time = trial.time;
        self.start_time = trial.start_time;
        self.stop_time = trial.stop_time;
        self.reals = trial.reals;
        self.ints = trial.ints;
        self.bools = trial.bools;
        self.strings = trial.strings;
        self.ctrl = trial.ctrl.take();
        self.mem0 = trial.mem0.take();
        self.plant = trial.plant.take();
        self.z = std::mem::take(&mut trial.z);
        self.init_dirty = trial.init_dirty;
        self.warned_dt = trial.warned_dt;
        self.last_h = trial.last_h;
        Ok(())
    }

    pub fn check_state_call(&mut self, fname: &str) -> bool {
        self.check(Call::StateFunctions, fname)
    }

    pub fn directional_derivative(&mut self) -> Status {
        if !self.check(Call::DirectionalDerivative, "fmi2GetDirectionalDerivative") {
            return Status::Error;
        }
        self.error("fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=\"false\")")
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
    use std::sync::{Arc, Mutex};

    fn inst(kind: FmuKind) -> (Instance, Arc<Mutex<Vec<String>>>) {
        let log = Arc::new(Mutex::new(vec![]));
        let l2 = log.clone();
        let f: LogFn = Box::new(move |s, _c, m| {
            if let Ok(mut v) = l2.lock() {
                v.push(format!("{s:?}: {m}"));
            }
        });
        let i = Instance::new("test", true, kind.guid(), None, f, false).expect("instantiate");
        (i, log)
    }

    fn vr(kind: FmuKind, name: &str) -> u32 {
        kind.table().by_name(name).map(|v| v.vr).expect("name")
    }

    /// An active other ego is part of the controller's scene exactly like an obstacle of the
    /// ego's size with the same state and inputs; an inactive one is ignored.
    #[test]
    fn other_egos_enter_the_scene_as_charged_vehicles() {
        let k = FmuKind::Controller;
        let ix = k.table().ctrl.clone();
        let run = |mode: u8| -> (f64, f64) {
            let (mut i, _) = inst(k);
            let set = |i: &mut Instance, n: &str, x: f64| assert_eq!(i.set_real(&[vr(k, n)], &[x]), Status::Ok);
            set(&mut i, "ego.X", 4.0);
            set(&mut i, "ego.Y", 5.4);
            set(&mut i, "ego.u", 30.0);
            let p = if mode == 1 { "other0" } else { "obs0" };
            set(&mut i, &format!("{p}.X"), 6.0);
            set(&mut i, &format!("{p}.Y"), 1.8);
            set(&mut i, &format!("{p}.u"), 30.0);
            set(&mut i, &format!("{p}.r_in"), 0.1);
            if mode == 2 {
                set(&mut i, "obs0.length", 4.5);
                set(&mut i, "obs0.width", 1.8);
            }
            if mode != 0 {
                assert_eq!(i.set_boolean(&[vr(k, &format!("{p}.active"))], &[true]), Status::Ok);
            }
            assert_eq!(i.set_boolean(&[ix.lines[0][0] as u32], &[true]), Status::Ok);
            assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
            assert_eq!(i.enter_initialization_mode(), Status::Ok);
            assert_eq!(i.exit_initialization_mode(), Status::Ok);
            assert_eq!(i.do_step(0.0, 0.05, true), Status::Ok);
            (i.reals[ix.u[0]], i.reals[ix.energy])
        };
        let (alone, other, as_obstacle) = (run(0), run(1), run(2));
        assert_eq!(other, as_obstacle, "an other ego is an obstacle of the ego's size");
        assert_ne!(alone.1, other.1, "the other ego's charges change the energy");
    }

    #[test]
    fn instantiate_checks_name_guid_type() {
        let l = || -> LogFn { Box::new(|_, _, _| {}) };
        assert!(Instance::new("", true, FmuKind::Vehicle.guid(), None, l(), false).is_err());
        assert!(Instance::new("a", true, "{00000000-0000-0000-0000-000000000000}", None, l(), false).is_err());
        assert!(Instance::new("a", false, FmuKind::Vehicle.guid(), None, l(), false).is_err());
        assert!(Instance::new("a", true, FmuKind::Vehicle.guid(), Some("http://x"), l(), false).is_err());
        let i = Instance::new("a", true, FmuKind::Controller.guid(), Some("file:///tmp/a%20b/res"), l(), false).expect("ok");
        assert_eq!(i.resources, Some(PathBuf::from("/tmp/a b/res")));
    }

    #[test]
    fn uri_decoding() {
        assert_eq!(uri_to_path("file:///a/b%25c").ok(), Some(PathBuf::from("/a/b%c")));
        assert_eq!(uri_to_path("file://localhost/x").ok(), Some(PathBuf::from("/x")));
        assert_eq!(uri_to_path("file:/y").ok(), Some(PathBuf::from("/y")));
        assert!(uri_to_path("file:///bad%zz").is_err());
        assert!(uri_to_path("/plain").is_err());
    }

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
    }

    #[test]
    fn illegal_calls_are_errors_and_terminate() {
        let (mut i, log) = inst(FmuKind::Vehicle);
        assert_eq!(i.do_step(0.0, 0.1, true), Status::Error);
        assert_eq!(i.state, LifeState::Terminated);
        assert!(log
            .lock()
            .map(|l| l.iter().any(|m| m.contains("illegal call sequence")))
            .unwrap_or(false));
        assert_eq!(i.reset(), Status::Ok);
        let mut out = [0.0];
        assert_eq!(i.get_real(&[0], &mut out), Status::Error, "get in Instantiated");
        i.reset();
        assert_eq!(i.cancel_step(), Status::Error);
    }

    fn init_vehicle(i: &mut Instance) {
        assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
    }

    #[test]
    fn vehicle_steps_and_checks_step_arguments() {
        let k = FmuKind::Vehicle;
        let (mut i, _) = inst(k);
        assert_eq!(i.set_real(&[vr(k, "x0.u")], &[10.0]), Status::Ok);
        init_vehicle(&mut i);
        assert_eq!(i.do_step(0.0, 0.5, true), Status::Ok);
        let mut x = [0.0];
        assert_eq!(i.get_real(&[vr(k, "x.X")], &mut x), Status::Ok);
        assert!((x[0] - 5.0).abs() < 1e-12);
        assert_eq!(i.do_step(0.3, 0.5, true), Status::Error, "wrong communication point");
        let (mut i, _) = inst(k);
        init_vehicle(&mut i);
        assert_eq!(i.do_step(0.0, 0.0, true), Status::Error, "zero step");
        let (mut i, _) = inst(k);
        init_vehicle(&mut i);
        assert_eq!(i.do_step(0.0, -1.0, true), Status::Error, "negative step");
    }

    #[test]
    fn bad_values_are_rejected_without_change() {
        let k = FmuKind::Vehicle;
        let (mut i, _) = inst(k);
        assert_eq!(i.set_real(&[vr(k, "u.a"), vr(k, "u.r")], &[1.0, f64::NAN]), Status::Error);
        assert_eq!(i.reals[vr(k, "u.a") as usize], 0.0);
        let (mut i, _) = inst(k);
        assert_eq!(i.set_real(&[9999], &[1.0]), Status::Error);
        let (mut i, _) = inst(k);
        assert_eq!(i.set_integer(&[vr(k, "model")], &[7]), Status::Error);
        let (mut i, _) = inst(k);
        assert_eq!(i.set_real(&[vr(k, "x.X")], &[1.0]), Status::Error, "output");
        let (mut i, _) = inst(k);
        assert_eq!(i.set_integer(&[vr(k, "x0.X")], &[1]), Status::Error, "wrong type");
        let (mut i, _) = inst(k);
        init_vehicle(&mut i);
        assert_eq!(i.set_real(&[vr(k, "x0.X")], &[1.0]), Status::Error, "fixed parameter after init");
    }

    #[test]
    fn status_functions() {
        let (mut i, _) = inst(FmuKind::Vehicle);
        init_vehicle(&mut i);
        assert_eq!(i.get_status("fmi2GetStatus", StatusKind::DoStepStatus).0, Status::Discard);
        assert_eq!(
            i.get_status("fmi2GetBooleanStatus", StatusKind::Terminated),
            (Status::Ok, StatusValue::Boolean(false))
        );
        assert_eq!(
            i.get_status("fmi2GetRealStatus", StatusKind::LastSuccessfulTime),
            (Status::Ok, StatusValue::Real(0.0))
        );
    }

    #[test]
    fn controller_state_round_trip_reproduces_steps() {
        let k = FmuKind::Controller;
        let (mut i, _) = inst(k);
        let t = k.table();
        let ix = &t.ctrl;
        let set = |i: &mut Instance, n: &str, x: f64| assert_eq!(i.set_real(&[vr(k, n)], &[x]), Status::Ok);
        set(&mut i, "ego.X", 7.0);
        set(&mut i, "ego.Y", 5.4);
        set(&mut i, "ego.u", 25.0);
        set(&mut i, "obs0.X", 9.0);
        set(&mut i, "obs0.Y", 9.0);
        set(&mut i, "obs0.u", 25.0);
        set(&mut i, "obs0.r_in", -std::f64::consts::FRAC_PI_2);
        set(&mut i, "obs0.a_in", 3.0);
        assert_eq!(i.set_boolean(&[vr(k, "obs0.active")], &[true]), Status::Ok);
        assert_eq!(i.set_boolean(&[ix.lines[0][0] as u32], &[true]), Status::Ok);
        assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        assert_eq!(i.do_step(0.0, 0.05, true), Status::Ok);
        let snap = i.get_fmu_state().expect("state");
        let bytes = snap.serialize();
        let mut outs = vec![];
        for s in 0..3 {
            assert_eq!(i.do_step(0.05 * (s + 1) as f64, 0.05, true), Status::Ok);
            outs.push((i.reals[ix.u[0]], i.reals[ix.u[1]]));
        }
        for restore in [snap, Snapshot::deserialize(&bytes).expect("deserialize")] {
            assert_eq!(i.set_fmu_state(&restore), Status::Ok);
            for (s, o) in outs.iter().enumerate() {
                assert_eq!(i.do_step(0.05 * (s + 1) as f64, 0.05, true), Status::Ok);
                assert_eq!((i.reals[ix.u[0]], i.reals[ix.u[1]]), *o);
            }
        }
        assert_eq!(i.directional_derivative(), Status::Error);
    }

    #[test]
    fn bicycle_loop_matches_native() {
        let (kc, kv) = (FmuKind::Controller, FmuKind::Vehicle);
        let (mut c, _) = inst(kc);
        let (mut v, _) = inst(kv);
        assert_eq!(c.set_integer(&[vr(kc, "model")], &[1]), Status::Ok);
        assert_eq!(v.set_integer(&[vr(kv, "model")], &[1]), Status::Ok);
        let x0 = [7.0, 5.4, 0.0, 25.0];
        let names = ["X", "Y", "psi", "u"];
        for (n, x) in names.iter().zip(x0) {
            assert_eq!(v.set_real(&[vr(kv, &format!("x0.{n}"))], &[x]), Status::Ok);
        }
        let line = kc.table().ctrl.lines[0];
        assert_eq!(c.set_boolean(&[line[0] as u32], &[true]), Status::Ok);
        for i in [&mut c, &mut v] {
            assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
            assert_eq!(i.enter_initialization_mode(), Status::Ok);
            assert_eq!(i.exit_initialization_mode(), Status::Ok);
        }
        let (model, settings, body, road) = c.controller_config().expect("config");
        assert_eq!(model.kind(), ModelKind::Bicycle);
        let mut native = Controller::new(model.clone(), settings, body, road).expect("controller");
        let mut z = model.state_from_unicycle(x0);
        let ego: Vec<u32> = ["X", "Y", "psi", "u", "v", "r"]
            .iter()
            .map(|n| vr(kc, &format!("ego.{n}")))
            .collect();
        let xs: Vec<u32> = ["X", "Y", "psi", "u", "v", "r"].iter().map(|n| vr(kv, &format!("x.{n}"))).collect();
        let uf: Vec<u32> = ["u.F_xT", "u.delta", "u.r", "u.a"].iter().map(|n| vr(kc, n)).collect();
        for k in 0..3 {
            let t = k as f64 * 0.05;
            let mut zf = [0.0; 6];
            assert_eq!(v.get_real(&xs, &mut zf), Status::Ok);
            assert_eq!(&zf[..], &z[..]);
            assert_eq!(c.set_real(&ego, &zf), Status::Ok);
            assert_eq!(c.do_step(t, 0.05, true), Status::Ok);
            let mut u = [0.0; 4];
            assert_eq!(c.get_real(&uf, &mut u), Status::Ok);
            let out = native.step(&z, &[]).expect("native step");
            assert_eq!([u[0], u[1]], out.u);
            assert_eq!([u[2], u[3]], [0.0, 0.0], "unicycle outputs are 0 for the bicycle");
            assert_eq!(v.set_real(&[vr(kv, "u.F_xT"), vr(kv, "u.delta")], &[u[0], u[1]]), Status::Ok);
            assert_eq!(v.do_step(t, 0.05, true), Status::Ok);
            model.rk4(&mut z, &out.u, 0.05, 10);
        }
    }
}
