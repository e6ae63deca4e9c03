//! Dotted paths into a scenario file (`ego.state.3`, `obstacle.0.state.1`, `mpc.horizon`):
//! the grid axes that make many cases of one file, and the `--set FIELD=VALUE` overrides.

use super::MPH;
use crate::limits::{self, Check, Checked, Range};
use serde::{Deserialize, Serialize};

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

impl Axis {
    /// Every path this axis sets: `field`, then `also`.
    fn paths(&self) -> impl Iterator<Item = &String> {
        std::iter::once(&self.field).chain(&self.also)
    }
    /// The SI factor of `unit` (None: unknown unit).
    fn unit_factor(&self) -> Option<f64> {
        match self.unit.as_deref() {
            None | Some("si") => Some(1.0),
            Some("mph") => Some(MPH),
            Some("deg") => Some(std::f64::consts::PI / 180.0),
            Some(_) => None,
        }
    }
}

impl Grid {
    /// The first of `overrides` (`--set`) whose field an axis sets in every case, where the
    /// override would have no effect.
    pub fn overridden<'a>(&self, overrides: &'a [(String, f64)]) -> Option<&'a (String, f64)> {
        overrides
            .iter()
            .find(|(field, _)| self.axis.iter().any(|a| a.paths().any(|p| p == field)))
    }
    fn zip(&self) -> bool {
        self.mode.as_deref() == Some("zip")
    }
    /// How many cases the grid makes (saturating).
    pub fn n_cases(&self) -> usize {
        let lens = self.axis.iter().map(|a| a.values.len());
        if self.zip() {
            lens.min().unwrap_or(0)
        } else {
            lens.fold(1usize, usize::saturating_mul)
        }
    }

    /// Every case of the grid: the (path, value in SI, before offsets and factors) of each axis.
    /// The grid must be valid.
    pub fn expand(&self) -> Vec<Vec<(String, f64)>> {
        let axes: Vec<(String, Vec<f64>)> = self
            .axis
            .iter()
            .map(|a| {
                let f = a.unit_factor().unwrap_or(1.0);
                (a.field.clone(), a.values.iter().map(|v| v * f).collect())
            })
            .collect();
        if self.zip() {
            let n = self.n_cases();
            return (0..n).map(|i| axes.iter().map(|(f, v)| (f.clone(), v[i])).collect()).collect();
        }
        let mut out: Vec<Vec<(String, f64)>> = vec![vec![]];
        for (f, vals) in &axes {
            out = out
                .iter()
                .flat_map(|c| {
                    vals.iter().map(move |v| {
                        let mut c2 = c.clone();
                        c2.push((f.clone(), *v));
                        c2
                    })
                })
                .collect();
        }
        out
    }

    /// Apply case `combo` (from [`Grid::expand`]) to the file's table: every path of every
    /// axis, with its offset and factor.
    pub fn apply(&self, combo: &[(String, f64)], t: &mut toml::Table) -> Result<(), limits::FieldError> {
        for (a, (_, v)) in self.axis.iter().zip(combo) {
            for (pi, path) in a.paths().enumerate() {
                let val = v * a.factor.get(pi).copied().unwrap_or(1.0) + a.offset.get(pi).copied().unwrap_or(0.0);
                set_path(t, path, val).map_err(|why| limits::FieldError {
                    field: format!("grid.axis[field = {path:?}]"),
                    value: limits::num(val),
                    why,
                })?;
            }
        }
        Ok(())
    }
}

impl Checked for Axis {
    fn check(&self, c: &mut Check) {
        c.rule(
            "field",
            !self.field.trim().is_empty(),
            || format!("{:?}", self.field),
            || "must name a field (a dotted path such as \"ego.state.3\")".into(),
        );
        let paths: Vec<&String> = self.paths().collect();
        let dup = paths.iter().enumerate().find(|(i, p)| paths[..*i].contains(p)).map(|(_, p)| *p);
        c.rule(
            "also",
            dup.is_none(),
            || format!("{:?}", dup.cloned().unwrap_or_default()),
            || "must list paths distinct from `field` and from each other".into(),
        );
        c.rule(
            "unit",
            self.unit_factor().is_some(),
            || format!("{:?}", self.unit.as_deref().unwrap_or("")),
            || "must be \"mph\", \"deg\" or \"si\"".into(),
        );
        c.rule(
            "values",
            !self.values.is_empty(),
            || "[]".into(),
            || "needs at least one value".into(),
        );
        let n = paths.len();
        c.rule(
            "offset/factor",
            self.offset.len() <= n && self.factor.len() <= n,
            || format!("{} / {} entries", self.offset.len(), self.factor.len()),
            || "at most one entry per path (`field`, then `also`)".into(),
        );
        c.nums("offset", &self.offset, Range::new(-1e6, 1e6, ""));
        c.nums("factor", &self.factor, Range::new(-1e3, 1e3, ""));
    }
}

