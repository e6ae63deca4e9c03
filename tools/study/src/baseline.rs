//! The baselines beside APF+MPC in the study report: `--baseline FILE.json` reads the JSON of
//! an HJ-reachability campaign (`ecam campaign --controller hj --json …`), of a GA+APF
//! campaign (`ecam campaign --controller ga --json …`; Tables 1 and 3 of the paper), or, beside
//! a cooperative study, of APF+MPC on the ego alone (`ecam campaign --file … --no-cooperative
//! --json …`), and is checked to cover exactly the campaign's cases and scenario files (the
//! report section is `report::baselines`).

use crate::campaign::CampaignJson;
use crate::error::StudyError;
use crate::ga::GaCampaign;
use crate::output::same_files;
use crate::plan::{replay_settings, scenarios_named, settings_named, Plan, NO_COOPERATIVE};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Which baseline a file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaselineKind {
    Hj,
    Ga,
    /// APF+MPC controlling the ego alone (`--no-cooperative`), beside a cooperative study.
    EgoAlone,
}

impl BaselineKind {
    pub fn label(self) -> &'static str {
        match self {
            BaselineKind::Hj => "HJ reachability",
            BaselineKind::Ga => "GA+APF",
            BaselineKind::EgoAlone => "APF+MPC, the ego alone",
        }
    }
}

/// One case's outcome in a baseline run.
#[derive(Clone, Debug)]
pub struct Row {
    pub model: String,
    pub scenario: u32,
    pub case: usize,
    pub success: bool,
    pub driver: bool,
    /// The command that replays it (compared, for the ego alone, with the campaign's run).
    pub replay: String,
    /// Its `--set` and `--profile` flags ("" for none), compared with the campaign's run.
    pub settings: String,
}

/// A baseline's results, read from its campaign JSON.
#[derive(Clone, Debug)]
pub struct Baseline {
    pub kind: BaselineKind,
    pub source: PathBuf,
    /// The GA's budget, as its JSON states it.
    pub budget: Option<String>,
    pub rows: Vec<Row>,
    /// Its scenario files of one's own (empty: the paper's scenarios).
    pub files: Vec<PathBuf>,
}

/// (model, scenario, case) of a run.
pub type CaseKey = (String, u32, usize);

/// The campaign's runs with protection on, as baselines are checked against them: each with
/// the command that replays it.
pub type CaseKeys = BTreeMap<CaseKey, String>;

impl Baseline {
    /// Read a baseline JSON (HJ: a campaign JSON with `"controller": "hj"`; GA: the GA campaign
    /// JSON with `summaries` and `budget`; the ego alone: an APF+MPC campaign JSON of one's own
    /// files run with `--no-cooperative`).
    pub fn load(path: &Path) -> Result<Baseline, StudyError> {
        let bad = |why: String| StudyError::path("--baseline", path, why);
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let v: Value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
        let not = |what: &str, e: serde_json::Error| bad(format!("not {what}: {e}"));
        if v.get("budget").is_some() && v.get("summaries").is_some() {
            let g: GaCampaign = serde_json::from_value(v).map_err(|e| not("a GA campaign JSON", e))?;
            if let Some(i) = &g.interrupted {
                return Err(bad(format!(
                    "the GA campaign was interrupted by {}; run it again in full",
                    i.what_ran(g.cases.len(), "GA+APF cases")
                )));
            }
            let rows = g
                .cases
                .iter()
                .map(|c| Row {
                    model: c.model.clone(),
                    scenario: c.scenario,
                    case: c.case,
                    success: c.success,
                    driver: c.driver_collision,
                    replay: String::new(),
                    settings: c.settings.clone(),
                })
                .collect();
            return Ok(Baseline {
                kind: BaselineKind::Ga,
                source: path.to_path_buf(),
                budget: Some(g.budget),
                rows,
                files: g.files,
            });
        }
        let kind = match v.get("controller").and_then(Value::as_str) {
            Some("hj") => BaselineKind::Hj,
            Some("mpc") => BaselineKind::EgoAlone,
            Some(o) => {
                return Err(bad(format!(
                    "field `controller` is {o:?}; expected the JSON of `ecam campaign --controller hj`, `--controller ga` or `--no-cooperative`"
                )))
            }
            None => {
                return Err(bad(
                    "neither an HJ campaign (field `controller` = \"hj\"), a GA campaign (fields `budget`, `summaries`) nor an APF+MPC one".into(),
                ))
            }
        };
        let c: CampaignJson = serde_json::from_value(v).map_err(|e| not("a campaign JSON", e))?;
        c.check_complete("--baseline", path)?;
        if kind == BaselineKind::EgoAlone {
            let why = if c.is_cooperative() {
                Some("its runs are cooperative")
            } else if c.files.is_empty() {
                Some("it is of the paper's scenarios")
            } else if !c.cases.iter().all(|r| r.replay.ends_with(NO_COOPERATIVE)) {
                Some("its files name no `cooperative` vehicles, or it was not run with --no-cooperative")
            } else {
                None
            };
            if let Some(why) = why {
                return Err(bad(format!(
                    "{why}: an APF+MPC campaign is a baseline only as the ego alone beside a cooperative study (`ecam campaign --file … {NO_COOPERATIVE} --json …`)"
                )));
            }
        }
        // an HJ campaign may hold both protection modes; the HJ controller ignores the mode, so
        // the "on" rows are the run (and APF+MPC is compared with protection on)
        let rows = c
            .cases
            .iter()
            .filter(|r| r.protection == "on")
            .map(|r| Row {
                model: r.model.clone(),
                scenario: r.scenario,
                case: r.case,
                success: r.success,
                driver: r.driver_collision,
                replay: r.replay.clone(),
                settings: replay_settings(&r.replay).to_string(),
            })
            .collect();
        Ok(Baseline {
            kind,
            source: path.to_path_buf(),
            budget: None,
            rows,
            files: c.files,
        })
    }

