//! The document of one closed-loop run (`ecam run --json`, `ecam.Result.to_json()`): the case,
//! how to replay it, its solve times and the run itself.

use crate::plan::replay_command;
use crate::stats::SolveTimes;
use ecam_core::model::VehicleModel;
use ecam_core::scenario::Case;
use ecam_core::sim::RunResult;
use serde::Serialize;

/// `ecam run --json`.
#[derive(Debug, Serialize)]
pub struct RunJson<'a> {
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
    run: &'a RunResult,
}

impl<'a> RunJson<'a> {
    /// The document of `run`, the closed loop of `case` (`sample_seed`: the case is of the Monte
    /// Carlo sample of that seed).
    pub fn of(case: &'a Case, run: &'a RunResult, sample_seed: Option<u64>) -> RunJson<'a> {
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
            replay: replay_command(case, sample_seed),
            solve_time: SolveTimes::of(run.solve_times()),
            solve_cpu_time: SolveTimes::of(run.cpu_times()),
            run,
        }
    }
}
