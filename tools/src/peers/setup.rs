//! The benchmark's flags and the cases it draws its states from.

use anyhow::Result;
use ecam_core::model::ModelKind;
use ecam_core::scenario::{self, Case};
use std::path::{Path, PathBuf};

/// Scenarios on roads of infinite lines (the road structures the CasADi peer implements).
pub(super) const PEER_SCENARIOS: [u32; 4] = [1, 3, 4, 8];

/// Benchmarks.
#[derive(clap::Subcommand, Debug)]
pub enum BenchCmd {
    /// ecam against the same MPC problem in CasADi/IPOPT (tools/peers/casadi_mpc.py): per-state
    /// solve times and costs, closed-loop success, and (with --scaling) time vs N and obstacles.
    Peers(PeersArgs),
}

#[derive(clap::Args, Debug)]
pub struct PeersArgs {
    /// States per model drawn along the closed-loop trajectories of campaign cases.
    #[arg(long, default_value_t = 40)]
    pub cases: usize,
    /// Campaign cases per model run closed-loop with both controllers (0 = skip).
    #[arg(long, default_value_t = 4)]
    pub closed_loop: usize,
    /// Also measure solve time vs horizon N (10, 20, 40, 80, and 160 for ecam alone) and vs
    /// obstacles (1, 2, 4, 8), for ecam with both QP backends and for IPOPT.
    #[arg(long)]
    pub scaling: bool,
    /// Plot of the scaling study (.svg; docs/peers-scaling.svg is the one the docs show).
    #[arg(long, value_name = "OUT.svg", default_value = "out/peers-scaling.svg")]
    pub plot: PathBuf,
    /// Write every measurement as JSON.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    /// The networks folder (scenario files).
    #[arg(long, default_value = "networks")]
    pub networks: PathBuf,
    /// Python interpreter with casadi (default: .venv/bin/python of the working directory).
    #[arg(long, default_value = ".venv/bin/python")]
    pub python: PathBuf,
    /// The CasADi peer script.
    #[arg(long, default_value = "tools/peers/casadi_mpc.py")]
    pub script: PathBuf,
    /// JIT-compile CasADi's functions with the system C compiler (slow to build).
    #[arg(long)]
    pub jit: bool,
    /// Repetitions of each ecam solve (the median time is kept; IPOPT solves once).
    #[arg(long, default_value_t = 3)]
    pub reps: usize,
    /// IPOPT's wall-time limit per solve (s; its `max_wall_time`) in the per-state and
    /// closed-loop parts; IPOPT also stops after 200 iterations.
    #[arg(long, default_value_t = 10.0)]
    pub ipopt_time_limit: f64,
    /// The same limit in the scaling study (large problems need longer to converge).
    #[arg(long, default_value_t = 120.0)]
    pub scaling_time_limit: f64,
    /// Only ecam's side of the scaling study (both QP backends, no Python peer): implies
    /// --scaling, --cases 0 and --closed-loop 0.
    #[arg(long)]
    pub ecam_only: bool,
}

fn scenario_cases(networks: &Path, id: u32) -> Result<Vec<Case>> {
    Ok(scenario::load(&ecam_study::plan::scenario_path(networks, id)?)?)
}

/// `⌈k/4⌉` cases from each of the 4 peer scenarios, spread evenly over its grid, for `model`.
pub(super) fn pick_cases(networks: &Path, model: ModelKind, k: usize) -> Result<Vec<(u32, usize, Case)>> {
    let mut out = vec![];
    let per = k.div_ceil(PEER_SCENARIOS.len()).max(1);
    for (si, &id) in PEER_SCENARIOS.iter().enumerate() {
        let cases = scenario_cases(networks, id)?;
        for j in 0..per {
            // stride through the grid, offset per scenario so that different grid corners appear
            let idx = ((2 * j + 1) * cases.len() / (2 * per) + si) % cases.len();
            out.push((id, idx, cases[idx].clone().with_model(model)));
        }
    }
    Ok(out)
}
