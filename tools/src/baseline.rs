//! The baselines beside APF+MPC in the study report: `ecam campaign --baseline FILE.json` reads
//! the JSON of an HJ-reachability campaign (`ecam campaign --controller hj --json …`) or of a
//! GA+APF campaign (`ecam campaign --controller ga --json …`), checks that it covers exactly the
//! campaign's cases, and adds its success and driver-position collision rates per scenario as
//! columns (Tables 1 and 3 of the paper) next to ours and the paper's.

use crate::campaign::{CampaignJson, PAPER_SUCCESS_HJ};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The paper's GA+APF figures (unicycle, 60 s per case; Table 3): success, driver collisions (%).
pub const PAPER_GA: [f64; 2] = [48.95, 1.04];

/// One case's outcome in a baseline run.
#[derive(Clone, Debug)]
struct Row {
    model: String,
    scenario: u32,
    case: usize,
    success: bool,
    driver: bool,
}

/// A baseline's results, read from its campaign JSON.
#[derive(Clone, Debug)]
pub struct Baseline {
    /// "HJ reachability" or "GA+APF".
    pub label: String,
    /// "hj" or "ga".
    pub kind: String,
    pub source: PathBuf,
    /// The GA's budget, as its JSON states it.
    pub budget: Option<String>,
    rows: Vec<Row>,
}

fn field<'a>(v: &'a Value, path: &Path, i: usize, name: &str) -> Result<&'a Value, String> {
    v.get(name)
        .ok_or_else(|| format!("{}: cases[{i}]: missing field `{name}`", path.display()))
}

/// Read a baseline JSON (HJ: a campaign JSON with `"controller": "hj"`; GA: the GA campaign
/// JSON with `summaries` and `budget`).
pub fn load(path: &Path) -> Result<Baseline, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("--baseline {}: {e}", path.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("--baseline {}: not JSON: {e}", path.display()))?;
    let (kind, label, budget) = if v.get("budget").is_some() && v.get("summaries").is_some() {
        ("ga", "GA+APF", v["budget"].as_str().map(str::to_string))
    } else {
        match v.get("controller").and_then(Value::as_str) {
            Some("hj") => ("hj", "HJ reachability", None),
            Some(o) => {
                return Err(format!(
                    "--baseline {}: field `controller` is {o:?}; expected the JSON of `ecam campaign --controller hj` or `--controller ga`",
                    path.display()
                ))
            }
            None => {
                return Err(format!(
                    "--baseline {}: neither an HJ campaign (field `controller` = \"hj\") nor a GA campaign (fields `budget`, `summaries`)",
                    path.display()
                ))
            }
        }
    };
    let cases = v
        .get("cases")
        .and_then(Value::as_array)
        .ok_or_else(|| format!("--baseline {}: missing array `cases`", path.display()))?;
    let mut rows = vec![];
    for (i, c) in cases.iter().enumerate() {
        // an HJ campaign may hold both protection modes; the HJ controller ignores the mode, so
        // the "on" rows are the run
        if let Some(p) = c.get("protection").and_then(Value::as_str) {
            if p != "on" {
                continue;
            }
        }
        let num = |name: &str| -> Result<u64, String> {
            field(c, path, i, name)?
                .as_u64()
                .ok_or_else(|| format!("{}: cases[{i}].{name}: not a non-negative integer", path.display()))
        };
        let flag = |name: &str| -> Result<bool, String> {
            field(c, path, i, name)?
                .as_bool()
                .ok_or_else(|| format!("{}: cases[{i}].{name}: not a boolean", path.display()))
        };
        rows.push(Row {
            model: field(c, path, i, "model")?
                .as_str()
                .ok_or_else(|| format!("{}: cases[{i}].model: not a string", path.display()))?
                .to_string(),
            scenario: num("scenario")? as u32,
            case: num("case")? as usize,
            success: flag("success")?,
            driver: flag("driver_collision")?,
        });
    }
    Ok(Baseline {
        label: label.into(),
        kind: kind.into(),
        source: path.to_path_buf(),
        budget,
        rows,
    })
}

/// (successes, driver collisions, cases) of a baseline for one model and scenario.
fn counts(b: &Baseline, model: &str, scenario: Option<u32>) -> (usize, usize, usize) {
    let mut s = (0, 0, 0);
    for r in b
        .rows
        .iter()
        .filter(|r| r.model == model && scenario.is_none_or(|id| r.scenario == id))
    {
        s.0 += r.success as usize;
        s.1 += r.driver as usize;
        s.2 += 1;
    }
    s
}

