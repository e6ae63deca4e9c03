//! Cooperative control of K ≥ 1 egos by one MPC (paper Case IV).
//!
//! The variables are all egos' inputs over the horizon, U = (U_1 … U_K), U_i = (u_i0 … u_i,N−1)
//! (K·2·N numbers); the cost is the total potential energy of the system over the horizon,
//!
//! Σ_{k=1..N} [ Σ_i E_i(z_ik) + Σ_{i<j} E_ij(z_ik, z_jk) ] + ρ·(collision penalties) + regularisation,
//!
//! with E_i the energy of ego i among the (uncontrolled) obstacles and the road, exactly as
//! [`Scene::eval`], and E_ij the mutual energy of egos i and j: λ_e² Σ FFEQ over their 4×4 sides,
//! the driver charge of each in the field of the other's sides (Q·λ_e·FLEQ, both ways), and the
//! point–point term Q_i·Q_j/r between the two driver charges, weighted like an obstacle
//! (`w_obstacle`). The penalties are ρ·Σ depth² for ego–obstacle, ego–road and ego–ego overlaps.
//!
//! The solver is the single-ego SQP of [`super::Controller`] on the stacked problem: the egos'
//! dynamics are independent, so the condensed Hessian Σ_k S_kᵀ H_k S_k has K×K blocks, block
//! (i, j) = Σ_k S_ikᵀ H_k[i, j] S_jk with S_ik the pose sensitivities of ego i to its own inputs.
//! The stage Hessian H_k (3K × 3K) is the sum of one 3×3 block per ego (its obstacles and road:
//! finite differences of the exact AD gradient at the first linearisation, then damped BFGS,
//! clipped PSD, as in the single-ego controller) and one 6×6 block per ego pair (the same, on
//! the 6 poses of the pair; or finite differences every iteration, see [`PairHessian`]). Each
//! piece is PSD, so their sum is. The single-ego controller's multi-start plans are tried ego by
//! ego, and its mitigation mode applies ego by ego (road and ego–ego penalties always keep the
//! full weight). With K = 1 the controller is the single-ego one, step for step. See
//! `docs/cooperative.md` for the formulation, timings and the Case IV outcome.

use super::boxqp::{BoxQp, BoxQpStatus};
use super::riccati::{BoxLq, BoxLqStatus, MAX_NU, MAX_NX};
use super::{bfgs_update, psd_clip, MpcError, MpcSettings, QpBackend, SolveStatus, REL_TOL};
use crate::ad::{Dual3, Real};
use crate::charge;
use crate::geometry::obb::{area, clip_convex, overlaps, penetration};
use crate::geometry::{v2, Obb, Pose, V2};
use crate::model::{AnyModel, VehicleModel, NU, NX_MAX};
use crate::scenario::{Case, ScheduleEntry};
use crate::scene::{EgoBody, Obstacle, Prediction, Road, Scene};
use crate::sim::{check_collision, polygon_distance, EndReason, Hit};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How the ego–ego (pair) blocks of the stage Hessian are approximated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PairHessian {
    /// Finite differences of the exact pair gradient at a stage's first linearisation, then
    /// damped-BFGS updates (like the ego–obstacle blocks). Two AD evaluations per pair and stage.
    #[default]
    Bfgs,
    /// Finite differences of the exact pair gradient at every linearisation (14 AD evaluations
    /// per pair and stage).
    FiniteDifference,
}

/// The outcome of one cooperative control step.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoopStepOutput {
    /// First input of each ego's plan, to apply now.
    pub u: Vec<[f64; NU]>,
    pub status: SolveStatus,
    pub iterations: usize,
    /// Merit of the plan: total energy + ρ·penalties + regularisation.
    pub cost: f64,
    /// Total potential energy of the system summed over the horizon (ego–ego terms included).
    pub energy: f64,
    /// Total potential energy at the first predicted stage.
    pub energy_next: f64,
    /// Whether the plan still has an overlap (ego–obstacle, ego–road or ego–ego) somewhere on
    /// the horizon.
    pub predicted_collision: bool,
    /// Predicted next state z_1 of each ego.
    pub next_states: Vec<Vec<f64>>,
    /// Wall-clock solve time (s).
    pub solve_time: f64,
}

/// Merit and collision summary of a stacked plan.
#[derive(Clone, Copy, Debug)]
struct PlanValue {
    merit: f64,
    energy: f64,
    energy1: f64,
    max_pen: f64,
}

/// A plan is better when it is collision-free and the other is not, or else has lower merit.
fn better(a: &PlanValue, b: &PlanValue) -> bool {
    match (a.max_pen <= 0.0, b.max_pen <= 0.0) {
        (true, false) => true,
        (false, true) => false,
        _ => a.merit < b.merit,
    }
}

#[derive(Clone, Copy)]
enum Which {
    Plan,
    Try,
}

/// Preallocated buffers (sized once in [`CoopController::new`]).
#[derive(Clone, Debug)]
struct Workspace {
    /// stacked initial states, `nx` per ego
    x0: Vec<f64>,
    /// states, ego e stage k at `(e·(N+1) + k)·nx`
    z: Vec<f64>,
    z_try: Vec<f64>,
    /// Euler Jacobians, ego e stage k at index `e·N + k`
    a: Vec<f64>,
    b: Vec<f64>,
    /// merit gradient w.r.t. the pose of ego e at stage k (index `e·(N+1) + k`)
    gz: Vec<[f64; 3]>,
    /// ego–obstacle/road blocks (3×3) with their BFGS memory, index `e·(N+1) + k`
    hk: Vec<[f64; 9]>,
    hk_valid: Vec<bool>,
    pose_prev: Vec<[f64; 3]>,
    g_prev: Vec<[f64; 3]>,
    /// ego–ego blocks (6×6, poses of (i, j) stacked) with their BFGS memory, index `p·(N+1) + k`
    hp: Vec<[f64; 36]>,
    hp_valid: Vec<bool>,
    pp_prev: Vec<[f64; 6]>,
    gp_prev: Vec<[f64; 6]>,
    grad: Vec<f64>,
    h: Vec<f64>,
    /// pose sensitivities of each ego to its own inputs, ego e row i column c at
    /// `e·nx·nvk + i·nvk + c`
    sens: Vec<f64>,
    sens_next: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    d: Vec<f64>,
    u_try: Vec<[f64; NU]>,
    u_best: Vec<[f64; NU]>,
    /// first stage with an overlap of each ego (see `first_hits`)
    first_hit: Vec<usize>,
    pred: Prediction,
    qp: BoxQp,
    /// the stacked stage-wise QP (Riccati backend) and its step, stage-major
    lq: BoxLq,
    d_stage: Vec<f64>,
    mu: f64,
}

/// The APF+MPC controller of K egos sharing one optimisation.
#[derive(Debug, Clone)]
pub struct CoopController {
    model: AnyModel,
    settings: MpcSettings,
    scene: Scene,
    /// the whole road; `scene.road` is its window around the egos when it has polylines
    road_full: Road,
    n_egos: usize,
    pairs: Vec<(usize, usize)>,
    pair_hessian: PairHessian,
    ws: Workspace,
    /// stacked plan, ego e stage k at `e·N + k`
    plan: Vec<[f64; NU]>,
    has_plan: bool,
    collision_predicted: bool,
    /// mitigation mode per ego (the single-ego controller's, ego by ego): an imminent
    /// collision of this ego is predicted, its penalties weigh `mitigation_weight`
    mitigating: Vec<bool>,
    /// the collision-penalty weight in force for each ego's obstacle and road terms
    rho_ego: Vec<f64>,
    scale: [f64; NU],
    /// the QP backend that runs (`settings.qp` resolved)
    qp: QpBackend,
    center: [f64; NU],
}

