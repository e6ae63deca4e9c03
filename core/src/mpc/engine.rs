//! The SQP engine over a stack of K ≥ 1 egos: one control step from the egos' states.
//!
//! Per step: the obstacles' prediction and the road window; the warm start (the previous plan
//! shifted by one stage, with its curvature memory) and, on a cold start or a newly predicted
//! collision, the multi-start; SQP iterations (linearise → QP → Armijo line search); the
//! mitigation switch; a safety net that never hands out NaN. [`super::Controller`] (K = 1) and
//! [`super::CoopController`] (K egos) are views of this engine.

use super::clock::StepClock;
use super::qp::QpSeam;
use super::workspace::Workspace;
use super::{
    check_obstacles, check_state, ControllerMemory, Mode, MpcError, MpcSettings, PairHessian, PredictedContact, QpBackend, SolveReport,
    SolveStatus,
};
use crate::geometry::v2;
use crate::model::{AnyModel, VehicleModel, NU};
use crate::scene::{EgoBody, Obstacle, Road, Scene};

/// The SQP stops when an accepted step changes the merit by less than this, relatively
/// (the plan is then converged to far better than the controller's resolution: a merit of
/// ~10³ changes by ~10⁻⁴).
const REL_TOL: f64 = 1e-7;

/// Merit and collision summary of a stacked plan.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlanValue {
    /// Σ_k [Σ_e E_e + Σ_pairs E_ij] + ρ·penalties + input regularisation
    pub merit: f64,
    /// Σ_k of the energies alone
    pub energy: f64,
    /// the energies at stage 1
    pub energy1: f64,
    /// largest overlap depth over the horizon (≤ 0 when collision-free)
    pub max_pen: f64,
}

impl PlanValue {
    /// A plan is better when it is collision-free and the other is not, or else has lower merit.
    pub fn better_than(&self, other: &PlanValue) -> bool {
        match (self.max_pen <= 0.0, other.max_pen <= 0.0) {
            (true, false) => true,
            (false, true) => false,
            _ => self.merit < other.merit,
        }
    }
}

/// Which stacked plan an evaluation rolls out: the plan, or the trial plan of the line search
/// and the multi-start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Which {
    Plan,
    Try,
}

/// How one step of the engine ended (the views add the inputs and next states).
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepSummary {
    pub status: SolveStatus,
    pub iterations: usize,
    pub qp_iterations: usize,
    pub value: PlanValue,
    pub solve_time: f64,
    pub cpu_time: Option<f64>,
}

impl StepSummary {
    /// The report the step outputs carry.
    pub fn report(&self) -> SolveReport {
        SolveReport {
            status: self.status,
            iterations: self.iterations,
            qp_iterations: self.qp_iterations,
            cost: self.value.merit,
            energy: self.value.energy,
            energy_next: self.value.energy1,
            predicted_collision: self.value.max_pen > 0.0,
            solve_time: self.solve_time,
            cpu_time: self.cpu_time,
        }
    }
}

/// The SQP controller of K egos sharing one optimisation.
#[derive(Debug, Clone)]
pub(crate) struct Engine {
    pub model: AnyModel,
    pub settings: MpcSettings,
    pub scene: Scene,
    /// the whole road; `scene.road` is its window around the egos when it has polylines
    pub road_full: Road,
    pub n_egos: usize,
    pub pairs: Vec<(usize, usize)>,
    pub pair_hessian: PairHessian,
    pub ws: Workspace,
    /// stacked plan, ego e stage k at `e·N + k`
    pub plan: Vec<[f64; NU]>,
    pub has_plan: bool,
    /// whether the last step's plan predicted a collision
    pub collision_predicted: bool,
    /// each ego's mode and predicted first contact in the last step
    pub mode: Vec<Mode>,
    pub contact: Vec<Option<PredictedContact>>,
    pub scale: [f64; NU],
    pub center: [f64; NU],
    /// `settings.freeze_after_contact` (see problem.rs); linearise needs `ws.hit` to hold the
    /// plan's first contacts: every path that changes the plan evaluates it
    pub freeze: bool,
}

