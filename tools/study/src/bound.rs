//! The offline upper bound of the study: for every case, a search without time limit for any
//! collision-free open-loop input sequence (`ecam_core::sim::bound`); how many cases are
//! avoidable at all, and how many of those a campaign solved. A case with `cooperative`
//! vehicles is searched over all its egos' inputs (unless the plan runs the ego alone,
//! `--no-cooperative`), as the campaign runs it.

use crate::campaign::{BoundSummary, CampaignJson, CaseRecord};
use crate::error::StudyError;
use crate::output::same_files;
use crate::plan::{replay_settings, scenarios_named, settings_named, Interruption, Plan};
use ecam_core::model::ModelKind;
use ecam_core::scenario::{Case, Protection};
use ecam_core::sim::bound::{
    level_inputs, search as search_case, BoundCase, BoundConfig, BoundResult, BoundRule, FreePlan, MAX_JOINT_EGOS,
};
use ecam_core::sim::Prefixed;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Instant;

/// Per (scenario, case): input sequences to seed the search with (the controller's own, one
/// input per control period; the K egos' inputs of each period, flat, for a cooperative case).
pub type Seeds = BTreeMap<(u32, usize), Vec<Vec<[f64; 2]>>>;

/// The seeds of a campaign's records of `model`: each run's applied inputs (both protection
/// modes; all egos' in a cooperative run).
pub fn seeds_of(records: &[CaseRecord], model: ModelKind) -> Seeds {
    let mut s = Seeds::new();
    for r in records.iter().filter(|r| r.model == model.to_string() && !r.inputs.is_empty()) {
        s.entry((r.scenario, r.case)).or_default().push(r.inputs.clone());
    }
    s
}

/// How long the controller's other first moves are held (s, rounded to control periods):
/// [`first_move_seeds`].
pub const FIRST_MOVES: [f64; 2] = [0.1, 0.25];

/// Seeds from the controller's other first moves: on each case of the plan not in `except`
/// (scenario, case), [`first_move_seeds_of`] (of all its egos when the plan runs the case
/// cooperatively).
pub fn first_move_seeds(plan: &Plan, model: ModelKind, except: &BTreeSet<(u32, usize)>, cfg: &BoundConfig) -> Result<Seeds, StudyError> {
    let mut cases = plan.cases()?;
    cases.retain(|(id, c)| !except.contains(&(*id, c.grid_index.unwrap_or(0))));
    let bar = ecam_batch::progress_bar(plan.progress, cases.len(), &format!("first moves continued ({model})"));
    let found = whole(plan.par_map(&cases, &bar, |(id, c)| {
        (
            (*id, c.grid_index.unwrap_or(0)),
            first_move_seeds_of(&c.clone().with_model(model), plan.cooperative, cfg),
        )
    })?)?;
    Ok(found.into_iter().filter(|(_, s)| !s.is_empty()).collect())
}

