//! The offline upper bound of the study: for every case, a search without time limit for any
//! collision-free open-loop input sequence (`ecam_core::sim::bound`); how many cases are
//! avoidable at all, and how many of those a campaign solved.

use crate::campaign::{BoundSummary, CampaignJson, CaseRecord};
use crate::error::StudyError;
use crate::plan::Plan;
use crate::pool;
use ecam_core::model::ModelKind;
use ecam_core::scenario::Case;
use ecam_core::sim::bound::{search as search_case, BoundCase, BoundConfig, BoundResult, BoundRule, FreePlan};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Instant;

/// Per (scenario, case): input sequences to seed the search with (the controller's own, one
/// input per control period).
pub type Seeds = BTreeMap<(u32, usize), Vec<Vec<[f64; 2]>>>;

/// The seeds of a campaign's records of `model`: each run's applied inputs (both protection
/// modes).
pub fn seeds_of(records: &[CaseRecord], model: ModelKind) -> Seeds {
    let mut s = Seeds::new();
    for r in records.iter().filter(|r| r.model == model.to_string() && !r.inputs.is_empty()) {
        s.entry((r.scenario, r.case)).or_default().push(r.inputs.clone());
    }
    s
}

/// The search's result on one case.
#[derive(Clone, Debug, Serialize)]
pub struct BoundRecord {
    pub scenario: u32,
    pub case: usize,
    #[serde(flatten)]
    pub result: BoundResult,
}

/// Search every case of the plan's scenarios for `model`; the results and the wall time (s).
pub fn search(plan: &Plan, model: ModelKind, cfg: &BoundConfig, seeds: &Seeds) -> Result<(Vec<BoundRecord>, f64), StudyError> {
    search_where(plan, model, cfg, seeds, |_, _| true)
}

/// [`search`] on the cases (scenario, grid index) that `keep` accepts.
fn search_where(
    plan: &Plan,
    model: ModelKind,
    cfg: &BoundConfig,
    seeds: &Seeds,
    keep: impl Fn(u32, usize) -> bool,
) -> Result<(Vec<BoundRecord>, f64), StudyError> {
    plan.validate()?;
    let mut cases = plan.cases()?;
    cases.retain(|(id, c)| keep(*id, c.grid_index.unwrap_or(0)));
    let bar = pool::progress_bar(plan.progress, cases.len(), &format!("cases searched ({model})"));
    let t0 = Instant::now();
    let found = pool::par_map(plan.jobs, &cases, &bar, |(id, c)| {
        let c = c.clone().with_model(model);
        let index = c.grid_index.unwrap_or(0);
        let seeds = seeds.get(&(*id, index)).map(Vec::as_slice).unwrap_or(&[]);
        BoundRecord {
            scenario: *id,
            case: index,
            result: search_one(&c, seeds, cfg),
        }
    })?;
    Ok((found, t0.elapsed().as_secs_f64()))
}

/// The offline bound of one case (`ecam bound`): `seeds` are input sequences tried first.
pub fn search_one(c: &Case, seeds: &[Vec<[f64; 2]>], cfg: &BoundConfig) -> BoundResult {
    let (plant, ego0, obstacles, schedule) = (c.plant(), c.ego_state(), c.obstacles(), c.schedule());
    let case = BoundCase {
        plant: &plant,
        sim: &c.file.sim,
        ego0: &ego0,
        obstacles: &obstacles,
        schedule: &schedule,
    };
    search_case(case, seeds, cfg)
}

impl BoundSummary {
    /// The summary of a model's search results.
    pub fn of(model: ModelKind, cases: &[BoundRecord], search_time_s: f64) -> BoundSummary {
        BoundSummary {
            model: model.to_string(),
            avoidable: cases.iter().filter(|c| c.result.avoidable).map(|c| (c.scenario, c.case)).collect(),
            protectable: cases
                .iter()
                .filter(|c| c.result.protectable == Some(true))
                .map(|c| (c.scenario, c.case))
                .collect(),
            cases: cases.len(),
            search_time_s,
            strict_avoidable: vec![],
            strict_search_time_s: 0.0,
        }
    }

    /// The avoidable cases of one scenario (or all).
    pub fn avoidable_in(&self, scenario: Option<u32>) -> usize {
        self.avoidable.iter().filter(|(s, _)| scenario.is_none_or(|id| *s == id)).count()
    }
}

/// The bound of every model of the plan (default search budget), the search seeded with the
/// campaign's own runs (`records`; empty: the search alone); then the strict rule's, seeded
/// besides with the paper-rule plans found (on the cases that one found avoidable).
pub fn bound(plan: &Plan, records: &[CaseRecord]) -> Result<Vec<BoundSummary>, StudyError> {
    let cfg = BoundConfig::default();
    let mut out = vec![];
    for &m in &plan.models {
        let mut seeds = seeds_of(records, m);
        let (cases, secs) = search(plan, m, &cfg, &seeds)?;
        let mut summary = BoundSummary::of(m, &cases, secs);
        let dt = plan.cases()?.first().map_or(0.05, |(_, c)| c.plant().dt);
        for c in &cases {
            if let Some(p) = &c.result.plan {
                seeds.entry((c.scenario, c.case)).or_default().push(per_period(p, dt));
            }
        }
        let strict = BoundConfig {
            rule: BoundRule::Strict,
            ..cfg.clone()
        };
        let avoidable: BTreeSet<(u32, usize)> = summary.avoidable.iter().copied().collect();
        let (found, secs) = search_where(plan, m, &strict, &seeds, |id, case| avoidable.contains(&(id, case)))?;
        summary.strict_avoidable = found.iter().filter(|c| c.result.avoidable).map(|c| (c.scenario, c.case)).collect();
        summary.strict_search_time_s = secs;
        out.push(summary);
    }
    Ok(out)
}

