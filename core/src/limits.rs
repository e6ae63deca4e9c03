//! The one validation layer: the allowed range of every number that enters ecam, and the
//! checker that applies them.
//!
//! Every input struct (`MpcSettings`, `ChargeParams`, `EgoBody`, `Obstacle`, the vehicle-model
//! parameters, `SimConfig`, `Road`, the scenario file) implements [`Checked`] in its own module:
//! one `check` that names each field with its range or rule, once. The same `check` serves
//! validation ([`validate`]: the first failure, as a [`FieldError`] naming the field and the
//! value), the documentation ([`rules`]: every field with its range, the table of
//! docs/scenario-format.md) and importers such as the FMU (which map the field to their own
//! variable names). Scenario files, `--set` and the FMU's setters and states all go through it.
//!
//! Ranges are physical: every number finite and within what a road vehicle and its scene can
//! be (positions within ±1e6 m, speeds 0–100 m/s, sizes 0.1–30 m, accelerations within
//! ±1.5 g, times within an hour); NaN is outside every range.

use std::fmt;
use std::io::Read;
use std::path::Path;

/// A closed interval [lo, hi] of allowed values, with its unit. Positive quantities have a
/// real lower bound, not an open one: a limit of 1e-320 is as wrong as one of 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub unit: &'static str,
}

impl Range {
    pub const fn new(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range { lo, hi, unit }
    }
    /// Whether `v` is allowed (never for NaN).
    pub fn contains(&self, v: f64) -> bool {
        v >= self.lo && v <= self.hi
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}]", num(self.lo), num(self.hi))?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// A number as errors and docs show it: `25`, `0.05`, `1e6`, `1e300`, `1e-9`, `NaN`.
pub fn num(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Largest magnitude of an acceleration (m/s²): 1.5 g, beyond the grip of any road tyre.
const A_LIMIT: f64 = 15.0;

/// X and Y of anything in a scene (m).
pub const POSITION: Range = Range::new(-1e6, 1e6, "m");
/// A heading ψ (rad); any number of turns up to ±100 rad.
pub const HEADING: Range = Range::new(-100.0, 100.0, "rad");
/// A longitudinal speed (m/s); vehicles do not reverse.
pub const SPEED: Range = Range::new(0.0, 100.0, "m/s");
/// A yaw rate (rad/s), a spinning car included.
pub const YAW_RATE: Range = Range::new(-10.0, 10.0, "rad/s");
/// A longitudinal acceleration (m/s²).
pub const ACCEL: Range = Range::new(-A_LIMIT, A_LIMIT, "m/s²");
/// A braking limit (m/s²): negative.
pub const BRAKING: Range = Range::new(-A_LIMIT, -0.1, "m/s²");
/// A driving (acceleration) limit (m/s²): positive.
pub const DRIVING: Range = Range::new(0.1, A_LIMIT, "m/s²");
/// A length or width of a vehicle or a lane (m).
pub const SIZE: Range = Range::new(0.1, 30.0, "m");
/// A half-extent (m): half a [`SIZE`].
pub const HALF_SIZE: Range = Range::new(0.05, 15.0, "m");
/// A time point or duration within a run (s): at most an hour.
pub const TIME: Range = Range::new(0.0, 3600.0, "s");
/// A line-charge density λ (C/m, Coulomb constant folded in).
pub const CHARGE_DENSITY: Range = Range::new(0.0, 1e3, "C/m");
/// A point charge Q (C).
pub const CHARGE: Range = Range::new(0.0, 1e3, "C");
/// A dimensionless weight of an energy term.
pub const WEIGHT: Range = Range::new(0.0, 1e6, "");
/// A penalty weight ρ (on squared depths, m⁻²).
pub const PENALTY: Range = Range::new(0.0, 1e9, "m⁻²");
/// Largest scenario or road file (bytes).
pub const FILE_MAX_BYTES: u64 = 4 << 20;
/// Most cases a scenario grid may expand to.
pub const GRID_MAX_CASES: usize = 100_000;

/// A field that failed validation: its name (dotted, as in the source: `ego.state[3] (u)`,
/// `horizon`), its value and the rule it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` = {value}: {why}")]
pub struct FieldError {
    pub field: String,
    pub value: String,
    pub why: String,
}

/// What a field must satisfy: a range, or a rule in words (relations between fields).
#[derive(Clone, Debug, PartialEq)]
pub enum Rule {
    Range(Range),
    Text(String),
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rule::Range(r) => write!(f, "in {r}"),
            Rule::Text(t) => f.write_str(t),
        }
    }
}

/// A struct whose fields have ranges.
pub trait Checked {
    /// Name every field with its range or rule, in order (see [`Check`]).
    fn check(&self, c: &mut Check);
}

/// Validate `x`: the first field that breaks its range or rule.
pub fn validate<T: Checked + ?Sized>(x: &T) -> Result<(), FieldError> {
    match checked(x, false).into_iter().next() {
        None => Ok(()),
        Some(e) => Err(e),
    }
}

