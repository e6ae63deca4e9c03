//! The public faces of the engine: [`CoopController`] (K ≥ 1 egos sharing one optimisation,
//! paper Case IV) and [`Controller`], its one-ego view (K = 1, one-ego inputs and outputs). One
//! SQP engine serves both: with K = 1 they are the same controller, step for step.

use super::clock::StepClock;
use super::engine::{Engine, StepSummary, Which};
use super::{
    ControllerMemory, CoopStepOutput, Mode, MpcError, MpcSettings, PairHessian, PlanMerit, PredictedContact, QpBackend, StepOutput,
};
use crate::model::{AnyModel, VehicleModel, NU, NX_MAX};
use crate::scene::{EgoBody, Obstacle, Road, Scene};

impl Engine {
    /// One control step from the egos' states `x0` (one per ego) among `obstacles`.
    fn step_egos<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle]) -> Result<StepSummary, MpcError> {
        self.load_states(x0, obstacles)?;
        let t0 = StepClock::start();
        self.load_scene(obstacles);
        let (prev_plan_valid, best) = self.start();
        Ok(self.solve(t0, prev_plan_valid, best))
    }

    /// The stacked plan the SQP of a step would start from (shift or multi-start), without
    /// solving; the engine is left unchanged.
    fn initial_plan_egos<S: AsRef<[f64]>>(&self, x0: &[S], obstacles: &[Obstacle]) -> Result<Vec<[f64; NU]>, MpcError> {
        let mut c = self.clone();
        c.load_states(x0, obstacles)?;
        c.load_scene(obstacles);
        c.start();
        Ok(c.plan)
    }

    fn check_plan_len(&self, plan: &[[f64; NU]], what: &str) -> Result<(), MpcError> {
        let want = self.n_egos * self.settings.horizon;
        if plan.len() != want {
            return Err(MpcError::Memory {
                why: format!(
                    "{what} has {} inputs, {} ego(s) × horizon {} need {want}",
                    plan.len(),
                    self.n_egos,
                    self.settings.horizon
                ),
            });
        }
        Ok(())
    }

    /// The merit of the stacked input sequence `plan` from `x0`; plan and memory unchanged.
    fn evaluate_plan_egos<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle], plan: &[[f64; NU]]) -> Result<PlanMerit, MpcError> {
        self.check_plan_len(plan, "plan")?;
        self.load_states(x0, obstacles)?;
        self.load_scene(obstacles);
        self.ws.u_try.copy_from_slice(plan);
        let v = self.value_of(Which::Try);
        Ok(PlanMerit {
            merit: v.merit,
            energy: v.energy,
            max_penetration: v.max_pen,
        })
    }

    /// The SQP of a step from the warm start `warm`, without shift and multi-start.
    fn solve_from_egos<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle], warm: &[[f64; NU]]) -> Result<StepSummary, MpcError> {
        self.check_plan_len(warm, "warm start")?;
        self.load_states(x0, obstacles)?;
        let t0 = StepClock::start();
        self.load_scene(obstacles);
        self.set_plan(warm, true);
        self.ws.u_best.copy_from_slice(&self.plan);
        let best = self.value_of(Which::Plan);
        Ok(self.solve(t0, true, best))
    }

    /// Ego e's first input and predicted next state z_1 (from the loaded initial state).
    fn first_move(&self, e: usize) -> ([f64; NU], Vec<f64>) {
        let (n, nx) = (self.settings.horizon, self.model.nx());
        let mut next = [0.0; NX_MAX];
        let u = self.plan[e * n];
        self.model
            .euler_step(&self.ws.x0[e * nx..(e + 1) * nx], &u, self.settings.dt, &mut next[..nx]);
        (u, next[..nx].to_vec())
    }

    /// Predicted states z_0 … z_N of ego e's plan from `x0`.
    fn predicted_states(&self, e: usize, x0: &[f64]) -> Vec<Vec<f64>> {
        let nx = self.model.nx();
        let mut z = vec![x0.to_vec()];
        let mut cur = x0.to_vec();
        let mut next = vec![0.0; nx];
        for u in self.plan_of(e) {
            self.model.euler_step(&cur, u, self.settings.dt, &mut next);
            cur.copy_from_slice(&next);
            z.push(cur.clone());
        }
        z
    }
}

/// The APF+MPC controller of one ego vehicle: the one-ego view of [`CoopController`] (the
/// same engine, K = 1), with one-ego inputs and outputs. Everything else (settings, model,
/// scene, road, memory, reset, …) is the cooperative controller's, through `Deref`.
#[derive(Debug, Clone)]
pub struct Controller {
    inner: CoopController,
}

