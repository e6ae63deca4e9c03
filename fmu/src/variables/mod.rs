//! The variable table of an FMU: value references, names, types, causality, variability,
//! units, descriptions, start values, ranges and dependencies. Each model builds its table
//! once ([`crate::models`]); `modelDescription.xml`, its GUID, `documentation/index.html` and
//! the variable tables of `docs/fmu.md` are generated from it ([`describe`]), and the
//! instance reads and writes values by the value references recorded here, so the binary and
//! the XML can never disagree.
//!
//! Value references are the positions in the table (unique across all types).

pub mod describe;

use ecam_core::rng::{fnv1a, FNV_OFFSET};
use std::fmt::Write as _;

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

/// What an output depends on in initialization mode (its `<InitialUnknowns>` entry). At
/// communication points no output depends on an input: every output is computed in
/// fmi2DoStep (the `<Outputs>` entries have `dependencies=""`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InitialDependencies {
    /// Not an output.
    NotAnOutput,
    /// On these variables (value references).
    On(Vec<usize>),
    /// On every input and parameter.
    AllKnowns,
}

/// An inclusive range; `None` is unbounded.
pub type Range = (Option<f64>, Option<f64>);
/// No range.
pub const ANY: Range = (None, None);
/// Non-negative.
pub const NON_NEGATIVE: Range = (Some(0.0), None);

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
    pub initial_dependencies: InitialDependencies,
}

/// The table of one FMU with its GUID.
#[derive(Debug)]
pub struct Table {
    /// The model identifier (file name of the binary, `binaries/linux64/<id>.so`).
    pub model_identifier: &'static str,
    pub description: &'static str,
    /// One paragraph on the step semantics (documentation/index.html).
    pub semantics: &'static str,
    pub vars: Vec<Var>,
    pub guid: String,
}

impl Table {
    pub fn new(model_identifier: &'static str, description: &'static str, semantics: &'static str, vars: Vec<Var>) -> Table {
        let mut t = Table {
            model_identifier,
            description,
            semantics,
            vars,
            guid: String::new(),
        };
        t.guid = guid_of(&t);
        t
    }
    pub fn get(&self, vr: u32) -> Option<&Var> {
        self.vars.get(vr as usize)
    }
    pub fn by_name(&self, name: &str) -> Option<&Var> {
        self.vars.iter().find(|v| v.name == name)
    }
    /// The value reference of `name` (for tests and benches).
    pub fn vr(&self, name: &str) -> Option<u32> {
        self.by_name(name).map(|v| v.vr)
    }
}

/// Builds a table in value-reference order.
#[derive(Debug, Default)]
pub struct TableBuilder {
    pub vars: Vec<Var>,
}

impl TableBuilder {
    /// Add a variable; returns its value reference (= index).
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        name: String,
        ty: Type,
        causality: Causality,
        variability: Variability,
        unit: Option<&'static str>,
        start: Start,
        range: Range,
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
            initial_dependencies: InitialDependencies::NotAnOutput,
        });
        i
    }
    /// A fixed parameter.
    pub fn parameter(&mut self, name: &str, unit: Option<&'static str>, start: Start, range: Range, d: &str) -> usize {
        let ty = match start {
            Start::Real(_) | Start::None => Type::Real,
            Start::Integer(_) => Type::Integer,
            Start::Boolean(_) => Type::Boolean,
            Start::String(_) => Type::String,
        };
        self.push(name.into(), ty, Causality::Parameter, Variability::Fixed, unit, start, range, d)
    }
    pub fn real_in(&mut self, name: String, unit: &'static str, start: f64, range: Range, d: &str) -> usize {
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
    pub fn bool_in(&mut self, name: String, d: &str) -> usize {
        self.push(
            name,
            Type::Boolean,
            Causality::Input,
            Variability::Discrete,
            None,
            Start::Boolean(false),
            ANY,
            d,
        )
    }
    /// An output (no start value: calculated).
    pub fn output(
        &mut self,
        name: String,
        ty: Type,
        unit: Option<&'static str>,
        variability: Variability,
        initial: InitialDependencies,
        d: &str,
    ) -> usize {
        let i = self.push(name, ty, Causality::Output, variability, unit, Start::None, ANY, d);
        self.vars[i].initial_dependencies = initial;
        i
    }
    pub fn finish(self, model_identifier: &'static str, description: &'static str, semantics: &'static str) -> Table {
        Table::new(model_identifier, description, semantics, self.vars)
    }
}

/// A UUID-formatted 128-bit hash of everything the XML says about the variables.
fn guid_of(t: &Table) -> String {
    let mut s = format!("{}|{}|{}\n", t.model_identifier, env!("CARGO_PKG_VERSION"), t.description);
    for v in &t.vars {
        let _ = writeln!(
            s,
            "{}|{}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}",
            v.vr, v.name, v.ty, v.causality, v.variability, v.unit, v.start, v.min, v.max, v.description, v.initial_dependencies
        );
    }
    let a = fnv1a(FNV_OFFSET, s.as_bytes());
    let b = fnv1a(0x8422_2325_cbf2_9ce4 ^ a.rotate_left(17), s.as_bytes());
    let x = ((a as u128) << 64) | b as u128;
    let h = format!("{x:032x}");
    format!("{{{}-{}-{}-{}-{}}}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_is_a_stable_uuid_of_the_table() {
        let mut b = TableBuilder::default();
        b.parameter("p", None, Start::Integer(1), (Some(0.0), Some(2.0)), "a parameter");
        let t = b.finish("id", "d", "s");
        assert_eq!(t.guid.len(), 38);
        assert!(t.guid.starts_with('{') && t.guid.ends_with('}'));
        assert_eq!(guid_of(&t), t.guid);
        let mut b = TableBuilder::default();
        b.parameter("p", None, Start::Integer(1), (Some(0.0), Some(3.0)), "a parameter");
        assert_ne!(b.finish("id", "d", "s").guid, t.guid, "a changed range changes the GUID");
        assert_eq!(t.vr("p"), Some(0));
        assert_eq!(t.vars[0].ty, Type::Integer);
    }
}
