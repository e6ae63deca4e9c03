//! `ecam campaign`, `ecam bound`, `ecam sweep` and `ecam cases`: the study, run by the
//! `ecam-study` library; here the flags become a plan, the outputs are checked before anything
//! runs, and the results are printed.

use crate::terminal::say;
use anyhow::Result;
use ecam_core::model::ModelKind;
use ecam_core::scenario::Profile;
use ecam_core::scenario::Protection;
use ecam_core::sim::bound::{BoundConfig, BoundRule};
use ecam_study::baseline::{plan_keys, summary_lines, Baseline};
use ecam_study::bound::{self, check_same_cases, solved, BoundJson};
use ecam_study::campaign::{BoundSummary, CampaignJson, CaseRecord};
use ecam_study::ga::{self, GaSettings};
use ecam_study::monte_carlo;
use ecam_study::output::{check_dir, check_outputs, write_json};
use ecam_study::plan::Interruption;
use ecam_study::report::{self, CAMPAIGN_MAIN, GA_MAIN, MONTE_CARLO_MAIN, SWEEP_MAIN};
use ecam_study::{cases as case_studies, paper, sweep, ControllerKind, Plan, StudyError};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The command line, as the reports quote it.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("ecam {}", args.join(" "))
}

fn parse_models(s: &str) -> Result<Vec<ModelKind>> {
    match s {
        "both" => Ok(vec![ModelKind::Unicycle, ModelKind::Bicycle]),
        o => Ok(vec![o.parse().map_err(|e: String| anyhow::anyhow!("--model: {e} (or both)"))?]),
    }
}

fn parse_protections(s: &str) -> Result<Vec<Protection>> {
    match s {
        "both" => Ok(vec![Protection::On, Protection::Off]),
        o => Ok(vec![o
            .parse()
            .map_err(|e: String| anyhow::anyhow!("--protection: {e} (or both)"))?]),
    }
}

/// The flags `ecam campaign`, `sweep` and `bound` share.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// Scenarios to run, e.g. 1,2,5 (default: all 8; each at most once).
    #[arg(long, value_delimiter = ',', conflicts_with = "file")]
    scenarios: Option<Vec<u32>>,
    /// A scenario file of your own instead of the paper's scenarios (repeatable: scenario i is
    /// the i-th file): every case of its grid, without the paper's values beside ours; with a
    /// file naming `cooperative` vehicles `campaign` and `sweep` run each case with them as egos
    /// and `bound` searches all the egos' inputs (see --no-cooperative).
    #[arg(long, value_name = "FILE.toml")]
    file: Vec<PathBuf>,
    /// Parallel jobs (default: the number of cores; at most 4 per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// The networks folder holding the scenario files.
    #[arg(long, default_value = "networks")]
    networks: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// A parameter profile set on every case: NAME reads NETWORKS/profiles/NAME.toml (`paper`:
    /// the values fitted to the paper's case outcomes, docs/scenarios.md).
    #[arg(long, value_name = "NAME")]
    profile: Option<String>,
    /// With a file naming `cooperative` vehicles: the ego alone, those vehicles driven as the
    /// file scripts them (without it `campaign` and `sweep` run them and the ego as the egos of
    /// one MPC, each case a cooperative run, and `bound` searches all the egos' inputs together,
    /// docs/cooperative.md).
    #[arg(long)]
    no_cooperative: bool,
    /// Override a numeric scenario field in every case, e.g. --set mpc.horizon=30
    /// (repeatable; dotted paths as in scenario grids; a switch takes 0 or 1; refused on a
    /// field that the grid, the sample or --profile sets in every case).
    #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = ecam_core::scenario::parse_override)]
    set: Vec<(String, f64)>,
}

impl StudyArgs {
    /// The plan of these flags and the models and protection modes (the defaults: every
    /// scenario, one job per core).
    pub fn plan(&self, model: &str, protection: &str) -> Result<Plan> {
        let d = Plan::default();
        let plan = Plan {
            models: parse_models(model)?,
            protections: parse_protections(protection)?,
            scenarios: self.scenarios.clone().unwrap_or(d.scenarios),
            jobs: self.jobs.unwrap_or(d.jobs),
            networks: self.networks.clone(),
            progress: !self.quiet,
            profile: self
                .profile
                .as_deref()
                .map(|name| Profile::named(&self.networks, name))
                .transpose()?,
            cooperative: !self.no_cooperative,
            overrides: self.set.clone(),
            ..Plan::default()
        };
        Ok(if self.file.is_empty() {
            plan
        } else {
            plan.with_files(self.file.clone())
        })
    }
}

