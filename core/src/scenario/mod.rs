//! Scenario files: one case, or a grid of cases, in TOML. The format is documented in
//! `docs/scenario-format.md`; in short:
//!
//! ```toml
//! name = "Case I"
//! road = "road.toml"            # relative to this file
//! model = "unicycle"            # or "bicycle"
//! protection = "on"             # driver point charge Q = protection_q; "off": Q = 0
//! [ego]
//! state = [7.0, 5.4, 0.0, 25.0] # X, Y, ψ, u (m, m, rad, m/s)
//! [[obstacle]]
//! state = [9.0, 9.0, 0.0, 25.0]
//! inputs = [-1.5707963267948966, 3.0]   # r, a (rad/s, m/s²), constant
//! [mpc]                          # any MpcSettings field
//! horizon = 20
//! [sim]                          # any SimConfig field
//! t_max = 5.0
//! [grid]                         # optional: a grid of cases (cartesian product of axes)
//! [[grid.axis]]
//! field = "ego.state.3"
//! unit = "mph"
//! values = [45, 80]
//! [sample]                       # optional: ranges for a Monte Carlo study, read by
//!                                # ecam-study (`ecam campaign --sample N`), not here
//! ```

mod check;
mod cooperative;
mod paths;
mod profile;
mod template;

pub use check::{ranges_table, road_path};
pub use cooperative::Parties;
pub use paths::{parse_override, Axis, Grid};
pub use profile::Profile;
pub use template::Template;

use crate::limits::{self, FieldError};
use crate::model::{AnyModel, Bicycle, BicycleParams, ModelKind, Unicycle};
use crate::mpc::{Controller, MpcError, MpcSettings};
use crate::scene::{EgoBody, Obstacle, Road, RoadError};
use crate::sim::{self, RunResult, SimConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// 1 mph in m/s.
pub const MPH: f64 = 0.44704;

/// Protection mode: the driver's point charge on (Q = `protection_q`) or off (Q = 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Protection {
    #[default]
    On,
    Off,
}

impl std::str::FromStr for Protection {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "on" => Ok(Protection::On),
            "off" => Ok(Protection::Off),
            o => Err(format!("unknown protection mode {o:?} (expected on or off)")),
        }
    }
}

impl std::fmt::Display for Protection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Protection::On => "on",
            Protection::Off => "off",
        })
    }
}

/// The ego in a scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgoSpec {
    /// [X, Y, ψ, u] (m, m, rad, m/s); the bicycle starts with v = r = 0.
    pub state: [f64; 4],
    #[serde(default = "default_length")]
    pub length: f64,
    #[serde(default = "default_width")]
    pub width: f64,
    /// Driver's seat in the body frame (x forward, y left).
    #[serde(default = "default_seat")]
    pub driver_seat: [f64; 2],
    /// Half-extents of the driver zone around the seat.
    #[serde(default = "default_zone")]
    pub driver_zone_half: [f64; 2],
}

impl EgoSpec {
    /// The ego's body (footprint, seat, driver zone).
    pub fn body(&self) -> EgoBody {
        EgoBody {
            length: self.length,
            width: self.width,
            driver_seat: self.driver_seat,
            driver_zone_half: self.driver_zone_half,
        }
    }
}

fn default_length() -> f64 {
    4.5
}
fn default_width() -> f64 {
    1.8
}
fn default_seat() -> [f64; 2] {
    EgoBody::default().driver_seat
}
fn default_zone() -> [f64; 2] {
    EgoBody::default().driver_zone_half
}
fn one() -> f64 {
    1.0
}

/// An input change of an obstacle at time `t`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleEntry {
    pub t: f64,
    pub inputs: [f64; 2],
}

/// An obstacle in a scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// [X, Y, ψ, u] (m, m, rad, m/s).
    pub state: [f64; 4],
    /// Constant inputs [r, a] (rad/s, m/s²) from t = 0.
    #[serde(default)]
    pub inputs: [f64; 2],
    /// Later input changes (applied from their time on; the MPC predicts with the current one).
    #[serde(default)]
    pub schedule: Vec<ScheduleEntry>,
    #[serde(default = "default_length")]
    pub length: f64,
    #[serde(default = "default_width")]
    pub width: f64,
    #[serde(default = "one")]
    pub weight: f64,
}

impl ObstacleSpec {
    /// The obstacle at t = 0 (its `inputs`, before any `schedule` entry).
    pub fn obstacle(&self) -> Obstacle {
        Obstacle {
            state: self.state,
            inputs: self.inputs,
            length: self.length,
            width: self.width,
            weight: self.weight,
        }
    }
}

