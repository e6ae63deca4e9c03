//! `ecam campaign --controller ga`: the GA+APF baseline (paper section IV.B, Table 3) on the
//! campaign's cases, beside APF+MPC with protection on, measured in the same run.
//!
//! Per case, NSGA-II (crate `ecam-ga`, docs/ga.md) tunes the obstacle weights, the road weight
//! and the driver charge Q within a budget per case (wall clock, the paper's 60 s, or an exact
//! evaluation count), chooses one member of its final front by a fixed rule, and the case's
//! outcome is the closed loop of that choice. Cases run in parallel (`--jobs`); the budget is
//! per case, so with J jobs on J cores each case has about one core for its budget.

use crate::campaign::{self, Plan};
use ecam_core::scenario::Case;
use ecam_core::sim::{Hit, Outcome};
use ecam_ga::apf::{self, ApfParams, GaApfConfig};
use ecam_ga::nsga2::{Budget, Config};
use rayon::prelude::*;
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// The paper's Table 3 (unicycle, %): GA+APF success and driver-position collision rate.
pub const PAPER_GA: [f64; 2] = [48.95, 1.04];
/// The paper's Table 3 (unicycle, %): APF+MPC with protection on.
pub const PAPER_MPC_ON: [f64; 2] = [56.71, 6.24];

/// The GA flags of `ecam campaign`.
#[derive(Clone, Debug)]
pub struct GaArgs {
    /// Wall-clock budget per case (s).
    pub budget_s: f64,
    /// Evaluation budget per case (replaces the wall clock: exactly reproducible).
    pub evals: Option<usize>,
    pub seed: u64,
    pub pop: usize,
}

