//! Monte Carlo cases (`ecam campaign --sample N --seed S`): N cases per scenario drawn
//! uniformly from the ranges of the scenario file's `[sample]` table (Table 1's, as read in
//! docs/scenarios.md), one random stream per (seed, scenario, case index), so that case i is
//! the same whichever worker runs it, and whatever the number of workers.
//!
//! ```toml
//! [sample]
//! [[sample.axis]]               # like a [[grid.axis]], with a range instead of values
//! field = "ego.state.3"
//! also = ["obstacle.0.state.3"]
//! unit = "mph"
//! range = [45.0, 80.0]
//! [[sample.arc]]                # an obstacle placed on a circular lane (a left curve)
//! obstacle = 0
//! centre = [0.0, 43.6]          # the curve's centre
//! radius = 41.8                 # of the lane's centre line
//! heading = 0.0                 # the lane's heading where the arc starts (rad)
//! s = [15.0, 24.0]              # drawn: arc length from the arc's start (m)
//! lateral = [-1.0, 1.0]         # drawn: offset left of the lane's centre (m)
//! ```
//!
//! Cases are made one at a time ([`crate::sampled::SampledJobs::job`]): a million of them are never all in
//! memory.

use crate::error::StudyError;
use crate::paper::SCENARIOS;
use ecam_core::limits::num;
use ecam_core::rng::{fnv1a, Rng, FNV_OFFSET};
use ecam_core::scenario::{Axis, Case, Grid, ScenarioError, Template};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A `[[sample.axis]]`: a grid axis whose value is drawn from `range` (in the axis' unit).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeAxis {
    field: String,
    #[serde(default)]
    also: Vec<String>,
    #[serde(default)]
    offset: Vec<f64>,
    #[serde(default)]
    factor: Vec<f64>,
    #[serde(default)]
    unit: Option<String>,
    range: [f64; 2],
}

/// A `[[sample.arc]]`: obstacle `obstacle` on a left curve about `centre`, `s` m along its lane
/// (centre-line radius `radius`, heading `heading` where the arc starts), `lateral` m left of
/// the lane's centre, heading along the lane.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Arc {
    obstacle: usize,
    centre: [f64; 2],
    radius: f64,
    #[serde(default)]
    heading: f64,
    s: [f64; 2],
    lateral: [f64; 2],
}

impl Arc {
    /// The obstacle's (X, Y, ψ) at arc length `s` and lateral offset `d`.
    fn pose(&self, s: f64, d: f64) -> [f64; 3] {
        let psi = self.heading + s / self.radius;
        let r = self.radius - d;
        [self.centre[0] + r * psi.sin(), self.centre[1] - r * psi.cos(), psi]
    }
}

/// A scenario file's `[sample]` table.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleTable {
    #[serde(default)]
    axis: Vec<RangeAxis>,
    #[serde(default)]
    arc: Vec<Arc>,
}

/// One scenario's ranges, ready to draw from.
#[derive(Clone, Debug)]
pub struct ScenarioSampler {
    /// The scenario's id in the study.
    pub scenario: u32,
    /// The key of its random streams (the id, except for one's own files: [`stream_key`]).
    key: u32,
    template: Template,
    /// The linear axes as a zip grid of their two ends, in SI (for the units and the paths).
    ends: Grid,
    arcs: Vec<Arc>,
}

fn invalid(path: &Template, field: String, value: String, why: impl Into<String>) -> StudyError {
    StudyError::Scenario(ScenarioError::Invalid {
        path: path.path.display().to_string(),
        field,
        value,
        why: why.into(),
    })
}

/// A range [lo, hi] of finite numbers with lo ≤ hi.
fn check_range(t: &Template, field: String, r: [f64; 2]) -> Result<(), StudyError> {
    if r.iter().all(|v| v.is_finite()) && r[0] <= r[1] {
        Ok(())
    } else {
        Err(invalid(
            t,
            field,
            format!("[{}, {}]", num(r[0]), num(r[1])),
            "must be [lo, hi], finite, with lo <= hi",
        ))
    }
}

impl ScenarioSampler {
    /// The same sampler drawing as the file's replay (`ecam run FILE --sample-case`) does: its
    /// streams keyed by the file's place ([`stream_key`]), not by the scenario id.
    pub fn keyed_by_file(mut self, path: &Path) -> ScenarioSampler {
        self.key = stream_key(path);
        self
    }

