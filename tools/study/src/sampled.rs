//! The runs of a sampled plan (`ecam campaign --sample N`), made one at a time from the
//! scenarios' samplers ([`crate::sample`]) with the plan's settings ([`crate::plan`]).

use crate::error::StudyError;
use crate::plan::{Job, Plan, Sampling};
use crate::sample::ScenarioSampler;
use ecam_core::model::ModelKind;
use ecam_core::scenario::Protection;

/// The sampler of scenario `id`'s file (with the plan's `--set` overrides); the error names the
/// file and the `[sample]` field that is wrong. One's own files draw as their replay does.
fn sampler(plan: &Plan, id: u32) -> Result<ScenarioSampler, StudyError> {
    let path = plan.scenario_file(id)?;
    let s = ScenarioSampler::of_file(&path, id, &plan.overrides)?;
    s.check_overrides()?;
    Ok(if plan.is_paper() { s } else { s.keyed_by_file(&path) })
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
        let scenarios = plan.scenarios.iter().map(|&id| sampler(plan, id)).collect::<Result<_, _>>()?;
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
    use crate::sample::sampled_case;
    use ecam_core::scenario::Case;
    use std::path::PathBuf;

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

    /// A `--set` on a field the sample draws is refused by a sampled study (every case would
    /// overwrite it), as the grid's runs refuse one on an axis's field.
    #[test]
    fn a_set_that_the_sample_draws_is_refused() {
        let p = Plan {
            overrides: vec![("obstacle.0.state.3".into(), 30.0)],
            ..plan(vec![1], 2, 0)
        };
        let e = SampledJobs::new(&p).expect_err("drawn").to_string();
        assert!(e.contains("[sample] draws `obstacle.0.state.3`"), "{e}");
        let file = p.scenario_file(1).expect("file");
        let e = sampled_case(&file, 0, 0, &p.overrides).expect_err("replay").to_string();
        assert!(e.contains("[sample] draws `obstacle.0.state.3`"), "{e}");
        let e = p.jobs().expect_err("the grid's").to_string();
        assert!(e.contains("[grid] sets `obstacle.0.state.3`"), "{e}");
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