/// The flags of `ecam campaign`.
pub struct CampaignArgs {
    pub plan: Plan,
    pub ga: GaSettings,
    pub json: Option<PathBuf>,
    pub report: Option<PathBuf>,
    pub no_bound: bool,
    pub baselines: Vec<PathBuf>,
}

/// `ecam campaign`.
pub fn campaign(a: &CampaignArgs) -> Result<()> {
    let plan = &a.plan;
    plan.validate()?;
    let ga = plan.controller == ControllerKind::Ga;
    if ga {
        a.ga.config()?;
    }
    if ga && !a.baselines.is_empty() {
        anyhow::bail!("--baseline with --controller ga: the GA+APF report compares with APF+MPC itself; give the GA JSON as --baseline to an APF+MPC campaign");
    }
    if plan.sample.is_some() && (ga || !a.baselines.is_empty()) {
        anyhow::bail!("--sample: runs APF+MPC or HJ on sampled cases, without --controller ga or --baseline");
    }
    // baselines are read and checked against the plan's cases before anything runs
    let baselines = a.baselines.iter().map(|p| Baseline::load(p)).collect::<Result<Vec<_>, _>>()?;
    let keys = plan_keys(plan)?;
    for b in &baselines {
        b.check(&plan.files, &keys)?;
    }
    let mut inputs = plan.input_files()?;
    inputs.extend(a.baselines.iter().cloned());
    let main = match (ga, plan.sample.is_some()) {
        (true, _) => GA_MAIN,
        (false, true) => MONTE_CARLO_MAIN,
        (false, false) => CAMPAIGN_MAIN,
    };
    check_outputs(a.json.as_deref(), a.report.as_deref().map(|d| (d, main)), &inputs)?;
    if ga {
        return ga_campaign(plan, a);
    }
    if plan.sample.is_some() {
        return sampled_campaign(plan, a);
    }
    // no new run starts, and what ended is written
    let plan = &catching_signals(plan);
    let mut out = ecam_study::campaign(plan)?;
    let mut bound_error = None;
    if !a.no_bound && out.interrupted.is_none() {
        match bound::bound(plan, &out.cases) {
            Ok(b) => out.bound = b,
            Err(StudyError::Interrupted { signal }) => out.interrupted = Some(Interruption { signal, not_run: 0 }),
            // the runs are written all the same (a scenario file edited meanwhile, ...)
            Err(e) => bound_error = Some(e),
        }
    }
    print_campaign(&out);
    for l in summary_lines(&baselines) {
        say!("{l}");
    }
    if let Some(j) = &a.json {
        write_json(j, &out)?;
        say!("wrote {}", j.display());
    }
    if let Some(d) = &a.report {
        let p = report::write_report(d, &out, &command_line(), &baselines)?;
        say!("wrote {}", p.display());
    }
    if let Some(e) = bound_error {
        anyhow::bail!("the offline bound failed, so the outputs above have none: {e}");
    }
    match &out.interrupted {
        Some(i) if i.not_run == 0 => Err(crate::terminal::interrupted(
            &i.signal,
            format!(
                "interrupted by {} during the bound's search: every run ended; the outputs have no bound",
                i.signal
            ),
        )),
        _ => ended(
            out.interrupted.as_ref(),
            out.cases.len(),
            "runs",
            "the counts above and the outputs, without the bound,",
        ),
    }
}

/// `plan` with SIGINT and SIGTERM caught: the first sets its interrupt (no new run starts,
/// what ended is written), a second ends the process at once.
fn catching_signals(plan: &Plan) -> Plan {
    Plan {
        interrupt: ecam_batch::Interrupt::catch(),
        ..plan.clone()
    }
}

/// The error of a study a signal cut short (`interrupted`), once its outputs are written:
/// `figures` are of the `ran` items (`what`) that ended.
fn ended(interrupted: Option<&Interruption>, ran: usize, what: &str, figures: &str) -> Result<()> {
    match interrupted {
        None => Ok(()),
        Some(i) => Err(crate::terminal::interrupted(
            &i.signal,
            format!(
                "interrupted by {} (the JSON's `cases` has those that ended); {figures} are of those {ran}",
                i.what_ran(ran, what)
            ),
        )),
    }
}

