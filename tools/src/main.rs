//! `ecam`: emergency collision avoidance and mitigation by APF+MPC — command-line tool.

mod baseline;
mod campaign;
mod cases;
mod ga;
mod hj;
mod peers;
mod plot;
mod road;
mod sumo;

use clap::{Parser, Subcommand};
use ecam_core::model::ModelKind;
use ecam_core::mpc::QpBackend;
use ecam_core::scenario::{self, Case, Protection};
use ecam_core::sim::RunResult;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "ecam", version, about = "Emergency collision avoidance and mitigation with MPC and a line-charge artificial potential (Shang & Eskandarian 2023)", long_about = None)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Benchmarks against peers: `ecam bench peers` (ecam vs the same MPC in CasADi/IPOPT).
    Bench {
        #[command(subcommand)]
        what: peers::BenchCmd,
    },
    /// Run one case closed-loop: print the outcome, write the trajectory (JSON) and a plot.
    Run {
        /// Scenario file (TOML): one case, or a grid (then --case picks one).
        file: PathBuf,
        /// Vehicle model, overriding the file's.
        #[arg(long)]
        model: Option<ModelKind>,
        /// Driver protection (point charge at the driver's seat), overriding the file's.
        #[arg(long)]
        protection: Option<Protection>,
        /// Which case of a grid file (0-based).
        #[arg(long, default_value_t = 0)]
        case: usize,
        /// QP backend of the SQP: auto (default: boxqp up to 64 condensed variables, i.e. N ≤ 32,
        /// riccati above), riccati (interior point on the stage-wise QP, O(N)), boxqp (dense
        /// active set on the condensed QP, O(N³)) or clarabel (condensed).
        #[arg(long)]
        qp: Option<QpBackend>,
        /// Driver's point charge Q (C) when protection is on (default: the file's, 3 C).
        #[arg(long)]
        q: Option<f64>,
        /// Write the trajectory, inputs and solver statistics as JSON.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Plot the footprints over time and the inputs over time (.svg or .png).
        #[arg(long, value_name = "OUT.svg")]
        plot: Option<PathBuf>,
    },
    /// Run the paper's study: every case of the 8 scenarios, closed-loop, per model and
    /// protection mode, in parallel; write a JSON summary and a Markdown report with plots.
    Campaign {
        /// Vehicle model(s): unicycle, bicycle, or both.
        #[arg(long, default_value = "both")]
        model: String,
        /// Protection: on, off, or both.
        #[arg(long, default_value = "both")]
        protection: String,
        /// Scenarios to run, e.g. 1,2,5 (default: all 8).
        #[arg(long, value_delimiter = ',')]
        scenarios: Option<Vec<u32>>,
        /// Driver charge Q (C) when protection is on (default 3, the paper's choice).
        #[arg(long)]
        q: Option<f64>,
        /// Write the JSON summary here.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Write the Markdown report and its plots into this directory.
        #[arg(long, value_name = "DIR")]
        report: Option<PathBuf>,
        /// Parallel jobs (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// The networks folder holding the scenario files.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// Override a numeric scenario field in every case, e.g. --set mpc.horizon=30
        /// (repeatable; dotted paths as in scenario grids).
        #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = ecam_core::scenario::parse_override)]
        set: Vec<(String, f64)>,
        /// QP backend of the SQP in every case, overriding the files' (auto, the default; riccati;
        /// boxqp; clarabel: see `ecam run --help`).
        #[arg(long)]
        qp: Option<QpBackend>,
        /// Skip the offline upper bound (how many cases are avoidable at all).
        #[arg(long)]
        no_bound: bool,
        /// Put a baseline's results beside ours in the report (Tables 1 and 3): the JSON of an
        /// earlier `ecam campaign --controller hj --json …` or `--controller ga --json …` on the
        /// same cases (repeatable; checked case by case).
        #[arg(long, value_name = "BASELINE.json")]
        baseline: Vec<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Controller: mpc (APF+MPC), hj (HJ reachability baseline; run `ecam hj build` first;
        /// unicycle only; docs/hj.md) or ga (GA+APF: NSGA-II tunes the obstacle and road
        /// weights and Q per case, then runs APF+MPC with its choice; reported beside APF+MPC
        /// with protection on, Table 3; see docs/ga.md). With ga, --protection and --no-bound do
        /// not apply (Q is one of the GA's genes; --q sets the APF+MPC comparison's charge).
        #[arg(long, value_enum, default_value_t = campaign::ControllerKind::Mpc)]
        controller: campaign::ControllerKind,
        /// GA: wall-clock budget per case (s); the paper: 60.
        #[arg(long, default_value_t = 60.0)]
        budget_s: f64,
        /// GA: evaluation budget per case (closed-loop runs) instead of the wall clock; exactly
        /// reproducible.
        #[arg(long, value_name = "N")]
        ga_evals: Option<usize>,
        /// GA: population size (even, >= 4).
        #[arg(long, default_value_t = 16)]
        ga_pop: usize,
        /// GA: random seed (each case's seed is derived from it and the case).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The HJ value-function cache (`ecam hj build --out`).
        #[arg(long, default_value = hj::DEFAULT_CACHE)]
        hj_cache: PathBuf,
    },
    /// HJ reachability baseline: build and cache value functions, Air3D, solver timings.
    Hj {
        #[command(subcommand)]
        cmd: hj::HjCmd,
    },
    /// The charge sweep (paper Fig. SRDC): all cases with protection on at each driver
    /// charge; success and driver-position collision rate per charge.
    Sweep {
        /// Driver charges (C).
        #[arg(long, value_delimiter = ',', default_value = "1,3,5,7")]
        charges: Vec<f64>,
        /// Vehicle model.
        #[arg(long, default_value = "unicycle")]
        model: ModelKind,
        /// Scenarios to run (default: all 8).
        #[arg(long, value_delimiter = ',')]
        scenarios: Option<Vec<u32>>,
        /// Write the JSON here.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Write a table (sweep.md) and a plot (sweep.png) into this directory.
        #[arg(long, value_name = "DIR")]
        report: Option<PathBuf>,
        /// Parallel jobs (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// The networks folder holding the scenario files.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Offline upper bound: for every case, search (no time limit) for any collision-free
    /// open-loop input sequence; report how many cases are avoidable at all.
    Bound {
        /// Vehicle model.
        #[arg(long, default_value = "unicycle")]
        model: ModelKind,
        /// Scenarios (default: all 8).
        #[arg(long, value_delimiter = ',')]
        scenarios: Option<Vec<u32>>,
        /// Random sequences tried after the exhaustive part, per case.
        #[arg(long, default_value_t = 2000)]
        random: usize,
        /// Write the JSON here (per case: avoidable, the plan found, sequences tried).
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Compare with a campaign JSON (from `ecam campaign --json`): success against the bound.
        #[arg(long, value_name = "CAMPAIGN.json")]
        against: Option<PathBuf>,
        /// Parallel jobs (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// The networks folder holding the scenario files.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// The paper's case studies I–IV: protection on/off and the HJ-comparison states, with
    /// trajectory and input-vs-time plots, and Case IV's cooperative run, into a report
    /// directory.
    Cases {
        /// Write cases.md and the plots into this directory.
        #[arg(long, value_name = "DIR", default_value = "out/cases")]
        report: PathBuf,
        /// The networks folder holding the case files.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// The HJ value-function cache (`ecam hj build`): when present, the HJ-comparison states
        /// are also run with the HJ controller (Figs. COMPHJ1–3); when absent, the report says so.
        #[arg(long, default_value = hj::DEFAULT_CACHE)]
        hj_cache: PathBuf,
    },
    /// Run ecam inside SUMO traffic: `ecam sumo SCENARIO [--egos N] [--cooperative] [--steps S] [--gui]
    /// [--fcd OUT.xml] [--json OUT]`, `ecam sumo campaign` (runs the `ecam-sumo` binary with these
    /// arguments; `ecam sumo --help` lists them; docs/sumo.md).
    #[command(disable_help_flag = true)]
    Sumo {
        /// Arguments of ecam-sumo.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// The road ecam derives from a SUMO network: `ecam road FILE.net.xml --plot road.png --toml road.toml`.
    Road(road::RoadArgs),
    /// Plot the potential field of a scenario's scene (obstacles and road) at its start.
    Field {
        /// Scenario file (TOML).
        file: PathBuf,
        /// Output image (.png or .svg).
        #[arg(long, value_name = "OUT.png")]
        plot: PathBuf,
        /// Which case of a grid file (0-based).
        #[arg(long, default_value_t = 0)]
        case: usize,
        /// Advance the obstacles by this time (s) before plotting.
        #[arg(long, default_value_t = 0.0)]
        t: f64,
        /// View as x0,x1,y0,y1 (m); default: around the ego and obstacles.
        #[arg(long, value_delimiter = ',', num_args = 4)]
        extent: Option<Vec<f64>>,
        /// Grid cells along X.
        #[arg(long, default_value_t = 300)]
        cells: usize,
    },
}

fn pick(file: &Path, case: usize) -> Result<Case, String> {
    let mut cases = scenario::load(file).map_err(|e| e.to_string())?;
    let n = cases.len();
    if case >= n {
        return Err(format!("{}: --case {case} out of range: the file has {n} case(s)", file.display()));
    }
    Ok(cases.swap_remove(case))
}

#[derive(Serialize)]
struct RunJson<'a> {
    case: &'a str,
    source: String,
    grid_index: Option<usize>,
    params: &'a [(String, f64)],
    model: String,
    protection: String,
    state_names: &'a [&'a str],
    input_names: &'a [&'a str],
    replay: String,
    solve_time_median_s: f64,
    solve_time_p99_s: f64,
    solve_time_max_s: f64,
    #[serde(flatten)]
    run: &'a RunResult,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn replay_command(case: &Case) -> String {
    let mut s = format!("ecam run {}", case.source.display());
    if let Some(i) = case.grid_index {
        s += &format!(" --case {i}");
    }
    s += &format!(" --model {} --protection {}", case.file.model, case.file.protection);
    s
}

