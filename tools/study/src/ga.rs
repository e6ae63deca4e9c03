//! GA+APF on the campaign's cases (paper section IV.B, Table 3), beside APF+MPC with
//! protection on, measured in the same run.
//!
//! Per case, NSGA-II (crate `ecam-ga`, docs/ga.md) tunes the obstacle weights, the road weight
//! and the driver charge Q within a budget per case (wall clock, the paper's 60 s, or an exact
//! evaluation count), chooses one member of its final front by a fixed rule, and the case's
//! outcome is the closed loop of that choice. Cases run in parallel (`jobs`); the budget is
//! per case, so with J jobs on J cores each case has about one core for its budget.

use crate::campaign::{self, outcome_fields, CampaignJson};
use crate::error::StudyError;
use crate::plan::{case_settings, ControllerKind, Job, Plan};
use crate::stats::{mean, percent};
use ecam_core::scenario::Protection;
use ecam_ga::apf::{self, ApfParams, GaApfConfig};
use ecam_ga::nsga2::{Budget, Config};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// The GA's settings (`ecam campaign --controller ga` flags).
#[derive(Clone, Debug, PartialEq)]
pub struct GaSettings {
    /// Wall-clock budget per case (s).
    pub budget_s: f64,
    /// Evaluation budget per case (replaces the wall clock: exactly reproducible).
    pub evals: Option<usize>,
    pub seed: u64,
    /// Population size (even, >= 4).
    pub pop: usize,
}

impl Default for GaSettings {
    fn default() -> Self {
        GaSettings {
            budget_s: 60.0,
            evals: None,
            seed: 0,
            pop: 16,
        }
    }
}

impl GaSettings {
    /// The GA+APF configuration; errors name the flag.
    pub fn config(&self) -> Result<GaApfConfig, StudyError> {
        let budget = match self.evals {
            Some(0) => return Err(StudyError::invalid("--ga-evals 0", "must be at least 1")),
            Some(n) => Budget::evaluations(n),
            None => {
                if !(self.budget_s >= 0.0 && self.budget_s.is_finite()) {
                    return Err(StudyError::invalid(
                        format!("--budget-s {}", self.budget_s),
                        "must be a finite time >= 0 s",
                    ));
                }
                Budget::wall_clock(Duration::from_secs_f64(self.budget_s))
            }
        };
        if self.pop < 4 || self.pop % 2 != 0 {
            return Err(StudyError::invalid(format!("--ga-pop {}", self.pop), "must be even and >= 4"));
        }
        Ok(GaApfConfig {
            nsga: Config {
                pop_size: self.pop,
                seed: self.seed,
                ..Config::default()
            },
            budget,
            ..GaApfConfig::default()
        })
    }

    /// "64 closed-loop evaluations per case" or "60 s wall clock per case".
    pub fn describe(&self) -> String {
        match self.evals {
            Some(n) => format!("{n} closed-loop evaluations per case"),
            None => format!("{} s wall clock per case", self.budget_s),
        }
    }
}

/// The seed of one case: the run's seed mixed with (scenario, case), so every case has its own
/// stream and replays alone with the same flags.
pub fn case_seed(seed: u64, scenario: u32, case: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((scenario as u64) << 32 | case as u64)
}

/// One case's GA+APF result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GaCase {
    pub scenario: u32,
    pub case: usize,
    pub model: String,
    pub seed: u64,
    pub success: bool,
    pub driver_collision: bool,
    pub collided_with: Option<String>,
    pub t_end: f64,
    pub chosen: ApfParams,
    /// [f1, f2] of the chosen member as the GA evaluated it (online view).
    pub objectives: Vec<f64>,
    /// The chosen member's violation as evaluated (0 free, 1 collision, 2 driver zone).
    pub evaluated_violation: f64,
    pub front_size: usize,
    pub evaluations: usize,
    pub generations: usize,
    pub ga_time_s: f64,
    pub final_run_s: f64,
    /// The case's `--set` and `--profile` flags ("" for none; compared when the GA campaign is
    /// a `--baseline`).
    #[serde(default)]
    pub settings: String,
}

