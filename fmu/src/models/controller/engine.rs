//! What the controller FMU runs: ecam-core's single-ego `Controller` (n_egos = 1) or its
//! cooperative `CoopController` (n_egos > 1), the road from the parameters, and the byte
//! format of the controller's memory.

use super::layout::{ControllerConfig, Layout};
use crate::codec::{FormatError, Reader, Writer};
use crate::model::{resource_path, Env, ModelError, Values};
use ecam_core::model::{AnyModel, NU};
use ecam_core::mpc::coop::CoopController;
use ecam_core::mpc::{Controller, ControllerMemory, MpcError, SolveStatus};
use ecam_core::scene::{Boundary, Obstacle, Road, Side};
use std::io::Read;

/// Largest road file the FMU reads (bytes): a device that never ends, or a huge file, is an
/// error and not an allocation.
pub const ROAD_FILE_MAX_BYTES: u64 = 4 << 20;

/// The engine behind the controller FMU.
#[derive(Debug, Clone)]
pub enum Engine {
    Single(Controller),
    Coop(CoopController),
}

/// One control step's result, for any number of egos.
#[derive(Debug, Clone)]
pub struct Plan {
    pub u: Vec<[f64; NU]>,
    pub next: Vec<Vec<f64>>,
    pub energy: f64,
    pub energy_next: f64,
    pub cost: f64,
    pub status: SolveStatus,
    pub iterations: usize,
    pub solve_time: f64,
    pub predicted_collision: bool,
}