/// Every field of `x` that breaks its range or rule, in order (a rule that relies on fields
/// checked before it is skipped once one failed, as in [`validate`]): for importers that set
/// one field at a time and refuse only the errors of the field set (the FMU's setters).
pub fn failures<T: Checked + ?Sized>(x: &T) -> Vec<FieldError> {
    checked(x, true)
}

fn checked<T: Checked + ?Sized>(x: &T, all: bool) -> Vec<FieldError> {
    let mut c = Check {
        prefix: String::new(),
        depth: 0,
        outcome: Outcome::Valid { all, errors: vec![] },
    };
    x.check(&mut c);
    match c.outcome {
        Outcome::Valid { errors, .. } => errors,
        Outcome::Rules(_) => unreachable!("a validating check collects no rules"),
    }
}

/// Every field of `x` with its rule, in order (lists show their elements as `[i]`); `x` is
/// only a sample (its values are not checked, but its lists should hold an element of each
/// kind).
pub fn rules<T: Checked + ?Sized>(x: &T) -> Vec<(String, Rule)> {
    let mut c = Check {
        prefix: String::new(),
        depth: 0,
        outcome: Outcome::Rules(vec![]),
    };
    x.check(&mut c);
    match c.outcome {
        Outcome::Rules(r) => r,
        Outcome::Valid { .. } => unreachable!("a documenting check validates nothing"),
    }
}

/// The range of `field` of `x` as [`rules`] names it (`"dt"`, `"charges.d0_road"`), for
/// importers that declare ranges of their own variables (the FMU's min/max).
pub fn range_of<T: Checked + ?Sized>(x: &T, field: &str) -> Option<Range> {
    rules(x).into_iter().find_map(|(f, r)| match r {
        Rule::Range(r) if f == field => Some(r),
        _ => None,
    })
}

#[derive(Debug)]
enum Outcome {
    /// Validating: the failures (the first only unless `all`).
    Valid { all: bool, errors: Vec<FieldError> },
    /// Documenting: every rule once.
    Rules(Vec<(String, Rule)>),
}

/// The visitor a [`Checked::check`] reports its fields to: it validates or documents.
#[derive(Debug)]
pub struct Check {
    prefix: String,
    /// Nesting of lists (for the documented index names).
    depth: usize,
    outcome: Outcome,
}

impl Check {
    fn full(&self, field: &str) -> String {
        if self.prefix.is_empty() {
            field.to_string()
        } else {
            format!("{}.{field}", self.prefix)
        }
    }

    /// `field` = `v` must be in `r`.
    pub fn num(&mut self, field: &str, v: f64, r: Range) {
        self.report(field, r.contains(v), || num(v), || Rule::Range(r));
    }

    /// A count (`horizon`, `substeps`) in `r`.
    pub fn count(&mut self, field: &str, v: usize, r: Range) {
        self.report(field, r.contains(v as f64), || v.to_string(), || Rule::Range(r));
    }

    /// Every element of `v` in `r` (`field[k]`).
    pub fn nums(&mut self, field: &str, v: &[f64], r: Range) {
        if let Outcome::Rules(_) = self.outcome {
            return self.report(&format!("{field}[k]"), true, String::new, || Rule::Range(r));
        }
        if let Some(k) = v.iter().position(|x| !r.contains(*x)) {
            self.num(&format!("{field}[{k}]"), v[k], r);
        }
    }

    /// A rule in words: `ok` says whether `field` (shown as `value`) satisfies `why`
    /// ("must …"). The closures run only when needed.
    pub fn rule(&mut self, field: &str, ok: bool, value: impl FnOnce() -> String, why: impl FnOnce() -> String) {
        self.report(field, ok, value, || Rule::Text(why()));
    }

    fn report(&mut self, field: &str, ok: bool, value: impl FnOnce() -> String, rule: impl FnOnce() -> Rule) {
        if ok && matches!(self.outcome, Outcome::Valid { .. }) {
            return;
        }
        let full = self.full(field);
        match &mut self.outcome {
            Outcome::Valid { all, errors } if *all || errors.is_empty() => {
                let why = match rule() {
                    Rule::Range(r) => format!("must be in {r}"),
                    Rule::Text(t) => t,
                };
                errors.push(FieldError {
                    field: full,
                    value: value(),
                    why,
                });
            }
            Outcome::Valid { .. } => {}
            Outcome::Rules(rows) => {
                let rule = rule();
                if !rows.iter().any(|(f, r)| *f == full && *r == rule) {
                    rows.push((full, rule));
                }
            }
        }
    }

    /// Whether a field already failed (later checks may rely on earlier ones).
    pub fn failed(&self) -> bool {
        matches!(&self.outcome, Outcome::Valid { errors, .. } if !errors.is_empty())
    }

    /// Check the fields of `x` under `prefix` (`mpc` → `mpc.horizon`).
    pub fn within(&mut self, prefix: &str, x: &(impl Checked + ?Sized)) {
        let inner = self.full(prefix);
        let outer = std::mem::replace(&mut self.prefix, inner);
        x.check(self);
        self.prefix = outer;
    }

