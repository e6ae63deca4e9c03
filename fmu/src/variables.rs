//! The one table of variables of each FMU: value references, names, types, causality,
//! variability, units, descriptions, start values and ranges. `modelDescription.xml`, its
//! GUID, `documentation/index.html` and the variable table of `docs/fmu.md` are generated
//! from it, and the instance reads and writes its values by the indices recorded here, so
//! the binary and the XML can never disagree.
//!
//! Value references are the positions in the table (unique across all types).

use std::fmt::Write as _;
use std::sync::OnceLock;

/// Number of obstacle slots of the controller FMU.
pub const N_OBS: usize = 4;
/// Number of slots for the other controlled egos (cooperative use): each FMU instance controls
/// one ego and sees the others, with their current inputs, as charged vehicles of the ego's
/// size.
pub const N_OTHER_EGOS: usize = 2;
/// Number of lane-edge lines that can be given as parameters.
pub const N_LINES: usize = 4;

/// Which FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmuKind {
    Controller,
    Vehicle,
}

impl FmuKind {
    pub const ALL: [FmuKind; 2] = [FmuKind::Controller, FmuKind::Vehicle];
    /// The model identifier (file name of the binary, `binaries/linux64/<id>.so`).
    pub fn model_identifier(self) -> &'static str {
        match self {
            FmuKind::Controller => "ecam_controller",
            FmuKind::Vehicle => "ecam_vehicle",
        }
    }
    pub fn description(self) -> &'static str {
        match self {
            FmuKind::Controller => {
                "ecam emergency collision avoidance controller: APF+MPC (potential-energy cost of line charges, Shang & Eskandarian 2023)"
            }
            FmuKind::Vehicle => "ecam vehicle plant: unicycle or dynamic bicycle model integrated by classical RK4",
        }
    }
    pub fn table(self) -> &'static Table {
        static CTRL: OnceLock<Table> = OnceLock::new();
        static VEH: OnceLock<Table> = OnceLock::new();
        match self {
            FmuKind::Controller => CTRL.get_or_init(controller_table),
            FmuKind::Vehicle => VEH.get_or_init(vehicle_table),
        }
    }
    /// The GUID: a hash of the table (and the crate version), formatted as a UUID.
    pub fn guid(self) -> &'static str {
        &self.table().guid
    }
    /// The kind whose GUID this is.
    pub fn from_guid(guid: &str) -> Option<FmuKind> {
        FmuKind::ALL.into_iter().find(|k| k.guid() == guid)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Discrete,
    Continuous,
}

