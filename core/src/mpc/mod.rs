//! Nonlinear MPC with the potential energy as cost (paper section II.E):
//!
//! min Σ_{k=1..N} E(z_k)   s.t.  z_{k+1} = z_k + f(z_k, u_k)·T,  u_min ≤ u_k ≤ u_max,
//!
//! solved by sequential quadratic programming on the condensed (single-shooting) problem:
//! the inputs U = (u_0 … u_{N−1}) are the only variables, the states follow by rollout. Per
//! SQP iteration: rollout and Jacobians; exact stage gradients of the energy (forward-mode AD,
//! [`crate::Dual3`]) and stage Hessians (finite differences of those gradients, clipped to be
//! positive semidefinite: the potential is not convex); the gradient by an adjoint sweep; the
//! Gauss–Newton-type Hessian Σ S_kᵀ H_k S_k (dynamics curvature dropped) plus a
//! Levenberg–Marquardt term; a box-constrained QP for the step; an Armijo line search on the
//! merit (energy + ρ·collision penalty) that never moves a collision-free plan into collision.
//! Warm start: the previous plan shifted by one step.

pub mod boxqp;
mod clarabel_qp;
pub mod coop;
pub mod riccati;
pub mod settings;

pub use settings::{MpcSettings, MpcSettingsBuilder, QpBackend, SettingsError};

use crate::ad::Dual3;
use crate::geometry::Pose;
use crate::model::{AnyModel, VehicleModel, NU, NX_MAX};
use crate::scene::{EgoBody, Obstacle, Prediction, Road, Scene};
use boxqp::{BoxQp, BoxQpStatus};
use riccati::{BoxLq, BoxLqStatus};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The SQP stops when an accepted step changes the merit by less than this, relatively
/// (the plan is then converged to far better than the controller's resolution: a merit of
/// ~10³ changes by ~10⁻⁴).
const REL_TOL: f64 = 1e-7;

/// How a control step ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// The projected gradient (scaled inputs) fell below `tol`, or an accepted step changed the
    /// merit by less than 1e-7 relatively.
    Converged,
    /// `max_iter` SQP iterations were used; the plan is the best found (feasible inputs).
    IterationLimit,
    /// The wall-clock limit was hit; the plan is the best found so far.
    TimeLimit,
    /// No step decreased the merit (a local minimum at the QP model's resolution).
    Stalled,
    /// The solve failed numerically; the shifted previous plan was used.
    FallbackShifted,
    /// The solve failed numerically and no previous plan existed; full braking was used.
    FallbackBraking,
}

impl SolveStatus {
    /// Integer code (for the FMU and JSON): 0 converged, 1 iteration limit, 2 time limit,
    /// 3 stalled, 4 fallback shifted, 5 fallback braking.
    pub fn code(self) -> i32 {
        match self {
            SolveStatus::Converged => 0,
            SolveStatus::IterationLimit => 1,
            SolveStatus::TimeLimit => 2,
            SolveStatus::Stalled => 3,
            SolveStatus::FallbackShifted => 4,
            SolveStatus::FallbackBraking => 5,
        }
    }
    pub fn is_fallback(self) -> bool {
        matches!(self, SolveStatus::FallbackShifted | SolveStatus::FallbackBraking)
    }
}

/// Errors of the controller (bad inputs; never a numerical failure, which is a status).
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error("state has {got} components, the {model} model needs {want}")]
    StateLength { got: usize, want: usize, model: &'static str },
    #[error("state component {index} ({name}) is {value}: must be finite")]
    StateNotFinite { index: usize, name: &'static str, value: f64 },
    #[error("controller memory: {why}")]
    Memory { why: String },
    #[error("obstacle {index}: {field} = {value}: {why}")]
    Obstacle {
        index: usize,
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

/// The outcome of one control step.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StepOutput {
    /// First input of the plan, to apply now.
    pub u: [f64; NU],
    pub status: SolveStatus,
    /// SQP iterations.
    pub iterations: usize,
    /// QP-solver iterations summed over the SQP iterations (active-set iterations of the
    /// dense box-QP, interior-point iterations of the Riccati backend; 0 for Clarabel).
    #[serde(default)]
    pub qp_iterations: usize,
    /// Merit of the plan: Σ_k E(z_k) + ρ·penalty + regularisation.
    pub cost: f64,
    /// Σ_k E(z_k) of the plan (the paper's cost).
    pub energy: f64,
    /// Energy at the first predicted state E(z_1).
    pub energy_next: f64,
    /// Whether the returned plan still overlaps an obstacle or leaves the road somewhere on
    /// the horizon (an unavoidable collision as far as the optimiser could tell).
    pub predicted_collision: bool,
    /// Predicted next state z_1.
    pub next_state: Vec<f64>,
    /// Wall-clock solve time (s).
    pub solve_time: f64,
}

/// Everything a controller remembers between steps (warm start, curvature memory, damping):
/// what an FMU must save and restore for `fmi2GetFMUstate`/`fmi2SetFMUstate` and serialise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerMemory {
    pub plan: Vec<[f64; NU]>,
    pub has_plan: bool,
    pub collision_predicted: bool,
    pub mu: f64,
    pub hk: Vec<[f64; 9]>,
    pub hk_valid: Vec<bool>,
    pub pose_prev: Vec<[f64; 3]>,
    pub g_prev: Vec<[f64; 3]>,
    /// Mitigation mode (no collision-free plan found; the mitigation penalty weight in force).
    #[serde(default)]
    pub mitigating: bool,
}

/// Preallocated buffers of one controller.
#[derive(Clone, Debug)]
struct Workspace {
    z: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    /// merit gradient w.r.t. the pose of stage k (3 per stage, k = 0..=N)
    gz: Vec<[f64; 3]>,
    /// the same for the line search's full step
    gz_try: Vec<[f64; 3]>,
    /// whether `gz` already holds the gradients at the current plan (from the line search)
    grad_cached: bool,
    /// PSD stage Hessians w.r.t. the pose, row-major 3×3 (damped-BFGS updated between
    /// linearisations, seeded by finite differences)
    hk: Vec<[f64; 9]>,
    /// whether `hk[k]` holds a usable approximation
    hk_valid: Vec<bool>,
    /// pose and merit gradient of stage k at the previous linearisation (for BFGS)
    pose_prev: Vec<[f64; 3]>,
    g_prev: Vec<[f64; 3]>,
    grad: Vec<f64>,
    h: Vec<f64>,
    sens: Vec<f64>,
    sens_next: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    d: Vec<f64>,
    u_try: Vec<[f64; NU]>,
    z_try: Vec<f64>,
    u_best: Vec<[f64; NU]>,
    pred: Prediction,
    qp: BoxQp,
    lq: BoxLq,
    /// QP iterations of the current step
    qp_iters: usize,
    mu: f64,
}

/// The merit of a plan, as [`Controller::evaluate_plan`] computes it.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PlanMerit {
    /// Σ_k E(z_k) + ρ·penalty + input regularisation (the quantity the SQP minimises).
    pub merit: f64,
    /// Σ_k E(z_k) alone.
    pub energy: f64,
    /// Largest penetration into an obstacle or off the road over the horizon (m; ≤ 0 when clear).
    pub max_penetration: f64,
}