    /// Check every element of a list under `name[i]` (documented as `name[i]`).
    pub fn each<T: Checked>(&mut self, name: &str, items: &[T]) {
        self.each_with(name, items, |c, label, x| c.within(label, x));
    }

    /// Run `f` on every element of a list with its label `name[i]` (documented as `name[i]`,
    /// `name[j]` within another list).
    pub fn each_with<T>(&mut self, name: &str, items: &[T], mut f: impl FnMut(&mut Check, &str, &T)) {
        self.depth += 1;
        for (i, x) in items.iter().enumerate() {
            if self.failed() {
                break;
            }
            let label = match self.outcome {
                Outcome::Rules(_) => format!("{name}[{}]", ["i", "j", "l"][(self.depth - 1).min(2)]),
                Outcome::Valid { .. } => format!("{name}[{i}]"),
            };
            f(self, &label, x);
        }
        self.depth -= 1;
    }
}

/// Give each listed [`Checked`] type an inherent `pub fn validate(&self)`, so that callers
/// need not import the trait.
macro_rules! validate_method {
    ($($t:ty),* $(,)?) => {$(
        impl $t {
            /// Check every field against its range or rule (`crate::limits`); the error names
            /// the first field that breaks one, with its value.
            pub fn validate(&self) -> Result<(), $crate::limits::FieldError> {
                $crate::limits::validate(self)
            }
        }
    )*};
}
pub(crate) use validate_method;

/// Read a text file of at most [`FILE_MAX_BYTES`] (a directory, a device that never ends or a
/// huge file is an error, not an allocation).
pub fn read_text(path: &Path) -> std::io::Result<String> {
    let f = std::fs::File::open(path)?;
    if f.metadata()?.is_dir() {
        return Err(std::io::Error::other("is a directory, not a file"));
    }
    let mut text = String::new();
    f.take(FILE_MAX_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > FILE_MAX_BYTES {
        return Err(std::io::Error::other(format!(
            "larger than {} MiB: not a scenario or road file",
            FILE_MAX_BYTES >> 20
        )));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Pair {
        a: f64,
        b: [f64; 2],
    }
    impl Checked for Pair {
        fn check(&self, c: &mut Check) {
            c.num("a", self.a, SIZE);
            c.nums("b", &self.b, POSITION);
            c.rule("b", self.b[0] <= self.b[1], || format!("{:?}", self.b), || "must be ordered".into());
        }
    }
    struct Outer(Vec<Pair>);
    impl Checked for Outer {
        fn check(&self, c: &mut Check) {
            c.each("pair", &self.0);
        }
    }

    #[test]
    fn nan_and_huge_numbers_are_outside_every_range() {
        for r in [POSITION, HEADING, SPEED, YAW_RATE, ACCEL, BRAKING, DRIVING, SIZE, TIME, WEIGHT] {
            assert!(!r.contains(f64::NAN) && !r.contains(1e300) && !r.contains(-1e300) && !r.contains(f64::INFINITY));
        }
        assert!(!BRAKING.contains(0.0) && BRAKING.contains(-15.0) && !DRIVING.contains(1e-320));
        assert_eq!(BRAKING.to_string(), "[-15, -0.1] m/s²");
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(1e-9), "1e-9");
        assert_eq!(num(25.0), "25");
        assert_eq!(num(0.05), "0.05");
    }

    #[test]
    fn the_first_failure_names_the_nested_field_and_the_rules_list_every_field_once() {
        let ok = Outer(vec![Pair { a: 1.0, b: [0.0, 1.0] }]);
        assert_eq!(validate(&ok), Ok(()));
        let bad = Outer(vec![
            Pair { a: 1.0, b: [0.0, 1.0] },
            Pair {
                a: 1.0,
                b: [0.0, f64::NAN],
            },
            Pair { a: 0.0, b: [0.0, 0.0] },
        ]);
        let e = validate(&bad).unwrap_err();
        assert_eq!(e.field, "pair[1].b[1]");
        assert_eq!(e.value, "NaN");
        assert_eq!(e.to_string(), "`pair[1].b[1]` = NaN: must be in [-1e6, 1e6] m");
        assert_eq!(range_of(&bad, "pair[i].a"), Some(SIZE));
        assert_eq!(range_of(&bad, "pair[i].b"), None);
        let rows: Vec<String> = rules(&bad).iter().map(|(f, r)| format!("{f}: {r}")).collect();
        assert_eq!(
            rows,
            [
                "pair[i].a: in [0.1, 30] m",
                "pair[i].b[k]: in [-1e6, 1e6] m",
                "pair[i].b: must be ordered"
            ]
        );
    }

    #[test]
    fn read_text_refuses_directories_and_endless_files() {
        let e = read_text(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap_err();
        assert!(e.to_string().contains("directory"), "{e}");
        if Path::new("/dev/zero").exists() {
            let e = read_text(Path::new("/dev/zero")).unwrap_err();
            assert!(e.to_string().contains("MiB"), "{e}");
        }
    }
}