/// Print a line; a closed stdout (e.g. `| head`) is not an error worth a panic.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

fn check_plot_ext(p: &Path, what: &str) -> Result<(), String> {
    match p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) {
        Some(e) if e == "svg" || e == "png" => Ok(()),
        _ => Err(format!("{what} {}: plot file must end in .svg or .png", p.display())),
    }
}

#[allow(clippy::too_many_arguments)]
fn cmd_run(
    file: &Path,
    model: Option<ModelKind>,
    protection: Option<Protection>,
    case: usize,
    qp: Option<QpBackend>,
    q: Option<f64>,
    json: Option<&Path>,
    plot_out: Option<&Path>,
) -> Result<(), String> {
    if let Some(p) = plot_out {
        check_plot_ext(p, "--plot")?;
    }
    let mut c = pick(file, case)?;
    if let Some(m) = model {
        c = c.with_model(m);
    }
    if let Some(p) = protection {
        c = c.with_protection(p);
    }
    if let Some(b) = qp {
        c.file.mpc.qp = b;
    }
    if let Some(q) = q {
        if !(q >= 0.0 && q.is_finite()) {
            return Err(format!("--q {q}: must be a finite charge >= 0"));
        }
        c.file.protection_q = q;
    }
    let run = c.run().map_err(|e| format!("{}: {e}", file.display()))?;
    let mut times = run.solve_times();
    times.sort_by(|a, b| a.total_cmp(b));
    let (med, p99, max) = (
        percentile(&times, 0.5),
        percentile(&times, 0.99),
        times.last().copied().unwrap_or(f64::NAN),
    );
    say!(
        "{} [{} model, protection {}]: {}; {} control steps, solve time median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        c.name,
        c.file.model,
        c.file.protection,
        run.outcome.summary(),
        run.samples.len(),
        med * 1e3,
        p99 * 1e3,
        max * 1e3
    );
    if let Some(j) = json {
        let model = c.model();
        use ecam_core::model::VehicleModel;
        let out = RunJson {
            case: &c.name,
            source: c.source.display().to_string(),
            grid_index: c.grid_index,
            params: &c.params,
            model: c.file.model.to_string(),
            protection: c.file.protection.to_string(),
            state_names: model.state_names(),
            input_names: model.input_names(),
            replay: replay_command(&c),
            solve_time_median_s: med,
            solve_time_p99_s: p99,
            solve_time_max_s: max,
            run: &run,
        };
        write_parent(j)?;
        let text = serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?;
        std::fs::write(j, text).map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
        say!("wrote {}", j.display());
    }
    if let Some(p) = plot_out {
        write_parent(p)?;
        plot::plot_run(p, &c, &run).map_err(|e| format!("{}: {e}", p.display()))?;
        say!("wrote {}", p.display());
    }
    Ok(())
}