/// Merit and collision summary of a plan.
#[derive(Clone, Copy, Debug)]
struct PlanValue {
    merit: f64,
    energy: f64,
    energy1: f64,
    max_pen: f64,
    /// first stage with a predicted collision (N + 1 when none)
    first_hit: usize,
}

/// The APF+MPC controller of one ego vehicle.
#[derive(Debug, Clone)]
pub struct Controller {
    model: AnyModel,
    settings: MpcSettings,
    scene: Scene,
    /// The full road; `scene.road` is its window around the ego for the current step.
    road_full: Road,
    ws: Workspace,
    plan: Vec<[f64; NU]>,
    has_plan: bool,
    /// whether the last step's plan predicted a collision
    collision_predicted: bool,
    /// mitigation mode: no collision-free plan found, the penalty weight is the mitigation one
    mitigating: bool,
    /// the collision-penalty weight in force
    rho: f64,
    scale: [f64; NU],
    /// the QP backend that runs (`settings.qp` resolved)
    qp: QpBackend,
    center: [f64; NU],
}

impl Controller {
    /// A controller for `model` with `settings`, ego `body` and `road`.
    pub fn new(model: AnyModel, settings: MpcSettings, body: EgoBody, road: Road) -> Result<Self, MpcError> {
        settings.validate()?;
        let n = settings.horizon;
        let nx = model.nx();
        let nv = n * NU;
        let (lo, hi) = model.input_bounds();
        let scale = [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])];
        let rho0 = settings.penalty_weight;
        let center = [0.5 * (hi[0] + lo[0]), 0.5 * (hi[1] + lo[1])];
        // the dense backends need the condensed Hessian's buffers, the Riccati one its stages
        let qp = settings.qp.resolve(nv);
        let dense = qp != QpBackend::Riccati;
        let scene = Scene {
            body,
            charges: settings.charges.clone(),
            road: road.clone(),
        };
        let ws = Workspace {
            z: vec![0.0; (n + 1) * nx],
            a: vec![0.0; n * nx * nx],
            b: vec![0.0; n * nx * NU],
            gz: vec![[0.0; 3]; n + 1],
            gz_try: vec![[0.0; 3]; n + 1],
            grad_cached: false,
            hk: vec![[0.0; 9]; n + 1],
            hk_valid: vec![false; n + 1],
            pose_prev: vec![[0.0; 3]; n + 1],
            g_prev: vec![[0.0; 3]; n + 1],
            grad: vec![0.0; nv],
            h: vec![0.0; if dense { nv * nv } else { 0 }],
            sens: vec![0.0; if dense { nx * nv } else { 0 }],
            sens_next: vec![0.0; if dense { nx * nv } else { 0 }],
            lo: vec![0.0; nv],
            hi: vec![0.0; nv],
            d: vec![0.0; nv],
            u_try: vec![[0.0; NU]; n],
            z_try: vec![0.0; (n + 1) * nx],
            u_best: vec![[0.0; NU]; n],
            pred: Prediction::default(),
            qp: BoxQp::new(if dense { nv } else { 0 }),
            lq: if !dense { BoxLq::new(n, nx, NU) } else { BoxLq::default() },
            qp_iters: 0,
            mu: 1e-6,
        };
        Ok(Controller {
            model,
            settings,
            scene,
            road_full: road,
            ws,
            plan: vec![[0.0; NU]; n],
            has_plan: false,
            collision_predicted: false,
            mitigating: false,
            rho: rho0,
            scale,
            qp,
            center,
        })
    }

    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }
    pub fn model(&self) -> &AnyModel {
        &self.model
    }
    /// The scene of the last step (its road is the window of the full road around the ego).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The full road.
    pub fn road(&self) -> &Road {
        &self.road_full
    }
    /// The current plan (inputs u_0 … u_{N−1}).
    pub fn plan(&self) -> &[[f64; NU]] {
        &self.plan
    }
    /// Whether a previous plan exists (warm start).
    pub fn has_plan(&self) -> bool {
        self.has_plan
    }
    /// Replace the plan (used to restore a saved controller state).
    pub fn set_plan(&mut self, plan: &[[f64; NU]], has_plan: bool) {
        let n = self.plan.len().min(plan.len());
        self.plan[..n].copy_from_slice(&plan[..n]);
        self.has_plan = has_plan;
        // the curvature memory belongs to the old plan
        self.ws.hk_valid.fill(false);
    }
    /// Levenberg–Marquardt damping carried between steps (part of the controller's memory).
    pub fn damping(&self) -> f64 {
        self.ws.mu
    }
    pub fn set_damping(&mut self, mu: f64) {
        if mu.is_finite() && mu > 0.0 {
            self.ws.mu = mu;
        }
    }
    /// A copy of the controller's memory between steps.
    pub fn memory(&self) -> ControllerMemory {
        ControllerMemory {
            plan: self.plan.clone(),
            has_plan: self.has_plan,
            collision_predicted: self.collision_predicted,
            mu: self.ws.mu,
            hk: self.ws.hk.clone(),
            hk_valid: self.ws.hk_valid.clone(),
            pose_prev: self.ws.pose_prev.clone(),
            g_prev: self.ws.g_prev.clone(),
            mitigating: self.mitigating,
        }
    }

    /// Restore a memory taken from a controller with the same horizon.
    pub fn restore_memory(&mut self, m: &ControllerMemory) -> Result<(), MpcError> {
        let n = self.settings.horizon;
        if m.plan.len() != n || m.hk.len() != n + 1 || m.hk_valid.len() != n + 1 || m.pose_prev.len() != n + 1 || m.g_prev.len() != n + 1 {
            return Err(MpcError::Memory {
                why: format!("memory for horizon {} does not fit a controller with horizon {n}", m.plan.len()),
            });
        }
        if !(m.mu.is_finite() && m.mu > 0.0) {
            return Err(MpcError::Memory {
                why: format!("damping {} must be positive", m.mu),
            });
        }
        self.plan.copy_from_slice(&m.plan);
        self.has_plan = m.has_plan;
        self.collision_predicted = m.collision_predicted;
        self.ws.mu = m.mu;
        self.ws.hk.copy_from_slice(&m.hk);
        self.ws.hk_valid.copy_from_slice(&m.hk_valid);
        self.ws.pose_prev.copy_from_slice(&m.pose_prev);
        self.ws.g_prev.copy_from_slice(&m.g_prev);
        self.mitigating = m.mitigating;
        self.rho = if m.mitigating {
            self.settings.mitigation_weight
        } else {
            self.settings.penalty_weight
        };
        Ok(())
    }

    /// Forget the plan (the next step starts cold).
    pub fn reset(&mut self) {
        self.has_plan = false;
        self.collision_predicted = false;
        self.mitigating = false;
        self.rho = self.settings.penalty_weight;
        self.ws.mu = 1e-6;
        self.ws.hk_valid.fill(false);
    }

    /// Predicted states z_0 … z_N of the current plan from `x0` (row-major, `nx` each).
    pub fn predicted_states(&self, x0: &[f64]) -> Vec<Vec<f64>> {
        let nx = self.model.nx();
        let mut z = vec![x0.to_vec()];
        let mut cur = x0.to_vec();
        let mut next = vec![0.0; nx];
        for u in &self.plan {
            self.model.euler_step(&cur, u, self.settings.dt, &mut next);
            cur.copy_from_slice(&next);
            z.push(cur.clone());
        }
        z
    }

    fn check_inputs(&self, x0: &[f64], obstacles: &[Obstacle]) -> Result<(), MpcError> {
        check_state(&self.model, x0)?;
        check_obstacles(obstacles)
    }

    /// One control step: plan from state `x0` among `obstacles` (their current states and
    /// known inputs); returns the first input. Bad inputs are errors; numerical trouble is a
    /// status with a safe fallback, never NaN.
    pub fn step(&mut self, x0: &[f64], obstacles: &[Obstacle]) -> Result<StepOutput, MpcError> {
        self.check_inputs(x0, obstacles)?;
        let t0 = Instant::now();
        let (prev_plan_valid, best) = self.start(x0, obstacles);
        Ok(self.solve_and_finish(x0, t0, prev_plan_valid, best))
    }

    /// Scene of this step: obstacle prediction and road window.
    fn load_scene(&mut self, x0: &[f64], obstacles: &[Obstacle]) {
        self.ws.grad_cached = false;
        self.ws.qp_iters = 0;
        let n = self.settings.horizon;
        self.ws.pred.fill(obstacles, n, self.settings.dt);
        if self.road_full.polyline_segments() > 0 {
            // polyline charges beyond what the horizon can reach add a nearly constant energy
            let reach = x0[self.model.speed_index()].abs() * self.settings.dt * n as f64 + 20.0;
            self.road_full
                .window_into(crate::geometry::v2(x0[0], x0[1]), reach, &mut self.scene.road);
        }
    }

    /// The plan the SQP of [`Controller::step`] would start from at `x0` (the shifted previous
    /// plan, or the best multi-start plan when the step runs the multi-start), without solving:
    /// the warm start to hand to another solver. The controller is left unchanged.
    pub fn initial_plan(&self, x0: &[f64], obstacles: &[Obstacle]) -> Result<Vec<[f64; NU]>, MpcError> {
        self.check_inputs(x0, obstacles)?;
        let mut c = self.clone();
        c.start(x0, obstacles);
        Ok(c.plan)
    }

    /// The merit of [`Controller::step`] (Σ_k E(z_k) + ρ·penalty + input regularisation, with
    /// the penalty weight currently in force) of the input sequence `plan` (N inputs) from
    /// `x0`, with the states rolled out by the Euler model: the yardstick for comparing plans
    /// of different solvers. The controller's plan and memory are unchanged.
    pub fn evaluate_plan(&mut self, x0: &[f64], obstacles: &[Obstacle], plan: &[[f64; NU]]) -> Result<PlanMerit, MpcError> {
        self.check_inputs(x0, obstacles)?;
        let n = self.settings.horizon;
        if plan.len() != n {
            return Err(MpcError::Memory {
                why: format!("plan has {} inputs, the horizon is {n}", plan.len()),
            });
        }
        self.load_scene(x0, obstacles);
        self.ws.u_try.copy_from_slice(plan);
        let v = self.value_of(x0, Which::Try);
        Ok(PlanMerit {
            merit: v.merit,
            energy: v.energy,
            max_penetration: v.max_pen,
        })
    }

    /// Solve one state from the given warm start `warm` (N inputs): the SQP of
    /// [`Controller::step`] without the shift of the previous plan and without the
    /// multi-start. The curvature memory is reseeded; the mitigation mode in force is kept.
    pub fn solve_from(&mut self, x0: &[f64], obstacles: &[Obstacle], warm: &[[f64; NU]]) -> Result<StepOutput, MpcError> {
        self.check_inputs(x0, obstacles)?;
        let n = self.settings.horizon;
        if warm.len() != n {
            return Err(MpcError::Memory {
                why: format!("warm start has {} inputs, the horizon is {n}", warm.len()),
            });
        }
        let t0 = Instant::now();
        self.load_scene(x0, obstacles);
        self.set_plan(warm, true);
        self.ws.u_best.copy_from_slice(&self.plan);
        let best = self.value_of(x0, Which::Plan);
        Ok(self.solve_and_finish(x0, t0, true, best))
    }

    /// Scene, warm start (shift or neutral plan) and multi-start of a step; returns whether
    /// a previous plan existed and the value of the start plan.
    fn start(&mut self, x0: &[f64], obstacles: &[Obstacle]) -> (bool, PlanValue) {
        let n = self.settings.horizon;
        self.load_scene(x0, obstacles);

        // Warm start: shift the previous plan by one step.
        let fresh = !self.has_plan;
        if self.has_plan {
            self.plan.rotate_left(1);
            self.plan[n - 1] = self.plan[n - 2.min(n - 1)];
            // stage k+1 of the last step is stage k now (same absolute time)
            let ws = &mut self.ws;
            ws.hk.rotate_left(1);
            ws.hk_valid.rotate_left(1);
            ws.pose_prev.rotate_left(1);
            ws.g_prev.rotate_left(1);
            ws.hk[n] = ws.hk[n - 1];
            ws.hk_valid[n] = ws.hk_valid[n - 1];
            ws.pose_prev[n] = ws.pose_prev[n - 1];
            ws.g_prev[n] = ws.g_prev[n - 1];
            ws.hk_valid[0] = false;
        } else {
            self.ws.hk_valid.fill(false);
            let u0 = self.model.neutral_input(x0);
            self.plan.fill(u0);
        }
        let prev_plan_valid = self.has_plan;
        self.ws.u_best.copy_from_slice(&self.plan);

        let mut best = self.value_of(x0, Which::Plan);
        // multi-start on a cold start and when a collision is newly predicted (once the
        // extremes did not help, repeating them every step would only cost time)
        if self.settings.multi_start && (fresh || (best.max_pen > 0.0 && (!self.collision_predicted || self.mitigating))) {
            best = self.multi_start(x0, best);
        }
        (prev_plan_valid, best)
    }

    /// Mitigation switch, SQP, safety net and output of a step from the start plan `best`.
    fn solve_and_finish(&mut self, x0: &[f64], t0: Instant, prev_plan_valid: bool, mut best: PlanValue) -> StepOutput {
        let nx = self.model.nx();

        // Mitigation (our addition, see MpcSettings::mitigation_weight): while no
        // collision-free plan is found, the collision penalty would only minimise the depth of
        // the predicted overlap, which drowns the energy that decides where the car is hit; so
        // once the full-penalty solve still predicts a collision, the plan is optimised again
        // with the mitigation weight — the paper's energy, whose driver charge protects the
        // driver. The mode sticks while collisions stay predicted; a collision-free plan (from
        // the multi-start, or found by the solve) ends it.
        // Only an imminent collision (within `mitigation_horizon`) counts: one predicted late
        // in the horizon may vanish as the obstacles' inputs change.
        let (dt, mh) = (self.settings.dt, self.settings.mitigation_horizon);
        let imminent = move |v: &PlanValue| v.max_pen > 0.0 && (v.first_hit as f64) * dt <= mh + 1e-9;
        if self.mitigating && !imminent(&best) {
            self.set_mitigating(false);
            best = self.value_of(x0, Which::Plan);
        }
        let (mut status, mut iters, mut cur) = self.sqp(x0, best, t0);
        let mitigation_lower = self.settings.mitigation_weight < self.settings.penalty_weight;
        if !self.mitigating && mitigation_lower && imminent(&cur) && status != SolveStatus::TimeLimit {
            self.set_mitigating(true);
            let start = self.value_of(x0, Which::Plan);
            let (s2, i2, c2) = self.sqp(x0, start, t0);
            status = s2;
            iters += i2;
            cur = c2;
        }

        // Safety net: never hand out NaN.
        let finite = self.plan.iter().all(|u| u[0].is_finite() && u[1].is_finite()) && cur.merit.is_finite();
        if !finite {
            if prev_plan_valid && self.ws.u_best.iter().all(|u| u[0].is_finite() && u[1].is_finite()) {
                self.plan.copy_from_slice(&self.ws.u_best);
                status = SolveStatus::FallbackShifted;
            } else {
                let ub = self.model.braking_input();
                self.plan.fill(ub);
                status = SolveStatus::FallbackBraking;
            }
            cur = self.value_of(x0, Which::Plan);
        }
        self.has_plan = true;
        self.collision_predicted = cur.max_pen > 0.0;

        let mut next = [0.0; NX_MAX];
        self.model.euler_step(x0, &self.plan[0], self.settings.dt, &mut next[..nx]);
        StepOutput {
            u: self.plan[0],
            status,
            iterations: iters,
            cost: cur.merit,
            energy: cur.energy,
            energy_next: cur.energy1,
            predicted_collision: cur.max_pen > 0.0,
            next_state: next[..nx].to_vec(),
            solve_time: t0.elapsed().as_secs_f64(),
            qp_iterations: self.ws.qp_iters,
        }
    }

    /// SQP iterations from the current plan with value `start`.
    fn sqp(&mut self, x0: &[f64], start: PlanValue, t0: Instant) -> (SolveStatus, usize, PlanValue) {
        let mut status = SolveStatus::IterationLimit;
        let mut iters = 0;
        let mut cur = start;
        for it in 0..self.settings.max_iter {
            iters = it + 1;
            let lin = self.linearise(x0);
            let Some(pg) = lin else {
                status = SolveStatus::Stalled;
                break;
            };
            if pg < self.settings.tol {
                status = SolveStatus::Converged;
                iters = it;
                break;
            }
            if self.qp_step().is_none() {
                status = SolveStatus::Stalled;
                break;
            }
            match self.line_search(x0, cur) {
                Some(v) => {
                    let rel = (cur.merit - v.merit).abs() / (1.0 + cur.merit.abs());
                    cur = v;
                    self.ws.mu = (self.ws.mu / 3.0).max(1e-6);
                    if rel < REL_TOL {
                        status = SolveStatus::Converged;
                        break;
                    }
                }
                None => {
                    self.ws.mu = (self.ws.mu * 10.0).min(1e6);
                    status = SolveStatus::Stalled;
                    break;
                }
            }
            if self.settings.time_limit > 0.0 && t0.elapsed().as_secs_f64() > self.settings.time_limit {
                status = SolveStatus::TimeLimit;
                break;
            }
        }
        (status, iters, cur)
    }

    /// Enter or leave mitigation: the penalty weight changes, so the curvature memory (which
    /// includes the penalty's) is reseeded.
    fn set_mitigating(&mut self, on: bool) {
        if self.mitigating != on {
            self.mitigating = on;
            self.rho = if on {
                self.settings.mitigation_weight
            } else {
                self.settings.penalty_weight
            };
            self.ws.hk_valid.fill(false);
            self.ws.grad_cached = false;
        }
    }

    /// Whether the controller is in mitigation mode (no collision-free plan found).
    pub fn mitigating(&self) -> bool {
        self.mitigating
    }

    /// Rollout of `which` plan into the corresponding state buffer, and its value.
    fn value_of(&mut self, x0: &[f64], which: Which) -> PlanValue {
        self.value_of_impl(x0, which, false)
    }

    /// Rollout and value; with `grad`, the stage merit gradients too (into `gz_try`), by the
    /// same AD evaluation, so an accepted line-search step needs no second evaluation.
    fn value_of_impl(&mut self, x0: &[f64], which: Which, grad: bool) -> PlanValue {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let dt = self.settings.dt;
        let (u, z) = match which {
            Which::Plan => (&self.plan, &mut self.ws.z),
            Which::Try => (&self.ws.u_try, &mut self.ws.z_try),
        };
        z[..nx].copy_from_slice(x0);
        for k in 0..n {
            let (head, tail) = z.split_at_mut((k + 1) * nx);
            self.model.euler_step(&head[k * nx..], &u[k], dt, &mut tail[..nx]);
        }
        let rho = self.rho;
        let rho_road = self.settings.penalty_weight;
        let mut merit = 0.0;
        let mut energy = 0.0;
        let mut energy1 = 0.0;
        let mut max_pen = f64::NEG_INFINITY;
        let mut first_hit = n + 1;
        for k in 1..=n {
            let zk = &z[k * nx..];
            let (e, pen, mp, pen_road) = if grad {
                let p = Pose::new(Dual3::var(zk[0], 0), Dual3::var(zk[1], 1), Dual3::var(zk[2], 2));
                let ev = self.scene.eval(p, self.ws.pred.stage(k), &self.ws.pred.weights);
                self.ws.gz_try[k] = (ev.energy + (ev.penalty - ev.penalty_road) * rho + ev.penalty_road * rho_road).g;
                (ev.energy.v, ev.penalty.v - ev.penalty_road.v, ev.max_penetration, ev.penalty_road.v)
            } else {
                let ev = self
                    .scene
                    .eval(Pose::new(zk[0], zk[1], zk[2]), self.ws.pred.stage(k), &self.ws.pred.weights);
                (ev.energy, ev.penalty - ev.penalty_road, ev.max_penetration, ev.penalty_road)
            };
            merit += e + rho * pen + rho_road * pen_road;
            energy += e;
            if k == 1 {
                energy1 = e;
            }
            max_pen = max_pen.max(mp);
            if mp > 0.0 && first_hit > n {
                first_hit = k;
            }
        }
        let w = self.settings.input_weight;
        for uk in u.iter() {
            for ((ukj, c), sc) in uk.iter().zip(&self.center).zip(&self.scale) {
                let s = (ukj - c) / sc;
                merit += w * s * s;
            }
        }
        if !merit.is_finite() {
            merit = f64::INFINITY;
        }
        PlanValue {
            merit,
            energy,
            energy1,
            max_pen,
            first_hit,
        }
    }

    /// Try constant-input plans and keep the best of them and the warm start.
    fn multi_start(&mut self, x0: &[f64], mut best: PlanValue) -> PlanValue {
        let (lo, hi) = self.model.input_bounds();
        let neutral = self.model.neutral_input(x0);
        let b = self.model.braking_input();
        // steering index: 0 for the unicycle (r), 1 for the bicycle (δ); braking on the other
        let (steer, lon) = match self.model {
            AnyModel::Unicycle(_) => (0, 1),
            AnyModel::Bicycle(_) => (1, 0),
        };
        // steering {left, straight, right} × longitudinal {brake, hold, accelerate}, held over
        // the horizon, then two-phase swerves (one way for the first third, the other after)
        let steer_levels = [hi[steer], neutral[steer], lo[steer]];
        let lon_levels = [b[lon], neutral[lon], hi[lon]];
        let n = self.settings.horizon;
        let switch = (n / 3).max(1);
        let try_plan = |this: &mut Self, first: [f64; NU], second: [f64; NU], best: &mut PlanValue| {
            for k in 0..n {
                this.ws.u_try[k] = if k < switch { first } else { second };
            }
            let v = this.value_of(x0, Which::Try);
            if better(&v, best) {
                *best = v;
                this.plan.copy_from_slice(&this.ws.u_try);
            }
        };
        for s1 in steer_levels {
            for l in lon_levels {
                let mut u = neutral;
                u[steer] = s1;
                u[lon] = l;
                try_plan(self, u, u, &mut best);
            }
        }
        for (s1, s2) in [(hi[steer], lo[steer]), (lo[steer], hi[steer])] {
            for l in [b[lon], hi[lon]] {
                let (mut u1, mut u2) = (neutral, neutral);
                u1[steer] = s1;
                u2[steer] = s2;
                u1[lon] = l;
                u2[lon] = l;
                try_plan(self, u1, u2, &mut best);
            }
        }
        // restore the plan's rollout buffer
        self.value_of(x0, Which::Plan)
    }

    /// Rollout, Jacobians, stage gradients and Hessians, adjoint gradient, and the QP's
    /// Hessian (in scaled inputs): condensed for the dense backends, per stage for the Riccati
    /// one. Returns the scaled projected-gradient norm, or None when the derivatives are not
    /// finite.
    fn linearise(&mut self, x0: &[f64]) -> Option<f64> {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let dt = self.settings.dt;
        let rho = self.rho;
        let rho_road = self.settings.penalty_weight;
        let ws = &mut self.ws;
        ws.z[..nx].copy_from_slice(x0);
        for k in 0..n {
            let (head, tail) = ws.z.split_at_mut((k + 1) * nx);
            let zk = &head[k * nx..];
            self.model.euler_step(zk, &self.plan[k], dt, &mut tail[..nx]);
            self.model.euler_jacobians(
                zk,
                &self.plan[k],
                dt,
                &mut ws.a[k * nx * nx..(k + 1) * nx * nx],
                &mut ws.b[k * nx * NU..(k + 1) * nx * NU],
            );
        }
        // stage gradients and Hessians
        for k in 1..=n {
            let zk = &ws.z[k * nx..k * nx + 3];
            let pose = [zk[0], zk[1], zk[2]];
            let g0 = if ws.grad_cached {
                ws.gz[k]
            } else {
                stage_grad(&self.scene, &ws.pred, k, pose, (rho, rho_road))
            };
            if !g0.iter().all(|v| v.is_finite()) {
                return None;
            }
            if ws.hk_valid[k] {
                bfgs_update(&mut ws.hk[k], ws.pose_prev[k], pose, ws.g_prev[k], g0);
            } else {
                // seed by finite differences of the exact gradient, clipped to PSD
                let mut hm = [0.0; 9];
                for i in 0..3 {
                    let h = 1e-6 * (1.0 + pose[i].abs()).min(10.0);
                    let mut p = pose;
                    p[i] += h;
                    let gi = stage_grad(&self.scene, &ws.pred, k, p, (rho, rho_road));
                    for j in 0..3 {
                        hm[j * 3 + i] = (gi[j] - g0[j]) / h;
                    }
                }
                if !hm.iter().all(|v| v.is_finite()) {
                    return None;
                }
                ws.hk[k] = psd_clip(hm);
                ws.hk_valid[k] = true;
            }
            ws.pose_prev[k] = pose;
            ws.g_prev[k] = g0;
            ws.gz[k] = g0;
        }
        ws.grad_cached = false;
        // adjoint gradient
        let mut lam = [0.0; NX_MAX];
        let mut lam_next = [0.0; NX_MAX];
        lam_next[..3].copy_from_slice(&ws.gz[n]);
        for k in (0..n).rev() {
            let a = &ws.a[k * nx * nx..(k + 1) * nx * nx];
            let b = &ws.b[k * nx * NU..(k + 1) * nx * NU];
            for j in 0..NU {
                let mut s = 0.0;
                for i in 0..nx {
                    s += b[i * NU + j] * lam_next[i];
                }
                ws.grad[k * NU + j] = s;
            }
            for j in 0..nx {
                let mut s = if j < 3 && k > 0 { ws.gz[k][j] } else { 0.0 };
                for i in 0..nx {
                    s += a[i * nx + j] * lam_next[i];
                }
                lam[j] = s;
            }
            lam_next[..nx].copy_from_slice(&lam[..nx]);
        }
        // regularisation gradient, then scale: g̃ = g ⊙ s
        let w = self.settings.input_weight;
        for k in 0..n {
            for j in 0..NU {
                let s = self.scale[j];
                let uu = (self.plan[k][j] - self.center[j]) / s;
                ws.grad[k * NU + j] = ws.grad[k * NU + j] * s + 2.0 * w * uu;
            }
        }
        if self.qp == QpBackend::Riccati {
            // the same QP, not condensed: stage data for the Riccati solver
            let lq = &mut ws.lq;
            for k in 0..n {
                lq.a[k * nx * nx..(k + 1) * nx * nx].copy_from_slice(&ws.a[k * nx * nx..(k + 1) * nx * nx]);
                for i in 0..nx {
                    for j in 0..NU {
                        lq.b[k * nx * NU + i * NU + j] = ws.b[k * nx * NU + i * NU + j] * self.scale[j];
                    }
                }
            }
            for k in 1..=n {
                let q = &mut lq.q_mat[k * nx * nx..(k + 1) * nx * nx];
                q.fill(0.0);
                for i in 0..3 {
                    for j in 0..3 {
                        q[i * nx + j] = ws.hk[k][i * 3 + j];
                    }
                }
                let qv = &mut lq.q_vec[k * nx..(k + 1) * nx];
                qv.fill(0.0);
                qv[..3].copy_from_slice(&ws.gz[k]);
            }
            let maxdiag = lq.condensed_max_diag();
            let mu = ws.mu * (1.0 + maxdiag);
            for k in 0..n {
                for j in 0..NU {
                    let uu = (self.plan[k][j] - self.center[j]) / self.scale[j];
                    lq.r_diag[k * NU + j] = 2.0 * w + mu;
                    lq.r_vec[k * NU + j] = 2.0 * w * uu;
                }
            }
        } else {
            self.condensed_hessian();
        }
        self.step_bounds()
    }

    /// The condensed Hessian H̃ = D (Σ S_kᵀ H_k S_k) D + 2w I + μ I of the linearisation.
    fn condensed_hessian(&mut self) {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let nv = n * NU;
        let w = self.settings.input_weight;
        let ws = &mut self.ws;
        ws.h[..nv * nv].fill(0.0);
        ws.sens[..nx * nv].fill(0.0);
        for k in 0..n {
            // S_{k+1} = A_k S_k + B_k E_k, columns 0..(k+1)·NU
            let a = &ws.a[k * nx * nx..(k + 1) * nx * nx];
            let b = &ws.b[k * nx * NU..(k + 1) * nx * NU];
            let cols = (k + 1) * NU;
            for i in 0..nx {
                for c in 0..k * NU {
                    let mut s = 0.0;
                    for l in 0..nx {
                        s += a[i * nx + l] * ws.sens[l * nv + c];
                    }
                    ws.sens_next[i * nv + c] = s;
                }
                for j in 0..NU {
                    ws.sens_next[i * nv + k * NU + j] = b[i * NU + j];
                }
            }
            std::mem::swap(&mut ws.sens, &mut ws.sens_next);
            // H += Pᵀ H_{k+1} P with P the pose rows of S_{k+1}, scaled columns
            let hk = &ws.hk[k + 1];
            for c1 in 0..cols {
                let s1 = self.scale[c1 % NU];
                let p1 = [ws.sens[c1] * s1, ws.sens[nv + c1] * s1, ws.sens[2 * nv + c1] * s1];
                let hp = [
                    hk[0] * p1[0] + hk[1] * p1[1] + hk[2] * p1[2],
                    hk[3] * p1[0] + hk[4] * p1[1] + hk[5] * p1[2],
                    hk[6] * p1[0] + hk[7] * p1[1] + hk[8] * p1[2],
                ];
                for c2 in c1..cols {
                    let s2 = self.scale[c2 % NU];
                    let v = (hp[0] * ws.sens[c2] + hp[1] * ws.sens[nv + c2] + hp[2] * ws.sens[2 * nv + c2]) * s2;
                    ws.h[c1 * nv + c2] += v;
                }
            }
        }
        let mut maxdiag: f64 = 0.0;
        for i in 0..nv {
            maxdiag = maxdiag.max(ws.h[i * nv + i]);
        }
        let mu = ws.mu * (1.0 + maxdiag);
        for i in 0..nv {
            for j in 0..i {
                ws.h[i * nv + j] = ws.h[j * nv + i];
            }
            ws.h[i * nv + i] += 2.0 * w + mu;
        }
    }

    /// Bounds of the scaled step and the projected-gradient norm (None if not finite).
    fn step_bounds(&mut self) -> Option<f64> {
        let n = self.settings.horizon;
        let ws = &mut self.ws;
        let (lo, hi) = self.model.input_bounds();
        let mut pg: f64 = 0.0;
        for k in 0..n {
            for j in 0..NU {
                let i = k * NU + j;
                let u = self.plan[k][j];
                ws.lo[i] = (lo[j] - u) / self.scale[j];
                ws.hi[i] = (hi[j] - u) / self.scale[j];
                let g = ws.grad[i];
                let step = (-g).clamp(ws.lo[i], ws.hi[i]);
                pg = pg.max(step.abs());
            }
        }
        if !(pg.is_finite() && ws.grad.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some(pg)
    }

    /// Solve the QP for the scaled step `d`. None when it failed.
    fn qp_step(&mut self) -> Option<()> {
        let nv = self.settings.horizon * NU;
        let ws = &mut self.ws;
        ws.d[..nv].fill(0.0);
        match self.qp {
            // resolved in `new`: never Auto here
            QpBackend::Boxqp | QpBackend::Auto => {
                let (st, it) = ws.qp.solve(&ws.h, &ws.grad, &ws.lo, &ws.hi, &mut ws.d);
                ws.qp_iters += it;
                if st == BoxQpStatus::NotPositiveDefinite {
                    return None;
                }
            }
            QpBackend::Clarabel => {
                clarabel_qp::solve(&ws.h, &ws.grad, &ws.lo, &ws.hi, &mut ws.d)?;
            }
            QpBackend::Riccati => {
                ws.lq.lo[..nv].copy_from_slice(&ws.lo[..nv]);
                ws.lq.hi[..nv].copy_from_slice(&ws.hi[..nv]);
                let (st, it) = ws.lq.solve(&mut ws.d);
                ws.qp_iters += it;
                if st == BoxLqStatus::NotPositiveDefinite {
                    return None;
                }
            }
        }
        ws.d.iter().all(|v| v.is_finite()).then_some(())
    }

    /// Armijo backtracking on the merit along the QP step. Accepts into `plan`.
    fn line_search(&mut self, x0: &[f64], cur: PlanValue) -> Option<PlanValue> {
        let n = self.settings.horizon;
        let nv = n * NU;
        let mut slope = 0.0;
        for i in 0..nv {
            slope += self.ws.grad[i] * self.ws.d[i];
        }
        if slope >= 0.0 {
            return None;
        }
        let (lo, hi) = self.model.input_bounds();
        let mut alpha = 1.0;
        for _ in 0..12 {
            for k in 0..n {
                for j in 0..NU {
                    let u = self.plan[k][j] + alpha * self.ws.d[k * NU + j] * self.scale[j];
                    self.ws.u_try[k][j] = u.clamp(lo[j], hi[j]);
                }
            }
            // the full step is usually accepted: evaluate it with gradients, for the next
            // linearisation
            let first = alpha == 1.0;
            let v = self.value_of_impl(x0, Which::Try, first);
            let keep_out = cur.max_pen <= 0.0 && v.max_pen > 0.0;
            if !keep_out && v.merit <= cur.merit + 1e-4 * alpha * slope {
                self.plan.copy_from_slice(&self.ws.u_try);
                std::mem::swap(&mut self.ws.z, &mut self.ws.z_try);
                if first {
                    std::mem::swap(&mut self.ws.gz, &mut self.ws.gz_try);
                    self.ws.grad_cached = true;
                }
                return Some(v);
            }
            alpha *= 0.5;
        }
        None
    }
}

