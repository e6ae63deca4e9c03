//! `ecam-sumo`: ecam's egos in real SUMO traffic (libsumo in process). `ecam sumo ...` runs this
//! binary with the same arguments. See docs/sumo.md.

use clap::{Args, Parser, Subcommand};
use ecam_sumo::experiment::{self, Report, RunOptions};
use ecam_sumo::scenario;
use ecam_sumo::temp::Owned;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

/// What can go wrong in the binary.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    #[error(transparent)]
    Run(#[from] experiment::RunError),
    #[error(transparent)]
    Sumo(#[from] ecam_sumo::session::SumoError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    #[error("the run ended early: {0}")]
    Ended(String),
    #[error("{0}")]
    Campaign(String),
    #[error(transparent)]
    Jobs(#[from] ecam_batch::JobsError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CliError + '_ {
    move |source| CliError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Write JSON through the workspace's atomic writer (a temporary file renamed over the target).
fn write_json(path: &Path, v: &impl serde::Serialize) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(v)?;
    ecam_core::output::write_atomic(path, text).map_err(io_err(path))
}

#[derive(Parser, Debug)]
#[command(
    name = "ecam-sumo",
    about = "Run ecam inside SUMO traffic: SUMO moves the background traffic, rule breakers create the emergency, ecam's MPC controls the egos",
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// SUMO experiment file (networks/<road>/sumo-*.toml; format in docs/sumo.md).
    #[arg(required = true)]
    scenario: Option<PathBuf>,
    /// Which case of a grid case file (the paper's scenario files; overrides the file's case_index).
    #[arg(long)]
    case: Option<usize>,
    /// Control the first N of the file's [[ego]]s (the others drive as ordinary SUMO vehicles); default: all.
    #[arg(long)]
    egos: Option<usize>,
    /// One cooperative MPC for all ecam egos (one potential-energy objective, ego–ego energy included).
    #[arg(long)]
    cooperative: bool,
    /// Stop after S steps (default: the file's t_max / step length).
    #[arg(long)]
    steps: Option<usize>,
    /// Watch in sumo-gui (through TraCI; needs a display).
    #[arg(long)]
    gui: bool,
    /// Write SUMO's floating-car data (FCD) here; SUMO's collision output goes beside it (OUT.collisions.xml) unless --collision-output is given.
    #[arg(long, value_name = "OUT.xml")]
    fcd: Option<PathBuf>,
    /// Write SUMO's collision output here.
    #[arg(long, value_name = "OUT.xml")]
    collision_output: Option<PathBuf>,
    /// Write the JSON summary (outcomes, ego trajectories, events, SUMO's collisions, bridge cost) here.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
    /// Every ego is driven by SUMO only (the uncontrolled reference run).
    #[arg(long)]
    uncontrolled: bool,
    /// Factor on the background traffic of the route files (overrides the file's `background`; 0 = none).
    #[arg(long)]
    background: Option<f64>,
    /// Seconds of SUMO time before the egos and breakers are inserted, so that background traffic fills the roads (overrides the file's `warmup`).
    #[arg(long)]
    warmup: Option<f64>,
    /// SUMO's random seed (overrides the file's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Also run the standalone simulator on the experiment's case file and print its outcome beside SUMO's.
    #[arg(long)]
    standalone: bool,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Smoke check of a network: insert one vehicle on ROUTE, let SUMO drive it, print (JSON) the
    /// edges it visited and the distance it covered.
    Drive {
        /// The .sumocfg.
        sumocfg: PathBuf,
        /// Route id of the .rou.xml.
        #[arg(long)]
        route: String,
        /// Simulated time (s).
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        /// Step length (s).
        #[arg(long, default_value_t = 0.1)]
        step_length: f64,
    },
    /// Run every SUMO experiment (networks/*/sumo-*.toml) with background traffic, one process per
    /// experiment, and report success rates beside the standalone simulator's (experiments whose
    /// case file names cooperative vehicles run with --cooperative).
    Campaign {
        /// Folder with the networks.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// Factor on the background traffic (default 1: the route files' flows).
        #[arg(long, default_value_t = 1.0)]
        background: f64,
        /// Seconds of warm-up before each experiment, so that the background traffic has reached the scene.
        #[arg(long, default_value_t = 60.0)]
        warmup: f64,
        /// Parallel processes (libsumo is one simulation per process; 1 to 4 per core).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Write the campaign summary (JSON) here.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
        /// Keep each experiment's JSON report in this folder.
        #[arg(long, value_name = "DIR")]
        out_dir: Option<PathBuf>,
    },
}

/// The report for humans (a closed stdout is not an error: the JSON is written before).
fn print_report(r: &Report) -> std::io::Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(
        o,
        "{} [{}]: {} steps of {} s (ended: {}; SUMO time at t = 0: {:.2} s){}",
        r.name,
        r.scenario,
        r.steps,
        r.dt,
        r.ended,
        r.sumo_time_offset,
        if r.cooperative { ", cooperative" } else { "" }
    )?;
    for n in &r.notes {
        writeln!(o, "  note: {n}")?;
    }
    for e in &r.egos {
        let eng = e.engaged_at.map(|t| format!(", ecam engaged at t = {t:.2} s")).unwrap_or_default();
        writeln!(o, "  ego {} ({:?}{eng}): {}", e.id, e.control, e.outcome.summary())?;
        if let Some(s) = &e.sumo_reported {
            writeln!(
                o,
                "    SUMO reported a {} collision with {} at t = {:.2} s (footprints overlap: {})",
                s.kind, s.with, s.t, s.footprints_overlap
            )?;
        }
    }
    for ev in &r.events {
        writeln!(o, "  event t = {:.2} s {}: {}", ev.t, ev.vehicle, ev.what)?;
    }
    if let Some(s) = &r.standalone {
        for (i, x) in s.outcomes.iter().enumerate() {
            writeln!(o, "  standalone ego {i}: {x}")?;
        }
    }
    writeln!(
        o,
        "  bridge cost per step: mean {:.1} µs, max {:.1} µs ({:.1} vehicles in context on average)",
        r.bridge_cost.mean_us, r.bridge_cost.max_us, r.bridge_cost.mean_context_vehicles
    )
}