/// A scenario file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Road file, relative to the scenario file.
    pub road: String,
    #[serde(default)]
    pub model: ModelKind,
    #[serde(default)]
    pub protection: Protection,
    /// Driver's point charge when protection is on (C). The paper: 3 C.
    #[serde(default = "default_q")]
    pub protection_q: f64,
    pub ego: EgoSpec,
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleSpec>,
    #[serde(default)]
    pub mpc: MpcSettings,
    #[serde(default)]
    pub sim: SimConfig,
    #[serde(default)]
    pub unicycle: Unicycle,
    #[serde(default)]
    pub bicycle: BicycleParams,
    #[serde(default)]
    pub grid: Option<Grid>,
    /// The `[sample]` table of ranges for a Monte Carlo study, read by ecam-study (`ecam
    /// campaign --sample N`): taken out of the file before its cases are made, so always
    /// None in a case (listed here so that a misspelt table is told its name).
    #[serde(default, skip_serializing)]
    pub sample: Option<toml::Value>,
    /// Indices of obstacles that are controlled too (cooperative control, paper Case IV):
    /// they become egos of one shared MPC whose cost is the system's total potential energy.
    #[serde(default)]
    pub cooperative: Vec<usize>,
}

fn default_q() -> f64 {
    3.0
}

/// A scenario-file error naming the file, the field and the value.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {msg}")]
    Parse { path: String, msg: String },
    #[error("{path}: `{field}` = {value}: {why}")]
    Invalid {
        path: String,
        field: String,
        value: String,
        why: String,
    },
    #[error("{path}: road file (`road = {road:?}`, relative to the scenario file): {source}")]
    Road {
        path: String,
        road: String,
        source: Box<RoadError>,
    },
    /// A profile name with no file (`networks/profiles/NAME.toml`); `known` lists the others.
    #[error("profile `{name}`: no file {path} (the profiles there: {known})")]
    NoProfile { name: String, path: String, known: String },
    /// A `--set FIELD=VALUE` that the file cannot take (the file alone is valid).
    #[error("--set {set} (on {path}): {why}")]
    Set { set: String, path: String, why: String },
}

impl ScenarioError {
    fn invalid(path: &str, e: FieldError) -> ScenarioError {
        ScenarioError::Invalid {
            path: path.to_string(),
            field: e.field,
            value: e.value,
            why: e.why,
        }
    }
    /// This error of the file at `path` blamed on the override `(field, value)`.
    fn blame(self, path: &str, set: &(String, f64)) -> ScenarioError {
        let why = match self {
            ScenarioError::Set { .. } | ScenarioError::NoProfile { .. } => return self,
            ScenarioError::Invalid { field, value, why, .. } => format!("`{field}` = {value}: {why}"),
            ScenarioError::Parse { msg, .. } => msg,
            ScenarioError::Io { source, .. } => source.to_string(),
            ScenarioError::Road { source, .. } => source.to_string(),
        };
        ScenarioError::set(set, path, why)
    }

    /// The error of the override `set` (`--set FIELD=VALUE`) on the file at `path`.
    pub fn set(set: &(String, f64), path: impl Into<String>, why: impl Into<String>) -> ScenarioError {
        ScenarioError::Set {
            set: format!("{}={}", set.0, limits::num(set.1)),
            path: path.into(),
            why: why.into(),
        }
    }
}

/// A fully resolved case, ready to run.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    pub source: PathBuf,
    /// Index in the grid (None for a single-case file).
    pub grid_index: Option<usize>,
    /// The grid values of this case, `(field, value in SI)`.
    pub params: Vec<(String, f64)>,
    pub file: ScenarioFile,
    pub road: Road,
    /// The parameter profile set on the case ([`Profile::apply`]), if any.
    pub profile: Option<String>,
    /// The numeric overrides the case was loaded with (`--set FIELD=VALUE`, [`load_with`]), in
    /// order: part of what replays it.
    pub overrides: Vec<(String, f64)>,
}

impl Case {
    pub fn model(&self) -> AnyModel {
        match self.file.model {
            ModelKind::Unicycle => AnyModel::Unicycle(self.file.unicycle.clone()),
            ModelKind::Bicycle => AnyModel::Bicycle(Bicycle {
                params: self.file.bicycle.clone(),
            }),
        }
    }
    pub fn body(&self) -> EgoBody {
        self.file.ego.body()
    }
    /// MPC settings with Q set by the protection mode.
    pub fn mpc_settings(&self) -> MpcSettings {
        let mut s = self.file.mpc.clone();
        s.charges.q_driver = match self.file.protection {
            Protection::On => self.file.protection_q,
            Protection::Off => 0.0,
        };
        s
    }
    pub fn ego_state(&self) -> Vec<f64> {
        self.model().state_from_unicycle(self.file.ego.state)
    }
    pub fn obstacles(&self) -> Vec<Obstacle> {
        self.file.obstacles.iter().map(ObstacleSpec::obstacle).collect()
    }
    pub fn with_model(mut self, m: ModelKind) -> Self {
        self.file.model = m;
        self
    }
    pub fn with_protection(mut self, p: Protection) -> Self {
        self.file.protection = p;
        self
    }
    pub fn controller(&self) -> Result<Controller, MpcError> {
        Controller::new(self.model(), self.mpc_settings(), self.body(), self.road.clone())
    }
    /// The plant of this case's closed loop.
    pub fn plant(&self) -> sim::Plant {
        sim::Plant {
            model: self.model(),
            body: self.body(),
            road: self.road.clone(),
            dt: self.file.mpc.dt,
        }
    }
    /// Run the closed loop with the MPC.
    pub fn run(&self) -> Result<RunResult, sim::SimError> {
        let mut ctrl = self.controller().map_err(|e| sim::SimError::Policy(e.into()))?;
        self.run_policy(&mut ctrl)
    }
    /// Obstacle `i`'s inputs at time t (the scenario's `inputs`, then its `schedule`).
    pub fn schedule(&self) -> impl Fn(f64, usize) -> Option<[f64; 2]> {
        let schedules: Vec<Vec<ScheduleEntry>> = self.file.obstacles.iter().map(|o| o.schedule.clone()).collect();
        let base: Vec<[f64; 2]> = self.file.obstacles.iter().map(|o| o.inputs).collect();
        move |t: f64, i: usize| -> Option<[f64; 2]> {
            let mut u = base[i];
            for e in &schedules[i] {
                if t + 1e-9 >= e.t {
                    u = e.inputs;
                }
            }
            Some(u)
        }
    }
    /// Run the closed loop with any [`sim::Policy`] (the baselines), on this case's plant,
    /// obstacles, schedule and termination rule.
    pub fn run_policy(&self, policy: &mut dyn sim::Policy) -> Result<RunResult, sim::SimError> {
        let schedule = self.schedule();
        sim::run(
            policy,
            &self.plant(),
            &self.ego_state(),
            &self.obstacles(),
            &schedule,
            &self.file.sim,
        )
    }
}

