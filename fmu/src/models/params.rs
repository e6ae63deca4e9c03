//! Configuration parameters: one line per field of a configuration struct (an `MpcSettings`
//! field, a vehicle-model parameter, a body dimension) declares the FMI variable, its unit,
//! range and description, and the field it sets. The start value is the field's default;
//! reading the values back builds the struct; errors of ecam-core's validation, which name
//! the struct field, are mapped back to the FMI variable.
//!
//! A new `MpcSettings` field is one [`param!`] line in the controller's list.

use crate::model::{ParamError, Values};
use crate::variables::{Range, Start, TableBuilder, Type};
use ecam_core::limits::{self, rules, Checked, FieldError, Rule};
use ecam_core::model::{AnyModel, Bicycle, BicycleParams, ModelKind, Unicycle};
use ecam_core::mpc::QpBackend;

/// How a parameter reads and writes its field.
#[derive(Clone, Copy, Debug)]
pub enum Slot<C> {
    /// A Real.
    Real(fn(&mut C) -> &mut f64),
    /// An Integer ≥ 0.
    Count(fn(&mut C) -> &mut usize),
    /// A Boolean.
    Flag(fn(&mut C) -> &mut bool),
    /// The vehicle model, an Integer (0 unicycle, 1 bicycle).
    Model(fn(&mut C) -> &mut ModelKind),
    /// The QP backend, a String (`auto`, `boxqp`, `clarabel`, `riccati`).
    Qp(fn(&mut C) -> &mut QpBackend),
}

/// One configuration parameter.
pub struct Param<C> {
    /// The FMI variable name.
    pub name: &'static str,
    /// The field it sets, as a path in the configuration (`settings.dt`).
    pub field: &'static str,
    pub unit: Option<&'static str>,
    pub range: Range,
    pub doc: &'static str,
    pub slot: Slot<C>,
}

impl<C> std::fmt::Debug for Param<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Param({} -> {})", self.name, self.field)
    }
}

/// `param!(Config, "T", Real, Some("s"), range, "doc", settings.dt)`: the parameter `T` sets the
/// field `settings.dt` of a `Config`. `plant.…` fields go through [`HasPlant`].
macro_rules! param {
    ($cfg:ty, $name:literal, $slot:ident, $unit:expr, $range:expr, $doc:expr, plant . $first:ident $(. $rest:ident)*) => {
        $crate::models::params::Param {
            name: $name,
            field: concat!("plant.", stringify!($first) $(, ".", stringify!($rest))*),
            unit: $unit,
            range: $range,
            doc: $doc,
            slot: $crate::models::params::Slot::$slot(|c: &mut $cfg| &mut $crate::models::params::HasPlant::plant(c).$first $(. $rest)*),
        }
    };
    ($cfg:ty, $name:literal, $slot:ident, $unit:expr, $range:expr, $doc:expr, $first:ident $(. $rest:ident)* [$i:literal]) => {
        $crate::models::params::Param {
            name: $name,
            field: concat!(stringify!($first) $(, ".", stringify!($rest))*, "[", stringify!($i), "]"),
            unit: $unit,
            range: $range,
            doc: $doc,
            slot: $crate::models::params::Slot::$slot(|c: &mut $cfg| &mut c.$first $(. $rest)* [$i]),
        }
    };
    ($cfg:ty, $name:literal, $slot:ident, $unit:expr, $range:expr, $doc:expr, $first:ident $(. $rest:ident)*) => {
        $crate::models::params::Param {
            name: $name,
            field: concat!(stringify!($first) $(, ".", stringify!($rest))*),
            unit: $unit,
            range: $range,
            doc: $doc,
            slot: $crate::models::params::Slot::$slot(|c: &mut $cfg| &mut c.$first $(. $rest)*),
        }
    };
}
pub(crate) use param;

