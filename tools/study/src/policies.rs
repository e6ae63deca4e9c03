//! The controllers a campaign runs on its cases, loaded once per campaign: APF+MPC, or the HJ
//! controller with its cached value functions. (GA+APF tunes a controller per case and has its
//! own runner, [`crate::ga`].)

use crate::error::StudyError;
use crate::plan::{ControllerKind, Job, Plan};
use ecam_core::scenario::Case;
use ecam_core::sim::{CoopRunResult, RunResult};
use ecam_hj::controller::HjController;
use ecam_hj::set::ValueSet;
use std::sync::Arc;

/// A loaded controller, shared by every run of a campaign.
#[derive(Clone, Debug)]
pub enum Policies {
    /// APF+MPC, built per case from the case's settings.
    Mpc,
    /// HJ reachability with the cached value functions.
    Hj(Arc<ValueSet>),
}

impl Policies {
    /// The controller of the plan (reads the HJ cache with `--controller hj`).
    pub fn load(plan: &Plan) -> Result<Policies, StudyError> {
        match plan.controller {
            ControllerKind::Mpc => Ok(Policies::Mpc),
            ControllerKind::Hj => Ok(Policies::Hj(ValueSet::load(&plan.hj_cache)?)),
            ControllerKind::Ga => Err(StudyError::invalid(
                "--controller ga",
                "GA+APF tunes a controller per case: run it with ecam_study::ga::campaign",
            )),
        }
    }

    /// The closed loop of one case.
    pub fn run(&self, case: &Case) -> Result<RunResult, StudyError> {
        match self {
            Policies::Mpc => case.run().map_err(|source| StudyError::Run {
                case: case.name.clone(),
                source,
            }),
            Policies::Hj(set) => {
                let hj = |source| StudyError::Hj {
                    case: case.name.clone(),
                    source,
                };
                let mut ctrl = HjController::for_case(case, set.clone()).map_err(hj)?;
                case.run_policy(&mut ctrl).map_err(|source| StudyError::Run {
                    case: case.name.clone(),
                    source,
                })
            }
        }
    }

    /// The cooperative closed loop of `case`: its ego and `cooperative` vehicles as the egos of
    /// one APF+MPC (the only controller of several egos).
    pub fn run_cooperative(&self, case: &Case) -> Result<CoopRunResult, StudyError> {
        match self {
            Policies::Mpc => run_cooperative(case),
            Policies::Hj(_) => Err(StudyError::invalid(
                format!("{} with `cooperative` vehicles and --controller hj", case.source.display()),
                "only APF+MPC controls several egos",
            )),
        }
    }

    /// The command that replays a run of this controller.
    pub fn replay(&self, job: &Job) -> String {
        match self {
            Policies::Mpc => job.replay(),
            Policies::Hj(_) => format!(
                "ecam campaign --controller hj --model unicycle --protection on --scenarios {}",
                job.scenario
            ),
        }
    }

    /// "mpc" or "hj".
    pub fn name(&self) -> ControllerKind {
        match self {
            Policies::Mpc => ControllerKind::Mpc,
            Policies::Hj(_) => ControllerKind::Hj,
        }
    }
}

/// The cooperative closed loop of `case` with APF+MPC ([`Case::run_cooperative`]).
pub fn run_cooperative(case: &Case) -> Result<CoopRunResult, StudyError> {
    case.run_cooperative().map_err(|source| StudyError::Run {
        case: case.name.clone(),
        source,
    })
}