/// A start value (none for calculated outputs).
#[derive(Clone, Debug, PartialEq)]
pub enum Start {
    None,
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// One scalar variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub vr: u32,
    pub name: String,
    pub ty: Type,
    pub causality: Causality,
    pub variability: Variability,
    /// Unit (Real only); "1" for dimensionless.
    pub unit: Option<&'static str>,
    pub description: String,
    pub start: Start,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

/// Indices (= value references) of the controller's variables.
#[derive(Clone, Debug, Default)]
pub struct CtrlIdx {
    pub model: usize,
    pub horizon: usize,
    pub dt: usize,
    pub max_iter: usize,
    pub multi_start: usize,
    pub time_limit: usize,
    pub protection: usize,
    pub q: usize,
    pub lambda: usize,
    pub penalty_weight: usize,
    pub input_weight: usize,
    pub w_obstacle: usize,
    pub w_road: usize,
    pub ego_length: usize,
    pub ego_width: usize,
    pub road_file: usize,
    /// per line: active, ax, ay, bx, by, offroad_left
    pub lines: [[usize; 6]; N_LINES],
    pub compensate_lag: usize,
    pub substeps: usize,
    /// ego X, Y, psi, u, v, r
    pub ego: [usize; 6],
    /// per obstacle: X, Y, psi, u, r, a, length, width, weight, active
    pub obs: [[usize; 10]; N_OBS],
    /// per other ego: X, Y, psi, u, r, a, active
    pub others: [[usize; 7]; N_OTHER_EGOS],
    /// r, a, F_xT, delta
    pub u: [usize; 4],
    /// predicted X, Y, psi, u, v, r
    pub pred: [usize; 6],
    pub energy: usize,
    pub energy_next: usize,
    pub cost: usize,
    pub status: usize,
    pub iterations: usize,
    pub solve_time: usize,
    pub predicted_collision: usize,
}

/// Indices (= value references) of the vehicle's variables.
#[derive(Clone, Debug, Default)]
pub struct VehIdx {
    pub model: usize,
    pub substeps: usize,
    /// initial X, Y, psi, u, v, r
    pub x0: [usize; 6],
    /// r, a, F_xT, delta
    pub u: [usize; 4],
    /// X, Y, psi, u, v, r
    pub x: [usize; 6],
}

/// A table of variables with its indices and GUID.
#[derive(Debug)]
pub struct Table {
    pub kind: FmuKind,
    pub vars: Vec<Var>,
    pub ctrl: CtrlIdx,
    pub veh: VehIdx,
    pub guid: String,
}

impl Table {
    pub fn get(&self, vr: u32) -> Option<&Var> {
        self.vars.get(vr as usize)
    }
    pub fn by_name(&self, name: &str) -> Option<&Var> {
        self.vars.iter().find(|v| v.name == name)
    }
}

struct B {
    vars: Vec<Var>,
}

impl B {
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        name: String,
        ty: Type,
        causality: Causality,
        variability: Variability,
        unit: Option<&'static str>,
        start: Start,
        range: (Option<f64>, Option<f64>),
        description: &str,
    ) -> usize {
        let i = self.vars.len();
        self.vars.push(Var {
            vr: i as u32,
            name,
            ty,
            causality,
            variability,
            unit,
            description: description.to_string(),
            start,
            min: range.0,
            max: range.1,
        });
        i
    }
    fn real_par(&mut self, name: &str, unit: &'static str, start: f64, range: (Option<f64>, Option<f64>), d: &str) -> usize {
        self.push(
            name.into(),
            Type::Real,
            Causality::Parameter,
            Variability::Fixed,
            Some(unit),
            Start::Real(start),
            range,
            d,
        )
    }
    fn int_par(&mut self, name: &str, start: i32, min: i32, max: i32, d: &str) -> usize {
        self.push(
            name.into(),
            Type::Integer,
            Causality::Parameter,
            Variability::Fixed,
            None,
            Start::Integer(start),
            (Some(min as f64), Some(max as f64)),
            d,
        )
    }
    fn bool_par(&mut self, name: &str, start: bool, d: &str) -> usize {
        self.push(
            name.into(),
            Type::Boolean,
            Causality::Parameter,
            Variability::Fixed,
            None,
            Start::Boolean(start),
            (None, None),
            d,
        )
    }
    fn real_in(&mut self, name: String, unit: &'static str, start: f64, range: (Option<f64>, Option<f64>), d: &str) -> usize {
        self.push(
            name,
            Type::Real,
            Causality::Input,
            Variability::Continuous,
            Some(unit),
            Start::Real(start),
            range,
            d,
        )
    }
    fn real_out(&mut self, name: String, unit: &'static str, variability: Variability, d: &str) -> usize {
        self.push(
            name,
            Type::Real,
            Causality::Output,
            variability,
            Some(unit),
            Start::None,
            (None, None),
            d,
        )
    }
}

const POS: (Option<f64>, Option<f64>) = (Some(0.0), None);
const ANY: (Option<f64>, Option<f64>) = (None, None);

const MODEL_DOC: &str = "vehicle model: 0 = unicycle (state X, Y, psi, u; inputs r, a), 1 = dynamic bicycle (state X, Y, psi, u, v, r; inputs F_xT, delta), default parameters of ecam-core";

