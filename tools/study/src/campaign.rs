//! The paper's study: every run of a [`Plan`] closed-loop, one [`CaseRecord`] per run, and
//! their aggregation into the campaign JSON ([`CampaignJson`]).
//!
//! The two halves are separate so that records can be produced anywhere (in parallel here, or
//! streamed one JSON Lines record per case from elsewhere) and aggregated into the same JSON:
//! [`run_case`] makes one record, [`aggregate`] turns any order of records into the campaign.

use crate::error::StudyError;
use crate::plan::{Interruption, Job, Plan, MISSING_RECORDS};
use crate::policies::Policies;
use crate::sampled::SampledJobs;
use crate::stats::{percent, SolveTimes};
use ecam_core::mpc::Mode;
use ecam_core::scenario::Case;
use ecam_core::sim::bound::BoundRule;
use ecam_core::sim::{CoopRunResult, Hit, Outcome, RunResult};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

/// One run's result: the campaign JSON's `cases` element, and the JSON Lines record of a
/// streamed campaign.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseRecord {
    pub scenario: u32,
    pub case: usize,
    pub model: String,
    pub protection: String,
    pub q_driver: f64,
    pub success: bool,
    pub driver_collision: bool,
    /// "obstacle 0", "road boundary 1", or null
    pub collided_with: Option<String>,
    pub t_end: f64,
    /// The strict rule (every contact until `sim.strict_until`, 3 s, counts): success, and
    /// whether its first contact touches the driver zone.
    #[serde(default)]
    pub strict_success: bool,
    #[serde(default)]
    pub strict_driver_collision: bool,
    /// The ego's speed relative to what it hits at the strict rule's first contact (m/s;
    /// [`Outcome::Collision`]'s `relative_speed`), null without one. A collision by the paper's
    /// rule is that same contact.
    #[serde(default)]
    pub impact_speed: Option<f64>,
    pub steps: usize,
    /// Control steps in mitigation mode (the collision was unavoidable; in a cooperative run,
    /// steps in which any ego was).
    #[serde(default)]
    pub mitigation_steps: usize,
    pub params: Vec<(String, f64)>,
    pub replay: String,
    /// Every control step's solve time (s), for the campaign's statistics.
    #[serde(default)]
    pub solve_times_s: Vec<f64>,
    /// The same steps' thread CPU times (s): their cost without the time the thread waited
    /// for a core.
    #[serde(default)]
    pub solve_cpu_times_s: Vec<f64>,
    /// The whole trajectory (kept for case 0 of each scenario, for the report's plots; not
    /// serialised).
    #[serde(skip)]
    pub run: Option<RunResult>,
    /// The inputs the controller applied, one per control period (all egos' of a cooperative
    /// run, flat: the K inputs of each period in ego order; seeds of the bound's search; not
    /// serialised).
    #[serde(skip)]
    pub inputs: Vec<[f64; 2]>,
    /// A cooperative run's egos (the scenario's ego, then the file's `cooperative` vehicles),
    /// each with its own outcome; the record's fields are then of them all: success when
    /// every ego's, a driver-position collision when any ego's, what the first colliding ego
    /// hit ("ego 1: obstacle 0"), the highest impact speed. Absent for a run of one ego.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub egos: Vec<EgoRecord>,
    /// The whole cooperative trajectory (case 0, for the report's plots; not serialised).
    #[serde(skip)]
    pub coop_run: Option<CoopRunResult>,
    /// The case as it ran (kept with a trajectory: its overrides, profile and sampled values
    /// are in the plot; not serialised).
    #[serde(skip)]
    pub ran: Option<Box<Case>>,
}

/// One ego's outcome in a cooperative run: the [`CaseRecord`] fields of that ego. The run
/// stops at the first collision of any ego: an ego that was not in it has `success` false and
/// no `collided_with` (stopped).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EgoRecord {
    /// Null for the scenario's ego, i for the file's obstacle i.
    pub source: Option<usize>,
    pub success: bool,
    pub driver_collision: bool,
    /// "obstacle 0" (the file's index), "road boundary 1", "ego 0" (another ego), or null.
    pub collided_with: Option<String>,
    pub strict_success: bool,
    pub strict_driver_collision: bool,
    pub impact_speed: Option<f64>,
}

