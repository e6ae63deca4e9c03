//! The controller FMU: ecam-core's APF+MPC controller behind the [`Model`] trait. One MPC
//! step per communication step; with `compensate_lag` the egos and obstacles are first
//! predicted to the end of the step; with `n_egos` > 1 one MPC plans the egos jointly.

mod engine;
pub mod layout;

use crate::codec::{Reader, Writer};
use crate::machine::Status;
use crate::model::{Env, Model, ModelError, ParamError, Values};
use crate::variables::Table;
use ecam_core::model::{ModelKind, VehicleModel};
use ecam_core::mpc::{ControllerMemory, CoopController};
use ecam_core::scene::{Obstacle, Road};
pub use layout::{layout, ControllerConfig, Layout, MAX_EGOS, N_LINES, N_OBS, N_OTHER_EGOS};

/// The controller's variable table.
pub fn table() -> &'static Table {
    &layout().table
}

#[derive(Debug)]
struct Built {
    config: ControllerConfig,
    engine: CoopController,
    /// A fresh controller's memory (restored before each tentative solve in initialization
    /// mode).
    fresh: ControllerMemory,
}

/// The controller FMU's model.
#[derive(Debug, Default)]
pub struct ControllerModel {
    built: Option<Built>,
    /// compensate_lag: the outputs of initialization mode are up to date with the inputs.
    init_current: bool,
    /// The warning on a communication step that differs from T was given.
    warned_dt: bool,
}

/// The configuration and the road the values describe (ecam-core validates them).
pub fn config_from(v: &Values, env: &Env) -> Result<(ControllerConfig, Road), ModelError> {
    let l = layout();
    let config = l.params.read(&ControllerConfig::default(), v)?;
    l.params.refuse(config.failures(), None)?;
    Ok((config, engine::road(l, v, env)?))
}

impl ControllerModel {
    fn built(&mut self) -> Result<&mut Built, ModelError> {
        self.built
            .as_mut()
            .ok_or_else(|| ModelError::Unsupported("the controller is not built".into()))
    }

    /// The egos' states (the model's length) and the active obstacles from the inputs.
    fn inputs(b: &Built, v: &Values) -> (Vec<Vec<f64>>, Vec<Obstacle>) {
        let l = layout();
        let nx = b.engine.model().nx();
        let x0 = l.egos[..b.config.n_egos]
            .iter()
            .map(|e| e[..nx].iter().map(|&i| v.reals[i]).collect())
            .collect();
        let mut obs = Vec::with_capacity(N_OBS + N_OTHER_EGOS);
        for o in l.obs.iter().filter(|o| v.bools[o[9]]) {
            obs.push(Obstacle {
                state: [v.reals[o[0]], v.reals[o[1]], v.reals[o[2]], v.reals[o[3]]],
                inputs: [v.reals[o[4]], v.reals[o[5]]],
                length: v.reals[o[6]],
                width: v.reals[o[7]],
                weight: v.reals[o[8]],
            });
        }
        for o in l.others.iter().filter(|o| v.bools[o[6]]) {
            obs.push(Obstacle {
                state: [v.reals[o[0]], v.reals[o[1]], v.reals[o[2]], v.reals[o[3]]],
                inputs: [v.reals[o[4]], v.reals[o[5]]],
                length: b.config.body.length,
                width: b.config.body.width,
                weight: 1.0,
            });
        }
        (x0, obs)
    }

    /// The controls being output now, per ego (the model's inputs).
    fn current_controls(b: &Built, v: &Values) -> Vec<[f64; 2]> {
        let off = if b.engine.model().kind() == ModelKind::Bicycle { 2 } else { 0 };
        layout().u[..b.config.n_egos]
            .iter()
            .map(|u| [v.reals[u[off]], v.reals[u[off + 1]]])
            .collect()
    }

