//! The engine's buffers, sized once by (K egos, horizon N, state size n_x) and reused by every
//! step: nothing is allocated in the solve, nor in the sub-stepped check and the mitigation
//! decision while no contact is predicted (test `core/tests/allocations.rs`; a predicted contact
//! allocates its contact region).
//!
//! Layout: ego e's stage k lives at `e·(N+1) + k` (states, pose gradients, Hessian blocks),
//! its input k and its Jacobians (A_k, B_k) at `e·N + k`, pair p's stage k at `p·(N+1) + k`.

use super::contact::{Locator, PredictedContact};
use super::mitigation::Mode;
use super::qp::QpSeam;
use crate::model::NU;
use crate::scene::{Obstacle, Prediction};

/// Preallocated buffers of one engine.
#[derive(Clone, Debug)]
pub(crate) struct Workspace {
    /// stacked initial states, `nx` per ego
    pub x0: Vec<f64>,
    /// states of the plan and of the line search's trial plan
    pub z: Vec<f64>,
    pub z_try: Vec<f64>,
    /// Euler Jacobians A_k (nx × nx) and B_k (nx × NU)
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    /// merit gradient w.r.t. each ego's pose (its own terms plus its pairs')
    pub gz: Vec<[f64; 3]>,
    /// each ego's own stage-merit gradient (obstacles and road), at the plan and at the trial
    pub g_own: Vec<[f64; 3]>,
    pub g_own_try: Vec<[f64; 3]>,
    /// whether `g_own` already holds the gradients at the plan (from the line search)
    pub grad_cached: bool,
    /// whether the last line search accepted the full step: the next one then evaluates its
    /// full step with the gradients (likely needed next), else by value only
    pub full_step_accepted: bool,
    /// each ego's own 3×3 stage-Hessian block (row-major) and its BFGS memory
    pub hk: Vec<[f64; 9]>,
    pub hk_valid: Vec<bool>,
    pub pose_prev: Vec<[f64; 3]>,
    pub g_prev: Vec<[f64; 3]>,
    /// each pair's 6×6 block (poses of (i, j) stacked) and its BFGS memory
    pub hp: Vec<[f64; 36]>,
    pub hp_valid: Vec<bool>,
    pub pp_prev: Vec<[f64; 6]>,
    pub gp_prev: Vec<[f64; 6]>,
    /// gradient of the merit in the scaled inputs, the step's bounds and the step
    pub grad: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub d: Vec<f64>,
    /// first contact stage of each ego, then of each pair, in the plan's and the trial's
    /// rollout (N + 1: none), and the merit and energy of that stage (repeated after it)
    pub hit: Vec<usize>,
    pub hit_try: Vec<usize>,
    pub frozen: Vec<(f64, f64)>,
    /// the adjoint λ_{k+1} = ∂merit/∂z_{k+1} of each ego's step k (nx each, ego-major)
    pub lam: Vec<f64>,
    /// each ego's dynamics curvature at stage k (nx × nx, `settings.dynamics_curvature`)
    pub hx: Vec<f64>,
    /// the stage blocks as the QP sees them (weighted by how often a stage counts)
    pub hq: Vec<[f64; 9]>,
    pub hpq: Vec<[f64; 36]>,
    /// the trial plan and the start plan of the step (the fallback)
    pub u_try: Vec<[f64; NU]>,
    pub u_best: Vec<[f64; NU]>,
    /// the obstacles of the step, and their predicted footprints over the horizon
    pub obstacles: Vec<Obstacle>,
    pub pred: Prediction,
    /// mitigation mode: the first-contact locator, the escape plans and their first contacts,
    /// each ego's mode in the step before, its contact under a plan, whether its plan was
    /// replaced, and the escape plans tied by the mitigation's measures
    pub locator: Locator,
    pub candidates: Vec<[f64; NU]>,
    pub firsts: Vec<Option<PredictedContact>>,
    pub mode_before: Vec<Mode>,
    pub contacts: Vec<Option<PredictedContact>>,
    pub replaced: Vec<bool>,
    pub tied: Vec<usize>,
    /// the QP subproblem: its data and its solver
    pub qp: QpSeam,
    /// QP iterations of the current step
    pub qp_iters: usize,
    /// Levenberg–Marquardt damping, carried between steps
    pub mu: f64,
}

impl Workspace {
    pub fn new(n_egos: usize, n: usize, nx: usize, n_pairs: usize, qp: QpSeam) -> Self {
        let ns = n_egos * (n + 1);
        let np = n_pairs * (n + 1);
        let nv = n_egos * n * NU;
        Workspace {
            x0: vec![0.0; n_egos * nx],
            z: vec![0.0; ns * nx],
            z_try: vec![0.0; ns * nx],
            a: vec![0.0; n_egos * n * nx * nx],
            b: vec![0.0; n_egos * n * nx * NU],
            gz: vec![[0.0; 3]; ns],
            g_own: vec![[0.0; 3]; ns],
            g_own_try: vec![[0.0; 3]; ns],
            grad_cached: false,
            full_step_accepted: true,
            hk: vec![[0.0; 9]; ns],
            hk_valid: vec![false; ns],
            pose_prev: vec![[0.0; 3]; ns],
            g_prev: vec![[0.0; 3]; ns],
            hp: vec![[0.0; 36]; np],
            hp_valid: vec![false; np],
            pp_prev: vec![[0.0; 6]; np],
            gp_prev: vec![[0.0; 6]; np],
            grad: vec![0.0; nv],
            lo: vec![0.0; nv],
            hi: vec![0.0; nv],
            d: vec![0.0; nv],
            hit: vec![n + 1; n_egos + n_pairs],
            hit_try: vec![n + 1; n_egos + n_pairs],
            frozen: vec![(0.0, 0.0); n_egos + n_pairs],
            lam: vec![0.0; n_egos * n * nx],
            hx: vec![0.0; ns * nx * nx],
            hq: vec![[0.0; 9]; ns],
            hpq: vec![[0.0; 36]; np],
            u_try: vec![[0.0; NU]; n_egos * n],
            u_best: vec![[0.0; NU]; n_egos * n],
            obstacles: Vec::new(),
            pred: Prediction::default(),
            locator: Locator::default(),
            candidates: Vec::new(),
            firsts: Vec::new(),
            mode_before: vec![Mode::Avoid; n_egos],
            contacts: vec![None; n_egos],
            replaced: vec![false; n_egos],
            tied: Vec::new(),
            qp,
            qp_iters: 0,
            mu: 1e-6,
        }
    }
}
