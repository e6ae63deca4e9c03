//! The document of one closed-loop run (`ecam run --json`, `ecam.Result.to_json()`): the case,
//! how to replay it, its solve times and the run itself (of the ego alone, or of the K egos of
//! a cooperative case).

use crate::plan::replay_command;
use crate::stats::SolveTimes;
use ecam_core::model::VehicleModel;
use ecam_core::scenario::Case;
use ecam_core::sim::{CoopRunResult, RunResult};
use serde::Serialize;

/// `ecam run --json`: `R` is the run, [`RunResult`] or [`CoopRunResult`].
#[derive(Debug, Serialize)]
pub struct RunJson<'a, R> {
    case: &'a str,
    source: String,
    grid_index: Option<usize>,
    params: &'a [(String, f64)],
    model: String,
    protection: String,
    state_names: &'static [&'static str],
    input_names: &'static [&'static str],
    replay: String,
    /// Per-step solve times; absent when the run ended at t = 0 without a control step.
    #[serde(skip_serializing_if = "Option::is_none")]
    solve_time: Option<SolveTimes>,
    /// The same steps' thread CPU times.
    #[serde(skip_serializing_if = "Option::is_none")]
    solve_cpu_time: Option<SolveTimes>,
    #[serde(flatten)]
    run: &'a R,
}

impl<'a, R> RunJson<'a, R> {
    fn new(case: &'a Case, run: &'a R, replay: String, times: Vec<f64>, cpu: Vec<f64>) -> RunJson<'a, R> {
        let model = case.model();
        RunJson {
            case: &case.name,
            source: case.source.display().to_string(),
            grid_index: case.grid_index,
            params: &case.params,
            model: case.file.model.to_string(),
            protection: case.file.protection.to_string(),
            state_names: model.state_names(),
            input_names: model.input_names(),
            replay,
            solve_time: SolveTimes::of(times),
            solve_cpu_time: SolveTimes::of(cpu),
            run,
        }
    }
}

impl<'a> RunJson<'a, RunResult> {
    /// The document of `run`, the closed loop of `case`'s ego alone (`sample_seed`: the case is
    /// of the Monte Carlo sample of that seed).
    pub fn of(case: &'a Case, run: &'a RunResult, sample_seed: Option<u64>) -> Self {
        RunJson::new(
            case,
            run,
            replay_command(case, sample_seed, false),
            run.solve_times(),
            run.cpu_times(),
        )
    }
}

impl<'a> RunJson<'a, CoopRunResult> {
    /// The document of `run`, the cooperative closed loop of `case` (its ego and `cooperative`
    /// vehicles as the egos of one MPC).
    pub fn of_cooperative(case: &'a Case, run: &'a CoopRunResult, sample_seed: Option<u64>) -> Self {
        RunJson::new(
            case,
            run,
            replay_command(case, sample_seed, true),
            run.solve_times(),
            run.cpu_times(),
        )
    }
}
