//! The report section of the baselines: per model and scenario, APF+MPC with protection on
//! beside each baseline (success / driver-position collisions), computed on exactly the same
//! cases (checked before the report is written).

use crate::baseline::{cell, Baseline, BaselineKind};
use crate::campaign::CampaignJson;
use crate::paper;
use std::collections::BTreeSet;

pub(super) fn section(baselines: &[Baseline], c: &CampaignJson) -> String {
    if baselines.is_empty() {
        return String::new();
    }
    let paper = c.files.is_empty();
    let mut md = format!("## Baselines on the same cases{}\n\n", if paper { " (Tables 1 and 3)" } else { "" });
    md += "Success rate / driver-position collision rate, APF+MPC with protection on beside the baselines, each computed by our implementation on exactly these cases (checked case by case):\n\n";
    for b in baselines {
        md += &format!(
            "- {}: `{}`{}\n",
            b.kind.label(),
            b.source.display(),
            b.budget.as_ref().map(|s| format!(", budget {s}")).unwrap_or_default()
        );
    }
    md += "\n";
    for model in ["unicycle", "bicycle"] {
        let ids: BTreeSet<u32> = c
            .cases
            .iter()
            .filter(|r| r.model == model && r.protection == "on")
            .map(|r| r.scenario)
            .collect();
        let cols: Vec<&Baseline> = baselines.iter().filter(|b| b.counts(model, None).2 > 0).collect();
        if ids.is_empty() || cols.is_empty() {
            continue;
        }
        let run = c.run(model, "on");
        let has_hj = paper && model == "unicycle" && cols.iter().any(|b| b.kind == BaselineKind::Hj);
        let ours = if c.is_cooperative() {
            "APF+MPC, cooperative, protection on"
        } else {
            "APF+MPC, protection on"
        };
        md += &format!("### {model} model\n\n| scenario | {ours} |");
        for b in &cols {
            md += &format!(" {} (ours) |", b.kind.label());
        }
        if has_hj {
            md += " paper, HJ (success) |";
        }
        md += &format!("\n|---|---|{}{}\n", "---|".repeat(cols.len()), if has_hj { "---|" } else { "" });
        for id in &ids {
            let s = run.and_then(|r| r.scenarios.iter().find(|s| s.id == *id));
            md += &format!(
                "| {} | {} |",
                super::tables::scenario_label(c, *id),
                s.map(|s| cell(s.counts.successes, s.counts.driver_collisions, s.counts.cases))
                    .unwrap_or_else(|| "—".into())
            );
            for b in &cols {
                let (a, d, n) = b.counts(model, Some(*id));
                md += &format!(" {} |", cell(a, d, n));
            }
            if has_hj {
                md += &format!(" {:.2} % |", paper::SUCCESS_HJ[(*id - 1) as usize]);
            }
            md += "\n";
        }
        md += &format!(
            "| **all** | **{}** |",
            run.map(|r| cell(r.counts.successes, r.counts.driver_collisions, r.counts.cases))
                .unwrap_or_else(|| "—".into())
        );
        for b in &cols {
            let (a, d, n) = b.counts(model, None);
            md += &format!(" **{}** |", cell(a, d, n));
        }
        // the paper's averages are over its eight scenarios: none beside a subset's
        let whole = paper::covers_study(&ids.iter().copied().collect::<Vec<_>>());
        if has_hj {
            md += &if whole {
                format!(" {:.2} % |", paper::HJ_SUCCESS)
            } else {
                " — |".into()
            };
        }
        md += "\n\n";
        if paper && whole && model == "unicycle" {
            md += &format!(
                "The paper (unicycle): APF+MPC protection on {:.2} % / {:.2} %, HJ reachability {:.2} % success, GA+APF (60 s per case) {:.2} % / {:.2} %.\n\n",
                paper::UNICYCLE.success_on,
                paper::UNICYCLE.driver_on,
                paper::HJ_SUCCESS,
                paper::GA[0],
                paper::GA[1]
            );
        }
    }
    md
}
