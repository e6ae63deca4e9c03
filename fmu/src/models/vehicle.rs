//! The vehicle FMU: the plant (unicycle or dynamic bicycle) integrated by classical RK4 with
//! the inputs held over each communication step and applied as given (no saturation).

use crate::codec::{Reader, Writer};
use crate::model::{Env, Model, ModelError, ParamError, Values};
use crate::models::params::{input_ranges, param, plant_params, state_vars, HasPlant, ParamSet, PlantConfig};
use crate::variables::{InitialDependencies, Start, Table, TableBuilder, Type, Variability, ANY};
use ecam_core::model::{AnyModel, ModelKind, VehicleModel};
use std::sync::OnceLock;

/// The vehicle's configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleConfig {
    pub plant: PlantConfig,
    pub substeps: usize,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            plant: PlantConfig::default(),
            substeps: 10,
        }
    }
}

impl HasPlant for VehicleConfig {
    fn plant(&mut self) -> &mut PlantConfig {
        &mut self.plant
    }
}

/// The variables of the vehicle and where each one is.
#[derive(Debug)]
pub struct Layout {
    pub table: Table,
    pub params: ParamSet<VehicleConfig>,
    /// initial X, Y, psi, u, v, r
    pub x0: [usize; 6],
    /// r, a, F_xT, delta
    pub u: [usize; 4],
    /// X, Y, psi, u, v, r
    pub x: [usize; 6],
}

fn build_layout() -> Layout {
    let mut b = TableBuilder::default();
    let mut list = plant_params();
    list.push(param!(
        VehicleConfig,
        "substeps",
        Count,
        None,
        (Some(1.0), Some(10000.0)),
        "classical RK4 steps per communication step (inputs held)",
        substeps
    ));
    let default = VehicleConfig::default();
    let params = ParamSet::declare(list, &default, &default.plant.ranges(), &mut b);
    let names = state_vars();
    let mut x0 = [0; 6];
    for (i, (n, unit, d, range)) in names.iter().enumerate() {
        x0[i] = b.parameter(
            &format!("x0.{n}"),
            Some(unit),
            Start::Real(0.0),
            *range,
            &format!("initial state: {d}"),
        );
    }
    let (yaw_rate, accel, _) = input_ranges();
    let inputs = [
        ("u.r", "rad/s", yaw_rate, "yaw-rate input r (unicycle), applied as given"),
        ("u.a", "m/s2", accel, "acceleration input a (unicycle), applied as given"),
        ("u.F_xT", "N", ANY, "total longitudinal tyre force F_xT (bicycle), applied as given"),
        ("u.delta", "rad", ANY, "steering angle delta (bicycle), applied as given"),
    ];
    let mut u = [0; 4];
    for (i, (n, unit, range, d)) in inputs.iter().enumerate() {
        u[i] = b.real_in(n.to_string(), unit, 0.0, *range, d);
    }
    let mut x = [0; 6];
    for (i, (n, unit, d, _)) in names.iter().enumerate() {
        // in initialization mode the state is the initial state
        let init = InitialDependencies::On(vec![x0[i]]);
        x[i] = b.output(
            format!("x.{n}"),
            Type::Real,
            Some(unit),
            Variability::Continuous,
            init,
            &format!("state: {d}"),
        );
    }
    let table = b.finish(
        "ecam_vehicle",
        "ecam vehicle plant: unicycle or dynamic bicycle model integrated by classical RK4",
        "fmi2DoStep(t, h) integrates the model over [t, t+h] with `substeps` classical RK4 steps, the inputs held constant (zero-order hold); the outputs are the state at t+h. In initialization mode the outputs are the initial state x0.",
    );
    Layout { table, params, x0, u, x }
}

/// The vehicle's layout (built once).
pub fn layout() -> &'static Layout {
    static L: OnceLock<Layout> = OnceLock::new();
    L.get_or_init(build_layout)
}