fn controller_table() -> Table {
    let mut b = B { vars: vec![] };
    let mut ix = CtrlIdx {
        model: b.int_par("model", 0, 0, 1, MODEL_DOC),
        horizon: b.int_par("N", 20, 1, 400, "prediction horizon N (stages)"),
        dt: b.real_par(
            "T",
            "s",
            0.05,
            (Some(1e-6), Some(1.0)),
            "MPC time step T of the prediction z_{k+1} = z_k + f(z_k, u_k) T; use it as the communication step size",
        ),
        max_iter: b.int_par("max_iter", 8, 1, 1000, "SQP iteration limit per control step"),
        multi_start: b.bool_par(
            "multi_start",
            true,
            "try extra initial plans on the first step and when a collision is newly predicted",
        ),
        time_limit: b.real_par(
            "time_limit",
            "s",
            0.0,
            POS,
            "wall-clock limit per control step (0 = none; > 0 makes results depend on the machine's speed)",
        ),
        protection: b.bool_par(
            "protection",
            true,
            "driver protection: the driver's point charge is Q when true, 0 when false",
        ),
        q: b.real_par("Q", "C", 3.0, POS, "driver's point charge Q when protection is on (the paper: 3 C)"),
        lambda: b.real_par(
            "lambda",
            "C/m",
            1.0,
            POS,
            "line charge density lambda of the ego, the obstacles and the road (Coulomb constant folded in)",
        ),
        penalty_weight: b.real_par(
            "penalty_weight",
            "1/m2",
            1e3,
            POS,
            "weight rho of the collision penalty rho * sum(depth^2) added to the energy",
        ),
        input_weight: b.real_par("input_weight", "1", 1e-4, POS, "regularisation weight on the range-scaled inputs"),
        w_obstacle: b.real_par("w_obstacle", "1", 1.0, POS, "weight w_o of the obstacle energies"),
        w_road: b.real_par("w_road", "1", 1.0, POS, "weight w_r of the road-structure energies"),
        ego_length: b.real_par("ego_length", "m", 4.5, (Some(0.1), Some(50.0)), "length of the ego's footprint"),
        ego_width: b.real_par("ego_width", "m", 1.8, (Some(0.1), Some(10.0)), "width of the ego's footprint"),
        road_file: b.push(
            "road_file".into(),
            Type::String,
            Causality::Parameter,
            Variability::Fixed,
            None,
            Start::String(String::new()),
            ANY,
            "road description: a road.toml inside the FMU's resources/ folder (e.g. highway-3lane/road.toml) or an absolute path; empty = none (only the road.line* parameters)",
        ),
        ..CtrlIdx::default()
    };
    for l in 0..N_LINES {
        ix.lines[l] = [
            b.bool_par(
                &format!("road.line{l}.active"),
                false,
                &format!("use lane-edge line {l} (an infinite line charge through a and b, added to road_file's boundaries)"),
            ),
            b.real_par(&format!("road.line{l}.ax"), "m", 0.0, ANY, &format!("line {l}: X of point a")),
            b.real_par(&format!("road.line{l}.ay"), "m", 0.0, ANY, &format!("line {l}: Y of point a")),
            b.real_par(
                &format!("road.line{l}.bx"),
                "m",
                100.0,
                ANY,
                &format!("line {l}: X of point b (b != a)"),
            ),
            b.real_par(&format!("road.line{l}.by"), "m", 0.0, ANY, &format!("line {l}: Y of point b")),
            b.bool_par(
                &format!("road.line{l}.offroad_left"),
                false,
                &format!("line {l}: the off-road side is left of a->b (true) or right (false)"),
            ),
        ];
    }
    ix.compensate_lag = b.bool_par(
        "compensate_lag",
        false,
        "false: doStep(t, h) plans from the inputs at t and outputs that plan's first control; true: for importers whose connections pass values once per step (libcosim), the controller first predicts the ego (its model, RK4 with `substeps`) and the obstacles over [t, t+h] under its current output and plans from the prediction, so the output at t+h is the control for [t+h, t+2h); the first control is computed in initialization mode",
    );
    ix.substeps = b.int_par(
        "substeps",
        10,
        1,
        10000,
        "RK4 sub-steps per communication step of the prediction used by compensate_lag (match the vehicle FMU's)",
    );
    let ego_doc = [
        ("X", "m", "ego position X (east)"),
        ("Y", "m", "ego position Y (north)"),
        ("psi", "rad", "ego heading psi (counter-clockwise from X)"),
        ("u", "m/s", "ego longitudinal speed u"),
        ("v", "m/s", "ego lateral speed v (bicycle model only; ignored by the unicycle)"),
        ("r", "rad/s", "ego yaw rate r (bicycle model only; ignored by the unicycle)"),
    ];
    for (i, (n, unit, d)) in ego_doc.iter().enumerate() {
        ix.ego[i] = b.real_in(format!("ego.{n}"), unit, 0.0, ANY, d);
    }
    for o in 0..N_OBS {
        let p = format!("obs{o}");
        let r = [
            b.real_in(format!("{p}.X"), "m", 0.0, ANY, &format!("obstacle {o}: position X")),
            b.real_in(format!("{p}.Y"), "m", 0.0, ANY, &format!("obstacle {o}: position Y")),
            b.real_in(format!("{p}.psi"), "rad", 0.0, ANY, &format!("obstacle {o}: heading psi")),
            b.real_in(format!("{p}.u"), "m/s", 0.0, ANY, &format!("obstacle {o}: speed u")),
            b.real_in(
                format!("{p}.r_in"),
                "rad/s",
                0.0,
                ANY,
                &format!("obstacle {o}: known yaw-rate input r, held over the prediction"),
            ),
            b.real_in(
                format!("{p}.a_in"),
                "m/s2",
                0.0,
                ANY,
                &format!("obstacle {o}: known acceleration input a, held over the prediction"),
            ),
            b.real_in(
                format!("{p}.length"),
                "m",
                4.5,
                (Some(1e-3), None),
                &format!("obstacle {o}: length"),
            ),
            b.real_in(format!("{p}.width"), "m", 1.8, (Some(1e-3), None), &format!("obstacle {o}: width")),
            b.real_in(
                format!("{p}.weight"),
                "1",
                1.0,
                POS,
                &format!("obstacle {o}: weight multiplier of its energy"),
            ),
            b.push(
                format!("{p}.active"),
                Type::Boolean,
                Causality::Input,
                Variability::Discrete,
                None,
                Start::Boolean(false),
                ANY,
                &format!("obstacle {o} is present (inactive slots are ignored)"),
            ),
        ];
        ix.obs[o] = r;
    }
    for k in 0..N_OTHER_EGOS {
        let p = format!("other{k}");
        let r = [
            b.real_in(format!("{p}.X"), "m", 0.0, ANY, &format!("other ego {k}: position X")),
            b.real_in(format!("{p}.Y"), "m", 0.0, ANY, &format!("other ego {k}: position Y")),
            b.real_in(format!("{p}.psi"), "rad", 0.0, ANY, &format!("other ego {k}: heading psi")),
            b.real_in(format!("{p}.u"), "m/s", 0.0, ANY, &format!("other ego {k}: speed u")),
            b.real_in(
                format!("{p}.r_in"),
                "rad/s",
                0.0,
                ANY,
                &format!("other ego {k}: its current yaw-rate input (connect its controller's u.r), held over the prediction"),
            ),
            b.real_in(
                format!("{p}.a_in"),
                "m/s2",
                0.0,
                ANY,
                &format!("other ego {k}: its current acceleration input (connect its controller's u.a), held over the prediction"),
            ),
            b.push(
                format!("{p}.active"),
                Type::Boolean,
                Causality::Input,
                Variability::Discrete,
                None,
                Start::Boolean(false),
                ANY,
                &format!("other ego {k} is present: it is then a charged vehicle of the ego's size in this controller's scene"),
            ),
        ];
        ix.others[k] = r;
    }
    let d = Variability::Discrete;
    ix.u = [
        b.real_out(
            "u.r".into(),
            "rad/s",
            d,
            "first control of the plan: yaw rate r (unicycle; 0 for the bicycle)",
        ),
        b.real_out(
            "u.a".into(),
            "m/s2",
            d,
            "first control of the plan: acceleration a (unicycle; 0 for the bicycle)",
        ),
        b.real_out(
            "u.F_xT".into(),
            "N",
            d,
            "first control of the plan: total longitudinal tyre force F_xT (bicycle; 0 for the unicycle)",
        ),
        b.real_out(
            "u.delta".into(),
            "rad",
            d,
            "first control of the plan: steering angle delta (bicycle; 0 for the unicycle)",
        ),
    ];
    for (i, (n, unit, _)) in ego_doc.iter().enumerate() {
        ix.pred[i] = b.real_out(
            format!("pred.{n}"),
            unit,
            d,
            &format!("predicted next state z_1 of the plan (Euler step of length T): {n}"),
        );
    }
    ix.energy = b.real_out(
        "energy".into(),
        "1",
        d,
        "potential energy of the plan: sum_k E(z_k), k = 1..N (k = 1 units)",
    );
    ix.energy_next = b.real_out("energy_next".into(), "1", d, "potential energy E(z_1) at the predicted next state");
    ix.cost = b.real_out("cost".into(), "1", d, "merit of the plan: energy + penalty + regularisation");
    ix.status = b.push(
        "status".into(),
        Type::Integer,
        Causality::Output,
        d,
        None,
        Start::None,
        ANY,
        "solver status: 0 converged, 1 iteration limit, 2 time limit, 3 stalled, 4 fallback shifted plan, 5 fallback braking; -1 before the first solve",
    );
    ix.iterations = b.push(
        "iterations".into(),
        Type::Integer,
        Causality::Output,
        d,
        None,
        Start::None,
        ANY,
        "SQP iterations of the last solve",
    );
    ix.solve_time = b.real_out("solve_time".into(), "s", d, "wall-clock time of the last solve");
    ix.predicted_collision = b.push(
        "predicted_collision".into(),
        Type::Boolean,
        Causality::Output,
        d,
        None,
        Start::None,
        ANY,
        "the plan still overlaps an obstacle or leaves the road somewhere on the horizon",
    );
    finish(FmuKind::Controller, b.vars, ix, VehIdx::default())
}

