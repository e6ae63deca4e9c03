//! The 34 `extern "C"` functions of an FMI 2.0 Co-Simulation FMU, hand-written against the
//! types of the FMI 2.0 headers (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`; a copy for the
//! C harness is in `tests/c/`). This layer only converts pointers and statuses; every body
//! runs inside `catch_unwind` (a panic is logged and returns fmi2Fatal), and the instance
//! ([`crate::instance::Instance`]) owns the state machine.
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals, clippy::missing_safety_doc)]

use crate::instance::{Instance, LogFn, Status, StatusKind, StatusValue, MAGIC};
use crate::snapshot::Snapshot;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;
pub type fmi2Status = c_int;
pub type fmi2Type = c_int;
pub type fmi2StatusKind = c_int;

pub const fmi2ModelExchange: fmi2Type = 0;
pub const fmi2CoSimulation: fmi2Type = 1;
pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

/// `fmi2CallbackLogger`: a C variadic.
pub type fmi2CallbackLogger = Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...)>;
pub type fmi2CallbackAllocateMemory = Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>;
pub type fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(*mut c_void)>;
pub type fmi2StepFinished = Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct fmi2CallbackFunctions {
    pub logger: fmi2CallbackLogger,
    pub allocateMemory: fmi2CallbackAllocateMemory,
    pub freeMemory: fmi2CallbackFreeMemory,
    pub stepFinished: fmi2StepFinished,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

const TYPES_PLATFORM: &CStr = c"default";
const VERSION: &CStr = c"2.0";

fn st(s: Status) -> fmi2Status {
    s as fmi2Status
}

/// The importer's logger, copied by value (some importers keep the struct on their stack).
struct CLogger {
    f: fmi2CallbackLogger,
    env: usize,
    name: CString,
}

impl CLogger {
    fn call(&self, status: Status, category: &str, msg: &str) {
        let Some(f) = self.f else { return };
        let cat = CString::new(category).unwrap_or_default();
        let m = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer's logger, called with "%s" and one C string argument.
        unsafe {
            f(
                self.env as fmi2ComponentEnvironment,
                self.name.as_ptr(),
                st(status),
                cat.as_ptr(),
                c"%s".as_ptr(),
                m.as_ptr(),
            )
        };
    }
}

/// A C string argument: None for NULL; invalid UTF-8 is replaced.
unsafe fn opt_str(p: fmi2String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: the importer passes a NUL-terminated string.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

/// The instance behind `c`, or None for NULL or a pointer that is not one of ours.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    if c.is_null() {
        return None;
    }
    // SAFETY: `c` was returned by fmi2Instantiate (checked by the magic number as far as
    // that is possible for a foreign pointer).
    let i = unsafe { &mut *(c as *mut Instance) };
    (i.magic == MAGIC).then_some(i)
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Run `f` on the instance inside `catch_unwind`.
unsafe fn with(c: fmi2Component, fname: &str, f: impl FnOnce(&mut Instance) -> Status) -> fmi2Status {
    // SAFETY: see `instance`.
    let Some(inst) = (unsafe { instance(c) }) else {
        return st(Status::Error);
    };
    let p: *mut Instance = inst;
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(s) => st(s),
        Err(e) => {
            // SAFETY: the closure that borrowed the instance has ended.
            let inst = unsafe { &mut *p };
            st(inst.fatal(&format!("{fname}: internal error (panic): {}", panic_text(e.as_ref()))))
        }
    }
}

/// A slice from an importer's pointer and length; None (an error) for NULL with n > 0.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the importer passes n elements.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the importer passes room for n elements.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null_arg(inst: &mut Instance, fname: &str, what: &str) -> Status {
    inst.error(&format!("{fname}: {what} is a NULL pointer"))
}

