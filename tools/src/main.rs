//! `ecam`: emergency collision avoidance and mitigation by APF+MPC — command-line tool. It parses
//! the arguments, checks the output paths, calls the libraries (`ecam-core` for one case,
//! `ecam-study` for the study) and prints.

mod hj;
mod peers;
mod profile;
mod road;
mod run;
mod study;
mod sumo;
mod terminal;

use clap::{Parser, Subcommand};
use ecam_core::model::ModelKind;
use ecam_core::mpc::QpBackend;
use ecam_core::sim::bound::BoundConfig;
use ecam_study::ControllerKind;
use std::path::PathBuf;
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
    Run(run::RunArgs),
    /// Run the paper's study: every case of the 8 scenarios, closed-loop, per model and
    /// protection mode, in parallel; write a JSON summary and a Markdown report with plots.
    ///
    /// SIGINT or SIGTERM (Ctrl-C) starts no new run: the JSON and the report are written with
    /// the runs that ended (the others counted under `interrupted`, no bound) and the exit code
    /// is 130 (SIGINT) or 143 (SIGTERM), 128 + the signal's; a second signal ends it at once.
    Campaign {
        /// Vehicle model(s): unicycle, bicycle, or both.
        #[arg(long, default_value = "both")]
        model: String,
        /// Protection: on, off, or both.
        #[arg(long, default_value = "both")]
        protection: String,
        #[command(flatten)]
        study: study::StudyArgs,
        /// Driver charge Q (C) when protection is on (default 3, the paper's choice).
        #[arg(long)]
        q: Option<f64>,
        /// Write the JSON summary here (checked before any case runs).
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Write the Markdown report and its plots into this directory: a new or empty one, or
        /// an earlier report, which is replaced as a whole once the new one is complete.
        #[arg(long, value_name = "DIR")]
        report: Option<PathBuf>,
        /// QP backend of the SQP in every case, overriding the files' (auto, the default; riccati;
        /// boxqp; clarabel: see `ecam run --help`).
        #[arg(long)]
        qp: Option<QpBackend>,
        /// Skip the offline upper bounds (how many cases are avoidable at all, by the paper's
        /// rule and by the strict rule; how many of the others are protectable).
        #[arg(long)]
        no_bound: bool,
        /// Put a baseline's results beside ours in the report: the JSON of an earlier `ecam
        /// campaign --controller hj --json …` or `--controller ga --json …` on the same cases
        /// (Tables 1 and 3), or beside a cooperative study (`--file`) that of `--no-cooperative`
        /// on the same files and settings, the ego alone (repeatable; checked case by case before
        /// any case runs).
        #[arg(long, value_name = "BASELINE.json")]
        baseline: Vec<PathBuf>,
        /// Controller: mpc (APF+MPC), hj (HJ reachability baseline; run `ecam hj build` first;
        /// needs --model unicycle; docs/hj.md) or ga (GA+APF: NSGA-II tunes the obstacle and road
        /// weights and Q per case, then runs APF+MPC with its choice; reported beside APF+MPC
        /// with protection on, Table 3; see docs/ga.md). With ga, --protection and --no-bound do
        /// not apply (Q is one of the GA's genes; --q sets the APF+MPC comparison's charge).
        /// Both baselines control one ego: on files of one's own (--file) naming `cooperative`
        /// vehicles they need --no-cooperative.
        #[arg(long, default_value = "mpc")]
        controller: ControllerKind,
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
        /// Random seed: of --sample's draws (case i of a scenario is the same for a seed, whatever
        /// --jobs), and of the GA (each case's seed is derived from it and the case).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Monte Carlo: N cases per scenario drawn uniformly from the ranges of the scenario
        /// files' [sample] tables (Table 1's, docs/scenarios.md), instead of their grids; the JSON
        /// and the report (monte-carlo.md) give every rate with its 95 % Wilson interval, per
        /// scenario and overall, beside the grid study's (run too). No offline bound, no
        /// --baseline; APF+MPC or HJ.
        #[arg(long, value_name = "N")]
        sample: Option<usize>,
        /// The HJ value-function cache (`ecam hj build --out`).
        #[arg(long, default_value = ecam_hj::set::DEFAULT_CACHE)]
        hj_cache: PathBuf,
    },
    /// HJ reachability baseline: build and cache value functions, Air3D, solver timings.
    Hj {
        #[command(subcommand)]
        cmd: hj::HjCmd,
    },
    /// The charge sweep (paper Fig. SRDC): all cases with protection on at each driver
    /// charge; success and driver-position collision rate per charge.
    ///
    /// SIGINT or SIGTERM (Ctrl-C) stops the charge under way (left out) and writes the charges
    /// whose campaign ended (the others counted under `interrupted`); exit code 130 or 143.
    Sweep {
        /// Driver charges (C).
        #[arg(long, value_delimiter = ',', default_value = "1,3,5,7")]
        charges: Vec<f64>,
        /// Vehicle model.
        #[arg(long, default_value = "unicycle")]
        model: ModelKind,
        #[command(flatten)]
        study: study::StudyArgs,
        /// Write the JSON here.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Write a table (sweep.md) and a plot (sweep.png) into this directory (a new or empty
        /// one, or an earlier sweep report, replaced as a whole).
        #[arg(long, value_name = "DIR")]
        report: Option<PathBuf>,
    },
    /// Offline upper bound: for every case, search (no time limit) for any collision-free
    /// open-loop input sequence; report how many cases are avoidable at all.
    ///
    /// SIGINT or SIGTERM (Ctrl-C) starts no new case: the counts are printed and the JSON is
    /// written for the cases searched (the others counted under `interrupted`, no comparison
    /// with --against; nothing when none was, as during --first-moves' seeding) and the exit
    /// code is 130 (SIGINT) or 143 (SIGTERM); a second signal ends it at once.
    Bound {
        /// Vehicle model.
        #[arg(long, default_value = "unicycle")]
        model: ModelKind,
        #[command(flatten)]
        study: study::StudyArgs,
        /// Random sequences tried after the exhaustive part, per case.
        #[arg(long, default_value_t = BoundConfig::default().random)]
        random: usize,
        /// Search by the strict rule (no obstacle, road or ego contact until sim.strict_until,
        /// 3 s) instead of the paper's (no contact until the distances stop decreasing); with
        /// --against, compared with the campaign's strict-rule successes.
        #[arg(long)]
        strict: bool,
        /// Write the JSON here (per case: avoidable, the plan found, sequences tried).
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Compare with a campaign JSON (from `ecam campaign --json`) of the same cases: success
        /// against the bound.
        #[arg(long, value_name = "CAMPAIGN.json")]
        against: Option<PathBuf>,
        /// Seed the search with the controller's other first moves (each input of the
        /// exhaustive part's levels held 0.1 or 0.25 s, then the MPC, closed loop), as `ecam
        /// campaign` does on the cases its runs did not solve strictly; here on every case.
        #[arg(long)]
        first_moves: bool,
    },
    /// The paper's case studies I–IV: protection on/off and the HJ-comparison states, with
    /// trajectory and input-vs-time plots, and Case IV's cooperative run, into a report
    /// directory.
    Cases {
        /// Write cases.md and the plots into this directory (a new or empty one, or an earlier
        /// case-study report, replaced as a whole).
        #[arg(long, value_name = "DIR", default_value = "out/cases")]
        report: PathBuf,
        /// The networks folder holding the case files.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// The HJ value-function cache (`ecam hj build`): when present, the HJ-comparison states
        /// are also run with the HJ controller (Figs. COMPHJ1–3); when absent, the report says so.
        #[arg(long, default_value = ecam_hj::set::DEFAULT_CACHE)]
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
    /// Parameter profiles: `ecam profile fit` fits the values the paper does not state (size,
    /// input limits) to its published case outcomes; `ecam profile check NAME` scores one.
    Profile {
        #[command(subcommand)]
        cmd: profile::ProfileCmd,
    },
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
        /// Advance the obstacles by this time (s, 0 to 3600) before plotting.
        #[arg(long, default_value_t = 0.0)]
        t: f64,
        /// View as x0,x1,y0,y1 (m), e.g. --extent 0,40,0,11 or --extent=-10,40,-5,11; default:
        /// around the ego and obstacles.
        #[arg(long, value_name = "X0,X1,Y0,Y1", value_parser = run::parse_extent, allow_hyphen_values = true)]
        extent: Option<[f64; 4]>,
        /// Grid cells along X (10 to 4000).
        #[arg(long, default_value_t = 300)]
        cells: usize,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Bench { what } => peers::run(what),
        Cmd::Run(a) => run::run(&a),
        Cmd::Campaign {
            model,
            protection,
            study,
            q,
            json,
            report,
            qp,
            no_bound,
            controller,
            budget_s,
            ga_evals,
            ga_pop,
            seed,
            sample,
            hj_cache,
            baseline,
        } => study.plan(&model, &protection).and_then(|p| {
            study::campaign(&study::CampaignArgs {
                plan: ecam_study::Plan {
                    controller,
                    hj_cache,
                    q_on: q,
                    qp,
                    sample: sample.map(|n| ecam_study::Sampling { n, seed }),
                    ..p
                },
                ga: ecam_study::ga::GaSettings {
                    budget_s,
                    evals: ga_evals,
                    seed,
                    pop: ga_pop,
                },
                json,
                report,
                no_bound,
                baselines: baseline,
            })
        }),
        Cmd::Hj { cmd } => hj::run(cmd),
        Cmd::Cases {
            report,
            networks,
            hj_cache,
        } => study::cases(&networks, &report, &hj_cache),
        Cmd::Bound {
            model,
            study,
            random,
            strict,
            json,
            against,
            first_moves,
        } => study.plan(&model.to_string(), "on").and_then(|plan| {
            let b = study::BoundArgs {
                random,
                strict,
                json: json.as_deref(),
                against: against.as_deref(),
                first_moves,
            };
            study::bound(&plan, &b)
        }),
        Cmd::Sweep {
            charges,
            model,
            study,
            json,
            report,
        } => study
            .plan(&model.to_string(), "on")
            .and_then(|plan| study::sweep(&plan, &charges, json.as_deref(), report.as_deref())),
        Cmd::Field {
            file,
            plot,
            case,
            t,
            extent,
            cells,
        } => run::field(&file, &plot, case, t, extent, cells),
        Cmd::Sumo { args } => sumo::exec(&args),
        Cmd::Road(a) => road::run(&a),
        Cmd::Profile { cmd } => profile::run(&cmd),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::from(terminal::exit_code(&e))
        }
    }
}

/// An error and its causes on one line, each cause once (most of the libraries' messages
/// already hold their cause).
fn message(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !out.contains(&c) {
            out += &format!(": {c}");
        }
    }
    out
}