#[derive(Clone, Copy)]
enum Which {
    Plan,
    Try,
}

/// The state must have the model's length and be finite.
pub(crate) fn check_state(model: &AnyModel, x: &[f64]) -> Result<(), MpcError> {
    let nx = model.nx();
    if x.len() != nx {
        return Err(MpcError::StateLength {
            got: x.len(),
            want: nx,
            model: match model.kind() {
                crate::model::ModelKind::Unicycle => "unicycle",
                crate::model::ModelKind::Bicycle => "bicycle",
            },
        });
    }
    if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(MpcError::StateNotFinite {
            index: i,
            name: model.state_names()[i],
            value: *v,
        });
    }
    Ok(())
}

/// Obstacles must have finite states and inputs, positive sizes and non-negative weights.
pub(crate) fn check_obstacles(obstacles: &[Obstacle]) -> Result<(), MpcError> {
    for (i, o) in obstacles.iter().enumerate() {
        let bad = |field, value: String, why| MpcError::Obstacle {
            index: i,
            field,
            value,
            why,
        };
        if o.state.iter().chain(o.inputs.iter()).any(|v| !v.is_finite()) {
            return Err(bad("state/inputs", format!("{:?}/{:?}", o.state, o.inputs), "must be finite"));
        }
        if !(o.length > 0.0 && o.length.is_finite() && o.width > 0.0 && o.width.is_finite()) {
            return Err(bad("length/width", format!("{}/{}", o.length, o.width), "must be positive"));
        }
        if !(o.weight >= 0.0 && o.weight.is_finite()) {
            return Err(bad("weight", o.weight.to_string(), "must be finite and >= 0"));
        }
    }
    Ok(())
}

