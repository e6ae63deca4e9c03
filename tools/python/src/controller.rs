//! The controller and its scene from Python: `Obstacle`, `Body`, `Model`, `Controller` (one ego:
//! `ecam_core::mpc::Controller`; K egos: `CoopController`), the collision check and the overlap
//! test the closed loop and the SUMO bridge use.

use crate::scenario::Road;
use crate::{err, json};
use ecam_core::geometry::obb::overlaps as obb_overlaps;
use ecam_core::geometry::V2;
use ecam_core::limits;
use ecam_core::model::{AnyModel, ModelKind, VehicleModel, NU};
use ecam_core::mpc::{CoopController, MpcSettings};
use ecam_core::scene::{EgoBody, Obstacle as CoreObstacle};
use ecam_core::sim::{check_collision as core_check, Hit};
use pyo3::prelude::*;

/// A vehicle around the egos: state [X, Y, ψ, u] (m, m, rad, m/s), inputs [r, a] (rad/s,
/// m/s²) held constant in the prediction, size (m) and weight of its charge.
#[pyclass(module = "ecam._ecam", from_py_object)]
#[derive(Clone, Debug)]
pub struct Obstacle {
    pub inner: CoreObstacle,
}

#[pymethods]
impl Obstacle {
    #[new]
    #[pyo3(signature = (state, inputs = [0.0, 0.0], length = 4.5, width = 1.8, weight = 1.0))]
    fn new(state: [f64; 4], inputs: [f64; 2], length: f64, width: f64, weight: f64) -> PyResult<Self> {
        let inner = CoreObstacle {
            state,
            inputs,
            length,
            width,
            weight,
        };
        inner.validate().map_err(|e| err(format!("Obstacle: {e}")))?;
        Ok(Obstacle { inner })
    }
    #[getter]
    fn state(&self) -> [f64; 4] {
        self.inner.state
    }
    #[getter]
    fn inputs(&self) -> [f64; 2] {
        self.inner.inputs
    }
    #[setter]
    fn set_inputs(&mut self, u: [f64; 2]) {
        self.inner.inputs = u;
    }
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length
    }
    #[getter]
    fn width(&self) -> f64 {
        self.inner.width
    }
    /// Advance by `dt` s under the held inputs (the unicycle, `substeps` RK4 steps; speed ≥ 0):
    /// the motion the MPC predicts.
    #[pyo3(signature = (dt, substeps = 1))]
    fn advance(&mut self, dt: f64, substeps: usize) -> PyResult<()> {
        duration("dt", dt)?;
        self.inner.advance(dt, substeps.max(1));
        Ok(())
    }
    /// A copy to advance on its own (inputs kept as they are, checked or not).
    fn copy(&self) -> Obstacle {
        self.clone()
    }
    fn __copy__(&self) -> Obstacle {
        self.clone()
    }
    /// The four corners of its footprint, [[x, y], ...].
    fn corners(&self) -> Vec<[f64; 2]> {
        self.inner.corners().iter().map(|c| [c.x, c.y]).collect()
    }
    fn __repr__(&self) -> String {
        let o = &self.inner;
        format!(
            "Obstacle(state={:?}, inputs={:?}, length={}, width={})",
            o.state, o.inputs, o.length, o.width
        )
    }
}

/// Whether two convex footprints (corner lists) overlap (separating axes). Every corner must be
/// finite (a NaN fails every separating-axis test, which would read as an overlap).
#[pyfunction]
fn overlaps(a: Vec<[f64; 2]>, b: Vec<[f64; 2]>) -> PyResult<bool> {
    for (name, p) in [("a", &a), ("b", &b)] {
        if let Some((i, q)) = p.iter().enumerate().find(|(_, q)| !q.iter().all(|x| x.is_finite())) {
            return Err(err(format!("{name}[{i}] = {q:?}: the corners must be finite")));
        }
    }
    let v = |p: &[[f64; 2]]| p.iter().map(|q| V2::new(q[0], q[1])).collect::<Vec<V2>>();
    Ok(obb_overlaps(&v(&a), &v(&b)))
}

/// The ego's body: footprint, driver's seat (body frame, x forward, y left) and the half-extents
/// of the driver zone around it.
#[pyclass(module = "ecam._ecam", from_py_object)]
#[derive(Clone, Debug)]
pub struct Body {
    pub inner: EgoBody,
}

