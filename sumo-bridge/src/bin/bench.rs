//! The bridge's own cost per simulation step, against the same loop written in Python on
//! libsumo, measured in one run on one simulation (docs/sumo.md, "Speed"), at 200, 500 and 1000
//! vehicles around the ego.
//!
//! Setup: `networks/arterial-grid` (5 × 5 signalised grid of two-lane arterials) with its own
//! demand scaled ×1.7, warmed up until about 1100 vehicles drive in it; three egos at the grid's
//! centre, each with a context subscription whose radius holds 200, 500 and 1000 vehicles at the
//! start. Per step and per ego, alternately on the same SUMO state:
//! - Rust: read the context (pyo3 → libsumo; position, angle, speed; length and width once per
//!   vehicle by getters, cached), convert every vehicle to an ecam `Obstacle`
//!   (front bumper → centre, degrees → radians, yaw rate and acceleration from the previous
//!   step), write the ego (`moveToXY`);
//! - Python: the same (with the same length/width cache), in a Python function on libsumo (timed
//!   inside Python with `time.perf_counter`, so the call from Rust into it is not counted against
//!   Python).
//!
//! SUMO's step and the MPC are excluded from both.
//!
//! Run: `cargo run --release -p ecam-sumo --bin ecam-sumo-bench [-- --steps 300]`.

use ecam_core::scene::Obstacle;
use ecam_sumo::coords::{to_ecam, to_sumo, unwrap_near, EcamPose};
use ecam_sumo::session::{RawVehicle, Session, SessionConfig, SumoError};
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