impl CaseRecord {
    /// The record of `job` before it runs: its case, settings and replay; no outcome.
    fn of_job(policies: &Policies, job: &Job) -> CaseRecord {
        let case = &job.case;
        CaseRecord {
            scenario: job.scenario,
            case: case.grid_index.unwrap_or(0),
            model: case.file.model.to_string(),
            protection: case.file.protection.to_string(),
            q_driver: case.mpc_settings().charges.q_driver,
            success: false,
            driver_collision: false,
            collided_with: None,
            t_end: 0.0,
            strict_success: false,
            strict_driver_collision: false,
            impact_speed: None,
            steps: 0,
            mitigation_steps: 0,
            params: case.params.clone(),
            replay: policies.replay(job),
            solve_times_s: vec![],
            solve_cpu_times_s: vec![],
            run: None,
            inputs: vec![],
            egos: vec![],
            coop_run: None,
            ran: None,
        }
    }

    /// Whether the run succeeded by `rule` (the paper's, or the strict one).
    pub fn succeeded_by(&self, rule: BoundRule) -> bool {
        match rule {
            BoundRule::Paper => self.success,
            BoundRule::Strict => self.strict_success,
        }
    }
}

/// Cases, successes and driver-position collisions of a set of runs, with their rates (%).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub cases: usize,
    pub successes: usize,
    pub driver_collisions: usize,
    pub success_rate: f64,
    pub driver_collision_rate: f64,
    /// By the strict rule (every contact until 3 s counts).
    #[serde(default)]
    pub strict_successes: usize,
    #[serde(default)]
    pub strict_success_rate: f64,
}

impl Counts {
    /// The counts of `cases` runs with these successes, driver collisions and strict successes.
    pub fn of(cases: usize, successes: usize, driver_collisions: usize, strict_successes: usize) -> Counts {
        Counts {
            cases,
            successes,
            driver_collisions,
            success_rate: percent(successes, cases),
            driver_collision_rate: percent(driver_collisions, cases),
            strict_successes,
            strict_success_rate: percent(strict_successes, cases),
        }
    }
}

/// A scenario's counts in one run (model, protection) of the campaign.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScenarioSummary {
    pub id: u32,
    /// (in the JSON its fields stand beside `id`)
    #[serde(flatten)]
    pub counts: Counts,
}

/// One model and protection mode over all scenarios.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunSummary {
    pub model: String,
    pub protection: String,
    pub q_driver: f64,
    pub scenarios: Vec<ScenarioSummary>,
    /// All scenarios together (in the JSON its fields stand beside `scenarios`).
    #[serde(flatten)]
    pub counts: Counts,
}

/// The campaign JSON (`ecam campaign --json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CampaignJson {
    /// The controller (mpc, hj).
    pub controller: String,
    pub runs: Vec<RunSummary>,
    pub wall_time_s: f64,
    pub jobs: usize,
    /// Over every control step of every run; absent when no run made a step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solve_time: Option<SolveTimes>,
    /// The same steps' thread CPU times (absent when none was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solve_cpu_time: Option<SolveTimes>,
    pub cases: Vec<CaseRecord>,
    /// The offline upper bound per model (when computed).
    #[serde(default)]
    pub bound: Vec<BoundSummary>,
    /// Set when a signal stopped the campaign: how many runs did not run (the counts, rates
    /// and times are of the others), 0 when only the bound's search was cut short (the JSON
    /// then has no bound). Absent for a campaign that ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interruption>,
    /// The scenario files of a study of one's own (`--file`; scenario i is the i-th); absent
    /// for the paper's scenarios.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<PathBuf>,
}

/// How many cases are avoidable at all (the offline search of [`crate::bound`]), for one
/// model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BoundSummary {
    pub model: String,
    /// (scenario, case) pairs the search found avoidable
    pub avoidable: Vec<(u32, usize)>,
    /// (scenario, case) pairs not found avoidable where some sequence's first contact stays
    /// off the driver zone (the mitigation bound)
    #[serde(default)]
    pub protectable: Vec<(u32, usize)>,
    pub cases: usize,
    pub search_time_s: f64,
    /// (scenario, case) pairs with a sequence collision-free by the strict rule (no contact
    /// until `sim.strict_until`), the search seeded with the runs and the paper-rule plans
    #[serde(default)]
    pub strict_avoidable: Vec<(u32, usize)>,
    #[serde(default)]
    pub strict_search_time_s: f64,
}

/// "obstacle 0", "road boundary 1" or "ego 1".
pub fn hit_name(h: &Hit) -> String {
    match h {
        Hit::Obstacle { index } => format!("obstacle {index}"),
        Hit::Road { index } => format!("road boundary {index}"),
        Hit::Ego { index } => format!("ego {index}"),
    }
}

