//! The FMU-state functions. An `fmi2FMUstate` is the address of a state the instance owns
//! ([`crate::instance::Instance::get_fmu_state`]): it is looked up among the instance's
//! states, never dereferenced, so a foreign or freed pointer is an error and every state
//! still held is freed by fmi2FreeInstance.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use super::*;
use crate::instance::StateId;

fn id(p: fmi2FMUstate) -> Option<StateId> {
    (!p.is_null()).then_some(p as StateId)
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
            // a state the importer passes back in is overwritten, as the standard allows
            match i.get_fmu_state(id(*FMUstate)) {
                Ok(s) => {
                    *FMUstate = s as fmi2FMUstate;
                    Status::Ok
                }
                Err(s) => s,
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: see `with`; the state is only compared with the instance's.
    unsafe { with(c, "fmi2SetFMUstate", |i| i.set_fmu_state(FMUstate as StateId)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    let f = "fmi2FreeFMUstate";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| {
            if FMUstate.is_null() {
                return null_arg(i, f, "FMUstate");
            }
            let Some(s) = id(*FMUstate) else {
                return Status::Ok; // freeing NULL does nothing
            };
            let st = i.free_fmu_state(s);
            if st == Status::Ok {
                *FMUstate = std::ptr::null_mut();
            }
            st
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, FMUstate: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    let f = "fmi2SerializedFMUstateSize";
    // SAFETY: pointers as documented by FMI 2.0.
    unsafe {
        with(c, f, |i| match i.serialize_fmu_state(f, FMUstate as StateId) {
            Ok(_) if size.is_null() => null_arg(i, f, "size"),
            Ok(b) => {
                *size = b.len();
                Status::Ok
            }
            Err(s) => s,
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
            let bytes = match i.serialize_fmu_state(f, FMUstate as StateId) {
                Ok(b) => b,
                Err(s) => return s,
            };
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
            if FMUstate.is_null() {
                return null_arg(i, f, "FMUstate");
            }
            let Some(b) = slice(serializedState as *const u8, size) else {
                return null_arg(i, f, "serializedState");
            };
            match i.deserialize_fmu_state(b, id(*FMUstate)) {
                Ok(s) => {
                    *FMUstate = s as fmi2FMUstate;
                    Status::Ok
                }
                Err(s) => s,
            }
        })
    }
}