/// `ecam campaign --sample N`: the sampled cases and the grid's, their rates with Wilson
/// intervals printed, the JSON and the report written.
fn sampled_campaign(plan: &Plan, a: &CampaignArgs) -> Result<()> {
    let plan = &catching_signals(plan);
    let (mc, wall) = monte_carlo::run(plan)?;
    for l in mc.summary_lines() {
        say!("{l}");
    }
    say!(
        "{} sampled runs ({} per scenario, seed {}) and the grid's, in {wall:.1} s wall time ({} jobs)",
        mc.cases.len(),
        mc.sample.n,
        mc.sample.seed,
        plan.jobs
    );
    if let Some(j) = &a.json {
        write_json(j, &mc)?;
        say!("wrote {}", j.display());
    }
    if let Some(d) = &a.report {
        let p = report::write_monte_carlo_report(d, &mc, &command_line())?;
        say!("wrote {}", p.display());
    }
    ended(
        mc.interrupted.as_ref(),
        mc.cases.len(),
        "sampled runs",
        "the sampled rates above and the outputs",
    )
}

fn print_campaign(out: &CampaignJson) {
    for r in &out.runs {
        if r.counts.cases == 0 {
            // an interrupted campaign: no rate of nothing
            say!("{} model, protection {}: no run ended", r.model, r.protection);
            continue;
        }
        let per: Vec<String> = r
            .scenarios
            .iter()
            .filter(|s| s.counts.cases > 0)
            .map(|s| format!("{}:{}/{}", s.id, s.counts.successes, s.counts.cases))
            .collect();
        say!(
            "{} model, protection {}: success {}/{} = {:.2} % (strict rule: {}/{}), driver-position collisions {}/{} = {:.2} %  [per scenario {}]",
            r.model,
            r.protection,
            r.counts.successes,
            r.counts.cases,
            r.counts.success_rate,
            r.counts.strict_successes,
            r.counts.cases,
            r.counts.driver_collisions,
            r.counts.cases,
            r.counts.driver_collision_rate,
            per.join(" ")
        );
        let coop: Vec<&CaseRecord> = out
            .cases
            .iter()
            .filter(|c| c.model == r.model && c.protection == r.protection && !c.egos.is_empty())
            .collect();
        if !coop.is_empty() {
            let between = coop.iter().filter(|c| c.egos.iter().any(|e| e.hit_an_ego())).count();
            say!(
                "  {} of the {} cases run cooperatively (up to {} egos each): {between} with a collision between egos (the report: ego by ego)",
                coop.len(),
                r.counts.cases,
                coop.iter().map(|c| c.egos.len()).max().unwrap_or(0)
            );
        }
    }
    // the cases run cooperatively are searched over their egos' joint inputs
    let seeding = if out.is_cooperative() {
        "over all egos' inputs on the cooperative cases, seeded with the runs and with the controller after each ego's other first moves"
    } else {
        "seeded with the runs and with the controller after other first moves"
    };
    let who = out.controller_name();
    for b in &out.bound {
        say!(
            "{} model: {}/{} cases avoidable at all (offline search {seeding}, {:.1} s); the {who} (protection on) solved {} of them ({}); {} of the {} others protectable",
            b.model,
            b.avoidable.len(),
            b.cases,
            b.search_time_s,
            solved(out, b, BoundRule::Paper, "on", None).avoidable,
            {
                let m = bound::missed(out, b, BoundRule::Paper, "on");
                let strictly = m.iter().filter(|x| b.strict_avoidable.contains(&(x.scenario, x.case))).count();
                format!("of the {} it missed, {strictly} strictly avoidable", m.len())
            },
            b.protectable.len(),
            b.cases - b.avoidable.len()
        );
        say!(
            "{} model, strict rule (no contact until sim.strict_until): {}/{} cases avoidable ({:.1} s, seeded besides with the paper-rule plans); the {who} (protection on) solved {} of them",
            b.model,
            b.strict_avoidable.len(),
            b.cases,
            b.strict_search_time_s,
            solved(out, b, BoundRule::Strict, "on", None).avoidable,
        );
    }
    say!(
        "{} runs in {:.1} s wall time ({} jobs); solve time per step: {}{}",
        out.cases.len(),
        out.wall_time_s,
        out.jobs,
        out.solve_time
            .as_ref()
            .map(|t| t.summary())
            .unwrap_or_else(|| "none (no run made a control step)".into()),
        out.solve_cpu_time
            .as_ref()
            .map(|t| format!(" (thread CPU time: {})", t.summary()))
            .unwrap_or_default()
    );
}