/// A plan is better when it is collision-free and the other is not, or else has lower merit.
fn better(a: &PlanValue, b: &PlanValue) -> bool {
    match (a.max_pen <= 0.0, b.max_pen <= 0.0) {
        (true, false) => true,
        (false, true) => false,
        _ => a.merit < b.merit,
    }
}

/// Gradient of stage k's merit (energy + ρ·obstacle penalty + ρ_road·road penalty) w.r.t.
/// the pose, by forward-mode AD.
#[inline]
fn stage_grad(scene: &Scene, pred: &Prediction, k: usize, pose: [f64; 3], (rho, rho_road): (f64, f64)) -> [f64; 3] {
    let p = Pose::new(Dual3::var(pose[0], 0), Dual3::var(pose[1], 1), Dual3::var(pose[2], 2));
    let ev = scene.eval(p, pred.stage(k), &pred.weights);
    let m = ev.energy + (ev.penalty - ev.penalty_road) * rho + ev.penalty_road * rho_road;
    m.g
}

/// Damped BFGS update (Powell) of a 3×3 stage Hessian from the pose step `s = p1 − p0` and the
/// gradient change `y = g1 − g0`; keeps it positive definite.
pub(crate) fn bfgs_update(b: &mut [f64; 9], p0: [f64; 3], p1: [f64; 3], g0: [f64; 3], g1: [f64; 3]) {
    let s = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
    let y = [g1[0] - g0[0], g1[1] - g0[1], g1[2] - g0[2]];
    let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    if ss < 1e-20 {
        return;
    }
    let bs = [
        b[0] * s[0] + b[1] * s[1] + b[2] * s[2],
        b[3] * s[0] + b[4] * s[1] + b[5] * s[2],
        b[6] * s[0] + b[7] * s[1] + b[8] * s[2],
    ];
    let sbs = s[0] * bs[0] + s[1] * bs[1] + s[2] * bs[2];
    let sy = s[0] * y[0] + s[1] * y[1] + s[2] * y[2];
    if sbs.is_nan() || sbs <= 1e-300 || !sy.is_finite() {
        return;
    }
    let theta = if sy >= 0.2 * sbs { 1.0 } else { 0.8 * sbs / (sbs - sy) };
    let r = [
        theta * y[0] + (1.0 - theta) * bs[0],
        theta * y[1] + (1.0 - theta) * bs[1],
        theta * y[2] + (1.0 - theta) * bs[2],
    ];
    let sr = s[0] * r[0] + s[1] * r[1] + s[2] * r[2];
    if sr.is_nan() || sr <= 1e-300 {
        return;
    }
    for i in 0..3 {
        for j in 0..3 {
            b[i * 3 + j] += -bs[i] * bs[j] / sbs + r[i] * r[j] / sr;
        }
    }
}

/// Symmetrise and clip the eigenvalues of a 3×3 matrix to make it positive semidefinite.
pub(crate) fn psd_clip(h: [f64; 9]) -> [f64; 9] {
    use nalgebra::Matrix3;
    let m = Matrix3::new(
        h[0],
        0.5 * (h[1] + h[3]),
        0.5 * (h[2] + h[6]),
        0.5 * (h[1] + h[3]),
        h[4],
        0.5 * (h[5] + h[7]),
        0.5 * (h[2] + h[6]),
        0.5 * (h[5] + h[7]),
        h[8],
    );
    let eig = m.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let floor = 1e-8 * lmax;
    let mut d = eig.eigenvalues;
    for v in d.iter_mut() {
        *v = v.max(floor);
    }
    let r = eig.eigenvectors * Matrix3::from_diagonal(&d) * eig.eigenvectors.transpose();
    [
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
    ]
}

#[cfg(test)]
mod tests;