    /// The sampler of the file at `path`, scenario `id` (its random streams' key).
    pub fn of_file(path: &Path, id: u32, overrides: &[(String, f64)]) -> Result<ScenarioSampler, StudyError> {
        let template = Template::load(path, overrides)?;
        let Some(raw) = template.sample.clone() else {
            return Err(invalid(
                &template,
                "sample".into(),
                "(none)".into(),
                "the file has no [sample] table of ranges to draw from",
            ));
        };
        let table: SampleTable = raw.try_into().map_err(|e: toml::de::Error| {
            StudyError::Scenario(ScenarioError::Parse {
                path: template.path.display().to_string(),
                msg: format!("in [sample]: {e}"),
            })
        })?;
        if table.axis.is_empty() && table.arc.is_empty() {
            return Err(invalid(
                &template,
                "sample".into(),
                "{}".into(),
                "needs at least one [[sample.axis]] or [[sample.arc]]",
            ));
        }
        for (i, a) in table.axis.iter().enumerate() {
            check_range(&template, format!("sample.axis[{i}].range"), a.range)?;
        }
        for (i, a) in table.arc.iter().enumerate() {
            check_range(&template, format!("sample.arc[{i}].s"), a.s)?;
            check_range(&template, format!("sample.arc[{i}].lateral"), a.lateral)?;
            let n = template.base.obstacles.len();
            let fine = a.obstacle < n && a.radius.is_finite() && a.radius > a.lateral[1].max(0.0) && a.radius <= 1e6;
            if !fine {
                return Err(invalid(
                    &template,
                    format!("sample.arc[{i}]"),
                    format!("obstacle {}, radius {}", a.obstacle, num(a.radius)),
                    format!("needs one of the file's {n} obstacles and a radius larger than the lateral offsets (at most 1e6 m)"),
                ));
            }
            if !(a.centre.iter().chain([&a.heading]).all(|v| v.is_finite())) {
                return Err(invalid(
                    &template,
                    format!("sample.arc[{i}]"),
                    format!("{:?}", a.centre),
                    "centre and heading must be finite",
                ));
            }
        }
        let ends = Grid {
            axis: table
                .axis
                .iter()
                .map(|a| Axis {
                    field: a.field.clone(),
                    also: a.also.clone(),
                    offset: a.offset.clone(),
                    factor: a.factor.clone(),
                    values: a.range.to_vec(),
                    unit: a.unit.clone(),
                })
                .collect(),
            mode: Some("zip".into()),
        };
        let s = ScenarioSampler {
            scenario: id,
            key: id,
            template,
            ends,
            arcs: table.arc,
        };
        // the axes' fields, units and paths once, and the cases at both ends of every range
        let ends = s.ends.expand();
        let mut check = s.ends.clone();
        for a in &s.arcs {
            let (lo, hi) = (a.pose(a.s[0], a.lateral[0]), a.pose(a.s[1], a.lateral[1]));
            check.axis.extend(arc_axes(a.obstacle, lo).into_iter().zip(hi).map(|(x, h)| Axis {
                values: vec![x.values[0], h],
                ..x
            }));
        }
        check
            .validate()
            .map_err(|e| invalid(&s.template, format!("sample.{}", e.field), e.value, e.why))?;
        for (end, which) in [(0, "low"), (1, "high")] {
            let poses: Vec<[f64; 3]> = s.arcs.iter().map(|a| a.pose(a.s[end], a.lateral[end])).collect();
            s.make(0, &ends[end], &poses, vec![]).map_err(|e| {
                StudyError::invalid(
                    format!("{} [sample] (every range at its {which} end)", s.template.path.display()),
                    e.to_string(),
                )
            })?;
        }
        Ok(s)
    }

    /// Refuse a `--set` on a field the sample draws (a linear axis's, or an arc's obstacle
    /// pose): every sampled case would overwrite it.
    pub fn check_overrides(&self) -> Result<(), StudyError> {
        let mut drawn = self.ends.clone();
        for a in &self.arcs {
            drawn.axis.extend(arc_axes(a.obstacle, [0.0; 3]));
        }
        match drawn.overridden(&self.template.overrides) {
            None => Ok(()),
            Some(o) => {
                let why = format!(
                    "the file's [sample] draws `{}` in every case, so the --set would change nothing (drop it, or the range)",
                    o.0
                );
                Err(ScenarioError::set(o, self.template.path.display().to_string(), why).into())
            }
        }
    }

