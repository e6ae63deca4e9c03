//! The Monte Carlo study's figures: every rate with its 95 % Wilson interval, per scenario and
//! overall, the grid study's beside them. The JSON holds nothing that depends on the clock or
//! on the workers (no wall time, no solve times), so that equal seeds give the same bytes
//! wherever the cases ran.

use crate::campaign::{self, CampaignJson, CaseRecord, RunSummary};
use crate::error::StudyError;
use crate::plan::{Interruption, Plan, Sampling};
use crate::stats::{percent, wilson95};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// `count` of `cases`, in percent, with its 95 % Wilson interval (percent).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub count: usize,
    pub cases: usize,
    pub percent: f64,
    pub ci95: [f64; 2],
}

impl Rate {
    pub fn of(count: usize, cases: usize) -> Rate {
        Rate {
            count,
            cases,
            percent: percent(count, cases),
            ci95: wilson95(count, cases),
        }
    }

    /// "40.62 % [33.93, 47.69] (78/192)".
    pub fn text(&self) -> String {
        format!(
            "{:.2} % [{:.2}, {:.2}] ({}/{})",
            self.percent, self.ci95[0], self.ci95[1], self.count, self.cases
        )
    }
}

/// Success and driver-position collisions of one set of cases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    pub success: Rate,
    pub driver_collisions: Rate,
}

impl Rates {
    fn of(cases: usize, successes: usize, driver_collisions: usize) -> Rates {
        Rates {
            success: Rate::of(successes, cases),
            driver_collisions: Rate::of(driver_collisions, cases),
        }
    }
}

/// One scenario: the sampled cases' rates and the grid's.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScenarioRates {
    pub id: u32,
    pub sampled: Rates,
    pub grid: Rates,
}

/// One model and protection mode.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunRates {
    pub model: String,
    pub protection: String,
    pub q_driver: f64,
    pub sampled: Rates,
    pub grid: Rates,
    pub scenarios: Vec<ScenarioRates>,
}

/// The Monte Carlo campaign JSON (`ecam campaign --sample N --json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MonteCarloJson {
    pub controller: String,
    pub sample: Sampling,
    pub runs: Vec<RunRates>,
    /// Every sampled run (in the plan's order; no solve times).
    pub cases: Vec<CaseRecord>,
    /// Set when a signal stopped the sampling: the sampled runs that did not run (the sampled
    /// rates are of the others; the grid's are whole). Absent for a study that ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interruption>,
    /// The scenario files of a study of one's own (`--file`); absent for the paper's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<std::path::PathBuf>,
}

fn run_rates(r: &RunSummary) -> Rates {
    Rates::of(r.counts.cases, r.counts.successes, r.counts.driver_collisions)
}

/// The Monte Carlo JSON of a sampled campaign beside the grid campaign of the same plan.
pub fn monte_carlo(sampled: CampaignJson, grid: &CampaignJson, sample: Sampling) -> MonteCarloJson {
    let runs = sampled
        .runs
        .iter()
        .map(|r| {
            let g = grid.run(&r.model, &r.protection);
            let scenarios = r
                .scenarios
                .iter()
                .map(|s| {
                    let gs = g.and_then(|g| g.scenarios.iter().find(|x| x.id == s.id));
                    ScenarioRates {
                        id: s.id,
                        sampled: Rates::of(s.counts.cases, s.counts.successes, s.counts.driver_collisions),
                        grid: gs.map_or(Rates::of(0, 0, 0), |x| {
                            Rates::of(x.counts.cases, x.counts.successes, x.counts.driver_collisions)
                        }),
                    }
                })
                .collect();
            RunRates {
                model: r.model.clone(),
                protection: r.protection.clone(),
                q_driver: r.q_driver,
                sampled: run_rates(r),
                grid: g.map_or(Rates::of(0, 0, 0), run_rates),
                scenarios,
            }
        })
        .collect();
    MonteCarloJson {
        controller: sampled.controller,
        sample,
        runs,
        cases: sampled.cases,
        interrupted: sampled.interrupted,
        files: sampled.files,
    }
}

impl MonteCarloJson {
    /// One line per model and protection mode (what `ecam campaign --sample` prints).
    pub fn summary_lines(&self) -> Vec<String> {
        self.runs
            .iter()
            .map(|r| {
                format!(
                    "{} model, protection {}: success {} (grid {}), driver-position collisions {} (grid {})",
                    r.model,
                    r.protection,
                    r.sampled.success.text(),
                    r.grid.success.text(),
                    r.sampled.driver_collisions.text(),
                    r.grid.driver_collisions.text()
                )
            })
            .collect()
    }
}

/// The Monte Carlo study of `plan` (which has `sample`): its sampled campaign and its grid
/// campaign (the same plan without `sample`), run here in parallel; the wall time of both.
/// [`Plan::interrupt`] stops the sampled campaign only: the grid's, seconds long, ends whole.
pub fn run(plan: &Plan) -> Result<(MonteCarloJson, f64), StudyError> {
    let sample = plan
        .sample
        .ok_or_else(|| StudyError::invalid("--sample", "the plan samples no cases"))?;
    let t0 = Instant::now();
    let grid = campaign::campaign(&Plan {
        sample: None,
        interrupt: ecam_batch::Interrupt::default(),
        ..plan.clone()
    })?;
    let sampled = campaign::campaign(plan)?;
    Ok((monte_carlo(sampled, &grid, sample), t0.elapsed().as_secs_f64()))
}
