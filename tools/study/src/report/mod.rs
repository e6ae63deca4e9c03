//! The study's Markdown reports with their figures: the campaign report (our Tables 1 and 2
//! beside the paper's, bar charts, baselines, the offline bound, one trajectory plot per
//! scenario, every case with its replay command), the GA+APF report, the charge sweep's and
//! the Monte Carlo study's.
//! Each is written whole ([`crate::output::write_dir`]).

mod baselines;
mod ga;
mod monte_carlo;
mod tables;

pub use ga::{table3, write_ga_report, GA_MAIN};
pub use monte_carlo::{monte_carlo_markdown, write_monte_carlo_report, MONTE_CARLO_MAIN};

use crate::baseline::{campaign_keys, Baseline};
use crate::campaign::{cooperative_ids, CampaignJson, CaseRecord};
use crate::error::StudyError;
use crate::output::{write_dir, write_text};
use crate::plot;
use crate::sweep::SweepJson;
use std::path::{Path, PathBuf};

/// The main file of a campaign report (what marks a directory as an earlier report).
pub const CAMPAIGN_MAIN: &str = "report.md";
/// The main file of a charge-sweep report.
pub const SWEEP_MAIN: &str = "sweep.md";

/// Write the campaign report into `dir` (replacing an earlier report there); `command` is
/// quoted as what produced it; every baseline must cover exactly the campaign's cases. Returns
/// the path of `report.md`.
pub fn write_report(dir: &Path, c: &CampaignJson, command: &str, baselines: &[Baseline]) -> Result<PathBuf, StudyError> {
    // an interrupted campaign has only some of the cases the baselines cover: they are left out
    let baselines = if c.interrupted.as_ref().is_some_and(|i| i.not_run > 0) {
        &[]
    } else {
        baselines
    };
    let keys = campaign_keys(c);
    for b in baselines {
        b.check(&c.files, &keys)?;
    }
    write_dir(dir, |tmp| {
        let mut md = header(c, command);
        md += &tables::per_model(tmp, c)?;
        md += &baselines::section(baselines, c);
        md += &tables::egos(c);
        md += &tables::bound(c);
        md += &trajectories(tmp, c)?;
        md += &every_case(&c.cases);
        write_text(tmp, CAMPAIGN_MAIN, &md)
    })?;
    Ok(dir.join(CAMPAIGN_MAIN))
}

fn header(c: &CampaignJson, command: &str) -> String {
    let mut md = String::from("# ecam campaign report\n\n");
    md += &format!(
        "Produced by `{command}` in {:.1} s wall time with {} parallel jobs ({} closed-loop runs).\n\n",
        c.wall_time_s,
        c.jobs,
        c.cases.len()
    );
    md += &interruption(c);
    if c.controller != "mpc" {
        md += &format!(
            "Controller: `{}` (a baseline; \"ours\" below means this controller; the HJ controller ignores the protection mode, see docs/hj.md).\n\n",
            c.controller
        );
    }
    md += &match &c.solve_time {
        Some(t) => format!(
            "Per-step solve time over all {} steps: {}{}.\n\n",
            t.steps,
            t.summary(),
            c.solve_cpu_time
                .as_ref()
                .map(|t| format!(" (the thread's CPU time, without the time it waited for a core: {})", t.summary()))
                .unwrap_or_default()
        ),
        None => "No run made a control step (every run ended at t = 0), so there are no solve times.\n\n".into(),
    };
    if c.files.is_empty() {
        md += "Our case grids are drawn from the paper's Table 1 ranges as documented in `docs/scenarios.md`; they are not the paper's cases, so equal numbers are not expected. Values marked *paper* are copied from the paper (Tables 1 and 2; for the bicycle model the paper gives averages only).\n\n";
    } else {
        md += &own_files(&c.files, &cooperative_ids(&c.cases));
    }
    md
}

/// The list of a study's own scenario files (`--file`), by number, those whose `cooperative`
/// vehicles ran as egos marked; empty for the paper's.
pub(super) fn own_files(files: &[PathBuf], cooperative: &[u32]) -> String {
    if files.is_empty() {
        return String::new();
    }
    let mut md = String::from("Scenarios of one's own (`--file`), by number:\n\n");
    for (i, f) in files.iter().enumerate() {
        let coop = if cooperative.contains(&(i as u32 + 1)) {
            " — cooperative: each case run with the file's `cooperative` vehicles as egos of one MPC"
        } else {
            ""
        };
        md += &format!("{}. `{}`{coop}\n", i + 1, f.display());
    }
    md + "\n"
}

/// The warning of a campaign a signal cut short: what did not run, what the numbers are of.
fn interruption(c: &CampaignJson) -> String {
    match &c.interrupted {
        None => String::new(),
        Some(i) if i.not_run == 0 => format!(
            "> **Interrupted by {}** during the offline bound's search: every run ended, but there is no bound.\n\n",
            i.signal
        ),
        Some(i) => format!(
            "> **Interrupted by {}.** Every count, rate and time below is of the {} runs that ended; there is no bound and no baseline.\n\n",
            i.what_ran(c.cases.len(), "runs"),
            c.cases.len()
        ),
    }
}

