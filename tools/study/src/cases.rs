//! The paper's case studies I–IV (section III.B): the protection on/off comparison, the
//! comparison with HJ reachability (the HJ controller when its value functions are cached),
//! and Case IV's cooperative run, with trajectory and input plots (Figs. PTON*, PTOFF*,
//! COMPHJ*, CONINPUT*, MVCC), written whole into a report directory.

use crate::error::StudyError;
use crate::output::{write_dir, write_text};
use crate::plot;
use crate::policies::{run_cooperative, Policies};
use ecam_core::scenario::{self, Case, Protection};
use ecam_core::sim::RunResult;
use std::path::{Path, PathBuf};

/// The main file of the case-study report.
pub const CASES_MAIN: &str = "cases.md";

/// (label, protection-comparison file, HJ-comparison file, the paper's words on our side).
pub const CASES: [(&str, &str, &str, &str); 3] = [
    (
        "I",
        "highway-3lane/case-i.toml",
        "highway-3lane/case-i-hj.toml",
        "HJ comparison: the ego first turns right to get space to decelerate, then turns left and avoids the collision. Protection comparison: in both modes the ego turns right and decelerates, then turns left and hits the obstacle; with protection on it keeps turning left from 0.3 s to 0.6 s instead of oscillating.",
    ),
    (
        "II",
        "highway-2lane/case-ii.toml",
        "highway-2lane/case-ii-hj.toml",
        "HJ comparison: the ego accelerates to overtake obstacle two, turns right to avoid obstacle one, then left to avoid the roadside. Protection comparison: in both modes the ego decelerates until it hits obstacle one; from 0.2 s to 0.35 s it turns left with protection on and right with it off.",
    ),
    (
        "III",
        "intersection/case-iii.toml",
        "intersection/case-iii-hj.toml",
        "HJ comparison: the ego decelerates to make a U-turn, then accelerates to avoid a rear-end collision; the turning rate stays at its maximum. Protection comparison: in both modes the ego decelerates until it hits the left avoidance area; from 0.35 s to 0.45 s it turns left with protection on and right with it off.",
    ),
];

fn load(networks: &Path, rel: &str) -> Result<Case, StudyError> {
    let p = networks.join(rel);
    let mut v = scenario::load(&p)?;
    if v.is_empty() {
        return Err(StudyError::path("--networks", p, "no case in the file"));
    }
    Ok(v.swap_remove(0))
}

/// The files the case studies read (no output may overwrite one).
pub fn input_files(networks: &Path) -> Vec<PathBuf> {
    CASES
        .iter()
        .flat_map(|(_, pc, hj, _)| [networks.join(pc), networks.join(hj)])
        .chain(CASE_IV.iter().map(|f| networks.join(f)))
        .collect()
}

/// Case IV's files: Case II with obstacle two controlled too, and the same with |r| <= 1 rad/s.
const CASE_IV: [&str; 2] = ["highway-2lane/case-iv.toml", "highway-2lane/case-iv-r1.toml"];

fn outcome(r: &RunResult) -> String {
    r.outcome.summary()
}

/// Run the case studies and write plots and `cases.md` into `dir` (replacing an earlier
/// report there); returns the Markdown. With a usable HJ cache in `hj_cache`, the
/// HJ-comparison states also run with the HJ controller.
pub fn run(networks: &Path, dir: &Path, hj_cache: &Path) -> Result<String, StudyError> {
    let hj = Policies::hj(hj_cache);
    write_dir(dir, |tmp| {
        let mut md = String::from("# Case studies I–IV (paper section III.B)\n\nProduced by `ecam cases`.");
        match &hj {
            Ok(_) => {
                md += &format!(
                    " The HJ-reachability runs (Figs. COMPHJ1–3) use the value functions in `{}`.\n\n",
                    hj_cache.display()
                )
            }
            Err(e) => md += &format!(" No HJ-reachability runs: {e}.\n\n"),
        }
        for (label, pc, hj_file, words) in CASES {
            md += &case_study(tmp, networks, (label, pc, hj_file, words), hj.as_ref().ok())?;
        }
        md += &case_iv(tmp, networks)?;
        write_text(tmp, CASES_MAIN, &md)?;
        Ok(md)
    })
}