/// (success, driver zone hit, what was hit, end time) of an outcome.
pub fn outcome_fields(o: &Outcome) -> (bool, bool, Option<String>, f64) {
    match o {
        Outcome::Success { t_end, .. } => (true, false, None, *t_end),
        Outcome::Collision { t, with, driver_zone, .. } => (false, *driver_zone, Some(hit_name(with)), *t),
        Outcome::Stopped { t } => (false, false, None, *t),
    }
}

/// The relative impact speed of an outcome that is a collision.
pub fn impact_speed_of(o: &Outcome) -> Option<f64> {
    match o {
        Outcome::Collision { relative_speed, .. } => Some(*relative_speed),
        _ => None,
    }
}

impl EgoRecord {
    /// Whether the ego collided with another ego.
    pub fn hit_an_ego(&self) -> bool {
        self.collided_with.as_deref().is_some_and(|w| w.starts_with("ego "))
    }

    /// Whether another ego's collision stopped the ego's run (it collided with nothing).
    pub fn stopped(&self) -> bool {
        !self.success && self.collided_with.is_none()
    }

    /// The record of one ego's outcomes, by the paper's rule and the strict one.
    pub fn of(paper: &Outcome, strict: &Outcome, source: Option<usize>) -> EgoRecord {
        let (success, driver_collision, collided_with, _) = outcome_fields(paper);
        let (strict_success, strict_driver_collision, _, _) = outcome_fields(strict);
        EgoRecord {
            source,
            success,
            driver_collision,
            collided_with,
            strict_success,
            strict_driver_collision,
            impact_speed: impact_speed_of(strict),
        }
    }
}