/// Load a scenario file: one case, or every case of its grid.
pub fn load(path: &Path) -> Result<Vec<Case>, ScenarioError> {
    load_with(path, &[])
}

/// Parse scenario TOML; `path` names the file and anchors the road path.
pub fn load_str(text: &str, path: &Path) -> Result<Vec<Case>, ScenarioError> {
    load_str_with(text, path, &[])
}

/// Load a scenario file with numeric overrides applied first, e.g.
/// `("mpc.penalty_weight", 10.0)` (dotted paths as in grid axes; missing tables are created).
pub fn load_with(path: &Path, overrides: &[(String, f64)]) -> Result<Vec<Case>, ScenarioError> {
    let ps = path.display().to_string();
    let text = limits::read_text(path).map_err(|source| ScenarioError::Io { path: ps, source })?;
    load_str_with(&text, path, overrides)
}

/// [`load_str`] with overrides (see [`load_with`]). An error the file has without them names
/// the file; one that only an override brings names the first such `--set`.
pub fn load_str_with(text: &str, path: &Path, overrides: &[(String, f64)]) -> Result<Vec<Case>, ScenarioError> {
    let ps = path.display().to_string();
    let table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::Parse {
        path: ps.clone(),
        msg: e.to_string(),
    })?;
    // the file's own mistake, parsed from its text again so that the message points at its line
    let at_line = |e: ScenarioError| match e {
        ScenarioError::Parse { path, msg } => ScenarioError::Parse {
            path,
            msg: toml::from_str::<ScenarioFile>(text)
                .err()
                .map_or(msg, |e| e.to_string().trim_end().to_string()),
        },
        e => e,
    };
    let err = match cases_of(table.clone(), path, overrides) {
        Ok(cases) => return Ok(cases),
        Err(e) if overrides.is_empty() => return Err(at_line(e)),
        Err(e) => e,
    };
    cases_of(table.clone(), path, &[]).map_err(at_line)?;
    // the first override that breaks the file
    for k in 1..overrides.len() {
        if let Err(e) = cases_of(table.clone(), path, &overrides[..k]) {
            return Err(e.blame(&ps, &overrides[k - 1]));
        }
    }
    Err(err.blame(&ps, &overrides[overrides.len() - 1]))
}

/// Every case of the file `table` at `path` with `overrides`.
fn cases_of(table: toml::Table, path: &Path, overrides: &[(String, f64)]) -> Result<Vec<Case>, ScenarioError> {
    let ps = path.display().to_string();
    let t = Template::new(table, path, overrides)?;
    let Some(grid) = t.grid.clone() else {
        return Ok(vec![t.case(None, vec![], |_| Ok(()))?]);
    };
    let grid: Grid = grid.try_into().map_err(|e: toml::de::Error| ScenarioError::Parse {
        path: ps.clone(),
        msg: format!("in [grid]: {e}"),
    })?;
    grid.validate().map_err(|e| {
        ScenarioError::invalid(
            &ps,
            FieldError {
                field: format!("grid.{}", e.field),
                ..e
            },
        )
    })?;
    if let Some(o) = grid.overridden(overrides) {
        let why = format!(
            "the file's [grid] sets `{}` in every case, so the --set would change nothing (drop it, or the axis)",
            o.0
        );
        return Err(ScenarioError::set(o, ps, why));
    }
    let combos = grid.expand();
    let mut cases = Vec::with_capacity(combos.len());
    for (ci, combo) in combos.into_iter().enumerate() {
        let mut case = t.case(Some(ci), combo.clone(), |table| grid.apply(&combo, table))?;
        case.file.grid = Some(grid.clone());
        cases.push(case);
    }
    Ok(cases)
}

#[cfg(test)]
mod fuzz;
#[cfg(test)]
mod tests;
