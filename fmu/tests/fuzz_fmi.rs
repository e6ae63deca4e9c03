//! A fuzz target for the FMI entry points (issue 15): seeded random call sequences through the
//! C ABI on controller and vehicle instances (every function, in any order, with valid,
//! extreme and malformed values, NULL pointers, foreign FMU states) and corrupted serialised
//! states (bit flips, truncations, values edited to out-of-range, NaN and huge numbers).
//! Bounded in time (`ECAM_FUZZ_SECONDS`, default 3 s); runs in CI with `cargo test`.
//!
//! It asserts: no call panics (a panic would return fmi2Fatal), no call takes long (a state
//! with 2^31 - 1 sub-steps hung fmi2DoStep), a call after fmi2Error finds the instance
//! Terminated, and every output after a successful step is finite.

use ecam_core::rng::Rng;
use ecam_fmu::ffi::*;
use ecam_fmu::FmuKind;
use std::ffi::CString;
use std::path::Path;
use std::time::{Duration, Instant};

const OK: fmi2Status = 0;
/// A step taken with a warning (the controller's communication step differs from T).
const WARNING: fmi2Status = 1;
const ERROR: fmi2Status = 3;
const FATAL: fmi2Status = 4;

struct Fuzz {
    rng: Rng,
    calls: usize,
    slowest: Duration,
    /// successful steps, and corrupted states that were accepted and set
    steps: usize,
    corrupted_set: usize,
}

/// A number an importer might pass: mostly plausible, sometimes extreme or not a number.
fn number(r: &mut Rng) -> f64 {
    match r.below(10) {
        0 => f64::NAN,
        1 => [f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, f64::MIN_POSITIVE][r.below(5)],
        2 => [0.0, -0.0, 1.0, -1.0, 0.05, 2147483647.0][r.below(6)],
        3 => r.range(-1e6, 1e6),
        _ => r.range(-30.0, 30.0),
    }
}

fn integer(r: &mut Rng) -> i32 {
    match r.below(6) {
        0 => [i32::MAX, i32::MIN, 0, -1][r.below(4)],
        1 => r.below(10_000) as i32,
        _ => r.below(6) as i32 - 1,
    }
}

impl Fuzz {
    /// Time one call and check it did not panic.
    fn call(&mut self, what: &str, f: impl FnOnce() -> fmi2Status) -> fmi2Status {
        let t0 = Instant::now();
        let s = f();
        let dt = t0.elapsed();
        self.slowest = self.slowest.max(dt);
        self.calls += 1;
        assert_ne!(s, FATAL, "{what}: fmi2Fatal (a panic) after {} calls", self.calls);
        assert!((OK..=ERROR).contains(&s), "{what}: status {s}");
        assert!(dt < Duration::from_secs(5), "{what} took {dt:?}");
        s
    }

    fn vr(&mut self, kind: FmuKind) -> u32 {
        let n = kind.table().vars.len() as u32;
        if self.rng.below(20) == 0 {
            n + self.rng.below(1000) as u32 // unknown value reference
        } else {
            self.rng.below(n as usize) as u32
        }
    }
}

/// After fmi2Error the instance is Terminated: a step is refused.
unsafe fn terminated(f: &mut Fuzz, c: fmi2Component) {
    // SAFETY: a live instance.
    let s = f.call("doStep after an error", || unsafe { fmi2DoStep(c, 0.0, 0.05, 1) });
    assert_eq!(s, ERROR, "an instance that returned fmi2Error must be Terminated");
}