fn vehicle_table() -> Table {
    let mut b = B { vars: vec![] };
    let mut ix = VehIdx {
        model: b.int_par("model", 0, 0, 1, MODEL_DOC),
        substeps: b.int_par("substeps", 10, 1, 10000, "classical RK4 steps per communication step (inputs held)"),
        ..VehIdx::default()
    };
    let names = [
        ("X", "m", "position X (east)"),
        ("Y", "m", "position Y (north)"),
        ("psi", "rad", "heading psi (counter-clockwise from X)"),
        ("u", "m/s", "longitudinal speed u (kept >= 0: braking stops, never reverses)"),
        ("v", "m/s", "lateral speed v (bicycle only; 0 for the unicycle)"),
        ("r", "rad/s", "yaw rate r (bicycle only; 0 for the unicycle)"),
    ];
    for (i, (n, unit, d)) in names.iter().enumerate() {
        ix.x0[i] = b.real_par(&format!("x0.{n}"), unit, 0.0, ANY, &format!("initial state: {d}"));
    }
    ix.u = [
        b.real_in("u.r".into(), "rad/s", 0.0, ANY, "yaw-rate input r (unicycle), applied as given"),
        b.real_in("u.a".into(), "m/s2", 0.0, ANY, "acceleration input a (unicycle), applied as given"),
        b.real_in(
            "u.F_xT".into(),
            "N",
            0.0,
            ANY,
            "total longitudinal tyre force F_xT (bicycle), applied as given",
        ),
        b.real_in(
            "u.delta".into(),
            "rad",
            0.0,
            ANY,
            "steering angle delta (bicycle), applied as given",
        ),
    ];
    for (i, (n, unit, d)) in names.iter().enumerate() {
        ix.x[i] = b.real_out(format!("x.{n}"), unit, Variability::Continuous, &format!("state: {d}"));
    }
    finish(FmuKind::Vehicle, b.vars, CtrlIdx::default(), ix)
}

