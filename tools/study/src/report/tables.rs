//! The campaign report's tables: per model, our success and driver-position collision rates
//! beside the paper's (Tables 1 and 2) with bar charts; the offline bound.

use crate::bound::{missed, solved};
use crate::campaign::{CampaignJson, CaseRecord, RunSummary, ScenarioSummary};
use crate::error::StudyError;
use crate::paper;
use crate::plot;
use crate::stats::{mean, percentile, sorted};
use ecam_core::sim::bound::BoundRule;
use std::path::Path;

fn pct(v: f64) -> String {
    format!("{v:.2} %")
}

/// The paper's per-scenario value (unicycle only: the paper gives the bicycle's averages).
fn paper_at(model: &str, table: &[f64; 8], id: u32) -> String {
    match (model, table.get(id.wrapping_sub(1) as usize)) {
        ("unicycle", Some(v)) => pct(*v),
        _ => "—".into(),
    }
}

/// "40.62 % (78/192)" of a scenario's rate, or "—" without the run or any of its cases (an
/// interrupted campaign).
fn cell(r: Option<&RunSummary>, k: usize, rate: fn(&ScenarioSummary) -> (f64, usize)) -> String {
    r.and_then(|r| r.scenarios.get(k))
        .filter(|s| s.counts.cases > 0)
        .map(|s| {
            let (v, n) = rate(s);
            format!("{} ({n}/{})", pct(v), s.counts.cases)
        })
        .unwrap_or_else(|| "—".into())
}

fn total(r: Option<&RunSummary>, rate: fn(&RunSummary) -> f64) -> String {
    r.filter(|r| r.counts.cases > 0).map(|r| pct(rate(r))).unwrap_or_else(|| "—".into())
}

/// A scenario's name in the tables: its number, and for a study of one's own files the file.
pub(super) fn scenario_label(c: &CampaignJson, id: u32) -> String {
    scenario_of_files(&c.files, id)
}

/// Scenario `id` of a study of the scenario `files` (empty: the paper's), as
/// [`scenario_label`] names it.
pub(super) fn scenario_of_files(files: &[std::path::PathBuf], id: u32) -> String {
    match files.get((id as usize).wrapping_sub(1)) {
        Some(f) => format!(
            "{id} (`{}`)",
            f.file_name()
                .map_or_else(|| f.display().to_string(), |n| n.to_string_lossy().into_owned())
        ),
        None => id.to_string(),
    }
}

/// The paper's columns of a table beside ours: their header, a cell per scenario, the "all"
/// row's (`|`-separated, without the outer bars).
struct PaperColumns {
    names: &'static str,
    per: Vec<String>,
    all: String,
}

impl PaperColumns {
    /// The columns `names` of the paper's per-scenario `tables` of `model` for the scenarios
    /// `ids`, with the "all" row's cells `all`.
    fn of(names: &'static str, model: &str, ids: &[u32], tables: &[&[f64; 8]], all: String) -> PaperColumns {
        let per = ids
            .iter()
            .map(|&id| tables.iter().map(|t| paper_at(model, t, id)).collect::<Vec<_>>().join(" | "))
            .collect();
        PaperColumns { names, per, all }
    }
}

/// A table of one rate per scenario, ours with protection on and off, and the paper's
/// columns beside them when given; the "all" row last.
fn on_off_table(
    c: &CampaignJson,
    ids: &[u32],
    (on, off): (Option<&RunSummary>, Option<&RunSummary>),
    rate: fn(&ScenarioSummary) -> (f64, usize),
    total_rate: fn(&RunSummary) -> f64,
    paper: Option<PaperColumns>,
) -> String {
    let (head, per, all) = match paper {
        Some(p) => (
            format!(" {} |", p.names),
            p.per.iter().map(|x| format!(" {x} |")).collect(),
            format!(" {} |", p.all),
        ),
        None => (String::new(), vec![String::new(); ids.len()], String::new()),
    };
    let columns = 3 + head.matches('|').count();
    let mut md = format!(
        "| scenario | ours, protection on | ours, protection off |{head}\n|{}\n",
        "---|".repeat(columns)
    );
    for (k, id) in ids.iter().enumerate() {
        md += &format!(
            "| {} | {} | {} |{}\n",
            scenario_label(c, *id),
            cell(on, k, rate),
            cell(off, k, rate),
            per[k]
        );
    }
    md + &format!(
        "| **all** | **{}** | **{}** |{all}\n\n",
        total(on, total_rate),
        total(off, total_rate)
    )
}