#[pymethods]
impl Body {
    #[new]
    #[pyo3(signature = (length = 4.5, width = 1.8, driver_seat = [0.4, 0.4], driver_zone_half = [0.6, 0.5]))]
    fn new(length: f64, width: f64, driver_seat: [f64; 2], driver_zone_half: [f64; 2]) -> PyResult<Self> {
        let inner = EgoBody {
            length,
            width,
            driver_seat,
            driver_zone_half,
        };
        inner.validate().map_err(|e| err(format!("Body: {e}")))?;
        Ok(Body { inner })
    }
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length
    }
    #[getter]
    fn width(&self) -> f64 {
        self.inner.width
    }
    fn __repr__(&self) -> String {
        format!("Body(length={}, width={})", self.inner.length, self.inner.width)
    }
}

/// A vehicle model with its parameters: "unicycle" (state X, Y, ψ, u) or "bicycle" (X, Y, ψ, u,
/// v, r); inputs [r or δ, a].
#[pyclass(module = "ecam._ecam", from_py_object)]
#[derive(Clone, Debug)]
pub struct Model {
    pub inner: AnyModel,
}

pub(crate) fn model_kind(name: &str) -> PyResult<ModelKind> {
    name.parse::<ModelKind>().map_err(|e| err(format!("model {name:?}: {e}")))
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (kind = "unicycle"))]
    fn new(kind: &str) -> PyResult<Self> {
        Ok(Model {
            inner: AnyModel::default_of(model_kind(kind)?),
        })
    }
    #[getter]
    fn kind(&self) -> String {
        self.inner.kind().to_string()
    }
    #[getter]
    fn state_names(&self) -> Vec<&'static str> {
        self.inner.state_names().to_vec()
    }
    #[getter]
    fn input_names(&self) -> Vec<&'static str> {
        self.inner.input_names().to_vec()
    }
    /// The full state of pose and speed [X, Y, ψ, u] (the bicycle's v = r = 0).
    fn state_from_pose(&self, s: [f64; 4]) -> Vec<f64> {
        self.inner.state_from_unicycle(s)
    }
    /// `state` advanced by `t` s under input `u` ([r, a]), `substeps` RK4 steps (the plant).
    #[pyo3(signature = (state, u, t, substeps = 1))]
    fn rk4(&self, state: Vec<f64>, u: [f64; NU], t: f64, substeps: usize) -> PyResult<Vec<f64>> {
        if state.len() != self.inner.nx() {
            return Err(err(format!(
                "state has {} components, the {} model needs {}",
                state.len(),
                self.kind(),
                self.inner.nx()
            )));
        }
        duration("t", t)?;
        if let Some(k) = u.iter().position(|x| !x.is_finite()) {
            return Err(err(format!("u[{k}] = {}: must be finite", u[k])));
        }
        let mut z = state;
        self.inner.rk4(&mut z, &u, t, substeps.max(1));
        Ok(z)
    }
}

/// A time span to integrate over: finite and ≥ 0 (ecam-core's [`limits::TIME`]).
fn duration(name: &str, t: f64) -> PyResult<()> {
    if limits::TIME.contains(t) {
        Ok(())
    } else {
        Err(err(format!("{name} = {t}: must be in {}", limits::TIME)))
    }
}

/// The first contact of ego state `state` (body `body`) with `obstacles` or `road`, as the closed
/// loop checks it: None, or a dict with `with` ("obstacle", "road"), `index`, `point` (world
/// frame, m) and `driver_zone`. The state must be finite, as `Controller.step` checks it (a NaN
/// pose would read as a collision).
#[pyfunction]
#[pyo3(signature = (state, obstacles, body = None, road = None))]
fn check_collision(
    py: Python<'_>,
    state: Vec<f64>,
    obstacles: Vec<Obstacle>,
    body: Option<Body>,
    road: Option<Road>,
) -> PyResult<Option<Py<PyAny>>> {
    if state.len() < 3 {
        return Err(err(format!("state has {} components: needs at least X, Y, ψ", state.len())));
    }
    if let Some((i, v)) = state.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        let name = ["X", "Y", "ψ"].get(i).map_or(String::new(), |n| format!(" ({n})"));
        return Err(err(format!("state component {i}{name} is {v}: must be finite")));
    }
    let obs: Vec<CoreObstacle> = obstacles.into_iter().map(|o| o.inner).collect();
    let body = body.map(|b| b.inner).unwrap_or_default();
    let road = road.map(|r| r.inner).unwrap_or_default();
    let Some((hit, point, zone)) = core_check(&state, &obs, &body, &road) else {
        return Ok(None);
    };
    let (with, index) = match hit {
        Hit::Obstacle { index } => ("obstacle", index),
        Hit::Road { index } => ("road", index),
        Hit::Ego { index } => ("ego", index),
    };
    let d = pyo3::types::PyDict::new(py);
    d.set_item("with", with)?;
    d.set_item("index", index)?;
    d.set_item("point", point)?;
    d.set_item("driver_zone", zone)?;
    Ok(Some(d.into_any().unbind()))
}