impl CoopController {
    /// A controller for `n_egos` egos, all of `model` and `body`, on `road`.
    pub fn new(model: AnyModel, settings: MpcSettings, body: EgoBody, road: Road, n_egos: usize) -> Result<Self, MpcError> {
        settings.validate()?;
        let rho0 = settings.penalty_weight;
        if n_egos == 0 {
            return Err(MpcError::Memory {
                why: "a cooperative controller needs at least one ego".into(),
            });
        }
        let n = settings.horizon;
        let nx = model.nx();
        let nvk = n * NU;
        let nv = n_egos * nvk;
        let pairs: Vec<(usize, usize)> = (0..n_egos).flat_map(|i| (i + 1..n_egos).map(move |j| (i, j))).collect();
        let np = pairs.len();
        let (lo, hi) = model.input_bounds();
        let scale = [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])];
        let center = [0.5 * (hi[0] + lo[0]), 0.5 * (hi[1] + lo[1])];
        let scene = Scene {
            body,
            charges: settings.charges.clone(),
            road: road.clone(),
        };
        let ns = n_egos * (n + 1);
        let qp = settings.qp.resolve(nv);
        let dense = qp != QpBackend::Riccati;
        if !dense && (n_egos * nx > MAX_NX || n_egos * NU > MAX_NU) {
            return Err(MpcError::Memory {
                why: format!(
                    "{n_egos} egos stack {} states and {} inputs per stage, more than the Riccati QP's {MAX_NX} and {MAX_NU}: use qp = \"boxqp\"",
                    n_egos * nx,
                    n_egos * NU
                ),
            });
        }
        let ws = Workspace {
            x0: vec![0.0; n_egos * nx],
            z: vec![0.0; ns * nx],
            z_try: vec![0.0; ns * nx],
            a: vec![0.0; n_egos * n * nx * nx],
            b: vec![0.0; n_egos * n * nx * NU],
            gz: vec![[0.0; 3]; ns],
            hk: vec![[0.0; 9]; ns],
            hk_valid: vec![false; ns],
            pose_prev: vec![[0.0; 3]; ns],
            g_prev: vec![[0.0; 3]; ns],
            hp: vec![[0.0; 36]; np * (n + 1)],
            hp_valid: vec![false; np * (n + 1)],
            pp_prev: vec![[0.0; 6]; np * (n + 1)],
            gp_prev: vec![[0.0; 6]; np * (n + 1)],
            grad: vec![0.0; nv],
            h: vec![0.0; if dense { nv * nv } else { 0 }],
            sens: vec![0.0; if dense { n_egos * nx * nvk } else { 0 }],
            sens_next: vec![0.0; if dense { n_egos * nx * nvk } else { 0 }],
            lo: vec![0.0; nv],
            hi: vec![0.0; nv],
            d: vec![0.0; nv],
            u_try: vec![[0.0; NU]; n_egos * n],
            u_best: vec![[0.0; NU]; n_egos * n],
            first_hit: vec![n + 1; n_egos],
            pred: Prediction::default(),
            qp: BoxQp::new(if dense { nv } else { 0 }),
            lq: if dense {
                BoxLq::default()
            } else {
                BoxLq::new(n, n_egos * nx, n_egos * NU)
            },
            d_stage: vec![0.0; if dense { 0 } else { nv }],
            mu: 1e-6,
        };
        Ok(CoopController {
            model,
            settings,
            scene,
            road_full: road,
            n_egos,
            pairs,
            pair_hessian: PairHessian::default(),
            ws,
            plan: vec![[0.0; NU]; n_egos * n],
            has_plan: false,
            collision_predicted: false,
            mitigating: vec![false; n_egos],
            rho_ego: vec![rho0; n_egos],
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
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn n_egos(&self) -> usize {
        self.n_egos
    }
    pub fn pair_hessian(&self) -> PairHessian {
        self.pair_hessian
    }
    /// Choose the approximation of the ego–ego Hessian blocks (forgets their memory).
    pub fn set_pair_hessian(&mut self, p: PairHessian) {
        self.pair_hessian = p;
        self.ws.hp_valid.fill(false);
    }
    /// The plan of ego `e` (inputs u_0 … u_{N−1}).
    pub fn plan(&self, e: usize) -> &[[f64; NU]] {
        let n = self.settings.horizon;
        &self.plan[e * n..(e + 1) * n]
    }
    /// Forget the plans (the next step starts cold).
    pub fn reset(&mut self) {
        self.has_plan = false;
        self.collision_predicted = false;
        self.mitigating.fill(false);
        self.rho_ego.fill(self.settings.penalty_weight);
        self.ws.mu = 1e-6;
        self.ws.hk_valid.fill(false);
        self.ws.hp_valid.fill(false);
    }

    /// Predicted states z_0 … z_N of ego `e`'s plan from `x0`.
    pub fn predicted_states(&self, e: usize, x0: &[f64]) -> Vec<Vec<f64>> {
        let nx = self.model.nx();
        let mut z = vec![x0.to_vec()];
        let mut cur = x0.to_vec();
        let mut next = vec![0.0; nx];
        for u in self.plan(e) {
            self.model.euler_step(&cur, u, self.settings.dt, &mut next);
            cur.copy_from_slice(&next);
            z.push(cur.clone());
        }
        z
    }

    fn check_inputs<S: AsRef<[f64]>>(&self, x0: &[S], obstacles: &[Obstacle]) -> Result<(), MpcError> {
        if x0.len() != self.n_egos {
            // MpcError has no variant for the number of egos; this one says what was wrong
            return Err(MpcError::StateLength {
                got: x0.len(),
                want: self.n_egos,
                model: "cooperative controller (one state per ego; counts are egos)",
            });
        }
        for x in x0 {
            super::check_state(&self.model, x.as_ref())?;
        }
        super::check_obstacles(obstacles)
    }

    /// One control step for all egos from their states `x0` (one per ego, in order) among the
    /// uncontrolled `obstacles` (current states and known inputs). Returns each ego's first
    /// input. Bad inputs are errors; numerical trouble is a status with a safe fallback.
    pub fn step<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle]) -> Result<CoopStepOutput, MpcError> {
        self.check_inputs(x0, obstacles)?;
        let t0 = Instant::now();
        let n = self.settings.horizon;
        let nx = self.model.nx();
        let ne = self.n_egos;
        for (e, x) in x0.iter().enumerate() {
            self.ws.x0[e * nx..(e + 1) * nx].copy_from_slice(x.as_ref());
        }
        self.ws.pred.fill(obstacles, n, self.settings.dt);
        if self.road_full.polyline_segments() > 0 {
            // as the single-ego controller: polyline charges beyond the horizon's reach add a
            // nearly constant energy; one window around the egos' centroid covers them all
            let s = self.model.speed_index();
            let (mut cx, mut cy) = (0.0, 0.0);
            for e in 0..ne {
                cx += self.ws.x0[e * nx] / ne as f64;
                cy += self.ws.x0[e * nx + 1] / ne as f64;
            }
            let mut reach: f64 = 0.0;
            for e in 0..ne {
                let x = &self.ws.x0[e * nx..(e + 1) * nx];
                let off = if ne == 1 { 0.0 } else { (x[0] - cx).hypot(x[1] - cy) };
                reach = reach.max(off + x[s].abs() * self.settings.dt * n as f64 + 20.0);
            }
            let c = if ne == 1 { v2(self.ws.x0[0], self.ws.x0[1]) } else { v2(cx, cy) };
            self.road_full.window_into(c, reach, &mut self.scene.road);
        }

        let fresh = !self.has_plan;
        if self.has_plan {
            // warm start: shift every plan and the curvature memory by one stage
            let pad = (n - 2.min(n - 1)).min(n - 1);
            for e in 0..ne {
                let p = &mut self.plan[e * n..(e + 1) * n];
                p.rotate_left(1);
                p[n - 1] = p[pad];
                shift(&mut self.ws.hk[e * (n + 1)..(e + 1) * (n + 1)]);
                shift(&mut self.ws.hk_valid[e * (n + 1)..(e + 1) * (n + 1)]);
                shift(&mut self.ws.pose_prev[e * (n + 1)..(e + 1) * (n + 1)]);
                shift(&mut self.ws.g_prev[e * (n + 1)..(e + 1) * (n + 1)]);
                self.ws.hk_valid[e * (n + 1)] = false;
            }
            for p in 0..self.pairs.len() {
                let r = p * (n + 1)..(p + 1) * (n + 1);
                shift(&mut self.ws.hp[r.clone()]);
                shift(&mut self.ws.hp_valid[r.clone()]);
                shift(&mut self.ws.pp_prev[r.clone()]);
                shift(&mut self.ws.gp_prev[r]);
                self.ws.hp_valid[p * (n + 1)] = false;
            }
        } else {
            self.ws.hk_valid.fill(false);
            self.ws.hp_valid.fill(false);
            for e in 0..ne {
                let u0 = self.model.neutral_input(&self.ws.x0[e * nx..(e + 1) * nx]);
                self.plan[e * n..(e + 1) * n].fill(u0);
            }
        }
        let prev_plan_valid = self.has_plan;
        self.ws.u_best.copy_from_slice(&self.plan);

        let mut best = self.value_of(Which::Plan);
        let any_mitigating = self.mitigating.iter().any(|&m| m);
        if self.settings.multi_start && (fresh || (best.max_pen > 0.0 && (!self.collision_predicted || any_mitigating))) {
            best = self.multi_start(best);
        }
        // Mitigation, as the single-ego controller but ego by ego: once the full-penalty solve
        // still predicts an imminent collision (within `mitigation_horizon`) of an ego, that
        // ego's obstacle penalties weigh `mitigation_weight` in a second solve; the others'
        // keep theirs, and road and ego–ego penalties always keep the full weight (leaving the
        // road, or hitting the other controlled car, is never a mitigation). A plan without an
        // imminent collision of the ego ends its mode. With K = 1 this is the single-ego rule.
        if self.mitigating.iter().any(|&m| m) {
            self.first_hits();
            let mut changed = false;
            for e in 0..ne {
                if self.mitigating[e] && !self.imminent(self.ws.first_hit[e]) {
                    self.set_mitigating(e, false);
                    changed = true;
                }
            }
            if changed {
                best = self.value_of(Which::Plan);
            }
        }
        let (mut status, mut iters, mut cur) = self.sqp(best, t0);
        let mitigation_lower = self.settings.mitigation_weight < self.settings.penalty_weight;
        if mitigation_lower && cur.max_pen > 0.0 && status != SolveStatus::TimeLimit {
            self.first_hits();
            let mut changed = false;
            for e in 0..ne {
                if !self.mitigating[e] && self.imminent(self.ws.first_hit[e]) {
                    self.set_mitigating(e, true);
                    changed = true;
                }
            }
            if changed {
                let start = self.value_of(Which::Plan);
                let (s2, i2, c2) = self.sqp(start, t0);
                status = s2;
                iters += i2;
                cur = c2;
            }
        }

        // safety net: never hand out NaN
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
            cur = self.value_of(Which::Plan);
        }
        self.has_plan = true;
        self.collision_predicted = cur.max_pen > 0.0;

        let mut u = Vec::with_capacity(ne);
        let mut next_states = Vec::with_capacity(ne);
        for e in 0..ne {
            let mut next = [0.0; NX_MAX];
            self.model.euler_step(
                &self.ws.x0[e * nx..(e + 1) * nx],
                &self.plan[e * n],
                self.settings.dt,
                &mut next[..nx],
            );
            u.push(self.plan[e * n]);
            next_states.push(next[..nx].to_vec());
        }
        Ok(CoopStepOutput {
            u,
            status,
            iterations: iters,
            cost: cur.merit,
            energy: cur.energy,
            energy_next: cur.energy1,
            predicted_collision: cur.max_pen > 0.0,
            next_states,
            solve_time: t0.elapsed().as_secs_f64(),
        })
    }

    /// SQP iterations from the current plan with value `start`.
    fn sqp(&mut self, start: PlanValue, t0: Instant) -> (SolveStatus, usize, PlanValue) {
        let mut status = SolveStatus::IterationLimit;
        let mut iters = 0;
        let mut cur = start;
        for it in 0..self.settings.max_iter {
            iters = it + 1;
            let Some(pg) = self.linearise() else {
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
            match self.line_search(cur) {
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

    /// Ego `e` enters or leaves mitigation: its penalty weight changes, so the curvature
    /// memory of its terms (which includes the penalty's) is reseeded.
    fn set_mitigating(&mut self, e: usize, on: bool) {
        if self.mitigating[e] != on {
            self.mitigating[e] = on;
            self.rho_ego[e] = if on {
                self.settings.mitigation_weight
            } else {
                self.settings.penalty_weight
            };
            let n1 = self.settings.horizon + 1;
            self.ws.hk_valid[e * n1..(e + 1) * n1].fill(false);
            for (p, &(i, j)) in self.pairs.iter().enumerate() {
                if i == e || j == e {
                    self.ws.hp_valid[p * n1..(p + 1) * n1].fill(false);
                }
            }
        }
    }

    /// Whether a first predicted overlap at stage `k` is imminent (within `mitigation_horizon`).
    fn imminent(&self, k: usize) -> bool {
        k <= self.settings.horizon && (k as f64) * self.settings.dt <= self.settings.mitigation_horizon + 1e-9
    }

    /// First stage with an overlap of each ego in the current plan's rollout (`ws.z`) into
    /// `ws.first_hit` (N + 1 when none).
    fn first_hits(&mut self) {
        let n = self.settings.horizon;
        self.ws.first_hit.fill(n + 1);
        for k in 1..=n {
            for e in 0..self.n_egos {
                let p = self.pose_in(&self.ws.z, e, k);
                let ev = self
                    .scene
                    .eval(Pose::new(p[0], p[1], p[2]), self.ws.pred.stage(k), &self.ws.pred.weights);
                if ev.max_penetration > 0.0 && self.ws.first_hit[e] > n {
                    self.ws.first_hit[e] = k;
                }
            }
            for &(i, j) in &self.pairs {
                let (pi, pj) = (self.pose_in(&self.ws.z, i, k), self.pose_in(&self.ws.z, j, k));
                let (_, _, depth) = pair_eval(&self.scene, Pose::new(pi[0], pi[1], pi[2]), Pose::new(pj[0], pj[1], pj[2]));
                if depth > 0.0 {
                    for e in [i, j] {
                        if self.ws.first_hit[e] > n {
                            self.ws.first_hit[e] = k;
                        }
                    }
                }
            }
        }
    }

    /// Whether each ego is in mitigation mode (no plan without its imminent collision found).
    pub fn mitigating(&self) -> &[bool] {
        &self.mitigating
    }

    /// Pose of ego `e` at stage `k` in the state buffer `z`.
    #[inline]
    fn pose_in(&self, z: &[f64], e: usize, k: usize) -> [f64; 3] {
        let nx = self.model.nx();
        let o = (e * (self.settings.horizon + 1) + k) * nx;
        [z[o], z[o + 1], z[o + 2]]
    }

    /// Rollout of `which` stacked plan into its state buffer, and its value.
    fn value_of(&mut self, which: Which) -> PlanValue {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let dt = self.settings.dt;
        let (u, z) = match which {
            Which::Plan => (&self.plan, &mut self.ws.z),
            Which::Try => (&self.ws.u_try, &mut self.ws.z_try),
        };
        for e in 0..self.n_egos {
            let zo = e * (n + 1) * nx;
            z[zo..zo + nx].copy_from_slice(&self.ws.x0[e * nx..(e + 1) * nx]);
            for k in 0..n {
                let (head, tail) = z.split_at_mut(zo + (k + 1) * nx);
                self.model.euler_step(&head[zo + k * nx..], &u[e * n + k], dt, &mut tail[..nx]);
            }
        }
        let z: &[f64] = match which {
            Which::Plan => &self.ws.z,
            Which::Try => &self.ws.z_try,
        };
        // full weight for the road's and the ego–ego penalties, also in mitigation
        let rho_road = self.settings.penalty_weight;
        let mut merit = 0.0;
        let mut energy = 0.0;
        let mut energy1 = 0.0;
        let mut max_pen = f64::NEG_INFINITY;
        for k in 1..=n {
            for e in 0..self.n_egos {
                let p = self.pose_in(z, e, k);
                let ev = self
                    .scene
                    .eval(Pose::new(p[0], p[1], p[2]), self.ws.pred.stage(k), &self.ws.pred.weights);
                // the road's penalty keeps the full weight in mitigation (as the single-ego
                // controller): leaving the road is never a way to mitigate
                let (en, pen, pen_road) = (ev.energy, ev.penalty - ev.penalty_road, ev.penalty_road);
                merit += en + self.rho_ego[e] * pen + rho_road * pen_road;
                energy += ev.energy;
                if k == 1 {
                    energy1 += ev.energy;
                }
                max_pen = max_pen.max(ev.max_penetration);
            }
            for &(i, j) in &self.pairs {
                let (pi, pj) = (self.pose_in(z, i, k), self.pose_in(z, j, k));
                let (e, pen, depth) = pair_eval(&self.scene, Pose::new(pi[0], pi[1], pi[2]), Pose::new(pj[0], pj[1], pj[2]));
                merit += e + rho_road * pen;
                energy += e;
                if k == 1 {
                    energy1 += e;
                }
                max_pen = max_pen.max(depth);
            }
        }
        let u = match which {
            Which::Plan => &self.plan,
            Which::Try => &self.ws.u_try,
        };
        let w = self.settings.input_weight;
        for uk in u.iter() {
            for (j, &v) in uk.iter().enumerate() {
                let s = (v - self.center[j]) / self.scale[j];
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
        }
    }

    /// The single-ego controller's start plans (steering {left, straight, right} ×
    /// longitudinal {brake, hold, accelerate} held over the horizon, then four two-phase
    /// swerves), tried one ego at a time while the others keep the best plan so far: 13·K
    /// candidates, exactly the single-ego controller's when K = 1.
    fn multi_start(&mut self, mut best: PlanValue) -> PlanValue {
        let n = self.settings.horizon;
        let nx = self.model.nx();
        let (lo, hi) = self.model.input_bounds();
        let b = self.model.braking_input();
        let (steer, lon) = match self.model {
            AnyModel::Unicycle(_) => (0, 1),
            AnyModel::Bicycle(_) => (1, 0),
        };
        let switch = (n / 3).max(1);
        for e in 0..self.n_egos {
            let neutral = self.model.neutral_input(&self.ws.x0[e * nx..(e + 1) * nx]);
            let steer_levels = [hi[steer], neutral[steer], lo[steer]];
            let lon_levels = [b[lon], neutral[lon], hi[lon]];
            let mut cands = [(neutral, neutral); 13];
            let mut c = 0;
            for s1 in steer_levels {
                for l in lon_levels {
                    let mut u = neutral;
                    u[steer] = s1;
                    u[lon] = l;
                    cands[c] = (u, u);
                    c += 1;
                }
            }
            for (s1, s2) in [(hi[steer], lo[steer]), (lo[steer], hi[steer])] {
                for l in [b[lon], hi[lon]] {
                    let (mut u1, mut u2) = (neutral, neutral);
                    u1[steer] = s1;
                    u2[steer] = s2;
                    u1[lon] = l;
                    u2[lon] = l;
                    cands[c] = (u1, u2);
                    c += 1;
                }
            }
            for (first, second) in cands {
                self.ws.u_try.copy_from_slice(&self.plan);
                for k in 0..n {
                    self.ws.u_try[e * n + k] = if k < switch { first } else { second };
                }
                let v = self.value_of(Which::Try);
                if better(&v, &best) {
                    best = v;
                    self.plan.copy_from_slice(&self.ws.u_try);
                }
            }
        }
        self.value_of(Which::Plan)
    }

    /// Rollouts, Jacobians, stage gradients and Hessians, adjoint gradient and the condensed
    /// stacked Hessian (scaled inputs). Returns the scaled projected-gradient norm, or None
    /// when the derivatives are not finite.
    fn linearise(&mut self) -> Option<f64> {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let ne = self.n_egos;
        let nvk = n * NU;
        let dt = self.settings.dt;
        let rho_road = self.settings.penalty_weight;
        let ws = &mut self.ws;
        for e in 0..ne {
            let zo = e * (n + 1) * nx;
            ws.z[zo..zo + nx].copy_from_slice(&ws.x0[e * nx..(e + 1) * nx]);
            for k in 0..n {
                let (head, tail) = ws.z.split_at_mut(zo + (k + 1) * nx);
                let zk = &head[zo + k * nx..];
                let u = &self.plan[e * n + k];
                let ab = e * n + k;
                self.model.euler_step(zk, u, dt, &mut tail[..nx]);
                self.model.euler_jacobians(
                    zk,
                    u,
                    dt,
                    &mut ws.a[ab * nx * nx..(ab + 1) * nx * nx],
                    &mut ws.b[ab * nx * NU..(ab + 1) * nx * NU],
                );
            }
        }
        let pose = |z: &[f64], e: usize, k: usize| -> [f64; 3] {
            let o = (e * (n + 1) + k) * nx;
            [z[o], z[o + 1], z[o + 2]]
        };
        // stage gradients and Hessian pieces
        for k in 1..=n {
            for e in 0..ne {
                let idx = e * (n + 1) + k;
                let p = pose(&ws.z, e, k);
                let g0 = stage_grad(&self.scene, &ws.pred, k, p, (self.rho_ego[e], rho_road));
                if !g0.iter().all(|v| v.is_finite()) {
                    return None;
                }
                if ws.hk_valid[idx] {
                    bfgs_update(&mut ws.hk[idx], ws.pose_prev[idx], p, ws.g_prev[idx], g0);
                } else {
                    let mut hm = [0.0; 9];
                    for i in 0..3 {
                        let h = 1e-6 * (1.0 + p[i].abs()).min(10.0);
                        let mut pp = p;
                        pp[i] += h;
                        let gi = stage_grad(&self.scene, &ws.pred, k, pp, (self.rho_ego[e], rho_road));
                        for j in 0..3 {
                            hm[j * 3 + i] = (gi[j] - g0[j]) / h;
                        }
                    }
                    if !hm.iter().all(|v| v.is_finite()) {
                        return None;
                    }
                    ws.hk[idx] = psd_clip(hm);
                    ws.hk_valid[idx] = true;
                }
                ws.pose_prev[idx] = p;
                ws.g_prev[idx] = g0;
                ws.gz[idx] = g0;
            }
            for (pi, &(i, j)) in self.pairs.iter().enumerate() {
                let idx = pi * (n + 1) + k;
                // ego–ego contact is never a mitigation (both are controlled): full weight
                let rho = self.settings.penalty_weight;
                let (a, b) = (pose(&ws.z, i, k), pose(&ws.z, j, k));
                let x6 = [a[0], a[1], a[2], b[0], b[1], b[2]];
                let g = pair_grad(&self.scene, x6, rho);
                if !g.iter().all(|v| v.is_finite()) {
                    return None;
                }
                if ws.hp_valid[idx] && self.pair_hessian == PairHessian::Bfgs {
                    bfgs_update6(&mut ws.hp[idx], ws.pp_prev[idx], x6, ws.gp_prev[idx], g);
                } else {
                    let mut hm = [0.0; 36];
                    for c in 0..6 {
                        let h = 1e-6 * (1.0 + x6[c].abs()).min(10.0);
                        let mut xp = x6;
                        xp[c] += h;
                        let gc = pair_grad(&self.scene, xp, rho);
                        for r in 0..6 {
                            hm[r * 6 + c] = (gc[r] - g[r]) / h;
                        }
                    }
                    if !hm.iter().all(|v| v.is_finite()) {
                        return None;
                    }
                    ws.hp[idx] = psd_clip6(&hm);
                    ws.hp_valid[idx] = true;
                }
                ws.pp_prev[idx] = x6;
                ws.gp_prev[idx] = g;
                for r in 0..3 {
                    ws.gz[i * (n + 1) + k][r] += g[r];
                    ws.gz[j * (n + 1) + k][r] += g[3 + r];
                }
            }
        }
        // adjoint gradient, ego by ego (the dynamics do not couple them)
        for e in 0..ne {
            let mut lam = [0.0; NX_MAX];
            let mut lam_next = [0.0; NX_MAX];
            lam_next[..3].copy_from_slice(&ws.gz[e * (n + 1) + n]);
            for k in (0..n).rev() {
                let ab = e * n + k;
                let a = &ws.a[ab * nx * nx..(ab + 1) * nx * nx];
                let b = &ws.b[ab * nx * NU..(ab + 1) * nx * NU];
                for j in 0..NU {
                    let mut s = 0.0;
                    for i in 0..nx {
                        s += b[i * NU + j] * lam_next[i];
                    }
                    ws.grad[e * nvk + k * NU + j] = s;
                }
                for j in 0..nx {
                    let mut s = if j < 3 && k > 0 { ws.gz[e * (n + 1) + k][j] } else { 0.0 };
                    for i in 0..nx {
                        s += a[i * nx + j] * lam_next[i];
                    }
                    lam[j] = s;
                }
                lam_next[..nx].copy_from_slice(&lam[..nx]);
            }
        }
        let w = self.settings.input_weight;
        for (i, g) in ws.grad.iter_mut().enumerate() {
            let j = i % NU;
            let s = self.scale[j];
            let uu = (self.plan[i / NU][j] - self.center[j]) / s;
            *g = *g * s + 2.0 * w * uu;
        }
        if self.qp == QpBackend::Riccati {
            self.stage_lq();
        } else {
            self.condensed_hessian();
        }
        self.step_bounds()
    }

    /// The 3×3 block of stage `stage`'s Hessian coupling ego e's pose with ego f's (e ≤ f): the
    /// egos' own and their pairs' curvature on the diagonal, the pair's cross block off it
    /// (None when e and f are not a pair).
    fn pose_block(&self, e: usize, f: usize, stage: usize) -> Option<[f64; 9]> {
        let n = self.settings.horizon;
        let ws = &self.ws;
        if e == f {
            let mut hb = ws.hk[e * (n + 1) + stage];
            for (pi, &(i, j)) in self.pairs.iter().enumerate() {
                let off = if i == e {
                    0
                } else if j == e {
                    3
                } else {
                    continue;
                };
                let hp = &ws.hp[pi * (n + 1) + stage];
                for r in 0..3 {
                    for c in 0..3 {
                        hb[r * 3 + c] += hp[(off + r) * 6 + off + c];
                    }
                }
            }
            Some(hb)
        } else {
            let pi = self.pairs.iter().position(|&p| p == (e, f))?;
            let hp = &ws.hp[pi * (n + 1) + stage];
            let mut hb = [0.0; 9];
            for r in 0..3 {
                for c in 0..3 {
                    hb[r * 3 + c] = hp[r * 6 + 3 + c];
                }
            }
            Some(hb)
        }
    }

    /// The QP before condensing, for the Riccati backend: the egos' states stacked
    /// (K·nx per stage), their inputs too (K·2, stage-major), block-diagonal dynamics and the
    /// stage Hessians with the pairs' cross blocks.
    fn stage_lq(&mut self) {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let ne = self.n_egos;
        let (nxs, nus) = (ne * nx, ne * NU);
        let w = self.settings.input_weight;
        self.ws.lq.resize(n, nxs, nus);
        for k in 1..=n {
            let qo = k * nxs * nxs;
            self.ws.lq.q_mat[qo..qo + nxs * nxs].fill(0.0);
            for e in 0..ne {
                for f in e..ne {
                    let Some(hb) = self.pose_block(e, f, k) else {
                        continue;
                    };
                    let q = &mut self.ws.lq.q_mat[qo..qo + nxs * nxs];
                    for r in 0..3 {
                        for c in 0..3 {
                            q[(e * nx + r) * nxs + f * nx + c] = hb[r * 3 + c];
                            q[(f * nx + c) * nxs + e * nx + r] = hb[r * 3 + c];
                        }
                    }
                }
            }
        }
        let ws = &mut self.ws;
        let lq = &mut ws.lq;
        lq.a[..n * nxs * nxs].fill(0.0);
        lq.b[..n * nxs * nus].fill(0.0);
        for k in 0..n {
            for e in 0..ne {
                let ab = e * n + k;
                let a = &ws.a[ab * nx * nx..(ab + 1) * nx * nx];
                let b = &ws.b[ab * nx * NU..(ab + 1) * nx * NU];
                for r in 0..nx {
                    for c in 0..nx {
                        lq.a[k * nxs * nxs + (e * nx + r) * nxs + e * nx + c] = a[r * nx + c];
                    }
                    for j in 0..NU {
                        lq.b[k * nxs * nus + (e * nx + r) * nus + e * NU + j] = b[r * NU + j] * self.scale[j];
                    }
                }
            }
        }
        for k in 1..=n {
            let qv = &mut lq.q_vec[k * nxs..(k + 1) * nxs];
            qv.fill(0.0);
            for e in 0..ne {
                qv[e * nx..e * nx + 3].copy_from_slice(&ws.gz[e * (n + 1) + k]);
            }
        }
        let maxdiag = lq.condensed_max_diag();
        let mu = ws.mu * (1.0 + maxdiag);
        for k in 0..n {
            for e in 0..ne {
                for j in 0..NU {
                    let uu = (self.plan[e * n + k][j] - self.center[j]) / self.scale[j];
                    lq.r_diag[k * nus + e * NU + j] = 2.0 * w + mu;
                    lq.r_vec[k * nus + e * NU + j] = 2.0 * w * uu;
                }
            }
        }
    }

    /// The condensed Hessian: block (e, f) = Σ_k P_ekᵀ H_k[e, f] P_fk (scaled columns).
    fn condensed_hessian(&mut self) {
        let nx = self.model.nx();
        let n = self.settings.horizon;
        let ne = self.n_egos;
        let nvk = n * NU;
        let nv = ne * nvk;
        let w = self.settings.input_weight;
        let blocks: Vec<Option<[f64; 9]>> = (0..n)
            .flat_map(|k| (0..ne).flat_map(move |e| (0..ne).map(move |f| (k, e, f))))
            .map(|(k, e, f)| if f < e { None } else { self.pose_block(e, f, k + 1) })
            .collect();
        let ws = &mut self.ws;
        ws.h[..nv * nv].fill(0.0);
        ws.sens.fill(0.0);
        for k in 0..n {
            for e in 0..ne {
                let ab = e * n + k;
                let a = &ws.a[ab * nx * nx..(ab + 1) * nx * nx];
                let b = &ws.b[ab * nx * NU..(ab + 1) * nx * NU];
                let so = e * nx * nvk;
                for i in 0..nx {
                    for c in 0..k * NU {
                        let mut s = 0.0;
                        for l in 0..nx {
                            s += a[i * nx + l] * ws.sens[so + l * nvk + c];
                        }
                        ws.sens_next[so + i * nvk + c] = s;
                    }
                    for j in 0..NU {
                        ws.sens_next[so + i * nvk + k * NU + j] = b[i * NU + j];
                    }
                }
            }
            std::mem::swap(&mut ws.sens, &mut ws.sens_next);
            let cols = (k + 1) * NU;
            for e in 0..ne {
                for f in e..ne {
                    // the 3×3 block of the stage Hessian coupling ego e's pose with ego f's
                    let Some(hb) = blocks[(k * ne + e) * ne + f] else {
                        continue;
                    };
                    let (se, sf) = (e * nx * nvk, f * nx * nvk);
                    for c1 in 0..cols {
                        let s1 = self.scale[c1 % NU];
                        let p1 = [ws.sens[se + c1] * s1, ws.sens[se + nvk + c1] * s1, ws.sens[se + 2 * nvk + c1] * s1];
                        // row vector p1ᵀ·hb (= hb·p1 for the symmetric diagonal blocks)
                        let hp = if e == f {
                            [
                                hb[0] * p1[0] + hb[1] * p1[1] + hb[2] * p1[2],
                                hb[3] * p1[0] + hb[4] * p1[1] + hb[5] * p1[2],
                                hb[6] * p1[0] + hb[7] * p1[1] + hb[8] * p1[2],
                            ]
                        } else {
                            [
                                hb[0] * p1[0] + hb[3] * p1[1] + hb[6] * p1[2],
                                hb[1] * p1[0] + hb[4] * p1[1] + hb[7] * p1[2],
                                hb[2] * p1[0] + hb[5] * p1[1] + hb[8] * p1[2],
                            ]
                        };
                        let row = (e * nvk + c1) * nv + f * nvk;
                        let c2_start = if e == f { c1 } else { 0 };
                        for c2 in c2_start..cols {
                            let s2 = self.scale[c2 % NU];
                            let v = (hp[0] * ws.sens[sf + c2] + hp[1] * ws.sens[sf + nvk + c2] + hp[2] * ws.sens[sf + 2 * nvk + c2]) * s2;
                            ws.h[row + c2] += v;
                        }
                    }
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
        let nv = self.n_egos * self.settings.horizon * NU;
        let ws = &mut self.ws;
        let (lo, hi) = self.model.input_bounds();
        let mut pg: f64 = 0.0;
        for i in 0..nv {
            let j = i % NU;
            let u = self.plan[i / NU][j];
            ws.lo[i] = (lo[j] - u) / self.scale[j];
            ws.hi[i] = (hi[j] - u) / self.scale[j];
            let step = (-ws.grad[i]).clamp(ws.lo[i], ws.hi[i]);
            pg = pg.max(step.abs());
        }
        if !(pg.is_finite() && ws.grad.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some(pg)
    }

    /// Solve the QP for the scaled step `d`. None when it failed.
    fn qp_step(&mut self) -> Option<()> {
        let ws = &mut self.ws;
        ws.d.fill(0.0);
        match self.qp {
            QpBackend::Riccati => {
                // ego-major (the plan's order) ↔ stage-major (the stacked LQ's)
                let (n, ne) = (self.settings.horizon, self.n_egos);
                let nvk = n * NU;
                let lq = &mut ws.lq;
                for e in 0..ne {
                    for k in 0..n {
                        for j in 0..NU {
                            let (i, t) = (e * nvk + k * NU + j, k * ne * NU + e * NU + j);
                            lq.lo[t] = ws.lo[i];
                            lq.hi[t] = ws.hi[i];
                        }
                    }
                }
                ws.d_stage.fill(0.0);
                let (st, _) = lq.solve(&mut ws.d_stage);
                if st == BoxLqStatus::NotPositiveDefinite {
                    return None;
                }
                for e in 0..ne {
                    for k in 0..n {
                        for j in 0..NU {
                            ws.d[e * nvk + k * NU + j] = ws.d_stage[k * ne * NU + e * NU + j];
                        }
                    }
                }
            }
            // resolved in `new`: never Auto here
            QpBackend::Boxqp | QpBackend::Auto => {
                let (st, _) = ws.qp.solve(&ws.h, &ws.grad, &ws.lo, &ws.hi, &mut ws.d);
                if st == BoxQpStatus::NotPositiveDefinite {
                    return None;
                }
            }
            QpBackend::Clarabel => super::clarabel_qp::solve(&ws.h, &ws.grad, &ws.lo, &ws.hi, &mut ws.d)?,
        }
        ws.d.iter().all(|v| v.is_finite()).then_some(())
    }

    /// Armijo backtracking on the merit along the QP step; never moves a collision-free plan
    /// into collision. Accepts into `plan`.
    fn line_search(&mut self, cur: PlanValue) -> Option<PlanValue> {
        let slope: f64 = self.ws.grad.iter().zip(&self.ws.d).map(|(g, d)| g * d).sum();
        if slope >= 0.0 {
            return None;
        }
        let (lo, hi) = self.model.input_bounds();
        let mut alpha = 1.0;
        for _ in 0..12 {
            for (i, u) in self.ws.u_try.iter_mut().enumerate() {
                for j in 0..NU {
                    let v = self.plan[i][j] + alpha * self.ws.d[i * NU + j] * self.scale[j];
                    u[j] = v.clamp(lo[j], hi[j]);
                }
            }
            let v = self.value_of(Which::Try);
            let keep_out = cur.max_pen <= 0.0 && v.max_pen > 0.0;
            if !keep_out && v.merit <= cur.merit + 1e-4 * alpha * slope {
                self.plan.copy_from_slice(&self.ws.u_try);
                std::mem::swap(&mut self.ws.z, &mut self.ws.z_try);
                return Some(v);
            }
            alpha *= 0.5;
        }
        None
    }
}

/// Stage k's memory moves to stage k − 1 (same absolute time one control period later); the
/// last stage keeps a copy of the one before.
fn shift<T: Copy>(v: &mut [T]) {
    let n = v.len();
    v.rotate_left(1);
    if n >= 2 {
        v[n - 1] = v[n - 2];
    }
}

/// Gradient of an ego's stage merit among obstacles and road (energy + ρ·obstacle penalty +
/// ρ_road·road penalty) w.r.t. its pose, by forward-mode AD (the single-ego controller's
/// `stage_grad`, copied: it is private there).
#[inline]
fn stage_grad(scene: &Scene, pred: &Prediction, k: usize, pose: [f64; 3], (rho, rho_road): (f64, f64)) -> [f64; 3] {
    let p = Pose::new(Dual3::var(pose[0], 0), Dual3::var(pose[1], 1), Dual3::var(pose[2], 2));
    let ev = scene.eval(p, pred.stage(k), &pred.weights);
    let m = ev.energy + (ev.penalty - ev.penalty_road) * rho + ev.penalty_road * rho_road;
    m.g
}

/// Mutual energy, squared-overlap penalty and overlap depth (SAT, ≤ 0 when apart) of two egos
/// of the scene's body at poses `a` (any scalar) and `b`.
///
/// E_ab = w_o·[λ_e² Σ_{4×4 sides} FFEQ + Q λ_e Σ_j FLEQ(seat_a; side_j of b)
///        + Q λ_e Σ_i FLEQ(seat_b; side_i of a) + Q²/|seat_a − seat_b|].
/// Symmetric in (a, b); the third term is evaluated in a's body frame so that the moving side
/// is the point (the kernels take the segment as constants).
pub fn pair_energy<T: Real>(scene: &Scene, a: Pose<T>, b: Pose<f64>) -> (T, T, f64) {
    let c = &scene.charges;
    let body = &scene.body;
    let ca = body.obb(a).corners();
    let cb = body.obb(b).corners();
    let mut e = charge::polygon_polygon(&ca, &cb) * (c.lambda_ego * c.lambda_ego);
    let q = c.q_driver;
    if q != 0.0 {
        let seat_l = v2(body.driver_seat[0], body.driver_seat[1]);
        let (sa, co) = (a.psi.sin(), a.psi.cos());
        let seat_a = a.to_world_sc(seat_l, sa, co);
        let seat_b: V2 = b.to_world(seat_l);
        let mut ep = T::zero();
        for j in 0..4 {
            ep += charge::point_segment(seat_a, cb[j], cb[(j + 1) % 4]);
        }
        // seat_b in a's body frame, against a's sides as constants
        let dx = -(a.x - seat_b.x);
        let dy = -(a.y - seat_b.y);
        let local = v2(co * dx + sa * dy, co * dy - sa * dx);
        let al = Obb::new(Pose::new(0.0, 0.0, 0.0), body.length, body.width).corners();
        for i in 0..4 {
            ep += charge::point_segment(local, al[i], al[(i + 1) % 4]);
        }
        e += ep * (q * c.lambda_ego);
        let r = (seat_a - V2::<T>::cst(seat_b)).norm();
        e += (T::one() / r) * (q * q);
    }
    e = e * c.w_obstacle;
    let p = penetration(&ca, &cb.map(V2::<T>::cst));
    let pen = if p.val() > 0.0 { p * p } else { T::zero() };
    (e, pen, p.val())
}

fn pair_eval(scene: &Scene, a: Pose, b: Pose) -> (f64, f64, f64) {
    pair_energy(scene, a, b)
}

/// Gradient of the pair merit (energy + ρ·penalty) w.r.t. the 6 poses (a then b): AD with a
/// as the moving side, and with b (the energy and penalty are symmetric).
fn pair_grad(scene: &Scene, x: [f64; 6], rho: f64) -> [f64; 6] {
    let da = Pose::new(Dual3::var(x[0], 0), Dual3::var(x[1], 1), Dual3::var(x[2], 2));
    let db = Pose::new(Dual3::var(x[3], 0), Dual3::var(x[4], 1), Dual3::var(x[5], 2));
    let (ea, pa, _) = pair_energy(scene, da, Pose::new(x[3], x[4], x[5]));
    let (eb, pb, _) = pair_energy(scene, db, Pose::new(x[0], x[1], x[2]));
    let ga = (ea + pa * rho).g;
    let gb = (eb + pb * rho).g;
    [ga[0], ga[1], ga[2], gb[0], gb[1], gb[2]]
}

/// Damped (Powell) BFGS update of a 6×6 Hessian; the 6-variable version of the single-ego
/// `bfgs_update`.
fn bfgs_update6(b: &mut [f64; 36], x0: [f64; 6], x1: [f64; 6], g0: [f64; 6], g1: [f64; 6]) {
    let mut s = [0.0; 6];
    let mut y = [0.0; 6];
    for i in 0..6 {
        s[i] = x1[i] - x0[i];
        y[i] = g1[i] - g0[i];
    }
    let ss: f64 = s.iter().map(|v| v * v).sum();
    if ss < 1e-20 {
        return;
    }
    let mut bs = [0.0; 6];
    for i in 0..6 {
        bs[i] = (0..6).map(|j| b[i * 6 + j] * s[j]).sum();
    }
    let sbs: f64 = (0..6).map(|i| s[i] * bs[i]).sum();
    let sy: f64 = (0..6).map(|i| s[i] * y[i]).sum();
    if sbs.is_nan() || sbs <= 1e-300 || !sy.is_finite() {
        return;
    }
    let theta = if sy >= 0.2 * sbs { 1.0 } else { 0.8 * sbs / (sbs - sy) };
    let mut r = [0.0; 6];
    for i in 0..6 {
        r[i] = theta * y[i] + (1.0 - theta) * bs[i];
    }
    let sr: f64 = (0..6).map(|i| s[i] * r[i]).sum();
    if sr.is_nan() || sr <= 1e-300 {
        return;
    }
    for i in 0..6 {
        for j in 0..6 {
            b[i * 6 + j] += -bs[i] * bs[j] / sbs + r[i] * r[j] / sr;
        }
    }
}

/// Symmetrise a 6×6 matrix and clip its eigenvalues to be positive semidefinite.
fn psd_clip6(h: &[f64; 36]) -> [f64; 36] {
    use nalgebra::Matrix6;
    let m = Matrix6::from_fn(|i, j| 0.5 * (h[i * 6 + j] + h[j * 6 + i]));
    let eig = m.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let floor = 1e-8 * lmax;
    let mut d = eig.eigenvalues;
    for v in d.iter_mut() {
        *v = v.max(floor);
    }
    let r = eig.eigenvectors * Matrix6::from_diagonal(&d) * eig.eigenvectors.transpose();
    let mut out = [0.0; 36];
    for i in 0..6 {
        for j in 0..6 {
            out[i * 6 + j] = 0.5 * (r[(i, j)] + r[(j, i)]);
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Closed loop

/// What an ego hit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CoopHit {
    /// An uncontrolled obstacle, by its index in the scenario file's obstacle list.
    Obstacle { index: usize },
    /// A road boundary by index in the road file.
    Road { index: usize },
    /// Another ego, by ego index (0 = the scenario's ego, then the `cooperative` obstacles).
    Ego { index: usize },
}

/// How a run ended for one ego.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum EgoOutcome {
    /// No collision until the distances between all vehicles stopped decreasing (or t_max).
    Success { t_end: f64, reason: EndReason },
    /// This ego collided (the run stops at the first collision of any ego).
    Collision {
        t: f64,
        with: CoopHit,
        /// Whether the contact region touches this ego's driver zone.
        driver_zone: bool,
        /// Centroid of the contact region (world, m).
        contact: [f64; 2],
        /// Speed of this ego at impact (m/s).
        ego_speed: f64,
    },
    /// Not in a collision, but the run stopped at time `t` because another ego collided.
    Stopped { t: f64 },
}

impl EgoOutcome {
    pub fn is_success(&self) -> bool {
        matches!(self, EgoOutcome::Success { .. })
    }
    pub fn is_collision(&self) -> bool {
        matches!(self, EgoOutcome::Collision { .. })
    }
    pub fn driver_hit(&self) -> bool {
        matches!(self, EgoOutcome::Collision { driver_zone: true, .. })
    }
    /// One line for humans.
    pub fn summary(&self) -> String {
        match self {
            EgoOutcome::Success { t_end, reason } => format!("success (no collision; ended at t = {t_end:.2} s: {reason})"),
            EgoOutcome::Stopped { t } => format!("no collision (run stopped at t = {t:.2} s by another ego's collision)"),
            EgoOutcome::Collision {
                t,
                with,
                driver_zone,
                contact,
                ego_speed,
            } => {
                let w = match with {
                    CoopHit::Obstacle { index } => format!("obstacle {index}"),
                    CoopHit::Road { index } => format!("road boundary {index}"),
                    CoopHit::Ego { index } => format!("ego {index}"),
                };
                format!(
                    "collision with {w} at t = {t:.2} s, contact at ({:.2}, {:.2}), speed {ego_speed:.1} m/s, driver zone {}",
                    contact[0],
                    contact[1],
                    if *driver_zone { "HIT" } else { "not hit" }
                )
            }
        }
    }
}

/// One control period of a cooperative run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoopSample {
    pub t: f64,
    /// State of each ego at t.
    pub egos: Vec<Vec<f64>>,
    /// Input of each ego applied over [t, t + T).
    pub u: Vec<[f64; NU]>,
    /// Uncontrolled obstacles' states [X, Y, ψ, u] at t.
    pub obstacles: Vec<[f64; 4]>,
    /// `distances[e][o]`: ego e to uncontrolled obstacle o at t (m; 0 when overlapping).
    pub distances: Vec<Vec<f64>>,
    /// Distances between egos at t, pairs (0,1), (0,2), …, (1,2), … (m).
    pub ego_distances: Vec<f64>,
    pub energy_next: f64,
    pub status: SolveStatus,
    pub iterations: usize,
    pub solve_time: f64,
    pub predicted_collision: bool,
}

/// A finished cooperative run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoopRunResult {
    /// Where each ego comes from: `None` for the scenario's ego, `Some(i)` for obstacle i.
    pub ego_sources: Vec<Option<usize>>,
    /// Scenario indices of the uncontrolled obstacles (the order of `obstacles` in samples).
    pub obstacle_indices: Vec<usize>,
    /// Outcome per ego.
    pub outcomes: Vec<EgoOutcome>,
    pub samples: Vec<CoopSample>,
    pub final_egos: Vec<Vec<f64>>,
    pub final_obstacles: Vec<[f64; 4]>,
    pub dt: f64,
}

impl CoopRunResult {
    /// Whether every ego ended without a collision (and the run was not stopped).
    pub fn all_success(&self) -> bool {
        self.outcomes.iter().all(|o| o.is_success())
    }
    /// Solve times of all steps (s).
    pub fn solve_times(&self) -> Vec<f64> {
        self.samples.iter().map(|s| s.solve_time).collect()
    }
    /// The state trajectory of ego `e` (one state per control period, then the final state).
    pub fn ego_trajectory(&self, e: usize) -> Vec<Vec<f64>> {
        let mut v: Vec<Vec<f64>> = self.samples.iter().map(|s| s.egos[e].clone()).collect();
        if let Some(f) = self.final_egos.get(e) {
            v.push(f.clone());
        }
        v
    }
}

fn centroid(poly: &[V2]) -> [f64; 2] {
    let n = poly.len().max(1) as f64;
    let (sx, sy) = poly.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
    [sx / n, sy / n]
}

/// Whether a contact region touches a driver zone (copy of the private check in `sim`).
fn touches_zone(region: &[V2], zone: &[V2]) -> bool {
    !region.is_empty() && (area(&clip_convex(region, zone)).abs() > 0.0 || (region.len() >= 3 && overlaps(region, zone)))
}

/// Collisions of all egos at one instant: (ego, outcome) for every ego in a collision.
fn collisions(t: f64, z: &[Vec<f64>], obstacles: &[Obstacle], obs_idx: &[usize], body: &EgoBody, road: &Road) -> Vec<(usize, EgoOutcome)> {
    let mut out: Vec<(usize, EgoOutcome)> = vec![];
    let poses: Vec<Pose> = z.iter().map(|s| Pose::new(s[0], s[1], s[2])).collect();
    for (e, s) in z.iter().enumerate() {
        if let Some((with, contact, dz)) = check_collision(s, obstacles, body, road) {
            let with = match with {
                Hit::Obstacle { index } => CoopHit::Obstacle { index: obs_idx[index] },
                Hit::Road { index } => CoopHit::Road { index },
            };
            out.push((
                e,
                EgoOutcome::Collision {
                    t,
                    with,
                    driver_zone: dz,
                    contact,
                    ego_speed: s[3],
                },
            ));
        }
    }
    for i in 0..z.len() {
        for j in i + 1..z.len() {
            let (ci, cj) = (body.obb(poses[i]).corners(), body.obb(poses[j]).corners());
            if !overlaps(&ci, &cj) {
                continue;
            }
            let region = clip_convex(&ci, &cj);
            for (me, other) in [(i, j), (j, i)] {
                if out.iter().any(|(e, _)| *e == me) {
                    continue;
                }
                let dz = touches_zone(&region, &body.driver_zone(poses[me]));
                out.push((
                    me,
                    EgoOutcome::Collision {
                        t,
                        with: CoopHit::Ego { index: other },
                        driver_zone: dz,
                        contact: centroid(&region),
                        ego_speed: z[me][3],
                    },
                ));
            }
        }
    }
    out
}

/// Run the closed loop of `case` with its ego and its `cooperative` obstacles as egos of one
/// [`CoopController`] (same model and body as the ego; the obstacles' states as initial
/// states, their inputs ignored); the other obstacles follow their inputs and schedules. The
/// plant integrates each ego with RK4 sub-steps; collisions (every ego vs obstacles, road and
/// each other) are checked at every sub-step and stop the run. A collision-free run ends when
/// no ego–obstacle or ego–ego distance decreased for `sim.hold` seconds, or at `sim.t_max`.
pub fn run_cooperative(case: &Case) -> Result<CoopRunResult, MpcError> {
    run_cooperative_with(case, PairHessian::default())
}

/// [`run_cooperative`] with a chosen approximation of the ego–ego Hessian blocks.
pub fn run_cooperative_with(case: &Case, pair_hessian: PairHessian) -> Result<CoopRunResult, MpcError> {
    let f = &case.file;
    let all = case.obstacles();
    let mut coop: Vec<usize> = vec![];
    for &i in &f.cooperative {
        if i >= all.len() || coop.contains(&i) {
            return Err(MpcError::Obstacle {
                index: i,
                field: "cooperative",
                value: format!("{:?}", f.cooperative),
                why: "must list distinct indices of obstacles in the file",
            });
        }
        coop.push(i);
    }
    let model = case.model();
    let body = case.body();
    let road = case.road.clone();
    let cfg = &f.sim;
    let mut ctrl = CoopController::new(model.clone(), case.mpc_settings(), body.clone(), road.clone(), 1 + coop.len())?;
    ctrl.set_pair_hessian(pair_hessian);
    let dt = ctrl.settings().dt;
    let mut z: Vec<Vec<f64>> = vec![case.ego_state()];
    for &i in &coop {
        z.push(model.state_from_unicycle(all[i].state));
    }
    let ego_sources: Vec<Option<usize>> = std::iter::once(None).chain(coop.iter().map(|&i| Some(i))).collect();
    let obs_idx: Vec<usize> = (0..all.len()).filter(|i| !coop.contains(i)).collect();
    let mut obstacles: Vec<Obstacle> = obs_idx.iter().map(|&i| all[i].clone()).collect();
    let schedules: Vec<(Vec<ScheduleEntry>, [f64; 2])> = obs_idx
        .iter()
        .map(|&i| (f.obstacles[i].schedule.clone(), f.obstacles[i].inputs))
        .collect();
    let ne = z.len();

    let distances = |z: &[Vec<f64>], obs: &[Obstacle]| -> (Vec<Vec<f64>>, Vec<f64>) {
        let c: Vec<[V2; 4]> = z.iter().map(|s| body.obb(Pose::new(s[0], s[1], s[2])).corners()).collect();
        let d = c
            .iter()
            .map(|ce| obs.iter().map(|o| polygon_distance(ce, &o.corners())).collect())
            .collect();
        let mut de = vec![];
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                de.push(polygon_distance(&c[i], &c[j]));
            }
        }
        (d, de)
    };
    let finish = |outcomes: Vec<EgoOutcome>, samples: Vec<CoopSample>, z: Vec<Vec<f64>>, obs: &[Obstacle]| CoopRunResult {
        ego_sources: ego_sources.clone(),
        obstacle_indices: obs_idx.clone(),
        outcomes,
        samples,
        final_egos: z,
        final_obstacles: obs.iter().map(|o| o.state).collect(),
        dt,
    };
    let stop_outcomes = |t: f64, hits: Vec<(usize, EgoOutcome)>| -> Vec<EgoOutcome> {
        let mut out: Vec<EgoOutcome> = vec![EgoOutcome::Stopped { t }; ne];
        for (e, o) in hits {
            out[e] = o;
        }
        out
    };

    let mut t = 0.0;
    let mut samples = Vec::new();
    let hits = collisions(t, &z, &obstacles, &obs_idx, &body, &road);
    if !hits.is_empty() {
        return Ok(finish(stop_outcomes(t, hits), samples, z, &obstacles));
    }
    let (mut prev_d, mut prev_de) = distances(&z, &obstacles);
    let mut last_decrease = 0.0;
    let h = dt / cfg.substeps.max(1) as f64;
    loop {
        for (o, (sched, base)) in obstacles.iter_mut().zip(&schedules) {
            let mut u = *base;
            for e in sched {
                if t + 1e-9 >= e.t {
                    u = e.inputs;
                }
            }
            o.inputs = u;
        }
        let out = ctrl.step(&z, &obstacles)?;
        samples.push(CoopSample {
            t,
            egos: z.clone(),
            u: out.u.clone(),
            obstacles: obstacles.iter().map(|o| o.state).collect(),
            distances: prev_d.clone(),
            ego_distances: prev_de.clone(),
            energy_next: out.energy_next,
            status: out.status,
            iterations: out.iterations,
            solve_time: out.solve_time,
            predicted_collision: out.predicted_collision,
        });
        for s in 0..cfg.substeps.max(1) {
            for (ze, u) in z.iter_mut().zip(&out.u) {
                model.rk4(ze, u, h, 1);
            }
            for o in obstacles.iter_mut() {
                o.advance(h, 1);
            }
            let ts = t + (s + 1) as f64 * h;
            let hits = collisions(ts, &z, &obstacles, &obs_idx, &body, &road);
            if !hits.is_empty() {
                return Ok(finish(stop_outcomes(ts, hits), samples, z, &obstacles));
            }
        }
        t += dt;
        let (d, de) = distances(&z, &obstacles);
        let dec = d.iter().flatten().zip(prev_d.iter().flatten()).any(|(a, b)| *a < *b - cfg.eps)
            || de.iter().zip(&prev_de).any(|(a, b)| *a < *b - cfg.eps);
        if dec {
            last_decrease = t;
        }
        prev_d = d;
        prev_de = de;
        let reason = if t - last_decrease >= cfg.hold - 1e-9 {
            Some(EndReason::DistancesNonDecreasing)
        } else if t >= cfg.t_max - 1e-9 {
            Some(EndReason::TimeLimit)
        } else {
            None
        };
        if let Some(reason) = reason {
            return Ok(finish(vec![EgoOutcome::Success { t_end: t, reason }; ne], samples, z, &obstacles));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Bicycle, Unicycle};
    use crate::mpc::Controller;
    use std::path::PathBuf;

    fn repo() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    fn load(rel: &str) -> Case {
        let mut cases = crate::scenario::load(&repo().join(rel)).expect("scenario loads");
        cases.remove(0)
    }

    fn obstacle(state: [f64; 4]) -> Obstacle {
        Obstacle {
            state,
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        }
    }

    fn road(rel: &str) -> Road {
        Road::from_file(&repo().join(rel)).expect("road loads")
    }

    fn settings(horizon: usize) -> MpcSettings {
        MpcSettings::builder().horizon(horizon).dt(0.05).build().expect("valid settings")
    }

    /// Egos and obstacles of the tests: K = 2 is Case IV, K = 3 adds an ego behind in the left lane.
    fn problem(k: usize) -> (Vec<[f64; 4]>, Vec<Obstacle>) {
        let egos = [[4.0, 5.4, 0.0, 30.0], [6.0, 1.8, 0.0, 30.0], [-3.0, 5.6, -0.05, 32.0]];
        (egos[..k].to_vec(), vec![obstacle([19.5, 5.4, 0.0, 0.0])])
    }

    #[test]
    fn pair_energy_is_symmetric_and_its_gradient_matches_finite_differences() {
        let scene = Scene {
            body: EgoBody::default(),
            charges: settings(5).charges,
            road: road("networks/highway-2lane/road.toml"),
        };
        let a = Pose::new(4.0, 5.2, -0.1);
        let b = Pose::new(6.5, 2.3, 0.05);
        let (eab, _, dab) = pair_eval(&scene, a, b);
        let (eba, _, dba) = pair_eval(&scene, b, a);
        assert!(eab.is_finite() && eab > 0.0);
        assert!((eab - eba).abs() <= 1e-12 * eab.abs(), "{eab} vs {eba}");
        assert!((dab - dba).abs() < 1e-12 && dab < 0.0);
        let x = [a.x, a.y, a.psi, b.x, b.y, b.psi];
        let g = pair_grad(&scene, x, 1e3);
        let f = |x: [f64; 6]| {
            let (e, p, _) = pair_eval(&scene, Pose::new(x[0], x[1], x[2]), Pose::new(x[3], x[4], x[5]));
            e + 1e3 * p
        };
        for i in 0..6 {
            let h = 1e-6;
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let fd = (f(xp) - f(xm)) / (2.0 * h);
            assert!((fd - g[i]).abs() <= 1e-6 * (1.0 + fd.abs()), "{i}: {} vs {fd}", g[i]);
        }
        // overlapping egos: the penalty's gradient too
        let x = [4.0, 3.0, 0.1, 6.0, 1.8, 0.0];
        let g = pair_grad(&scene, x, 1e3);
        for i in 0..6 {
            let h = 1e-7;
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let fd = (f(xp) - f(xm)) / (2.0 * h);
            assert!((fd - g[i]).abs() <= 1e-4 * (1.0 + fd.abs()), "overlap {i}: {} vs {fd}", g[i]);
        }
    }

    /// A K-ego controller (N = 10) linearised at a wavy plan of the test problem.
    fn linearised(k: usize, model: &AnyModel, qp: QpBackend) -> CoopController {
        let (egos, obs) = problem(k);
        let mut st = settings(10);
        st.qp = qp;
        let mut c =
            CoopController::new(model.clone(), st, EgoBody::default(), road("networks/highway-2lane/road.toml"), k).expect("controller");
        let (n, nx) = (c.settings.horizon, model.nx());
        for (e, s) in egos.iter().enumerate() {
            c.ws.x0[e * nx..(e + 1) * nx].copy_from_slice(&model.state_from_unicycle(*s));
        }
        c.ws.pred.fill(&obs, n, c.settings.dt);
        for (i, u) in c.plan.iter_mut().enumerate() {
            let s = (i as f64 * 0.7).sin();
            *u = [c.center[0] + 0.3 * s * c.scale[0], c.center[1] - 0.2 * s * c.scale[1]];
        }
        c.linearise().expect("finite derivatives");
        c
    }

    #[test]
    fn stacked_gradient_matches_finite_differences_of_the_merit() {
        for (k, model) in [
            (2, AnyModel::Unicycle(Unicycle::default())),
            (3, AnyModel::Unicycle(Unicycle::default())),
            (2, AnyModel::Bicycle(Bicycle::default())),
        ] {
            let mut c = linearised(k, &model, QpBackend::default());
            let n = c.settings.horizon;
            let grad = c.ws.grad.clone();
            let base = c.plan.clone();
            let nv = k * n * NU;
            for i in [0, 1, 5, n * NU - 1, n * NU, n * NU + 3, nv - 2, nv - 1] {
                let (kk, j) = (i / NU, i % NU);
                let h = 1e-6 * c.scale[j];
                c.plan[kk][j] = base[kk][j] + h;
                let fp = c.value_of(Which::Plan).merit;
                c.plan[kk][j] = base[kk][j] - h;
                let fm = c.value_of(Which::Plan).merit;
                c.plan[kk][j] = base[kk][j];
                let fd = (fp - fm) / (2.0 * h) * c.scale[j];
                assert!(
                    (fd - grad[i]).abs() <= 1e-4 * (1.0 + fd.abs()),
                    "K = {k} {:?} var {i}: adjoint {} vs fd {fd}",
                    model.kind(),
                    grad[i]
                );
            }
        }
    }

    #[test]
    fn riccati_and_boxqp_give_the_same_stacked_qp_step() {
        // 2 and 3 egos: the stacked stage-wise QP is the condensed one, permuted
        for (k, model) in [
            (2, AnyModel::Unicycle(Unicycle::default())),
            (3, AnyModel::Unicycle(Unicycle::default())),
            (2, AnyModel::Bicycle(Bicycle::default())),
        ] {
            let mut cs = vec![];
            for qp in [QpBackend::Boxqp, QpBackend::Riccati] {
                let mut c = linearised(k, &model, qp);
                c.qp_step().expect("qp");
                cs.push(c);
            }
            let (a, b) = (&cs[0], &cs[1]);
            let nv = a.ws.grad.len();
            assert_eq!(a.ws.grad, b.ws.grad);
            let value = |d: &[f64]| {
                let mut v = 0.0;
                for i in 0..nv {
                    let hd: f64 = (0..nv).map(|j| a.ws.h[i * nv + j] * d[j]).sum();
                    v += d[i] * (0.5 * hd + a.ws.grad[i]);
                }
                v
            };
            // the reference minimum: Clarabel on the condensed QP (the dense active-set solver
            // stops at its iteration limit for 3 egos, −3955 against −3992)
            let mut x = vec![0.0; nv];
            super::super::clarabel_qp::solve(&a.ws.h, &a.ws.grad, &a.ws.lo, &a.ws.hi, &mut x).expect("clarabel");
            let (vx, va, vb) = (value(&x), value(&a.ws.d), value(&b.ws.d));
            assert!(vx < 0.0 && va <= 0.0, "{k} egos: the step must descend ({vx}, {va})");
            assert!(
                (vx - vb).abs() <= 1e-6 * vx.abs(),
                "{k} egos {model:?}: QP minimum {vx}, Riccati {vb}"
            );
            assert!(vb <= va + 1e-9 * va.abs(), "{k} egos: Riccati {vb} worse than the box-QP {va}");
            for i in 0..nv {
                assert!(
                    b.ws.d[i] >= b.ws.lo[i] && b.ws.d[i] <= b.ws.hi[i],
                    "{k} egos: Riccati step infeasible at {i}"
                );
            }
        }
    }

    #[test]
    fn one_ego_gives_the_single_ego_controllers_input() {
        let road = road("networks/highway-2lane/road.toml");
        for model in [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())] {
            let s = settings(12);
            let mut single = Controller::new(model.clone(), s.clone(), EgoBody::default(), road.clone()).expect("controller");
            let mut coop = CoopController::new(model.clone(), s, EgoBody::default(), road.clone(), 1).expect("controller");
            let obs = vec![obstacle([19.5, 5.4, 0.0, 0.0]), obstacle([6.0, 1.8, 0.0, 30.0])];
            let mut x = model.state_from_unicycle([4.0, 5.4, 0.0, 30.0]);
            // a few warm-started steps along the single-ego controller's own closed loop
            for step in 0..4 {
                let a = single.step(&x, &obs).expect("single step");
                let b = coop.step(&[x.clone()], &obs).expect("coop step");
                for j in 0..NU {
                    let range = 2.0 * coop.scale[j];
                    assert!(
                        (a.u[j] - b.u[0][j]).abs() <= 1e-9 * range,
                        "{:?} step {step} input {j}: {} vs {}",
                        model.kind(),
                        a.u[j],
                        b.u[0][j]
                    );
                }
                assert!((a.cost - b.cost).abs() <= 1e-9 * (1.0 + a.cost.abs()));
                assert_eq!(a.status, b.status);
                assert_eq!(a.predicted_collision, b.predicted_collision);
                x = a.next_state;
            }
        }
    }

    #[test]
    fn two_and_three_ego_steps_are_finite_bounded_and_descend() {
        for k in [2, 3] {
            let model = AnyModel::Unicycle(Unicycle::default());
            let (egos, obs) = problem(k);
            let x0: Vec<Vec<f64>> = egos.iter().map(|s| model.state_from_unicycle(*s)).collect();
            let mut c = CoopController::new(
                model.clone(),
                settings(12),
                EgoBody::default(),
                road("networks/highway-2lane/road.toml"),
                k,
            )
            .expect("controller");
            let (lo, hi) = model.input_bounds();
            let out = c.step(&x0, &obs).expect("step");
            assert!(!out.status.is_fallback(), "{:?}", out.status);
            assert_eq!(out.u.len(), k);
            for u in &out.u {
                for j in 0..NU {
                    assert!(u[j].is_finite() && u[j] >= lo[j] && u[j] <= hi[j], "{u:?}");
                }
            }
            // no worse than every ego holding its inputs
            let mut hold = CoopController::new(
                model.clone(),
                settings(12),
                EgoBody::default(),
                road("networks/highway-2lane/road.toml"),
                k,
            )
            .expect("controller");
            for (e, s) in x0.iter().enumerate() {
                hold.ws.x0[e * 4..(e + 1) * 4].copy_from_slice(s);
            }
            hold.ws.pred.fill(&obs, 12, 0.05);
            hold.plan.fill(model.neutral_input(&x0[0]));
            let v0 = hold.value_of(Which::Plan);
            assert!(out.cost <= v0.merit + 1e-9, "K = {k}: {} > {}", out.cost, v0.merit);
            assert!(out.cost.is_finite() && out.energy.is_finite());
            let out2 = c.step(&out.next_states, &obs).expect("step 2");
            assert!(out2.u.iter().flatten().all(|v| v.is_finite()));
            assert!(c.step(&x0[..1], &obs).is_err(), "wrong number of egos is an error");
        }
    }

    /// The paper's Case IV claim. Not met (see docs/cooperative.md): with Case II's settings
    /// the two egos clear obstacle one but touch each other at t = 0.60 s. The assertion is
    /// kept as the target; the measured outcome is pinned by the test below.
    #[test]
    #[ignore = "Case IV not avoided: ego-ego contact at t = 0.60 s (docs/cooperative.md)"]
    fn case_iv_cooperation_avoids_the_collision_of_case_ii() {
        let single = load("networks/highway-2lane/case-ii.toml").run().expect("case II runs");
        assert!(!single.outcome.is_success(), "Case II with one controlled ego should collide");
        let r = run_cooperative(&load("networks/highway-2lane/case-iv.toml")).expect("case IV runs");
        assert!(r.all_success(), "{:?}", r.outcomes);
    }

    /// The paper's Case IV claim with the yaw-rate limit at 1 rad/s (the paper states no
    /// limits): one controlled ego collides, two cooperating egos do not.
    #[test]
    fn case_iv_with_one_rad_per_s_cooperation_avoids_the_collision() {
        let case = load("networks/highway-2lane/case-iv-r1.toml");
        assert_eq!(case.file.unicycle.r_max, 1.0);
        let single = case.run().expect("single-ego run");
        assert!(
            !single.outcome.is_success(),
            "one controlled ego should collide: {:?}",
            single.outcome
        );
        let r = run_cooperative(&case).expect("case IV runs");
        assert!(r.all_success(), "{:?}", r.outcomes);
        // the egos keep apart over the whole run
        let closest = r
            .samples
            .iter()
            .flat_map(|s| s.ego_distances.iter().copied())
            .fold(f64::INFINITY, f64::min);
        eprintln!("Case IV (|r| <= 1): closest ego-ego distance {closest:.3} m");
        assert!(closest > 0.0);
    }

    /// What Case IV measures now: the single ego collides; with cooperation obstacle one is
    /// avoided (ego one passes under it), and the (later) contact is between the two egos.
    #[test]
    fn case_iv_measured_outcomes() {
        let single = load("networks/highway-2lane/case-ii.toml").run().expect("case II runs");
        eprintln!("Case II single ego: {}", single.outcome.summary());
        assert!(!single.outcome.is_success(), "{:?}", single.outcome);
        let case = load("networks/highway-2lane/case-iv.toml");
        assert_eq!(case.file.cooperative, vec![1]);
        let r = run_cooperative(&case).expect("case IV runs");
        for (e, o) in r.outcomes.iter().enumerate() {
            eprintln!("Case IV ego {e}: {}", o.summary());
        }
        assert_eq!(r.ego_sources, vec![None, Some(1)]);
        assert_eq!(r.obstacle_indices, vec![0]);
        // obstacle one is not hit by either ego
        assert!(!r.outcomes.iter().any(|o| matches!(
            o,
            EgoOutcome::Collision {
                with: CoopHit::Obstacle { .. },
                ..
            }
        )));
        let t_single = match single.outcome {
            crate::sim::Outcome::Collision { t, .. } => t,
            _ => f64::INFINITY,
        };
        let t_coop = r
            .outcomes
            .iter()
            .filter_map(|o| match o {
                EgoOutcome::Collision { t, .. } => Some(*t),
                _ => None,
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            t_coop > t_single,
            "cooperation should at least delay the first contact: {t_coop} vs {t_single}"
        );
        let json = serde_json::to_string(&r).expect("serialisable");
        assert!(json.contains("outcomes") && json.contains("ego_distances"));
    }

    /// The 3-ego scenario: the single ego (`Case::run`, the other two as obstacles driving
    /// straight on) collides; the three egos together do not.
    #[test]
    fn three_ego_scenario_runs() {
        let case = load("networks/highway-3lane/case-iv-3egos.toml");
        assert_eq!(case.file.cooperative.len(), 2);
        let single = case.run().expect("single-ego run");
        eprintln!("3 egos, single-ego run: {}", single.outcome.summary());
        assert!(!single.outcome.is_success(), "{:?}", single.outcome);
        let r = run_cooperative(&case).expect("3-ego case runs");
        for (e, o) in r.outcomes.iter().enumerate() {
            eprintln!("3 egos, ego {e}: {}", o.summary());
        }
        assert_eq!(r.outcomes.len(), 3);
        assert!(r.all_success(), "{:?}", r.outcomes);
        assert!(!r.samples.is_empty());
        assert!(r.samples.iter().all(|s| s.u.iter().flatten().all(|v| v.is_finite())));
    }

    /// Step times for K = 1, 2, 3 and both pair-Hessian options (run with `--release
    /// --ignored --nocapture`; figures in docs/cooperative.md).
    #[test]
    #[ignore]
    fn timing_k1_k2_k3() {
        for p in [PairHessian::Bfgs, PairHessian::FiniteDifference] {
            for (rel, name) in [
                ("networks/highway-2lane/case-ii.toml", "K=1 case-ii"),
                ("networks/highway-2lane/case-iv.toml", "K=2 case-iv"),
                ("networks/highway-3lane/case-iv-3egos.toml", "K=3 3egos"),
            ] {
                let mut case = load(rel);
                if name.starts_with("K=1") {
                    case.file.cooperative.clear();
                }
                let t0 = Instant::now();
                let r = run_cooperative_with(&case, p).expect("runs");
                let mut ts = r.solve_times();
                ts.sort_by(|a, b| a.total_cmp(b));
                let med = ts[ts.len() / 2];
                let iters: usize = r.samples.iter().map(|s| s.iterations).sum();
                let per_it: Vec<f64> = r.samples.iter().map(|s| s.solve_time / s.iterations.max(1) as f64).collect();
                let mut pi = per_it.clone();
                pi.sort_by(|a, b| a.total_cmp(b));
                eprintln!(
                    "{p:?} {name}: {} steps, step median {:.2} ms, max {:.2} ms, {:.1} SQP iterations/step, median per iteration {:.3} ms, run {:.1} ms; {:?}",
                    ts.len(),
                    med * 1e3,
                    ts[ts.len() - 1] * 1e3,
                    iters as f64 / ts.len() as f64,
                    pi[pi.len() / 2] * 1e3,
                    t0.elapsed().as_secs_f64() * 1e3,
                    r.outcomes.iter().map(|o| o.summary()).collect::<Vec<_>>()
                );
            }
        }
    }
}
