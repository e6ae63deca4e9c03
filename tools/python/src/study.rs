//! The study from Python: a plan, its runs one at a time (what a distributed runner hands to its
//! workers), and the campaign, Monte Carlo and sweep documents made from their records, written
//! as the CLI writes them.

use crate::{err, json};
use ecam_batch::Interrupt;
use ecam_core::mpc::QpBackend;
use ecam_core::scenario::{Profile, Protection};
use ecam_study::campaign::{merge, run_case, CampaignJson, CaseRecord, JobList};
use ecam_study::monte_carlo::{monte_carlo, MonteCarloJson};
use ecam_study::output::{self, write_json};
use ecam_study::policies::Policies;
use ecam_study::report::{self, CAMPAIGN_MAIN, MONTE_CARLO_MAIN, SWEEP_MAIN};
use ecam_study::sweep::{self, SweepJson, SweepRow};
use ecam_study::{ControllerKind, Sampling};
use pyo3::prelude::*;
use std::path::PathBuf;

/// What a campaign runs (`ecam_study::Plan`), checked when made.
#[pyclass(module = "ecam._ecam", from_py_object)]
#[derive(Clone, Debug)]
pub struct Plan {
    pub inner: ecam_study::Plan,
}

#[pymethods]
impl Plan {
    #[new]
    #[pyo3(signature = (networks = PathBuf::from("networks"), scenarios = None, models = None, protections = None, controller = "mpc", q = None, jobs = None, overrides = vec![], qp = None, sample = None, seed = 0, hj_cache = None, progress = false, profile = None, files = vec![], cooperative = true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        networks: PathBuf,
        scenarios: Option<Vec<u32>>,
        models: Option<Vec<String>>,
        protections: Option<Vec<String>>,
        controller: &str,
        q: Option<f64>,
        jobs: Option<usize>,
        overrides: Vec<(String, f64)>,
        qp: Option<&str>,
        sample: Option<usize>,
        seed: u64,
        hj_cache: Option<PathBuf>,
        progress: bool,
        profile: Option<&str>,
        files: Vec<PathBuf>,
        cooperative: bool,
    ) -> PyResult<Plan> {
        if !files.is_empty() && scenarios.is_some() {
            return Err(err(
                "files: one's own scenario files replace the paper's scenarios; not with scenarios",
            ));
        }
        let d = ecam_study::Plan::default();
        let models = match models {
            None => d.models.clone(),
            Some(v) => v.iter().map(|m| crate::controller::model_kind(m)).collect::<PyResult<_>>()?,
        };
        let protections = match protections {
            None => d.protections.clone(),
            Some(v) => v
                .iter()
                .map(|p| p.parse::<Protection>().map_err(|e| err(format!("--protection: {e}"))))
                .collect::<PyResult<_>>()?,
        };
        let qp = match qp {
            None => None,
            Some(s) => Some(s.parse::<QpBackend>().map_err(|e| err(format!("--qp {s}: {e}")))?),
        };
        let profile = match profile {
            None => None,
            Some(name) => Some(Profile::named(&networks, name).map_err(err)?),
        };
        let inner = ecam_study::Plan {
            controller: controller.parse::<ControllerKind>().map_err(err)?,
            hj_cache: hj_cache.unwrap_or(d.hj_cache.clone()),
            networks,
            models,
            protections,
            scenarios: scenarios.unwrap_or(d.scenarios.clone()),
            q_on: q,
            jobs: jobs.unwrap_or(d.jobs),
            progress,
            overrides,
            qp,
            sample: sample.map(|n| Sampling { n, seed }),
            profile,
            interrupt: d.interrupt.clone(),
            files: vec![],
            cooperative,
        };
        let inner = if files.is_empty() { inner } else { inner.with_files(files) };
        inner.validate().map_err(err)?;
        Ok(Plan { inner })
    }

    /// The same plan without sampling: the scenarios' grids.
    fn grid(&self) -> Plan {
        Plan {
            inner: ecam_study::Plan {
                sample: None,
                ..self.inner.clone()
            },
        }
    }

    /// The plan of the charge sweep at `q` (the first model, protection on).
    fn at_charge(&self, q: f64) -> PyResult<Plan> {
        sweep::check_charges(&[q]).map_err(err)?;
        Ok(Plan {
            inner: sweep::plan_at(&self.inner, q),
        })
    }

    #[getter]
    fn sampled(&self) -> bool {
        self.inner.sample.is_some()
    }

    /// Every file the plan reads (no output may overwrite one).
    fn input_files(&self) -> PyResult<Vec<PathBuf>> {
        self.inner.input_files().map_err(err)
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}