/// A plan's inputs, one per control period of `dt` until its end.
fn per_period(p: &FreePlan, dt: f64) -> Vec<[f64; 2]> {
    let periods = (p.t_end / dt).round() as usize;
    (0..periods.max(1))
        .map(|k| {
            let t = k as f64 * dt + 1e-9;
            p.phases
                .iter()
                .rev()
                .find(|(start, _)| *start <= t)
                .map_or(p.phases[0].1, |(_, u)| *u)
        })
        .collect()
}

/// A campaign's successes on a model's cases, against the bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Solved {
    /// Runs of the protection mode (in the scenario, or all) that succeeded.
    pub successes: usize,
    /// ... of them on cases the search found avoidable.
    pub avoidable: usize,
    /// ... of them on cases the search did not find avoidable (the search missed them).
    pub missed_by_search: usize,
}

/// How the campaign's runs of `b.model` with `protection` did, in `scenario` (or all), by the
/// paper's rule (successes against the cases avoidable by it); [`solved_strict`] by the strict.
pub fn solved(c: &CampaignJson, b: &BoundSummary, protection: &str, scenario: Option<u32>) -> Solved {
    solved_by(c, b, BoundRule::Paper, protection, scenario)
}

/// [`solved`] by the strict rule: strict successes against the strictly avoidable cases.
pub fn solved_strict(c: &CampaignJson, b: &BoundSummary, protection: &str, scenario: Option<u32>) -> Solved {
    solved_by(c, b, BoundRule::Strict, protection, scenario)
}

fn solved_by(c: &CampaignJson, b: &BoundSummary, rule: BoundRule, protection: &str, scenario: Option<u32>) -> Solved {
    let strict = rule == BoundRule::Strict;
    let avoidable: BTreeSet<&(u32, usize)> = if strict { &b.strict_avoidable } else { &b.avoidable }.iter().collect();
    let wins: Vec<bool> = c
        .cases
        .iter()
        .filter(|x| x.model == b.model && x.protection == protection && if strict { x.strict_success } else { x.success })
        .filter(|x| scenario.is_none_or(|id| x.scenario == id))
        .map(|x| avoidable.contains(&(x.scenario, x.case)))
        .collect();
    let on_avoidable = wins.iter().filter(|a| **a).count();
    Solved {
        successes: wins.len(),
        avoidable: on_avoidable,
        missed_by_search: wins.len() - on_avoidable,
    }
}

/// Check that the campaign `c` (read from `source`) ran exactly the bound's cases of `model`
/// in every protection mode it has, scenario by scenario (other scenarios of the campaign are
/// not compared).
pub fn check_same_cases(c: &CampaignJson, source: &Path, model: ModelKind, cases: &BTreeSet<(u32, usize)>) -> Result<(), StudyError> {
    let scenarios: BTreeSet<u32> = cases.iter().map(|(s, _)| *s).collect();
    let m = model.to_string();
    let runs: Vec<&str> = c.runs.iter().filter(|r| r.model == m).map(|r| r.protection.as_str()).collect();
    if runs.is_empty() {
        return Err(StudyError::path(
            "--against",
            source,
            format!("the campaign has no {m} runs; run it with --model {m} (or both)"),
        ));
    }
    for p in runs {
        let have: BTreeSet<(u32, usize)> = c
            .cases
            .iter()
            .filter(|x| x.model == m && x.protection == p && scenarios.contains(&x.scenario))
            .map(|x| (x.scenario, x.case))
            .collect();
        if &have != cases {
            return Err(StudyError::path(
                "--against",
                source,
                format!(
                    "its {m} cases with protection {p} are not the bound's ({} of the bound's cases missing, {} others); run both on the same scenarios",
                    cases.difference(&have).count(),
                    have.difference(cases).count()
                ),
            ));
        }
    }
    Ok(())
}

/// Per scenario: how many cases, how many avoidable.
#[derive(Clone, Debug, Serialize)]
pub struct BoundScenario {
    pub id: u32,
    pub cases: usize,
    pub avoidable: usize,
}

/// The JSON of `ecam bound`.
#[derive(Clone, Debug, Serialize)]
pub struct BoundJson {
    pub model: String,
    pub config: BoundConfig,
    pub scenarios: Vec<BoundScenario>,
    pub avoidable: usize,
    pub cases: usize,
    pub per_case: Vec<BoundRecord>,
}

impl BoundJson {
    pub fn new(plan: &Plan, model: ModelKind, config: BoundConfig, per_case: Vec<BoundRecord>) -> BoundJson {
        let scenarios: Vec<BoundScenario> = plan
            .scenarios
            .iter()
            .map(|&id| {
                let sel: Vec<&BoundRecord> = per_case.iter().filter(|c| c.scenario == id).collect();
                BoundScenario {
                    id,
                    cases: sel.len(),
                    avoidable: sel.iter().filter(|c| c.result.avoidable).count(),
                }
            })
            .collect();
        BoundJson {
            model: model.to_string(),
            config,
            avoidable: scenarios.iter().map(|s| s.avoidable).sum(),
            cases: per_case.len(),
            scenarios,
            per_case,
        }
    }
}