/// Tables 1 and 2 per model, the protection effect, and the bar charts (written into `dir`);
/// the paper's values beside ours for the paper's scenarios only.
pub(super) fn per_model(dir: &Path, c: &CampaignJson) -> Result<String, StudyError> {
    let mut md = String::new();
    let paper = c.files.is_empty();
    for model in ["unicycle", "bicycle"] {
        let (on, off) = (c.run(model, "on"), c.run(model, "off"));
        let Some(any) = on.or(off) else { continue };
        let Some(avg) = paper::averages(model) else { continue };
        let ids: Vec<u32> = any.scenarios.iter().map(|s| s.id).collect();
        // the paper's averages are over its eight scenarios: none beside a subset's
        let whole = paper::covers_study(&ids);
        let avg_pct = |v: f64| if whole { pct(v) } else { "—".into() };
        let success: fn(&ScenarioSummary) -> (f64, usize) = |s| (s.counts.success_rate, s.counts.successes);
        let driver: fn(&ScenarioSummary) -> (f64, usize) = |s| (s.counts.driver_collision_rate, s.counts.driver_collisions);
        let hj = if model == "unicycle" {
            avg_pct(paper::HJ_SUCCESS)
        } else {
            "—".into()
        };
        let paper_success = PaperColumns::of(
            "paper, on | paper, off | paper, HJ",
            model,
            &ids,
            &[&paper::SUCCESS_ON, &paper::SUCCESS_OFF, &paper::SUCCESS_HJ],
            format!("{} | {} | {hj}", avg_pct(avg.success_on), avg_pct(avg.success_off)),
        );
        md += &format!("## {model} model\n\n### Success rate{}\n\n", if paper { " (Table 1)" } else { "" });
        md += &on_off_table(
            c,
            &ids,
            (on, off),
            success,
            |r| r.counts.success_rate,
            paper.then_some(paper_success),
        );
        let strict: fn(&ScenarioSummary) -> (f64, usize) = |s| (s.counts.strict_success_rate, s.counts.strict_successes);
        md += "### Success by the strict rule\n\nThe paper's rule ends a run once no distance decreased for 0.25 s; the strict rule runs every case to 3 s and counts every obstacle and road contact before it.\n\n| scenario | on, paper's rule | on, strict | off, paper's rule | off, strict |\n|---|---|---|---|---|\n";
        for (k, id) in ids.iter().enumerate() {
            md += &format!(
                "| {} | {} | {} | {} | {} |\n",
                scenario_label(c, *id),
                cell(on, k, success),
                cell(on, k, strict),
                cell(off, k, success),
                cell(off, k, strict)
            );
        }
        md += &format!(
            "| **all** | **{}** | **{}** | **{}** | **{}** |\n\n",
            total(on, |r| r.counts.success_rate),
            total(on, |r| r.counts.strict_success_rate),
            total(off, |r| r.counts.success_rate),
            total(off, |r| r.counts.strict_success_rate)
        );
        let paper_driver = PaperColumns::of(
            "paper, on | paper, off",
            model,
            &ids,
            &[&paper::DRIVER_ON, &paper::DRIVER_OFF],
            format!("{} | {}", avg_pct(avg.driver_on), avg_pct(avg.driver_off)),
        );
        md += &format!(
            "### Collision rate at the driver's position{}\n\n",
            if paper { " (Table 2)" } else { "" }
        );
        md += &on_off_table(
            c,
            &ids,
            (on, off),
            driver,
            |r| r.counts.driver_collision_rate,
            paper.then_some(paper_driver),
        );
        md += &impact_speeds(dir, c, model)?;
        fn ran(r: Option<&RunSummary>) -> Option<&RunSummary> {
            r.filter(|r| r.counts.cases > 0)
        }
        if let (Some(on), Some(off)) = (ran(on), ran(off)) {
            md += &protection_effect(on, off, paper && whole);
            md += &charts(dir, model, &ids, on, off, paper)?;
        }
    }
    Ok(md)
}

