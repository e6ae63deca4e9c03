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
//! ```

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

/// One grid axis: a dotted path into the case (`ego.state.3`, `obstacle.0.state.1`, …) and
/// its values. `also` lists more paths that take the same value (e.g. the ego's and the
/// obstacle's speed); `offset` is added to the value for every path in order
/// (`offset = [7.0]` for `field` puts an obstacle at 7 + value).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    pub field: String,
    #[serde(default)]
    pub also: Vec<String>,
    /// Added to the value, per path (`field` first, then `also`); missing entries are 0.
    #[serde(default)]
    pub offset: Vec<f64>,
    /// Multiplies the value, per path; missing entries are 1.
    #[serde(default)]
    pub factor: Vec<f64>,
    pub values: Vec<f64>,
    /// `"mph"` converts the values to m/s; `"deg"` to rad; absent: SI.
    #[serde(default)]
    pub unit: Option<String>,
}

/// A grid of cases: the cartesian product of the axes (or their zip).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    #[serde(default)]
    pub axis: Vec<Axis>,
    /// `"product"` (default) or `"zip"`.
    #[serde(default)]
    pub mode: Option<String>,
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
    #[error("{path}: road file: {source}")]
    Road { path: String, source: RoadError },
}

/// An axis' paths and per-path offsets and factors: (field, also, offset, factor).
type AxisPaths = (String, Vec<String>, Vec<f64>, Vec<f64>);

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
        let e = &self.file.ego;
        EgoBody {
            length: e.length,
            width: e.width,
            driver_seat: e.driver_seat,
            driver_zone_half: e.driver_zone_half,
        }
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
        self.file
            .obstacles
            .iter()
            .map(|o| Obstacle {
                state: o.state,
                inputs: o.inputs,
                length: o.length,
                width: o.width,
                weight: o.weight,
            })
            .collect()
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
    let ps = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: ps.clone(), source })?;
    load_str(&text, path)
}

/// Parse scenario TOML; `path` names the file and anchors the road path.
pub fn load_str(text: &str, path: &Path) -> Result<Vec<Case>, ScenarioError> {
    load_str_with(text, path, &[])
}

/// Load a scenario file with numeric overrides applied first, e.g.
/// `("mpc.penalty_weight", 10.0)` (dotted paths as in grid axes; missing tables are created).
pub fn load_with(path: &Path, overrides: &[(String, f64)]) -> Result<Vec<Case>, ScenarioError> {
    let ps = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: ps.clone(), source })?;
    load_str_with(&text, path, overrides)
}

