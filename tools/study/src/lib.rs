//! # ecam-study
//!
//! The paper's study as a library, so that the `ecam` CLI and other front ends (a Python
//! package) run it the same way and get the same results:
//!
//! * [`plan`]: what to run ([`Plan`]: scenarios, models, protection modes, controller, jobs)
//!   and the closed-loop runs it expands into ([`Job`]);
//! * [`policies`]: the controllers, loaded once per campaign (APF+MPC, HJ reachability);
//! * [`campaign`]: one run → one [`CaseRecord`] ([`campaign::run_case`]), any set of records →
//!   the campaign JSON ([`campaign::aggregate`]), and both in parallel ([`campaign::campaign`]);
//! * [`sample`], [`sampled`], [`monte_carlo`]: Monte Carlo cases drawn from the scenarios'
//!   `[sample]` ranges, a sampled plan's runs, and their rates with 95 % Wilson intervals
//!   beside the grid's;
//! * [`run_doc`]: the document of one closed-loop run (`ecam run --json`);
//! * [`bound`]: the offline upper bound (how many cases are avoidable at all);
//! * [`baseline`], [`ga`]: the baselines beside APF+MPC (HJ and GA+APF campaign JSONs, and the
//!   GA+APF runner);
//! * [`sweep`], [`cases`]: the charge sweep and the case studies I–IV;
//! * [`report`], [`plot`]: Markdown reports with charts and trajectory plots;
//! * [`output`]: output paths checked before a run, report directories written whole;
//! * [`paper`], [`stats`]: the paper's numbers, the percentile (the worker pool is `ecam-batch`).
//!
//! Imports go one way: report → campaign → policies → the controllers (`ecam-core`,
//! `ecam-hj`, `ecam-ga`).
//!
//! ```no_run
//! use ecam_study::{bound, campaign, report, Plan};
//! # fn main() -> Result<(), ecam_study::StudyError> {
//! let plan = Plan { scenarios: vec![1, 2], ..Plan::default() };
//! let mut c = campaign::campaign(&plan)?; // every run, in parallel
//! c.bound = bound::bound(&plan, &c.cases)?; // optional, seeded with the runs' inputs
//! report::write_report("out/r".as_ref(), &c, "my study", &[])?;
//! # Ok(())
//! # }
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod baseline;
pub mod bound;
pub mod campaign;
pub mod cases;
pub mod error;
pub mod ga;
pub mod monte_carlo;
pub mod output;
pub mod paper;
pub mod plan;
pub mod plot;
pub mod policies;
pub mod profile;
pub mod report;
pub mod run_doc;
pub mod sample;
pub mod sampled;
pub mod stats;
pub mod sweep;

pub use campaign::{aggregate, campaign, merge, run_case, CampaignJson, CaseRecord};
pub use error::StudyError;
pub use plan::{ControllerKind, Job, Plan, Sampling};