    /// One MPC step from `x0`; writes the outputs and returns a summary when `verbose`.
    fn solve(b: &mut Built, v: &mut Values, x0: &[Vec<f64>], obs: &[Obstacle], verbose: bool) -> Result<Option<String>, ModelError> {
        let l = layout();
        let p = b.engine.step(x0, obs)?;
        let off = if b.engine.model().kind() == ModelKind::Bicycle { 2 } else { 0 };
        for k in 0..MAX_EGOS {
            for i in 0..4 {
                v.reals[l.u[k][i]] = 0.0;
            }
            for i in 0..6 {
                v.reals[l.pred[k][i]] = 0.0;
            }
            if let (Some(u), Some(z)) = (p.u.get(k), p.next_states.get(k)) {
                v.reals[l.u[k][off]] = u[0];
                v.reals[l.u[k][off + 1]] = u[1];
                for (i, x) in z.iter().enumerate().take(6) {
                    v.reals[l.pred[k][i]] = *x;
                }
            }
        }
        v.reals[l.energy] = p.solve.energy;
        v.reals[l.energy_next] = p.solve.energy_next;
        v.reals[l.cost] = p.solve.cost;
        v.ints[l.status] = p.solve.status.code();
        v.ints[l.iterations] = p.solve.iterations as i32;
        v.reals[l.solve_time] = p.solve.solve_time;
        v.bools[l.predicted_collision] = p.solve.predicted_collision;
        v.reals[l.cpu_time] = p.solve.cpu_time.unwrap_or(0.0);
        Ok(verbose.then(|| {
            format!(
                "MPC step: status {:?}, {} iterations, energy {:.6e}, u = {:?}, {:.3} ms",
                p.solve.status,
                p.solve.iterations,
                p.solve.energy,
                p.u,
                1e3 * p.solve.solve_time
            )
        }))
    }
}

impl Model for ControllerModel {
    fn table(&self) -> &'static Table {
        table()
    }

    fn initial_outputs(&self, v: &mut Values) {
        v.ints[layout().status] = -1;
    }

    fn check_parameters(&self, v: &Values, changed: &[usize]) -> Result<(), ParamError> {
        let l = layout();
        let config = l.params.read(&ControllerConfig::default(), v)?;
        l.params.refuse(config.failures(), Some(changed))
    }

    fn build(&mut self, v: &Values, env: &Env) -> Result<(), ModelError> {
        if self.built.is_none() {
            let (config, road) = config_from(v, env)?;
            let engine = engine::controller(&config, road)?;
            let fresh = engine.memory();
            self.built = Some(Built { config, engine, fresh });
        }
        Ok(())
    }

    fn parameters_changed(&mut self) {
        self.built = None;
        self.init_current = false;
    }

    fn inputs_changed(&mut self) {
        self.init_current = false;
    }

    fn initialize(&mut self, v: &mut Values, env: &Env) -> Result<(), ModelError> {
        let compensate = layout().params.by_field("compensate_lag").is_some_and(|(_, i)| v.bools[i]);
        if !compensate || self.init_current {
            return Ok(());
        }
        self.build(v, env)?;
        let b = self.built()?;
        // the first control comes from a fresh controller, whatever was tried before
        b.engine.restore_memory(&b.fresh)?;
        let (x0, obs) = Self::inputs(b, v);
        Self::solve(b, v, &x0, &obs, false)?;
        self.init_current = true;
        Ok(())
    }

    fn do_step(&mut self, v: &mut Values, h: f64, env: &Env) -> Result<Option<String>, ModelError> {
        let warned = self.warned_dt;
        let b = self.built()?;
        let dt = b.config.settings.dt;
        let mut warn = false;
        if !warned && (h - dt).abs() > 1e-12 * dt.max(1.0) {
            warn = true;
            (env.log)(
                Status::Warning,
                &format!("fmi2DoStep: the communication step {h} s differs from the MPC step T = {dt} s: one MPC step is taken per communication step"),
            );
        }
        let (mut x0, mut obs) = Self::inputs(b, v);
        if b.config.compensate_lag {
            // predict the egos under the controls being applied now, and the obstacles, to t + h
            let n = b.config.substeps;
            for (z, u) in x0.iter_mut().zip(Self::current_controls(b, v)) {
                b.engine.model().rk4(z, &u, h, n);
            }
            for o in obs.iter_mut() {
                o.advance(h, n);
            }
        }
        let summary = Self::solve(b, v, &x0, &obs, env.verbose)?;
        self.warned_dt |= warn;
        Ok(summary)
    }

    fn save(&self) -> Result<Vec<u8>, ModelError> {
        let mut w = Writer::default();
        w.bool(self.init_current);
        w.bool(self.warned_dt);
        match &self.built {
            Some(b) => {
                w.bool(true);
                engine::write_memory(&mut w, &b.engine.memory());
            }
            None => w.bool(false),
        }
        Ok(w.0)
    }

    fn restore(&mut self, v: &Values, env: &Env, memory: &[u8]) -> Result<(), ModelError> {
        let mut r = Reader::new(memory);
        let mut trial = ControllerModel {
            built: None,
            init_current: r.bool()?,
            warned_dt: r.bool()?,
        };
        if r.bool()? {
            let m = engine::read_memory(&mut r)?;
            r.end()?;
            trial.build(v, env)?;
            trial.built()?.engine.restore_memory(&m)?;
        } else {
            r.end()?;
        }
        *self = trial;
        Ok(())
    }

    fn reset(&mut self) {
        *self = ControllerModel::default();
    }
}