/// [`load_str`] with overrides (see [`load_with`]).
pub fn load_str_with(text: &str, path: &Path, overrides: &[(String, f64)]) -> Result<Vec<Case>, ScenarioError> {
    let ps = path.display().to_string();
    let mut table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::Parse {
        path: ps.clone(),
        msg: e.to_string(),
    })?;
    for (field, v) in overrides {
        set_or_insert(&mut table, field, *v).map_err(|why| ScenarioError::Invalid {
            path: ps.clone(),
            field: format!("--set {field}"),
            value: v.to_string(),
            why,
        })?;
    }
    let grid: Option<Grid> = match table.remove("grid") {
        None => None,
        Some(v) => Some(v.try_into().map_err(|e: toml::de::Error| ScenarioError::Parse {
            path: ps.clone(),
            msg: format!("in [grid]: {e}"),
        })?),
    };
    // check the base file on its own (catches unknown fields with their names)
    let base: ScenarioFile = toml::Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| ScenarioError::Parse {
            path: ps.clone(),
            msg: e.to_string(),
        })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let road_path = dir.join(&base.road);
    let road = Road::from_file(&road_path).map_err(|source| ScenarioError::Road { path: ps.clone(), source })?;
    let combos = match &grid {
        None => vec![vec![]],
        Some(g) => expand(g, &ps)?,
    };
    let extra: Vec<AxisPaths> = grid
        .as_ref()
        .map(|g| {
            g.axis
                .iter()
                .map(|a| (a.field.clone(), a.also.clone(), a.offset.clone(), a.factor.clone()))
                .collect()
        })
        .unwrap_or_default();
    let mut cases = Vec::with_capacity(combos.len());
    for (ci, combo) in combos.iter().enumerate() {
        let mut t = table.clone();
        for (ai, (field, v)) in combo.iter().enumerate() {
            let (also, offset, factor) = extra.get(ai).map(|e| (&e.1[..], &e.2[..], &e.3[..])).unwrap_or((&[], &[], &[]));
            for (pi, path_i) in std::iter::once(field).chain(also.iter()).enumerate() {
                let val = v * factor.get(pi).copied().unwrap_or(1.0) + offset.get(pi).copied().unwrap_or(0.0);
                set_path(&mut t, path_i, val).map_err(|why| ScenarioError::Invalid {
                    path: ps.clone(),
                    field: format!("grid.axis[field = {path_i:?}]"),
                    value: val.to_string(),
                    why,
                })?;
            }
        }
        let mut file: ScenarioFile = toml::Value::Table(t)
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse {
                path: ps.clone(),
                msg: e.to_string(),
            })?;
        file.grid = grid.clone();
        validate(&file, &ps)?;
        let name = if grid.is_some() {
            format!("{} #{ci}", file.name)
        } else {
            file.name.clone()
        };
        cases.push(Case {
            name,
            source: path.to_path_buf(),
            grid_index: grid.as_ref().map(|_| ci),
            params: combo.clone(),
            file,
            road: road.clone(),
        });
    }
    Ok(cases)
}

fn expand(g: &Grid, ps: &str) -> Result<Vec<Vec<(String, f64)>>, ScenarioError> {
    let mut axes: Vec<(String, Vec<f64>)> = vec![];
    for (i, a) in g.axis.iter().enumerate() {
        let f = match a.unit.as_deref() {
            None | Some("si") => 1.0,
            Some("mph") => MPH,
            Some("deg") => std::f64::consts::PI / 180.0,
            Some(u) => {
                return Err(ScenarioError::Invalid {
                    path: ps.to_string(),
                    field: format!("grid.axis[{i}].unit"),
                    value: format!("{u:?}"),
                    why: "expected \"mph\", \"deg\" or \"si\"".into(),
                })
            }
        };
        if a.values.is_empty() {
            return Err(ScenarioError::Invalid {
                path: ps.to_string(),
                field: format!("grid.axis[{i}].values"),
                value: "[]".into(),
                why: "needs at least one value".into(),
            });
        }
        axes.push((a.field.clone(), a.values.iter().map(|v| v * f).collect()));
        if a.offset.len() > 1 + a.also.len() || a.factor.len() > 1 + a.also.len() {
            return Err(ScenarioError::Invalid {
                path: ps.to_string(),
                field: format!("grid.axis[{i}].offset/factor"),
                value: format!("{} / {} entries", a.offset.len(), a.factor.len()),
                why: format!("at most one entry per path ({})", 1 + a.also.len()),
            });
        }
    }
    match g.mode.as_deref() {
        None | Some("product") => {
            let mut out: Vec<Vec<(String, f64)>> = vec![vec![]];
            for (f, vals) in &axes {
                let mut next = vec![];
                for c in &out {
                    for v in vals {
                        let mut c2 = c.clone();
                        c2.push((f.clone(), *v));
                        next.push(c2);
                    }
                }
                out = next;
            }
            Ok(out)
        }
        Some("zip") => {
            let n = axes.first().map(|a| a.1.len()).unwrap_or(0);
            if let Some((f, v)) = axes.iter().find(|a| a.1.len() != n) {
                return Err(ScenarioError::Invalid {
                    path: ps.to_string(),
                    field: format!("grid.axis[field = {f:?}].values"),
                    value: format!("{} values", v.len()),
                    why: format!("zip mode needs every axis to have {n} values"),
                });
            }
            Ok((0..n).map(|i| axes.iter().map(|(f, v)| (f.clone(), v[i])).collect()).collect())
        }
        Some(m) => Err(ScenarioError::Invalid {
            path: ps.to_string(),
            field: "grid.mode".into(),
            value: format!("{m:?}"),
            why: "expected \"product\" or \"zip\"".into(),
        }),
    }
}