    /// Check that the baseline is of the scenario `files` (empty: the paper's) and covers
    /// exactly `want` (the campaign's runs with protection on) for each model it has runs of
    /// (the ego alone: for every model, each run replayed as the campaign's with
    /// `--no-cooperative`, so with the same settings).
    pub fn check(&self, files: &[PathBuf], want: &CaseKeys) -> Result<(), StudyError> {
        let refuse = |why: String| Err(StudyError::path("--baseline", &self.source, why));
        if !same_files(&self.files, files) {
            return refuse(format!(
                "it ran {}, the campaign {}; run both on the same scenarios",
                scenarios_named(&self.files),
                scenarios_named(files)
            ));
        }
        let alone = self.kind == BaselineKind::EgoAlone;
        for model in ["unicycle", "bicycle"] {
            let have: BTreeSet<CaseKey> = self
                .rows
                .iter()
                .filter(|r| r.model == model)
                .map(|r| (r.model.clone(), r.scenario, r.case))
                .collect();
            let want: BTreeSet<CaseKey> = want.keys().filter(|k| k.0 == model).cloned().collect();
            if have == want || (!alone && (have.is_empty() || want.is_empty())) {
                continue;
            }
            return refuse(format!(
                "its {model} cases (protection on) are not the campaign's ({} of the campaign's cases missing, {} others); run both on the same scenarios",
                want.difference(&have).count(),
                have.difference(&want).count()
            ));
        }
        for r in &self.rows {
            let Some(ours) = want.get(&(r.model.clone(), r.scenario, r.case)) else {
                continue;
            };
            if r.settings != replay_settings(ours) {
                return refuse(format!(
                    "its {} scenario {} case {} ran with {}, the campaign's with {}: run both with the same settings",
                    r.model,
                    r.scenario,
                    r.case,
                    settings_named(&r.settings),
                    settings_named(replay_settings(ours))
                ));
            }
        }
        if alone {
            if want.values().any(|ours| ours.ends_with(NO_COOPERATIVE)) {
                return refuse(format!(
                    "the ego alone is a baseline of the cooperative runs; this campaign runs the ego alone as well ({NO_COOPERATIVE})"
                ));
            }
            for r in &self.rows {
                let ours = &want[&(r.model.clone(), r.scenario, r.case)];
                if r.replay != format!("{ours} {NO_COOPERATIVE}") {
                    return refuse(format!(
                        "its {} scenario {} case {} is `{}`, the campaign's `{ours}`: run both with the same settings, the baseline with {NO_COOPERATIVE}",
                        r.model, r.scenario, r.case, r.replay
                    ));
                }
            }
        }
        Ok(())
    }

    /// (successes, driver collisions, cases) for one model and scenario (or all).
    pub fn counts(&self, model: &str, scenario: Option<u32>) -> (usize, usize, usize) {
        let mut s = (0, 0, 0);
        for r in self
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
}

/// The runs with protection on of a plan, as baselines are checked against them.
pub fn plan_keys(plan: &Plan) -> Result<CaseKeys, StudyError> {
    Ok(plan
        .jobs()?
        .iter()
        .filter(|j| j.case.file.protection == ecam_core::scenario::Protection::On)
        .map(|j| {
            (
                (j.case.file.model.to_string(), j.scenario, j.case.grid_index.unwrap_or(0)),
                j.replay(),
            )
        })
        .collect())
}

/// The runs with protection on of a campaign.
pub fn campaign_keys(c: &CampaignJson) -> CaseKeys {
    c.cases
        .iter()
        .filter(|r| r.protection == "on")
        .map(|r| ((r.model.clone(), r.scenario, r.case), r.replay.clone()))
        .collect()
}

/// "48.44 % / 9.38 % (31, 6 of 64)": success and driver-position collision rates with counts.
pub fn cell(s: usize, d: usize, n: usize) -> String {
    if n == 0 {
        return "—".into();
    }
    let p = |k: usize| 100.0 * k as f64 / n as f64;
    format!("{:.2} % / {:.2} % ({s}, {d} of {n})", p(s), p(d))
}

/// One line per baseline and model for the terminal.
pub fn summary_lines(baselines: &[Baseline]) -> Vec<String> {
    let mut out = vec![];
    for b in baselines {
        for model in ["unicycle", "bicycle"] {
            let (a, d, n) = b.counts(model, None);
            if n > 0 {
                out.push(format!(
                    "{} ({model}, {}): success / driver-position collisions {}",
                    b.kind.label(),
                    b.source.display(),
                    cell(a, d, n)
                ));
            }
        }
    }
    out
}
