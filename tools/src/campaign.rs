//! The paper's study as one command: every case of the 8 scenarios, closed-loop, for each
//! model and protection mode, in parallel over cases; JSON summary and Markdown report.

use crate::plot;
use ecam_core::model::ModelKind;
use ecam_core::mpc::QpBackend;
use ecam_core::scenario::{self, Case, Protection};
use ecam_core::sim::{Hit, Outcome, RunResult};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's scenarios: id → scenario file under the networks folder.
pub const SCENARIOS: [(u32, &str); 8] = [
    (1, "highway-3lane/scenario-1.toml"),
    (2, "highway-merge/scenario-2.toml"),
    (3, "highway-2lane/scenario-3.toml"),
    (4, "highway-3lane/scenario-4.toml"),
    (5, "intersection/scenario-5.toml"),
    (6, "intersection/scenario-6.toml"),
    (7, "curved-road/scenario-7.toml"),
    (8, "two-lane-two-way/scenario-8.toml"),
];

/// The paper's Table 1 (unicycle success rates, %): protection on, off, HJ reachability.
pub const PAPER_SUCCESS_ON: [f64; 8] = [50.0, 41.67, 33.0, 75.0, 87.5, 33.0, 87.75, 45.83];
pub const PAPER_SUCCESS_OFF: [f64; 8] = [41.67, 62.5, 50.0, 75.0, 70.83, 41.67, 75.0, 45.83];
pub const PAPER_SUCCESS_HJ: [f64; 8] = [25.0, 20.83, 29.17, 75.0, 66.67, 8.33, 33.33, 29.17];
/// The paper's Table 2 (unicycle driver-position collision rates, %): protection on, off.
pub const PAPER_DRIVER_ON: [f64; 8] = [12.5, 0.0, 4.17, 4.17, 0.0, 12.5, 4.17, 12.5];
pub const PAPER_DRIVER_OFF: [f64; 8] = [20.83, 0.0, 25.0, 8.33, 0.0, 12.5, 0.0, 20.83];
/// The paper's averages (%): (success on, success off, driver on, driver off) per model.
pub const PAPER_AVG_UNICYCLE: [f64; 4] = [56.71, 57.81, 6.24, 10.94];
pub const PAPER_AVG_BICYCLE: [f64; 4] = [41.67, 42.71, 10.94, 19.79];

/// One case's result.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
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
    pub steps: usize,
    pub params: Vec<(String, f64)>,
    pub replay: String,
    #[serde(skip)]
    pub solve_times: Vec<f64>,
    #[serde(skip)]
    pub run: Option<RunResult>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScenarioSummary {
    pub id: u32,
    pub cases: usize,
    pub successes: usize,
    pub driver_collisions: usize,
    pub success_rate: f64,
    pub driver_collision_rate: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    pub model: String,
    pub protection: String,
    pub q_driver: f64,
    pub scenarios: Vec<ScenarioSummary>,
    pub cases: usize,
    pub successes: usize,
    pub driver_collisions: usize,
    pub success_rate: f64,
    pub driver_collision_rate: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct SolveTimeStats {
    pub steps: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CampaignJson {
    /// The controller (mpc, hj).
    pub controller: String,
    pub runs: Vec<RunSummary>,
    pub wall_time_s: f64,
    pub jobs: usize,
    pub solve_time: SolveTimeStats,
    pub cases: Vec<CaseResult>,
    /// The offline upper bound per model (when computed).
    pub bound: Vec<BoundSummary>,
}

/// How many cases are avoidable at all (offline search), per scenario, for one model.
#[derive(Clone, Debug, Serialize)]
pub struct BoundSummary {
    pub model: String,
    /// (scenario, case) pairs the search found avoidable
    pub avoidable: Vec<(u32, usize)>,
    pub cases: usize,
    pub search_time_s: f64,
}

/// Run the offline avoidability search on every case of the plan's scenarios, per model.
pub fn bound(plan: &Plan) -> Result<Vec<BoundSummary>, String> {
    use ecam_core::sim::bound::{search, BoundConfig};
    let base = plan.cases()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.jobs.max(1))
        .build()
        .map_err(|e| e.to_string())?;
    let cfg = BoundConfig::default();
    let mut out = vec![];
    for &m in &plan.models {
        let t0 = Instant::now();
        let found: Vec<Option<(u32, usize)>> = pool.install(|| {
            base.par_iter()
                .map(|(id, c)| {
                    let c = c.clone().with_model(m);
                    let r = search(&c.model(), &c.body(), &c.road, &c.ego_state(), &c.obstacles(), &c.file.sim, &cfg);
                    r.avoidable.then_some((*id, c.grid_index.unwrap_or(0)))
                })
                .collect()
        });
        out.push(BoundSummary {
            model: m.to_string(),
            avoidable: found.into_iter().flatten().collect(),
            cases: base.len(),
            search_time_s: t0.elapsed().as_secs_f64(),
        });
    }
    Ok(out)
}

/// Which controller `ecam campaign` runs on the cases (`--controller`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ControllerKind {
    /// APF+MPC (this crate's controller; both protection modes).
    #[default]
    Mpc,
    /// HJ reachability with system decomposition (baseline; `ecam hj build` first; docs/hj.md).
    Hj,
    /// GA+APF: NSGA-II tunes the potential's weights and Q per case (docs/ga.md).
    Ga,
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ControllerKind::Mpc => "mpc",
            ControllerKind::Hj => "hj",
            ControllerKind::Ga => "ga",
        })
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The controller.
    pub controller: ControllerKind,
    /// Where `ecam hj build` cached the value functions (`--controller hj`).
    pub hj_cache: PathBuf,
    pub networks: PathBuf,
    pub models: Vec<ModelKind>,
    pub protections: Vec<Protection>,
    pub scenarios: Vec<u32>,
    /// Driver charge when protection is on (None: the scenario file's, 3 C).
    pub q_on: Option<f64>,
    pub jobs: usize,
    pub progress: bool,
    /// Numeric overrides of scenario fields (`--set mpc.penalty_weight=10`).
    pub overrides: Vec<(String, f64)>,
    /// QP backend overriding the files' (`--qp`).
    pub qp: Option<QpBackend>,
}

