//! Scenario files, their cases, roads, one closed-loop run (of the ego, or of the K egos of a
//! cooperative case) and the offline bound of one case.

use crate::controller::{model_kind, Body, Model, Obstacle};
use crate::{err, json};
use ecam_core::scenario::{self, Case as CoreCase, Protection};
use ecam_core::scene::sumo_net::{Net, RoadWindow};
use ecam_core::scene::Road as CoreRoad;
use ecam_core::sim::bound::{BoundConfig, BoundRule};
use ecam_study::plan::replay_command;
use ecam_study::run_doc::RunJson;
use pyo3::prelude::*;
use std::path::PathBuf;

/// A road: its boundaries (line charges and off-road regions).
#[pyclass(module = "ecam._ecam", from_py_object)]
#[derive(Clone, Debug)]
pub struct Road {
    pub inner: CoreRoad,
}

#[pymethods]
impl Road {
    /// A `road.toml` file.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Road> {
        Ok(Road {
            inner: CoreRoad::from_file(&path).map_err(err)?,
        })
    }
    /// The road of a SUMO network (`ecam road`): the outline of the area `vclass` may drive on,
    /// within `radius` m of `points` (all of the network without them).
    #[staticmethod]
    #[pyo3(signature = (path, vclass = "passenger", points = None, radius = 150.0))]
    fn from_net(path: PathBuf, vclass: &str, points: Option<Vec<[f64; 2]>>, radius: f64) -> PyResult<Road> {
        let net = Net::from_file(&path).map_err(err)?;
        let window = points.map(|p| RoadWindow {
            points: p.into_iter().map(|q| ecam_core::geometry::V2::new(q[0], q[1])).collect(),
            radius,
        });
        Ok(Road {
            inner: net.road(vclass, window.as_ref()).map_err(err)?,
        })
    }
    /// No boundaries at all.
    #[staticmethod]
    fn empty() -> Road {
        Road {
            inner: CoreRoad::default(),
        }
    }
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }
    #[getter]
    fn lane_width(&self) -> f64 {
        self.inner.lane_width
    }
    /// How many boundaries.
    fn __len__(&self) -> usize {
        self.inner.boundaries.len()
    }
    /// The road as `road.toml` text.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(err)
    }
    fn __repr__(&self) -> String {
        format!("Road(name={:?}, boundaries={})", self.inner.name, self.inner.boundaries.len())
    }
}

/// One case of a scenario file, ready to run.
#[pyclass(module = "ecam._ecam", from_py_object)]
#[derive(Clone, Debug)]
pub struct Case {
    pub inner: CoreCase,
}