#[derive(Debug, thiserror::Error)]
enum BenchError {
    #[error(transparent)]
    Sumo(#[from] SumoError),
    #[error("Python loop: {0}")]
    Python(#[from] PyErr),
    #[error("{0}")]
    Usage(String),
    #[error("step {step}, {size} vehicles: Python saw {python} vehicles, Rust {rust}")]
    Mismatch {
        step: usize,
        size: usize,
        python: usize,
        rust: usize,
    },
}

/// The Rust side of one step for one ego: context → obstacles, then the ego's write.
struct RustLoop {
    prev: HashMap<String, (f64, f64)>,
    raw: Vec<RawVehicle>,
    obstacles: Vec<Obstacle>,
}

impl RustLoop {
    fn step(&mut self, s: &Session, ego: &str, pose: &EcamPose, length: f64, dt: f64) -> Result<f64, SumoError> {
        let tic = Instant::now();
        s.context_into(ego, &mut self.raw)?;
        self.obstacles.clear();
        let mut seen = HashMap::with_capacity(self.raw.len());
        for v in self.raw.iter() {
            let p = to_ecam(&v.pose, v.length);
            let (psi, inputs) = match self.prev.get(&v.id) {
                Some(&(p0, u0)) => {
                    let psi = unwrap_near(p.psi, p0);
                    (psi, [(psi - p0) / dt, (v.speed - u0) / dt])
                }
                None => (p.psi, [0.0, 0.0]),
            };
            seen.insert(v.id.clone(), (psi, v.speed));
            self.obstacles.push(Obstacle {
                state: [p.x, p.y, psi, v.speed],
                inputs,
                length: v.length,
                width: v.width,
                weight: 1.0,
            });
        }
        self.prev = seen;
        s.move_to_xy(ego, &to_sumo(pose, length), 2)?;
        Ok(tic.elapsed().as_secs_f64())
    }
}

fn main() -> Result<(), BenchError> {
    let mut steps = 300usize;
    let mut scale = 1.7;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => {
                steps = args
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or(BenchError::Usage("--steps N".into()))?
            }
            "--scale" => {
                scale = args
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or(BenchError::Usage("--scale F".into()))?
            }
            "-h" | "--help" => {
                println!("ecam-sumo-bench [--steps N] [--scale F]: the bridge's cost per step vs the same loop in Python at 200, 500 and 1000 vehicles (docs/sumo.md)");
                return Ok(());
            }
            other => return Err(BenchError::Usage(format!("unknown argument {other:?} (try --help)"))),
        }
    }
    let dt = 0.1;
    let cfg_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks/arterial-grid/arterial-grid.sumocfg");
    let mut cfg = SessionConfig::new(&cfg_path, dt);
    cfg.args.extend([
        "--scale".to_string(),
        format!("{scale}"),
        "--no-step-log".into(),
        "true".into(),
        "--no-warnings".into(),
        "true".into(),
    ]);
    let mut s = Session::start(&cfg)?;
    // warm up until the network is full (or 400 s)
    let sizes = [200usize, 500, 1000];
    let mut warm = 0;
    while s.vehicle_ids()?.len() < 1100 && warm < 4000 {
        s.step()?;
        warm += 1;
    }
    let centre = (550.0, 550.0);
    // the radius that holds N vehicles around the centre now
    let mut d: Vec<f64> = vec![];
    for id in s.vehicle_ids()? {
        if let Some((p, _, _)) = s.vehicle_state(&id)? {
            d.push((p.x - centre.0).hypot(p.y - centre.1));
        }
    }
    d.sort_by(f64::total_cmp);
    let n_net = d.len();
    let mut egos = vec![];
    for &n in &sizes {
        let id = format!("ego{n}");
        s.add_vehicle(&id, "r_north2", "car", "base", "0", "0")?;
        egos.push((id, d.get(n).copied().unwrap_or(2000.0)));
    }
    s.step()?;
    for (id, r) in &egos {
        s.subscribe_context(id, *r)?;
    }
    s.step()?;
    let length = 4.5;
    let py_step = Python::attach(|py| -> PyResult<Vec<Py<PyAny>>> {
        let code = CString::new(PY_LOOP).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        let m = PyModule::from_code(py, &code, c"ecam_bench_loop.py", c"ecam_bench_loop")?;
        (0..sizes.len())
            .map(|_| Ok(m.getattr("make_loop")?.call1((dt, length))?.unbind()))
            .collect()
    })?;
    let mut rust: Vec<RustLoop> = (0..sizes.len())
        .map(|_| RustLoop {
            prev: HashMap::new(),
            raw: vec![],
            obstacles: vec![],
        })
        .collect();
    let mut pose = EcamPose {
        x: centre.0 + 1.6,
        y: centre.1 - 30.0,
        psi: std::f64::consts::FRAC_PI_2,
    };
    let mut t = vec![(vec![], vec![], vec![], vec![]); sizes.len()];
    for k in 0..steps {
        pose.y = centre.1 - 30.0 + (k % 200) as f64 * 0.3;
        for (j, (id, _)) in egos.iter().enumerate() {
            let python = || -> Result<(f64, f64, usize), BenchError> {
                Ok(Python::attach(|py| -> PyResult<(f64, f64, usize)> {
                    let kw = PyDict::new(py);
                    py_step[j]
                        .bind(py)
                        .call((id.as_str(), pose.x, pose.y, pose.psi), Some(&kw))?
                        .extract()
                })?)
            };
            // Rust and Python on the same SUMO state, in alternating order
            let (dr, (dp, dc, np)) = if k % 2 == 0 {
                let r = rust[j].step(&s, id, &pose, length, dt)?;
                (r, python()?)
            } else {
                let p = python()?;
                (rust[j].step(&s, id, &pose, length, dt)?, p)
            };
            if np != rust[j].obstacles.len() {
                return Err(BenchError::Mismatch {
                    step: k,
                    size: sizes[j],
                    python: np,
                    rust: rust[j].obstacles.len(),
                });
            }
            if k >= 5 {
                // the first steps warm up caches and the Python loop's dictionaries
                t[j].0.push(dr);
                t[j].1.push(dp);
                t[j].2.push(dc);
                t[j].3.push(np as f64);
            }
        }
        s.step()?;
    }
    s.close()?;
    println!("SUMO bridge cost per step (context read + conversion to ecam obstacles + ego write; SUMO's step and the MPC excluded)");
    println!(
        "arterial-grid, demand ×{scale}, {n_net} vehicles in the network after {:.0} s of warm-up, {} steps of {dt} s",
        warm as f64 * dt,
        steps.saturating_sub(5)
    );
    println!("| vehicles in context | Rust mean / median / p99 (µs) | Python mean / median / p99 (µs) | of which getContextSubscriptionResults (µs, mean) | Rust / Python (mean) |");
    println!("| --- | --- | --- | --- | --- |");
    let mut all_ok = true;
    for (j, &n) in sizes.iter().enumerate() {
        let (r, p, c, ctx) = &mut t[j];
        let nc = ctx.iter().sum::<f64>() / ctx.len().max(1) as f64;
        let (rm, rmed, rp99) = stats(r);
        let (pm, pmed, pp99) = stats(p);
        let (cm, _, _) = stats(c);
        println!(
            "| {nc:.0} (target {n}) | {:.0} / {:.0} / {:.0} | {:.0} / {:.0} / {:.0} | {:.0} | {:.2} |",
            rm * 1e6,
            rmed * 1e6,
            rp99 * 1e6,
            pm * 1e6,
            pmed * 1e6,
            pp99 * 1e6,
            cm * 1e6,
            rm / pm
        );
        all_ok &= rm <= pm && (n != 500 || rm <= 1e-3);
    }
    println!(
        "targets (Rust ≤ Python at every size, Rust ≤ 1000 µs at 500 vehicles): {}",
        if all_ok { "met" } else { "NOT met" }
    );
    Ok(())
}
