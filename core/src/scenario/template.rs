//! A scenario file read once, to make any number of its cases at chosen field values: the
//! cases of its `[grid]` ([`super::load_with`]), or cases drawn from the ranges of its
//! `[sample]` table (ecam-study's Monte Carlo, `ecam campaign --sample N`; core keeps that
//! table as written and does not read it).

use super::{paths, road_path, Case, ScenarioError, ScenarioFile};
use crate::limits::{self, FieldError};
use crate::scene::Road;
use std::path::{Path, PathBuf};

/// The file's table (overrides applied, `[grid]` and `[sample]` taken out), its road, and the
/// two tables taken out.
#[derive(Clone, Debug)]
pub struct Template {
    pub path: PathBuf,
    table: toml::Table,
    pub road: Road,
    /// The `[grid]` table as written (None: a one-case file).
    pub grid: Option<toml::Value>,
    /// The `[sample]` table as written (the ranges a sampled study draws from).
    pub sample: Option<toml::Value>,
    /// The base file (without its grid), checked.
    pub base: ScenarioFile,
    /// The overrides applied (`--set`), kept for the cases' replay.
    pub overrides: Vec<(String, f64)>,
}

impl Template {
    /// The file `table` at `path`, with numeric overrides (`--set`) applied first.
    pub fn new(mut table: toml::Table, path: &Path, overrides: &[(String, f64)]) -> Result<Template, ScenarioError> {
        let ps = path.display().to_string();
        for o in overrides {
            paths::set_or_insert(&mut table, &o.0, o.1).map_err(|why| ScenarioError::set(o, ps.clone(), why))?;
        }
        let grid = table.remove("grid");
        let sample = table.remove("sample");
        // the base file on its own first (unknown fields with their names)
        let base: ScenarioFile = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse {
                path: ps.clone(),
                msg: e.to_string(),
            })?;
        let road_path = road_path(path, &base.road).map_err(|why| ScenarioError::Invalid {
            path: ps.clone(),
            field: "road".into(),
            value: format!("{:?}", base.road),
            why,
        })?;
        let road = Road::from_file(&road_path).map_err(|source| ScenarioError::Road {
            path: ps,
            road: base.road.clone(),
            source: Box::new(source),
        })?;
        Ok(Template {
            path: path.to_path_buf(),
            table,
            road,
            grid,
            sample,
            base,
            overrides: overrides.to_vec(),
        })
    }

    /// Read the file at `path` (see [`Template::new`]).
    pub fn load(path: &Path, overrides: &[(String, f64)]) -> Result<Template, ScenarioError> {
        let ps = path.display().to_string();
        let text = limits::read_text(path).map_err(|source| ScenarioError::Io { path: ps.clone(), source })?;
        let table: toml::Table = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            path: ps,
            msg: e.to_string(),
        })?;
        Template::new(table, path, overrides)
    }

    /// The case whose table `edit` makes from the file's (checked as a file is), numbered
    /// `index` with its `params`.
    pub fn case(
        &self,
        index: Option<usize>,
        params: Vec<(String, f64)>,
        edit: impl FnOnce(&mut toml::Table) -> Result<(), FieldError>,
    ) -> Result<Case, ScenarioError> {
        let ps = self.path.display().to_string();
        let mut t = self.table.clone();
        edit(&mut t).map_err(|e| ScenarioError::invalid(&ps, e))?;
        let file: ScenarioFile = toml::Value::Table(t)
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse {
                path: ps.clone(),
                msg: e.to_string(),
            })?;
        file.validate().map_err(|e| ScenarioError::invalid(&ps, e))?;
        Ok(Case {
            name: match index {
                Some(i) => format!("{} #{i}", file.name),
                None => file.name.clone(),
            },
            source: self.path.clone(),
            grid_index: index,
            params,
            file,
            road: self.road.clone(),
            profile: None,
            overrides: self.overrides.clone(),
        })
    }
}
