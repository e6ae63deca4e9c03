//! The GA+APF report: Table 3 beside APF+MPC with protection on and the paper, the budget
//! used, and every case's chosen parameters.

use crate::error::StudyError;
use crate::ga::GaCampaign;
use crate::output::{write_dir, write_text};
use crate::paper;
use std::path::{Path, PathBuf};

/// The main file of a GA+APF report.
pub const GA_MAIN: &str = "ga-report.md";

/// Table 3 as Markdown, per model.
pub fn table3(g: &GaCampaign) -> String {
    let mut md = String::new();
    for s in &g.summaries {
        // the paper's figures are of its eight scenarios: none beside one's own files or a subset
        let ids: Vec<u32> = s.scenarios.iter().map(|x| x.0).collect();
        let of_paper = g.files.is_empty() && paper::covers_study(&ids);
        let uni = s.model == "unicycle";
        let paper = |v: f64| if uni { format!("{v:.2} %") } else { "—".into() };
        let title = if of_paper { "Table 3" } else { "GA+APF beside APF+MPC" };
        md += &format!("### {title}, {} model ({} cases)\n\n", s.model, s.cases);
        md += "| controller | success rate | driver-position collision rate |\n|---|---|---|\n";
        md += &format!(
            "| GA+APF, ours ({}, population {}, seed {}) | {:.2} % ({}/{}) | {:.2} % ({}/{}) |\n",
            g.budget, g.pop, g.seed, s.success_rate, s.successes, s.cases, s.driver_collision_rate, s.driver_collisions, s.cases
        );
        md += &format!(
            "| APF+MPC protection on, ours (same run) | {:.2} % ({}/{}) | {:.2} % ({}/{}) |\n",
            s.mpc_on_success_rate, s.mpc_on_successes, s.cases, s.mpc_on_driver_collision_rate, s.mpc_on_driver_collisions, s.cases
        );
        if of_paper {
            md += &format!("| GA+APF, paper (60 s) | {} | {} |\n", paper(paper::GA[0]), paper(paper::GA[1]));
            md += &format!(
                "| APF+MPC protection on, paper | {} | {} |\n",
                paper(paper::UNICYCLE.success_on),
                paper(paper::UNICYCLE.driver_on)
            );
        }
        md += "\n";
        md += &format!(
            "Budget used per case: {:.1} evaluations on average (min {}, max {}), {:.1} generations, GA time {:.2} s mean, {:.2} s max.\n\n",
            s.evaluations_mean, s.evaluations_min, s.evaluations_max, s.generations_mean, s.ga_time_mean_s, s.ga_time_max_s
        );
        md += &format!(
            "In {} case(s) the chosen parameters' outcome as the GA evaluated it (obstacles holding their inputs at t = 0) differs from the true closed loop's (with the scenario's later input changes).\n\n",
            s.evaluated_differs
        );
        md += "| scenario | cases | GA+APF successes | GA+APF driver-position collisions | APF+MPC on successes | APF+MPC on driver-position collisions |\n|---|---|---|---|---|---|\n";
        for (id, n, sc, d, ms, md_) in &s.scenarios {
            let id = super::tables::scenario_of_files(&g.files, *id);
            md += &format!("| {id} | {n} | {sc} | {d} | {ms} | {md_} |\n");
        }
        md += "\n";
    }
    md
}

/// Write the GA+APF report (`ga-report.md`) into `dir`; returns its path.
pub fn write_ga_report(dir: &Path, g: &GaCampaign, command: &str) -> Result<PathBuf, StudyError> {
    let mut md = format!(
        "# GA+APF campaign report\n\nProduced by `{command}` in {:.1} s wall time with {} parallel jobs; the budget is per case (docs/ga.md).\n\n",
        g.wall_time_s, g.jobs
    );
    if let Some(i) = &g.interrupted {
        md += &format!(
            "> **Interrupted by {}.** The GA+APF figures are of the {} that ended; the APF+MPC comparison is of every case.\n\n",
            i.what_ran(g.cases.len(), "GA+APF cases"),
            g.cases.len()
        );
    }
    md += &table3(g);
    md += "## Every case\n\n| scenario | case | model | outcome | Q (C) | road weight | obstacle weights | evaluations |\n|---|---|---|---|---|---|---|---|\n";
    for c in &g.cases {
        let o = if c.success {
            "success".to_string()
        } else {
            format!(
                "collision with {} at {:.2} s{}",
                c.collided_with.clone().unwrap_or_default(),
                c.t_end,
                if c.driver_collision { ", **driver**" } else { "" }
            )
        };
        let w: Vec<String> = c.chosen.obstacle_weights.iter().map(|w| format!("{w:.3}")).collect();
        md += &format!(
            "| {} | {} | {} | {o} | {:.3} | {:.3} | {} | {} |\n",
            c.scenario,
            c.case,
            c.model,
            c.chosen.q_driver,
            c.chosen.w_road,
            w.join(", "),
            c.evaluations
        );
    }
    write_dir(dir, |tmp| write_text(tmp, GA_MAIN, &md))?;
    Ok(dir.join(GA_MAIN))
}