/// One model's GA+APF results beside APF+MPC with protection on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GaSummary {
    pub model: String,
    pub cases: usize,
    pub successes: usize,
    pub driver_collisions: usize,
    pub success_rate: f64,
    pub driver_collision_rate: f64,
    pub mpc_on_successes: usize,
    pub mpc_on_driver_collisions: usize,
    pub mpc_on_success_rate: f64,
    pub mpc_on_driver_collision_rate: f64,
    pub evaluations_mean: f64,
    pub evaluations_min: usize,
    pub evaluations_max: usize,
    pub generations_mean: f64,
    pub ga_time_mean_s: f64,
    pub ga_time_max_s: f64,
    /// Cases whose chosen member's evaluated outcome class (free / collision / driver zone,
    /// in the GA's online view without input schedules) differs from the true closed loop's.
    pub evaluated_differs: usize,
    /// Per scenario: (id, cases, GA successes, GA driver collisions, APF+MPC-on successes,
    /// APF+MPC-on driver collisions).
    pub scenarios: Vec<(u32, usize, usize, usize, usize, usize)>,
}

/// The GA campaign JSON (`ecam campaign --controller ga --json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GaCampaign {
    pub budget: String,
    pub seed: u64,
    pub pop: usize,
    pub jobs: usize,
    pub wall_time_s: f64,
    pub summaries: Vec<GaSummary>,
    pub cases: Vec<GaCase>,
    /// Its scenario files of one's own (`--file`); absent for the paper's scenarios.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<std::path::PathBuf>,
    /// Set when a signal stopped the GA: how many of its cases did not run (the summaries
    /// are of the others; the APF+MPC comparison is whole). Absent for a campaign that ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<crate::plan::Interruption>,
}

/// GA+APF on one case (set to its model).
pub fn run_case(job: &Job, cfg: &GaApfConfig, seed: u64) -> Result<GaCase, StudyError> {
    let c = &job.case;
    let mut cfg = cfg.clone();
    let k = c.grid_index.unwrap_or(0);
    cfg.nsga.seed = case_seed(seed, job.scenario, k);
    let r = apf::run_case(c, &cfg)?;
    let (success, driver_collision, collided_with, t_end) = outcome_fields(r.outcome());
    Ok(GaCase {
        scenario: job.scenario,
        case: k,
        model: c.file.model.to_string(),
        seed: cfg.nsga.seed,
        success,
        driver_collision,
        collided_with,
        t_end,
        chosen: r.chosen.params.clone(),
        objectives: r.chosen.objectives.clone(),
        evaluated_violation: r.chosen.violation,
        front_size: r.front.len(),
        evaluations: r.evaluations,
        generations: r.generations,
        ga_time_s: r.ga_time_s,
        final_run_s: r.final_run_s,
        settings: case_settings(c).trim_start().to_string(),
    })
}

/// The GA's runs of a plan: every case of its scenarios for each model (the protection mode
/// does not apply: Q is one of the genes).
pub fn jobs(plan: &Plan) -> Result<Vec<Job>, StudyError> {
    plan.validate()?;
    let base = plan.cases()?;
    Ok(plan
        .models
        .iter()
        .flat_map(|&m| {
            base.iter()
                .map(move |(id, c)| Job::new(*id, c.clone().with_model(m), None, plan.cooperative))
        })
        .collect())
}

/// The APF+MPC plan the GA is compared with: the same cases, protection on.
pub fn mpc_plan(plan: &Plan) -> Plan {
    Plan {
        protections: vec![Protection::On],
        controller: ControllerKind::Mpc,
        ..plan.clone()
    }
}