/// `ecam campaign --controller ga`: run, print Table 3, write the JSON and the report.
fn ga_campaign(plan: &Plan, a: &CampaignArgs) -> Result<()> {
    let plan = &catching_signals(plan);
    let (g, _mpc) = ga::campaign(plan, &a.ga)?;
    for s in &g.summaries {
        let paper = if plan.is_paper() && paper::covers_study(&plan.scenarios) && s.model == "unicycle" {
            format!(
                "; paper (60 s): GA+APF {:.2} %, {:.2} %, APF+MPC on {:.2} %, {:.2} %",
                paper::GA[0],
                paper::GA[1],
                paper::UNICYCLE.success_on,
                paper::UNICYCLE.driver_on
            )
        } else {
            String::new()
        };
        say!(
            "{} model, GA+APF ({}): success {}/{} = {:.2} %, driver-position collisions {}/{} = {:.2} %; APF+MPC protection on: {:.2} %, {:.2} %{paper}",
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
        );
        say!(
            "  budget used per case: {:.1} evaluations (min {}, max {}), {:.1} generations, GA time mean {:.2} s, max {:.2} s",
            s.evaluations_mean,
            s.evaluations_min,
            s.evaluations_max,
            s.generations_mean,
            s.ga_time_mean_s,
            s.ga_time_max_s
        );
    }
    say!(
        "{} GA+APF cases in {:.1} s wall time ({} jobs)",
        g.cases.len(),
        g.wall_time_s,
        g.jobs
    );
    if let Some(j) = &a.json {
        write_json(j, &g)?;
        say!("wrote {}", j.display());
    }
    if let Some(d) = &a.report {
        let p = report::write_ga_report(d, &g, &command_line())?;
        say!("wrote {}", p.display());
    }
    ended(
        g.interrupted.as_ref(),
        g.cases.len(),
        "GA+APF cases",
        "the GA+APF figures above and the outputs",
    )
}

/// What `ecam bound` is asked.
#[derive(Clone, Copy, Debug)]
pub struct BoundArgs<'a> {
    pub random: usize,
    pub strict: bool,
    pub json: Option<&'a Path>,
    pub against: Option<&'a Path>,
    pub first_moves: bool,
}

/// `ecam bound`.
pub fn bound(plan: &Plan, args: &BoundArgs) -> Result<()> {
    let BoundArgs {
        random,
        strict,
        json,
        against,
        first_moves,
    } = *args;
    plan.validate()?;
    let model = plan.models[0];
    // the campaign to compare with is read and checked before the search
    let campaign = match against {
        None => None,
        Some(p) => {
            let c = CampaignJson::read("--against", p)?;
            let all = plan.cases()?;
            let cases: BTreeSet<(u32, usize)> = all.iter().map(|(id, c)| (*id, c.grid_index.unwrap_or(0))).collect();
            let egos = all.iter().any(|(_, c)| ecam_study::plan::runs_egos(plan.cooperative, c));
            let settings = all.first().map(|(_, c)| ecam_study::plan::case_settings(c)).unwrap_or_default();
            check_same_cases(&c, p, model, &plan.files, egos, &cases, settings.trim_start())?;
            Some(c)
        }
    };
    let mut inputs = plan.input_files()?;
    inputs.extend(against.map(Path::to_path_buf));
    check_outputs(json, None, &inputs)?;
    let rule = if strict { BoundRule::Strict } else { BoundRule::Paper };
    let cfg = BoundConfig {
        random,
        rule,
        ..BoundConfig::default()
    };
    // no new case starts, and the cases searched are written
    let plan = &catching_signals(plan);
    // the runs' own inputs only a campaign in the same process has; the controller's other
    // first moves are run here when asked, on every case (a signal there stops before the
    // search: nothing to write)
    let t0 = std::time::Instant::now();
    let seeds = if first_moves {
        match bound::first_move_seeds(plan, model, &BTreeSet::new(), &cfg) {
            Err(StudyError::Interrupted { signal }) => {
                return Err(crate::terminal::interrupted(
                    &signal,
                    format!("interrupted by {signal} while seeding the search with the controller's first moves: nothing written"),
                ))
            }
            s => s?,
        }
    } else {
        bound::Seeds::new()
    };
    let searched = bound::search(plan, model, &cfg, &seeds)?;
    let secs = t0.elapsed().as_secs_f64();
    let summary = BoundSummary::of(model, rule, &searched.cases, secs);
    let doc = BoundJson::new(plan, model, cfg, searched);
    // a search cut short is not compared (a campaign's successes on unsearched cases would
    // count as the search's misses)
    let campaign = campaign.filter(|_| doc.interrupted.is_none());
    for s in doc.scenarios.iter().filter(|s| s.cases > 0) {
        let protectable = summary.protectable.iter().filter(|(id, _)| *id == s.id).count();
        let mut line = format!(
            "scenario {}: {}/{} avoidable, {protectable} of the others protectable",
            s.id, s.avoidable, s.cases
        );
        for r in campaign
            .iter()
            .flat_map(|c| c.runs.iter().filter(|r| r.model == summary.model).map(move |r| (c, r)))
        {
            let (c, run) = r;
            let k = solved(c, &summary, rule, &run.protection, Some(s.id));
            line += &format!(
                "; protection {}: MPC solved {}/{} of them{}",
                run.protection,
                k.avoidable,
                s.avoidable,
                if k.missed_by_search > 0 {
                    format!(" (+{} the search missed)", k.missed_by_search)
                } else {
                    String::new()
                }
            );
        }
        say!("{line}");
    }
    if doc.cases == 0 {
        say!("no case searched");
    } else {
        say!(
            "all: {}/{} cases avoidable{} ({:.2} %), {} of the {} others protectable (a first contact off the driver zone); search took {secs:.1} s",
            doc.avoidable,
            doc.cases,
            if strict { " by the strict rule" } else { "" },
            100.0 * doc.avoidable as f64 / doc.cases as f64,
            summary.protectable.len(),
            doc.cases - doc.avoidable
        );
    }
    if let (Some(i), 0) = (&doc.interrupted, doc.cases) {
        return Err(crate::terminal::interrupted(
            &i.signal,
            format!("interrupted by {}: nothing written", i.what_ran(0, "cases")),
        ));
    }
    if let Some(j) = json {
        write_json(j, &doc)?;
        say!("wrote {}", j.display());
    }
    match &doc.interrupted {
        None => Ok(()),
        Some(i) => Err(crate::terminal::interrupted(
            &i.signal,
            format!(
                "interrupted by {}{}; the counts above are of those {} searched{}",
                i.what_ran(doc.cases, "cases"),
                if json.is_some() {
                    " (the JSON's `per_case` has those searched)"
                } else {
                    ""
                },
                doc.cases,
                if against.is_some() { ", not compared with --against" } else { "" }
            ),
        )),
    }
}