impl Plan {
    /// Every case of the plan's scenarios, with the overrides applied.
    pub fn cases(&self) -> Result<Vec<(u32, Case)>, String> {
        let mut cases = load_cases_with(&self.networks, &self.scenarios, &self.overrides)?;
        if let Some(qp) = self.qp {
            for (_, c) in cases.iter_mut() {
                c.file.mpc.qp = qp;
            }
        }
        Ok(cases)
    }
}

/// Load every case of the selected scenarios.
pub fn load_cases(networks: &Path, ids: &[u32]) -> Result<Vec<(u32, Case)>, String> {
    load_cases_with(networks, ids, &[])
}

/// [`load_cases`] with overrides.
pub fn load_cases_with(networks: &Path, ids: &[u32], overrides: &[(String, f64)]) -> Result<Vec<(u32, Case)>, String> {
    let mut out = vec![];
    for &id in ids {
        let (_, rel) = SCENARIOS
            .iter()
            .find(|(i, _)| *i == id)
            .ok_or_else(|| format!("--scenarios: no scenario {id} (expected 1..=8)"))?;
        let path = networks.join(rel);
        let cases = scenario::load_with(&path, overrides).map_err(|e| e.to_string())?;
        out.extend(cases.into_iter().map(|c| (id, c)));
    }
    Ok(out)
}

fn hit_name(h: &Hit) -> String {
    match h {
        Hit::Obstacle { index } => format!("obstacle {index}"),
        Hit::Road { index } => format!("road boundary {index}"),
        Hit::Ego { index } => format!("ego {index}"),
    }
}

pub fn replay_command(case: &Case, q: f64) -> String {
    let mut s = format!("ecam run {}", case.source.display());
    if let Some(i) = case.grid_index {
        s += &format!(" --case {i}");
    }
    s += &format!(" --model {} --protection {}", case.file.model, case.file.protection);
    if case.file.protection == Protection::On && (q - 3.0).abs() > 1e-12 {
        s += &format!(" --q {q}");
    }
    if case.file.mpc.qp != QpBackend::default() {
        s += &format!(" --qp {}", format!("{:?}", case.file.mpc.qp).to_lowercase());
    }
    s
}

/// Run one case (already set to its model, protection and charge).
pub fn run_case(id: u32, case: &Case, keep_run: bool) -> Result<CaseResult, String> {
    let run = case.run().map_err(|e| format!("{}: {e}", case.name))?;
    Ok(case_result(id, case, run, keep_run))
}