/// The parameters of one configuration type and their value references.
#[derive(Debug)]
pub struct ParamSet<C: 'static> {
    pub params: Vec<Param<C>>,
    pub vrs: Vec<usize>,
}

fn model_code(k: ModelKind) -> i32 {
    match k {
        ModelKind::Unicycle => 0,
        ModelKind::Bicycle => 1,
    }
}

fn qp_name(q: QpBackend) -> String {
    serde_json::to_value(q)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

impl<C: Clone + 'static> ParamSet<C> {
    /// Add the parameters to the table, with the defaults of `default` as start values and,
    /// for the fields ecam-core validates, ecam-core's ranges (`core`: field paths in `C`).
    pub fn declare(mut params: Vec<Param<C>>, default: &C, core: &[(String, Range)], b: &mut TableBuilder) -> ParamSet<C> {
        let mut vrs = Vec::with_capacity(params.len());
        for p in params.iter_mut() {
            if let Some((_, r)) = core.iter().find(|(f, _)| *f == rule_key(p.field)) {
                p.range = *r;
            }
        }
        for p in &params {
            let mut c = default.clone();
            let start = match p.slot {
                Slot::Real(f) => Start::Real(*f(&mut c)),
                Slot::Count(f) => Start::Integer(*f(&mut c) as i32),
                Slot::Flag(f) => Start::Boolean(*f(&mut c)),
                Slot::Model(f) => Start::Integer(model_code(*f(&mut c))),
                Slot::Qp(f) => Start::String(qp_name(*f(&mut c))),
            };
            vrs.push(b.parameter(p.name, p.unit, start, p.range, p.doc));
        }
        ParamSet { params, vrs }
    }

    /// The configuration the values describe (`default` for everything else). A value that
    /// does not fit its field's type (a model code, a QP name, a negative count) is an error.
    pub fn read(&self, default: &C, v: &Values) -> Result<C, ParamError> {
        let mut c = default.clone();
        for (p, &i) in self.params.iter().zip(&self.vrs) {
            let bad = |value: String, why: &str| ParamError {
                variable: p.name.to_string(),
                value,
                why: why.to_string(),
            };
            match p.slot {
                Slot::Real(f) => *f(&mut c) = v.reals[i],
                Slot::Count(f) => *f(&mut c) = usize::try_from(v.ints[i]).map_err(|_| bad(v.ints[i].to_string(), "must be >= 0"))?,
                Slot::Flag(f) => *f(&mut c) = v.bools[i],
                Slot::Model(f) => {
                    *f(&mut c) = match v.ints[i] {
                        0 => ModelKind::Unicycle,
                        1 => ModelKind::Bicycle,
                        o => return Err(bad(o.to_string(), "expected 0 (unicycle) or 1 (bicycle)")),
                    }
                }
                Slot::Qp(f) => {
                    let s = v.string(i);
                    *f(&mut c) = s.parse().map_err(|e: String| bad(format!("{s:?}"), &e))?;
                }
            }
        }
        Ok(c)
    }

    /// The parameter that sets `field`.
    pub fn by_field(&self, field: &str) -> Option<(&Param<C>, usize)> {
        self.params
            .iter()
            .zip(&self.vrs)
            .find(|(p, _)| p.field == field)
            .map(|(p, &i)| (p, i))
    }

    /// Map the errors of ecam-core's validation (each field a path in the configuration, such
    /// as `plant.bicycle.fx_min / m`) to the FMI variables: the first error of a variable among
    /// `changed` (the others are a combination a later set may still fix: left to the build),
    /// or with `changed` None the first error. The variable is named by its FMI name, followed
    /// by the rest of the path when the rule is on a derived value (`bicycle.fx_max / m`).
    pub fn refuse(&self, errors: Vec<FieldError>, changed: Option<&[usize]>) -> Result<(), ParamError> {
        for FieldError { field, value, why } in errors {
            let (head, rest) = field.split_once(' ').map_or((&field[..], ""), |(h, r)| (h, r));
            let hit = self.by_field(head);
            if let (Some(changed), Some((_, vr))) = (changed, hit) {
                if !changed.contains(&vr) {
                    continue;
                }
            }
            let variable = match hit {
                Some((p, _)) if rest.is_empty() => p.name.to_string(),
                Some((p, _)) => format!("{} {rest}", p.name),
                None => field.clone(),
            };
            return Err(ParamError { variable, value, why });
        }
        Ok(())
    }

    /// The FMI type of each parameter (for tests).
    pub fn types(&self) -> Vec<Type> {
        self.params
            .iter()
            .map(|p| match p.slot {
                Slot::Real(_) => Type::Real,
                Slot::Count(_) | Slot::Model(_) => Type::Integer,
                Slot::Flag(_) => Type::Boolean,
                Slot::Qp(_) => Type::String,
            })
            .collect()
    }
}

