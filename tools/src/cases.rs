//! The paper's case studies I–III (section III.B): the protection on/off comparison and the
//! APF+MPC side of the comparison with HJ reachability, with trajectory and input plots
//! (Figs. PTON*, PTOFF*, COMPHJ*, CONINPUT*).

use crate::plot;
use ecam_core::scenario::{self, Case, Protection};
use ecam_core::sim::RunResult;
use std::path::Path;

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

fn load(networks: &Path, rel: &str) -> Result<Case, String> {
    let p = networks.join(rel);
    let mut v = scenario::load(&p).map_err(|e| e.to_string())?;
    if v.is_empty() {
        return Err(format!("{}: no case", p.display()));
    }
    Ok(v.swap_remove(0))
}

fn outcome(r: &RunResult) -> String {
    r.outcome.summary()
}

/// Run the case studies, write plots and `cases.md` into `dir`; returns the Markdown. With a
/// usable HJ cache in `hj_cache`, the HJ-comparison states also run with the HJ controller.
pub fn run(networks: &Path, dir: &Path, hj_cache: &Path) -> Result<String, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let hj_set = crate::hj::load_set(hj_cache);
    let mut md = String::from("# Case studies I–IV (paper section III.B)\n\nProduced by `ecam cases`.");
    match &hj_set {
        Ok(_) => {
            md += &format!(
                " The HJ-reachability runs (Figs. COMPHJ1–3) use the value functions in `{}`.\n\n",
                hj_cache.display()
            )
        }
        Err(e) => md += &format!(" No HJ-reachability runs: {e} (build the cache with `ecam hj build`).\n\n"),
    }
    for (label, pc, hj, words) in CASES {
        let base = load(networks, pc)?;
        let on = base.clone().with_protection(Protection::On);
        let off = base.clone().with_protection(Protection::Off);
        let r_on = on.run().map_err(|e| format!("Case {label}: {e}"))?;
        let r_off = off.run().map_err(|e| format!("Case {label}: {e}"))?;
        let hjc = load(networks, hj)?;
        let r_hj = hjc.run().map_err(|e| format!("Case {label}: {e}"))?;
        let f_on = format!("case-{}-protection-on.png", label.to_lowercase());
        let f_off = format!("case-{}-protection-off.png", label.to_lowercase());
        let f_hj = format!("case-{}-apf-mpc.png", label.to_lowercase());
        let f_in = format!("case-{}-inputs.png", label.to_lowercase());
        plot::plot_run(&dir.join(&f_on), &on, &r_on).map_err(|e| e.to_string())?;
        plot::plot_run(&dir.join(&f_off), &off, &r_off).map_err(|e| e.to_string())?;
        plot::plot_run(&dir.join(&f_hj), &hjc, &r_hj).map_err(|e| e.to_string())?;
        plot::plot_inputs_compare(
            &dir.join(&f_in),
            &format!("Case {label}: control inputs, protection on vs off"),
            &on,
            &[("protection on", &r_on), ("protection off", &r_off)],
        )
        .map_err(|e| e.to_string())?;
        let mut hj_row = String::new();
        let mut hj_md = String::new();
        if let Ok(set) = &hj_set {
            let r = crate::hj::run_case(0, &hjc, true, set)?;
            if let Some(run) = r.run {
                let switches = run.samples.windows(2).filter(|w| w[0].u[0] != w[1].u[0]).count();
                let f_hjr = format!("case-{}-hj.png", label.to_lowercase());
                let f_hjin = format!("case-{}-hj-inputs.png", label.to_lowercase());
                plot::plot_run(&dir.join(&f_hjr), &hjc, &run).map_err(|e| e.to_string())?;
                plot::plot_inputs_compare(
                    &dir.join(&f_hjin),
                    &format!("Case {label}: control inputs, APF+MPC vs HJ reachability"),
                    &hjc,
                    &[("APF+MPC", &r_hj), ("HJ reachability", &run)],
                )
                .map_err(|e| e.to_string())?;
                hj_row = format!(
                    "| HJ reachability, HJ-comparison states | `{hj}` | {} (yaw-rate input switched {switches} times in {} steps) |\n",
                    outcome(&run),
                    run.samples.len()
                );
                hj_md = format!("![HJ reachability]({f_hjr})\n\n![inputs, APF+MPC vs HJ]({f_hjin})\n\n");
            }
        }
        md += &format!("## Case {label}\n\nThe paper: {words}\n\n");
        md += &format!("| run | file | outcome |\n|---|---|---|\n| protection on | `{pc}` | {} |\n| protection off | `{pc}` | {} |\n| HJ-comparison states (protection on) | `{hj}` | {} |\n{hj_row}\n", outcome(&r_on), outcome(&r_off), outcome(&r_hj));
        md += &format!(
            "![protection on]({f_on})\n\n![protection off]({f_off})\n\n![HJ-comparison states]({f_hj})\n\n![inputs]({f_in})\n\n{hj_md}"
        );
    }
    // Case IV: Case II with obstacle two controlled too (cooperative MPC)
    let single = load(networks, "highway-2lane/case-ii.toml")?;
    let r_single = single.run().map_err(|e| format!("Case IV: {e}"))?;
    let coop = load(networks, "highway-2lane/case-iv.toml")?;
    let r_coop = coop.run_cooperative().map_err(|e| format!("Case IV: {e}"))?;
    md += "## Case IV (cooperative control)\n\nThe paper: controlling obstacle vehicle two too, the collision that is inevitable with one controlled ego is avoided. `networks/highway-2lane/case-iv.toml` (docs/cooperative.md).\n\n| run | outcome |\n|---|---|\n";
    md += &format!("| one controlled ego (`case-ii.toml`) | {} |\n", outcome(&r_single));
    for (i, o) in r_coop.outcomes.iter().enumerate() {
        md += &format!("| cooperative, ego {i} | {} |\n", o.summary());
    }
    plot::plot_coop(&dir.join("case-iv-cooperative.png"), &coop, &r_coop).map_err(|e| e.to_string())?;
    md += "\n![Case IV, cooperative](case-iv-cooperative.png)\n";
    // the same with |r| <= 1 rad/s, where the manoeuvre has room
    let r1 = load(networks, "highway-2lane/case-iv-r1.toml")?;
    let r_single1 = r1.run().map_err(|e| format!("Case IV (r1): {e}"))?;
    let r_coop1 = r1.run_cooperative().map_err(|e| format!("Case IV (r1): {e}"))?;
    md += "\nWith our default yaw-rate limit |r| ≤ π/4 rad/s the paper's manoeuvre has millimetres of room (docs/cooperative.md). With |r| ≤ 1 rad/s (`case-iv-r1.toml`; the paper states no limits):\n\n| run | outcome |\n|---|---|\n";
    md += &format!("| one controlled ego | {} |\n", outcome(&r_single1));
    for (i, o) in r_coop1.outcomes.iter().enumerate() {
        md += &format!("| cooperative, ego {i} | {} |\n", o.summary());
    }
    plot::plot_coop(&dir.join("case-iv-r1-cooperative.png"), &r1, &r_coop1).map_err(|e| e.to_string())?;
    md += "\n![Case IV with |r| ≤ 1 rad/s, cooperative](case-iv-r1-cooperative.png)\n";
    md += "\n";
    std::fs::write(dir.join("cases.md"), &md).map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(md)
}