/// The scenarios of `cases` that ran cooperatively (records with egos), in order.
pub fn cooperative_ids(cases: &[CaseRecord]) -> Vec<u32> {
    let mut ids: Vec<u32> = cases.iter().filter(|r| !r.egos.is_empty()).map(|r| r.scenario).collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// Run one job with the loaded controller; the record keeps the trajectory of case 0.
pub fn run_case(policies: &Policies, job: &Job) -> Result<CaseRecord, StudyError> {
    if job.cooperative {
        return run_cooperative_case(policies, job);
    }
    let run = policies.run(&job.case)?;
    let ego = EgoRecord::of(&run.outcome, &run.strict, None);
    // a sampled record keeps no per-step solve times or inputs (a million cases would carry 10^8)
    let full = job.sample_seed.is_none();
    let mut r = CaseRecord {
        success: ego.success,
        driver_collision: ego.driver_collision,
        collided_with: ego.collided_with,
        t_end: outcome_fields(&run.outcome).3,
        strict_success: ego.strict_success,
        strict_driver_collision: ego.strict_driver_collision,
        impact_speed: ego.impact_speed,
        steps: run.samples.len(),
        mitigation_steps: run.mitigation_steps(),
        solve_times_s: if full { run.solve_times() } else { vec![] },
        solve_cpu_times_s: if full { run.cpu_times() } else { vec![] },
        inputs: if full { run.inputs() } else { vec![] },
        ..CaseRecord::of_job(policies, job)
    };
    r.ran = (r.case == 0).then(|| Box::new(job.case.clone()));
    r.run = (r.case == 0).then_some(run);
    Ok(r)
}

/// [`run_case`] of a job whose `cooperative` vehicles are egos: the record of all egos, each
/// ego's in [`CaseRecord::egos`].
fn run_cooperative_case(policies: &Policies, job: &Job) -> Result<CaseRecord, StudyError> {
    let run = policies.run_cooperative(&job.case)?;
    let egos: Vec<EgoRecord> = (run.outcomes.iter().zip(&run.strict).zip(&run.ego_sources))
        .map(|((paper, strict), &source)| EgoRecord::of(paper, strict, source))
        .collect();
    // the run stops for every ego at once: one end time
    let t_end = run.outcomes.iter().map(|o| outcome_fields(o).3).fold(0.0, f64::max);
    let full = job.sample_seed.is_none();
    let mut r = CaseRecord {
        success: egos.iter().all(|e| e.success),
        driver_collision: egos.iter().any(|e| e.driver_collision),
        collided_with: egos
            .iter()
            .enumerate()
            .find_map(|(i, e)| e.collided_with.as_ref().map(|w| format!("ego {i}: {w}"))),
        t_end,
        strict_success: egos.iter().all(|e| e.strict_success),
        strict_driver_collision: egos.iter().any(|e| e.strict_driver_collision),
        impact_speed: egos.iter().filter_map(|e| e.impact_speed).reduce(f64::max),
        steps: run.samples.len(),
        mitigation_steps: run.samples.iter().filter(|s| s.modes.contains(&Mode::Mitigate)).count(),
        solve_times_s: if full { run.solve_times() } else { vec![] },
        solve_cpu_times_s: if full { run.cpu_times() } else { vec![] },
        inputs: if full {
            run.samples.iter().flat_map(|s| s.u.iter().copied()).collect()
        } else {
            vec![]
        },
        egos,
        ..CaseRecord::of_job(policies, job)
    };
    r.ran = (r.case == 0).then(|| Box::new(job.case.clone()));
    r.coop_run = (r.case == 0).then_some(run);
    Ok(r)
}

/// The campaign JSON of a plan's records, in any order (they are put into the plan's order:
/// model, protection, scenario, case). `wall_time_s` is the time the runs took. The records
/// are taken to be the plan's own, each once (as [`campaign`] makes them); records made
/// elsewhere go through [`merge`], which checks that.
pub fn aggregate(plan: &Plan, mut records: Vec<CaseRecord>, wall_time_s: f64) -> CampaignJson {
    let position = |r: &CaseRecord| {
        let pos = |v: Vec<String>, x: &str| v.iter().position(|s| s == x).unwrap_or(usize::MAX);
        (
            pos(plan.models.iter().map(|m| m.to_string()).collect(), &r.model),
            pos(plan.protections.iter().map(|p| p.to_string()).collect(), &r.protection),
            plan.scenarios.iter().position(|s| *s == r.scenario).unwrap_or(usize::MAX),
            r.case,
        )
    };
    records.sort_by_cached_key(position);
    let mut runs = vec![];
    for m in &plan.models {
        for p in &plan.protections {
            let (ms, ps) = (m.to_string(), p.to_string());
            let mine: Vec<&CaseRecord> = records.iter().filter(|c| c.model == ms && c.protection == ps).collect();
            let scenarios: Vec<ScenarioSummary> = plan
                .scenarios
                .iter()
                .map(|&id| {
                    let sel: Vec<&&CaseRecord> = mine.iter().filter(|c| c.scenario == id).collect();
                    let (n, s, d) = (
                        sel.len(),
                        sel.iter().filter(|c| c.success).count(),
                        sel.iter().filter(|c| c.driver_collision).count(),
                    );
                    let strict = sel.iter().filter(|c| c.strict_success).count();
                    ScenarioSummary {
                        id,
                        counts: Counts::of(n, s, d, strict),
                    }
                })
                .collect();
            let sum = |f: fn(&Counts) -> usize| scenarios.iter().map(|s| f(&s.counts)).sum::<usize>();
            let counts = Counts::of(
                sum(|c| c.cases),
                sum(|c| c.successes),
                sum(|c| c.driver_collisions),
                sum(|c| c.strict_successes),
            );
            runs.push(RunSummary {
                model: ms,
                protection: ps,
                q_driver: mine.first().map(|c| c.q_driver).unwrap_or(0.0),
                scenarios,
                counts,
            });
        }
    }
    CampaignJson {
        controller: plan.controller.to_string(),
        runs,
        wall_time_s,
        jobs: plan.jobs,
        solve_time: SolveTimes::of(records.iter().flat_map(|c| c.solve_times_s.iter().copied())),
        solve_cpu_time: SolveTimes::of(records.iter().flat_map(|c| c.solve_cpu_times_s.iter().copied())),
        cases: records,
        bound: vec![],
        interrupted: None,
        files: plan.files.clone(),
    }
}

/// The campaign JSON of records made elsewhere (streamed, one JSON Lines record per run) for
/// `plan`'s runs, in any order, as [`aggregate`] makes it once each record is known to be one
/// of the plan's runs, given once: a record of a model, protection mode, scenario or case the
/// plan does not run, or a second record of a run, is refused (it would be counted). When
/// some runs have no record the campaign is marked as [`CampaignJson::interrupted`] by
/// [`MISSING_RECORDS`], those runs counted in `not_run`, as a signal's would be: its counts
/// are of part of the plan.
pub fn merge(plan: &Plan, records: Vec<CaseRecord>, wall_time_s: f64) -> Result<CampaignJson, StudyError> {
    let jobs = JobList::of(plan)?;
    let key = |model: &str, protection: &str, scenario: u32, case: usize| (model.to_string(), protection.to_string(), scenario, case);
    let grid: HashMap<_, usize> = match &jobs {
        JobList::Grid(j) => j
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let f = &j.case.file;
                let k = key(
                    &f.model.to_string(),
                    &f.protection.to_string(),
                    j.scenario,
                    j.case.grid_index.unwrap_or(0),
                );
                (k, i)
            })
            .collect(),
        JobList::Sampled(_) => HashMap::new(),
    };
    let mut seen = vec![false; jobs.len()];
    for (k, r) in records.iter().enumerate() {
        let at = match &jobs {
            JobList::Grid(_) => grid.get(&key(&r.model, &r.protection, r.scenario, r.case)).copied(),
            JobList::Sampled(s) => s.position(&r.model, &r.protection, r.scenario, r.case),
        };
        let what = || {
            format!(
                "record {k} ({} model, protection {}, scenario {}, case {})",
                r.model, r.protection, r.scenario, r.case
            )
        };
        let Some(at) = at else {
            let list = |v: Vec<String>| v.join(",");
            return Err(StudyError::invalid(
                what(),
                format!(
                    "is not one of the plan's {} runs (models {}, protection {}, scenarios {}{}): a record of another study",
                    jobs.len(),
                    list(plan.models.iter().map(|m| m.to_string()).collect()),
                    list(plan.protections.iter().map(|p| p.to_string()).collect()),
                    list(plan.scenarios.iter().map(|s| s.to_string()).collect()),
                    plan.sample.map_or(String::new(), |s| format!(", {} sampled cases each", s.n)),
                ),
            ));
        };
        if std::mem::replace(&mut seen[at], true) {
            let first = records
                .iter()
                .position(|o| (o.scenario, o.case, &o.model, &o.protection) == (r.scenario, r.case, &r.model, &r.protection))
                .unwrap_or(k);
            return Err(StudyError::invalid(
                what(),
                format!("is given twice (record {first} is the same run): each run counts once"),
            ));
        }
    }
    let missing = seen.iter().filter(|s| !**s).count();
    let mut out = aggregate(plan, records, wall_time_s);
    out.interrupted = (missing > 0).then(|| Interruption {
        signal: MISSING_RECORDS.into(),
        not_run: missing,
    });
    Ok(out)
}

