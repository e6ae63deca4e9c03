//! Parameter profiles: the values the paper does not state (the vehicles' size, the ego's
//! input limits), set on every case of a study. `networks/profiles/<name>.toml`; the `paper`
//! profile is fitted to the paper's published case outcomes (`ecam profile fit`,
//! docs/scenarios.md).

use super::{Case, ScenarioError};
use crate::limits::read_text;
use crate::model::Unicycle;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A profile: one footprint for the ego and every obstacle, and the unicycle's input limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Length and width (m) of the ego and of every obstacle.
    pub length: f64,
    pub width: f64,
    /// The unicycle's yaw-rate and acceleration limits.
    pub unicycle: Unicycle,
}

impl Profile {
    /// The profile file of `name` in the networks folder.
    pub fn path(networks: &Path, name: &str) -> PathBuf {
        networks.join("profiles").join(format!("{name}.toml"))
    }

    /// The profile `name` of the networks folder, read and checked; a name without a file is
    /// an error listing the profiles there.
    pub fn named(networks: &Path, name: &str) -> Result<Profile, ScenarioError> {
        let path = Profile::path(networks, name);
        if !path.exists() {
            let mut known: Vec<String> = std::fs::read_dir(networks.join("profiles"))
                .into_iter()
                .flatten()
                .flatten()
                .filter_map(|e| e.file_name().to_str()?.strip_suffix(".toml").map(str::to_string))
                .collect();
            known.sort();
            return Err(ScenarioError::NoProfile {
                name: name.into(),
                path: path.display().to_string(),
                known: if known.is_empty() { "none".into() } else { known.join(", ") },
            });
        }
        let p = Profile::load(&path)?;
        if p.name != name {
            // the replay commands name the profile, so the file and the name must agree
            return Err(ScenarioError::Invalid {
                path: path.display().to_string(),
                field: "name".into(),
                value: format!("{:?}", p.name),
                why: format!("must be the file's name, {name:?}"),
            });
        }
        Ok(p)
    }

    /// Whether a profile sets the scenario field `path` (the vehicles' size, the unicycle's
    /// limits).
    fn sets(path: &str) -> bool {
        let p: Vec<&str> = path.split('.').collect();
        match p.as_slice() {
            ["ego", "length" | "width"] | ["unicycle", ..] => true,
            ["obstacle", k, "length" | "width"] => k.parse::<usize>().is_ok(),
            _ => false,
        }
    }
    /// Read and check a profile file.
    pub fn load(path: &Path) -> Result<Profile, ScenarioError> {
        let ps = path.display().to_string();
        let text = read_text(path).map_err(|source| ScenarioError::Io { path: ps.clone(), source })?;
        let p: Profile = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            path: ps.clone(),
            msg: e.to_string(),
        })?;
        let mut probe = crate::scene::EgoBody::default();
        (probe.length, probe.width) = (p.length, p.width);
        let invalid = |e: crate::limits::FieldError| ScenarioError::Invalid {
            path: ps.clone(),
            field: e.field,
            value: e.value,
            why: e.why,
        };
        probe.validate().map_err(invalid)?;
        p.unicycle.validate().map_err(invalid)?;
        Ok(p)
    }

    /// Set the profile's values on a case.
    /// The case is checked again, as its file was: a footprint that leaves the file's driver
    /// seat outside it is refused, naming the file, the profile and the field, and so is a
    /// `--set` of a field the profile sets.
    pub fn apply(&self, case: &mut Case) -> Result<(), ScenarioError> {
        if let Some(o) = case.overrides.iter().find(|(f, _)| Profile::sets(f)) {
            let why = format!(
                "--profile {} sets `{}` on every case, so the --set would change nothing (drop one of them)",
                self.name, o.0
            );
            return Err(ScenarioError::set(o, case.source.display().to_string(), why));
        }
        let f = &mut case.file;
        (f.ego.length, f.ego.width) = (self.length, self.width);
        for o in f.obstacles.iter_mut() {
            (o.length, o.width) = (self.length, self.width);
        }
        f.unicycle = self.unicycle.clone();
        case.profile = Some(self.name.clone());
        let with = format!("{} with --profile {}", case.source.display(), self.name);
        f.validate().map_err(|e| ScenarioError::invalid(&with, e))
    }
}