/// The GA campaign JSON of the GA's case records and the APF+MPC comparison run.
pub fn aggregate(plan: &Plan, ga: &GaSettings, cases: Vec<GaCase>, mpc: &CampaignJson, wall_time_s: f64) -> GaCampaign {
    let mut summaries = vec![];
    for m in &plan.models {
        let ms = m.to_string();
        let sel: Vec<&GaCase> = cases.iter().filter(|c| c.model == ms).collect();
        let n = sel.len();
        let s = sel.iter().filter(|c| c.success).count();
        let d = sel.iter().filter(|c| c.driver_collision).count();
        let on = mpc.run(&ms, "on");
        let scenarios = plan
            .scenarios
            .iter()
            .map(|&id| {
                let sc: Vec<&&GaCase> = sel.iter().filter(|c| c.scenario == id).collect();
                let m = on.and_then(|r| r.scenarios.iter().find(|s| s.id == id));
                (
                    id,
                    sc.len(),
                    sc.iter().filter(|c| c.success).count(),
                    sc.iter().filter(|c| c.driver_collision).count(),
                    m.map(|m| m.counts.successes).unwrap_or(0),
                    m.map(|m| m.counts.driver_collisions).unwrap_or(0),
                )
            })
            .collect();
        let class = |c: &GaCase| {
            if c.success {
                0.0
            } else if c.driver_collision {
                2.0
            } else {
                1.0
            }
        };
        summaries.push(GaSummary {
            model: ms.clone(),
            cases: n,
            successes: s,
            driver_collisions: d,
            success_rate: percent(s, n),
            driver_collision_rate: percent(d, n),
            mpc_on_successes: on.map(|r| r.counts.successes).unwrap_or(0),
            mpc_on_driver_collisions: on.map(|r| r.counts.driver_collisions).unwrap_or(0),
            mpc_on_success_rate: on.map(|r| r.counts.success_rate).unwrap_or(f64::NAN),
            mpc_on_driver_collision_rate: on.map(|r| r.counts.driver_collision_rate).unwrap_or(f64::NAN),
            evaluations_mean: mean(sel.iter().map(|c| c.evaluations as f64), n),
            evaluations_min: sel.iter().map(|c| c.evaluations).min().unwrap_or(0),
            evaluations_max: sel.iter().map(|c| c.evaluations).max().unwrap_or(0),
            generations_mean: mean(sel.iter().map(|c| c.generations as f64), n),
            ga_time_mean_s: mean(sel.iter().map(|c| c.ga_time_s), n),
            ga_time_max_s: sel.iter().map(|c| c.ga_time_s).fold(0.0, f64::max),
            evaluated_differs: sel.iter().filter(|c| c.evaluated_violation != class(c)).count(),
            scenarios,
        });
    }
    GaCampaign {
        budget: ga.describe(),
        seed: ga.seed,
        pop: ga.pop,
        jobs: plan.jobs,
        wall_time_s,
        summaries,
        cases,
        files: plan.files.clone(),
        interrupted: None,
    }
}

/// Run GA+APF on the plan's cases and models, and APF+MPC with protection on beside it. Once
/// [`Plan::interrupt`] is set no new GA case starts ([`GaCampaign::interrupted`]); the APF+MPC
/// run, seconds long, ends whole.
pub fn campaign(plan: &Plan, ga: &GaSettings) -> Result<(GaCampaign, CampaignJson), StudyError> {
    let cfg = ga.config()?;
    let jobs = jobs(plan)?;
    let bar = ecam_batch::progress_bar(plan.progress, jobs.len(), "GA+APF cases");
    let t0 = Instant::now();
    let (results, interrupted) = plan.par_map(&jobs, &bar, |job| run_case(job, &cfg, ga.seed))?;
    let wall = t0.elapsed().as_secs_f64();
    let cases: Vec<GaCase> = results.into_iter().collect::<Result<_, _>>()?;
    let mpc = campaign::campaign(&Plan {
        interrupt: ecam_batch::Interrupt::default(),
        ..mpc_plan(plan)
    })?;
    let mut out = aggregate(plan, ga, cases, &mpc, wall);
    out.interrupted = interrupted;
    Ok((out, mpc))
}