/// The vehicle's variable table.
pub fn table() -> &'static Table {
    &layout().table
}

/// The vehicle FMU's model.
#[derive(Debug, Default)]
pub struct VehicleFmu {
    /// The model, its sub-steps and its state (after the build).
    built: Option<(AnyModel, usize, Vec<f64>)>,
}

impl VehicleFmu {
    fn write_outputs(z: &[f64], v: &mut Values) {
        for (i, &o) in layout().x.iter().enumerate() {
            v.reals[o] = z.get(i).copied().unwrap_or(0.0);
        }
    }
}

impl Model for VehicleFmu {
    fn table(&self) -> &'static Table {
        table()
    }

    fn initial_outputs(&self, _v: &mut Values) {}

    fn check_parameters(&self, v: &Values, changed: &[usize]) -> Result<(), ParamError> {
        let l = layout();
        let plant = l.params.read(&VehicleConfig::default(), v)?.plant;
        l.params.refuse(plant.failures(), Some(changed))
    }

    fn build(&mut self, v: &Values, _env: &Env) -> Result<(), ModelError> {
        if self.built.is_none() {
            let l = layout();
            let c = l.params.read(&VehicleConfig::default(), v)?;
            l.params.refuse(c.plant.failures(), None)?;
            let m = c.plant.model();
            let z = vec![0.0; m.nx()];
            self.built = Some((m, c.substeps, z));
        }
        Ok(())
    }

    fn parameters_changed(&mut self) {
        self.built = None;
    }

    fn inputs_changed(&mut self) {}

    fn initialize(&mut self, v: &mut Values, env: &Env) -> Result<(), ModelError> {
        self.build(v, env)?;
        if let Some((_, _, z)) = self.built.as_mut() {
            for (x, &i) in z.iter_mut().zip(&layout().x0) {
                *x = v.reals[i];
            }
            Self::write_outputs(z, v);
        }
        Ok(())
    }

    fn do_step(&mut self, v: &mut Values, h: f64, env: &Env) -> Result<Option<String>, ModelError> {
        let l = layout();
        let Some((m, n, z)) = self.built.as_mut() else {
            return Err(ModelError::Unsupported("the vehicle is not built".into()));
        };
        let u = match m.kind() {
            ModelKind::Unicycle => [v.reals[l.u[0]], v.reals[l.u[1]]],
            ModelKind::Bicycle => [v.reals[l.u[2]], v.reals[l.u[3]]],
        };
        let mut next = z.clone();
        m.rk4(&mut next, &u, h, *n);
        if let Some(i) = next.iter().position(|x| !x.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "vehicle state",
                name: m.state_names()[i],
                value: next[i],
            });
        }
        *z = next;
        Self::write_outputs(z, v);
        Ok(env.verbose.then(|| format!("RK4 over {h} s in {n} sub-steps: state {z:?}")))
    }

    fn save(&self) -> Result<Vec<u8>, ModelError> {
        let mut w = Writer::default();
        w.bool(self.built.is_some());
        if let Some((_, _, z)) = &self.built {
            w.f64s(z);
        }
        Ok(w.0)
    }

    fn restore(&mut self, v: &Values, env: &Env, memory: &[u8]) -> Result<(), ModelError> {
        let mut r = Reader::new(memory);
        let mut trial = VehicleFmu::default();
        if r.bool()? {
            let z = r.finite_f64s("vehicle state")?;
            r.end()?;
            trial.build(v, env)?;
            if let Some((m, _, state)) = trial.built.as_mut() {
                if z.len() != state.len() {
                    return Err(ModelError::Unsupported(format!(
                        "the FMU state holds a vehicle state of length {} for a model with {}",
                        z.len(),
                        m.nx()
                    )));
                }
                *state = z;
            }
        } else {
            r.end()?;
        }
        *self = trial;
        Ok(())
    }

    fn reset(&mut self) {
        self.built = None;
    }
}
