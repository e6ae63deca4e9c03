//! Many independent jobs from a command line, as `ecam campaign`, `ecam bound` and
//! `ecam sumo campaign` run them: a worker pool over a list of items ([`par_map`]), its
//! progress bar ([`progress_bar`]) and the [`Interrupt`] that asks it to start no new job
//! ([`par_map_until`]).
//!
//! It depends on no other ecam crate: the study (`ecam-study`) and the SUMO bridge
//! (`ecam-sumo`) share it without depending on each other, and the controller (`ecam-core`,
//! inside the FMU) carries none of it.

mod interrupt;
mod pool;

pub use indicatif::ProgressBar;
pub use interrupt::{signal_name, signal_number, Interrupt};
pub use pool::{check_jobs, cores, max_jobs, par_map, par_map_until, progress_bar, JobsError};
