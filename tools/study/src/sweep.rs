//! The charge sweep (paper Fig. SRDC): every case with protection on at each driver charge Q;
//! success and driver-position collision rate per charge.

use crate::campaign::{self, ScenarioSummary};
use crate::error::StudyError;
use crate::plan::{check_charge, Interruption, Plan};
use ecam_core::scenario::Protection;
use serde::{Deserialize, Serialize};

/// The campaign's totals at one charge.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepRow {
    pub q: f64,
    pub cases: usize,
    pub successes: usize,
    pub driver_collisions: usize,
    pub success_rate: f64,
    pub driver_collision_rate: f64,
    pub scenarios: Vec<ScenarioSummary>,
    /// The scenarios whose cases ran cooperatively (their `cooperative` vehicles as egos;
    /// absent: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cooperative: Vec<u32>,
}

/// The sweep JSON (`ecam sweep --json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepJson {
    pub model: String,
    pub sweep: Vec<SweepRow>,
    /// Set when a signal stopped the sweep: `sweep` has the charges whose campaign ended,
    /// `not_run` counts the others (the one under way included).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interruption>,
    /// The scenario files of a study of one's own (`--file`); absent for the paper's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<std::path::PathBuf>,
}

impl SweepJson {
    /// The sweep of `plan` (its first model) with these rows.
    pub fn of(plan: &Plan, sweep: Vec<SweepRow>, interrupted: Option<Interruption>) -> SweepJson {
        SweepJson {
            model: plan.models[0].to_string(),
            sweep,
            interrupted,
            files: plan.files.clone(),
        }
    }
}

/// Check the charges: at least one, each finite and >= 0.
pub fn check_charges(charges: &[f64]) -> Result<(), StudyError> {
    if charges.is_empty() {
        return Err(StudyError::invalid("--charges (empty)", "needs at least one charge"));
    }
    for (i, &q) in charges.iter().enumerate() {
        check_charge(q).map_err(|_| StudyError::invalid(format!("--charges {q}"), "need finite charges >= 0"))?;
        if charges[..i].contains(&q) {
            return Err(StudyError::invalid(format!("--charges {q}"), format!("{q} is listed twice")));
        }
    }
    Ok(())
}

/// The plan of the sweep at charge `q`: `plan`'s first model and scenarios, protection on.
pub fn plan_at(plan: &Plan, q: f64) -> Plan {
    Plan {
        models: plan.models.iter().take(1).copied().collect(),
        protections: vec![Protection::On],
        q_on: Some(q),
        ..plan.clone()
    }
}

/// The campaign at charge `q`; `None` when [`Plan::interrupt`] cut it short (the rates of
/// part of the cases are no row).
pub fn row(plan: &Plan, q: f64) -> Result<Option<SweepRow>, StudyError> {
    let out = campaign::campaign(&plan_at(plan, q))?;
    if out.interrupted.is_some() {
        return Ok(None);
    }
    row_of(q, out).map(Some)
}

/// The row of charge `q` from the campaign of [`plan_at`] (run here or elsewhere).
pub fn row_of(q: f64, out: campaign::CampaignJson) -> Result<SweepRow, StudyError> {
    let cooperative = campaign::cooperative_ids(&out.cases);
    let r = out
        .runs
        .into_iter()
        .next()
        .ok_or_else(|| StudyError::invalid("--model", "the sweep needs a model"))?;
    Ok(SweepRow {
        q,
        cases: r.counts.cases,
        successes: r.counts.successes,
        driver_collisions: r.counts.driver_collisions,
        success_rate: r.counts.success_rate,
        driver_collision_rate: r.counts.driver_collision_rate,
        scenarios: r.scenarios,
        cooperative,
    })
}