/// Like [`set_path`], but creates missing tables on the way and a missing last key (for
/// overrides of fields that have defaults, such as `mpc.penalty_weight`).
fn set_or_insert(t: &mut toml::Table, path: &str, v: f64) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.parse::<usize>().is_ok()) {
        return set_path(t, path, v);
    }
    let mut cur = t;
    for p in &parts[..parts.len() - 1] {
        let e = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match e {
            toml::Value::Table(tt) => tt,
            _ => return Err(format!("{p:?} is not a table")),
        };
    }
    let last = parts[parts.len() - 1];
    let int_like = matches!(cur.get(last), Some(toml::Value::Integer(_))) || INTEGER_FIELDS.contains(&last);
    cur.insert(
        last.to_string(),
        if int_like && v.fract() == 0.0 {
            toml::Value::Integer(v as i64)
        } else {
            toml::Value::Float(v)
        },
    );
    Ok(())
}

/// Fields that are integers in the file format (an override `mpc.horizon=40` must stay one).
const INTEGER_FIELDS: [&str; 4] = ["horizon", "max_iter", "substeps", "levels"];

/// Set a dotted path (`ego.state.3`, `obstacle.1.state.0`, `mpc.horizon`) to a number.
fn set_path(t: &mut toml::Table, path: &str, v: f64) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    let mut cur: &mut toml::Value = t.get_mut(parts[0]).ok_or_else(|| format!("no field {:?} in the file", parts[0]))?;
    for (depth, p) in parts.iter().enumerate().skip(1) {
        cur = match cur {
            toml::Value::Table(tt) => tt
                .get_mut(*p)
                .ok_or_else(|| format!("no field {p:?} under {:?}", parts[..depth].join(".")))?,
            toml::Value::Array(a) => {
                let i: usize = p
                    .parse()
                    .map_err(|_| format!("{p:?} is not an index of {:?}", parts[..depth].join(".")))?;
                let len = a.len();
                a.get_mut(i)
                    .ok_or_else(|| format!("index {i} out of range (len {len}) in {:?}", parts[..depth].join(".")))?
            }
            _ => return Err(format!("{:?} is not a table or array", parts[..depth].join("."))),
        };
    }
    *cur = match cur {
        toml::Value::Integer(_) if v.fract() == 0.0 => toml::Value::Integer(v as i64),
        _ => toml::Value::Float(v),
    };
    Ok(())
}