fn finish(kind: FmuKind, vars: Vec<Var>, ctrl: CtrlIdx, veh: VehIdx) -> Table {
    let mut t = Table {
        kind,
        vars,
        ctrl,
        veh,
        guid: String::new(),
    };
    t.guid = guid_of(&t);
    t
}

/// FNV-1a, 64 bit, from a seed.
fn fnv1a(seed: u64, data: &[u8]) -> u64 {
    let mut h = seed;
    for &b in data {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A UUID-formatted 128-bit hash of everything the XML says about the variables.
fn guid_of(t: &Table) -> String {
    let mut s = format!(
        "{}|{}|{}\n",
        t.kind.model_identifier(),
        env!("CARGO_PKG_VERSION"),
        t.kind.description()
    );
    for v in &t.vars {
        let _ = writeln!(
            s,
            "{}|{}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}",
            v.vr, v.name, v.ty, v.causality, v.variability, v.unit, v.start, v.min, v.max, v.description
        );
    }
    let a = fnv1a(0xcbf2_9ce4_8422_2325, s.as_bytes());
    let b = fnv1a(0x8422_2325_cbf2_9ce4 ^ a.rotate_left(17), s.as_bytes());
    let x = ((a as u128) << 64) | b as u128;
    let h = format!("{x:032x}");
    format!("{{{}-{}-{}-{}-{}}}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32])
}

/// Units used by the tables: name and SI base-unit exponents (kg, m, s, A, rad).
const UNITS: &[(&str, [i32; 5])] = &[
    ("1", [0, 0, 0, 0, 0]),
    ("m", [0, 1, 0, 0, 0]),
    ("s", [0, 0, 1, 0, 0]),
    ("rad", [0, 0, 0, 0, 1]),
    ("m/s", [0, 1, -1, 0, 0]),
    ("rad/s", [0, 0, -1, 0, 1]),
    ("m/s2", [0, 1, -2, 0, 0]),
    ("N", [1, 1, -2, 0, 0]),
    ("C", [0, 0, 1, 1, 0]),
    ("C/m", [0, -1, 1, 1, 0]),
    ("1/m2", [0, -2, 0, 0, 0]),
];

/// Escape text for an XML attribute.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

fn fmt_real(x: f64) -> String {
    // Rust's shortest round-trip representation; integral values get no exponent
    format!("{x:?}")
}

fn causality_str(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability_str(v: Variability) -> &'static str {
    match v {
        Variability::Fixed => "fixed",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn type_str(t: Type) -> &'static str {
    match t {
        Type::Real => "Real",
        Type::Integer => "Integer",
        Type::Boolean => "Boolean",
        Type::String => "String",
    }
}

fn start_str(s: &Start) -> Option<String> {
    match s {
        Start::None => None,
        Start::Real(x) => Some(fmt_real(*x)),
        Start::Integer(i) => Some(i.to_string()),
        Start::Boolean(b) => Some(b.to_string()),
        Start::String(s) => Some(s.clone()),
    }
}

/// `modelDescription.xml` of an FMU.
pub fn model_description(kind: FmuKind) -> String {
    let t = kind.table();
    let id = kind.model_identifier();
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{id}" guid="{}" description="{}" author="ecam developers" version="{}" generationTool="ecam-fmu {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        t.guid,
        xml_escape(kind.description()),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{id}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>"#
    );
    let used: Vec<&str> = UNITS
        .iter()
        .map(|u| u.0)
        .filter(|u| t.vars.iter().any(|v| v.unit == Some(*u)))
        .collect();
    let _ = writeln!(x, "  <UnitDefinitions>");
    for (name, e) in UNITS.iter().filter(|u| used.contains(&u.0)) {
        let mut attrs = String::new();
        for (k, n) in ["kg", "m", "s", "A", "rad"].iter().zip(e) {
            if *n != 0 {
                let _ = write!(attrs, r#" {k}="{n}""#);
            }
        }
        let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit{attrs}/></Unit>"#, xml_escape(name));
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
    let _ = writeln!(x, "  <LogCategories>");
    for (c, d) in LOG_CATEGORIES {
        let _ = writeln!(x, r#"    <Category name="{c}" description="{}"/>"#, xml_escape(d));
    }
    let _ = writeln!(x, "  </LogCategories>");
    let _ = writeln!(x, r#"  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.05"/>"#);
    let _ = writeln!(x, "  <ModelVariables>");
    for (i, v) in t.vars.iter().enumerate() {
        let _ = writeln!(x, "    <!-- index {} -->", i + 1);
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{}" variability="{}">"#,
            xml_escape(&v.name),
            v.vr,
            xml_escape(&v.description),
            causality_str(v.causality),
            variability_str(v.variability),
        );
        let mut attrs = String::new();
        if let Some(s) = start_str(&v.start) {
            let _ = write!(attrs, r#" start="{}""#, xml_escape(&s));
        }
        if let Some(u) = v.unit {
            let _ = write!(attrs, r#" unit="{}""#, xml_escape(u));
        }
        for (k, b) in [("min", v.min), ("max", v.max)] {
            if let Some(b) = b {
                let s = if v.ty == Type::Integer {
                    format!("{}", b as i64)
                } else {
                    fmt_real(b)
                };
                let _ = write!(attrs, r#" {k}="{s}""#);
            }
        }
        let _ = writeln!(x, "      <{}{attrs}/>", type_str(v.ty));
        let _ = writeln!(x, "    </ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outs: Vec<usize> = t
        .vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    for tag in ["Outputs", "InitialUnknowns"] {
        let _ = writeln!(x, "    <{tag}>");
        for i in &outs {
            let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
        }
        let _ = writeln!(x, "    </{tag}>");
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// Log categories (all messages are logged under one of them).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logStatusError", "errors: bad arguments, illegal call sequences, failed steps"),
    ("logStatusWarning", "warnings"),
    ("logAll", "information on every step (only with debug logging on)"),
];

/// The variable table as Markdown (for docs/fmu.md).
pub fn markdown_table(kind: FmuKind) -> String {
    let t = kind.table();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| vr | name | type | causality | variability | unit | start | range | description |"
    );
    let _ = writeln!(s, "|---:|---|---|---|---|---|---|---|---|");
    for v in &t.vars {
        let range = match (v.min, v.max) {
            (None, None) => String::new(),
            (a, b) => format!(
                "[{}, {}]",
                a.map(|x| format!("{x}")).unwrap_or_else(|| "-inf".into()),
                b.map(|x| format!("{x}")).unwrap_or_else(|| "inf".into())
            ),
        };
        let start = match &v.start {
            Start::String(s) if s.is_empty() => "\"\"".to_string(),
            s => start_str(s).unwrap_or_default(),
        };
        let _ = writeln!(
            s,
            "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} |",
            v.vr,
            v.name,
            type_str(v.ty),
            causality_str(v.causality),
            variability_str(v.variability),
            v.unit.unwrap_or(""),
            start,
            range,
            v.description.replace('|', "\\|")
        );
    }
    s
}

/// The variable tables of both FMUs, as in docs/fmu.md (between its GENERATED markers).
pub fn markdown_tables() -> String {
    let mut s = String::new();
    for k in FmuKind::ALL {
        let _ = writeln!(s, "### Variables of `{}`\n\n{}", k.model_identifier(), markdown_table(k));
    }
    s
}

/// `documentation/index.html` of an FMU.
pub fn documentation_html(kind: FmuKind) -> String {
    let t = kind.table();
    let mut s = String::new();
    let id = kind.model_identifier();
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{id}</title></head><body>\n<h1>{id}</h1>\n<p>{}</p>\n<p>GUID {}</p>",
        xml_escape(kind.description()),
        t.guid
    );
    let _ = writeln!(s, "<p>{}</p>", xml_escape(STEP_SEMANTICS[kind as usize]));
    let _ = writeln!(
        s,
        "<table border=\"1\"><tr><th>vr</th><th>name</th><th>type</th><th>causality</th><th>variability</th><th>unit</th><th>start</th><th>description</th></tr>"
    );
    for v in &t.vars {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            v.vr,
            xml_escape(&v.name),
            type_str(v.ty),
            causality_str(v.causality),
            variability_str(v.variability),
            v.unit.unwrap_or(""),
            xml_escape(&start_str(&v.start).unwrap_or_default()),
            xml_escape(&v.description)
        );
    }
    let _ = writeln!(s, "</table>\n<p>See docs/fmu.md in the ecam repository.</p>\n</body></html>");
    s
}

/// One paragraph on the step semantics of each FMU.
pub const STEP_SEMANTICS: [&str; 2] = [
    "fmi2DoStep(t, h) runs one MPC step from the inputs as set at t (the state of the ego and the obstacles at t) and sets the outputs to that plan's first control, predicted next state, energies and status; they are readable after the step. An importer that steps the controller first, reads its outputs and then steps the plant over [t, t+h] with them reproduces the native closed loop exactly. With compensate_lag = true (for importers whose connections pass values once per step) the output at t+h is instead the plan from the state predicted at t+h.",
    "fmi2DoStep(t, h) integrates the model over [t, t+h] with `substeps` classical RK4 steps, the inputs held constant (zero-order hold); the outputs are the state at t+h. In initialization mode the outputs are the initial state x0.",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_vrs_are_positions() {
        for k in FmuKind::ALL {
            let t = k.table();
            let mut names: Vec<&str> = t.vars.iter().map(|v| v.name.as_str()).collect();
            names.sort();
            let n = names.len();
            names.dedup();
            assert_eq!(names.len(), n, "{k:?}: duplicate names");
            for (i, v) in t.vars.iter().enumerate() {
                assert_eq!(v.vr as usize, i);
                assert!(!v.description.is_empty(), "{} has no description", v.name);
                if v.ty == Type::Real {
                    assert!(v.unit.is_some(), "{} has no unit", v.name);
                }
                // start values exactly where FMI 2.0 requires them
                let needs_start = v.causality != Causality::Output;
                assert_eq!(needs_start, v.start != Start::None, "{}", v.name);
            }
        }
    }

    #[test]
    fn indices_point_at_the_right_names() {
        let t = FmuKind::Controller.table();
        assert_eq!(t.vars[t.ctrl.ego[0]].name, "ego.X");
        assert_eq!(t.vars[t.ctrl.obs[3][9]].name, "obs3.active");
        assert_eq!(t.vars[t.ctrl.u[3]].name, "u.delta");
        assert_eq!(t.vars[t.ctrl.lines[2][5]].name, "road.line2.offroad_left");
        let v = FmuKind::Vehicle.table();
        assert_eq!(v.vars[v.veh.x[5]].name, "x.r");
        assert_eq!(v.vars[v.veh.u[0]].name, "u.r");
    }

    #[test]
    fn guids_are_stable_distinct_uuids() {
        let a = FmuKind::Controller.guid();
        let b = FmuKind::Vehicle.guid();
        assert_ne!(a, b);
        for g in [a, b] {
            assert_eq!(g.len(), 38);
            assert!(g.starts_with('{') && g.ends_with('}'));
        }
        assert_eq!(guid_of(FmuKind::Controller.table()), a);
        assert_eq!(FmuKind::from_guid(b), Some(FmuKind::Vehicle));
        assert_eq!(FmuKind::from_guid("{nope}"), None);
    }

    #[test]
    fn xml_lists_every_variable_and_the_outputs() {
        for k in FmuKind::ALL {
            let x = model_description(k);
            let t = k.table();
            assert!(x.contains(&format!("guid=\"{}\"", t.guid)));
            assert!(x.contains(&format!("modelIdentifier=\"{}\"", k.model_identifier())));
            assert_eq!(x.matches("<ScalarVariable ").count(), t.vars.len());
            let outs = t.vars.iter().filter(|v| v.causality == Causality::Output).count();
            assert_eq!(x.matches("<Unknown ").count(), 2 * outs);
            assert!(x.contains("canBeInstantiatedOnlyOncePerProcess=\"false\""));
            assert!(x.contains("canGetAndSetFMUstate=\"true\""));
            assert!(x.contains("canSerializeFMUstate=\"true\""));
            // every unit used is defined
            for v in &t.vars {
                if let Some(u) = v.unit {
                    assert!(x.contains(&format!("<Unit name=\"{}\">", xml_escape(u))), "{u}");
                }
            }
            // well-formed enough: balanced ScalarVariable tags, no raw '&'
            assert_eq!(x.matches("<ScalarVariable ").count(), x.matches("</ScalarVariable>").count());
            assert!(!x
                .replace("&amp;", "")
                .replace("&lt;", "")
                .replace("&gt;", "")
                .replace("&quot;", "")
                .replace("&apos;", "")
                .contains('&'));
        }
    }

    #[test]
    fn docs_list_every_variable() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/fmu.md");
        let doc = std::fs::read_to_string(&p).unwrap_or_default();
        assert!(
            doc.contains(&markdown_tables()),
            "{}: the generated variable tables are out of date; regenerate them with `target/release/ecam-fmu-pack --markdown` (between the GENERATED markers)",
            p.display()
        );
    }

    #[test]
    fn escaping() {
        assert_eq!(xml_escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        assert_eq!(fmt_real(0.05), "0.05");
        assert_eq!(fmt_real(1000.0), "1000.0");
    }
}