impl std::ops::Deref for Controller {
    type Target = CoopController;
    fn deref(&self) -> &CoopController {
        &self.inner
    }
}

impl std::ops::DerefMut for Controller {
    fn deref_mut(&mut self) -> &mut CoopController {
        &mut self.inner
    }
}

impl Controller {
    /// A controller for `model` with `settings`, ego `body` and `road`.
    pub fn new(model: AnyModel, settings: MpcSettings, body: EgoBody, road: Road) -> Result<Self, MpcError> {
        Ok(Controller {
            inner: CoopController::new(model, settings, body, road, 1)?,
        })
    }

    fn output(&self, s: StepSummary) -> StepOutput {
        let (u, next_state) = self.inner.engine.first_move(0);
        StepOutput {
            u,
            solve: s.report(),
            next_state,
            mode: self.inner.engine.mode[0],
            contact: self.inner.engine.contact[0],
        }
    }

    /// One control step: plan from state `x0` among `obstacles` (their current states and
    /// known inputs); returns the first input. Bad inputs are errors; numerical trouble is a
    /// status with a safe fallback, never NaN.
    pub fn step(&mut self, x0: &[f64], obstacles: &[Obstacle]) -> Result<StepOutput, MpcError> {
        let s = self.inner.engine.step_egos(&[x0], obstacles)?;
        Ok(self.output(s))
    }

    /// The plan the SQP of [`Controller::step`] would start from at `x0` (the shifted previous
    /// plan, or the best multi-start plan when the step runs the multi-start), without solving:
    /// the warm start to hand to another solver. The controller is left unchanged.
    pub fn initial_plan(&self, x0: &[f64], obstacles: &[Obstacle]) -> Result<Vec<[f64; NU]>, MpcError> {
        self.inner.initial_plan(&[x0], obstacles)
    }

    /// The merit of [`Controller::step`] (Σ_k E(z_k) + ρ·penalty + input regularisation, with
    /// the penalty weight currently in force) of the input sequence `plan` (N inputs) from
    /// `x0`, with the states rolled out by the Euler model: the yardstick for comparing plans
    /// of different solvers. The controller's plan and memory are unchanged.
    pub fn evaluate_plan(&mut self, x0: &[f64], obstacles: &[Obstacle], plan: &[[f64; NU]]) -> Result<PlanMerit, MpcError> {
        self.inner.evaluate_plan(&[x0], obstacles, plan)
    }

    /// Solve one state from the given warm start `warm` (N inputs): the SQP of
    /// [`Controller::step`] without the shift of the previous plan and without the
    /// multi-start. The curvature memory is reseeded; the mitigation mode in force is kept.
    pub fn solve_from(&mut self, x0: &[f64], obstacles: &[Obstacle], warm: &[[f64; NU]]) -> Result<StepOutput, MpcError> {
        let s = self.inner.engine.solve_from_egos(&[x0], obstacles, warm)?;
        Ok(self.output(s))
    }

    /// The current plan (inputs u_0 … u_{N−1}).
    pub fn plan(&self) -> &[[f64; NU]] {
        self.inner.plan(0)
    }
    /// The mode of the last step (mitigation: the collision was unavoidable).
    pub fn mode(&self) -> Mode {
        self.inner.engine.mode[0]
    }
    /// Predicted states z_0 … z_N of the current plan from `x0` (row-major, `nx` each).
    pub fn predicted_states(&self, x0: &[f64]) -> Vec<Vec<f64>> {
        self.inner.predicted_states(0, x0)
    }
}

/// The APF+MPC controller of K egos sharing one optimisation: the total potential energy of
/// the system over the horizon (see `docs/cooperative.md`).
#[derive(Debug, Clone)]
pub struct CoopController {
    engine: Engine,
}

impl CoopController {
    /// A controller for `n_egos` egos, all of `model` and `body`, on `road`.
    pub fn new(model: AnyModel, settings: MpcSettings, body: EgoBody, road: Road, n_egos: usize) -> Result<Self, MpcError> {
        Ok(CoopController {
            engine: Engine::new(model, settings, body, road, n_egos)?,
        })
    }

    fn output(&self, s: StepSummary) -> CoopStepOutput {
        let (u, next_states) = (0..self.engine.n_egos).map(|e| self.engine.first_move(e)).unzip();
        CoopStepOutput {
            u,
            solve: s.report(),
            next_states,
            modes: self.engine.mode.clone(),
            contacts: self.engine.contact.clone(),
        }
    }

