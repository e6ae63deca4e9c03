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
//! Cases are made one at a time ([`SampledJobs::job`]): a million of them are never all in
//! memory.

use crate::error::StudyError;
use crate::plan::{Job, Plan, Sampling, SCENARIOS};
use ecam_core::limits::num;
use ecam_core::model::ModelKind;
use ecam_core::rng::{fnv1a, Rng, FNV_OFFSET};
use ecam_core::scenario::{Axis, Case, Grid, Protection, ScenarioError, Template};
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
    /// The sampler of scenario `id`'s file (with the plan's `--set` overrides); the error names
    /// the file and the `[sample]` field that is wrong.
    pub fn load(plan: &Plan, id: u32) -> Result<ScenarioSampler, StudyError> {
        let path = plan.scenario_file(id)?;
        let mut s = ScenarioSampler::of_file(&path, id, &plan.overrides)?;
        if !plan.is_paper() {
            // one's own files draw as their replay (`ecam run FILE --sample-case`) does
            s.key = stream_key(&path);
        }
        Ok(s)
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
    ScenarioSampler::of_file(path, stream_key(path), overrides)?.case(seed, index)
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
fn stream_key(path: &Path) -> u32 {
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

/// The runs of a sampled plan, model × protection × scenario × case index (the plan's order),
/// each made when asked for.
#[derive(Clone, Debug)]
pub struct SampledJobs {
    pub sampling: Sampling,
    configs: Vec<(ModelKind, Protection)>,
    scenarios: Vec<ScenarioSampler>,
    /// The plan, for the settings set on every case (profile, QP backend, charge).
    plan: Plan,
}

impl SampledJobs {
    /// The sampled runs of `plan` (which must have `sample`).
    pub fn new(plan: &Plan) -> Result<SampledJobs, StudyError> {
        plan.validate()?;
        let sampling = plan
            .sample
            .ok_or_else(|| StudyError::invalid("--sample", "the plan samples no cases"))?;
        sampling.check()?;
        let scenarios = plan
            .scenarios
            .iter()
            .map(|&id| ScenarioSampler::load(plan, id))
            .collect::<Result<_, _>>()?;
        let configs = plan
            .models
            .iter()
            .flat_map(|&m| plan.protections.iter().map(move |&p| (m, p)))
            .collect();
        Ok(SampledJobs {
            sampling,
            configs,
            scenarios,
            plan: plan.clone(),
        })
    }

    /// How many runs.
    pub fn len(&self) -> usize {
        self.configs.len() * self.scenarios.len() * self.sampling.n
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Run `i` (0 ≤ i < [`SampledJobs::len`]).
    pub fn job(&self, i: usize) -> Result<Job, StudyError> {
        let n = self.sampling.n;
        let per_config = self.scenarios.len() * n;
        let (m, p) = *self
            .configs
            .get(i / per_config.max(1))
            .ok_or_else(|| StudyError::invalid(format!("job {i}"), format!("the plan has {} runs", self.len())))?;
        let s = &self.scenarios[(i % per_config) / n];
        let mut case = s.case(self.sampling.seed, i % n)?;
        self.plan.set_profile_and_qp(&mut case)?;
        let case = self.plan.with_config(case, m, p);
        Ok(Job::new(s.scenario, case, Some(self.sampling.seed), self.plan.cooperative))
    }

    /// Which run (its `i` for [`SampledJobs::job`]) is case `index` of `scenario`'s sample with
    /// `model` and `protection` (as a record names them), without drawing it; None when the
    /// plan has no such run.
    pub fn position(&self, model: &str, protection: &str, scenario: u32, index: usize) -> Option<usize> {
        let n = self.sampling.n;
        let config = self
            .configs
            .iter()
            .position(|(m, p)| m.to_string() == model && p.to_string() == protection)?;
        let s = self.scenarios.iter().position(|s| s.scenario == scenario)?;
        (index < n).then(|| (config * self.scenarios.len() + s) * n + index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(scenarios: Vec<u32>, n: usize, seed: u64) -> Plan {
        Plan {
            networks: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks"),
            scenarios,
            sample: Some(Sampling { n, seed }),
            ..Plan::default()
        }
    }

    /// Every shipped scenario has ranges; draws stay within them (the grid's extremes), repeat
    /// for a seed, differ between seeds, and scenario 7's arc puts the obstacle on its lane.
    #[test]
    fn draws_are_within_the_ranges_and_repeat_per_seed() {
        let all = plan((1..=8).collect(), 50, 7);
        let jobs = SampledJobs::new(&all).expect("every scenario has a [sample] table");
        assert_eq!(jobs.len(), 4 * 8 * 50);
        let grid = all.cases().expect("grid");
        for s in &jobs.scenarios {
            let cases: Vec<Case> = grid.iter().filter(|(id, _)| *id == s.scenario).map(|(_, c)| c.clone()).collect();
            for i in 0..50 {
                let c = s.case(7, i).expect("case");
                assert_eq!(c.grid_index, Some(i));
                // every drawn state lies within the grid's extremes for that state
                for (k, v) in [c.file.ego.state.to_vec(), c.file.obstacles.iter().flat_map(|o| o.state).collect()]
                    .concat()
                    .iter()
                    .enumerate()
                {
                    let of = |g: &Case| [g.file.ego.state.to_vec(), g.file.obstacles.iter().flat_map(|o| o.state).collect()].concat()[k];
                    let lo = cases.iter().map(of).fold(f64::INFINITY, f64::min);
                    let hi = cases.iter().map(of).fold(f64::NEG_INFINITY, f64::max);
                    assert!(
                        *v >= lo - 1e-6 && *v <= hi + 1e-6,
                        "scenario {} case {i} state {k}: {v} not in [{lo}, {hi}]",
                        s.scenario
                    );
                }
                assert_eq!(s.case(7, i).expect("again").file, c.file, "same seed, same case");
            }
            let differ = (0..50)
                .filter(|&i| s.case(8, i).expect("seed 8").file != s.case(7, i).expect("seed 7").file)
                .count();
            assert_eq!(differ, 50);
        }
        // scenario 7: the obstacle is on the ego lane's arc (radius 41.8 ± 1 about (0, 43.6))
        let s7 = jobs.scenarios.iter().find(|s| s.scenario == 7).expect("7");
        for i in 0..50 {
            let o = s7.case(7, i).expect("case").file.obstacles[0].state;
            let r = o[0].hypot(o[1] - 43.6);
            assert!((r - 41.8).abs() <= 1.0 + 1e-9, "r = {r}");
            assert!((o[2] - o[0].atan2(43.6 - o[1])).abs() < 1e-9, "heading along the lane");
        }
        // the job order: model, protection, scenario, index; job i is case i % n
        let j = jobs.job(2 * 8 * 50 + 3 * 50 + 9).expect("job");
        assert_eq!(
            (j.scenario, j.case.grid_index, j.case.file.model, j.case.file.protection),
            (4, Some(9), ModelKind::Bicycle, Protection::On)
        );
        assert!(jobs.job(jobs.len()).is_err());
        // the replay draws the same case from the file alone
        let again = sampled_case(&j.case.source, 7, 9, &[]).expect("replay");
        assert_eq!(
            again.file,
            j.case.clone().with_model(ModelKind::Unicycle).with_protection(Protection::On).file
        );
    }

    #[test]
    fn bad_sample_tables_and_counts_are_named() {
        assert!(SampledJobs::new(&plan(vec![1], 0, 0))
            .unwrap_err()
            .to_string()
            .contains("--sample 0"));
        let dir = std::env::temp_dir().join(format!("ecam-sample-{}", std::process::id()));
        let net = dir.join("highway-3lane");
        std::fs::create_dir_all(&net).expect("dir");
        let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks/highway-3lane");
        std::fs::copy(src.join("road.toml"), net.join("road.toml")).expect("road");
        let text = std::fs::read_to_string(src.join("scenario-1.toml")).expect("scenario 1");
        let base = &text[..text.find("[sample]").expect("scenario 1 has [sample]")];
        let try_with = |sample: &str| {
            std::fs::write(net.join("scenario-1.toml"), format!("{base}{sample}")).expect("write");
            let p = Plan {
                networks: dir.clone(),
                ..plan(vec![1], 5, 0)
            };
            match SampledJobs::new(&p) {
                Ok(_) => panic!("accepted: {sample}"),
                Err(e) => e.to_string(),
            }
        };
        let e = try_with("");
        assert!(
            e.contains("scenario-1.toml") && e.contains("`sample`") && e.contains("no [sample] table"),
            "{e}"
        );
        let e = try_with("[sample]\n[[sample.axis]]\nfield = \"ego.state.3\"\nrange = [80.0, 45.0]\n");
        assert!(e.contains("`sample.axis[0].range` = [80, 45]"), "{e}");
        let e = try_with("[sample]\n[[sample.axis]]\nfield = \"ego.stat.3\"\nrange = [10.0, 20.0]\n");
        assert!(e.contains("ego.stat.3") && e.contains("scenario-1.toml"), "{e}");
        let e = try_with("[sample]\n[[sample.axis]]\nfield = \"ego.state.3\"\nunit = \"kph\"\nrange = [10.0, 20.0]\n");
        assert!(e.contains("sample.axis[0].unit"), "{e}");
        let e = try_with("[sample]\n[[sample.axis]]\nfield = \"ego.state.3\"\nunit = \"mph\"\nrange = [10.0, 300.0]\n");
        assert!(
            e.contains("high end") && e.contains("ego.state") && e.contains("134.1"),
            "a speed out of range is refused: {e}"
        );
        let e =
            try_with("[sample]\n[[sample.arc]]\nobstacle = 3\ncentre = [0.0, 0.0]\nradius = 40.0\ns = [1.0, 2.0]\nlateral = [0.0, 0.0]\n");
        assert!(e.contains("sample.arc[0]") && e.contains("obstacle 3"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A sampled study with a profile sets it on every sampled case, as the grid's campaign
    /// beside it does: the footprint and the limits, and the replay names the profile.
    #[test]
    fn sampled_cases_get_the_plans_profile() {
        let networks = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks");
        let profile = ecam_core::scenario::Profile::named(&networks, "paper").expect("the paper profile");
        let p = Plan {
            profile: Some(profile.clone()),
            ..plan(vec![1], 2, 0)
        };
        let jobs = SampledJobs::new(&p).expect("jobs");
        let grid = p.jobs().expect("grid jobs");
        for job in [jobs.job(0).expect("job"), grid[0].clone()] {
            let f = &job.case.file;
            assert_eq!((f.ego.length, f.ego.width), (profile.length, profile.width));
            assert_eq!(f.unicycle, profile.unicycle);
            assert_eq!(job.case.profile.as_deref(), Some("paper"));
        }
    }

    /// A `[sample]` table with a misspelt key is refused by a study that samples nothing (the
    /// grid's campaign), naming the file and the key; a file without a table is fine.
    #[test]
    fn a_misspelt_sample_table_is_refused_without_sampling() {
        let dir = std::env::temp_dir().join(format!("ecam-sample-typo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks/highway-3lane");
        std::fs::copy(src.join("road.toml"), dir.join("road.toml")).expect("road");
        let text = std::fs::read_to_string(src.join("scenario-1.toml")).expect("scenario 1");
        let base = &text[..text.find("[sample]").expect("scenario 1 has [sample]")];
        let file = dir.join("own.toml");
        let grid_plan = Plan {
            sample: None,
            ..plan(vec![1], 0, 0)
        }
        .with_files(vec![file.clone()]);
        std::fs::write(
            &file,
            format!("{base}[sample]\n[[sample.axis]]\nfield = \"ego.state.3\"\nrnage = [10.0, 20.0]\n"),
        )
        .expect("write");
        let e = grid_plan.validate().expect_err("a misspelt key is refused").to_string();
        assert!(e.contains("own.toml") && e.contains("rnage"), "{e}");
        std::fs::write(&file, base).expect("write");
        grid_plan.validate().expect("a file without [sample] needs none");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// One's own files (`--file`) draw from streams of their own: two copies of one scenario
    /// in other folders draw apart, each as its replay (`sampled_case`) draws; a paper
    /// scenario's file given as one's own draws as its scenario does.
    #[test]
    fn ones_own_files_draw_apart_and_as_their_replay() {
        let dir = std::env::temp_dir().join(format!("ecam-own-sample-{}", std::process::id()));
        let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks/highway-3lane");
        let mut files = vec![];
        for name in ["a", "b"] {
            let d = dir.join(name);
            std::fs::create_dir_all(&d).expect("dir");
            std::fs::copy(src.join("road.toml"), d.join("road.toml")).expect("road");
            std::fs::copy(src.join("scenario-1.toml"), d.join("mine.toml")).expect("scenario");
            files.push(d.join("mine.toml"));
        }
        let own = plan(vec![], 4, 3).with_files(files.clone());
        let jobs = SampledJobs::new(&own).expect("sampled");
        let params = |scenario: u32| -> Vec<Vec<(String, f64)>> {
            (0..jobs.len())
                .map(|i| jobs.job(i).expect("job"))
                .filter(|j| j.scenario == scenario)
                .map(|j| j.case.params.clone())
                .collect()
        };
        let (a, b) = (params(1), params(2));
        assert_eq!(a.len(), b.len());
        assert_ne!(a, b, "the two files draw apart");
        let j = (0..jobs.len())
            .map(|i| jobs.job(i).expect("job"))
            .find(|j| j.scenario == 2)
            .expect("job");
        let again = sampled_case(&files[1], 3, j.case.grid_index.expect("index"), &[]).expect("replay");
        assert_eq!(again.params, j.case.params, "the replay draws the same case");
        // the paper's file as one's own: the paper's scenario 1 draws
        let paper_file = plan(vec![], 4, 3).with_files(vec![src.join("scenario-1.toml")]);
        let (p, q) = (
            SampledJobs::new(&paper_file).expect("own"),
            SampledJobs::new(&plan(vec![1], 4, 3)).expect("paper"),
        );
        assert_eq!(p.job(0).expect("job").case.params, q.job(0).expect("job").case.params);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