/// One random call on `c`; `states` are the FMU states taken from it.
unsafe fn random_call(f: &mut Fuzz, kind: FmuKind, c: fmi2Component, t: &mut f64, states: &mut Vec<fmi2FMUstate>, blob: &mut Vec<u8>) {
    let r = f.rng.below(100);
    // SAFETY (whole body): every pointer is valid for the length passed, or NULL on purpose.
    unsafe {
        let s = match r {
            0..=19 => {
                let (vr, x) = (f.vr(kind), number(&mut f.rng));
                f.call("setReal", || fmi2SetReal(c, &vr, 1, &x))
            }
            20..=27 => {
                let (vr, x) = (f.vr(kind), integer(&mut f.rng));
                f.call("setInteger", || fmi2SetInteger(c, &vr, 1, &x))
            }
            28..=32 => {
                let (vr, x) = (f.vr(kind), f.rng.below(3) as fmi2Boolean);
                f.call("setBoolean", || fmi2SetBoolean(c, &vr, 1, &x))
            }
            33..=35 => {
                let vr = f.vr(kind);
                let text = [
                    "",
                    "highway-3lane/road.toml",
                    "highway-2lane/road.toml",
                    "/dev/zero",
                    "../../../etc/passwd",
                    "riccati",
                    "auto",
                    "x",
                ][f.rng.below(8)];
                let s = CString::new(text).unwrap_or_default();
                let p = if f.rng.below(10) == 0 { std::ptr::null() } else { s.as_ptr() };
                f.call("setString", || fmi2SetString(c, &vr, 1, &p))
            }
            36..=40 => {
                let stop = f.rng.below(2) as i32;
                f.call("setupExperiment", || fmi2SetupExperiment(c, 0, 0.0, 0.0, stop, 5.0))
            }
            41..=45 => f.call("enterInitializationMode", || fmi2EnterInitializationMode(c)),
            46..=52 => f.call("exitInitializationMode", || fmi2ExitInitializationMode(c)),
            53..=68 => {
                let h = if f.rng.below(8) == 0 { number(&mut f.rng) } else { 0.05 };
                let at = if f.rng.below(8) == 0 { number(&mut f.rng) } else { *t };
                let s = f.call("doStep", || fmi2DoStep(c, at, h, 1));
                if s == OK || s == WARNING {
                    f.steps += 1;
                    *t = at + h;
                    let n = kind.table().vars.len();
                    let reals: Vec<u32> = (0..n as u32)
                        .filter(|&i| kind.table().vars[i as usize].ty == ecam_fmu::variables::Type::Real)
                        .collect();
                    let mut out = vec![0.0; reals.len()];
                    assert_eq!(
                        f.call("getReal", || fmi2GetReal(c, reals.as_ptr(), reals.len(), out.as_mut_ptr())),
                        OK
                    );
                    for (vr, x) in reals.iter().zip(&out) {
                        assert!(
                            x.is_finite(),
                            "{} = {x} after a successful step",
                            kind.table().vars[*vr as usize].name
                        );
                    }
                }
                s
            }
            69..=73 => {
                let (vr, mut x) = (f.vr(kind), 0.0);
                f.call("getReal", || fmi2GetReal(c, &vr, 1, &mut x))
            }
            74..=76 => {
                let mut s = std::ptr::null_mut();
                let st = f.call("getFMUstate", || fmi2GetFMUstate(c, &mut s));
                if st == OK {
                    states.push(s);
                }
                st
            }
            77..=80 => {
                let s = match (states.is_empty(), f.rng.below(6)) {
                    (_, 0) => std::ptr::null_mut(),
                    (_, 1) => blob.as_mut_ptr() as fmi2FMUstate, // a foreign pointer
                    (false, _) => states[f.rng.below(states.len())],
                    (true, _) => std::ptr::null_mut(),
                };
                f.call("setFMUstate", || fmi2SetFMUstate(c, s))
            }
            81..=83 if !states.is_empty() => {
                let k = f.rng.below(states.len());
                let mut s = states.swap_remove(k);
                f.call("freeFMUstate", || fmi2FreeFMUstate(c, &mut s))
            }
            84..=88 if !states.is_empty() => {
                // serialise a state, corrupt it, deserialise it and set it
                let s = states[f.rng.below(states.len())];
                let mut n = 0usize;
                if f.call("serializedFMUstateSize", || fmi2SerializedFMUstateSize(c, s, &mut n)) != OK {
                    return terminated(f, c);
                }
                blob.resize(n, 0);
                if f.call("serializeFMUstate", || {
                    fmi2SerializeFMUstate(c, s, blob.as_mut_ptr() as *mut fmi2Byte, n)
                }) != OK
                {
                    return terminated(f, c);
                }
                corrupt(&mut f.rng, blob);
                let mut d = std::ptr::null_mut();
                let st = f.call("deSerializeFMUstate", || {
                    fmi2DeSerializeFMUstate(c, blob.as_ptr() as *const fmi2Byte, blob.len(), &mut d)
                });
                if st == OK {
                    states.push(d);
                    let st = f.call("setFMUstate (corrupted)", || fmi2SetFMUstate(c, d));
                    f.corrupted_set += (st == OK) as usize;
                    st
                } else {
                    st
                }
            }
            89..=91 => f.call("reset", || fmi2Reset(c)),
            92..=93 => f.call("terminate", || fmi2Terminate(c)),
            94 => f.call("cancelStep", || fmi2CancelStep(c)),
            95..=96 => {
                let mut x = 0.0;
                let k = f.rng.below(5) as i32;
                f.call("getRealStatus", || fmi2GetRealStatus(c, k, &mut x))
            }
            97 => {
                let cats = [c"logAll".as_ptr(), c"logStatusError".as_ptr(), c"nope".as_ptr()];
                let n = f.rng.below(4);
                f.call("setDebugLogging", || fmi2SetDebugLogging(c, 1, n, cats.as_ptr()))
            }
            _ => {
                let vr = f.vr(kind);
                f.call("setReal NULL", || fmi2SetReal(c, &vr, 1, std::ptr::null()))
            }
        };
        if s == ERROR && r != 94 {
            terminated(f, c);
        }
    }
}

