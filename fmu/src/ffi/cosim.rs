//! The Co-Simulation functions (fmi2DoStep and friends), fmi2GetDirectionalDerivative and the
//! status functions.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use super::*;
use crate::machine::{StatusKind, StatusValue};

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