fn protection_effect(on: &RunSummary, off: &RunSummary, paper: bool) -> String {
    let reduction = 100.0 * (1.0 - on.counts.driver_collision_rate / off.counts.driver_collision_rate);
    format!(
        "Protection changes the success rate by {:+.2} points and the driver-position collision rate by {:+.2} points ({}){}.\n\n",
        on.counts.success_rate - off.counts.success_rate,
        on.counts.driver_collision_rate - off.counts.driver_collision_rate,
        if off.counts.driver_collision_rate > 0.0 {
            format!("a {reduction:.0} % reduction")
        } else {
            "no driver-position collisions without protection".into()
        },
        if paper {
            format!("; the paper: {} (unicycle)", paper::PROTECTION_EFFECT)
        } else {
            String::new()
        }
    )
}

/// The relative impact speeds of the strict rule's collisions of `model`, per protection mode:
/// how hard the unavoidable collisions are (mitigation mode's last criterion); their
/// distributions as a chart in `dir`.
fn impact_speeds(dir: &Path, c: &CampaignJson, model: &str) -> Result<String, StudyError> {
    let mut parts = vec![];
    let mut series = vec![];
    for protection in ["on", "off"] {
        let v = sorted(
            c.cases
                .iter()
                .filter(|r| r.model == model && r.protection == protection)
                .filter_map(|r| r.impact_speed)
                .collect(),
        );
        if let Some(median) = percentile(&v, 0.5) {
            let average = mean(v.iter().copied(), v.len());
            parts.push(format!(
                "protection {protection}: {} collisions, median {median:.1} m/s, mean {average:.1} m/s, 90th percentile {:.1} m/s",
                v.len(),
                percentile(&v, 0.9).unwrap_or(median)
            ));
            series.push((if protection == "on" { "protection on" } else { "protection off" }, v));
        }
    }
    if parts.is_empty() {
        return Ok(String::new());
    }
    let file = format!("impact-{model}.png");
    plot::impact_chart(&dir.join(&file), &format!("Impact speeds, {model} model (strict rule)"), &series)?;
    Ok(format!(
        "The ego's speed relative to what it hits, at the first contact of each collision by the strict rule: {}.\n\n![impact speeds]({file})\n\n",
        parts.join("; ")
    ))
}

fn charts(dir: &Path, model: &str, ids: &[u32], on: &RunSummary, off: &RunSummary, paper: bool) -> Result<String, StudyError> {
    let ours = |f: fn(&ScenarioSummary) -> f64| {
        vec![
            ("ours, on", on.scenarios.iter().map(f).collect()),
            ("ours, off", off.scenarios.iter().map(f).collect()),
        ]
    };
    let uni = paper && model == "unicycle";
    let paper_success = if uni {
        vec![
            ("paper, on", paper::SUCCESS_ON.to_vec()),
            ("paper, off", paper::SUCCESS_OFF.to_vec()),
            ("paper, HJ", paper::SUCCESS_HJ.to_vec()),
        ]
    } else {
        vec![]
    };
    let paper_driver = if uni {
        vec![("paper, on", paper::DRIVER_ON.to_vec()), ("paper, off", paper::DRIVER_OFF.to_vec())]
    } else {
        vec![]
    };
    plot::bar_chart(
        &dir.join(format!("success-{model}.png")),
        &format!("Success rate, {model} model"),
        ids,
        &ours(|s| s.counts.success_rate),
        paper_success,
        "success rate [%]",
    )?;
    plot::bar_chart(
        &dir.join(format!("driver-{model}.png")),
        &format!("Driver-position collision rate, {model} model"),
        ids,
        &ours(|s| s.counts.driver_collision_rate),
        paper_driver,
        "collision rate at the driver's position [%]",
    )?;
    Ok(format!(
        "![success rate](success-{model}.png)\n\n![driver-position collisions](driver-{model}.png)\n\n"
    ))
}