    /// One control step for all egos from their states `x0` (one per ego, in order) among the
    /// uncontrolled `obstacles` (current states and known inputs). Returns each ego's first
    /// input. Bad inputs are errors; numerical trouble is a status with a safe fallback.
    pub fn step<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle]) -> Result<CoopStepOutput, MpcError> {
        let s = self.engine.step_egos(x0, obstacles)?;
        Ok(self.output(s))
    }

    /// The stacked plan (ego-major: ego e's input k at `e·N + k`) the SQP of a step would start
    /// from, without solving; the controller is left unchanged.
    pub fn initial_plan<S: AsRef<[f64]>>(&self, x0: &[S], obstacles: &[Obstacle]) -> Result<Vec<[f64; NU]>, MpcError> {
        self.engine.initial_plan_egos(x0, obstacles)
    }

    /// The merit of the stacked input sequence `plan` (K·N inputs, ego-major) from `x0`; the
    /// controller's plan and memory are unchanged.
    pub fn evaluate_plan<S: AsRef<[f64]>>(&mut self, x0: &[S], obstacles: &[Obstacle], plan: &[[f64; NU]]) -> Result<PlanMerit, MpcError> {
        self.engine.evaluate_plan_egos(x0, obstacles, plan)
    }

    /// The SQP of a step from the stacked warm start `warm`, without shift and multi-start.
    pub fn solve_from<S: AsRef<[f64]>>(
        &mut self,
        x0: &[S],
        obstacles: &[Obstacle],
        warm: &[[f64; NU]],
    ) -> Result<CoopStepOutput, MpcError> {
        let s = self.engine.solve_from_egos(x0, obstacles, warm)?;
        Ok(self.output(s))
    }

    pub fn settings(&self) -> &MpcSettings {
        &self.engine.settings
    }
    pub fn model(&self) -> &AnyModel {
        &self.engine.model
    }
    pub fn scene(&self) -> &Scene {
        &self.engine.scene
    }
    /// The full road.
    pub fn road(&self) -> &Road {
        &self.engine.road_full
    }
    /// Whether a previous plan exists (warm start).
    pub fn has_plan(&self) -> bool {
        self.engine.has_plan
    }
    /// Replace the plan (stacked, ego-major; used to restore a saved controller state).
    pub fn set_plan(&mut self, plan: &[[f64; NU]], has_plan: bool) {
        self.engine.set_plan(plan, has_plan);
    }
    /// Levenberg–Marquardt damping carried between steps (part of the controller's memory).
    pub fn damping(&self) -> f64 {
        self.engine.ws.mu
    }
    pub fn set_damping(&mut self, mu: f64) {
        if mu.is_finite() && mu > 0.0 {
            self.engine.ws.mu = mu;
        }
    }
    pub fn n_egos(&self) -> usize {
        self.engine.n_egos
    }
    /// The QP backend that runs (`settings.qp` resolved).
    pub fn qp_backend(&self) -> QpBackend {
        self.engine.qp_backend()
    }
    pub fn pair_hessian(&self) -> PairHessian {
        self.engine.pair_hessian
    }
    /// Choose the approximation of the ego–ego Hessian blocks (forgets their memory).
    pub fn set_pair_hessian(&mut self, p: PairHessian) {
        self.engine.pair_hessian = p;
        self.engine.ws.hp_valid.fill(false);
    }
    /// The plan of ego `e` (inputs u_0 … u_{N−1}).
    pub fn plan(&self, e: usize) -> &[[f64; NU]] {
        self.engine.plan_of(e)
    }
    /// A copy of the controller's memory between steps (all egos).
    pub fn memory(&self) -> ControllerMemory {
        self.engine.memory()
    }
    /// Restore a memory taken from a controller with the same number of egos and horizon.
    pub fn restore_memory(&mut self, m: &ControllerMemory) -> Result<(), MpcError> {
        self.engine.restore_memory(m)
    }
    /// Forget the plans (the next step starts cold).
    pub fn reset(&mut self) {
        self.engine.reset();
    }
    /// Each ego's mode in the last step (mitigation: its collision was unavoidable).
    pub fn modes(&self) -> &[Mode] {
        &self.engine.mode
    }
    /// Each ego's predicted first contact in the last step (when its plan predicted one).
    pub fn contacts(&self) -> &[Option<PredictedContact>] {
        &self.engine.contact
    }
    /// Predicted states z_0 … z_N of ego `e`'s plan from `x0`.
    pub fn predicted_states(&self, e: usize, x0: &[f64]) -> Vec<Vec<f64>> {
        self.engine.predicted_states(e, x0)
    }
}
