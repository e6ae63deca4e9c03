//! The 34 `extern "C"` functions of an FMI 2.0 Co-Simulation FMU, hand-written against the
//! types of the FMI 2.0 headers (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`; a copy for the
//! C harness is in `tests/c/`). This layer only converts pointers and statuses; every body
//! runs inside `catch_unwind` (a panic is logged and returns fmi2Fatal), and the instance
//! ([`crate::instance::Instance`]) owns the state machine. The FMU-state functions are in
//! [`state`], the Co-Simulation and status functions in [`cosim`], the compile-time check of
//! every signature against the FMI 2.0 function types in [`signatures`].
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals, clippy::missing_safety_doc)]

pub mod cosim;
pub mod signatures;
pub mod state;

pub use cosim::*;
pub use signatures::ALL_34;
pub use state::*;

use crate::instance::{Instance, LogFn, MAGIC};
use crate::machine::{Status, LOG_ERROR};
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

impl Default for fmi2CallbackFunctions {
    /// No callbacks (no logger): what a test or a benchmark passes.
    fn default() -> Self {
        fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        }
    }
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
            logger.call(Status::Error, LOG_ERROR, msg);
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
                l.call(Status::Error, LOG_ERROR, &e.to_string());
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

#[cfg(test)]
mod tests {
    use super::*;

    fn callbacks() -> fmi2CallbackFunctions {
        fmi2CallbackFunctions::default()
    }

    fn new(kind: crate::FmuKind) -> fmi2Component {
        let cb = callbacks();
        let guid = CString::new(kind.guid()).unwrap_or_default();
        // SAFETY: valid strings and callbacks.
        unsafe { fmi2Instantiate(c"t".as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &cb, 0, 0) }
    }

    #[test]
    fn a_panic_becomes_fatal_and_only_free_remains() {
        let c = new(crate::FmuKind::Vehicle);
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
            let g = CString::new(crate::FmuKind::Vehicle.guid()).unwrap_or_default();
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
            let c = new(crate::FmuKind::Vehicle);
            assert_eq!(fmi2SetReal(c, std::ptr::null(), 1, std::ptr::null()), Status::Error as fmi2Status);
            fmi2FreeInstance(c);
            let c = new(crate::FmuKind::Vehicle);
            assert_eq!(fmi2GetFMUstate(c, std::ptr::null_mut()), Status::Error as fmi2Status);
            fmi2FreeInstance(c);
        }
        assert_eq!(ALL_34, 34);
    }

    /// Issue 15: states not freed before fmi2FreeInstance leaked (7.5 KB per controller
    /// state). They belong to the instance now; a pointer that is not one of its states is an
    /// error and is never dereferenced.
    #[test]
    fn fmu_states_belong_to_their_instance() {
        let c = new(crate::FmuKind::Controller);
        let other = new(crate::FmuKind::Controller);
        // SAFETY: live instances; states are only passed back to the functions.
        unsafe {
            let live = |c: fmi2Component| instance(c).map(|i| i.live_fmu_states());
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
            let mut s = [std::ptr::null_mut(); 3];
            for p in s.iter_mut() {
                assert_eq!(fmi2GetFMUstate(c, p), 0);
            }
            assert_eq!(live(c), Some(3));
            let mut again = s[0];
            assert_eq!(fmi2GetFMUstate(c, &mut again), 0, "a state passed back in is reused");
            assert_eq!((again, live(c)), (s[0], Some(3)));
            assert_eq!(
                fmi2SetFMUstate(other, s[1]),
                Status::Error as fmi2Status,
                "another instance's state"
            );
            let mut x = 0u64;
            let foreign = &mut x as *mut u64 as fmi2FMUstate;
            assert_eq!(fmi2SetFMUstate(c, foreign), Status::Error as fmi2Status, "a foreign pointer");
            assert_eq!(fmi2Reset(c), 0);
            assert_eq!(fmi2FreeFMUstate(c, &mut s[2]), 0);
            assert!(s[2].is_null());
            assert_eq!(live(c), Some(2));
            assert_eq!(fmi2SetFMUstate(c, s[0]), 0);
            // the two states left are dropped with the instance (valgrind confirms: test_fmu.py)
            fmi2FreeInstance(c);
            fmi2FreeInstance(other);
        }
    }
}