fn run_one(a: &RunArgs) -> Result<(), CliError> {
    let path = a.scenario.as_ref().ok_or(CliError::Campaign("missing SCENARIO".into()))?;
    let loaded = scenario::load_case(path, a.case)?;
    let collision_output = a
        .collision_output
        .clone()
        .or_else(|| a.fcd.as_ref().map(|f| f.with_extension("collisions.xml")));
    let opt = RunOptions {
        egos: a.egos,
        cooperative: a.cooperative || loaded.file.cooperative,
        steps: a.steps,
        gui: a.gui,
        fcd: a.fcd.clone(),
        collision_output,
        uncontrolled: a.uncontrolled,
        background: a.background,
        warmup: a.warmup,
        seed: a.seed,
        standalone: a.standalone,
        // SIGINT and SIGTERM end the run at the next step (SUMO closed, outputs written)
        interrupt: Some(ecam_batch::Interrupt::catch()),
    };
    for p in [&opt.fcd, &opt.collision_output, &a.json].into_iter().flatten() {
        if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).map_err(io_err(d))?;
        }
    }
    let report = experiment::run(&loaded, &opt)?;
    if let Some(j) = &a.json {
        write_json(j, &report)?;
    }
    // stdout may be closed (a pipe whose reader left): the JSON is already written
    let _ = print_report(&report);
    if report.failed() || report.ended.starts_with("signal") {
        return Err(CliError::Ended(report.ended));
    }
    Ok(())
}