/// The runs of a plan, one at a time: run `i` gives one JSON Lines record (`CaseRecord`).
#[pyclass(module = "ecam._ecam")]
#[derive(Debug)]
pub struct Runner {
    jobs: JobList,
    policies: Policies,
}

#[pymethods]
impl Runner {
    #[new]
    fn new(plan: &Plan) -> PyResult<Runner> {
        Ok(Runner {
            jobs: JobList::of(&plan.inner).map_err(err)?,
            policies: Policies::load(&plan.inner).map_err(err)?,
        })
    }
    fn __len__(&self) -> usize {
        self.jobs.len()
    }
    /// Run `i` closed-loop (GIL released): its record as one line of JSON.
    fn run(&self, py: Python<'_>, i: usize) -> PyResult<String> {
        let r = py
            .detach(|| self.jobs.job(i).and_then(|j| run_case(&self.policies, &j)))
            .map_err(err)?;
        json(&r)
    }
}

fn records(lines: &[String]) -> PyResult<Vec<CaseRecord>> {
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| err(format!("record {i}: not a campaign record: {e}"))))
        .collect()
}

/// Check the outputs before anything runs (as the CLI does): `json` writable and not an input,
/// `report` a new or empty directory or an earlier report of that kind ("campaign",
/// "monte-carlo", "sweep"), and `jsonl`, the file the records stream to, none of them nor
/// inside `report`, and not an input (`ecam_study::output::check_stream`).
#[pyfunction]
#[pyo3(signature = (plan, kind, json = None, report = None, jsonl = None))]
fn check_outputs(plan: &Plan, kind: &str, json: Option<PathBuf>, report: Option<PathBuf>, jsonl: Option<PathBuf>) -> PyResult<()> {
    let inputs = plan.inner.input_files().map_err(err)?;
    let main = match kind {
        "campaign" => CAMPAIGN_MAIN,
        "monte-carlo" => MONTE_CARLO_MAIN,
        "sweep" => SWEEP_MAIN,
        o => return Err(err(format!("report kind {o:?}: expected campaign, monte-carlo or sweep"))),
    };
    if let Some(l) = &jsonl {
        output::check_stream("--jsonl", l, json.as_deref(), report.as_deref(), &inputs).map_err(err)?;
    }
    output::check_outputs(json.as_deref(), report.as_deref().map(|d| (d, main)), &inputs).map_err(err)
}

/// Check one output file given as `flag` before anything runs, as the CLI does
/// (`ecam_study::output::check_file`): not a directory, none of `inputs`, writable (its folder
/// made). For studies without a plan (the SUMO campaign).
#[pyfunction]
fn check_output_file(flag: &str, path: PathBuf, inputs: Vec<PathBuf>) -> PyResult<()> {
    output::check_file(flag, &path, &inputs).map_err(err)
}

/// The campaign JSON (`ecam campaign --json`) of a grid plan's records, in any order: each one
/// of the plan's runs, given once (`ecam_study::campaign::merge`); `interrupted` counts the
/// runs without a record.
#[pyfunction]
fn campaign_json(plan: &Plan, lines: Vec<String>, wall_time_s: f64) -> PyResult<String> {
    json(&merge(&plan.inner, records(&lines)?, wall_time_s).map_err(err)?)
}