#[pymethods]
impl Case {
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }
    #[getter]
    fn source(&self) -> PathBuf {
        self.inner.source.clone()
    }
    /// Its index in the file's grid (None for a one-case file).
    #[getter]
    fn index(&self) -> Option<usize> {
        self.inner.grid_index
    }
    /// The grid values of this case, [(field, value in SI)].
    #[getter]
    fn params(&self) -> Vec<(String, f64)> {
        self.inner.params.clone()
    }
    #[getter]
    fn model(&self) -> Model {
        Model { inner: self.inner.model() }
    }
    #[getter]
    fn protection(&self) -> String {
        self.inner.file.protection.to_string()
    }
    #[getter]
    fn road(&self) -> Road {
        Road {
            inner: self.inner.road.clone(),
        }
    }
    #[getter]
    fn body(&self) -> Body {
        Body { inner: self.inner.body() }
    }
    /// The ego's initial state (the model's full state).
    #[getter]
    fn ego_state(&self) -> Vec<f64> {
        self.inner.ego_state()
    }
    /// The obstacles at t = 0.
    #[getter]
    fn obstacles(&self) -> Vec<Obstacle> {
        self.inner.obstacles().into_iter().map(|inner| Obstacle { inner }).collect()
    }
    /// The MPC settings (Q set by the protection mode) as JSON.
    fn settings_json(&self) -> PyResult<String> {
        json(&self.inner.mpc_settings())
    }
    /// The closed-loop step of the case (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.file.mpc.dt
    }
    /// The closed loop's plant sub-steps per period (RK4; `[sim] substeps`).
    #[getter]
    fn substeps(&self) -> usize {
        self.inner.file.sim.substeps.max(1)
    }
    /// The file's obstacles' inputs and later input changes: [(t, [r, a]), ...] per obstacle,
    /// the first at t = 0.
    #[getter]
    fn schedules(&self) -> Vec<Vec<(f64, [f64; 2])>> {
        self.inner
            .file
            .obstacles
            .iter()
            .map(|o| {
                std::iter::once((0.0, o.inputs))
                    .chain(o.schedule.iter().map(|e| (e.t, e.inputs)))
                    .collect()
            })
            .collect()
    }
    /// The same case with another model, protection mode or driver charge.
    #[pyo3(signature = (model = None, protection = None, q = None))]
    fn with_(&self, model: Option<&str>, protection: Option<&str>, q: Option<f64>) -> PyResult<Case> {
        let mut c = self.inner.clone();
        if let Some(m) = model {
            c = c.with_model(model_kind(m)?);
        }
        if let Some(p) = protection {
            c = c.with_protection(p.parse::<Protection>().map_err(|e| err(format!("protection: {e}")))?);
        }
        if let Some(q) = q {
            c.file.protection_q = ecam_study::plan::check_charge(q).map_err(err)?;
        }
        Ok(Case { inner: c })
    }
    /// The `ecam run` command that replays it.
    fn replay(&self) -> String {
        replay_command(&self.inner, None, true)
    }
    /// Run the closed loop with the MPC (GIL released): the `ecam run --json` document and the
    /// outcome's one-line summary (what `ecam run` prints).
    fn run_json(&self, py: Python<'_>) -> PyResult<(String, String)> {
        let c = &self.inner;
        let run = py.detach(|| c.run()).map_err(|e| err(format!("{}: {e}", c.source.display())))?;
        Ok((json(&RunJson::of(c, &run, None))?, run.outcome.summary()))
    }
    /// The indices of the file's obstacles that are controlled too (`cooperative`: egos of one
    /// shared MPC, paper Case IV); empty for a one-ego case.
    #[getter]
    fn cooperative(&self) -> Vec<usize> {
        self.inner.file.cooperative.clone()
    }
    /// Run the cooperative closed loop (the ego and the `cooperative` vehicles as the egos of
    /// one MPC; GIL released): the `ecam run --json` document and each ego's one-line summary.
    fn run_cooperative_json(&self, py: Python<'_>) -> PyResult<(String, Vec<String>)> {
        let c = &self.inner;
        if c.file.cooperative.is_empty() {
            return Err(err(format!("{}: the case has no `cooperative` vehicles", c.source.display())));
        }
        let run = py
            .detach(|| c.run_cooperative())
            .map_err(|e| err(format!("{}: {e}", c.source.display())))?;
        let summaries = run.outcomes.iter().map(|o| o.summary()).collect();
        Ok((json(&RunJson::of_cooperative(c, &run, None))?, summaries))
    }
    /// The offline upper bound of this case (`ecam bound`): whether any collision-free open-loop
    /// input sequence exists, searched with `random` random sequences after the exhaustive part
    /// (default: `ecam bound`'s); by the strict rule (no contact until `sim.strict_until`) when
    /// `strict`; seeded with the controller's other first moves when `first_moves` (`ecam bound
    /// --first-moves`); over all egos' inputs of a case with `cooperative` vehicles unless
    /// `cooperative` is false (`--no-cooperative`).
    #[pyo3(signature = (random = None, strict = false, first_moves = false, cooperative = true))]
    fn bound_json(&self, py: Python<'_>, random: Option<usize>, strict: bool, first_moves: bool, cooperative: bool) -> PyResult<String> {
        let c = self.inner.clone();
        let cfg = BoundConfig {
            random: random.unwrap_or(BoundConfig::default().random),
            rule: if strict { BoundRule::Strict } else { BoundRule::Paper },
            ..BoundConfig::default()
        };
        let r = py.detach(|| {
            let seeds = if first_moves {
                ecam_study::bound::first_move_seeds_of(&c, cooperative, &cfg)
            } else {
                vec![]
            };
            ecam_study::bound::search_one(&c, cooperative, &seeds, &cfg)
        });
        json(&r.map_err(err)?)
    }
    fn __repr__(&self) -> String {
        format!(
            "Case({:?}, model={}, protection={})",
            self.inner.name, self.inner.file.model, self.inner.file.protection
        )
    }
}

/// Every case of the scenario file at `path`, with numeric overrides (`--set`).
#[pyfunction]
#[pyo3(signature = (path, overrides = vec![]))]
fn load_cases(path: PathBuf, overrides: Vec<(String, f64)>) -> PyResult<Vec<Case>> {
    let cases = scenario::load_with(&path, &overrides).map_err(err)?;
    Ok(cases.into_iter().map(|inner| Case { inner }).collect())
}

/// Case `index` of the Monte Carlo sample of seed `seed` of the file at `path`
/// (`ecam run FILE --sample-case I --seed S`).
#[pyfunction]
fn sampled_case(path: PathBuf, seed: u64, index: usize) -> PyResult<Case> {
    Ok(Case {
        inner: ecam_study::sample::sampled_case(&path, seed, index, &[]).map_err(err)?,
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Road>()?;
    m.add_class::<Case>()?;
    m.add_function(wrap_pyfunction!(load_cases, m)?)?;
    m.add_function(wrap_pyfunction!(sampled_case, m)?)?;
    Ok(())
}