/// One trajectory plot per scenario: case 0 of the first run (model and protection), from the
/// trajectories and cases the records kept (a campaign read back from JSON has none).
fn trajectories(dir: &Path, c: &CampaignJson) -> Result<String, StudyError> {
    let mut md = String::from("## Trajectories (case 0 of each scenario)\n\n");
    let Some(first) = c.runs.first() else {
        return Ok(md);
    };
    let kept: Vec<&CaseRecord> = c
        .cases
        .iter()
        .filter(|r| r.case == 0 && (r.run.is_some() || r.coop_run.is_some()) && r.model == first.model && r.protection == first.protection)
        .collect();
    if kept.is_empty() {
        md += "No trajectories: this campaign's runs were read back from JSON, which keeps outcomes only; each case's replay command below plots it (`--plot`).\n\n";
        return Ok(md);
    }
    for r in kept {
        let name = format!("scenario-{}.png", r.scenario);
        match (&r.ran, &r.run, &r.coop_run) {
            (Some(case), Some(run), _) => plot::plot_run(&dir.join(&name), case, run)?,
            (Some(case), None, Some(run)) => plot::plot_coop(&dir.join(&name), case, run)?,
            _ => continue,
        }
        md += &format!(
            "### Scenario {}\n\n`{}` — {}\n\n![scenario {}]({name})\n\n",
            tables::scenario_label(c, r.scenario),
            r.replay,
            outcome_text(r, false),
            r.scenario
        );
    }
    Ok(md)
}

/// "success", or "collision with obstacle 0 [at 0.39 s][, driver zone hit]".
fn outcome_text(r: &CaseRecord, with_time: bool) -> String {
    if r.success {
        return "success".into();
    }
    let with = r.collided_with.clone().unwrap_or_default();
    let speed = r.impact_speed.map(|v| format!(", {v:.1} m/s relative")).unwrap_or_default();
    match (with_time, r.driver_collision) {
        (true, d) => format!(
            "collision with {with} at {:.2} s{speed}{}",
            r.t_end,
            if d { ", **driver**" } else { "" }
        ),
        (false, d) => format!("collision with {with}{}", if d { ", driver zone hit" } else { "" }),
    }
}

fn every_case(cases: &[CaseRecord]) -> String {
    let mut md = String::from("## Every case\n\nEach case replays alone with the command shown. The outcome is by the paper's rule; the strict rule counts every contact until `sim.strict_until` (3 s), so a success by the paper's rule can be a collision by it.\n\n| scenario | case | model | protection | outcome | strict rule | replay |\n|---|---|---|---|---|---|---|\n");
    for r in cases {
        let strict = match (r.strict_success, r.strict_driver_collision) {
            (true, _) => "success",
            (false, true) => "collision, **driver**",
            (false, false) => "collision",
        };
        md += &format!(
            "| {} | {} | {} | {} | {} | {strict} | `{}` |\n",
            r.scenario,
            r.case,
            r.model,
            r.protection,
            outcome_text(r, true),
            r.replay
        );
    }
    md
}

/// Write the charge sweep's table (sweep.md) and plot (sweep.png) into `dir`; returns the path
/// of sweep.md.
pub fn write_sweep_report(dir: &Path, s: &SweepJson, command: &str) -> Result<PathBuf, StudyError> {
    write_dir(dir, |tmp| {
        let mut md = format!("# Charge sweep ({} model, protection on)\n\nProduced by `{command}`.\n\n", s.model);
        if let Some(i) = &s.interrupted {
            md += &format!(
                "> **Interrupted by {}.** The charges below are those whose campaign ended.\n\n",
                i.what_ran(s.sweep.len(), "charges")
            );
        }
        md += &own_files(&s.files, &s.sweep.first().map(|r| r.cooperative.clone()).unwrap_or_default());
        md += "| Q [C] | success rate | driver-position collision rate |\n|---|---|---|\n";
        for r in &s.sweep {
            md += &format!("| {:?} | {:.2} % | {:.2} % |\n", r.q, r.success_rate, r.driver_collision_rate);
        }
        if s.files.is_empty() {
            md += "\nThe paper (Fig. SRDC) finds 3 C the better trade-off: a much lower driver-position collision rate than 1 C and a higher success rate than 5 C and 7 C.\n";
        }
        md += "\n![sweep](sweep.png)\n";
        let charges: Vec<f64> = s.sweep.iter().map(|r| r.q).collect();
        let success: Vec<f64> = s.sweep.iter().map(|r| r.success_rate).collect();
        let driver: Vec<f64> = s.sweep.iter().map(|r| r.driver_collision_rate).collect();
        plot::sweep_chart(&tmp.join("sweep.png"), &charges, &success, &driver)?;
        write_text(tmp, SWEEP_MAIN, &md)
    })?;
    Ok(dir.join(SWEEP_MAIN))
}