/// The result record of a finished run.
pub fn case_result(id: u32, case: &Case, run: RunResult, keep_run: bool) -> CaseResult {
    let q = case.mpc_settings().charges.q_driver;
    let (success, driver, with, t_end) = match &run.outcome {
        Outcome::Success { t_end, .. } => (true, false, None, *t_end),
        Outcome::Collision { t, with, driver_zone, .. } => (false, *driver_zone, Some(hit_name(with)), *t),
        Outcome::Stopped { t } => (false, false, None, *t),
    };
    CaseResult {
        scenario: id,
        case: case.grid_index.unwrap_or(0),
        model: case.file.model.to_string(),
        protection: case.file.protection.to_string(),
        q_driver: q,
        success,
        driver_collision: driver,
        collided_with: with,
        t_end,
        steps: run.samples.len(),
        params: case.params.clone(),
        replay: replay_command(case, case.file.protection_q),
        solve_times: run.solve_times(),
        run: if keep_run { Some(run) } else { None },
    }
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[(((sorted.len() - 1) as f64) * p).round() as usize]
}

/// The progress bar (hidden without `plan.progress`) over `n` items called `what`, and the
/// thread pool of `plan.jobs` workers, of a campaign-like run.
pub fn progress_and_pool(plan: &Plan, n: usize, what: &str) -> Result<(ProgressBar, rayon::ThreadPool), String> {
    let pb = if plan.progress {
        ProgressBar::new(n as u64)
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {what} ({{eta}} left) {{msg}}"
        ))
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.jobs.max(1))
        .build()
        .map_err(|e| e.to_string())?;
    Ok((pb, pool))
}

/// Run the plan. Returns the JSON summary (with the case results, and for case 0 of each
/// scenario and run the full trajectory, for plots).
pub fn run(plan: &Plan) -> Result<CampaignJson, String> {
    let base = plan.cases()?;
    let mut jobs: Vec<(u32, Case)> = vec![];
    for &m in &plan.models {
        for &p in &plan.protections {
            for (id, c) in &base {
                let mut c = c.clone().with_model(m).with_protection(p);
                if let Some(q) = plan.q_on {
                    c.file.protection_q = q;
                }
                jobs.push((*id, c));
            }
        }
    }
    let (pb, pool) = progress_and_pool(plan, jobs.len(), "cases")?;
    let hj_set = match plan.controller {
        ControllerKind::Hj => Some(crate::hj::load_set(&plan.hj_cache)?),
        ControllerKind::Mpc => None,
        // the GA campaign has its own driver (crate::ga::cmd), which calls this with Mpc
        ControllerKind::Ga => return Err("campaign::run: --controller ga runs through ga::cmd".into()),
    };
    let t0 = Instant::now();
    let results: Vec<Result<CaseResult, String>> = pool.install(|| {
        jobs.par_iter()
            .map(|(id, c)| {
                let keep = c.grid_index.unwrap_or(0) == 0;
                let r = match &hj_set {
                    Some(set) => crate::hj::run_case(*id, c, keep, set),
                    None => run_case(*id, c, keep),
                };
                pb.inc(1);
                r
            })
            .collect()
    });
    pb.finish_with_message("done");
    let wall = t0.elapsed().as_secs_f64();
    let mut cases = vec![];
    for r in results {
        cases.push(r?);
    }
    let mut runs = vec![];
    for &m in &plan.models {
        for &p in &plan.protections {
            let ms = m.to_string();
            let ps = p.to_string();
            let mut scen = vec![];
            for &id in &plan.scenarios {
                let sel: Vec<&CaseResult> = cases
                    .iter()
                    .filter(|c| c.scenario == id && c.model == ms && c.protection == ps)
                    .collect();
                let n = sel.len();
                let s = sel.iter().filter(|c| c.success).count();
                let d = sel.iter().filter(|c| c.driver_collision).count();
                scen.push(ScenarioSummary {
                    id,
                    cases: n,
                    successes: s,
                    driver_collisions: d,
                    success_rate: 100.0 * s as f64 / n.max(1) as f64,
                    driver_collision_rate: 100.0 * d as f64 / n.max(1) as f64,
                });
            }
            let n: usize = scen.iter().map(|s| s.cases).sum();
            let s: usize = scen.iter().map(|s| s.successes).sum();
            let d: usize = scen.iter().map(|s| s.driver_collisions).sum();
            let q = cases
                .iter()
                .find(|c| c.model == ms && c.protection == ps)
                .map(|c| c.q_driver)
                .unwrap_or(0.0);
            runs.push(RunSummary {
                model: ms,
                protection: ps,
                q_driver: q,
                scenarios: scen,
                cases: n,
                successes: s,
                driver_collisions: d,
                success_rate: 100.0 * s as f64 / n.max(1) as f64,
                driver_collision_rate: 100.0 * d as f64 / n.max(1) as f64,
            });
        }
    }
    let mut times: Vec<f64> = cases.iter().flat_map(|c| c.solve_times.iter().copied()).collect();
    times.sort_by(|a, b| a.total_cmp(b));
    Ok(CampaignJson {
        controller: plan.controller.to_string(),
        runs,
        wall_time_s: wall,
        jobs: plan.jobs,
        solve_time: SolveTimeStats {
            steps: times.len(),
            median_ms: pct(&times, 0.5) * 1e3,
            p99_ms: pct(&times, 0.99) * 1e3,
            max_ms: times.last().copied().unwrap_or(f64::NAN) * 1e3,
        },
        cases,
        bound: vec![],
    })
}