// -------------------------------------------------------------------------------------------
// common functions

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    VERSION.as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    let fname = "fmi2SetDebugLogging";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, fname, |i| {
            let Some(cats) = slice(categories, nCategories) else {
                return null_arg(i, fname, "categories");
            };
            let mut names = Vec::with_capacity(cats.len());
            for &p in cats {
                match opt_str(p) {
                    Some(s) => names.push(s),
                    None => return null_arg(i, fname, "a category"),
                }
            }
            i.set_debug_logging(loggingOn != fmi2False, &names)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL; copied by value.
        let cb = unsafe { *functions };
        // SAFETY: C strings from the importer.
        let (name, guid, res) = unsafe { (opt_str(instanceName), opt_str(fmuGUID), opt_str(fmuResourceLocation)) };
        let logger = CLogger {
            f: cb.logger,
            env: cb.componentEnvironment as usize,
            name: CString::new(name.clone().unwrap_or_default()).unwrap_or_default(),
        };
        let fail = |msg: &str| {
            logger.call(Status::Error, "logStatusError", msg);
            std::ptr::null_mut()
        };
        let Some(name) = name else {
            return fail("fmi2Instantiate: instanceName is a NULL pointer");
        };
        let Some(guid) = guid else {
            return fail("fmi2Instantiate: fmuGUID is a NULL pointer");
        };
        if fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange {
            return fail(&format!(
                "fmi2Instantiate: fmuType {fmuType} is neither fmi2ModelExchange nor fmi2CoSimulation"
            ));
        }
        let log: LogFn = Box::new(move |s, cat, m| logger.call(s, cat, m));
        match Instance::new(
            &name,
            fmuType == fmi2CoSimulation,
            &guid,
            res.as_deref(),
            log,
            loggingOn != fmi2False,
        ) {
            Ok(i) => Box::into_raw(Box::new(i)) as fmi2Component,
            Err(e) => {
                // log through a logger rebuilt from the callbacks (the first one moved into `log`)
                let l = CLogger {
                    f: cb.logger,
                    env: cb.componentEnvironment as usize,
                    name: CString::new(name).unwrap_or_default(),
                };
                l.call(Status::Error, "logStatusError", &e.0);
                std::ptr::null_mut()
            }
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: see `instance`.
    if unsafe { instance(c) }.is_none() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: created by Box::into_raw in fmi2Instantiate; the importer frees it once.
        let mut b = unsafe { Box::from_raw(c as *mut Instance) };
        b.magic = 0;
        drop(b);
    }));
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe {
        with(c, "fmi2SetupExperiment", |i| {
            i.setup_experiment(
                (toleranceDefined != fmi2False).then_some(tolerance),
                startTime,
                (stopTimeDefined != fmi2False).then_some(stopTime),
            )
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe { with(c, "fmi2EnterInitializationMode", |i| i.enter_initialization_mode()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe { with(c, "fmi2ExitInitializationMode", |i| i.exit_initialization_mode()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe { with(c, "fmi2Terminate", |i| i.terminate()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe { with(c, "fmi2Reset", |i| i.reset()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Real) -> fmi2Status {
    let f = "fmi2GetReal";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice_mut(value, nvr)) {
            (Some(v), Some(o)) => i.get_real(v, o),
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let f = "fmi2GetInteger";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice_mut(value, nvr)) {
            (Some(v), Some(o)) => i.get_integer(v, o),
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let f = "fmi2GetBoolean";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice_mut(value, nvr)) {
            (Some(v), Some(o)) => {
                let mut b = vec![false; nvr];
                let s = i.get_boolean(v, &mut b);
                if s == Status::Ok {
                    for (o, b) in o.iter_mut().zip(b) {
                        *o = if b { fmi2True } else { fmi2False };
                    }
                }
                s
            }
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2String) -> fmi2Status {
    let f = "fmi2GetString";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice_mut(value, nvr)) {
            (Some(v), Some(o)) => match i.get_string(v) {
                Some(strs) => {
                    for (o, s) in o.iter_mut().zip(strs) {
                        *o = s.as_ptr();
                    }
                    Status::Ok
                }
                None => Status::Error,
            },
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const fmi2Real) -> fmi2Status {
    let f = "fmi2SetReal";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice(value, nvr)) {
            (Some(v), Some(x)) => i.set_real(v, x),
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    let f = "fmi2SetInteger";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice(value, nvr)) {
            (Some(v), Some(x)) => i.set_integer(v, x),
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    let f = "fmi2SetBoolean";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice(value, nvr)) {
            (Some(v), Some(x)) => {
                let b: Vec<bool> = x.iter().map(|&x| x != fmi2False).collect();
                i.set_boolean(v, &b)
            }
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let f = "fmi2SetString";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match (slice(vr, nvr), slice(value, nvr)) {
            (Some(v), Some(x)) => {
                let s: Vec<Option<String>> = x.iter().map(|&p| opt_str(p)).collect();
                i.set_string(v, &s)
            }
            (None, _) => null_arg(i, f, "vr"),
            _ => null_arg(i, f, "value"),
        })
    }
}

// -------------------------------------------------------------------------------------------
// FMU state

/// What an fmi2FMUstate points to.
struct StateBox {
    magic: u64,
    snap: Snapshot,
}

const STATE_MAGIC: u64 = 0xecac_0f00_57a7_e001;

unsafe fn state_ref<'a>(p: fmi2FMUstate) -> Option<&'a mut StateBox> {
    if p.is_null() {
        return None;
    }
    // SAFETY: created by fmi2GetFMUstate / fmi2DeSerializeFMUstate (magic-checked).
    let s = unsafe { &mut *(p as *mut StateBox) };
    (s.magic == STATE_MAGIC).then_some(s)
}

fn new_state(snap: Snapshot) -> fmi2FMUstate {
    Box::into_raw(Box::new(StateBox { magic: STATE_MAGIC, snap })) as fmi2FMUstate
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    let f = "fmi2GetFMUstate";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| {
            if FMUstate.is_null() {
                return null_arg(i, f, "FMUstate");
            }
            let Some(snap) = i.get_fmu_state() else {
                return Status::Error;
            };
            // reuse a state the importer passes back in, as the standard allows
            if let Some(s) = state_ref(*FMUstate) {
                s.snap = snap;
            } else {
                *FMUstate = new_state(snap);
            }
            Status::Ok
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    let f = "fmi2SetFMUstate";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match state_ref(FMUstate) {
            Some(s) => i.set_fmu_state(&s.snap),
            None => i.error(&format!("{f}: FMUstate is NULL or not a state of this FMU")),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    let f = "fmi2FreeFMUstate";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| {
            if !i.check_state_call(f) {
                return Status::Error;
            }
            if FMUstate.is_null() {
                return null_arg(i, f, "FMUstate");
            }
            if (*FMUstate).is_null() {
                return Status::Ok;
            }
            match state_ref(*FMUstate) {
                Some(s) => {
                    s.magic = 0;
                    drop(Box::from_raw(*FMUstate as *mut StateBox));
                    *FMUstate = std::ptr::null_mut();
                    Status::Ok
                }
                None => i.error(&format!("{f}: not a state of this FMU")),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, FMUstate: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    let f = "fmi2SerializedFMUstateSize";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| {
            if !i.check_state_call(f) {
                return Status::Error;
            }
            if size.is_null() {
                return null_arg(i, f, "size");
            }
            match state_ref(FMUstate) {
                Some(s) => {
                    *size = s.snap.serialize().len();
                    Status::Ok
                }
                None => i.error(&format!("{f}: FMUstate is NULL or not a state of this FMU")),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    let f = "fmi2SerializeFMUstate";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| {
            if !i.check_state_call(f) {
                return Status::Error;
            }
            let Some(s) = state_ref(FMUstate) else {
                return i.error(&format!("{f}: FMUstate is NULL or not a state of this FMU"));
            };
            let bytes = s.snap.serialize();
            if bytes.len() > size {
                return i.error(&format!("{f}: buffer of {size} bytes, the state needs {}", bytes.len()));
            }
            let Some(out) = slice_mut(serializedState as *mut u8, bytes.len()) else {
                return null_arg(i, f, "serializedState");
            };
            out.copy_from_slice(&bytes);
            Status::Ok
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    let f = "fmi2DeSerializeFMUstate";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| {
            if !i.check_state_call(f) {
                return Status::Error;
            }
            if FMUstate.is_null() {
                return null_arg(i, f, "FMUstate");
            }
            let Some(b) = slice(serializedState as *const u8, size) else {
                return null_arg(i, f, "serializedState");
            };
            match Snapshot::deserialize(b) {
                Ok(snap) if snap.kind == i.kind => {
                    if let Some(s) = state_ref(*FMUstate) {
                        s.snap = snap;
                    } else {
                        *FMUstate = new_state(snap);
                    }
                    Status::Ok
                }
                Ok(snap) => i.error(&format!("{f}: the state belongs to a {:?} FMU, this is a {:?}", snap.kind, i.kind)),
                Err(e) => i.error(&format!("{f}: {e}")),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe { with(c, "fmi2GetDirectionalDerivative", |i| i.directional_derivative()) }
}

// -------------------------------------------------------------------------------------------
// Co-Simulation functions

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe {
        with(c, "fmi2SetRealInputDerivatives", |i| {
            i.error("fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=\"false\")")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe {
        with(c, "fmi2GetRealOutputDerivatives", |i| {
            i.error("fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=\"0\")")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe {
        with(c, "fmi2DoStep", |i| {
            i.do_step(
                currentCommunicationPoint,
                communicationStepSize,
                noSetFMUStatePriorToCurrentPoint != fmi2False,
            )
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe { with(c, "fmi2CancelStep", |i| i.cancel_step()) }
}

unsafe fn status_fn(c: fmi2Component, fname: &str, s: fmi2StatusKind, write: impl FnOnce(StatusValue) -> bool) -> fmi2Status {
    // SAFETY: see `with`.
    unsafe {
        with(c, fname, |i| {
            let (status, v) = i.get_status(fname, StatusKind::from_c(s));
            if status == Status::Ok && !write(v) {
                return null_arg(i, fname, "value");
            }
            status
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    // SAFETY: see `with`; `value` is checked for NULL.
    unsafe { status_fn(c, "fmi2GetStatus", s, |_| !value.is_null()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    // SAFETY: see `with`; `value` is checked for NULL.
    unsafe {
        status_fn(c, "fmi2GetRealStatus", s, |v| {
            if value.is_null() {
                return false;
            }
            if let StatusValue::Real(x) = v {
                *value = x;
            }
            true
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Integer) -> fmi2Status {
    // SAFETY: see `with`; `value` is checked for NULL.
    unsafe { status_fn(c, "fmi2GetIntegerStatus", s, |_| !value.is_null()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Boolean) -> fmi2Status {
    // SAFETY: see `with`; `value` is checked for NULL.
    unsafe {
        status_fn(c, "fmi2GetBooleanStatus", s, |v| {
            if value.is_null() {
                return false;
            }
            if let StatusValue::Boolean(b) = v {
                *value = if b { fmi2True } else { fmi2False };
            }
            true
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2String) -> fmi2Status {
    // SAFETY: see `with`; `value` is checked for NULL.
    unsafe { status_fn(c, "fmi2GetStringStatus", s, |_| !value.is_null()) }
}

// -------------------------------------------------------------------------------------------
// compile-time check of every signature against the FMI 2.0 function types (fmi2FunctionTypes.h)

pub type fmi2GetTypesPlatformTYPE = extern "C" fn() -> *const c_char;
pub type fmi2GetVersionTYPE = extern "C" fn() -> *const c_char;
pub type fmi2SetDebugLoggingTYPE = unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> fmi2Status;
pub type fmi2InstantiateTYPE = unsafe extern "C" fn(
    fmi2String,
    fmi2Type,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
pub type fmi2FreeInstanceTYPE = unsafe extern "C" fn(fmi2Component);
pub type fmi2SetupExperimentTYPE =
    unsafe extern "C" fn(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) -> fmi2Status;
pub type fmi2ComponentFnTYPE = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
pub type fmi2GetRealTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Real) -> fmi2Status;
pub type fmi2GetIntegerTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Integer) -> fmi2Status;
pub type fmi2GetStringTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2String) -> fmi2Status;
pub type fmi2SetRealTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Real) -> fmi2Status;
pub type fmi2SetIntegerTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer) -> fmi2Status;
pub type fmi2SetStringTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2String) -> fmi2Status;
pub type fmi2GetFMUstateTYPE = unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status;
pub type fmi2SetFMUstateTYPE = unsafe extern "C" fn(fmi2Component, fmi2FMUstate) -> fmi2Status;
pub type fmi2SerializedFMUstateSizeTYPE = unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut usize) -> fmi2Status;
pub type fmi2SerializeFMUstateTYPE = unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> fmi2Status;
pub type fmi2DeSerializeFMUstateTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2Byte, usize, *mut fmi2FMUstate) -> fmi2Status;
pub type fmi2GetDirectionalDerivativeTYPE = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2ValueReference,
    usize,
    *const fmi2Real,
    *mut fmi2Real,
) -> fmi2Status;
pub type fmi2SetRealInputDerivativesTYPE =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *const fmi2Real) -> fmi2Status;
pub type fmi2GetRealOutputDerivativesTYPE =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *mut fmi2Real) -> fmi2Status;
pub type fmi2DoStepTYPE = unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status;
pub type fmi2GetStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Status) -> fmi2Status;
pub type fmi2GetRealStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Real) -> fmi2Status;
pub type fmi2GetIntegerStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Integer) -> fmi2Status;
pub type fmi2GetBooleanStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Boolean) -> fmi2Status;
pub type fmi2GetStringStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2String) -> fmi2Status;

/// All 34 functions, each coerced to its FMI 2.0 type: a signature that drifts from the
/// standard does not compile.
pub const ALL_34: usize = {
    let _: fmi2GetTypesPlatformTYPE = fmi2GetTypesPlatform;
    let _: fmi2GetVersionTYPE = fmi2GetVersion;
    let _: fmi2SetDebugLoggingTYPE = fmi2SetDebugLogging;
    let _: fmi2InstantiateTYPE = fmi2Instantiate;
    let _: fmi2FreeInstanceTYPE = fmi2FreeInstance;
    let _: fmi2SetupExperimentTYPE = fmi2SetupExperiment;
    let _: fmi2ComponentFnTYPE = fmi2EnterInitializationMode;
    let _: fmi2ComponentFnTYPE = fmi2ExitInitializationMode;
    let _: fmi2ComponentFnTYPE = fmi2Terminate;
    let _: fmi2ComponentFnTYPE = fmi2Reset;
    let _: fmi2GetRealTYPE = fmi2GetReal;
    let _: fmi2GetIntegerTYPE = fmi2GetInteger;
    let _: fmi2GetIntegerTYPE = fmi2GetBoolean;
    let _: fmi2GetStringTYPE = fmi2GetString;
    let _: fmi2SetRealTYPE = fmi2SetReal;
    let _: fmi2SetIntegerTYPE = fmi2SetInteger;
    let _: fmi2SetIntegerTYPE = fmi2SetBoolean;
    let _: fmi2SetStringTYPE = fmi2SetString;
    let _: fmi2GetFMUstateTYPE = fmi2GetFMUstate;
    let _: fmi2SetFMUstateTYPE = fmi2SetFMUstate;
    let _: fmi2GetFMUstateTYPE = fmi2FreeFMUstate;
    let _: fmi2SerializedFMUstateSizeTYPE = fmi2SerializedFMUstateSize;
    let _: fmi2SerializeFMUstateTYPE = fmi2SerializeFMUstate;
    let _: fmi2DeSerializeFMUstateTYPE = fmi2DeSerializeFMUstate;
    let _: fmi2GetDirectionalDerivativeTYPE = fmi2GetDirectionalDerivative;
    let _: fmi2SetRealInputDerivativesTYPE = fmi2SetRealInputDerivatives;
    let _: fmi2GetRealOutputDerivativesTYPE = fmi2GetRealOutputDerivatives;
    let _: fmi2DoStepTYPE = fmi2DoStep;
    let _: fmi2ComponentFnTYPE = fmi2CancelStep;
    let _: fmi2GetStatusTYPE = fmi2GetStatus;
    let _: fmi2GetRealStatusTYPE = fmi2GetRealStatus;
    let _: fmi2GetIntegerStatusTYPE = fmi2GetIntegerStatus;
    let _: fmi2GetBooleanStatusTYPE = fmi2GetBooleanStatus;
    let _: fmi2GetStringStatusTYPE = fmi2GetStringStatus;
    34
};

#[cfg(test)]
mod tests {
    use super::*;

    fn callbacks() -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        }
    }

    fn new(kind: crate::variables::FmuKind) -> fmi2Component {
        let cb = callbacks();
        let guid = CString::new(kind.guid()).unwrap_or_default();
        // SAFETY: valid strings and callbacks.
        unsafe { fmi2Instantiate(c"t".as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &cb, 0, 0) }
    }

    #[test]
    fn a_panic_becomes_fatal_and_only_free_remains() {
        let c = new(crate::variables::FmuKind::Vehicle);
        assert!(!c.is_null());
        // SAFETY: `c` is a live instance.
        unsafe {
            assert_eq!(with(c, "test", |_| panic!("boom")), Status::Fatal as fmi2Status);
            assert_eq!(fmi2Reset(c), Status::Error as fmi2Status);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), Status::Error as fmi2Status);
            fmi2FreeInstance(c);
        }
    }

    #[test]
    fn null_pointers_are_errors() {
        let cb = callbacks();
        // SAFETY: NULLs where the functions must check for them.
        unsafe {
            let g = CString::new(crate::variables::FmuKind::Vehicle.guid()).unwrap_or_default();
            assert!(fmi2Instantiate(
                c"t".as_ptr(),
                fmi2CoSimulation,
                g.as_ptr(),
                std::ptr::null(),
                std::ptr::null(),
                0,
                0
            )
            .is_null());
            assert!(fmi2Instantiate(std::ptr::null(), fmi2CoSimulation, g.as_ptr(), std::ptr::null(), &cb, 0, 0).is_null());
            assert!(fmi2Instantiate(c"t".as_ptr(), fmi2CoSimulation, std::ptr::null(), std::ptr::null(), &cb, 0, 0).is_null());
            assert_eq!(fmi2DoStep(std::ptr::null_mut(), 0.0, 1.0, 0), Status::Error as fmi2Status);
            let c = new(crate::variables::FmuKind::Vehicle);
            assert_eq!(fmi2SetReal(c, std::ptr::null(), 1, std::ptr::null()), Status::Error as fmi2Status);
            fmi2FreeInstance(c);
            let c = new(crate::variables::FmuKind::Vehicle);
            assert_eq!(fmi2GetFMUstate(c, std::ptr::null_mut()), Status::Error as fmi2Status);
            fmi2FreeInstance(c);
        }
        assert_eq!(ALL_34, 34);
    }
}