fn validate(f: &ScenarioFile, ps: &str) -> Result<(), ScenarioError> {
    let bad = |field: String, value: String, why: &str| ScenarioError::Invalid {
        path: ps.to_string(),
        field,
        value,
        why: why.to_string(),
    };
    let names = ["X", "Y", "psi", "u"];
    for (i, v) in f.ego.state.iter().enumerate() {
        if !v.is_finite() {
            return Err(bad(format!("ego.state[{i}] ({})", names[i]), v.to_string(), "must be finite"));
        }
    }
    if f.ego.state[3] < 0.0 {
        return Err(bad("ego.state[3] (u)".into(), f.ego.state[3].to_string(), "speed must be >= 0"));
    }
    for (field, v) in [("ego.length", f.ego.length), ("ego.width", f.ego.width)] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(bad(field.into(), v.to_string(), "must be positive"));
        }
    }
    if f.ego.driver_seat[0].abs() > 0.5 * f.ego.length || f.ego.driver_seat[1].abs() > 0.5 * f.ego.width {
        return Err(bad(
            "ego.driver_seat".into(),
            format!("{:?}", f.ego.driver_seat),
            "must lie inside the ego's footprint",
        ));
    }
    for (i, o) in f.obstacles.iter().enumerate() {
        for (j, v) in o.state.iter().enumerate() {
            if !v.is_finite() {
                return Err(bad(
                    format!("obstacle[{i}].state[{j}] ({})", names[j]),
                    v.to_string(),
                    "must be finite",
                ));
            }
        }
        if o.state[3] < 0.0 {
            return Err(bad(
                format!("obstacle[{i}].state[3] (u)"),
                o.state[3].to_string(),
                "speed must be >= 0",
            ));
        }
        for (j, v) in o.inputs.iter().enumerate() {
            if !v.is_finite() {
                return Err(bad(format!("obstacle[{i}].inputs[{j}]"), v.to_string(), "must be finite"));
            }
        }
        for (field, v) in [("length", o.length), ("width", o.width)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(format!("obstacle[{i}].{field}"), v.to_string(), "must be positive"));
            }
        }
        if !(o.weight >= 0.0 && o.weight.is_finite()) {
            return Err(bad(
                format!("obstacle[{i}].weight"),
                o.weight.to_string(),
                "must be finite and >= 0",
            ));
        }
        for (k, e) in o.schedule.iter().enumerate() {
            if !(e.t >= 0.0 && e.t.is_finite()) || e.inputs.iter().any(|v| !v.is_finite()) {
                return Err(bad(
                    format!("obstacle[{i}].schedule[{k}]"),
                    format!("t = {}, inputs = {:?}", e.t, e.inputs),
                    "must be finite with t >= 0",
                ));
            }
        }
    }
    if !(f.protection_q >= 0.0 && f.protection_q.is_finite()) {
        return Err(bad("protection_q".into(), f.protection_q.to_string(), "must be finite and >= 0"));
    }
    f.mpc
        .validate()
        .map_err(|e| bad(format!("mpc.{}", e.field), e.value.clone(), e.why))?;
    if !(f.sim.t_max > 0.0 && f.sim.t_max.is_finite()) {
        return Err(bad("sim.t_max".into(), f.sim.t_max.to_string(), "must be positive"));
    }
    if f.sim.substeps == 0 || f.sim.substeps > 1000 {
        return Err(bad("sim.substeps".into(), f.sim.substeps.to_string(), "must be in 1..=1000"));
    }
    if !(f.sim.hold > 0.0 && f.sim.hold.is_finite()) {
        return Err(bad("sim.hold".into(), f.sim.hold.to_string(), "must be positive"));
    }
    let u = &f.unicycle;
    if !(u.r_max > 0.0 && u.a_min < 0.0 && u.a_max > 0.0 && [u.r_max, u.a_min, u.a_max].iter().all(|v| v.is_finite())) {
        return Err(bad(
            "unicycle".into(),
            format!("r_max = {}, a_min = {}, a_max = {}", u.r_max, u.a_min, u.a_max),
            "needs r_max > 0, a_min < 0 < a_max, finite",
        ));
    }
    let b = &f.bicycle;
    for (field, v) in [
        ("bicycle.m", b.m),
        ("bicycle.iz", b.iz),
        ("bicycle.lf", b.lf),
        ("bicycle.lr", b.lr),
        ("bicycle.cf", b.cf),
        ("bicycle.cr", b.cr),
        ("bicycle.u_floor", b.u_floor),
        ("bicycle.delta_max", b.delta_max),
        ("bicycle.fx_max", b.fx_max),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(bad(field.into(), v.to_string(), "must be positive"));
        }
    }
    if !(b.fx_min < 0.0 && b.fx_min.is_finite()) {
        return Err(bad("bicycle.fx_min".into(), b.fx_min.to_string(), "must be negative"));
    }
    Ok(())
}

mod cooperative;
#[cfg(test)]
mod tests;