    /// The one-case grid of drawn linear values `combo` (SI, before offsets and factors) and arc
    /// poses `arcs`.
    fn grid_of(&self, combo: &[(String, f64)], arcs: &[[f64; 3]]) -> Grid {
        let mut axis: Vec<Axis> = self
            .ends
            .axis
            .iter()
            .zip(combo)
            .map(|(a, (_, v))| Axis {
                values: vec![*v],
                unit: None,
                ..a.clone()
            })
            .collect();
        for (a, pose) in self.arcs.iter().zip(arcs) {
            axis.extend(arc_axes(a.obstacle, *pose));
        }
        Grid {
            axis,
            mode: Some("zip".into()),
        }
    }

    /// Case `index` of the sample of seed `seed`: every linear axis, then every arc's s and
    /// lateral offset, drawn in that order from the case's own stream.
    pub fn case(&self, seed: u64, index: usize) -> Result<Case, StudyError> {
        let mut rng = Rng::new(stream(seed, self.key, index));
        let [lo, hi] = self
            .ends
            .expand()
            .try_into()
            .map_err(|_| StudyError::invalid("[sample]", "ranges need two ends"))?;
        let combo: Vec<(String, f64)> = lo.iter().zip(&hi).map(|((f, a), (_, b))| (f.clone(), rng.range(*a, *b))).collect();
        let mut params = combo.clone();
        let mut poses = vec![];
        for a in &self.arcs {
            let (s, d) = (rng.range(a.s[0], a.s[1]), rng.range(a.lateral[0], a.lateral[1]));
            params.push((format!("obstacle.{}.arc_s", a.obstacle), s));
            params.push((format!("obstacle.{}.arc_lateral", a.obstacle), d));
            poses.push(a.pose(s, d));
        }
        self.make(index, &combo, &poses, params)
    }

    /// The case of linear values `combo` and arc poses `poses`.
    fn make(&self, index: usize, combo: &[(String, f64)], poses: &[[f64; 3]], params: Vec<(String, f64)>) -> Result<Case, StudyError> {
        let grid = self.grid_of(combo, poses);
        let values = grid.expand().remove(0);
        Ok(self.template.case(Some(index), params, |t| grid.apply(&values, t))?)
    }
}

/// Case `index` of the sample of seed `seed` of the scenario file at `path` (`ecam run FILE
/// --sample-case I --seed S`, the replay of a sampled run): a file of the paper's scenarios
/// (`SCENARIOS`, by its folder and name) draws from its scenario's streams, any other file
/// from its own ([`stream_key`]). `overrides` as the campaign's `--set`.
pub fn sampled_case(path: &Path, seed: u64, index: usize, overrides: &[(String, f64)]) -> Result<Case, StudyError> {
    let s = ScenarioSampler::of_file(path, stream_key(path), overrides)?;
    s.check_overrides()?;
    s.case(seed, index)
}

/// Check the `[sample]` table of the scenario file at `path`, if it has one, as a sampled run
/// would (`overrides` as `--set`), so that a misspelt or impossible range is named on any run of
/// the file, not only on the first `--sample` study of it.
pub fn check_sample_table(path: &Path, overrides: &[(String, f64)]) -> Result<(), StudyError> {
    if Template::load(path, overrides)?.sample.is_none() {
        return Ok(());
    }
    ScenarioSampler::of_file(path, stream_key(path), overrides).map(|_| ())
}

/// The key of a scenario file's random streams: the paper's scenario id for a file of
/// `SCENARIOS`, for any other file a hash of the same "folder/name" tail above the paper's
/// ids (so that two files of one study draw apart, and a file draws alike wherever it is run
/// from).
pub(crate) fn stream_key(path: &Path) -> u32 {
    let tail: PathBuf = path.iter().rev().take(2).collect::<Vec<_>>().into_iter().rev().collect();
    match SCENARIOS.iter().find(|(_, rel)| Path::new(rel) == tail) {
        Some((id, _)) => *id,
        None => {
            // FNV-1a of the tail, into [256, 2^23): `stream` shifts the key by 40 bits
            let h = fnv1a(FNV_OFFSET, tail.to_string_lossy().as_bytes());
            256 + (h % ((1 << 23) - 256)) as u32
        }
    }
}

/// The three axes that put obstacle `k` at `pose`.
fn arc_axes(k: usize, pose: [f64; 3]) -> Vec<Axis> {
    (0..3)
        .map(|j| Axis {
            field: format!("obstacle.{k}.state.{j}"),
            also: vec![],
            offset: vec![],
            factor: vec![],
            values: vec![pose[j]],
            unit: None,
        })
        .collect()
}

/// The seed of case `index` of scenario `scenario`'s sample: distinct for every case of a
/// campaign (index < 2⁴⁰), and decorrelated from its neighbours by the generator's SplitMix64.
fn stream(seed: u64, scenario: u32, index: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((scenario as u64) << 40) ^ index as u64
}