fn experiments(dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let mut v = vec![];
    let rd = std::fs::read_dir(dir).map_err(io_err(dir))?;
    for d in rd.flatten() {
        if let Ok(inner) = std::fs::read_dir(d.path()) {
            for f in inner.flatten() {
                let n = f.file_name().to_string_lossy().to_string();
                if n.starts_with("sumo-") && n.ends_with(".toml") {
                    v.push(f.path());
                }
            }
        }
    }
    v.sort();
    Ok(v)
}

/// " case K" for a run of case K of a grid, "" for an experiment of one case.
fn case_label(case: Option<usize>) -> String {
    case.map(|k| format!(" case {k}")).unwrap_or_default()
}

fn campaign(
    networks: &Path,
    background: f64,
    warmup: f64,
    jobs: usize,
    json: Option<&Path>,
    out_dir: Option<&Path>,
    quiet: bool,
) -> Result<(), CliError> {
    ecam_batch::check_jobs(jobs)?;
    let files = experiments(networks)?;
    if files.is_empty() {
        return Err(CliError::Campaign(format!(
            "{}: no sumo-*.toml experiment files",
            networks.display()
        )));
    }
    let exe = std::env::current_exe().map_err(io_err(Path::new("ecam-sumo")))?;
    // the experiments' reports: kept in --out-dir, else removed when the campaign ends
    let (tmp, _reports) = match out_dir {
        Some(d) => (d.to_path_buf(), None),
        None => {
            let own = Owned::in_temp_dir("ecam-sumo-campaign", None);
            (own.path().to_path_buf(), Some(own))
        }
    };
    std::fs::create_dir_all(&tmp).map_err(io_err(&tmp))?;
    // one job per experiment, or per case when the experiment names a grid without case_index
    // (the paper's scenario files); experiments whose case names cooperative vehicles (Case IV)
    // run cooperatively, so that SUMO and the standalone simulator run the same setting
    let mut work: Vec<(usize, Option<usize>, bool)> = vec![];
    for (fi, f) in files.iter().enumerate() {
        let l = scenario::load_case(f, Some(0))?;
        let coop = !l.case.file.cooperative.is_empty();
        if l.n_cases > 1 && l.file.case_index.is_none() {
            work.extend((0..l.n_cases).map(|k| (fi, Some(k), coop)));
        } else {
            work.push((fi, None, coop));
        }
    }
    // SIGINT / SIGTERM: no new run starts, the runs under way end (they get a terminal's signal
    // too, and write their reports), and the summary of what ran is written
    let stop = ecam_batch::Interrupt::catch();
    let bar = ecam_batch::progress_bar(!quiet, work.len(), "runs");
    let ran = ecam_batch::par_map_until(jobs, &work, &bar, &stop, |&(fi, case, coop)| {
        let f = &files[fi];
        // the file's index too: two network folders may hold experiments of one name
        let stem = f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let stem = format!("{fi}-{stem}");
        let out = tmp.join(match case {
            Some(k) => format!("{stem}-case{k}.json"),
            None => format!("{stem}.json"),
        });
        let mut cmd = Command::new(&exe);
        cmd.arg(f);
        if let Some(k) = case {
            cmd.arg("--case").arg(k.to_string());
        }
        if coop {
            cmd.arg("--cooperative");
        }
        let r = cmd
            .arg("--json")
            .arg(&out)
            .arg("--standalone")
            .arg("--background")
            .arg(background.to_string())
            .arg("--warmup")
            .arg(warmup.to_string())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .output()
            .map_err(|e| e.to_string())
            .and_then(|o| {
                if o.status.success() {
                    std::fs::read_to_string(&out).map_err(|e| format!("{}: {e}", out.display()))
                } else {
                    Err(String::from_utf8_lossy(&o.stderr).trim().to_string())
                }
            });
        bar.set_message(format!("{stem}{}", case_label(case)));
        r
    })?;
    // a run the interrupt did not start (the signal is set once one is left out)
    let not_run = || format!("not run: the campaign was interrupted ({})", stop.signal().unwrap_or("a signal"));
    let results: Vec<(usize, Option<usize>, Result<String, String>)> = work
        .iter()
        .zip(ran)
        .map(|(&(fi, case, _), r)| (fi, case, r.unwrap_or_else(|| Err(not_run()))))
        .collect();
    let mut rows = vec![];
    let (mut n, mut ok_sumo, mut ok_early, mut ok_alone, mut errors, mut void) = (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
    println!(
        "{:<48} {:>6} {:>8} {:>12} {:>11} {:>13}  first case",
        "experiment", "cases", "SUMO", "SUMO@t_end", "standalone", "inconclusive"
    );
    for (fi, f) in files.iter().enumerate() {
        let (mut fn_, mut fs, mut fa, mut fe, mut cases, mut first) = (0usize, 0usize, 0usize, 0usize, 0usize, String::new());
        let mut fv = 0usize;
        for (_, case, r) in results.iter().filter(|(i, _, _)| *i == fi) {
            let text = match r {
                Ok(t) => t,
                Err(t) => {
                    errors += 1;
                    println!("{:<48}{}: ERROR {t}", f.display(), case_label(*case));
                    rows.push(serde_json::json!({"experiment": f.display().to_string(), "case": case, "error": t}));
                    continue;
                }
            };
            let v: serde_json::Value = serde_json::from_str(text)?;
            let egos = v["egos"].as_array().cloned().unwrap_or_default();
            let ecam: Vec<&serde_json::Value> = egos.iter().filter(|e| e["control"] == "ecam").collect();
            let s_ok = ecam
                .iter()
                .filter(|e| e["outcome"]["result"] == "success" || e["outcome"]["result"] == "arrived")
                .count();
            // the declared emergency did not happen as declared: neither a success nor a failure
            let s_void = ecam.iter().filter(|e| e["outcome"]["result"] == "inconclusive").count();
            fv += s_void;
            let alone: Vec<bool> = v["standalone"]["success"]
                .as_array()
                .map(|a| a.iter().map(|b| b.as_bool().unwrap_or(false)).collect())
                .unwrap_or_default();
            let a_ok = alone.iter().take(ecam.len()).filter(|&&b| b).count();
            // SUMO's outcome judged at the standalone run's end (its termination rule: distances
            // non-decreasing), for a like-with-like comparison: a later collision counts as success
            let s_early = ecam
                .iter()
                .enumerate()
                .filter(|(j, e)| {
                    let o = &e["outcome"];
                    let t_end = v["standalone"]["trajectories"][*j]
                        .as_array()
                        .and_then(|t| t.last())
                        .and_then(|l| l[0].as_f64())
                        .unwrap_or(f64::INFINITY);
                    o["result"] == "success"
                        || o["result"] == "arrived"
                        || (o["result"] == "collision" && o["t"].as_f64().is_some_and(|t| t > t_end + 1e-9))
                })
                .count();
            fe += s_early;
            cases += 1;
            fn_ += ecam.len();
            fs += s_ok;
            fa += a_ok;
            if first.is_empty() {
                let desc: Vec<String> = ecam
                    .iter()
                    .map(|e| {
                        let o = &e["outcome"];
                        let id = e["id"].as_str().unwrap_or("?");
                        match o["result"].as_str() {
                            Some("collision") => format!("{id}: collision with {}", o["with"].as_str().unwrap_or("?")),
                            Some(r) => format!("{id}: {r}"),
                            None => "?".into(),
                        }
                    })
                    .collect();
                first = desc.join("; ");
            }
            rows.push(serde_json::json!({
                "experiment": f.display().to_string(), "case": case,
                "sumo_success": s_ok, "sumo_inconclusive": s_void, "sumo_success_at_standalone_end": s_early, "egos": ecam.len(),
                "standalone_success": a_ok, "standalone_egos": alone.len(),
                "report": v,
            }));
        }
        n += fn_;
        ok_sumo += fs;
        ok_early += fe;
        ok_alone += fa;
        void += fv;
        // a file none of whose runs ended has no rates: a dash, not 0/0
        let of = |k: usize| if fn_ > 0 { format!("{k}/{fn_}") } else { "-".into() };
        println!(
            "{:<48} {cases:>6} {:>8} {:>12} {:>11} {:>13}  {first}",
            f.display(),
            of(fs),
            of(fe),
            of(fa),
            of(fv)
        );
    }
    let rate = |a: usize| 100.0 * a as f64 / n as f64;
    if n == 0 {
        let runs = if errors == 1 { "run" } else { "runs" };
        println!("no ecam ego ran to its end: no success rate ({errors} {runs} FAILED)");
    } else {
        println!(
        "success rate of the ecam egos: SUMO {ok_sumo}/{n} ({:.0}%; {ok_early}/{n} = {:.0}% judged at the standalone run's end; {void} inconclusive), standalone {ok_alone}/{n} ({:.0}%), background traffic ×{background} after {warmup} s of warm-up{}",
        rate(ok_sumo),
        rate(ok_early),
        rate(ok_alone),
        if errors > 0 { format!("; {errors} runs FAILED") } else { String::new() }
    );
    }
    if let Some(j) = json {
        let s = serde_json::json!({"background": background, "warmup": warmup, "egos": n, "sumo_success": ok_sumo, "sumo_inconclusive": void, "sumo_success_at_standalone_end": ok_early, "standalone_success": ok_alone, "errors": errors, "experiments": rows});
        write_json(j, &s)?;
    }
    if let Some(sig) = stop.signal() {
        return Err(CliError::Campaign(format!(
            "interrupted by {}: {errors} of the {} runs did not end or failed (not run, ended by the signal, or an error); the summary has the others",
            sig,
            work.len()
        )));
    }
    if errors > 0 {
        return Err(CliError::Campaign(format!("{errors} experiment runs failed")));
    }
    Ok(())
}

fn drive(sumocfg: &Path, route: &str, seconds: f64, step_length: f64) -> Result<(), CliError> {
    use ecam_sumo::session::{Session, SessionConfig};
    let mut cfg = SessionConfig::new(sumocfg, step_length);
    cfg.args.extend(["--scale", "0"].map(String::from));
    let mut s = Session::start(&cfg)?;
    s.add_vehicle("probe", route, "DEFAULT_VEHTYPE", "base", "max", "best")?;
    let mut edges: Vec<String> = vec![];
    let mut distance = 0.0;
    let mut last: Option<(f64, f64)> = None;
    let mut arrived_at = None;
    let n = (seconds / step_length).round() as usize;
    for k in 0..n {
        s.step()?;
        match s.vehicle_state("probe")? {
            Some((p, _, _)) => {
                if let Some((x, y)) = last {
                    distance += (p.x - x).hypot(p.y - y);
                }
                last = Some((p.x, p.y));
                let e: String = s.road_of("probe")?;
                if !e.starts_with(':') && edges.last() != Some(&e) {
                    edges.push(e);
                }
            }
            None if last.is_some() => {
                arrived_at = Some((k + 1) as f64 * step_length);
                break;
            }
            None => {}
        }
    }
    let route_edges = s.route_edges(route)?;
    s.close()?;
    let v = serde_json::json!({"route": route, "route_edges": route_edges, "edges": edges, "distance": distance, "arrived_at": arrived_at});
    let _ = writeln!(std::io::stdout(), "{v}");
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.cmd {
        Some(Cmd::Campaign {
            networks,
            background,
            warmup,
            jobs,
            json,
            out_dir,
            quiet,
        }) => campaign(networks, *background, *warmup, *jobs, json.as_deref(), out_dir.as_deref(), *quiet),
        Some(Cmd::Drive {
            sumocfg,
            route,
            seconds,
            step_length,
        }) => drive(sumocfg, route, *seconds, *step_length),
        None => run_one(&cli.run),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ecam-sumo: error: {e}");
            ExitCode::FAILURE
        }
    }
}