fn write_parent(p: &Path) -> Result<(), String> {
    if let Some(d) = p.parent() {
        if !d.as_os_str().is_empty() {
            std::fs::create_dir_all(d).map_err(|e| format!("{}: cannot create directory: {e}", d.display()))?;
        }
    }
    Ok(())
}

fn cmd_field(file: &Path, out: &Path, case: usize, t: f64, extent: Option<Vec<f64>>, cells: usize) -> Result<(), String> {
    if !(t >= 0.0 && t.is_finite()) {
        return Err(format!("--t {t}: must be a finite time >= 0"));
    }
    if !(10..=4000).contains(&cells) {
        return Err(format!("--cells {cells}: must be in 10..=4000"));
    }
    let ext = match extent {
        None => None,
        Some(v) => {
            let a = [v[0], v[1], v[2], v[3]];
            if !(a.iter().all(|x| x.is_finite()) && a[1] > a[0] && a[3] > a[2]) {
                return Err(format!("--extent {v:?}: must be x0,x1,y0,y1 with x1 > x0 and y1 > y0"));
            }
            Some(a)
        }
    };
    check_plot_ext(out, "--plot")?;
    let c = pick(file, case)?;
    let mut obs = c.obstacles();
    if t > 0.0 {
        for o in obs.iter_mut() {
            o.advance(t, (t / 0.005).ceil() as usize);
        }
    }
    write_parent(out)?;
    plot::plot_field(out, &c, &obs, ext, cells).map_err(|e| format!("{}: {e}", out.display()))?;
    say!("wrote {}", out.display());
    Ok(())
}