impl Engine {
    pub fn new(model: AnyModel, settings: MpcSettings, body: EgoBody, road: Road, n_egos: usize) -> Result<Self, MpcError> {
        settings.validate()?;
        let dt_max = model.euler_dt_max();
        if settings.dt >= dt_max {
            return Err(MpcError::Settings(crate::limits::FieldError {
                field: "mpc.dt".into(),
                value: settings.dt.to_string(),
                why: format!(
                    "must be below {dt_max:.4} s for the {} model: its explicit Euler prediction is unstable \
                     beyond (lower `mpc.dt`, or raise `bicycle.u_floor`)",
                    model.kind()
                ),
            }));
        }
        if n_egos == 0 {
            return Err(MpcError::Memory {
                why: "a controller needs at least one ego".into(),
            });
        }
        let n = settings.horizon;
        let nx = model.nx();
        let pairs: Vec<(usize, usize)> = (0..n_egos).flat_map(|i| (i + 1..n_egos).map(move |j| (i, j))).collect();
        let (lo, hi) = model.input_bounds();
        let scale = [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])];
        let center = [0.5 * (hi[0] + lo[0]), 0.5 * (hi[1] + lo[1])];
        let qp = QpSeam::new(settings.qp, n_egos, n, nx)?;
        let ws = Workspace::new(n_egos, n, nx, pairs.len(), qp);
        Ok(Engine {
            scene: Scene {
                body,
                charges: settings.charges.clone(),
                road: road.clone(),
            },
            road_full: road,
            model,
            pairs,
            pair_hessian: PairHessian::default(),
            ws,
            plan: vec![[0.0; NU]; n_egos * n],
            has_plan: false,
            collision_predicted: false,
            mode: vec![Mode::Avoid; n_egos],
            contact: vec![None; n_egos],
            scale,
            center,
            freeze: settings.freeze_after_contact,
            n_egos,
            settings,
        })
    }

    /// The QP backend that runs (`settings.qp` resolved).
    pub fn qp_backend(&self) -> QpBackend {
        self.ws.qp.backend()
    }

    /// Ego e's plan.
    pub fn plan_of(&self, e: usize) -> &[[f64; NU]] {
        let n = self.settings.horizon;
        &self.plan[e * n..(e + 1) * n]
    }

    // -----------------------------------------------------------------------------------
    // memory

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
            mitigating: self.mode.contains(&Mode::Mitigate),
            mitigating_egos: self.mode.iter().map(|&m| m == Mode::Mitigate).collect(),
            hp: self
                .ws
                .hp
                .iter()
                .map(|h| std::array::from_fn(|r| std::array::from_fn(|c| h[r * 6 + c])))
                .collect(),
            hp_valid: self.ws.hp_valid.clone(),
            pp_prev: self.ws.pp_prev.clone(),
            gp_prev: self.ws.gp_prev.clone(),
        }
    }

    pub fn restore_memory(&mut self, m: &ControllerMemory) -> Result<(), MpcError> {
        let (n, ne, np) = (self.settings.horizon, self.n_egos, self.pairs.len());
        let (ns, nps) = (ne * (n + 1), np * (n + 1));
        let fits = m.plan.len() == ne * n
            && [m.hk.len(), m.hk_valid.len(), m.pose_prev.len(), m.g_prev.len()]
                .iter()
                .all(|&l| l == ns)
            && [m.hp.len(), m.hp_valid.len(), m.pp_prev.len(), m.gp_prev.len()]
                .iter()
                .all(|&l| l == nps)
            && (m.mitigating_egos.is_empty() || m.mitigating_egos.len() == ne);
        if !fits {
            return Err(MpcError::Memory {
                why: format!(
                    "memory of {} plan inputs does not fit a controller of {ne} ego(s) with horizon {n}",
                    m.plan.len()
                ),
            });
        }
        if !(m.mu.is_finite() && m.mu > 0.0) {
            return Err(MpcError::Memory {
                why: format!("damping {} must be positive", m.mu),
            });
        }
        if !m.plan.iter().flatten().all(|v| v.is_finite()) {
            return Err(MpcError::Memory {
                why: "the plan must be finite".into(),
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
        for (h, m) in self.ws.hp.iter_mut().zip(&m.hp) {
            h.copy_from_slice(m.as_flattened());
        }
        self.ws.hp_valid.copy_from_slice(&m.hp_valid);
        self.ws.pp_prev.copy_from_slice(&m.pp_prev);
        self.ws.gp_prev.copy_from_slice(&m.gp_prev);
        for e in 0..ne {
            let on = if m.mitigating_egos.is_empty() {
                m.mitigating
            } else {
                m.mitigating_egos[e]
            };
            self.mode[e] = if on { Mode::Mitigate } else { Mode::Avoid };
        }
        self.ws.grad_cached = false;
        Ok(())
    }

    /// Replace the plan (stacked, `n_egos·N` inputs); the curvature memory belongs to the old
    /// plan and is reseeded.
    pub fn set_plan(&mut self, plan: &[[f64; NU]], has_plan: bool) {
        let n = self.plan.len().min(plan.len());
        self.plan[..n].copy_from_slice(&plan[..n]);
        self.has_plan = has_plan;
        self.ws.hk_valid.fill(false);
        self.ws.hp_valid.fill(false);
        self.ws.grad_cached = false;
    }

    /// Forget the plan (the next step starts cold).
    pub fn reset(&mut self) {
        self.has_plan = false;
        self.collision_predicted = false;
        self.mode.fill(Mode::Avoid);
        self.contact.fill(None);
        self.ws.mu = 1e-6;
        self.ws.hk_valid.fill(false);
        self.ws.hp_valid.fill(false);
        self.ws.grad_cached = false;
    }

    // -----------------------------------------------------------------------------------
    // one step

    /// Check the egos' states (one per ego) and the obstacles, and load the states.
    pub fn load_states<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle]) -> Result<(), MpcError> {
        if x0.len() != self.n_egos {
            return Err(MpcError::EgoCount {
                got: x0.len(),
                want: self.n_egos,
            });
        }
        for x in x0 {
            check_state(&self.model, x.as_ref())?;
        }
        check_obstacles(obstacles)?;
        self.ws.obstacles.clear();
        self.ws.obstacles.extend_from_slice(obstacles);
        let nx = self.model.nx();
        for (e, x) in x0.iter().enumerate() {
            self.ws.x0[e * nx..(e + 1) * nx].copy_from_slice(x.as_ref());
        }
        Ok(())
    }

    /// The scene of this step: the obstacles' prediction and the road window around the egos
    /// (polyline charges beyond what the horizon can reach add a nearly constant energy).
    pub fn load_scene(&mut self, obstacles: &[Obstacle]) {
        self.ws.grad_cached = false;
        self.ws.qp_iters = 0;
        let (n, nx, ne, dt) = (self.settings.horizon, self.model.nx(), self.n_egos, self.settings.dt);
        self.ws.pred.fill(obstacles, n, dt);
        if self.road_full.polyline_segments() == 0 {
            return;
        }
        let s = self.model.speed_index();
        let x0 = &self.ws.x0;
        let (mut cx, mut cy) = (0.0, 0.0);
        for e in 0..ne {
            cx += x0[e * nx] / ne as f64;
            cy += x0[e * nx + 1] / ne as f64;
        }
        let mut reach: f64 = 0.0;
        for e in 0..ne {
            let x = &x0[e * nx..(e + 1) * nx];
            let off = if ne == 1 { 0.0 } else { (x[0] - cx).hypot(x[1] - cy) };
            reach = reach.max(off + x[s].abs() * dt * n as f64 + 20.0);
        }
        let c = if ne == 1 { v2(x0[0], x0[1]) } else { v2(cx, cy) };
        self.road_full.window_into(c, reach, &mut self.scene.road);
    }

    /// Warm start (the shifted previous plan, or the neutral plan) and multi-start; returns
    /// whether a previous plan existed and the value of the start plan.
    pub fn start(&mut self) -> (bool, PlanValue) {
        let fresh = !self.has_plan;
        if self.has_plan {
            self.shift_plan();
        } else {
            self.ws.hk_valid.fill(false);
            self.ws.hp_valid.fill(false);
            let (n, nx) = (self.settings.horizon, self.model.nx());
            for e in 0..self.n_egos {
                let u0 = self.model.neutral_input(&self.ws.x0[e * nx..(e + 1) * nx]);
                self.plan[e * n..(e + 1) * n].fill(u0);
            }
        }
        let prev_plan_valid = self.has_plan;
        self.ws.u_best.copy_from_slice(&self.plan);
        let mut best = self.value_of(Which::Plan);
        // multi-start on a cold start and when a collision is newly predicted (once the
        // extremes did not help, repeating them every step would only cost time)
        if self.settings.multi_start && (fresh || (best.max_pen > 0.0 && !self.collision_predicted)) {
            best = self.multi_start(best);
        }
        (prev_plan_valid, best)
    }

    /// Every plan and the curvature memory move one stage earlier (the same absolute time one
    /// control period later); the last stage repeats the one before.
    fn shift_plan(&mut self) {
        let n = self.settings.horizon;
        for e in 0..self.n_egos {
            let r = e * (n + 1)..(e + 1) * (n + 1);
            shift(&mut self.plan[e * n..(e + 1) * n]);
            shift(&mut self.ws.hk[r.clone()]);
            shift(&mut self.ws.hk_valid[r.clone()]);
            shift(&mut self.ws.pose_prev[r.clone()]);
            shift(&mut self.ws.g_prev[r]);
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
    }

    /// Mitigation switch, SQP and safety net of a step from the start plan `best`.
    pub fn solve(&mut self, t0: StepClock, prev_plan_valid: bool, best: PlanValue) -> StepSummary {
        let (mut status, iters, mut cur) = self.sqp(best, t0);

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
        // the sub-stepped check of the plan: escape, or where the collision happens when it
        // is unavoidable (mitigation.rs)
        cur = self.mitigate(cur.max_pen > 0.0).unwrap_or(cur);
        self.collision_predicted = cur.max_pen > 0.0;
        StepSummary {
            status,
            iterations: iters,
            qp_iterations: self.ws.qp_iters,
            value: cur,
            solve_time: t0.wall(),
            cpu_time: t0.cpu(),
        }
    }

    /// SQP iterations from the current plan with value `start`.
    fn sqp(&mut self, start: PlanValue, t0: StepClock) -> (SolveStatus, usize, PlanValue) {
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
            if self.settings.time_limit > 0.0 && t0.wall() > self.settings.time_limit {
                status = SolveStatus::TimeLimit;
                break;
            }
        }
        (status, iters, cur)
    }

    /// Solve the QP of the current linearisation for the scaled step `ws.d`. None when it
    /// failed.
    pub(crate) fn qp_step(&mut self) -> Option<()> {
        let (ne, n) = (self.n_egos, self.settings.horizon);
        let ws = &mut self.ws;
        ws.qp_iters += ws.qp.solve(ne, n, &ws.grad, &ws.lo, &ws.hi, &mut ws.d)?;
        Some(())
    }

    /// Armijo backtracking on the merit along the QP step; never moves a collision-free plan
    /// into collision. Accepts into `plan`. The full step is evaluated with its gradients when
    /// the last full step was accepted (the next linearisation then needs no second
    /// evaluation), else by value only like the shorter steps: a `Dual3` evaluation's value is
    /// bitwise the `f64` one, so this choice changes the cost of a step, never its plan.
    fn line_search(&mut self, cur: PlanValue) -> Option<PlanValue> {
        let mut slope = 0.0;
        for (g, d) in self.ws.grad.iter().zip(&self.ws.d) {
            slope += g * d;
        }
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
            let first = alpha == 1.0 && self.ws.full_step_accepted;
            let v = self.value_of_impl(Which::Try, first);
            let keep_out = cur.max_pen <= 0.0 && v.max_pen > 0.0;
            if !keep_out && v.merit <= cur.merit + 1e-4 * alpha * slope {
                self.plan.copy_from_slice(&self.ws.u_try);
                std::mem::swap(&mut self.ws.z, &mut self.ws.z_try);
                std::mem::swap(&mut self.ws.hit, &mut self.ws.hit_try);
                if first {
                    std::mem::swap(&mut self.ws.g_own, &mut self.ws.g_own_try);
                    self.ws.grad_cached = true;
                }
                self.ws.full_step_accepted = alpha == 1.0;
                return Some(v);
            }
            alpha *= 0.5;
        }
        self.ws.full_step_accepted = false;
        None
    }

    /// The single-ego start plans (steering {left, straight, right} × longitudinal {brake,
    /// hold, accelerate} held over the horizon, then four two-phase swerves), tried one ego at
    /// a time while the others keep the best plan so far: 13 candidates for one ego; for K ≥ 2
    /// two passes over the egos (26·K), so that the first egos' choice is made again against
    /// the others' chosen plans rather than their neutral ones (docs/cooperative.md).
    fn multi_start(&mut self, mut best: PlanValue) -> PlanValue {
        let (n, nx) = (self.settings.horizon, self.model.nx());
        let (lo, hi) = self.model.input_bounds();
        let b = self.model.braking_input();
        // steering index: 0 for the unicycle (r), 1 for the bicycle (δ); braking on the other
        let (steer, lon) = match self.model {
            AnyModel::Unicycle(_) => (0, 1),
            AnyModel::Bicycle(_) => (1, 0),
        };
        let switch = (n / 3).max(1);
        let passes = if self.n_egos > 1 { 2 } else { 1 };
        let ne = self.n_egos;
        for e in (0..passes).flat_map(|_| 0..ne) {
            let neutral = self.model.neutral_input(&self.ws.x0[e * nx..(e + 1) * nx]);
            let mut cands = [(neutral, neutral); 13];
            let mut c = 0;
            for s1 in [hi[steer], neutral[steer], lo[steer]] {
                for l in [b[lon], neutral[lon], hi[lon]] {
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
                if v.better_than(&best) {
                    best = v;
                    self.plan.copy_from_slice(&self.ws.u_try);
                }
            }
        }
        // restore the plan's rollout buffer
        self.value_of(Which::Plan)
    }
}

/// Stage k's memory moves to stage k − 1; the last stage keeps a copy of the one before.
fn shift<T: Copy>(v: &mut [T]) {
    let n = v.len();
    v.rotate_left(1);
    if n >= 2 {
        v[n - 1] = v[n - 2];
    }
}
