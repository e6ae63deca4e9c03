//! Configuration parameters: one line per field of a configuration struct (an `MpcSettings`
//! field, a vehicle-model parameter, a body dimension) declares the FMI variable, its unit,
//! range and description, and the field it sets. The start value is the field's default;
//! reading the values back builds the struct; errors of ecam-core's validation, which name
//! the struct field, are mapped back to the FMI variable.
//!
//! A new `MpcSettings` field is one [`param!`] line in the controller's list.

use crate::model::{ParamError, Values};
use crate::variables::{Range, Start, TableBuilder, Type};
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
    /// Add the parameters to the table, with the defaults of `default` as start values.
    pub fn declare(params: Vec<Param<C>>, default: &C, b: &mut TableBuilder) -> ParamSet<C> {
        let mut vrs = Vec::with_capacity(params.len());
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

    /// Map an error of ecam-core's validation (`field` relative to the configuration) to the
    /// FMI variable; `Ok` when the field is not among `changed` (left to the build).
    pub fn refuse(&self, field: &str, value: String, why: String, changed: Option<&[usize]>) -> Result<(), ParamError> {
        let hit = self.by_field(field);
        if let (Some(changed), Some((_, vr))) = (changed, hit) {
            if !changed.contains(&vr) {
                return Ok(());
            }
        }
        Err(ParamError {
            variable: hit.map(|(p, _)| p.name.to_string()).unwrap_or_else(|| field.to_string()),
            value,
            why,
        })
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

/// The vehicle model and both models' parameters (the FMU picks one by `model`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantConfig {
    pub kind: ModelKind,
    pub unicycle: Unicycle,
    pub bicycle: BicycleParams,
}

impl PlantConfig {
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

/// A positive quantity (ecam-core refuses 0 and non-finite values).
const POSITIVE: Range = (Some(0.0), None);
/// A negative quantity.
const NEGATIVE: Range = (None, Some(0.0));

/// The plant's parameters: the model and the parameters of both vehicle models.
pub fn plant_params<C: HasPlant + 'static>() -> Vec<Param<C>> {
    vec![
        param!(C, "model", Model, None, (Some(0.0), Some(1.0)), MODEL_DOC, plant.kind),
        param!(
            C,
            "unicycle.r_max",
            Real,
            Some("rad/s"),
            POSITIVE,
            "unicycle: yaw-rate limit |r| <= r_max",
            plant.unicycle.r_max
        ),
        param!(
            C,
            "unicycle.a_min",
            Real,
            Some("m/s2"),
            NEGATIVE,
            "unicycle: deceleration limit (negative)",
            plant.unicycle.a_min
        ),
        param!(
            C,
            "unicycle.a_max",
            Real,
            Some("m/s2"),
            POSITIVE,
            "unicycle: acceleration limit",
            plant.unicycle.a_max
        ),
        param!(C, "bicycle.m", Real, Some("kg"), POSITIVE, "bicycle: mass m", plant.bicycle.m),
        param!(
            C,
            "bicycle.iz",
            Real,
            Some("kg.m2"),
            POSITIVE,
            "bicycle: yaw inertia I_z",
            plant.bicycle.iz
        ),
        param!(
            C,
            "bicycle.lf",
            Real,
            Some("m"),
            POSITIVE,
            "bicycle: centre of gravity to front axle l_f",
            plant.bicycle.lf
        ),
        param!(
            C,
            "bicycle.lr",
            Real,
            Some("m"),
            POSITIVE,
            "bicycle: centre of gravity to rear axle l_r",
            plant.bicycle.lr
        ),
        param!(
            C,
            "bicycle.cf",
            Real,
            Some("N/rad"),
            POSITIVE,
            "bicycle: front axle cornering stiffness C_f",
            plant.bicycle.cf
        ),
        param!(
            C,
            "bicycle.cr",
            Real,
            Some("N/rad"),
            POSITIVE,
            "bicycle: rear axle cornering stiffness C_r",
            plant.bicycle.cr
        ),
        param!(
            C,
            "bicycle.u_floor",
            Real,
            Some("m/s"),
            POSITIVE,
            "bicycle: speed floor of the slip angles",
            plant.bicycle.u_floor
        ),
        param!(
            C,
            "bicycle.fx_min",
            Real,
            Some("N"),
            NEGATIVE,
            "bicycle: lower limit of the tyre force F_xT (negative)",
            plant.bicycle.fx_min
        ),
        param!(
            C,
            "bicycle.fx_max",
            Real,
            Some("N"),
            POSITIVE,
            "bicycle: upper limit of the tyre force F_xT",
            plant.bicycle.fx_max
        ),
        param!(
            C,
            "bicycle.delta_max",
            Real,
            Some("rad"),
            POSITIVE,
            "bicycle: steering limit |delta| <= delta_max",
            plant.bicycle.delta_max
        ),
    ]
}