impl Engine {
    pub fn new(config: &ControllerConfig, road: Road) -> Result<Engine, MpcError> {
        let (model, settings, body) = (config.plant.model(), config.mpc_settings(), config.body.clone());
        Ok(if config.n_egos == 1 {
            Engine::Single(Controller::new(model, settings, body, road)?)
        } else {
            Engine::Coop(CoopController::new(model, settings, body, road, config.n_egos)?)
        })
    }
    pub fn model(&self) -> &AnyModel {
        match self {
            Engine::Single(c) => c.model(),
            Engine::Coop(c) => c.model(),
        }
    }
    pub fn step(&mut self, x0: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Plan, MpcError> {
        // the fields both controllers' outputs share
        macro_rules! plan {
            ($o:ident, $u:expr, $next:expr) => {
                Plan {
                    u: $u,
                    next: $next,
                    energy: $o.energy,
                    energy_next: $o.energy_next,
                    cost: $o.cost,
                    status: $o.status,
                    iterations: $o.iterations,
                    solve_time: $o.solve_time,
                    predicted_collision: $o.predicted_collision,
                }
            };
        }
        Ok(match self {
            Engine::Single(c) => {
                let o = c.step(&x0[0], obstacles)?;
                plan!(o, vec![o.u], vec![o.next_state])
            }
            Engine::Coop(c) => {
                let o = c.step(x0, obstacles)?;
                plan!(o, o.u, o.next_states)
            }
        })
    }
    /// The controller's memory between steps.
    pub fn memory(&self) -> Result<ControllerMemory, ModelError> {
        match self {
            Engine::Single(c) => Ok(c.memory()),
            Engine::Coop(_) => Err(no_coop_memory()),
        }
    }
    pub fn restore_memory(&mut self, m: &ControllerMemory) -> Result<(), ModelError> {
        match self {
            Engine::Single(c) => Ok(c.restore_memory(m)?),
            Engine::Coop(_) => Err(no_coop_memory()),
        }
    }
}

/// ecam-core's cooperative controller has no memory()/restore_memory() yet.
fn no_coop_memory() -> ModelError {
    ModelError::Unsupported(
        "the FMU state of the cooperative controller (n_egos > 1) is not available: ecam-core's CoopController cannot save and restore its memory yet (use n_egos = 1, or run without fmi2GetFMUstate/fmi2SetFMUstate)".into(),
    )
}

/// Write a controller memory.
pub fn write_memory(w: &mut Writer, m: &ControllerMemory) {
    w.arrays(&m.plan);
    w.bool(m.has_plan);
    w.bool(m.collision_predicted);
    w.f64(m.mu);
    w.arrays(&m.hk);
    w.bools(&m.hk_valid);
    w.arrays(&m.pose_prev);
    w.arrays(&m.g_prev);
    w.bool(m.mitigating);
}

/// Read a controller memory; every real must be finite (the lengths and the damping are
/// checked by `Controller::restore_memory`).
pub fn read_memory(r: &mut Reader) -> Result<ControllerMemory, FormatError> {
    Ok(ControllerMemory {
        plan: r.finite_arrays("memory: plan")?,
        has_plan: r.bool()?,
        collision_predicted: r.bool()?,
        mu: r.finite("memory: damping")?,
        hk: r.finite_arrays("memory: stage Hessian")?,
        hk_valid: r.bools()?,
        pose_prev: r.finite_arrays("memory: previous pose")?,
        g_prev: r.finite_arrays("memory: previous gradient")?,
        mitigating: r.bool()?,
    })
}

/// Read a road file of at most [`ROAD_FILE_MAX_BYTES`].
fn read_road_file(path: &std::path::Path) -> std::io::Result<String> {
    let f = std::fs::File::open(path)?;
    if !f.metadata()?.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    let mut text = String::new();
    f.take(ROAD_FILE_MAX_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > ROAD_FILE_MAX_BYTES {
        let why = format!("larger than {} MiB: not a road file", ROAD_FILE_MAX_BYTES >> 20);
        return Err(std::io::Error::other(why));
    }
    Ok(text)
}

/// The road from `road_file` and the `road.line*` parameters.
pub fn road(l: &Layout, v: &Values, env: &Env) -> Result<Road, ModelError> {
    let file = v.string(l.road_file);
    let bad = |why: String| ModelError::Road { file: file.clone(), why };
    let mut road = if file.is_empty() {
        Road::new("fmu", vec![]).map_err(|e| bad(e.to_string()))?
    } else {
        let path = resource_path(env, &file).ok_or_else(|| bad("a relative path, but the importer gave no resource location".into()))?;
        let text = read_road_file(&path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
        Road::from_toml(&text, &path.display().to_string()).map_err(|e| bad(e.to_string()))?
    };
    for (k, li) in l.lines.iter().enumerate() {
        if !v.bools[li[0]] {
            continue;
        }
        let a = [v.reals[li[1]], v.reals[li[2]]];
        let b = [v.reals[li[3]], v.reals[li[4]]];
        if a == b {
            return Err(bad(format!("road.line{k}: points a and b coincide ({a:?})")));
        }
        road.boundaries.push(Boundary::Line {
            a,
            b,
            offroad: if v.bools[li[5]] { Side::Left } else { Side::Right },
        });
    }
    road.prepare();
    Ok(road)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_round_trip_and_non_finite_refused() {
        let m = ControllerMemory {
            plan: vec![[0.1, 0.2]; 3],
            has_plan: true,
            collision_predicted: false,
            mu: 1e-6,
            hk: vec![[0.5; 9]; 4],
            hk_valid: vec![true, false, true, true],
            pose_prev: vec![[1.0, 2.0, 3.0]; 4],
            g_prev: vec![[4.0, 5.0, 6.0]; 4],
            mitigating: true,
        };
        let mut w = Writer::default();
        write_memory(&mut w, &m);
        assert_eq!(read_memory(&mut Reader::new(&w.0)), Ok(m.clone()));
        let mut bad = m;
        bad.plan[1][0] = f64::NAN;
        let mut w = Writer::default();
        write_memory(&mut w, &bad);
        assert!(read_memory(&mut Reader::new(&w.0)).is_err());
    }

    #[test]
    fn road_files_are_capped() {
        if std::path::Path::new("/dev/zero").exists() {
            // issue 15: /dev/zero was read until out of memory
            let e = read_road_file(std::path::Path::new("/dev/zero")).expect_err("a device");
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let dir = std::env::temp_dir().join(format!("ecam-fmu-road-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let big = dir.join("big.toml");
        let f = std::fs::File::create(&big).expect("create");
        f.set_len(ROAD_FILE_MAX_BYTES + 1).expect("sparse file");
        let e = read_road_file(&big).expect_err("too big");
        assert!(e.to_string().contains("MiB"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
