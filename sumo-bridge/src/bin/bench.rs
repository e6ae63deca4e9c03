//! The bridge's own cost per simulation step, against the same loop written in Python on
//! libsumo, measured in one run on one simulation (docs/sumo.md, "Speed").
//!
//! Setup: the intersection with ~200 background vehicles (27 per arm, all eight edges), an ego
//! driving north, a context subscription around the ego that covers the whole network. Per step,
//! alternately on the same SUMO state:
//! - Rust: read the context (pyo3 → libsumo; position, angle, speed; length and width once per
//!   vehicle by getters, cached), convert every vehicle to an ecam `Obstacle`
//!   (front bumper → centre, degrees → radians, yaw rate and acceleration from the previous
//!   step), write the ego (`moveToXY`);
//! - Python: the same (with the same length/width cache), in a Python function on libsumo (timed inside Python with
//!   `time.perf_counter`, so the call from Rust into it is not counted against Python).
//!
//! SUMO's step and the MPC are excluded from both.
//!
//! Run: `cargo run --release -p ecam-sumo --bin ecam-sumo-bench [-- --steps 400]`.

use ecam_core::scene::Obstacle;
use ecam_sumo::coords::{to_ecam, to_sumo, unwrap_near, EcamPose};
use ecam_sumo::session::{RawVehicle, Session, SessionConfig};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::HashMap;
use std::ffi::CString;
use std::path::Path;
use std::time::Instant;

const PY_LOOP: &str = r#"
import math, time
import libsumo

def make_loop(dt, length):
    prev = {}
    dims = {}
    getL = libsumo.vehicle.getLength
    getW = libsumo.vehicle.getWidth
    get = libsumo.vehicle.getContextSubscriptionResults
    move = libsumo.vehicle.moveToXY
    def step(ego, x, y, psi):
        t0 = time.perf_counter()
        res = get(ego)
        t1 = time.perf_counter()
        obs = []
        seen = {}
        for vid, v in res.items():
            if vid == ego:
                continue
            fx, fy = v[0x42]
            a = v[0x43]
            u = v[0x40]
            d = dims.get(vid)
            if d is None:
                d = dims[vid] = (getL(vid), getW(vid))
            l, w = d
            p = math.radians(90.0 - a)
            p = math.atan2(math.sin(p), math.cos(p))
            cx = fx - 0.5 * l * math.cos(p)
            cy = fy - 0.5 * l * math.sin(p)
            q = prev.get(vid)
            if q is None:
                r = 0.0; acc = 0.0
            else:
                d = p - q[0]
                d = math.atan2(math.sin(d), math.cos(d))
                p = q[0] + d
                r = d / dt; acc = (u - q[1]) / dt
            seen[vid] = (p, u)
            obs.append((cx, cy, p, u, r, acc, l, w))
        prev.clear(); prev.update(seen)
        ang = (90.0 - math.degrees(psi)) % 360.0
        move(ego, "", -1, x + 0.5 * length * math.cos(psi), y + 0.5 * length * math.sin(psi), ang, 2)
        return time.perf_counter() - t0, t1 - t0, len(obs)
    return step
"#;

fn stats(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let med = v[v.len() / 2];
    let p99 = v[((v.len() as f64 * 0.99) as usize).min(v.len() - 1)];
    (mean, med, p99)
}

