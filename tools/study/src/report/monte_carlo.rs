//! The Monte Carlo report (`monte-carlo.md`): per model and protection mode, every rate of the
//! sampled cases with its 95 % Wilson interval, per scenario and overall, the grid study's beside
//! it.

use crate::error::StudyError;
use crate::monte_carlo::{MonteCarloJson, Rates};
use crate::output::{write_dir, write_text};
use std::path::{Path, PathBuf};

/// The main file of a Monte Carlo report.
pub const MONTE_CARLO_MAIN: &str = "monte-carlo.md";

fn cells(r: &Rates) -> [String; 2] {
    [r.success.text(), r.driver_collisions.text()]
}

/// The report's Markdown.
pub fn monte_carlo_markdown(mc: &MonteCarloJson, command: &str) -> String {
    let mut md = if mc.files.is_empty() {
        format!(
            "# Monte Carlo study ({} cases per scenario, seed {})\n\nProduced by `{command}`.\n\n\
             Each case is drawn uniformly from its scenario's ranges (the `[sample]` table of the \
             scenario file: Table 1's ranges as read in docs/scenarios.md); the grid study's 24 cases \
             per scenario are beside. Every rate: percent, its 95 % Wilson interval [low, high], and \
             the counts.\n",
            mc.sample.n, mc.sample.seed
        )
    } else {
        format!(
            "# Monte Carlo study ({} cases per scenario, seed {})\n\nProduced by `{command}`.\n\n\
             Each case is drawn uniformly from its scenario's ranges (the `[sample]` table of the \
             scenario file); the cases of the file's grid are beside. Every rate: percent, its 95 % \
             Wilson interval [low, high], and the counts.\n\n{}",
            mc.sample.n,
            mc.sample.seed,
            super::own_files(&mc.files, &crate::campaign::cooperative_ids(&mc.cases))
        )
    };
    if let Some(i) = &mc.interrupted {
        md += &format!(
            "\n> **Interrupted by {}.** The sampled rates are of the {} that ended (the grid's are whole).\n",
            i.what_ran(mc.cases.len(), "sampled runs"),
            mc.cases.len()
        );
    }
    for r in &mc.runs {
        md += &format!(
            "\n## {} model, protection {}\n\n| scenario | success, sampled | success, grid | driver-position collisions, sampled | driver-position collisions, grid |\n|---|---|---|---|---|\n",
            r.model, r.protection
        );
        for s in &r.scenarios {
            let ([a, b], [c, d]) = (cells(&s.sampled), cells(&s.grid));
            md += &format!("| {} | {a} | {c} | {b} | {d} |\n", s.id);
        }
        let ([a, b], [c, d]) = (cells(&r.sampled), cells(&r.grid));
        md += &format!("| **all** | {a} | {c} | {b} | {d} |\n");
    }
    md
}

/// Write the report into `dir` (a new or empty directory, or an earlier Monte Carlo report,
/// replaced as a whole); returns the path of `monte-carlo.md`.
pub fn write_monte_carlo_report(dir: &Path, mc: &MonteCarloJson, command: &str) -> Result<PathBuf, StudyError> {
    write_dir(dir, |tmp| write_text(tmp, MONTE_CARLO_MAIN, &monte_carlo_markdown(mc, command)))?;
    Ok(dir.join(MONTE_CARLO_MAIN))
}