/// The avoidable cases the MPC (protection on) missed by either rule: per rule whether the
/// case is avoidable by it and solved, what the run hit, and its replay command.
fn missed_table(c: &CampaignJson) -> String {
    let mut md = String::new();
    for b in &c.bound {
        let paper = missed(c, b, BoundRule::Paper, "on");
        let strict = missed(c, b, BoundRule::Strict, "on");
        let mut rows: Vec<&CaseRecord> = paper.iter().chain(&strict).copied().collect();
        rows.sort_by_key(|x| (x.scenario, x.case));
        rows.dedup_by_key(|x| (x.scenario, x.case));
        let by = |rule: BoundRule, x: &CaseRecord| match (b.avoidable_by(rule).contains(&(x.scenario, x.case)), x.succeeded_by(rule)) {
            (false, _) => "not avoidable",
            (true, true) => "solved",
            (true, false) => "**missed**",
        };
        for x in rows {
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | `{}` |\n",
                b.model,
                x.scenario,
                x.case,
                by(BoundRule::Paper, x),
                by(BoundRule::Strict, x),
                x.collided_with.as_deref().unwrap_or("-"),
                x.replay
            );
        }
    }
    if md.is_empty() {
        return md;
    }
    let who = c.controller_name();
    format!("### The avoidable cases the {who} missed\n\nThe cases found avoidable by either rule that the {who} with protection on did not solve by that rule. A case avoidable by the paper's rule only has an escape that the rule ends before the contact that follows.\n\n| model | scenario | case | paper's rule | strict rule | hit (paper's rule) | replay |\n|---|---|---|---|---|---|---|\n{md}\n")
}

/// The offline bound's table: per model and scenario, how many cases are avoidable at all and
/// how many of them the MPC solved.
pub(super) fn bound(c: &CampaignJson) -> String {
    if c.bound.is_empty() {
        return String::new();
    }
    let mut md = String::from("## Offline upper bound: how many cases are avoidable at all\n\n");
    md += "For every case, `ecam bound` searches without a time limit for any collision-free open-loop input sequence (every combination of bound and middle inputs over a few phases, then fixed-seed random sequences), simulated with the closed loop's plant, obstacles and their schedules, collision checks and termination rule. A found sequence proves the case avoidable; a miss is evidence, not proof.";
    if c.is_cooperative() {
        md += " A case run cooperatively is searched over all its egos' inputs together (free when no ego touches an obstacle, the road or another ego), seeded with the runs' inputs of all egos and with the cooperative controller after each ego's other first moves (docs/cooperative.md).";
    }
    md += "\n\n";
    let who = c.controller_name();
    md += &format!("| model | scenario | avoidable | {who} success, on | {who} success on avoidable cases, on | {who} success, off |\n|---|---|---|---|---|---|\n");
    for b in &c.bound {
        let mut tot = (0, 0, 0, 0);
        for id in c.scenario_ids() {
            let av = b.avoidable_in(Some(id));
            let on = solved(c, b, BoundRule::Paper, "on", Some(id));
            let off = solved(c, b, BoundRule::Paper, "off", Some(id)).successes;
            let runs = |p: &str| {
                c.cases
                    .iter()
                    .filter(|x| x.scenario == id && x.model == b.model && x.protection == p)
                    .count()
            };
            let n = runs("on").max(runs("off"));
            tot = (tot.0 + av, tot.1 + on.successes, tot.2 + on.avoidable, tot.3 + off);
            md += &format!(
                "| {} | {id} | {av}/{n} | {} | {}/{av} | {off} |\n",
                b.model, on.successes, on.avoidable
            );
        }
        md += &format!(
            "| {} | **all** | **{}/{}** | {} | {}/{} | {} |\n",
            b.model, tot.0, b.cases, tot.1, tot.2, tot.0, tot.3
        );
    }
    md += if c.files.is_empty() {
        "\nWhere a scenario has few or no avoidable cases, no controller can reach the paper's success rate on our grid; successes"
    } else {
        "\nWhere a scenario has few or no avoidable cases, no controller can do better there; successes"
    };
    md += " the search missed show that the search is a lower bound of avoidability (the search is seeded with the controller's own inputs, so a case the controller solved is avoidable, and with the controller driving after other first moves).\n\n";
    md += "### The bound by the strict rule\n\nThe paper's rule ends a run once the distances to all obstacles have stopped decreasing for `sim.hold`; a sequence can pass it and leave the road moments later. The same search by the strict rule (no obstacle, road or ego contact until `sim.strict_until`, 3 s), on the cases found avoidable above and seeded besides with the plans found there, against the runs' strict-rule successes:\n\n";
    md +=
        &format!("| model | strictly avoidable | {who} strict successes, on | of them on strictly avoidable cases |\n|---|---|---|---|\n");
    for b in &c.bound {
        let on = solved(c, b, BoundRule::Strict, "on", None);
        md += &format!(
            "| {} | {}/{} | {} | {}/{} |\n",
            b.model,
            b.strict_avoidable.len(),
            b.cases,
            on.successes,
            on.avoidable,
            b.strict_avoidable.len()
        );
    }
    md += "\n";
    md += &missed_table(c);
    md += "### The mitigation bound: can the driver be protected?\n\nFor every case not found avoidable, the same search looks for a sequence whose first contact stays off the driver zone. A protectable case hit at the driver's position is a mitigation failure.\n\n| model | not avoidable | protectable | driver-position collisions, on | off |\n|---|---|---|---|---|\n";
    for b in &c.bound {
        let drivers = |p: &str| {
            c.cases
                .iter()
                .filter(|x| x.model == b.model && x.protection == p && x.driver_collision)
                .count()
        };
        md += &format!(
            "| {} | {} | {} | {} | {} |\n",
            b.model,
            b.cases - b.avoidable.len(),
            b.protectable.len(),
            drivers("on"),
            drivers("off")
        );
    }
    md += "\n";
    md
}