/// Write a grid campaign from its records as `ecam campaign` does (the JSON, and the report,
/// whose trajectory plots re-run case 0 of each scenario here: a record carries no trajectory).
/// The records are checked and counted as by `campaign_json`.
#[pyfunction]
#[pyo3(signature = (plan, lines, wall_time_s, json = None, report = None, command = ""))]
fn write_campaign(
    py: Python<'_>,
    plan: &Plan,
    lines: Vec<String>,
    wall_time_s: f64,
    json: Option<PathBuf>,
    report: Option<PathBuf>,
    command: &str,
) -> PyResult<String> {
    let mut c: CampaignJson = merge(&plan.inner, records(&lines)?, wall_time_s).map_err(err)?;
    py.detach(|| -> Result<(), ecam_study::StudyError> {
        if let Some(j) = &json {
            write_json(j, &c)?;
        }
        if let Some(d) = &report {
            let jobs = JobList::of(&plan.inner)?;
            let policies = Policies::load(&plan.inner)?;
            for i in 0..jobs.len() {
                let job = jobs.job(i)?;
                if job.case.grid_index.unwrap_or(0) != 0 {
                    continue;
                }
                let run = run_case(&policies, &job)?;
                if let Some(r) = c
                    .cases
                    .iter_mut()
                    .find(|r| (r.scenario, r.case, &r.model, &r.protection) == (run.scenario, run.case, &run.model, &run.protection))
                {
                    r.run = run.run;
                    r.coop_run = run.coop_run;
                    r.ran = run.ran;
                }
            }
            report::write_report(d, &c, command, &[])?;
        }
        Ok(())
    })
    .map_err(err)?;
    crate::json(&summary(&c))
}

/// What `ecam campaign` prints of a campaign, as data.
fn summary(c: &CampaignJson) -> serde_json::Value {
    serde_json::json!({
        "runs": c.runs,
        "wall_time_s": c.wall_time_s,
        "solve_time": c.solve_time,
        "solve_cpu_time": c.solve_cpu_time,
    })
}

/// The Monte Carlo JSON of a sampled plan's records and its grid's, in any order (each one of
/// the plan's runs, given once); written to `json` and `report` (monte-carlo.md) when given,
/// exactly as `ecam campaign --sample` writes them. Sampled runs without a record are counted
/// under `interrupted`; the grid's rates are whole, so every grid run needs its record.
/// Returns the summary lines it prints.
#[pyfunction]
#[pyo3(signature = (plan, sampled, grid, json = None, report = None, command = ""))]
fn write_monte_carlo(
    plan: &Plan,
    sampled: Vec<String>,
    grid: Vec<String>,
    json: Option<PathBuf>,
    report: Option<PathBuf>,
    command: &str,
) -> PyResult<Vec<String>> {
    let sample = plan.inner.sample.ok_or_else(|| err("--sample: the plan samples no cases"))?;
    let grid_plan = ecam_study::Plan {
        sample: None,
        ..plan.inner.clone()
    };
    let g = merge(&grid_plan, records(&grid)?, 0.0).map_err(|e| err(format!("grid {e}")))?;
    every_run(
        &g,
        "grid",
        "grid runs",
        "the Monte Carlo JSON gives the grid's rates of every grid run",
    )?;
    let mc: MonteCarloJson = monte_carlo(merge(&plan.inner, records(&sampled)?, 0.0).map_err(err)?, &g, sample);
    if let Some(j) = &json {
        write_json(j, &mc).map_err(err)?;
    }
    if let Some(d) = &report {
        report::write_monte_carlo_report(d, &mc, command).map_err(err)?;
    }
    Ok(mc.summary_lines())
}

/// Refuse merged records `c` that miss some of their plan's runs (`what` names the set in the
/// error, `runs` its runs, `why` says why every one is needed).
fn every_run(c: &ecam_study::CampaignJson, what: &str, runs: &str, why: &str) -> PyResult<()> {
    match &c.interrupted {
        None => Ok(()),
        Some(i) => Err(err(format!(
            "{what}: {} of the {} {runs} have no record: {why}",
            i.not_run,
            i.not_run + c.cases.len()
        ))),
    }
}

/// The sweep row of charge `q` from the records of `plan.at_charge(q)`, as JSON: one record
/// of each of its runs (a campaign cut short is no row, as in `ecam sweep`).
#[pyfunction]
fn sweep_row(plan: &Plan, q: f64, lines: Vec<String>) -> PyResult<String> {
    let p = sweep::plan_at(&plan.inner, q);
    let c = merge(&p, records(&lines)?, 0.0).map_err(|e| err(format!("q = {q}: {e}")))?;
    every_run(&c, &format!("q = {q}"), "runs", "a sweep row is of every run of its campaign")?;
    let row: SweepRow = sweep::row_of(q, c).map_err(err)?;
    json(&row)
}