/// MPC settings from their JSON (every field of `[mpc]` of a scenario file), checked. An error
/// names the field by its path in the dict (`settings.mitigation.trigger: …`), not a position in
/// JSON the caller never wrote.
pub(crate) fn settings_of(text: Option<&str>) -> PyResult<MpcSettings> {
    let s: MpcSettings = match text {
        None => MpcSettings::default(),
        Some(t) => serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(t)).map_err(|e| {
            let why = e.inner().to_string();
            let why = why.rsplit_once(" at line ").map_or(why.as_str(), |(w, _)| w);
            match e.path().to_string().as_str() {
                "." => err(format!("settings: {why}")),
                path => err(format!("settings.{path}: {why}")),
            }
        })?,
    };
    s.validate().map_err(|e| err(format!("settings: {e}")))?;
    Ok(s)
}

/// Check MPC settings given as JSON; returns them complete (defaults filled in) as JSON.
#[pyfunction]
fn settings_json(text: Option<&str>) -> PyResult<String> {
    json(&settings_of(text)?)
}

/// The MPC for `egos` egos (1: the paper's controller; K ≥ 2: one cooperative MPC over all).
#[pyclass(module = "ecam._ecam")]
#[derive(Debug)]
pub struct Controller {
    single: Option<ecam_core::mpc::Controller>,
    coop: Option<CoopController>,
    model: AnyModel,
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (model = None, settings = None, road = None, body = None, egos = 1))]
    fn new(model: Option<Model>, settings: Option<&str>, road: Option<Road>, body: Option<Body>, egos: usize) -> PyResult<Self> {
        let model = model.map(|m| m.inner).unwrap_or_else(|| AnyModel::default_of(ModelKind::Unicycle));
        let settings = settings_of(settings)?;
        let body = body.map(|b| b.inner).unwrap_or_default();
        let road = road.map(|r| r.inner).unwrap_or_default();
        if egos == 0 {
            return Err(err("egos = 0: the controller needs at least one ego"));
        }
        let (single, coop) = if egos == 1 {
            (
                Some(ecam_core::mpc::Controller::new(model.clone(), settings, body, road).map_err(err)?),
                None,
            )
        } else {
            (
                None,
                Some(CoopController::new(model.clone(), settings, body, road, egos).map_err(err)?),
            )
        };
        Ok(Controller { single, coop, model })
    }

    /// One control step from the egos' states (one state, or one per ego) among `obstacles`;
    /// the step's output as JSON (`StepOutput` or `CoopStepOutput`), the plan (inputs over the
    /// horizon, per ego) and its predicted states (per ego, z_0 … z_N). The GIL is released
    /// during the solve.
    #[allow(clippy::type_complexity)]
    fn step_json(
        &mut self,
        py: Python<'_>,
        states: Vec<Vec<f64>>,
        obstacles: Vec<Obstacle>,
    ) -> PyResult<(String, Vec<Vec<[f64; NU]>>, Vec<Vec<Vec<f64>>>)> {
        let obs: Vec<CoreObstacle> = obstacles.into_iter().map(|o| o.inner).collect();
        if let Some(c) = self.single.as_mut() {
            if states.len() != 1 {
                return Err(err(format!("{} ego states given, the controller has 1 ego", states.len())));
            }
            let out = py.detach(|| c.step(&states[0], &obs)).map_err(err)?;
            return Ok((json(&out)?, vec![c.plan().to_vec()], vec![c.predicted_states(&states[0])]));
        }
        let c = self.coop.as_mut().ok_or_else(|| err("controller not built"))?;
        let out = py.detach(|| c.step(&states, &obs)).map_err(err)?;
        let plans = (0..states.len()).map(|e| c.plan(e).to_vec()).collect();
        let predicted = (0..states.len()).map(|e| c.predicted_states(e, &states[e])).collect();
        Ok((json(&out)?, plans, predicted))
    }

    /// Forget the warm start (a new emergency).
    fn reset(&mut self) {
        if let Some(c) = self.single.as_mut() {
            c.reset();
        }
        if let Some(c) = self.coop.as_mut() {
            c.reset();
        }
    }

    #[getter]
    fn egos(&self) -> usize {
        self.coop.as_ref().map_or(1, |c| c.n_egos())
    }

    #[getter]
    fn model(&self) -> Model {
        Model { inner: self.model.clone() }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Obstacle>()?;
    m.add_class::<Body>()?;
    m.add_class::<Model>()?;
    m.add_class::<Controller>()?;
    m.add_function(wrap_pyfunction!(overlaps, m)?)?;
    m.add_function(wrap_pyfunction!(check_collision, m)?)?;
    m.add_function(wrap_pyfunction!(settings_json, m)?)?;
    Ok(())
}