/// Seeds of case `c` from the controller's other first moves: every input of `cfg`'s levels
/// held for each of [`FIRST_MOVES`], then the MPC (protection on) driving, closed loop. The
/// applied inputs of the first of those runs that succeeds by the paper's rule and of the
/// first that succeeds by the strict rule (the runs stop there) are the seeds. A campaign's
/// MPC commits to its first move; these say whether another one would have led it out. With
/// `cooperative` (and the case's `cooperative` vehicles) the cooperative MPC drives all egos,
/// and each ego in turn makes the other first moves while the MPC drives the others; the
/// seeds are then all egos' inputs, flat. A case the controller cannot run gives none (its
/// campaign run reports why).
pub fn first_move_seeds_of(c: &Case, cooperative: bool, cfg: &BoundConfig) -> Vec<Vec<[f64; 2]>> {
    let c = c.clone().with_protection(Protection::On);
    let dt = c.plant().dt;
    let k = if cooperative { 1 + c.file.cooperative.len() } else { 1 };
    // one closed-loop run after `first` (per ego: its held input, or the MPC's): its applied
    // inputs (flat) and whether it succeeds by the paper's rule and by the strict one
    let run = |first: Vec<Option<[f64; 2]>>, periods: usize| -> Option<(Vec<[f64; 2]>, bool, bool)> {
        if k == 1 {
            let r = c.run_policy(&mut Prefixed::new(c.controller().ok()?, first, periods)).ok()?;
            Some((
                r.samples.iter().map(|s| s.u).collect(),
                r.outcome.is_success(),
                r.strict.is_success(),
            ))
        } else {
            let r = c
                .run_cooperative_policy(&mut Prefixed::new(c.cooperative_controller().ok()?, first, periods))
                .ok()?;
            let flat = r.samples.iter().flat_map(|s| s.u.iter().copied()).collect();
            Some((flat, r.all_success(), r.strict.iter().all(|o| o.is_success())))
        }
    };
    let mut seeds = vec![];
    let mut paper = false;
    for hold in FIRST_MOVES {
        let periods = ((hold / dt).round() as usize).max(1);
        for e in 0..k {
            for u in level_inputs(&c.model(), cfg.levels) {
                let mut first = vec![None; k];
                first[e] = Some(u);
                let Some((inputs, paper_ok, strict)) = run(first, periods) else {
                    continue;
                };
                if strict || (!paper && paper_ok) {
                    paper |= paper_ok;
                    seeds.push(inputs);
                }
                if strict {
                    return seeds;
                }
            }
        }
    }
    seeds
}

/// The results of a map over every case, or [`StudyError::Interrupted`] when the plan's
/// interrupt left some case undone.
fn whole<R>((found, undone): (Vec<R>, Option<Interruption>)) -> Result<Vec<R>, StudyError> {
    match undone {
        Some(i) => Err(StudyError::Interrupted { signal: i.signal }),
        None => Ok(found),
    }
}

/// The search's result on one case.
#[derive(Clone, Debug, Serialize)]
pub struct BoundRecord {
    pub scenario: u32,
    pub case: usize,
    #[serde(flatten)]
    pub result: BoundResult,
}

/// The cases a search covered, and what it took.
#[derive(Debug)]
pub struct Searched {
    pub cases: Vec<BoundRecord>,
    /// Wall time (s).
    pub secs: f64,
    /// Set when [`Plan::interrupt`] left cases unsearched (`cases` has those searched).
    pub interrupted: Option<Interruption>,
}

/// Search every case of the plan's scenarios for `model`. Once [`Plan::interrupt`] is set no
/// new case starts: the cases searched are kept, with the [`Interruption`].
pub fn search(plan: &Plan, model: ModelKind, cfg: &BoundConfig, seeds: &Seeds) -> Result<Searched, StudyError> {
    search_cases(plan, model, cfg, seeds, None)
}

/// [`search`]; with `escapes`, only on the cases that have one there, each seeded besides with
/// it (per control period of the case).
fn search_cases(
    plan: &Plan,
    model: ModelKind,
    cfg: &BoundConfig,
    seeds: &Seeds,
    escapes: Option<&BTreeMap<(u32, usize), FreePlan>>,
) -> Result<Searched, StudyError> {
    plan.validate()?;
    let mut cases = plan.cases()?;
    if let Some(e) = escapes {
        cases.retain(|(id, c)| e.contains_key(&(*id, c.grid_index.unwrap_or(0))));
    }
    let bar = ecam_batch::progress_bar(plan.progress, cases.len(), &format!("cases searched ({model})"));
    let t0 = Instant::now();
    let (found, interrupted) = plan.par_map(&cases, &bar, |(id, c)| {
        let c = c.clone().with_model(model);
        let index = c.grid_index.unwrap_or(0);
        let mut own = seeds.get(&(*id, index)).cloned().unwrap_or_default();
        if let Some(p) = escapes.and_then(|e| e.get(&(*id, index))) {
            own.push(p.inputs(c.plant().dt));
        }
        search_one(&c, plan.cooperative, &own, cfg).map(|result| BoundRecord {
            scenario: *id,
            case: index,
            result,
        })
    })?;
    Ok(Searched {
        cases: found.into_iter().collect::<Result<_, _>>()?,
        secs: t0.elapsed().as_secs_f64(),
        interrupted,
    })
}