/// A field path as ecam-core's rules name list elements (`driver_zone_half[1]` →
/// `driver_zone_half[k]`).
fn rule_key(field: &str) -> String {
    match field.rsplit_once('[') {
        Some((head, tail)) if tail.ends_with(']') && tail[..tail.len() - 1].chars().all(|c| c.is_ascii_digit()) => {
            format!("{head}[k]")
        }
        _ => field.to_string(),
    }
}

/// ecam-core's ranges of the fields of `x`, as paths under `prefix`.
pub fn core_ranges<T: Checked>(prefix: &str, x: &T) -> Vec<(String, Range)> {
    rules(x)
        .into_iter()
        .filter_map(|(f, r)| match r {
            Rule::Range(r) => Some((format!("{prefix}{f}"), (Some(r.lo), Some(r.hi)))),
            Rule::Text(_) => None,
        })
        .collect()
}

/// ecam-core's validation failures of `x` (every one, `limits::failures`), each field as a path
/// under `prefix`.
pub fn core_failures<T: Checked + ?Sized>(prefix: &str, x: &T) -> Vec<FieldError> {
    let under = |e: FieldError| FieldError {
        field: format!("{prefix}{}", e.field),
        ..e
    };
    limits::failures(x).into_iter().map(under).collect()
}

fn core_range(r: ecam_core::limits::Range) -> Range {
    (Some(r.lo), Some(r.hi))
}

/// A vehicle's state: name, unit, description and ecam-core's range (`limits`).
pub fn state_vars() -> [(&'static str, &'static str, &'static str, Range); 6] {
    use ecam_core::limits::{HEADING, POSITION, SPEED, YAW_RATE};
    [
        ("X", "m", "position X (east)", core_range(POSITION)),
        ("Y", "m", "position Y (north)", core_range(POSITION)),
        ("psi", "rad", "heading psi (counter-clockwise from X)", core_range(HEADING)),
        (
            "u",
            "m/s",
            "longitudinal speed u (kept >= 0: braking stops, never reverses)",
            core_range(SPEED),
        ),
        (
            "v",
            "m/s",
            "lateral speed v (bicycle only; 0 for the unicycle)",
            (Some(-SPEED.hi), Some(SPEED.hi)),
        ),
        ("r", "rad/s", "yaw rate r (bicycle only; 0 for the unicycle)", core_range(YAW_RATE)),
    ]
}

/// ecam-core's ranges of a yaw-rate input, an acceleration input and an energy weight.
pub fn input_ranges() -> (Range, Range, Range) {
    use ecam_core::limits::{ACCEL, WEIGHT, YAW_RATE};
    (core_range(YAW_RATE), core_range(ACCEL), core_range(WEIGHT))
}

/// The vehicle model and both models' parameters (the FMU picks one by `model`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantConfig {
    pub kind: ModelKind,
    pub unicycle: Unicycle,
    pub bicycle: BicycleParams,
}