/// Write the sweep (`ecam sweep --json`, `--report`) of rows made by `sweep_row`.
#[pyfunction]
#[pyo3(signature = (plan, rows, json = None, report = None, command = ""))]
fn write_sweep(plan: &Plan, rows: Vec<String>, json: Option<PathBuf>, report: Option<PathBuf>, command: &str) -> PyResult<()> {
    let rows = rows
        .iter()
        .map(|r| serde_json::from_str(r).map_err(|e| err(format!("sweep row: {e}"))))
        .collect::<PyResult<_>>()?;
    let doc = SweepJson::of(&plan.inner, rows, None);
    if let Some(j) = &json {
        write_json(j, &doc).map_err(err)?;
    }
    if let Some(d) = &report {
        report::write_sweep_report(d, &doc, command).map_err(err)?;
    }
    Ok(())
}

/// Run `f` on a thread of its own while this one watches Python's signals (holding the GIL
/// only between 50 ms sleeps): a signal's exception (Ctrl-C's `KeyboardInterrupt`) raises
/// `interrupt`, so that the work starts no new run and returns what ran, and comes back beside
/// `f`'s result, to be raised once that is written.
fn watching_signals<R: Send>(py: Python<'_>, interrupt: &Interrupt, f: impl FnOnce() -> R + Send) -> (R, Option<PyErr>) {
    std::thread::scope(|s| {
        let work = s.spawn(f);
        let mut pending = None;
        while !work.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
            if pending.is_none() {
                if let Err(e) = py.check_signals() {
                    interrupt.raise(2);
                    pending = Some(e);
                }
            }
        }
        match work.join() {
            Ok(r) => (r, pending),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

/// The whole campaign here, in parallel (GIL released): the campaign JSON, or with `sample` the
/// Monte Carlo JSON (its grid run too), written to `json` and `report` as `ecam campaign`
/// (`--no-bound`) writes them; returns the JSON. Ctrl-C (`KeyboardInterrupt`) starts no new
/// run: the outputs are written with the runs that ended (`interrupted` in the JSON), then
/// the exception is raised.
#[pyfunction]
#[pyo3(signature = (plan, json = None, report = None, command = ""))]
fn campaign(py: Python<'_>, plan: &Plan, json: Option<PathBuf>, report: Option<PathBuf>, command: &str) -> PyResult<String> {
    let interrupt = Interrupt::default();
    let p = ecam_study::Plan {
        interrupt: interrupt.clone(),
        ..plan.inner.clone()
    };
    let kind = if p.sample.is_some() { "monte-carlo" } else { "campaign" };
    check_outputs(plan, kind, json.clone(), report.clone(), None)?;
    let (doc, signal) = watching_signals(
        py,
        &interrupt,
        || -> Result<Result<MonteCarloJson, CampaignJson>, ecam_study::StudyError> {
            if p.sample.is_some() {
                let (mc, _) = ecam_study::monte_carlo::run(&p)?;
                if let Some(j) = &json {
                    write_json(j, &mc)?;
                }
                if let Some(d) = &report {
                    report::write_monte_carlo_report(d, &mc, command)?;
                }
                return Ok(Ok(mc));
            }
            let c = ecam_study::campaign(&p)?;
            if let Some(j) = &json {
                write_json(j, &c)?;
            }
            if let Some(d) = &report {
                report::write_report(d, &c, command, &[])?;
            }
            Ok(Err(c))
        },
    );
    let text = match doc.map_err(err)? {
        Ok(mc) => crate::json(&mc)?,
        Err(c) => crate::json(&c)?,
    };
    match signal {
        Some(e) => Err(e),
        None => Ok(text),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Plan>()?;
    m.add_class::<Runner>()?;
    for f in [
        wrap_pyfunction!(check_outputs, m)?,
        wrap_pyfunction!(check_output_file, m)?,
        wrap_pyfunction!(campaign_json, m)?,
        wrap_pyfunction!(write_campaign, m)?,
        wrap_pyfunction!(write_monte_carlo, m)?,
        wrap_pyfunction!(sweep_row, m)?,
        wrap_pyfunction!(write_sweep, m)?,
        wrap_pyfunction!(campaign, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
