//! SUMO experiment files (`networks/<road>/sumo-*.toml`): which SUMO config, which ecam case
//! (road, vehicle model, MPC settings, ego body; optional), the egos and the rule breakers. The
//! format is documented in docs/sumo.md. Every path is relative to the experiment file.

use ecam_core::scenario::{self, Case, ScenarioFile};
use ecam_core::scene::Road;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Errors name the file, the field and the value.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}` = {value}: {why}")]
    Field {
        path: PathBuf,
        field: String,
        value: String,
        why: String,
    },
    #[error("{path}: case file: {source}")]
    Case {
        path: PathBuf,
        #[source]
        source: Box<scenario::ScenarioError>,
    },
}

fn d_t_max() -> f64 {
    6.0
}
fn d_ttc() -> f64 {
    2.0
}
fn d_range() -> f64 {
    80.0
}
fn d_release() -> f64 {
    1.0
}
fn d_control() -> Control {
    Control::Ecam
}
fn d_lane() -> String {
    "best".into()
}
fn d_pos() -> String {
    "base".into()
}
fn d_speed() -> String {
    "max".into()
}

/// The experiment file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SumoScenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The .sumocfg, relative to this file.
    pub sumocfg: String,
    /// The ecam case file (road, model, MPC settings, ego body; its states are the standalone
    /// reference run), relative to this file. Without it: the unicycle, the default MPC
    /// settings, the body of the egos' vType, and the road derived from the network.
    #[serde(default)]
    pub case: Option<String>,
    /// ecam's road (a road.toml), relative to this file; default: the case's road, or without a
    /// case the road derived from the network around the egos' routes.
    #[serde(default)]
    pub road: Option<String>,
    /// Factor on the route files' demand (SUMO `--scale`); default: the sumocfg's (1).
    #[serde(default)]
    pub background: Option<f64>,
    /// Warm-up before the egos and breakers are inserted (s of SUMO time; lets background
    /// traffic fill the roads).
    #[serde(default)]
    pub warmup: f64,
    /// SUMO's seed; default: the sumocfg's (SUMO's own default 23423).
    #[serde(default)]
    pub seed: Option<u64>,
    /// vType of the egos and breakers (each may name its own); default SUMO's
    /// `DEFAULT_VEHTYPE`. Without a case file ecam's body is the egos' vType; with one, a vType
    /// that differs from the case's body by more than 0.1 m is reported.
    #[serde(default)]
    pub vtype: Option<String>,
    /// Give the first ego green at the next traffic light on its route when it is inserted
    /// (the signal is switched to the program's first phase that does, whatever the warm-up
    /// left); default: on when a breaker is a `red_light` runner.
    #[serde(default)]
    pub ego_green: Option<bool>,
    /// Length of the experiment (s after the insertion of the egos).
    #[serde(default = "d_t_max")]
    pub t_max: f64,
    /// Time-to-collision threshold that engages the safe controller (s).
    #[serde(default = "d_ttc")]
    pub ttc: f64,
    /// Context subscription radius around each ego (m).
    #[serde(default = "d_range")]
    pub context_range: f64,
    /// An engaged ego is steered back to its lane (and then handed back to SUMO) after no
    /// threat for this long (s).
    #[serde(default = "d_release")]
    pub release: f64,
    /// More SUMO command-line options, e.g. `["--lanechange.duration", "1"]` (gradual lane
    /// changes instead of SUMO's default jump to the next lane in one step); they win over the
    /// bridge's and the sumocfg's; file names in them are relative to this file.
    #[serde(default)]
    pub sumo_options: Vec<String>,
    /// Which case of a grid case file (the paper's scenario files); `--case` overrides.
    #[serde(default)]
    pub case_index: Option<usize>,
    /// Run the egos under one cooperative MPC (as `--cooperative`).
    #[serde(default)]
    pub cooperative: bool,
    #[serde(rename = "ego", default)]
    pub egos: Vec<EgoDecl>,
    #[serde(rename = "breaker", default)]
    pub breakers: Vec<BreakerDecl>,
}

/// Who drives an ego.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// SUMO drives it; ecam's MPC takes over while a threat is detected (TTC rule).
    Ecam,
    /// SUMO only (the uncontrolled reference).
    Sumo,
}

/// Initial placement of a vehicle: an ecam state, or SUMO depart attributes.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgoDecl {
    pub id: String,
    /// A route id of the route files, or (with `edges`) none.
    #[serde(default)]
    pub route: Option<String>,
    /// The route as a list of edges (instead of a named route).
    #[serde(default)]
    pub edges: Vec<String>,
    /// vType (default: the file's `vtype`).
    #[serde(default)]
    pub vtype: Option<String>,
    /// ecam state [X, Y, ψ, u] (centre, rad CCW from east): placed with moveToXY at insertion.
    #[serde(default)]
    pub state: Option<[f64; 4]>,
    #[serde(default = "d_lane")]
    pub depart_lane: String,
    #[serde(default = "d_pos")]
    pub depart_pos: String,
    #[serde(default = "d_speed")]
    pub depart_speed: String,
    #[serde(default = "d_control")]
    pub control: Control,
    /// take `state` from the case file's ego (e.g. a case of a paper scenario grid)
    #[serde(default)]
    pub from_case: bool,
}

/// When a breaker starts breaking the rules.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Trigger {
    /// at this time (s after insertion)
    #[serde(default)]
    pub time: Option<f64>,
    /// when its centre is within this distance of any ego's centre (m)
    #[serde(default)]
    pub distance: Option<f64>,
}

/// What a breaker does.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BreakerKind {
    /// speed mode 39 (ignores red lights and right of way, still keeps a safe speed behind a
    /// leader), lane-change mode 0
    RedLight,
    /// leaves SUMO's control: unicycle under `inputs` (then `schedule`), moveToXY keepRoute=2
    /// every step
    LossOfControl,
    /// forced lane change into `target_lane`, requested for `duration` s, ignoring gaps
    /// (lane-change mode 0, speed mode 32)
    CutIn,
    /// leaves SUMO's control and drifts left into the oncoming lane: yaw rate `yaw_rate` for
    /// `duration` s, then straight (moveToXY keepRoute=2 every step)
    WrongWay,
    /// brakes to a standstill at `decel` m/s² and stays
    SuddenStop,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleStep {
    /// s after the trigger
    pub t: f64,
    pub inputs: [f64; 2],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BreakerDecl {
    pub id: String,
    pub kind: BreakerKind,
    /// A route id of the route files, or (with `edges`) none.
    #[serde(default)]
    pub route: Option<String>,
    /// The route as a list of edges (instead of a named route).
    #[serde(default)]
    pub edges: Vec<String>,
    /// vType (default: the file's `vtype`).
    #[serde(default)]
    pub vtype: Option<String>,
    #[serde(default)]
    pub state: Option<[f64; 4]>,
    #[serde(default = "d_lane")]
    pub depart_lane: String,
    #[serde(default = "d_pos")]
    pub depart_pos: String,
    #[serde(default = "d_speed")]
    pub depart_speed: String,
    pub trigger: Trigger,
    /// loss_of_control: unicycle inputs [r (rad/s), a (m/s²)] from the trigger on
    #[serde(default)]
    pub inputs: Option<[f64; 2]>,
    #[serde(default)]
    pub schedule: Vec<ScheduleStep>,
    /// cut_in: SUMO lane index to change into
    #[serde(default)]
    pub target_lane: Option<i32>,
    /// cut_in: how long the lane change is requested (`changeLane`'s duration); wrong_way: drift
    /// duration (s)
    #[serde(default)]
    pub duration: Option<f64>,
    /// wrong_way: yaw rate of the drift (rad/s, positive = left)
    #[serde(default)]
    pub yaw_rate: Option<f64>,
    /// sudden_stop: deceleration (m/s²)
    #[serde(default)]
    pub decel: Option<f64>,
    /// red_light / cut_in: hold this speed (m/s) from the trigger on
    #[serde(default)]
    pub speed: Option<f64>,
    /// loss_of_control / wrong_way: the egos' MPC and TTC know this vehicle's inputs from the
    /// trigger on (as the paper assumes, e.g. by V2V) instead of estimating them from two SUMO
    /// steps (which lags one step)
    #[serde(default)]
    pub known_inputs: bool,
    /// take `state` (and, for loss_of_control without `inputs`, the inputs and schedule) from
    /// this obstacle of the case file
    #[serde(default)]
    pub obstacle: Option<usize>,
    /// remove the vehicle from SUMO at this time (s after insertion): a vehicle that vanishes
    #[serde(default)]
    pub remove_at: Option<f64>,
}

/// A loaded experiment: the file, its directory and the ecam case.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub path: PathBuf,
    /// number of cases in the case file (a grid has several)
    pub n_cases: usize,
    /// the case used
    pub case_index: usize,
    pub file: SumoScenario,
    pub sumocfg: PathBuf,
    /// the case (without a case file: the defaults; see [`Loaded::has_case`])
    pub case: Case,
    /// whether a case file gave the case
    pub has_case: bool,
    /// whether the road comes from a file (the experiment's `road` or the case's); else it is
    /// derived from the network when SUMO has started
    pub road_given: bool,
    /// `sumo_options` with file names made relative to the experiment file
    pub sumo_options: Vec<String>,
}

/// A route: a named one of the route files, or edges.
#[derive(Clone, Debug, PartialEq)]
pub enum RouteSpec {
    Named(String),
    Edges(Vec<String>),
}

impl std::fmt::Display for RouteSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RouteSpec::Named(r) => write!(f, "route {r:?}"),
            RouteSpec::Edges(e) => write!(f, "edges {e:?}"),
        }
    }
}

fn route_spec(route: &Option<String>, edges: &[String]) -> Option<RouteSpec> {
    match (route, edges.is_empty()) {
        (Some(r), true) => Some(RouteSpec::Named(r.clone())),
        (None, false) => Some(RouteSpec::Edges(edges.to_vec())),
        _ => None,
    }
}

impl EgoDecl {
    pub fn route_spec(&self) -> RouteSpec {
        route_spec(&self.route, &self.edges).unwrap_or(RouteSpec::Edges(vec![]))
    }
}

impl SumoScenario {
    /// The vType of a vehicle that names `own` (or none).
    pub fn vtype_of(&self, own: &Option<String>) -> String {
        own.clone()
            .or_else(|| self.vtype.clone())
            .unwrap_or_else(|| "DEFAULT_VEHTYPE".to_string())
    }
    /// Whether the first ego gets green at its next signal on insertion.
    pub fn ego_green(&self) -> bool {
        self.ego_green
            .unwrap_or_else(|| self.breakers.iter().any(|b| b.kind == BreakerKind::RedLight))
    }
}

impl BreakerDecl {
    pub fn route_spec(&self) -> RouteSpec {
        route_spec(&self.route, &self.edges).unwrap_or(RouteSpec::Edges(vec![]))
    }
    /// The unicycle inputs of a breaker that left SUMO's control, `t` s after its trigger.
    pub fn inputs_at(&self, t: f64) -> [f64; 2] {
        match self.kind {
            BreakerKind::WrongWay => {
                if t + 1e-9 < self.duration.unwrap_or(1.0) {
                    [self.yaw_rate.unwrap_or(0.3), 0.0]
                } else {
                    [0.0, 0.0]
                }
            }
            _ => {
                let mut u = self.inputs.unwrap_or([0.0, 0.0]);
                for s in &self.schedule {
                    if t + 1e-9 >= s.t {
                        u = s.inputs;
                    }
                }
                u
            }
        }
    }
    /// Whether the breaker is driven by ecam's unicycle (moveToXY every step) once triggered.
    pub fn leaves_sumo(&self) -> bool {
        matches!(self.kind, BreakerKind::LossOfControl | BreakerKind::WrongWay)
    }
}

pub fn load(path: &Path) -> Result<Loaded, ScenarioError> {
    load_case(path, None)
}

/// [`load`] with case `case` of a grid case file (overrides the file's `case_index`).
pub fn load_case(path: &Path, case: Option<usize>) -> Result<Loaded, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut file: SumoScenario = toml::from_str(&text).map_err(|e| {
        // a scenario file of the standalone simulator: its ego is one table with a state, an
        // experiment's egos are an array of tables with routes
        let table: Option<toml::Table> = toml::from_str(&text).ok();
        let standalone = table.is_some_and(|t| {
            !t.contains_key("sumocfg") && t.get("ego").and_then(|e| e.as_table()).is_some_and(|e| e.contains_key("state"))
        });
        ScenarioError::Parse {
            path: path.to_path_buf(),
            message: if standalone {
                "a scenario file of the standalone simulator (`ecam run`), not an experiment: ecam sumo takes an experiment file (networks/<road>/sumo-*.toml, docs/sumo.md) that names its SUMO configuration (`sumocfg`) and, as `case`, a scenario file like this one".into()
            } else {
                e.to_string()
            },
        }
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let field = |field: &str, value: String, why: &str| ScenarioError::Field {
        path: path.to_path_buf(),
        field: field.into(),
        value,
        why: why.into(),
    };
    let sumocfg = dir.join(&file.sumocfg);
    if !sumocfg.is_file() {
        return Err(field(
            "sumocfg",
            format!("{:?}", file.sumocfg),
            &format!("no such file {}", sumocfg.display()),
        ));
    }
    let (mut cases, has_case) = match &file.case {
        Some(c) => {
            let cases = scenario::load(&dir.join(c)).map_err(|source| ScenarioError::Case {
                path: path.to_path_buf(),
                source: Box::new(source),
            })?;
            (cases, true)
        }
        None => (vec![default_case(path)?], false),
    };
    let n_cases = cases.len();
    let index = case.or(file.case_index).unwrap_or(0);
    if n_cases > 1 && case.or(file.case_index).is_none() {
        return Err(field(
            "case",
            format!("{:?}", file.case.clone().unwrap_or_default()),
            &format!("is a grid of {n_cases} cases: set case_index or pass --case"),
        ));
    }
    if index >= n_cases {
        let why = format!("the case file has {n_cases} case(s), 0..={}", n_cases - 1);
        // named as it was given: --case K overrides the file's case_index
        return Err(match case {
            Some(k) => ScenarioError::Parse {
                path: path.to_path_buf(),
                message: format!("--case {k}: {why}"),
            },
            None => field("case_index", index.to_string(), &why),
        });
    }
    let mut case = cases.swap_remove(index);
    if let Some(r) = &file.road {
        case.road = Road::from_file(&dir.join(r)).map_err(|e| field("road", format!("{r:?}"), &e.to_string()))?;
    }
    let road_given = has_case || file.road.is_some();
    if !has_case {
        for (i, e) in file.egos.iter().enumerate() {
            if e.from_case {
                return Err(field(&format!("ego[{i}].from_case"), "true".into(), "needs a `case` file"));
            }
        }
    }
    for (i, e) in file.egos.iter_mut().enumerate() {
        if e.from_case {
            if e.state.is_some() {
                return Err(field(&format!("ego[{i}].from_case"), "true".into(), "conflicts with `state`"));
            }
            e.state = Some(case.file.ego.state);
        }
    }
    for (i, b) in file.breakers.iter_mut().enumerate() {
        if let Some(k) = b.obstacle {
            let Some(o) = case.file.obstacles.get(k) else {
                return Err(field(
                    &format!("breaker[{i}].obstacle"),
                    k.to_string(),
                    &format!("the case has {} obstacles", case.file.obstacles.len()),
                ));
            };
            if b.state.is_some() {
                return Err(field(&format!("breaker[{i}].obstacle"), k.to_string(), "conflicts with `state`"));
            }
            b.state = Some(o.state);
            if b.kind == BreakerKind::LossOfControl && b.inputs.is_none() {
                b.inputs = Some(o.inputs);
                b.schedule = o.schedule.iter().map(|e| ScheduleStep { t: e.t, inputs: e.inputs }).collect();
            }
        }
    }
    let pos = |name: &str, v: f64| -> Result<(), ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(field(name, v.to_string(), "must be positive"))
        }
    };
    pos("t_max", file.t_max)?;
    pos("ttc", file.ttc)?;
    pos("context_range", file.context_range)?;
    pos("release", file.release)?;
    if let Some(b) = file.background {
        if !(b >= 0.0 && b.is_finite()) {
            return Err(field("background", b.to_string(), "must be ≥ 0"));
        }
    }
    if !(file.warmup >= 0.0 && file.warmup.is_finite()) {
        return Err(field("warmup", file.warmup.to_string(), "must be ≥ 0"));
    }
    if file.egos.is_empty() {
        return Err(field("ego", "[]".into(), "at least one [[ego]] is needed"));
    }
    for (i, (r, e)) in file
        .egos
        .iter()
        .map(|e| (&e.route, &e.edges))
        .chain(file.breakers.iter().map(|b| (&b.route, &b.edges)))
        .enumerate()
    {
        let name = if i < file.egos.len() {
            format!("ego[{i}]")
        } else {
            format!("breaker[{}]", i - file.egos.len())
        };
        if route_spec(r, e).is_none() {
            return Err(field(
                &format!("{name}.route"),
                format!("{r:?} / edges {e:?}"),
                "give either `route` (a route id) or `edges`",
            ));
        }
    }
    let mut ids: Vec<&str> = vec![];
    for (i, e) in file.egos.iter().enumerate() {
        if ids.contains(&e.id.as_str()) {
            return Err(field(&format!("ego[{i}].id"), format!("{:?}", e.id), "duplicate vehicle id"));
        }
        ids.push(&e.id);
        if let Some(s) = e.state {
            if s.iter().any(|v| !v.is_finite()) || s[3] < 0.0 {
                return Err(field(&format!("ego[{i}].state"), format!("{s:?}"), "must be finite with speed ≥ 0"));
            }
        }
    }
    for (i, b) in file.breakers.iter().enumerate() {
        if ids.contains(&b.id.as_str()) {
            return Err(field(&format!("breaker[{i}].id"), format!("{:?}", b.id), "duplicate vehicle id"));
        }
        ids.push(&b.id);
        let t = &b.trigger;
        if t.time.is_none() && t.distance.is_none() {
            return Err(field(&format!("breaker[{i}].trigger"), "{}".into(), "needs `time` or `distance`"));
        }
        for (name, v) in [("trigger.time", t.time), ("trigger.distance", t.distance)] {
            if let Some(v) = v {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(field(&format!("breaker[{i}].{name}"), v.to_string(), "must be ≥ 0"));
                }
            }
        }
        if b.kind == BreakerKind::LossOfControl && b.inputs.is_none() {
            return Err(field(
                &format!("breaker[{i}].inputs"),
                "missing".into(),
                "loss_of_control needs inputs = [r, a]",
            ));
        }
        if b.kind == BreakerKind::CutIn && b.target_lane.is_none() {
            return Err(field(
                &format!("breaker[{i}].target_lane"),
                "missing".into(),
                "cut_in needs target_lane",
            ));
        }
        if let Some(d) = b.decel {
            pos(&format!("breaker[{i}].decel"), d)?;
        }
        if let Some(d) = b.duration {
            pos(&format!("breaker[{i}].duration"), d)?;
        }
    }
    let sumo_options = crate::options::relative_to(&file.sumo_options, dir);
    Ok(Loaded {
        path: path.to_path_buf(),
        n_cases,
        case_index: index,
        file,
        sumocfg,
        case,
        has_case,
        road_given,
        sumo_options,
    })
}

/// The case of an experiment without a case file: the unicycle with protection, the default MPC
/// settings, sub-steps and body; the road is derived from the network later.
fn default_case(path: &Path) -> Result<Case, ScenarioError> {
    let text = "name = \"SUMO experiment\"\nroad = \"(derived from the network)\"\n[ego]\nstate = [0.0, 0.0, 0.0, 0.0]\n";
    let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(Case {
        name: file.name.clone(),
        source: path.to_path_buf(),
        grid_index: None,
        params: vec![],
        file,
        road: Road::default(),
        profile: None,
        overrides: vec![],
    })
}