impl Checked for Grid {
    fn check(&self, c: &mut Check) {
        c.rule(
            "mode",
            matches!(self.mode.as_deref(), None | Some("product") | Some("zip")),
            || format!("{:?}", self.mode.as_deref().unwrap_or("")),
            || "must be \"product\" or \"zip\"".into(),
        );
        c.each("axis", &self.axis);
        let paths: Vec<&String> = self.axis.iter().flat_map(|a| a.paths()).collect();
        let dup = paths.iter().enumerate().find(|(i, p)| paths[..*i].contains(p)).map(|(_, p)| *p);
        c.rule(
            "axis",
            dup.is_none(),
            || format!("{:?} set by two axes", dup.cloned().unwrap_or_default()),
            || "every path must be set by one axis only".into(),
        );
        let n = self.axis.first().map_or(0, |a| a.values.len());
        let uneven = self.zip() && self.axis.iter().any(|a| a.values.len() != n);
        c.rule(
            "axis",
            !uneven,
            || {
                let lens: Vec<usize> = self.axis.iter().map(|a| a.values.len()).collect();
                format!("{lens:?} values")
            },
            || "zip mode needs the same number of values on every axis".into(),
        );
        c.rule(
            "axis",
            self.n_cases() <= limits::GRID_MAX_CASES,
            || format!("{} cases", self.n_cases()),
            || format!("the grid must make at most {} cases", limits::GRID_MAX_CASES),
        );
    }
}

limits::validate_method!(Grid);

/// A number as a TOML value at `key`, replacing `was` (the file's value there, if any): a
/// switch (`mpc.multi_start`) takes 0 or 1; a count (`mpc.horizon = 40`) must be an integer
/// exactly (not 2.5, nor 1e300 saturated to 2⁶³ − 1); a number that replaces an integer stays
/// one when it is one (`ego.state = [0, 5, 0, 20]`); anything else is a float.
fn toml_number(key: &str, v: f64, was: Option<&toml::Value>) -> Result<toml::Value, String> {
    const EXACT: f64 = 9_007_199_254_740_992.0; // 2^53
    if let Some(toml::Value::String(_)) = was {
        return Err(format!("`{key}` is text, not a number: set it in the file"));
    }
    let exact = v.fract() == 0.0 && v.abs() <= EXACT;
    let was_integer = matches!(was, Some(toml::Value::Integer(_)));
    if SWITCH_FIELDS.contains(&key) || matches!(was, Some(toml::Value::Boolean(_))) {
        return match v {
            0.0 => Ok(toml::Value::Boolean(false)),
            1.0 => Ok(toml::Value::Boolean(true)),
            _ => Err(format!("{} is not 0 or 1 (`{key}` is a switch: 0 off, 1 on)", limits::num(v))),
        };
    }
    if INTEGER_FIELDS.contains(&key) && !exact {
        Err(format!("{} is not an integer (`{key}` is a count)", limits::num(v)))
    } else if exact && (was_integer || INTEGER_FIELDS.contains(&key)) {
        Ok(toml::Value::Integer(v as i64))
    } else {
        Ok(toml::Value::Float(v))
    }
}

/// The fields of the file format that are text, and the flag that sets each where there is one.
const TEXT_FIELDS: [(&str, &str); 6] = [
    ("model", "--model"),
    ("protection", "--protection"),
    ("mpc.qp", "--qp"),
    ("name", ""),
    ("description", ""),
    ("road", ""),
];

/// Fields that are counts in the file format (an override `mpc.horizon=40` must stay one).
const INTEGER_FIELDS: [&str; 3] = ["horizon", "max_iter", "substeps"];

/// Switches of the file format (`[mpc]`, `[mpc.mitigation]`, `[sim]`), set by `--set` as 0
/// or 1 (`--set sim.hold_includes_road=1`) also where the file leaves them at their defaults.
pub(crate) const SWITCH_FIELDS: [&str; 7] = [
    "freeze_after_contact",
    "multi_start",
    "dynamics_curvature",
    "enabled",
    "escape",
    "slowest_contact",
    "hold_includes_road",
];

/// `FIELD=VALUE` with a finite numeric value (the `--set` flag).
pub fn parse_override(s: &str) -> Result<(String, f64), String> {
    let (k, v) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected FIELD=VALUE"))?;
    let v: f64 = v.trim().parse().map_err(|_| format!("{s:?}: the value must be a number"))?;
    if k.trim().is_empty() || !v.is_finite() {
        return Err(format!("{s:?}: needs a field name and a finite value"));
    }
    Ok((k.trim().to_string(), v))
}

/// Like [`set_path`], but creates missing tables on the way and a missing last key (for
/// overrides of fields that have defaults, such as `mpc.penalty_weight`).
pub fn set_or_insert(t: &mut toml::Table, path: &str, v: f64) -> Result<(), String> {
    if let Some((_, flag)) = TEXT_FIELDS.iter().find(|(f, _)| *f == path) {
        let how = if flag.is_empty() {
            "set it in the file".to_string()
        } else {
            format!("give it with {flag}")
        };
        return Err(format!("`{path}` is text, not a number: {how}"));
    }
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
    let value = toml_number(last, v, cur.get(last))?;
    cur.insert(last.to_string(), value);
    Ok(())
}

/// Set a dotted path (`ego.state.3`, `obstacle.1.state.0`, `mpc.horizon`) to a number.
pub fn set_path(t: &mut toml::Table, path: &str, v: f64) -> Result<(), String> {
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
    *cur = toml_number(parts[parts.len() - 1], v, Some(cur))?;
    Ok(())
}