/// `ecam sweep`.
pub fn sweep(plan: &Plan, charges: &[f64], json: Option<&Path>, report: Option<&Path>) -> Result<()> {
    sweep::check_charges(charges)?;
    plan.validate()?;
    check_outputs(json, report.map(|d| (d, SWEEP_MAIN)), &plan.input_files()?)?;
    // the charge under way stops (no new run starts) and is left out; the charges whose
    // campaign ended are written
    let plan = &catching_signals(plan);
    let mut rows = vec![];
    for &q in charges {
        let Some(r) = sweep::row(plan, q)? else {
            break;
        };
        say!(
            "Q = {q} C: success {:.2} % ({}/{}), driver-position collisions {:.2} % ({}/{})",
            r.success_rate,
            r.successes,
            r.cases,
            r.driver_collision_rate,
            r.driver_collisions,
            r.cases
        );
        rows.push(r);
    }
    let interrupted = Interruption::of(&plan.interrupt, charges.len() - rows.len());
    if let (Some(i), true) = (&interrupted, rows.is_empty()) {
        return Err(crate::terminal::interrupted(
            &i.signal,
            format!("interrupted by {}: nothing written", i.what_ran(0, "charges")),
        ));
    }
    let doc = sweep::SweepJson::of(plan, rows, interrupted);
    if let Some(j) = json {
        write_json(j, &doc)?;
        say!("wrote {}", j.display());
    }
    if let Some(d) = report {
        let p = report::write_sweep_report(d, &doc, &command_line())?;
        say!("wrote {}", p.display());
    }
    match &doc.interrupted {
        None => Ok(()),
        Some(i) => Err(crate::terminal::interrupted(
            &i.signal,
            format!(
                "interrupted by {} (the charge under way left out); the outputs have the {} that ended",
                i.what_ran(doc.sweep.len(), "charges"),
                doc.sweep.len()
            ),
        )),
    }
}

/// `ecam cases`.
pub fn cases(networks: &Path, report: &Path, hj_cache: &Path) -> Result<()> {
    check_dir("--report", report, case_studies::CASES_MAIN, &case_studies::input_files(networks))?;
    let md = case_studies::run(networks, report, hj_cache)?;
    for l in md
        .lines()
        .filter(|l| ["| protection", "| HJ", "| one", "| coop", "## "].iter().any(|p| l.starts_with(p)))
    {
        say!("{l}");
    }
    say!("wrote {}", report.join(case_studies::CASES_MAIN).display());
    Ok(())
}
