//! FMU overhead: one controller step through the FMU's C ABI (fmi2SetReal of the inputs,
//! fmi2DoStep, fmi2GetReal of the outputs) against the same MPC step called natively
//! (`Controller::step`), over the Case I closed loop (the plant integrated natively, untimed).
//!
//! `cargo bench -p ecam-fmu --bench overhead [-- <repetitions>]` prints both and the ratio.
//! The two loops are interleaved repetition by repetition so machine noise hits both alike.
//! Without `--bench` (as `cargo test --all-targets` runs it) it makes one run of each.

use ecam_core::model::VehicleModel;
use ecam_core::scenario::{self, Case};
use ecam_fmu::ffi::*;
use ecam_fmu::FmuKind;
use std::ffi::CString;
use std::path::Path;
use std::time::Instant;

fn case() -> Case {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks/highway-3lane/case-i.toml");
    match scenario::load(&p) {
        Ok(mut c) if !c.is_empty() => c.remove(0),
        Ok(_) => panic!("{}: no case", p.display()),
        Err(e) => panic!("{}: {e}", p.display()),
    }
}

/// Native: total time of `Controller::step` over the loop, and the number of steps.
fn native(c: &Case, steps: usize) -> (f64, usize) {
    let mut ctrl = c.controller().expect("controller");
    let model = c.model();
    let mut z = c.ego_state();
    let mut obs = c.obstacles();
    let (dt, n) = (c.file.mpc.dt, c.file.sim.substeps);
    let mut t = 0.0;
    for _ in 0..steps {
        let t0 = Instant::now();
        let out = std::hint::black_box(ctrl.step(&z, &obs).expect("step"));
        t += t0.elapsed().as_secs_f64();
        model.rk4(&mut z, &out.u, dt, n);
        for o in obs.iter_mut() {
            o.advance(dt, n);
        }
    }
    (t, steps)
}

fn vr(name: &str) -> u32 {
    FmuKind::Controller.table().by_name(name).map(|v| v.vr).expect("variable")
}

/// Through the FMU: total time of set inputs + doStep + get outputs.
fn fmu(c: &Case, steps: usize, resources: &str) -> (f64, usize) {
    let cb = fmi2CallbackFunctions::default();
    let name = CString::new("bench").expect("name");
    let guid = CString::new(FmuKind::Controller.guid()).expect("guid");
    let res = CString::new(resources).expect("uri");
    let road = CString::new("highway-3lane/road.toml").expect("road");
    let model = c.model();
    let mut z = c.ego_state();
    let mut obs = c.obstacles();
    let (dt, n) = (c.file.mpc.dt, c.file.sim.substeps);
    let ego_in: Vec<u32> = ["ego.X", "ego.Y", "ego.psi", "ego.u"].iter().map(|s| vr(s)).collect();
    let obs_in: Vec<u32> = ["obs0.X", "obs0.Y", "obs0.psi", "obs0.u"].iter().map(|s| vr(s)).collect();
    let outs: Vec<u32> = ["u.r", "u.a", "pred.X", "pred.Y", "pred.psi", "pred.u", "energy", "solve_time"]
        .iter()
        .map(|s| vr(s))
        .collect();
    let mut y = [0.0; 8];
    let mut t = 0.0;
    // SAFETY: the FMI 2.0 calling convention, with valid pointers and lengths.
    unsafe {
        let inst = fmi2Instantiate(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), res.as_ptr(), &cb, 0, 0);
        assert!(!inst.is_null());
        let s = [road.as_ptr()];
        assert_eq!(fmi2SetString(inst, [vr("road_file")].as_ptr(), 1, s.as_ptr()), 0);
        assert_eq!(fmi2SetBoolean(inst, [vr("obs0.active")].as_ptr(), 1, [1].as_ptr()), 0);
        let oi = obs[0].inputs;
        assert_eq!(fmi2SetReal(inst, [vr("obs0.r_in"), vr("obs0.a_in")].as_ptr(), 2, oi.as_ptr()), 0);
        assert_eq!(fmi2SetupExperiment(inst, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(inst), 0);
        assert_eq!(fmi2ExitInitializationMode(inst), 0);
        for k in 0..steps {
            let t0 = Instant::now();
            fmi2SetReal(inst, ego_in.as_ptr(), 4, z.as_ptr());
            fmi2SetReal(inst, obs_in.as_ptr(), 4, obs[0].state.as_ptr());
            assert_eq!(fmi2DoStep(inst, k as f64 * dt, dt, 1), 0);
            fmi2GetReal(inst, outs.as_ptr(), outs.len(), y.as_mut_ptr());
            t += t0.elapsed().as_secs_f64();
            model.rk4(&mut z, &[y[0], y[1]], dt, n);
            for o in obs.iter_mut() {
                o.advance(dt, n);
            }
        }
        fmi2FreeInstance(inst);
    }
    (t, steps)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // `cargo test --all-targets` runs this without `--bench`: a one-run smoke test then
    let benching = args.iter().any(|a| a == "--bench");
    let reps: usize = if benching {
        args.iter().find_map(|a| a.parse().ok()).unwrap_or(200)
    } else {
        1
    };
    let c = case();
    let steps = c.run().map(|r| r.samples.len()).unwrap_or(8);
    let res = format!("file://{}", Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks").display());
    // warm up both
    native(&c, steps);
    fmu(&c, steps, &res);
    let (mut tn, mut tf) = (vec![], vec![]);
    for _ in 0..reps {
        let (a, n1) = native(&c, steps);
        let (b, n2) = fmu(&c, steps, &res);
        tn.push(a / n1 as f64);
        tf.push(b / n2 as f64);
    }
    tn.sort_by(|a, b| a.total_cmp(b));
    tf.sort_by(|a, b| a.total_cmp(b));
    let med = |v: &[f64]| v[v.len() / 2];
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!("Case I closed loop, {steps} control steps per run, {reps} runs (per-step times)");
    println!(
        "native Controller::step        : median {:9.2} us, mean {:9.2} us",
        med(&tn) * 1e6,
        mean(&tn) * 1e6
    );
    println!(
        "FMU set + fmi2DoStep + get     : median {:9.2} us, mean {:9.2} us",
        med(&tf) * 1e6,
        mean(&tf) * 1e6
    );
    println!(
        "overhead of the FMU            : median {:+.2} %, mean {:+.2} % (target <= 10 %)",
        (med(&tf) / med(&tn) - 1.0) * 100.0,
        (mean(&tf) / mean(&tn) - 1.0) * 100.0
    );
}