/// Every case of a search, or [`StudyError::Interrupted`] when it was cut short (the bound
/// of a campaign covers all of its cases or none).
fn all_of(s: Searched) -> Result<(Vec<BoundRecord>, f64), StudyError> {
    whole((s.cases, s.interrupted)).map(|cases| (cases, s.secs))
}

/// The offline bound of one case (`ecam bound`): with `cooperative`, over the inputs of the
/// scenario's ego and the file's `cooperative` vehicles, as `ecam run` runs the case (else, or
/// without such vehicles, the ego's alone); `seeds` are input sequences tried first (flat, all
/// egos' inputs of each period).
pub fn search_one(c: &Case, cooperative: bool, seeds: &[Vec<[f64; 2]>], cfg: &BoundConfig) -> Result<BoundResult, StudyError> {
    let p = c
        .parties(cooperative)
        .map_err(|e| StudyError::path("--file", &c.source, e.to_string()))?;
    if p.egos.len() > MAX_JOINT_EGOS {
        return Err(StudyError::path(
            "--file",
            &c.source,
            format!(
                "runs {} egos, and the bound searches the joint inputs of at most {MAX_JOINT_EGOS} ((levels²)^K of them per period); --no-cooperative searches the ego alone",
                p.egos.len()
            ),
        ));
    }
    let (plant, schedule) = (c.plant(), c.schedule());
    let case = BoundCase {
        plant: &plant,
        sim: &c.file.sim,
        egos: &p.egos,
        obstacles: &p.obstacles,
        obstacle_ids: &p.obstacle_ids,
        schedule: &schedule,
    };
    Ok(search_case(case, seeds, cfg))
}

impl BoundSummary {
    /// The summary of a model's search results by `rule` (its avoidable cases and time go to
    /// that rule's fields).
    pub fn of(model: ModelKind, rule: BoundRule, cases: &[BoundRecord], secs: f64) -> BoundSummary {
        let avoidable = cases.iter().filter(|c| c.result.avoidable).map(|c| (c.scenario, c.case)).collect();
        let (avoidable, strict_avoidable, search_time_s, strict_search_time_s) = match rule {
            BoundRule::Paper => (avoidable, vec![], secs, 0.0),
            BoundRule::Strict => (vec![], avoidable, 0.0, secs),
        };
        BoundSummary {
            model: model.to_string(),
            avoidable,
            protectable: cases
                .iter()
                .filter(|c| c.result.protectable == Some(true))
                .map(|c| (c.scenario, c.case))
                .collect(),
            cases: cases.len(),
            search_time_s,
            strict_avoidable,
            strict_search_time_s,
        }
    }