impl GaArgs {
    fn config(&self) -> Result<GaApfConfig, String> {
        let budget = match self.evals {
            Some(0) => return Err("--ga-evals 0: must be at least 1".into()),
            Some(n) => Budget::evaluations(n),
            None => {
                if !(self.budget_s >= 0.0 && self.budget_s.is_finite()) {
                    return Err(format!("--budget-s {}: must be a finite time >= 0 s", self.budget_s));
                }
                Budget::wall_clock(Duration::from_secs_f64(self.budget_s))
            }
        };
        if self.pop < 4 || self.pop % 2 != 0 {
            return Err(format!("--ga-pop {}: must be even and >= 4", self.pop));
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
    fn describe(&self) -> String {
        match self.evals {
            Some(n) => format!("{n} closed-loop evaluations per case"),
            None => format!("{} s wall clock per case", self.budget_s),
        }
    }
}

/// The seed of one case: `--seed` mixed with (scenario, case), so every case has its own
/// stream and replays alone with the same flags.
pub fn case_seed(seed: u64, scenario: u32, case: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((scenario as u64) << 32 | case as u64)
}

/// One case's GA+APF result.
#[derive(Clone, Debug, Serialize)]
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
}

#[derive(Clone, Debug, Serialize)]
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

#[derive(Clone, Debug, Serialize)]
pub struct GaCampaign {
    pub budget: String,
    pub seed: u64,
    pub pop: usize,
    pub jobs: usize,
    pub wall_time_s: f64,
    pub summaries: Vec<GaSummary>,
    pub cases: Vec<GaCase>,
}

fn hit_name(h: &Hit) -> String {
    match h {
        Hit::Obstacle { index } => format!("obstacle {index}"),
        Hit::Road { index } => format!("road boundary {index}"),
        Hit::Ego { index } => format!("ego {index}"),
    }
}

fn one(id: u32, c: &Case, cfg: &GaApfConfig, seed: u64) -> Result<GaCase, String> {
    let mut cfg = cfg.clone();
    let k = c.grid_index.unwrap_or(0);
    cfg.nsga.seed = case_seed(seed, id, k);
    let r = apf::run_case(c, &cfg).map_err(|e| e.to_string())?;
    let (success, driver, with, t_end) = match r.outcome() {
        Outcome::Success { t_end, .. } => (true, false, None, *t_end),
        Outcome::Collision { t, with, driver_zone, .. } => (false, *driver_zone, Some(hit_name(with)), *t),
        Outcome::Stopped { t } => (false, false, None, *t),
    };
    Ok(GaCase {
        scenario: id,
        case: k,
        model: c.file.model.to_string(),
        seed: cfg.nsga.seed,
        success,
        driver_collision: driver,
        collided_with: with,
        t_end,
        chosen: r.chosen.params.clone(),
        objectives: r.chosen.objectives.clone(),
        evaluated_violation: r.chosen.violation,
        front_size: r.front.len(),
        evaluations: r.evaluations,
        generations: r.generations,
        ga_time_s: r.ga_time_s,
        final_run_s: r.final_run_s,
    })
}

fn pct(n: usize, d: usize) -> f64 {
    100.0 * n as f64 / d.max(1) as f64
}

/// Run GA+APF on the plan's cases and models, and APF+MPC with protection on beside it.
pub fn run(plan: &Plan, args: &GaArgs) -> Result<(GaCampaign, campaign::CampaignJson), String> {
    let cfg = args.config()?;
    let base = plan.cases()?;
    let jobs: Vec<(u32, Case)> = plan
        .models
        .iter()
        .flat_map(|&m| base.iter().map(move |(id, c)| (*id, c.clone().with_model(m))))
        .collect();
    let (pb, pool) = campaign::progress_and_pool(plan, jobs.len(), "GA+APF cases")?;
    let t0 = Instant::now();
    let results: Vec<Result<GaCase, String>> = pool.install(|| {
        jobs.par_iter()
            .map(|(id, c)| {
                let r = one(*id, c, &cfg, args.seed);
                pb.inc(1);
                r
            })
            .collect()
    });
    pb.finish();
    let wall = t0.elapsed().as_secs_f64();
    let cases: Vec<GaCase> = results.into_iter().collect::<Result<_, _>>()?;
    let mpc_plan = Plan {
        protections: vec![ecam_core::scenario::Protection::On],
        controller: campaign::ControllerKind::Mpc,
        ..plan.clone()
    };
    let mpc = campaign::run(&mpc_plan)?;
    let mut summaries = vec![];
    for &m in &plan.models {
        let ms = m.to_string();
        let sel: Vec<&GaCase> = cases.iter().filter(|c| c.model == ms).collect();
        let n = sel.len();
        let s = sel.iter().filter(|c| c.success).count();
        let d = sel.iter().filter(|c| c.driver_collision).count();
        let on = mpc.runs.iter().find(|r| r.model == ms);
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
                    m.map(|m| m.successes).unwrap_or(0),
                    m.map(|m| m.driver_collisions).unwrap_or(0),
                )
            })
            .collect();
        summaries.push(GaSummary {
            model: ms.clone(),
            cases: n,
            successes: s,
            driver_collisions: d,
            success_rate: pct(s, n),
            driver_collision_rate: pct(d, n),
            mpc_on_successes: on.map(|r| r.successes).unwrap_or(0),
            mpc_on_driver_collisions: on.map(|r| r.driver_collisions).unwrap_or(0),
            mpc_on_success_rate: on.map(|r| r.success_rate).unwrap_or(f64::NAN),
            mpc_on_driver_collision_rate: on.map(|r| r.driver_collision_rate).unwrap_or(f64::NAN),
            evaluations_mean: sel.iter().map(|c| c.evaluations as f64).sum::<f64>() / n.max(1) as f64,
            evaluations_min: sel.iter().map(|c| c.evaluations).min().unwrap_or(0),
            evaluations_max: sel.iter().map(|c| c.evaluations).max().unwrap_or(0),
            generations_mean: sel.iter().map(|c| c.generations as f64).sum::<f64>() / n.max(1) as f64,
            ga_time_mean_s: sel.iter().map(|c| c.ga_time_s).sum::<f64>() / n.max(1) as f64,
            ga_time_max_s: sel.iter().map(|c| c.ga_time_s).fold(0.0, f64::max),
            evaluated_differs: sel
                .iter()
                .filter(|c| {
                    c.evaluated_violation
                        != if c.success {
                            0.0
                        } else if c.driver_collision {
                            2.0
                        } else {
                            1.0
                        }
                })
                .count(),
            scenarios,
        });
    }
    Ok((
        GaCampaign {
            budget: args.describe(),
            seed: args.seed,
            pop: args.pop,
            jobs: plan.jobs,
            wall_time_s: wall,
            summaries,
            cases,
        },
        mpc,
    ))
}

