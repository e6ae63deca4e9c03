//! `ecam bench peers`: ecam's MPC against the same optimal control problem written in
//! CasADi and solved by IPOPT (`tools/peers/casadi_mpc.py`, driven as a subprocess of
//! `<repo>/.venv/bin/python` exchanging one JSON object per line).
//!
//! Three parts:
//! 1. per-state: states drawn along ecam's closed-loop trajectories of campaign cases (the
//!    scenarios on straight roads, both models); at each, ecam's step (from the controller's
//!    memory as it ran) and IPOPT (warm started from the plan ecam's SQP starts from,
//!    [`Controller::initial_plan`]) solve the same problem; both plans are scored by ecam's
//!    merit ([`Controller::evaluate_plan`]).
//! 2. closed loop: the same cases driven by ecam's MPC and by the IPOPT MPC.
//! 3. scaling: solve time against the horizon N and the number of obstacles.
//!
//! IPOPT's time is the wall time of the solver call measured inside Python (the graph is
//! built once per problem structure and not counted); ecam's is [`StepOutput::solve_time`].

mod closed_loop;
mod peer;
mod per_state;
mod scaling;
mod setup;

pub use setup::BenchCmd;

use crate::terminal::say;
use anyhow::Result;
use closed_loop::{closed_loop, LoopRecord};
use ecam_core::model::ModelKind;
use ecam_study::output::{check_file, write_json};
use peer::Peer;
use per_state::{per_state, summarise, ModelSummary, StateRecord};
use scaling::{scaling, scaling_plot, scaling_table, ScalePoint};
use serde_json::json;
use setup::PeersArgs;

pub fn run(cmd: BenchCmd) -> Result<()> {
    match cmd {
        BenchCmd::Peers(a) => run_peers(&a),
    }
}

fn run_peers(a: &PeersArgs) -> Result<()> {
    // the outputs are checked before anything runs
    ecam_study::plot::check_extension("--plot", &a.plot)?;
    let inputs = [a.script.clone()];
    check_file("--plot", &a.plot, &inputs)?;
    if let Some(j) = &a.json {
        check_file("--json", j, &inputs)?;
    }
    let mut records = vec![];
    let mut loops = vec![];
    let mut scale = vec![];
    if a.ecam_only {
        eprintln!("scaling (ecam only):");
        scaling(a, None, &mut scale)?;
        scaling_table(&scale);
        scaling_plot(&a.plot, &scale)?;
        say!("wrote {}", a.plot.display());
        return write_all(a, &records, &[], &loops, &scale);
    }
    let mut peer = Peer::spawn(&a.python, &a.script)?;
    peer.jit = a.jit;
    peer.time_limit = a.ipopt_time_limit;
    for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
        if a.cases > 0 {
            eprintln!("per-state comparison, {model}:");
            per_state(a, &mut peer, model, &mut records)?;
        }
    }
    let mut summaries = vec![];
    for model in ["unicycle", "bicycle"] {
        let recs: Vec<&StateRecord> = records.iter().filter(|r| r.model == model).collect();
        if !recs.is_empty() {
            summaries.push(summarise(model, &recs));
        }
    }
    if !summaries.is_empty() {
        say!("| model | states | ecam median / p99 [ms] | IPOPT median / p99 [ms] | IPOPT/ecam (median of per-state ratios; min) | ecam cost within 1 % of IPOPT or better | worst relative gap | IPOPT not Solve_Succeeded |");
        say!("|---|---|---|---|---|---|---|---|");
        for s in &summaries {
            say!(
                "| {} | {} | {:.3} / {:.3} | {:.1} / {:.1} | {:.0}× ({:.0}×) | {:.1} % | {:+.2e} | {} |",
                s.model,
                s.states,
                s.ecam_median_ms,
                s.ecam_p99_ms,
                s.ipopt_median_ms,
                s.ipopt_p99_ms,
                s.ratio_median,
                s.ratio_min,
                s.within_1pct,
                s.worst_gap,
                s.ipopt_not_converged
            );
        }
    }
    if a.closed_loop > 0 {
        for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
            eprintln!("closed loop, {model}:");
            closed_loop(a, &mut peer, model, &mut loops)?;
        }
        say!();
        say!("| model | cases | ecam MPC success | IPOPT MPC success | disagreements |");
        say!("|---|---|---|---|---|");
        for model in ["unicycle", "bicycle"] {
            let l: Vec<&LoopRecord> = loops.iter().filter(|r| r.model == model).collect();
            let se = l.iter().filter(|r| r.ecam_success).count();
            let si = l.iter().filter(|r| r.ipopt_success).count();
            let dis: Vec<String> = l
                .iter()
                .filter(|r| r.ecam_success != r.ipopt_success)
                .map(|r| format!("scenario {} case {}", r.scenario, r.case))
                .collect();
            say!(
                "| {model} | {} | {se}/{} | {si}/{} | {} |",
                l.len(),
                l.len(),
                l.len(),
                if dis.is_empty() { "none".into() } else { dis.join(", ") }
            );
        }
    }
    if a.scaling {
        eprintln!("scaling:");
        peer.time_limit = a.scaling_time_limit;
        scaling(a, Some(&mut peer), &mut scale)?;
        scaling_table(&scale);
        scaling_plot(&a.plot, &scale)?;
        say!("wrote {}", a.plot.display());
    }
    write_all(a, &records, &summaries, &loops, &scale)
}

fn write_all(a: &PeersArgs, records: &[StateRecord], summaries: &[ModelSummary], loops: &[LoopRecord], scale: &[ScalePoint]) -> Result<()> {
    if let Some(j) = &a.json {
        write_json(
            j,
            &json!({"states": records, "summaries": summaries, "closed_loop": loops, "scaling": scale}),
        )?;
        say!("wrote {}", j.display());
    }
    Ok(())
}