fn fmt_pct(v: f64) -> String {
    format!("{v:.2} %")
}

/// Write the Markdown report with tables beside the paper's numbers, bar charts, and one
/// trajectory plot per scenario.
pub fn write_report(
    dir: &Path,
    c: &CampaignJson,
    command: &str,
    networks: &Path,
    baselines: &[crate::baseline::Baseline],
) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut md = String::new();
    md += "# ecam campaign report\n\n";
    md += &format!(
        "Produced by `{command}` in {:.1} s wall time with {} parallel jobs ({} closed-loop runs).\n\n",
        c.wall_time_s,
        c.jobs,
        c.cases.len()
    );
    if c.controller != "mpc" {
        md += &format!(
            "Controller: `{}` (a baseline; \"ours\" below means this controller; the HJ controller ignores the protection mode, see docs/hj.md).\n\n",
            c.controller
        );
    }
    md += &format!(
        "Per-step MPC solve time over all {} steps: median {:.3} ms, p99 {:.3} ms, max {:.3} ms.\n\n",
        c.solve_time.steps, c.solve_time.median_ms, c.solve_time.p99_ms, c.solve_time.max_ms
    );
    md += "Our case grids are drawn from the paper's Table 1 ranges as documented in `docs/scenarios.md`; they are not the paper's cases, so equal numbers are not expected. Values marked *paper* are copied from the paper (Tables 1 and 2; for the bicycle model the paper gives averages only).\n\n";
    for model in ["unicycle", "bicycle"] {
        let on = c.runs.iter().find(|r| r.model == model && r.protection == "on");
        let off = c.runs.iter().find(|r| r.model == model && r.protection == "off");
        if on.is_none() && off.is_none() {
            continue;
        }
        md += &format!("## {model} model\n\n### Success rate (Table 1)\n\n");
        md += "| scenario | ours, protection on | ours, protection off | paper, on | paper, off | paper, HJ |\n|---|---|---|---|---|---|\n";
        let ids: Vec<u32> = on.or(off).map(|r| r.scenarios.iter().map(|s| s.id).collect()).unwrap_or_default();
        for (k, id) in ids.iter().enumerate() {
            let get = |r: Option<&RunSummary>, f: &dyn Fn(&ScenarioSummary) -> String| {
                r.and_then(|r| r.scenarios.get(k)).map(f).unwrap_or_else(|| "—".into())
            };
            let i = (*id - 1) as usize;
            let paper = |a: &[f64; 8]| if model == "unicycle" { fmt_pct(a[i]) } else { "—".into() };
            md += &format!(
                "| {id} | {} | {} | {} | {} | {} |\n",
                get(on, &|s| format!("{} ({}/{})", fmt_pct(s.success_rate), s.successes, s.cases)),
                get(off, &|s| format!("{} ({}/{})", fmt_pct(s.success_rate), s.successes, s.cases)),
                paper(&PAPER_SUCCESS_ON),
                paper(&PAPER_SUCCESS_OFF),
                paper(&PAPER_SUCCESS_HJ),
            );
        }
        let avg = if model == "unicycle" {
            PAPER_AVG_UNICYCLE
        } else {
            PAPER_AVG_BICYCLE
        };
        md += &format!(
            "| **all** | **{}** | **{}** | {} | {} | {} |\n\n",
            on.map(|r| fmt_pct(r.success_rate)).unwrap_or_else(|| "—".into()),
            off.map(|r| fmt_pct(r.success_rate)).unwrap_or_else(|| "—".into()),
            fmt_pct(avg[0]),
            fmt_pct(avg[1]),
            if model == "unicycle" { "35.94 %".to_string() } else { "—".into() }
        );
        md += "### Collision rate at the driver's position (Table 2)\n\n| scenario | ours, protection on | ours, protection off | paper, on | paper, off |\n|---|---|---|---|---|\n";
        for (k, id) in ids.iter().enumerate() {
            let get = |r: Option<&RunSummary>| {
                r.and_then(|r| r.scenarios.get(k))
                    .map(|s| format!("{} ({}/{})", fmt_pct(s.driver_collision_rate), s.driver_collisions, s.cases))
                    .unwrap_or_else(|| "—".into())
            };
            let i = (*id - 1) as usize;
            let paper = |a: &[f64; 8]| if model == "unicycle" { fmt_pct(a[i]) } else { "—".into() };
            md += &format!(
                "| {id} | {} | {} | {} | {} |\n",
                get(on),
                get(off),
                paper(&PAPER_DRIVER_ON),
                paper(&PAPER_DRIVER_OFF)
            );
        }
        md += &format!(
            "| **all** | **{}** | **{}** | {} | {} |\n\n",
            on.map(|r| fmt_pct(r.driver_collision_rate)).unwrap_or_else(|| "—".into()),
            off.map(|r| fmt_pct(r.driver_collision_rate)).unwrap_or_else(|| "—".into()),
            fmt_pct(avg[2]),
            fmt_pct(avg[3])
        );
        if let (Some(on), Some(off)) = (on, off) {
            let red = if off.driver_collision_rate > 0.0 {
                100.0 * (1.0 - on.driver_collision_rate / off.driver_collision_rate)
            } else {
                f64::NAN
            };
            md += &format!(
                "Protection changes the success rate by {:+.2} points and the driver-position collision rate by {:+.2} points ({}); the paper: −1.10 points and −43 % (unicycle).\n\n",
                on.success_rate - off.success_rate,
                on.driver_collision_rate - off.driver_collision_rate,
                if red.is_finite() { format!("a {red:.0} % reduction") } else { "no driver-position collisions without protection".into() }
            );
            let sr = dir.join(format!("success-{model}.png"));
            plot::bar_chart(
                &sr,
                &format!("Success rate, {model} model"),
                &ids,
                &[
                    ("ours, on", on.scenarios.iter().map(|s| s.success_rate).collect()),
                    ("ours, off", off.scenarios.iter().map(|s| s.success_rate).collect()),
                ],
                if model == "unicycle" {
                    vec![
                        ("paper, on", PAPER_SUCCESS_ON.to_vec()),
                        ("paper, off", PAPER_SUCCESS_OFF.to_vec()),
                        ("paper, HJ", PAPER_SUCCESS_HJ.to_vec()),
                    ]
                } else {
                    vec![]
                },
                "success rate [%]",
            )
            .map_err(|e| format!("{}: {e}", sr.display()))?;
            let dr = dir.join(format!("driver-{model}.png"));
            plot::bar_chart(
                &dr,
                &format!("Driver-position collision rate, {model} model"),
                &ids,
                &[
                    ("ours, on", on.scenarios.iter().map(|s| s.driver_collision_rate).collect()),
                    ("ours, off", off.scenarios.iter().map(|s| s.driver_collision_rate).collect()),
                ],
                if model == "unicycle" {
                    vec![("paper, on", PAPER_DRIVER_ON.to_vec()), ("paper, off", PAPER_DRIVER_OFF.to_vec())]
                } else {
                    vec![]
                },
                "collision rate at the driver's position [%]",
            )
            .map_err(|e| format!("{}: {e}", dr.display()))?;
            md += &format!("![success rate](success-{model}.png)\n\n![driver-position collisions](driver-{model}.png)\n\n");
        }
    }
    md += &crate::baseline::section(baselines, c)?;
    // one trajectory plot per scenario (case 0, first model and protection run)
    if !c.bound.is_empty() {
        md += "## Offline upper bound: how many cases are avoidable at all\n\n";
        md += "For every case, `ecam bound` searches without a time limit for any collision-free open-loop input sequence (all three-phase combinations of bound and middle inputs, then fixed-seed random sequences), simulated with the closed loop's plant, obstacles, collision checks and termination rule. A found sequence proves the case avoidable; a miss is evidence, not proof.\n\n";
        md += "| model | scenario | avoidable | MPC success, on | MPC success on avoidable cases, on | MPC success, off |\n|---|---|---|---|---|---|\n";
        for b in &c.bound {
            let mut tot = (0, 0, 0, 0);
            for id in c
                .runs
                .first()
                .map(|r| r.scenarios.iter().map(|s| s.id).collect::<Vec<_>>())
                .unwrap_or_default()
            {
                let av: Vec<usize> = b.avoidable.iter().filter(|(s, _)| *s == id).map(|(_, k)| *k).collect();
                let sel = |p: &'static str| {
                    c.cases
                        .iter()
                        .filter(move |x| x.scenario == id && x.model == b.model && x.protection == p)
                };
                let on = sel("on").filter(|x| x.success).count();
                let on_av = sel("on").filter(|x| x.success && av.contains(&x.case)).count();
                let off = sel("off").filter(|x| x.success).count();
                let n = sel("on").count().max(sel("off").count());
                tot.0 += av.len();
                tot.1 += on;
                tot.2 += on_av;
                tot.3 += off;
                md += &format!("| {} | {id} | {}/{n} | {on} | {on_av}/{} | {off} |\n", b.model, av.len(), av.len());
            }
            md += &format!(
                "| {} | **all** | **{}/{}** | {} | {}/{} | {} |\n",
                b.model, tot.0, b.cases, tot.1, tot.2, tot.0, tot.3
            );
        }
        md += "\nWhere a scenario has few or no avoidable cases, no controller can reach the paper's success rate on our grid; successes the search missed show that the search is a lower bound of avoidability.\n\n";
    }
    md += "## Trajectories (case 0 of each scenario)\n\n";
    let base = load_cases(
        networks,
        &c.runs
            .first()
            .map(|r| r.scenarios.iter().map(|s| s.id).collect::<Vec<_>>())
            .unwrap_or_default(),
    )?;
    for cr in c.cases.iter().filter(|cr| cr.case == 0) {
        let Some(run) = &cr.run else { continue };
        if cr.model != c.runs[0].model || cr.protection != c.runs[0].protection {
            continue;
        }
        let Some((_, case)) = base.iter().find(|(id, cs)| *id == cr.scenario && cs.grid_index.unwrap_or(0) == 0) else {
            continue;
        };
        let mut case = case.clone().with_model(cr.model.parse().unwrap_or_default());
        case = case.with_protection(cr.protection.parse().unwrap_or_default());
        let f = dir.join(format!("scenario-{}.png", cr.scenario));
        plot::plot_run(&f, &case, run).map_err(|e| format!("{}: {e}", f.display()))?;
        md += &format!(
            "### Scenario {}\n\n`{}` — {}\n\n![scenario {}](scenario-{}.png)\n\n",
            cr.scenario,
            cr.replay,
            if cr.success {
                "success".to_string()
            } else {
                format!(
                    "collision with {}{}",
                    cr.collided_with.clone().unwrap_or_default(),
                    if cr.driver_collision { ", driver zone hit" } else { "" }
                )
            },
            cr.scenario,
            cr.scenario
        );
    }
    md += "## Every case\n\nEach case replays alone with the command shown.\n\n| scenario | case | model | protection | outcome | replay |\n|---|---|---|---|---|---|\n";
    for cr in &c.cases {
        let o = if cr.success {
            "success".to_string()
        } else {
            format!(
                "collision with {} at {:.2} s{}",
                cr.collided_with.clone().unwrap_or_default(),
                cr.t_end,
                if cr.driver_collision { ", **driver**" } else { "" }
            )
        };
        md += &format!(
            "| {} | {} | {} | {} | {} | `{}` |\n",
            cr.scenario, cr.case, cr.model, cr.protection, o, cr.replay
        );
    }
    let p = dir.join("report.md");
    std::fs::write(&p, md).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(p)
}