/// One of Cases I–III: protection on and off, the HJ-comparison states with APF+MPC and (with
/// a cache) with the HJ controller.
fn case_study(
    dir: &Path,
    networks: &Path,
    (label, pc, hj, words): (&str, &str, &str, &str),
    hj_policy: Option<&Policies>,
) -> Result<String, StudyError> {
    let mpc = |c: &Case| Policies::Mpc.run(c);
    let base = load(networks, pc)?;
    let on = base.clone().with_protection(Protection::On);
    let off = base.clone().with_protection(Protection::Off);
    let (r_on, r_off) = (mpc(&on)?, mpc(&off)?);
    let hjc = load(networks, hj)?;
    let r_hj = mpc(&hjc)?;
    let name = |what: &str| format!("case-{}-{what}.png", label.to_lowercase());
    let (f_on, f_off, f_hj, f_in) = (name("protection-on"), name("protection-off"), name("apf-mpc"), name("inputs"));
    plot::plot_run(&dir.join(&f_on), &on, &r_on)?;
    plot::plot_run(&dir.join(&f_off), &off, &r_off)?;
    plot::plot_run(&dir.join(&f_hj), &hjc, &r_hj)?;
    plot::plot_inputs_compare(
        &dir.join(&f_in),
        &format!("Case {label}: control inputs, protection on vs off"),
        &on,
        &[("protection on", &r_on), ("protection off", &r_off)],
    )?;
    let mut hj_row = String::new();
    let mut hj_md = String::new();
    if let Some(policy) = hj_policy {
        let run = policy.run(&hjc)?;
        let switches = run.samples.windows(2).filter(|w| w[0].u[0] != w[1].u[0]).count();
        let (f_hjr, f_hjin) = (name("hj"), name("hj-inputs"));
        plot::plot_run(&dir.join(&f_hjr), &hjc, &run)?;
        plot::plot_inputs_compare(
            &dir.join(&f_hjin),
            &format!("Case {label}: control inputs, APF+MPC vs HJ reachability"),
            &hjc,
            &[("APF+MPC", &r_hj), ("HJ reachability", &run)],
        )?;
        hj_row = format!(
            "| HJ reachability, HJ-comparison states | `{hj}` | {} (yaw-rate input switched {switches} times in {} steps) |\n",
            outcome(&run),
            run.samples.len()
        );
        hj_md = format!("![HJ reachability]({f_hjr})\n\n![inputs, APF+MPC vs HJ]({f_hjin})\n\n");
    }
    let mut md = format!("## Case {label}\n\nThe paper: {words}\n\n");
    md += &format!("| run | file | outcome |\n|---|---|---|\n| protection on | `{pc}` | {} |\n| protection off | `{pc}` | {} |\n| HJ-comparison states (protection on) | `{hj}` | {} |\n{hj_row}\n", outcome(&r_on), outcome(&r_off), outcome(&r_hj));
    md += &format!(
        "![protection on]({f_on})\n\n![protection off]({f_off})\n\n![HJ-comparison states]({f_hj})\n\n![inputs]({f_in})\n\n{hj_md}"
    );
    Ok(md)
}

/// Case IV: Case II with obstacle two controlled too (cooperative MPC), with the default
/// yaw-rate limit and with |r| <= 1 rad/s.
fn case_iv(dir: &Path, networks: &Path) -> Result<String, StudyError> {
    let single = load(networks, "highway-2lane/case-ii.toml")?;
    let r_single = Policies::Mpc.run(&single)?;
    let coop = load(networks, CASE_IV[0])?;
    let r_coop = run_cooperative(&coop)?;
    let mut md = String::from("## Case IV (cooperative control)\n\nThe paper: controlling obstacle vehicle two too, the collision that is inevitable with one controlled ego is avoided. `networks/highway-2lane/case-iv.toml` (docs/cooperative.md).\n\n| run | outcome |\n|---|---|\n");
    md += &format!("| one controlled ego (`case-ii.toml`) | {} |\n", outcome(&r_single));
    for (i, o) in r_coop.outcomes.iter().enumerate() {
        md += &format!("| cooperative, ego {i} | {} |\n", o.summary());
    }
    plot::plot_coop(&dir.join("case-iv-cooperative.png"), &coop, &r_coop)?;
    md += "\n![Case IV, cooperative](case-iv-cooperative.png)\n";
    // the same with |r| <= 1 rad/s, where the manoeuvre has room
    let r1 = load(networks, CASE_IV[1])?;
    let r_single1 = Policies::Mpc.run(&r1)?;
    let r_coop1 = run_cooperative(&r1)?;
    md += "\nWith our default yaw-rate limit |r| ≤ π/4 rad/s the paper's manoeuvre has millimetres of room (docs/cooperative.md). With |r| ≤ 1 rad/s (`case-iv-r1.toml`; the paper states no limits):\n\n| run | outcome |\n|---|---|\n";
    md += &format!("| one controlled ego | {} |\n", outcome(&r_single1));
    for (i, o) in r_coop1.outcomes.iter().enumerate() {
        md += &format!("| cooperative, ego {i} | {} |\n", o.summary());
    }
    plot::plot_coop(&dir.join("case-iv-r1-cooperative.png"), &r1, &r_coop1)?;
    md += "\n![Case IV with |r| ≤ 1 rad/s, cooperative](case-iv-r1-cooperative.png)\n\n";
    Ok(md)
}
