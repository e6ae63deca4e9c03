//! Per-state comparison: states along ecam's closed-loop trajectories, solved by both.

use super::peer::Peer;
use super::setup::{pick_cases, PeersArgs, PEER_SCENARIOS};
use anyhow::Result;
use ecam_core::model::ModelKind;
use ecam_core::mpc::{Controller, SolveStatus, StepOutput};
use ecam_core::scene::Obstacle;
use ecam_core::sim::{Decision, Policy, PolicyError};
use ecam_study::stats::{percentile, sorted};
use serde::Serialize;

/// A policy wrapper recording the controller before some steps.
pub(super) struct Recorder {
    ctrl: Controller,
    every: usize,
    step: usize,
    snaps: Vec<(f64, Controller, Vec<f64>, Vec<Obstacle>)>,
}

impl Policy for Recorder {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        if self.step % self.every == 0 {
            let t = self.step as f64 * self.ctrl.settings().dt;
            self.snaps.push((t, self.ctrl.clone(), egos[0].clone(), obstacles.to_vec()));
        }
        self.step += 1;
        self.ctrl.decide(egos, obstacles)
    }
}

#[derive(Clone, Debug, Serialize)]
pub(super) struct StateRecord {
    pub(super) model: String,
    pub(super) scenario: u32,
    pub(super) case: usize,
    pub(super) t: f64,
    pub(super) ecam_time: f64,
    pub(super) ecam_status: SolveStatus,
    pub(super) ecam_iterations: usize,
    pub(super) ecam_cost: f64,
    pub(super) ipopt_time: f64,
    pub(super) ipopt_status: String,
    pub(super) ipopt_iterations: i64,
    pub(super) ipopt_objective: f64,
    /// IPOPT's plan scored by ecam's merit.
    pub(super) ipopt_cost: f64,
    pub(super) warm_cost: f64,
    /// (ecam − IPOPT)/|IPOPT| of the merit.
    pub(super) rel_gap: f64,
    /// Diagnosis: ecam's step from the same memory with 200 SQP iterations allowed instead
    /// of `max_iter` (is a gap the iteration budget or another local minimum?).
    pub(super) ecam_long_cost: f64,
    pub(super) ecam_long_iterations: usize,
    pub(super) ratio: f64,
}

/// The median of `v` (NaN when empty).
pub(super) fn median(v: &[f64]) -> f64 {
    quantile(v, 0.5)
}

/// The `q`-quantile of `v` (NaN when empty).
fn quantile(v: &[f64], q: f64) -> f64 {
    percentile(&sorted(v.to_vec()), q).unwrap_or(f64::NAN)
}

/// Time ecam's step `reps` times from the same controller state; the median time and the
/// first solve's output.
fn ecam_solve(snap: &Controller, x0: &[f64], obs: &[Obstacle], reps: usize) -> Result<(StepOutput, Controller, f64)> {
    let mut times = vec![];
    let mut first = None;
    for _ in 0..reps.max(1) {
        let mut c = snap.clone();
        let out = c.step(x0, obs)?;
        times.push(out.solve.solve_time);
        if first.is_none() {
            first = Some((out, c));
        }
    }
    let (out, c) = first.expect("at least one rep");
    Ok((out, c, median(&times)))
}