fn main() -> Result<(), String> {
    let mut steps = 300usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => steps = args.next().and_then(|s| s.parse().ok()).ok_or("--steps N")?,
            "-h" | "--help" => {
                println!("ecam-sumo-bench [--steps N]: the bridge's cost per step vs the same loop in Python (docs/sumo.md)");
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?} (try --help)")),
        }
    }
    let dt = 0.05;
    let cfg_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks/intersection/intersection.sumocfg");
    let mut cfg = SessionConfig::new(&cfg_path, dt);
    cfg.scale = 0.0;
    let mut s = Session::start(&cfg).map_err(|e| e.to_string())?;
    let e = |e: ecam_sumo::session::SumoError| e.to_string();
    // background: 28 cars on each of the 8 edges (minGap 0.5 m so that they fit), creeping at
    // ≤ 1 m/s so that (almost) all stay in the network during the run
    s.call("vehicletype.copy", ("car", "bench")).map_err(e)?;
    s.call("vehicletype.setMinGap", ("bench", 0.5)).map_err(e)?;
    s.call("vehicletype.setMaxSpeed", ("bench", 1.0)).map_err(e)?;
    let mut n_bg = 0;
    for edge in ["S2C", "N2C", "W2C", "E2C", "C2N", "C2S", "C2E", "C2W"] {
        let rid = format!("bench_{edge}");
        s.call("route.add", (rid.as_str(), vec![edge])).map_err(e)?;
        for k in 0..28 {
            let id = format!("bg_{edge}_{k}");
            let pos = format!("{}", 5.0 + 5.0 * k as f64);
            s.call("vehicle.add", (id.as_str(), rid.as_str(), "bench", "now", "0", pos.as_str(), "0"))
                .map_err(e)?;
            n_bg += 1;
        }
    }
    s.add_vehicle("ego", "r_south_straight", "base", "10", "0").map_err(e)?;
    s.step().map_err(e)?;
    s.subscribe_context("ego", 400.0).map_err(e)?;
    s.step().map_err(e)?;
    let length = 4.5;
    let py_step = Python::attach(|py| -> PyResult<Py<PyAny>> {
        let code = CString::new(PY_LOOP).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        let m = PyModule::from_code(py, &code, c"ecam_bench_loop.py", c"ecam_bench_loop")?;
        Ok(m.getattr("make_loop")?.call1((dt, length))?.unbind())
    })
    .map_err(|e| format!("Python loop: {e}"))?;

    let mut ego = EcamPose {
        x: 12.6,
        y: -100.0,
        psi: std::f64::consts::FRAC_PI_2,
    };
    let mut prev: HashMap<String, (f64, f64)> = HashMap::new();
    let mut raw: Vec<RawVehicle> = Vec::new();
    let mut obstacles: Vec<Obstacle> = Vec::new();
    let (mut t_rust, mut t_py, mut t_call, mut n_ctx) = (vec![], vec![], vec![], vec![]);
    for k in 0..steps {
        ego.y += 10.0 * dt;
        // Rust and Python on the same SUMO state, in alternating order
        let rust =
            |raw: &mut Vec<RawVehicle>, obstacles: &mut Vec<Obstacle>, prev: &mut HashMap<String, (f64, f64)>| -> Result<f64, String> {
                let tic = Instant::now();
                s.context_into("ego", raw).map_err(e)?;
                obstacles.clear();
                let mut seen = HashMap::with_capacity(raw.len());
                for v in raw.iter() {
                    let p = to_ecam(&v.pose, v.length);
                    let (psi, inputs) = match prev.get(&v.id) {
                        Some(&(p0, u0)) => {
                            let psi = unwrap_near(p.psi, p0);
                            (psi, [(psi - p0) / dt, (v.speed - u0) / dt])
                        }
                        None => (p.psi, [0.0, 0.0]),
                    };
                    seen.insert(v.id.clone(), (psi, v.speed));
                    obstacles.push(Obstacle {
                        state: [p.x, p.y, psi, v.speed],
                        inputs,
                        length: v.length,
                        width: v.width,
                        weight: 1.0,
                    });
                }
                *prev = seen;
                s.move_to_xy("ego", &to_sumo(&ego, length), 2).map_err(e)?;
                Ok(tic.elapsed().as_secs_f64())
            };
        let python = || -> Result<(f64, f64, usize), String> {
            Python::attach(|py| -> PyResult<(f64, f64, usize)> {
                let kw = PyDict::new(py);
                py_step.bind(py).call(("ego", ego.x, ego.y, ego.psi), Some(&kw))?.extract()
            })
            .map_err(|e| format!("Python loop: {e}"))
        };
        let (dt_rust, (dt_py, dt_call, n_py)) = if k % 2 == 0 {
            let r = rust(&mut raw, &mut obstacles, &mut prev)?;
            (r, python()?)
        } else {
            let p = python()?;
            (rust(&mut raw, &mut obstacles, &mut prev)?, p)
        };
        if n_py != obstacles.len() {
            return Err(format!("step {k}: Python saw {n_py} vehicles, Rust {}", obstacles.len()));
        }
        if k >= 5 {
            // the first steps warm up caches and the Python loop's dictionaries
            t_rust.push(dt_rust);
            t_py.push(dt_py);
            t_call.push(dt_call);
            n_ctx.push(obstacles.len() as f64);
        }
        s.step().map_err(e)?;
    }
    s.close().map_err(e)?;
    let (rm, rmed, rp99) = stats(&mut t_rust);
    let (pm, pmed, pp99) = stats(&mut t_py);
    let (cm, cmed, _) = stats(&mut t_call);
    let nc = n_ctx.iter().sum::<f64>() / n_ctx.len().max(1) as f64;
    let nmin = n_ctx.iter().copied().fold(f64::INFINITY, f64::min);
    println!("SUMO bridge cost per step (context read + conversion to ecam obstacles + ego write; SUMO's step and the MPC excluded)");
    println!(
        "intersection, {n_bg} background vehicles inserted, {nc:.1} in the ego's context on average (min {nmin}), {} steps of {dt} s",
        t_rust.len()
    );
    println!(
        "  Rust (pyo3 -> libsumo):   mean {:.1} µs, median {:.1} µs, p99 {:.1} µs",
        rm * 1e6,
        rmed * 1e6,
        rp99 * 1e6
    );
    println!(
        "  Python (libsumo):         mean {:.1} µs, median {:.1} µs, p99 {:.1} µs",
        pm * 1e6,
        pmed * 1e6,
        pp99 * 1e6
    );
    println!(
        "  of which libsumo's getContextSubscriptionResults builds the Python dict: mean {:.1} µs, median {:.1} µs (the same call in both loops)",
        cm * 1e6,
        cmed * 1e6
    );
    println!(
        "  Rust / Python (mean): {:.2}; target: Rust ≤ 1000 µs ({}) and ≤ Python ({})",
        rm / pm,
        if rm <= 1e-3 { "met" } else { "NOT met" },
        if rm <= pm { "met" } else { "NOT met" }
    );
    Ok(())
}
