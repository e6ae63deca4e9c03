//! Closed loop: the IPOPT MPC as a policy, beside ecam's MPC on the same cases.

use super::peer::Peer;
use super::setup::{pick_cases, PeersArgs};
use anyhow::Result;
use ecam_core::model::{ModelKind, VehicleModel, NU};
use ecam_core::mpc::{Controller, SolveStatus};
use ecam_core::scene::Obstacle;
use ecam_core::sim::{Decision, Outcome, Policy, PolicyError, SolverReport};
use serde::Serialize;

/// The IPOPT MPC: warm started every step exactly as ecam's step starts its SQP (shift of the
/// previous plan, multi-start on the first step and on a newly predicted collision), with an
/// ecam controller used only to build that warm start and to score the plan.
struct IpoptPolicy<'a> {
    peer: &'a mut Peer,
    ctrl: Controller,
    plan: Vec<[f64; NU]>,
    has_plan: bool,
    collision_predicted: bool,
}

impl Policy for IpoptPolicy<'_> {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        let z: &[f64] = &egos[0];
        let mut m = self.ctrl.memory();
        m.plan.clone_from(&self.plan);
        m.has_plan = self.has_plan;
        m.collision_predicted = self.collision_predicted;
        m.hk_valid.fill(false);
        self.ctrl.restore_memory(&m)?;
        let warm = self.ctrl.initial_plan(z, obstacles)?;
        let sol = self
            .peer
            .solve(&self.ctrl, z, obstacles, &warm)
            .map_err(|e| PolicyError::from(format!("IPOPT peer: {e}")))?;
        let finite = sol.plan.iter().all(|u| u[0].is_finite() && u[1].is_finite());
        self.plan = if finite { sol.plan.clone() } else { warm };
        self.has_plan = true;
        let v = self.ctrl.evaluate_plan(z, obstacles, &self.plan)?;
        self.collision_predicted = v.max_penetration > 0.0;
        Ok(Decision {
            u: vec![self.plan[0]],
            solve_time: sol.solve_time,
            solver: Some(SolverReport {
                energy_next: 0.0,
                status: if sol.success {
                    SolveStatus::Converged
                } else {
                    SolveStatus::IterationLimit
                },
                iterations: sol.iterations.max(0) as usize,
                predicted_collision: self.collision_predicted,
                cpu_time: None,
            }),
            modes: vec![],
            contacts: vec![],
        })
    }
}

#[derive(Clone, Debug, Serialize)]
pub(super) struct LoopRecord {
    pub(super) model: String,
    pub(super) scenario: u32,
    pub(super) case: usize,
    pub(super) ecam_success: bool,
    pub(super) ipopt_success: bool,
    pub(super) ecam_outcome: String,
    pub(super) ipopt_outcome: String,
    pub(super) ecam_steps: usize,
    pub(super) ipopt_steps: usize,
    /// Largest |Δu| between the two runs' inputs over their common steps, per input.
    pub(super) max_input_diff: [f64; NU],
    pub(super) first_divergence_t: Option<f64>,
}

fn outcome_str(o: &Outcome) -> String {
    match o {
        Outcome::Success { t_end, .. } => format!("success at {t_end:.2} s"),
        Outcome::Collision { t, with, driver_zone, .. } => {
            format!(
                "collision with {with:?} at {t:.2} s{}",
                if *driver_zone { " (driver zone)" } else { "" }
            )
        }
        Outcome::Stopped { t } => format!("stopped at {t:.2} s"),
    }
}

pub(super) fn closed_loop(a: &PeersArgs, peer: &mut Peer, model: ModelKind, out: &mut Vec<LoopRecord>) -> Result<()> {
    let cases = pick_cases(&a.networks, model, a.closed_loop)?;
    for (id, idx, case) in cases {
        let re = case.run()?;
        let mut pol = IpoptPolicy {
            peer,
            ctrl: case.controller()?,
            plan: vec![[0.0; NU]; case.mpc_settings().horizon],
            has_plan: false,
            collision_predicted: false,
        };
        let ri = case.run_policy(&mut pol)?;
        let mut diff = [0.0f64; NU];
        let mut first = None;
        let (lo, hi) = case.model().input_bounds();
        for (s1, s2) in re.samples.iter().zip(&ri.samples) {
            for j in 0..NU {
                let d = (s1.u[j] - s2.u[j]).abs();
                diff[j] = diff[j].max(d);
                if first.is_none() && d > 0.05 * (hi[j] - lo[j]) {
                    first = Some(s1.t);
                }
            }
        }
        let r = LoopRecord {
            model: model.to_string(),
            scenario: id,
            case: idx,
            ecam_success: re.outcome.is_success(),
            ipopt_success: ri.outcome.is_success(),
            ecam_outcome: outcome_str(&re.outcome),
            ipopt_outcome: outcome_str(&ri.outcome),
            ecam_steps: re.samples.len(),
            ipopt_steps: ri.samples.len(),
            max_input_diff: diff,
            first_divergence_t: first,
        };
        eprintln!(
            "  closed loop {model} scenario {id} case {idx}: ecam {} | IPOPT {} | max |du| {:.3}/{:.3}",
            r.ecam_outcome, r.ipopt_outcome, diff[0], diff[1]
        );
        out.push(r);
    }
    Ok(())
}