/// The runs of a plan, in its order: its grids' cases, or (with `sample`) cases drawn one at a
/// time.
#[derive(Clone, Debug)]
pub enum JobList {
    Grid(Vec<Job>),
    Sampled(Box<SampledJobs>),
}

impl JobList {
    pub fn of(plan: &Plan) -> Result<JobList, StudyError> {
        Ok(match plan.sample {
            None => JobList::Grid(plan.jobs()?),
            Some(_) => JobList::Sampled(Box::new(SampledJobs::new(plan)?)),
        })
    }

    pub fn len(&self) -> usize {
        match self {
            JobList::Grid(j) => j.len(),
            JobList::Sampled(s) => s.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Run `i` of the plan (0 ≤ i < len).
    pub fn job(&self, i: usize) -> Result<Job, StudyError> {
        match self {
            JobList::Grid(j) => j
                .get(i)
                .cloned()
                .ok_or_else(|| StudyError::invalid(format!("job {i}"), format!("the plan has {} runs", j.len()))),
            JobList::Sampled(s) => s.job(i),
        }
    }
}

/// Run the plan (APF+MPC or HJ) in parallel and aggregate; without the bound (see
/// [`crate::bound::bound`]). Once [`Plan::interrupt`] is set no new run starts, and the
/// campaign is that of the runs that ended, the others counted in
/// [`CampaignJson::interrupted`].
pub fn campaign(plan: &Plan) -> Result<CampaignJson, StudyError> {
    let jobs = JobList::of(plan)?;
    let policies = Policies::load(plan)?;
    let bar = ecam_batch::progress_bar(plan.progress, jobs.len(), "cases");
    let t0 = Instant::now();
    let index: Vec<usize> = (0..jobs.len()).collect();
    let (runs, interrupted) = plan.par_map(&index, &bar, |&i| run_case(&policies, &jobs.job(i)?))?;
    let wall = t0.elapsed().as_secs_f64();
    let mut out = aggregate(plan, runs.into_iter().collect::<Result<_, _>>()?, wall);
    out.interrupted = interrupted;
    Ok(out)
}

impl CampaignJson {
    /// Read the JSON of an earlier `ecam campaign --json` given as `flag`; one whose runs a
    /// signal cut short is refused (its counts are not the plan's).
    pub fn read(flag: &str, path: &std::path::Path) -> Result<CampaignJson, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|e| StudyError::path(flag, path, e.to_string()))?;
        let c: CampaignJson = serde_json::from_str(&text)
            .map_err(|e| StudyError::path(flag, path, format!("not the JSON of `ecam campaign --json`: {e}")))?;
        c.check_complete(flag, path)?;
        Ok(c)
    }