fn parse_models(s: &str) -> Result<Vec<ModelKind>, String> {
    match s {
        "both" => Ok(vec![ModelKind::Unicycle, ModelKind::Bicycle]),
        o => Ok(vec![o.parse().map_err(|e: String| format!("--model: {e} (or both)"))?]),
    }
}

fn parse_protections(s: &str) -> Result<Vec<Protection>, String> {
    match s {
        "both" => Ok(vec![Protection::On, Protection::Off]),
        o => Ok(vec![o.parse().map_err(|e: String| format!("--protection: {e} (or both)"))?]),
    }
}

fn default_jobs(jobs: Option<usize>) -> Result<usize, String> {
    match jobs {
        Some(0) => Err("--jobs 0: must be at least 1".into()),
        Some(j) => Ok(j),
        None => Ok(std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)),
    }
}

fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("ecam {}", args.join(" "))
}

#[allow(clippy::too_many_arguments)]
fn cmd_campaign(
    model: &str,
    protection: &str,
    scenarios: Option<Vec<u32>>,
    q: Option<f64>,
    json: Option<&Path>,
    report: Option<&Path>,
    jobs: Option<usize>,
    networks: &Path,
    (overrides, qp): (Vec<(String, f64)>, Option<QpBackend>),
    no_bound: bool,
    quiet: bool,
    controller: campaign::ControllerKind,
    ga_args: ga::GaArgs,
    hj_cache: &Path,
    baselines: &[PathBuf],
) -> Result<(), String> {
    // read the baselines first: a bad file fails before the runs, not after
    let baselines = baselines.iter().map(|p| baseline::load(p)).collect::<Result<Vec<_>, _>>()?;
    if let Some(q) = q {
        if !(q >= 0.0 && q.is_finite()) {
            return Err(format!("--q {q}: must be a finite charge >= 0"));
        }
    }
    let plan = campaign::Plan {
        controller,
        hj_cache: hj_cache.to_path_buf(),
        networks: networks.to_path_buf(),
        models: parse_models(model)?,
        protections: parse_protections(protection)?,
        scenarios: scenarios.unwrap_or_else(|| (1..=8).collect()),
        q_on: q,
        jobs: default_jobs(jobs)?,
        progress: !quiet,
        overrides,
        qp,
    };
    if controller == campaign::ControllerKind::Ga {
        return ga::cmd(&plan, &ga_args, json, report, &command_line());
    }
    let mut out = campaign::run(&plan)?;
    if !no_bound {
        out.bound = campaign::bound(&plan)?;
    }
    for r in &out.runs {
        let per: Vec<String> = r
            .scenarios
            .iter()
            .map(|s| format!("{}:{}/{}", s.id, s.successes, s.cases))
            .collect();
        say!(
            "{} model, protection {}: success {}/{} = {:.2} %, driver-position collisions {}/{} = {:.2} %  [per scenario {}]",
            r.model,
            r.protection,
            r.successes,
            r.cases,
            r.success_rate,
            r.driver_collisions,
            r.cases,
            r.driver_collision_rate,
            per.join(" ")
        );
    }
    for b in &out.bound {
        let on_av = out
            .cases
            .iter()
            .filter(|c| c.model == b.model && c.protection == "on" && c.success && b.avoidable.contains(&(c.scenario, c.case)))
            .count();
        say!(
            "{} model: {}/{} cases avoidable at all (offline search, {:.1} s); the MPC (protection on) solved {on_av} of them",
            b.model,
            b.avoidable.len(),
            b.cases,
            b.search_time_s
        );
    }
    say!(
        "{} runs in {:.1} s wall time ({} jobs); solve time per step: median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        out.cases.len(),
        out.wall_time_s,
        out.jobs,
        out.solve_time.median_ms,
        out.solve_time.p99_ms,
        out.solve_time.max_ms
    );
    for l in baseline::summary_lines(&baselines) {
        say!("{l}");
    }
    if let Some(j) = json {
        write_parent(j)?;
        let text = serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?;
        std::fs::write(j, text).map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
        say!("wrote {}", j.display());
    }
    if let Some(d) = report {
        let p = campaign::write_report(d, &out, &command_line(), networks, &baselines)?;
        say!("wrote {}", p.display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_sweep(
    charges: &[f64],
    model: ModelKind,
    scenarios: Option<Vec<u32>>,
    json: Option<&Path>,
    report: Option<&Path>,
    jobs: Option<usize>,
    networks: &Path,
    quiet: bool,
) -> Result<(), String> {
    if charges.is_empty() || charges.iter().any(|q| !(*q >= 0.0 && q.is_finite())) {
        return Err(format!("--charges {charges:?}: need finite charges >= 0"));
    }
    let mut rows = vec![];
    for &q in charges {
        let plan = campaign::Plan {
            controller: campaign::ControllerKind::Mpc,
            hj_cache: hj::DEFAULT_CACHE.into(),
            networks: networks.to_path_buf(),
            models: vec![model],
            protections: vec![Protection::On],
            scenarios: scenarios.clone().unwrap_or_else(|| (1..=8).collect()),
            q_on: Some(q),
            jobs: default_jobs(jobs)?,
            progress: !quiet,
            overrides: vec![],
            qp: None,
        };
        let out = campaign::run(&plan)?;
        let r = &out.runs[0];
        say!(
            "Q = {q} C: success {:.2} % ({}/{}), driver-position collisions {:.2} % ({}/{})",
            r.success_rate,
            r.successes,
            r.cases,
            r.driver_collision_rate,
            r.driver_collisions,
            r.cases
        );
        rows.push(serde_json::json!({"q": q, "cases": r.cases, "successes": r.successes, "driver_collisions": r.driver_collisions, "success_rate": r.success_rate, "driver_collision_rate": r.driver_collision_rate, "scenarios": r.scenarios}));
    }
    let doc = serde_json::json!({"model": model.to_string(), "sweep": rows});
    if let Some(j) = json {
        write_parent(j)?;
        std::fs::write(j, serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?)
            .map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
        say!("wrote {}", j.display());
    }
    if let Some(d) = report {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
        let mut md = format!(
            "# Charge sweep ({model} model, protection on)

Produced by `{}`.

| Q [C] | success rate | driver-position collision rate |
|---|---|---|
",
            command_line()
        );
        let (mut s, mut dr) = (vec![], vec![]);
        for r in &rows {
            let sr = r["success_rate"].as_f64().unwrap_or(f64::NAN);
            let dd = r["driver_collision_rate"].as_f64().unwrap_or(f64::NAN);
            md += &format!(
                "| {} | {:.2} % | {:.2} % |
",
                r["q"], sr, dd
            );
            s.push(sr);
            dr.push(dd);
        }
        md += "
The paper (Fig. SRDC) finds 3 C the better trade-off: a much lower driver-position collision rate than 1 C and a higher success rate than 5 C and 7 C.

![sweep](sweep.png)
";
        let p = d.join("sweep.png");
        plot::sweep_chart(&p, charges, &s, &dr).map_err(|e| format!("{}: {e}", p.display()))?;
        std::fs::write(d.join("sweep.md"), md).map_err(|e| format!("{}: {e}", d.display()))?;
        say!("wrote {}", d.join("sweep.md").display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_bound(
    model: ModelKind,
    scenarios: Option<Vec<u32>>,
    random: usize,
    json: Option<&Path>,
    against: Option<&Path>,
    jobs: Option<usize>,
    networks: &Path,
    quiet: bool,
) -> Result<(), String> {
    use ecam_core::sim::bound::{search, BoundConfig};
    use rayon::prelude::*;
    let ids = scenarios.unwrap_or_else(|| (1..=8).collect());
    let cases = campaign::load_cases(networks, &ids)?;
    let cfg = BoundConfig {
        random,
        ..BoundConfig::default()
    };
    let pb = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(cases.len() as u64)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(default_jobs(jobs)?)
        .build()
        .map_err(|e| e.to_string())?;
    let t0 = std::time::Instant::now();
    let results: Vec<(u32, usize, ecam_core::sim::bound::BoundResult)> = pool.install(|| {
        cases
            .par_iter()
            .map(|(id, c)| {
                let c = c.clone().with_model(model);
                let r = search(&c.model(), &c.body(), &c.road, &c.ego_state(), &c.obstacles(), &c.file.sim, &cfg);
                pb.inc(1);
                (*id, c.grid_index.unwrap_or(0), r)
            })
            .collect()
    });
    pb.finish_and_clear();
    let campaign_json: Option<serde_json::Value> = match against {
        None => None,
        Some(p) => Some(
            serde_json::from_str(&std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?)
                .map_err(|e| format!("{}: {e}", p.display()))?,
        ),
    };
    let mut total = (0, 0);
    let mut per = vec![];
    for &id in &ids {
        let sel: Vec<_> = results.iter().filter(|r| r.0 == id).collect();
        let av = sel.iter().filter(|r| r.2.avoidable).count();
        total.0 += av;
        total.1 += sel.len();
        let mut line = format!("scenario {id}: {av}/{} avoidable", sel.len());
        if let Some(cj) = &campaign_json {
            for run in cj["runs"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|r| r["model"] == model.to_string())
            {
                let ok: Vec<(usize, bool)> = cj["cases"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter(|c| c["scenario"] == id && c["model"] == run["model"] && c["protection"] == run["protection"])
                    .map(|c| (c["case"].as_u64().unwrap_or(0) as usize, c["success"].as_bool().unwrap_or(false)))
                    .collect();
                let succ_avoidable = ok
                    .iter()
                    .filter(|(k, s)| *s && sel.iter().any(|r| r.1 == *k && r.2.avoidable))
                    .count();
                let succ_not_found = ok
                    .iter()
                    .filter(|(k, s)| *s && sel.iter().any(|r| r.1 == *k && !r.2.avoidable))
                    .count();
                line += &format!(
                    "; protection {}: MPC solved {succ_avoidable}/{av} of them{}",
                    run["protection"].as_str().unwrap_or("?"),
                    if succ_not_found > 0 {
                        format!(" (+{succ_not_found} the search missed)")
                    } else {
                        String::new()
                    }
                );
            }
        }
        say!("{line}");
        per.push(serde_json::json!({"id": id, "cases": sel.len(), "avoidable": av}));
    }
    say!(
        "all: {}/{} cases avoidable ({:.2} %), search took {:.1} s",
        total.0,
        total.1,
        100.0 * total.0 as f64 / total.1.max(1) as f64,
        t0.elapsed().as_secs_f64()
    );
    if let Some(j) = json {
        write_parent(j)?;
        let doc = serde_json::json!({
            "model": model.to_string(),
            "config": cfg,
            "scenarios": per,
            "avoidable": total.0,
            "cases": total.1,
            "per_case": results.iter().map(|(id, k, r)| serde_json::json!({"scenario": id, "case": k, "avoidable": r.avoidable, "tried": r.tried, "plan": r.plan})).collect::<Vec<_>>(),
        });
        std::fs::write(j, serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?)
            .map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
        say!("wrote {}", j.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Bench { what } => peers::run(what),
        Cmd::Run {
            file,
            model,
            protection,
            case,
            qp,
            q,
            json,
            plot,
        } => cmd_run(&file, model, protection, case, qp, q, json.as_deref(), plot.as_deref()),
        Cmd::Campaign {
            model,
            protection,
            scenarios,
            q,
            json,
            report,
            jobs,
            networks,
            set,
            qp,
            no_bound,
            quiet,
            controller,
            budget_s,
            ga_evals,
            ga_pop,
            seed,
            hj_cache,
            baseline,
        } => cmd_campaign(
            &model,
            &protection,
            scenarios,
            q,
            json.as_deref(),
            report.as_deref(),
            jobs,
            &networks,
            (set, qp),
            no_bound,
            quiet,
            controller,
            ga::GaArgs {
                budget_s,
                evals: ga_evals,
                seed,
                pop: ga_pop,
            },
            &hj_cache,
            &baseline,
        ),
        Cmd::Hj { cmd } => hj::run(cmd),
        Cmd::Cases {
            report,
            networks,
            hj_cache,
        } => cases::run(&networks, &report, &hj_cache).map(|md| {
            for l in md
                .lines()
                .filter(|l| ["| protection", "| HJ", "| one", "| coop", "## "].iter().any(|p| l.starts_with(p)))
            {
                say!("{l}");
            }
            say!("wrote {}", report.join("cases.md").display());
        }),
        Cmd::Bound {
            model,
            scenarios,
            random,
            json,
            against,
            jobs,
            networks,
            quiet,
        } => cmd_bound(
            model,
            scenarios,
            random,
            json.as_deref(),
            against.as_deref(),
            jobs,
            &networks,
            quiet,
        ),
        Cmd::Sweep {
            charges,
            model,
            scenarios,
            json,
            report,
            jobs,
            networks,
            quiet,
        } => cmd_sweep(
            &charges,
            model,
            scenarios,
            json.as_deref(),
            report.as_deref(),
            jobs,
            &networks,
            quiet,
        ),
        Cmd::Field {
            file,
            plot,
            case,
            t,
            extent,
            cells,
        } => cmd_field(&file, &plot, case, t, extent, cells),
        Cmd::Sumo { args } => sumo::exec(&args),
        Cmd::Road(a) => road::run(&a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