pub(super) fn per_state(a: &PeersArgs, peer: &mut Peer, model: ModelKind, records: &mut Vec<StateRecord>) -> Result<()> {
    // enough cases that ~`a.cases` states come out at a stride of 2 steps (0.1 s)
    let n_cases = (a.cases / 5).max(PEER_SCENARIOS.len());
    let cases = pick_cases(&a.networks, model, n_cases)?;
    let mut states = vec![];
    for (id, idx, case) in &cases {
        let mut rec = Recorder {
            ctrl: case.controller()?,
            every: 2,
            step: 0,
            snaps: vec![],
        };
        case.run_policy(&mut rec)?;
        for s in rec.snaps {
            states.push((*id, *idx, s));
        }
    }
    // thin to the requested count, evenly
    let take = a.cases.min(states.len());
    let chosen: Vec<usize> = (0..take).map(|i| i * states.len() / take.max(1)).collect();
    for (done, &i) in chosen.iter().enumerate() {
        let (id, idx, (t, snap, x0, obs)) = &states[i];
        let warm = snap.initial_plan(x0, obs)?;
        let (out, after, ecam_time) = ecam_solve(snap, x0, obs, a.reps)?;
        let mut judge = snap.clone();
        let ecam_cost = judge.evaluate_plan(x0, obs, after.plan())?.merit;
        let warm_cost = judge.evaluate_plan(x0, obs, &warm)?.merit;
        let ip = peer.solve(snap, x0, obs, &warm)?;
        let ipopt_cost = if ip.plan.iter().all(|u| u[0].is_finite() && u[1].is_finite()) {
            judge.evaluate_plan(x0, obs, &ip.plan)?.merit
        } else {
            f64::INFINITY
        };
        let rel_gap = (ecam_cost - ipopt_cost) / ipopt_cost.abs().max(1e-12);
        let (ecam_long_cost, ecam_long_iterations) = {
            let mut st = snap.settings().clone();
            st.max_iter = 200;
            let mut c = Controller::new(snap.model().clone(), st, snap.scene().body.clone(), snap.road().clone())?;
            c.restore_memory(&snap.memory())?;
            let o = c.step(x0, obs)?;
            (judge.evaluate_plan(x0, obs, c.plan())?.merit, o.solve.iterations)
        };
        let r = StateRecord {
            model: model.to_string(),
            scenario: *id,
            case: *idx,
            t: *t,
            ecam_time,
            ecam_status: out.solve.status,
            ecam_iterations: out.solve.iterations,
            ecam_cost,
            ipopt_time: ip.solve_time,
            ipopt_status: ip.status.clone(),
            ipopt_iterations: ip.iterations,
            ipopt_objective: ip.objective,
            ipopt_cost,
            warm_cost,
            rel_gap,
            ecam_long_cost,
            ecam_long_iterations,
            ratio: ip.solve_time / ecam_time,
        };
        eprintln!(
            "  {model} {}/{take}: scenario {id} case {idx}: ecam {:.2} ms cost {:.6e} | IPOPT {:.1} ms ({} it, {}) cost {:.6e} | gap {:+.2e}",
            done + 1,
            ecam_time * 1e3,
            ecam_cost,
            ip.solve_time * 1e3,
            ip.iterations,
            ip.status,
            ipopt_cost,
            rel_gap
        );
        records.push(r);
    }
    Ok(())
}

#[derive(Clone, Debug, Serialize)]
pub(super) struct ModelSummary {
    pub(super) model: String,
    pub(super) states: usize,
    pub(super) ecam_median_ms: f64,
    pub(super) ecam_p99_ms: f64,
    pub(super) ipopt_median_ms: f64,
    pub(super) ipopt_p99_ms: f64,
    pub(super) ratio_median: f64,
    pub(super) ratio_min: f64,
    pub(super) within_1pct: f64,
    pub(super) worst_gap: f64,
    pub(super) ipopt_not_converged: usize,
}

pub(super) fn summarise(model: &str, recs: &[&StateRecord]) -> ModelSummary {
    let et: Vec<f64> = recs.iter().map(|r| r.ecam_time * 1e3).collect();
    let it: Vec<f64> = recs.iter().map(|r| r.ipopt_time * 1e3).collect();
    let ratio: Vec<f64> = recs.iter().map(|r| r.ratio).collect();
    let within = recs.iter().filter(|r| r.rel_gap <= 0.01).count();
    let worst = recs.iter().map(|r| r.rel_gap).fold(f64::NEG_INFINITY, f64::max);
    ModelSummary {
        model: model.to_string(),
        states: recs.len(),
        ecam_median_ms: median(&et),
        ecam_p99_ms: quantile(&et, 0.99),
        ipopt_median_ms: median(&it),
        ipopt_p99_ms: quantile(&it, 0.99),
        ratio_median: median(&ratio),
        ratio_min: ratio.iter().cloned().fold(f64::INFINITY, f64::min),
        within_1pct: 100.0 * within as f64 / recs.len().max(1) as f64,
        worst_gap: worst,
        ipopt_not_converged: recs.iter().filter(|r| r.ipopt_status != "Solve_Succeeded").count(),
    }
}