fn cell(s: usize, d: usize, n: usize) -> String {
    if n == 0 {
        return "—".into();
    }
    let p = |k: usize| 100.0 * k as f64 / n as f64;
    format!("{:.2} % / {:.2} % ({s}, {d} of {n})", p(s), p(d))
}

/// The report section: per model, per scenario, APF+MPC with protection on beside each
/// baseline (success / driver-position collisions). Errors when a baseline does not cover
/// exactly the campaign's cases of a model it has.
pub fn section(baselines: &[Baseline], c: &CampaignJson) -> Result<String, String> {
    if baselines.is_empty() {
        return Ok(String::new());
    }
    let mut md = String::from("## Baselines on the same cases (Tables 1 and 3)\n\n");
    md += "Success rate / driver-position collision rate, APF+MPC with protection on beside the baselines, each computed by our implementation on exactly these cases (checked case by case):\n\n";
    for b in baselines {
        md += &format!(
            "- {}: `{}`{}\n",
            b.label,
            b.source.display(),
            b.budget.as_ref().map(|s| format!(", budget {s}")).unwrap_or_default()
        );
    }
    md += "\n";
    for model in ["unicycle", "bicycle"] {
        let ours: Vec<_> = c.cases.iter().filter(|r| r.model == model && r.protection == "on").collect();
        if ours.is_empty() {
            continue;
        }
        let want: BTreeSet<(u32, usize)> = ours.iter().map(|r| (r.scenario, r.case)).collect();
        let mut cols = vec![];
        for b in baselines {
            let have: BTreeSet<(u32, usize)> = b.rows.iter().filter(|r| r.model == model).map(|r| (r.scenario, r.case)).collect();
            if have.is_empty() {
                continue;
            }
            if have != want {
                let missing = want.difference(&have).count();
                let extra = have.difference(&want).count();
                return Err(format!(
                    "--baseline {}: its {model} cases are not the campaign's ({missing} of the campaign's cases missing, {extra} others); run both on the same scenarios",
                    b.source.display()
                ));
            }
            cols.push(b);
        }
        if cols.is_empty() {
            continue;
        }
        let run = c.runs.iter().find(|r| r.model == model && r.protection == "on");
        md += &format!("### {model} model\n\n| scenario | APF+MPC, protection on |");
        for b in &cols {
            md += &format!(" {} (ours) |", b.label);
        }
        let has_hj = cols.iter().any(|b| b.kind == "hj") && model == "unicycle";
        if has_hj {
            md += " paper, HJ (success) |";
        }
        md += "\n|---|---|";
        for _ in &cols {
            md += "---|";
        }
        if has_hj {
            md += "---|";
        }
        md += "\n";
        let ids: Vec<u32> = want.iter().map(|(s, _)| *s).collect::<BTreeSet<_>>().into_iter().collect();
        for id in &ids {
            let s = run.and_then(|r| r.scenarios.iter().find(|s| s.id == *id));
            md += &format!(
                "| {id} | {} |",
                s.map(|s| cell(s.successes, s.driver_collisions, s.cases))
                    .unwrap_or_else(|| "—".into())
            );
            for b in &cols {
                let (a, d, n) = counts(b, model, Some(*id));
                md += &format!(" {} |", cell(a, d, n));
            }
            if has_hj {
                md += &format!(" {:.2} % |", PAPER_SUCCESS_HJ[(*id - 1) as usize]);
            }
            md += "\n";
        }
        md += &format!(
            "| **all** | **{}** |",
            run.map(|r| cell(r.successes, r.driver_collisions, r.cases))
                .unwrap_or_else(|| "—".into())
        );
        for b in &cols {
            let (a, d, n) = counts(b, model, None);
            md += &format!(" **{}** |", cell(a, d, n));
        }
        if has_hj {
            md += " 35.94 % |";
        }
        md += "\n\n";
        if model == "unicycle" {
            md += &format!(
                "The paper (unicycle): APF+MPC protection on 56.71 % / 6.24 %, HJ reachability 35.94 % success, GA+APF (60 s per case) {:.2} % / {:.2} %.\n\n",
                PAPER_GA[0], PAPER_GA[1]
            );
        }
    }
    Ok(md)
}

/// One line per baseline and model for the terminal.
pub fn summary_lines(baselines: &[Baseline]) -> Vec<String> {
    let mut out = vec![];
    for b in baselines {
        for model in ["unicycle", "bicycle"] {
            let (a, d, n) = counts(b, model, None);
            if n > 0 {
                out.push(format!(
                    "{} ({model}, {}): success / driver-position collisions {}",
                    b.label,
                    b.source.display(),
                    cell(a, d, n)
                ));
            }
        }
    }
    out
}