impl PlantConfig {
    /// ecam-core's validation of both models' parameters (paths under `plant.`): every
    /// failure.
    pub fn failures(&self) -> Vec<FieldError> {
        let mut f = core_failures("plant.unicycle.", &self.unicycle);
        f.extend(core_failures("plant.bicycle.", &self.bicycle));
        f
    }
    /// ecam-core's ranges of both models' parameters.
    pub fn ranges(&self) -> Vec<(String, Range)> {
        let mut r = core_ranges("plant.unicycle.", &self.unicycle);
        r.extend(core_ranges("plant.bicycle.", &self.bicycle));
        r
    }
    pub fn model(&self) -> AnyModel {
        match self.kind {
            ModelKind::Unicycle => AnyModel::Unicycle(self.unicycle.clone()),
            ModelKind::Bicycle => AnyModel::Bicycle(Bicycle {
                params: self.bicycle.clone(),
            }),
        }
    }
}

/// A configuration with a plant.
pub trait HasPlant {
    fn plant(&mut self) -> &mut PlantConfig;
}

const MODEL_DOC: &str = "vehicle model: 0 = unicycle (state X, Y, psi, u; inputs r, a), 1 = dynamic bicycle (state X, Y, psi, u, v, r; inputs F_xT, delta), with the unicycle.* or bicycle.* parameters";

/// The range of a field ecam-core validates comes from ecam-core ([`ParamSet::declare`]).
const CORE: Range = crate::variables::ANY;

/// The plant's parameters: the model and the parameters of both vehicle models (one line each).
#[rustfmt::skip]
pub fn plant_params<C: HasPlant + 'static>() -> Vec<Param<C>> {
    vec![
        param!(C, "model", Model, None, (Some(0.0), Some(1.0)), MODEL_DOC, plant.kind),
        param!(C, "unicycle.r_max", Real, Some("rad/s"), CORE, "unicycle: yaw-rate limit |r| <= r_max", plant.unicycle.r_max),
        param!(C, "unicycle.a_min", Real, Some("m/s2"), CORE, "unicycle: deceleration limit (negative)", plant.unicycle.a_min),
        param!(C, "unicycle.a_max", Real, Some("m/s2"), CORE, "unicycle: acceleration limit", plant.unicycle.a_max),
        param!(C, "bicycle.m", Real, Some("kg"), CORE, "bicycle: mass m", plant.bicycle.m),
        param!(C, "bicycle.iz", Real, Some("kg.m2"), CORE, "bicycle: yaw inertia I_z", plant.bicycle.iz),
        param!(C, "bicycle.lf", Real, Some("m"), CORE, "bicycle: centre of gravity to front axle l_f", plant.bicycle.lf),
        param!(C, "bicycle.lr", Real, Some("m"), CORE, "bicycle: centre of gravity to rear axle l_r", plant.bicycle.lr),
        param!(C, "bicycle.cf", Real, Some("N/rad"), CORE, "bicycle: front axle cornering stiffness C_f", plant.bicycle.cf),
        param!(C, "bicycle.cr", Real, Some("N/rad"), CORE, "bicycle: rear axle cornering stiffness C_r", plant.bicycle.cr),
        param!(C, "bicycle.u_floor", Real, Some("m/s"), CORE, "bicycle: speed floor of the slip angles", plant.bicycle.u_floor),
        param!(C, "bicycle.fx_min", Real, Some("N"), CORE, "bicycle: lower limit of the tyre force F_xT (negative; ecam-core checks it as a deceleration of the mass)", plant.bicycle.fx_min),
        param!(C, "bicycle.fx_max", Real, Some("N"), CORE, "bicycle: upper limit of the tyre force F_xT (ecam-core checks it as an acceleration of the mass)", plant.bicycle.fx_max),
        param!(C, "bicycle.delta_max", Real, Some("rad"), CORE, "bicycle: steering limit |delta| <= delta_max", plant.bicycle.delta_max),
    ]
}