/// Table 3 as Markdown.
pub fn table3(g: &GaCampaign) -> String {
    let mut md = String::new();
    for s in &g.summaries {
        let uni = s.model == "unicycle";
        let paper = |v: f64| if uni { format!("{v:.2} %") } else { "—".into() };
        md += &format!("### Table 3, {} model ({} cases)\n\n", s.model, s.cases);
        md += "| controller | success rate | driver-position collision rate |\n|---|---|---|\n";
        md += &format!(
            "| GA+APF, ours ({}, population {}, seed {}) | {:.2} % ({}/{}) | {:.2} % ({}/{}) |\n",
            g.budget, g.pop, g.seed, s.success_rate, s.successes, s.cases, s.driver_collision_rate, s.driver_collisions, s.cases
        );
        md += &format!(
            "| APF+MPC protection on, ours (same run) | {:.2} % ({}/{}) | {:.2} % ({}/{}) |\n",
            s.mpc_on_success_rate, s.mpc_on_successes, s.cases, s.mpc_on_driver_collision_rate, s.mpc_on_driver_collisions, s.cases
        );
        md += &format!("| GA+APF, paper (60 s) | {} | {} |\n", paper(PAPER_GA[0]), paper(PAPER_GA[1]));
        md += &format!(
            "| APF+MPC protection on, paper | {} | {} |\n\n",
            paper(PAPER_MPC_ON[0]),
            paper(PAPER_MPC_ON[1])
        );
        md += &format!(
            "Budget used per case: {:.1} evaluations on average (min {}, max {}), {:.1} generations, GA time {:.2} s mean, {:.2} s max.\n\n",
            s.evaluations_mean, s.evaluations_min, s.evaluations_max, s.generations_mean, s.ga_time_mean_s, s.ga_time_max_s
        );
        md += &format!(
            "In {} case(s) the chosen parameters' outcome as the GA evaluated it (obstacles holding their inputs at t = 0) differs from the true closed loop's (with the scenario's later input changes).\n\n",
            s.evaluated_differs
        );
        md += "| scenario | cases | GA+APF successes | GA+APF driver-position collisions | APF+MPC on successes | APF+MPC on driver-position collisions |\n|---|---|---|---|---|---|\n";
        for (id, n, sc, d, ms, md_) in &s.scenarios {
            md += &format!("| {id} | {n} | {sc} | {d} | {ms} | {md_} |\n");
        }
        md += "\n";
    }
    md
}

/// `ecam campaign --controller ga`: run, print Table 3, write the JSON and the report.
pub fn cmd(plan: &Plan, args: &GaArgs, json: Option<&Path>, report: Option<&Path>, command: &str) -> Result<(), String> {
    let (g, _mpc) = run(plan, args)?;
    let mut out = std::io::stdout().lock();
    for s in &g.summaries {
        let _ = writeln!(
            out,
            "{} model, GA+APF ({}): success {}/{} = {:.2} %, driver-position collisions {}/{} = {:.2} %; APF+MPC protection on: {:.2} %, {:.2} %; paper (unicycle, 60 s): GA+APF {:.2} %, {:.2} %, APF+MPC on {:.2} %, {:.2} %",
            s.model,
            g.budget,
            s.successes,
            s.cases,
            s.success_rate,
            s.driver_collisions,
            s.cases,
            s.driver_collision_rate,
            s.mpc_on_success_rate,
            s.mpc_on_driver_collision_rate,
            PAPER_GA[0],
            PAPER_GA[1],
            PAPER_MPC_ON[0],
            PAPER_MPC_ON[1]
        );
        let _ = writeln!(
            out,
            "  budget used per case: {:.1} evaluations (min {}, max {}), {:.1} generations, GA time mean {:.2} s, max {:.2} s",
            s.evaluations_mean, s.evaluations_min, s.evaluations_max, s.generations_mean, s.ga_time_mean_s, s.ga_time_max_s
        );
    }
    let _ = writeln!(
        out,
        "{} GA+APF cases in {:.1} s wall time ({} jobs)",
        g.cases.len(),
        g.wall_time_s,
        g.jobs
    );
    if let Some(j) = json {
        if let Some(d) = j.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).map_err(|e| format!("{}: cannot create directory: {e}", d.display()))?;
        }
        let text = serde_json::to_string_pretty(&g).map_err(|e| e.to_string())?;
        std::fs::write(j, text).map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
        let _ = writeln!(out, "wrote {}", j.display());
    }
    if let Some(d) = report {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
        let mut md = format!(
            "# GA+APF campaign report\n\nProduced by `{command}` in {:.1} s wall time with {} parallel jobs; the budget is per case (docs/ga.md).\n\n",
            g.wall_time_s, g.jobs
        );
        md += &table3(&g);
        md += "## Every case\n\n| scenario | case | model | outcome | Q (C) | road weight | obstacle weights | evaluations |\n|---|---|---|---|---|---|---|---|\n";
        for c in &g.cases {
            let o = if c.success {
                "success".to_string()
            } else {
                format!(
                    "collision with {} at {:.2} s{}",
                    c.collided_with.clone().unwrap_or_default(),
                    c.t_end,
                    if c.driver_collision { ", **driver**" } else { "" }
                )
            };
            let w: Vec<String> = c.chosen.obstacle_weights.iter().map(|w| format!("{w:.3}")).collect();
            md += &format!(
                "| {} | {} | {} | {o} | {:.3} | {:.3} | {} | {} |\n",
                c.scenario,
                c.case,
                c.model,
                c.chosen.q_driver,
                c.chosen.w_road,
                w.join(", "),
                c.evaluations
            );
        }
        let p = d.join("ga-report.md");
        std::fs::write(&p, md).map_err(|e| format!("{}: {e}", p.display()))?;
        let _ = writeln!(out, "wrote {}", p.display());
    }
    Ok(())
}
