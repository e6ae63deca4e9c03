//! The controllers a campaign runs on its cases, loaded once per campaign: APF+MPC, or the HJ
//! controller with its cached value functions. (GA+APF tunes a controller per case and has its
//! own runner, [`crate::ga`].)

use crate::error::StudyError;
use crate::plan::{case_pick, case_settings, ControllerKind, Job, Plan};
use ecam_core::scenario::Case;
use ecam_core::sim::{CoopRunResult, RunResult};
use ecam_hj::controller::HjController;
use ecam_hj::set::ValueSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A loaded controller, shared by every run of a campaign.
#[derive(Clone, Debug)]
pub enum Policies {
    /// APF+MPC, built per case from the case's settings.
    Mpc,
    /// HJ reachability with the value functions cached in `cache`.
    Hj { set: Arc<ValueSet>, cache: PathBuf },
}

impl Policies {
    /// The controller of the plan (reads the HJ cache with `--controller hj`).
    pub fn load(plan: &Plan) -> Result<Policies, StudyError> {
        match plan.controller {
            ControllerKind::Mpc => Ok(Policies::Mpc),
            ControllerKind::Hj => Policies::hj(&plan.hj_cache),
            ControllerKind::Ga => Err(StudyError::invalid(
                "--controller ga",
                "GA+APF tunes a controller per case: run it with ecam_study::ga::campaign",
            )),
        }
    }

    /// The HJ controller with the value functions cached in `cache`.
    pub fn hj(cache: &Path) -> Result<Policies, StudyError> {
        Ok(Policies::Hj {
            set: ValueSet::load(cache)?,
            cache: cache.to_path_buf(),
        })
    }

    /// The closed loop of one case.
    pub fn run(&self, case: &Case) -> Result<RunResult, StudyError> {
        match self {
            Policies::Mpc => case.run().map_err(|source| StudyError::Run {
                case: case.name.clone(),
                source,
            }),
            Policies::Hj { set, .. } => {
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
            Policies::Hj { .. } => Err(StudyError::invalid(
                format!("{} with `cooperative` vehicles and --controller hj", case.source.display()),
                "only APF+MPC controls several egos",
            )),
        }
    }

    /// The command that replays a run of this controller.
    pub fn replay(&self, job: &Job) -> String {
        match self {
            Policies::Mpc => job.replay(),
            Policies::Hj { cache, .. } => {
                let mut s = format!("ecam hj run {}", case_pick(&job.case, job.sample_seed));
                if cache.as_path() != Path::new(ecam_hj::set::DEFAULT_CACHE) {
                    s += &format!(" --cache {}", cache.display());
                }
                s + &case_settings(&job.case)
            }
        }
    }

    /// "mpc" or "hj".
    pub fn name(&self) -> ControllerKind {
        match self {
            Policies::Mpc => ControllerKind::Mpc,
            Policies::Hj { .. } => ControllerKind::Hj,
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