/// The cooperative runs ego by ego (cases of a file with `cooperative` vehicles, run as egos of
/// one MPC): per model, protection mode, scenario and ego, its own collisions by the paper's
/// rule (with the driver zone hit, with another ego) and the runs another ego's collision
/// stopped. Empty without such runs.
pub(super) fn egos(c: &CampaignJson) -> String {
    if c.cases.iter().all(|r| r.egos.is_empty()) {
        return String::new();
    }
    let mut md = String::from("## Cooperative runs, ego by ego\n\n");
    md += "The cases of a file with `cooperative` vehicles ran those vehicles and the scenario's ego as the egos of one MPC (the system's total potential energy, docs/cooperative.md). In the tables above such a case is a success when every ego's run is, and a driver-position collision when any ego's is. The offline bound searches such a case over all its egos' inputs (`--no-cooperative` runs and searches the ego alone).\n\n";
    md += "Each ego's own collisions, by the paper's rule (a run stops at the first collision of any ego: the others' runs are *stopped*):\n\n";
    md += "| model | protection | scenario | ego | collisions | driver zone hit | with another ego | stopped |\n|---|---|---|---|---|---|---|---|\n";
    for run in &c.runs {
        for id in c.scenario_ids() {
            let sel: Vec<&CaseRecord> = c
                .cases
                .iter()
                .filter(|r| r.model == run.model && r.protection == run.protection && r.scenario == id && !r.egos.is_empty())
                .collect();
            let k = sel.iter().map(|r| r.egos.len()).max().unwrap_or(0);
            for e in 0..k {
                let mine: Vec<_> = sel.iter().filter_map(|r| r.egos.get(e)).collect();
                let count = |f: &dyn Fn(&crate::campaign::EgoRecord) -> bool| mine.iter().filter(|x| f(x)).count();
                let n = mine.len();
                let from = match mine.first().and_then(|x| x.source) {
                    None => "the scenario's ego".to_string(),
                    Some(i) => format!("obstacle {i}"),
                };
                md += &format!(
                    "| {} | {} | {} | {e} ({from}) | {}/{n} | {}/{n} | {}/{n} | {}/{n} |\n",
                    run.model,
                    run.protection,
                    scenario_label(c, id),
                    count(&|x| x.collided_with.is_some()),
                    count(&|x| x.driver_collision),
                    count(&|x| x.hit_an_ego()),
                    count(&|x| x.stopped()),
                );
            }
        }
    }
    md + "\n"
}