    /// The cases found avoidable by `rule`.
    pub fn avoidable_by(&self, rule: BoundRule) -> &[(u32, usize)] {
        match rule {
            BoundRule::Paper => &self.avoidable,
            BoundRule::Strict => &self.strict_avoidable,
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
        let t0 = Instant::now();
        if !records.is_empty() {
            // on the cases no run solved by the strict rule
            let solved: BTreeSet<(u32, usize)> = records
                .iter()
                .filter(|r| r.model == m.to_string() && r.strict_success)
                .map(|r| (r.scenario, r.case))
                .collect();
            for (k, s) in first_move_seeds(plan, m, &solved, &cfg)? {
                seeds.entry(k).or_default().extend(s);
            }
        }
        let (cases, _) = all_of(search(plan, m, &cfg, &seeds)?)?;
        // the time of the search with its seeding
        let secs = t0.elapsed().as_secs_f64();
        let mut summary = BoundSummary::of(m, BoundRule::Paper, &cases, secs);
        let escapes: BTreeMap<(u32, usize), FreePlan> = cases
            .into_iter()
            .filter_map(|c| c.result.plan.map(|p| ((c.scenario, c.case), p)))
            .collect();
        let strict = BoundConfig {
            rule: BoundRule::Strict,
            ..cfg.clone()
        };
        let (found, secs) = all_of(search_cases(plan, m, &strict, &seeds, Some(&escapes))?)?;
        summary.strict_avoidable = found.iter().filter(|c| c.result.avoidable).map(|c| (c.scenario, c.case)).collect();
        summary.strict_search_time_s = secs;
        out.push(summary);
    }
    Ok(out)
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

/// How the campaign's runs of `b.model` with `protection` did, in `scenario` (or all), by
/// `rule`: its successes (the strict ones by the strict rule) against the cases avoidable by it.
pub fn solved(c: &CampaignJson, b: &BoundSummary, rule: BoundRule, protection: &str, scenario: Option<u32>) -> Solved {
    let avoidable: BTreeSet<&(u32, usize)> = b.avoidable_by(rule).iter().collect();
    let wins: Vec<bool> = c
        .cases
        .iter()
        .filter(|x| x.model == b.model && x.protection == protection && x.succeeded_by(rule))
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

/// The runs of `b.model` with `protection` that failed by `rule` on cases the search found
/// avoidable by it: what the controller still misses.
pub fn missed<'a>(c: &'a CampaignJson, b: &BoundSummary, rule: BoundRule, protection: &str) -> Vec<&'a CaseRecord> {
    let avoidable: BTreeSet<&(u32, usize)> = b.avoidable_by(rule).iter().collect();
    c.cases
        .iter()
        .filter(|x| x.model == b.model && x.protection == protection && !x.succeeded_by(rule))
        .filter(|x| avoidable.contains(&(x.scenario, x.case)))
        .collect()
}

/// Check that the campaign `c` (read from `source`) ran the same scenario files as the bound's
/// plan (`files`: the paper's scenarios when empty), with several egos exactly when the bound
/// searched several (`egos`), and exactly its cases of `model` in every protection mode it
/// has, scenario by scenario (other scenarios of the campaign are not compared), each with the
/// bound's `--set` and `--profile` flags (`settings`, "" for none).
pub fn check_same_cases(
    c: &CampaignJson,
    source: &Path,
    model: ModelKind,
    files: &[std::path::PathBuf],
    egos: bool,
    cases: &BTreeSet<(u32, usize)>,
    settings: &str,
) -> Result<(), StudyError> {
    if !same_files(&c.files, files) {
        return Err(StudyError::path(
            "--against",
            source,
            format!(
                "it ran {}, the bound {}; run both on the same scenarios",
                scenarios_named(&c.files),
                scenarios_named(files)
            ),
        ));
    }
    if c.is_cooperative() != egos {
        let why = if egos {
            "its cases ran the ego alone, the bound searched the cooperating egos' inputs together: run both with --no-cooperative or both without"
        } else {
            "its cases ran several cooperating egos, the bound searched the ego's inputs alone: run both with --no-cooperative or both without"
        };
        return Err(StudyError::path("--against", source, why));
    }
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
    let other = c
        .cases
        .iter()
        .find(|x| x.model == m && scenarios.contains(&x.scenario) && replay_settings(&x.replay) != settings);
    if let Some(x) = other {
        return Err(StudyError::path(
            "--against",
            source,
            format!(
                "its scenario {} case {} ran with {}, the bound's cases with {}: run both with the same --set and --profile",
                x.scenario,
                x.case,
                settings_named(replay_settings(&x.replay)),
                settings_named(settings)
            ),
        ));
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
    /// Set when a signal stopped the search: `cases`, `avoidable`, the scenarios and
    /// `per_case` are of the cases searched.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interruption>,
    /// The scenario files of a study of one's own (`--file`; scenario i is the i-th); absent
    /// for the paper's scenarios.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<std::path::PathBuf>,
}

impl BoundJson {
    pub fn new(plan: &Plan, model: ModelKind, config: BoundConfig, searched: Searched) -> BoundJson {
        let per_case = searched.cases;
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
            interrupted: searched.interrupted,
            files: plan.files.clone(),
        }
    }
}