/// Flip bits, truncate, or overwrite 8 bytes with an extreme f64 or i64.
fn corrupt(r: &mut Rng, b: &mut Vec<u8>) {
    if b.is_empty() {
        return;
    }
    match r.below(4) {
        0 => {
            let i = r.below(b.len());
            b[i] ^= 1 << r.below(8);
        }
        1 => b.truncate(r.below(b.len())),
        2 if b.len() > 8 => {
            let i = r.below(b.len() - 8);
            let v = [f64::NAN.to_bits(), 1e300f64.to_bits(), i32::MAX as u64, 0, u64::MAX][r.below(5)];
            b[i..i + 8].copy_from_slice(&v.to_le_bytes());
        }
        _ => {} // unchanged: a valid state
    }
}

#[test]
fn random_fmi_call_sequences_and_corrupted_states_run_clean() {
    let budget = std::env::var("ECAM_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let networks = Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks");
    let res = CString::new(format!("file://{}", networks.display())).unwrap_or_default();
    let cb = fmi2CallbackFunctions::default();
    let mut f = Fuzz {
        rng: Rng::new(20261217),
        calls: 0,
        slowest: Duration::ZERO,
        steps: 0,
        corrupted_set: 0,
    };
    let t0 = Instant::now();
    let mut runs = 0;
    while t0.elapsed().as_secs_f64() < budget {
        let kind = FmuKind::ALL[f.rng.below(2)];
        let guid = CString::new(kind.guid()).unwrap_or_default();
        // SAFETY: valid strings and callbacks.
        let c = unsafe { fmi2Instantiate(c"fuzz".as_ptr(), fmi2CoSimulation, guid.as_ptr(), res.as_ptr(), &cb, 0, 0) };
        assert!(!c.is_null());
        let (mut t, mut states, mut blob) = (0.0, vec![], vec![]);
        if f.rng.below(2) == 0 {
            // most sequences that matter start with a valid initialisation
            // SAFETY: a live instance.
            unsafe {
                f.call("setupExperiment", || fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
                f.call("enterInitializationMode", || fmi2EnterInitializationMode(c));
                f.call("exitInitializationMode", || fmi2ExitInitializationMode(c));
            }
        }
        for _ in 0..60 {
            // SAFETY: a live instance.
            unsafe { random_call(&mut f, kind, c, &mut t, &mut states, &mut blob) };
        }
        // SAFETY: states left unfreed go with the instance
        unsafe { fmi2FreeInstance(c) };
        runs += 1;
    }
    println!(
        "{runs} instances, {} FMI calls ({} successful steps, {} corrupted states accepted) in {:.1} s, slowest call {:?}",
        f.calls,
        f.steps,
        f.corrupted_set,
        t0.elapsed().as_secs_f64(),
        f.slowest
    );
    assert!(runs >= 5 && f.calls >= 300, "{runs} instances, {} calls", f.calls);
    assert!(f.steps > 0 && f.corrupted_set > 0, "the sequences reach stepping and restoring");
}