    /// An error naming `flag` and `path` when a signal stopped this campaign before all its
    /// runs ended.
    pub fn check_complete(&self, flag: &str, path: &std::path::Path) -> Result<(), StudyError> {
        match &self.interrupted {
            Some(i) if i.not_run > 0 => Err(StudyError::path(
                flag,
                path,
                format!(
                    "the campaign was interrupted by {}; run it again in full",
                    i.what_ran(self.cases.len(), "runs")
                ),
            )),
            _ => Ok(()),
        }
    }

    /// The run of a model and protection mode.
    pub fn run(&self, model: &str, protection: &str) -> Option<&RunSummary> {
        self.runs.iter().find(|r| r.model == model && r.protection == protection)
    }

    /// The controller that ran, as the tables and messages name it ("MPC", "HJ controller").
    pub fn controller_name(&self) -> &'static str {
        match self.controller.as_str() {
            "hj" => "HJ controller",
            _ => "MPC",
        }
    }

    /// Whether some of its cases ran cooperatively (their `cooperative` vehicles as egos).
    pub fn is_cooperative(&self) -> bool {
        !cooperative_ids(&self.cases).is_empty()
    }

    /// The scenario ids of the campaign, in its order.
    pub fn scenario_ids(&self) -> Vec<u32> {
        self.runs
            .first()
            .map(|r| r.scenarios.iter().map(|s| s.id).collect())
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecam_core::sim::bound::BoundRule;

    /// The plan of the unicycle with protection on over `scenarios`.
    fn unicycle_on(scenarios: Vec<u32>) -> Plan {
        Plan {
            models: vec![ecam_core::model::ModelKind::Unicycle],
            protections: vec![ecam_core::scenario::Protection::On],
            scenarios,
            ..Plan::default()
        }
    }

    fn record(scenario: u32, case: usize, success: bool, times: &[f64]) -> CaseRecord {
        CaseRecord {
            scenario,
            case,
            model: "unicycle".into(),
            protection: "on".into(),
            q_driver: 3.0,
            success,
            driver_collision: !success,
            collided_with: (!success).then(|| "obstacle 0".into()),
            t_end: 0.5,
            strict_success: success,
            strict_driver_collision: !success,
            impact_speed: (!success).then_some(10.0),
            steps: times.len(),
            mitigation_steps: 0,
            params: vec![],
            replay: String::new(),
            solve_times_s: times.to_vec(),
            solve_cpu_times_s: times.to_vec(),
            run: None,
            inputs: vec![],
            egos: vec![],
            coop_run: None,
            ran: None,
        }
    }

    /// A cooperative record is of all its egos: what the first colliding ego hit (prefixed
    /// with the ego), a driver-position collision when any ego's is, the highest impact speed,
    /// the run's end time; an ego whose run the others' collision stopped has no success and
    /// nothing hit. Scenario 3 cooperative (`networks/highway-2lane/scenario-3-cooperative.toml`):
    /// unicycle, protection off, case 22 (the egos collide, a driver zone hit) and bicycle,
    /// protection on, case 19 (ego 0 hits the still car, ego 1 is stopped).
    #[test]
    fn a_cooperative_record_is_of_all_its_egos() {
        use ecam_core::model::ModelKind;
        use ecam_core::scenario::Protection;
        let networks = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks");
        let file = networks.join("highway-2lane/scenario-3-cooperative.toml");
        let record = |model, protection, case: usize| {
            let plan = Plan {
                networks: networks.clone(),
                models: vec![model],
                protections: vec![protection],
                ..Plan::default()
            }
            .with_files(vec![file.clone()]);
            let job = plan.jobs().expect("jobs").swap_remove(case);
            assert!(job.cooperative);
            run_case(&Policies::Mpc, &job).expect("runs")
        };
        let highest = |r: &CaseRecord| r.egos.iter().filter_map(|e| e.impact_speed).fold(f64::NEG_INFINITY, f64::max);
        let r = record(ModelKind::Unicycle, Protection::Off, 22);
        assert_eq!(r.egos.len(), 2);
        assert_eq!(r.collided_with.as_deref(), Some("ego 0: ego 1"), "{r:?}");
        assert_eq!(r.egos[1].collided_with.as_deref(), Some("ego 0"));
        assert!(r.driver_collision && r.egos.iter().any(|e| e.driver_collision), "{:?}", r.egos);
        assert_eq!(r.impact_speed, Some(highest(&r)));
        assert!(!r.success && !r.strict_success && r.t_end > 0.0);
        assert_eq!(r.steps, r.solve_times_s.len());
        assert_eq!(r.solve_cpu_times_s.len(), r.steps, "every step's CPU time");
        let r = record(ModelKind::Bicycle, Protection::On, 19);
        assert_eq!(r.collided_with.as_deref(), Some("ego 0: obstacle 0"), "{r:?}");
        let stopped = &r.egos[1];
        assert!(
            !stopped.success && stopped.collided_with.is_none() && stopped.impact_speed.is_none(),
            "{stopped:?}"
        );
        assert_eq!((r.egos[0].source, stopped.source), (None, Some(1)));
        assert!(!r.driver_collision && r.egos.iter().all(|e| !e.driver_collision));
        assert_eq!(r.impact_speed, r.egos[0].impact_speed);
        assert!(r.coop_run.is_none() && r.run.is_none(), "no trajectory kept but for case 0");
    }

    /// The record of case 0 keeps the case as it ran with its trajectory (the report plots it:
    /// the profile's footprint, not the file's), and its replay names every setting of the run.
    #[test]
    fn case_zero_keeps_the_case_it_ran_for_the_plots() {
        let networks = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks");
        let profile = ecam_core::scenario::Profile::named(&networks, "paper").expect("the paper profile");
        let plan = Plan {
            networks,
            profile: Some(profile.clone()),
            overrides: vec![("sim.t_max".into(), 0.3), ("sim.strict_until".into(), 0.3)],
            ..unicycle_on(vec![1])
        };
        let jobs = plan.jobs().expect("jobs");
        let r = run_case(&Policies::Mpc, &jobs[0]).expect("runs");
        let ran = r.ran.as_ref().expect("case 0 keeps its case");
        assert_eq!((ran.file.ego.length, ran.profile.as_deref()), (profile.length, Some("paper")));
        assert!(r.run.is_some());
        assert!(
            r.replay
                .contains("--protection on --q 3 --qp auto --set sim.t_max=0.3 --set sim.strict_until=0.3 --profile paper"),
            "{}",
            r.replay
        );
        let r = run_case(&Policies::Mpc, &jobs[1]).expect("runs");
        assert!(r.ran.is_none() && r.run.is_none(), "case 1 keeps neither");
    }

    /// Records arriving in any order (streamed) give the campaign JSON of the plan's order; a
    /// campaign whose every run ends at t = 0 has no solve-time statistic (no NaN, no null).
    #[test]
    fn aggregation_is_order_free_and_has_no_statistic_without_steps() {
        let plan = unicycle_on(vec![2, 1]);
        let recs = vec![
            record(1, 1, false, &[0.004]),
            record(2, 0, true, &[0.001, 0.002]),
            record(1, 0, true, &[0.003]),
        ];
        let a = aggregate(&plan, recs.clone(), 1.0);
        let b = aggregate(&plan, recs.into_iter().rev().collect(), 1.0);
        let text = |c: &CampaignJson| serde_json::to_string(c).expect("json");
        assert_eq!(text(&a), text(&b));
        let order: Vec<(u32, usize)> = a.cases.iter().map(|c| (c.scenario, c.case)).collect();
        assert_eq!(order, [(2, 0), (1, 0), (1, 1)]);
        assert_eq!((a.runs[0].counts.successes, a.runs[0].counts.cases), (2, 3));
        assert_eq!(a.runs[0].scenarios[1].counts.driver_collisions, 1);
        assert_eq!(a.solve_time.as_ref().map(|s| (s.steps, s.median_ms)), Some((4, 2.5)));
        // the JSON round-trips (the records are what a stream would carry)
        let back: CampaignJson = serde_json::from_str(&text(&a)).expect("parses");
        assert_eq!(text(&back), text(&a));
        let none = aggregate(&plan, vec![record(1, 0, false, &[])], 0.0);
        assert!(none.solve_time.is_none());
        let json = text(&none);
        assert!(!json.contains("null") && !json.contains("median"), "{json}");
    }

    /// Records merged from elsewhere are each one of the plan's runs, given once: a second
    /// record of a run, or one of a model, protection mode, scenario or case the plan does not
    /// run, is refused, naming the record; a set that misses runs is marked as interrupted
    /// (the counts are of part of the plan), one that covers them all is not. The same for a
    /// sampled plan, whose cases are the sample's indices.
    #[test]
    fn merged_records_are_the_plans_runs_each_once() {
        let networks = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks");
        let plan = Plan {
            networks,
            ..unicycle_on(vec![4])
        };
        let all = |n: usize| (0..n).map(|i| record(4, i, true, &[0.001])).collect::<Vec<_>>();
        let err = |recs: Vec<CaseRecord>, p: &Plan| merge(p, recs, 0.0).expect_err("refused").to_string();
        let twice = err(
            vec![record(4, 0, true, &[]), record(4, 0, true, &[]), record(4, 1, true, &[])],
            &plan,
        );
        assert!(
            twice.contains("record 1 (unicycle model, protection on, scenario 4, case 0): is given twice (record 0"),
            "{twice}"
        );
        let mut bicycle = record(4, 0, true, &[]);
        bicycle.model = "bicycle".into();
        let mut off = record(4, 1, true, &[]);
        off.protection = "off".into();
        for (r, what) in [
            (bicycle, "record 1 (bicycle model, protection on, scenario 4, case 0)"),
            (off, "record 1 (unicycle model, protection off, scenario 4, case 1)"),
            (
                record(2, 0, true, &[]),
                "record 1 (unicycle model, protection on, scenario 2, case 0)",
            ),
            (
                record(4, 24, true, &[]),
                "record 1 (unicycle model, protection on, scenario 4, case 24)",
            ),
        ] {
            let e = err(vec![record(4, 0, true, &[]), r], &plan);
            assert!(
                e.contains(what) && e.contains("is not one of the plan's 24 runs (models unicycle, protection on, scenarios 4)"),
                "{e}"
            );
        }
        let whole = merge(&plan, all(24), 1.0).expect("merged");
        assert_eq!((whole.interrupted.clone(), whole.runs[0].counts.cases), (None, 24));
        let part = merge(&plan, all(21), 1.0).expect("merged");
        let i = part.interrupted.clone().expect("marked as interrupted");
        assert_eq!((i.signal.as_str(), i.not_run, part.runs[0].counts.cases), (MISSING_RECORDS, 3, 21));
        assert!(part.check_complete("--campaign", "c.json".as_ref()).is_err());
        let sampled = Plan {
            sample: Some(crate::plan::Sampling { n: 3, seed: 1 }),
            ..plan.clone()
        };
        assert!(merge(&sampled, all(3), 0.0).expect("merged").interrupted.is_none());
        let e = err(all(4), &sampled);
        assert!(
            e.contains("case 3): is not one of the plan's 3 runs") && e.contains("3 sampled cases each"),
            "{e}"
        );
    }

    /// The report gives the impact speeds of each protection mode's collisions and draws
    /// their distributions.
    #[test]
    fn the_report_gives_and_draws_the_impact_speeds() {
        let mut plan = unicycle_on(vec![1]);
        plan.protections.push(ecam_core::scenario::Protection::Off);
        let mut off = record(1, 0, false, &[0.001]);
        off.protection = "off".into();
        off.impact_speed = Some(4.0);
        let recs = vec![record(1, 0, false, &[0.001]), record(1, 1, true, &[0.001]), off];
        let c = aggregate(&plan, recs, 1.0);
        let dir = std::env::temp_dir().join(format!("ecam-impact-report-{}", std::process::id()));
        let md = crate::report::write_report(&dir, &c, "test", &[]).expect("report");
        let text = std::fs::read_to_string(md).expect("report.md");
        assert!(
            text.contains("protection on: 1 collisions, median 10.0 m/s") && text.contains("protection off: 1 collisions, median 4.0 m/s"),
            "{text}"
        );
        assert!(dir.join("impact-unicycle.png").is_file());
        std::fs::remove_dir_all(&dir).expect("cleanup");
    }

    /// What the controller missed, by each rule: the avoidable cases of the rule it did not
    /// solve by that rule, nothing else.
    #[test]
    fn missed_cases_are_the_avoidable_ones_failed_by_the_same_rule() {
        let plan = unicycle_on(vec![1, 2]);
        let mut paper_only = record(1, 0, true, &[0.001]);
        paper_only.strict_success = false;
        let recs = vec![
            paper_only,
            record(1, 1, false, &[0.001]),
            record(2, 0, true, &[0.001]),
            record(2, 1, false, &[0.001]),
        ];
        let c = aggregate(&plan, recs, 1.0);
        let b = BoundSummary {
            model: "unicycle".into(),
            avoidable: vec![(1, 0), (1, 1), (2, 0)],
            protectable: vec![(2, 1)],
            cases: 4,
            search_time_s: 0.0,
            strict_avoidable: vec![(1, 0), (2, 0)],
            strict_search_time_s: 0.0,
        };
        let keys = |rule| -> Vec<(u32, usize)> {
            crate::bound::missed(&c, &b, rule, "on")
                .iter()
                .map(|x| (x.scenario, x.case))
                .collect()
        };
        assert_eq!(keys(BoundRule::Paper), [(1, 1)]);
        assert_eq!(keys(BoundRule::Strict), [(1, 0)]);
        assert!(crate::bound::missed(&c, &b, BoundRule::Paper, "off").is_empty());
    }
}
