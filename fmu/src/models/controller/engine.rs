//! What the controller FMU runs: ecam-core's one engine for K egos (`CoopController`; with
//! n_egos = 1 it is the single-ego `Controller`), the road from the parameters, and the byte
//! format of the controller's memory.

use super::layout::{ControllerConfig, Layout};
use crate::codec::{FormatError, Reader, Writer};
use crate::model::{resource_path, Env, ModelError, Values};
use ecam_core::mpc::{ControllerMemory, CoopController, MpcError};
use ecam_core::scene::{Boundary, Road, Side};

/// The controller for the configuration (n_egos egos, one engine).
pub fn controller(config: &ControllerConfig, road: Road) -> Result<CoopController, MpcError> {
    CoopController::new(
        config.plant.model(),
        config.mpc_settings(),
        config.body.clone(),
        road,
        config.n_egos,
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
    w.bools(&m.mitigating_egos);
    let hp: Vec<[f64; 36]> = m.hp.iter().map(|h| std::array::from_fn(|i| h[i / 6][i % 6])).collect();
    w.arrays(&hp);
    w.bools(&m.hp_valid);
    w.arrays(&m.pp_prev);
    w.arrays(&m.gp_prev);
}

/// Read a controller memory; every real must be finite (the lengths and the damping are
/// checked by `CoopController::restore_memory`).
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
        mitigating_egos: r.bools()?,
        hp: r
            .finite_arrays::<36>("memory: pair Hessian")?
            .iter()
            .map(|h| std::array::from_fn(|i| std::array::from_fn(|j| h[6 * i + j])))
            .collect(),
        hp_valid: r.bools()?,
        pp_prev: r.finite_arrays("memory: previous pair poses")?,
        gp_prev: r.finite_arrays("memory: previous pair gradient")?,
    })
}

/// The road from `road_file` and the `road.line*` parameters.
pub fn road(l: &Layout, v: &Values, env: &Env) -> Result<Road, ModelError> {
    let file = v.string(l.road_file);
    let bad = |why: String| ModelError::Road { file: file.clone(), why };
    let mut road = if file.is_empty() {
        Road::new("fmu", vec![]).map_err(|e| bad(e.to_string()))?
    } else {
        let path = resource_path(env, &file).ok_or_else(|| bad("a relative path, but the importer gave no resource location".into()))?;
        // ecam-core's reader: a regular file of at most 4 MiB (a device or a huge file is an
        // error, not an allocation)
        Road::from_file(&path).map_err(|e| bad(e.to_string()))?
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
            mitigating_egos: vec![true, false],
            hp: vec![[[0.25; 6]; 6]; 2],
            hp_valid: vec![true, false],
            pp_prev: vec![[7.0; 6]; 2],
            gp_prev: vec![[8.0; 6]; 2],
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
}
