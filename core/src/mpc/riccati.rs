//! Box-constrained linear–quadratic problem, solved in O(N) per iteration:
//!
//! ```text
//! min_d  Σ_{k=1..N} ½ e_kᵀ Q_k e_k + q_kᵀ e_k  +  Σ_{k=0..N−1} ½ d_kᵀ R_k d_k + r_kᵀ d_k
//! s.t.   e_0 = 0,  e_{k+1} = A_k e_k + B_k d_k,  lo ≤ d ≤ hi
//! ```
//!
//! with Q_k symmetric positive semidefinite and R_k diagonal positive. This is the SQP's QP
//! subproblem before condensing: eliminating e gives the dense box-QP of [`super::boxqp`]
//! (Hessian Σ S_kᵀ Q_k S_k + R, O(N³) to form and to factor); here the states stay, and each
//! iteration costs a forward rollout, an adjoint sweep and a Riccati recursion.
//!
//! The method is a primal–dual interior point (see [`BoxLq::solve`]): the bounds enter each
//! Newton system as a diagonal added to R, so every iteration is one Riccati factorisation
//! and two solves, O(N), and the iteration count barely grows with N (measured on random
//! problems: 8–12 from N = 10 to 160). A primal active-set method with Riccati subproblem solves was tried first;
//! its iterates change one bound at a time, so a cold start with ~N bounds to fix takes ~N
//! iterations, O(N²) in all. All buffers are sized by [`BoxLq::resize`]; a solve allocates
//! nothing. The cooperative controller's stacked problem has block-diagonal A_k and B_k (one
//! block per ego; only Q_k couples them): [`BoxLq::set_blocks`] skips the zero blocks.

use super::boxqp::{chol_solve, cholesky};

/// Call `self.$f(dim, args…)` with the problem's dimensions: compile-time for the shapes that
/// run (one ego; the cooperative stacks of 2 unicycles, 2 bicycles, 3 unicycles, one block per
/// ego), run-time otherwise.
macro_rules! by_dim {
    ($self:ident, $f:ident $(, $arg:expr)*) => {
        match ($self.nx, $self.nu, $self.blocks) {
            (4, 2, 1) => $self.$f(Fixed::<4, 2, 1> $(, $arg)*),
            (6, 2, 1) => $self.$f(Fixed::<6, 2, 1> $(, $arg)*),
            (8, 4, 2) => $self.$f(Fixed::<8, 4, 2> $(, $arg)*),
            (12, 4, 2) => $self.$f(Fixed::<12, 4, 2> $(, $arg)*),
            (12, 6, 3) => $self.$f(Fixed::<12, 6, 3> $(, $arg)*),
            (nx, nu, nb) => $self.$f(Dyn(nx, nu, nb) $(, $arg)*),
        }
    };
}

/// Result of a solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxLqStatus {
    /// The projected gradient is below the tolerance.
    Converged,
    /// Iteration limit reached (the iterate is feasible and no worse than the start).
    IterationLimit,
    /// A stage's reduced input Hessian was not positive definite (R not positive?).
    NotPositiveDefinite,
}

/// Problem data (public, filled by the caller after [`BoxLq::resize`]) and workspace.
#[derive(Clone, Debug, Default)]
pub struct BoxLq {
    n: usize,
    nx: usize,
    nu: usize,
    /// A_k and B_k are block diagonal with this many equal blocks (see [`BoxLq::set_blocks`]).
    blocks: usize,
    /// A_k, row-major nx×nx, k = 0..N−1.
    pub a: Vec<f64>,
    /// B_k, row-major nx×nu, k = 0..N−1.
    pub b: Vec<f64>,
    /// Q_k, row-major nx×nx, k = 0..=N (k = 0 is not used: e_0 = 0).
    pub q_mat: Vec<f64>,
    /// q_k, k = 0..=N (k = 0 not used).
    pub q_vec: Vec<f64>,
    /// diag R_k, k = 0..N−1 (positive).
    pub r_diag: Vec<f64>,
    /// r_k, k = 0..N−1.
    pub r_vec: Vec<f64>,
    /// Bounds of d (lo ≤ 0 ≤ hi is not required, but the start must be projectable).
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    // workspace
    e: Vec<f64>,
    lam: Vec<f64>,
    g: Vec<f64>,
    p: Vec<f64>,
    vmat: Vec<f64>,
    vvec: Vec<f64>,
    kmat: Vec<f64>,
    kvec: Vec<f64>,
    /// Cholesky factors of the stages' reduced input Hessians (nu×nu each)
    lquu: Vec<f64>,
    /// extra input Hessian diagonal and linear term of the Newton step (the barrier's)
    sig: Vec<f64>,
    rlin: Vec<f64>,
    /// interior point: bound multipliers, and per-iteration complementarity terms
    zl: Vec<f64>,
    zu: Vec<f64>,
    sl: Vec<f64>,
    su: Vec<f64>,
    dzl: Vec<f64>,
    dzu: Vec<f64>,
    f: Vec<f64>,
    // per-stage scratch
    va: Vec<f64>,
}

impl BoxLq {
    pub fn new(n: usize, nx: usize, nu: usize) -> Self {
        let mut s = BoxLq { ..Default::default() };
        s.resize(n, nx, nu);
        s
    }

    /// Set the dimensions (horizon, state, input), reallocating only when they grow.
    pub fn resize(&mut self, n: usize, nx: usize, nu: usize) {
        self.n = n;
        self.nx = nx;
        self.nu = nu;
        self.blocks = 1;
        let fit = |v: &mut Vec<f64>, len: usize| {
            if v.len() < len {
                v.resize(len, 0.0);
            }
        };
        fit(&mut self.a, n * nx * nx);
        fit(&mut self.b, n * nx * nu);
        fit(&mut self.q_mat, (n + 1) * nx * nx);
        fit(&mut self.q_vec, (n + 1) * nx);
        fit(&mut self.r_diag, n * nu);
        fit(&mut self.r_vec, n * nu);
        fit(&mut self.lo, n * nu);
        fit(&mut self.hi, n * nu);
        fit(&mut self.e, (n + 1) * nx);
        fit(&mut self.lam, (n + 1) * nx);
        fit(&mut self.g, n * nu);
        fit(&mut self.p, n * nu);
        fit(&mut self.vmat, (n + 1) * nx * nx);
        fit(&mut self.vvec, (n + 1) * nx);
        fit(&mut self.kmat, n * nu * nx);
        fit(&mut self.kvec, n * nu);
        fit(&mut self.lquu, n * nu * nu);
        fit(&mut self.sig, n * nu);
        fit(&mut self.rlin, n * nu);
        fit(&mut self.zl, n * nu);
        fit(&mut self.zu, n * nu);
        fit(&mut self.sl, n * nu);
        fit(&mut self.su, n * nu);
        fit(&mut self.dzl, n * nu);
        fit(&mut self.dzu, n * nu);
        fit(&mut self.f, (n + 1) * nx);
        fit(&mut self.va, nx * nx);
    }

    pub fn dims(&self) -> (usize, usize, usize) {
        (self.n, self.nx, self.nu)
    }

    /// Declare A_k and B_k block diagonal with `blocks` equal blocks (nx/blocks states and
    /// nu/blocks inputs each; the cooperative controller's egos, whose dynamics are
    /// independent): the recursions then skip the zero blocks, summing the others in the same
    /// order, so the solution is the same to the bit. `blocks` must divide nx and nu (else 1 is
    /// kept); [`BoxLq::resize`] resets it to 1. The entries outside the blocks are not read.
    pub fn set_blocks(&mut self, blocks: usize) {
        let fits = blocks >= 1 && self.nx % blocks == 0 && self.nu % blocks == 0;
        self.blocks = if fits { blocks } else { 1 };
    }

    /// Largest diagonal entry of the condensed Hessian Σ_k S_kᵀ Q_k S_k (without R), by the
    /// backward recursion P_N = Q_N, P_k = Q_k + A_kᵀ P_{k+1} A_k: the entry of input j at
    /// stage t is b_jᵀ P_{t+1} b_j (b_j the j-th column of B_t). O(N·nx³).
    pub fn condensed_max_diag(&mut self) -> f64 {
        let (n, nx, nu) = (self.n, self.nx, self.nu);
        let dim = Dyn(nx, nu, self.blocks);
        let mut best: f64 = 0.0;
        // P lives in vmat[k]
        self.vmat[n * nx * nx..(n + 1) * nx * nx].copy_from_slice(&self.q_mat[n * nx * nx..(n + 1) * nx * nx]);
        for t in (0..n).rev() {
            let p_next = &self.vmat[(t + 1) * nx * nx..(t + 2) * nx * nx];
            let b = &self.b[t * nx * nu..(t + 1) * nx * nu];
            for j in 0..nu {
                let mut s = 0.0;
                for r in dim.states_of_input(j) {
                    let mut pr = 0.0;
                    for c in dim.states_of_input(j) {
                        pr += p_next[r * nx + c] * b[c * nu + j];
                    }
                    s += b[r * nu + j] * pr;
                }
                best = best.max(s);
            }
            if t == 0 {
                break;
            }
            // P_t = Q_t + A_tᵀ P_{t+1} A_t
            let a = &self.a[t * nx * nx..(t + 1) * nx * nx];
            for r in 0..nx {
                for c in 0..nx {
                    let mut s = 0.0;
                    for l in dim.states_with(c) {
                        s += p_next[r * nx + l] * a[l * nx + c];
                    }
                    self.va[r * nx + c] = s;
                }
            }
            let (head, tail) = self.vmat.split_at_mut((t + 1) * nx * nx);
            let _ = tail;
            let pt = &mut head[t * nx * nx..];
            for r in 0..nx {
                for c in 0..nx {
                    let mut s = self.q_mat[t * nx * nx + r * nx + c];
                    for l in dim.states_with(r) {
                        s += a[l * nx + r] * self.va[l * nx + c];
                    }
                    pt[r * nx + c] = s;
                }
            }
        }
        best
    }

    /// Roll out e from `d` into `self.e` and return J(d).
    fn objective(&mut self, d: &[f64]) -> f64 {
        by_dim!(self, objective_impl, d)
    }

    #[inline(always)]
    fn objective_impl<D: Dim>(&mut self, dim: D, d: &[f64]) -> f64 {
        let (n, nx, nu) = (self.n, dim.nx(), dim.nu());
        self.e[..nx].fill(0.0);
        let mut j = 0.0;
        for k in 0..n {
            let a = &self.a[k * nx * nx..(k + 1) * nx * nx];
            let b = &self.b[k * nx * nu..(k + 1) * nx * nu];
            let dk = &d[k * nu..(k + 1) * nu];
            let (head, tail) = self.e.split_at_mut((k + 1) * nx);
            let ek = &head[k * nx..];
            let en = &mut tail[..nx];
            for r in 0..nx {
                let mut s = 0.0;
                for c in dim.states_with(r) {
                    s += a[r * nx + c] * ek[c];
                }
                for c in dim.inputs_of_state(r) {
                    s += b[r * nu + c] * dk[c];
                }
                en[r] = s;
            }
            for (c, &dc) in dk.iter().enumerate() {
                j += dc * (0.5 * self.r_diag[k * nu + c] * dc + self.r_vec[k * nu + c]);
            }
            let q = &self.q_mat[(k + 1) * nx * nx..(k + 2) * nx * nx];
            let qv = &self.q_vec[(k + 1) * nx..(k + 2) * nx];
            for r in 0..nx {
                let mut s = 0.0;
                for c in 0..nx {
                    s += q[r * nx + c] * en[c];
                }
                j += en[r] * (0.5 * s + qv[r]);
            }
        }
        j
    }

    /// ∇J at `d` (whose rollout is in `self.e`) into `self.g`, by the adjoint sweep; `lam`
    /// holds the costates λ_k = ∂J/∂e_k.
    fn gradient(&mut self, d: &[f64]) {
        by_dim!(self, gradient_impl, d)
    }

    #[inline(always)]
    fn gradient_impl<D: Dim>(&mut self, dim: D, d: &[f64]) {
        let (n, nx, nu) = (self.n, dim.nx(), dim.nu());
        // λ_N = Q_N e_N + q_N; λ_k = Q_k e_k + q_k + A_kᵀ λ_{k+1}
        for k in (1..=n).rev() {
            let q = &self.q_mat[k * nx * nx..(k + 1) * nx * nx];
            for r in 0..nx {
                let mut s = self.q_vec[k * nx + r];
                for c in 0..nx {
                    s += q[r * nx + c] * self.e[k * nx + c];
                }
                if k < n {
                    let a = &self.a[k * nx * nx..(k + 1) * nx * nx];
                    for l in dim.states_with(r) {
                        s += a[l * nx + r] * self.lam[(k + 1) * nx + l];
                    }
                }
                self.lam[k * nx + r] = s;
            }
        }
        for k in 0..n {
            let b = &self.b[k * nx * nu..(k + 1) * nx * nu];
            for c in 0..nu {
                let mut s = self.r_diag[k * nu + c] * d[k * nu + c] + self.r_vec[k * nu + c];
                for r in dim.states_of_input(c) {
                    s += b[r * nu + c] * self.lam[(k + 1) * nx + r];
                }
                self.g[k * nu + c] = s;
            }
        }
    }

    /// Factor the Newton system with input Hessian R + diag(`sig`): the Riccati recursion V_N = Q_N,
    /// V_k = Q_k + AᵀVA − (BᵀVA)ᵀ(R + Σ + BᵀVB)⁻¹(BᵀVA), keeping V_k, the feedback K_k and the
    /// Cholesky factor of each stage's input Hessian. False if one is not positive definite.
    fn factor(&mut self) -> bool {
        by_dim!(self, factor_impl)
    }

    #[inline(always)]
    fn factor_impl<D: Dim>(&mut self, dim: D) -> bool {
        let (n, nx, nu) = (self.n, dim.nx(), dim.nu());
        let mut va = [0.0; MAX_NX * MAX_NX];
        let mut vb = [0.0; MAX_NX * MAX_NU];
        let mut qux = [0.0; MAX_NU * MAX_NX];
        self.vmat[n * nx * nx..(n + 1) * nx * nx].copy_from_slice(&self.q_mat[n * nx * nx..(n + 1) * nx * nx]);
        for k in (0..n).rev() {
            let a = &self.a[k * nx * nx..(k + 1) * nx * nx];
            let b = &self.b[k * nx * nu..(k + 1) * nx * nu];
            let vn = &self.vmat[(k + 1) * nx * nx..(k + 2) * nx * nx];
            // VA = V A, VB = V B
            for r in 0..nx {
                for c in 0..nx {
                    let mut s = 0.0;
                    for l in dim.states_with(c) {
                        s += vn[r * nx + l] * a[l * nx + c];
                    }
                    va[r * nx + c] = s;
                }
                for c in 0..nu {
                    let mut s = 0.0;
                    for l in dim.states_of_input(c) {
                        s += vn[r * nx + l] * b[l * nu + c];
                    }
                    vb[r * nu + c] = s;
                }
            }
            // Quu = R + Σ + Bᵀ V B, Qux = Bᵀ V A
            let mut quu = [0.0; MAX_NU * MAX_NU];
            for i in 0..nu {
                for j in 0..nu {
                    let mut s = if i == j {
                        self.r_diag[k * nu + i] + self.sig[k * nu + i]
                    } else {
                        0.0
                    };
                    for l in dim.states_of_input(i) {
                        s += b[l * nu + i] * vb[l * nu + j];
                    }
                    quu[i * nu + j] = s;
                }
                for c in 0..nx {
                    let mut s = 0.0;
                    for l in dim.states_of_input(i) {
                        s += b[l * nu + i] * va[l * nx + c];
                    }
                    qux[i * nx + c] = s;
                }
            }
            // its Cholesky factor, kept for the solves
            let lq = &mut self.lquu[k * nu * nu..(k + 1) * nu * nu];
            if !cholesky(&quu[..nu * nu], nu, &ALL_INPUTS[..nu], lq) {
                return false;
            }
            // K = −Quu⁻¹ Qux
            let km = &mut self.kmat[k * nu * nx..(k + 1) * nu * nx];
            for c in 0..nx {
                let mut col = [0.0; MAX_NU];
                for i in 0..nu {
                    col[i] = -qux[i * nx + c];
                }
                chol_solve(lq, nu, &mut col[..nu]);
                for i in 0..nu {
                    km[i * nx + c] = col[i];
                }
            }
            if k == 0 {
                break;
            }
            // V_k = Q_k + Aᵀ V A + Quxᵀ K
            let (head, _) = self.vmat.split_at_mut((k + 1) * nx * nx);
            let vk = &mut head[k * nx * nx..];
            let q = &self.q_mat[k * nx * nx..(k + 1) * nx * nx];
            for r in 0..nx {
                for c in r..nx {
                    let mut s = q[r * nx + c];
                    for l in dim.states_with(r) {
                        s += a[l * nx + r] * va[l * nx + c];
                    }
                    for i in 0..nu {
                        s += qux[i * nx + r] * km[i * nx + c];
                    }
                    vk[r * nx + c] = s;
                    vk[c * nx + r] = s;
                }
            }
        }
        true
    }

    /// With the factorisation of [`BoxLq::factor`], the step from `d` (rollout in `self.e`):
    /// the LQ problem in the step whose linear terms are the gradients at `d` plus `rlin` on
    /// the inputs. The input step into `self.p`, its state rollout into `self.f`.
    fn solve_step(&mut self, d: &[f64]) {
        by_dim!(self, solve_step_impl, d)
    }

    #[inline(always)]
    fn solve_step_impl<D: Dim>(&mut self, dim: D, d: &[f64]) {
        let (n, nx, nu) = (self.n, dim.nx(), dim.nu());
        // v_N = Q_N e_N + q_N
        for r in 0..nx {
            let mut s = self.q_vec[n * nx + r];
            for c in 0..nx {
                s += self.q_mat[n * nx * nx + r * nx + c] * self.e[n * nx + c];
            }
            self.vvec[n * nx + r] = s;
        }
        for k in (0..n).rev() {
            let a = &self.a[k * nx * nx..(k + 1) * nx * nx];
            let b = &self.b[k * nx * nu..(k + 1) * nx * nu];
            // kk = −Quu⁻¹ (R d + r + rlin + Bᵀ v)
            let kv = &mut self.kvec[k * nu..(k + 1) * nu];
            for (i, kvi) in kv.iter_mut().enumerate() {
                let j = k * nu + i;
                let mut s = self.r_diag[j] * d[j] + self.r_vec[j] + self.rlin[j];
                for l in dim.states_of_input(i) {
                    s += b[l * nu + i] * self.vvec[(k + 1) * nx + l];
                }
                *kvi = -s;
            }
            chol_solve(&self.lquu[k * nu * nu..(k + 1) * nu * nu], nu, kv);
            if k == 0 {
                break;
            }
            // v_k = Q_k e_k + q_k + Aᵀ (v_{k+1} + V_{k+1} B kk)
            let vn = &self.vmat[(k + 1) * nx * nx..(k + 2) * nx * nx];
            let mut bk = [0.0; MAX_NX];
            for (l, bl) in bk.iter_mut().enumerate().take(nx) {
                for c in dim.inputs_of_state(l) {
                    *bl += b[l * nu + c] * kv[c];
                }
            }
            let mut w = [0.0; MAX_NX];
            for (r, wr) in w.iter_mut().enumerate().take(nx) {
                let mut s = self.vvec[(k + 1) * nx + r];
                for l in 0..nx {
                    s += vn[r * nx + l] * bk[l];
                }
                *wr = s;
            }
            let q = &self.q_mat[k * nx * nx..(k + 1) * nx * nx];
            for r in 0..nx {
                let mut s = self.q_vec[k * nx + r];
                let block = dim.states_with(r);
                for c in 0..nx {
                    let qe = q[r * nx + c] * self.e[k * nx + c];
                    s += if block.contains(&c) { qe + a[c * nx + r] * w[c] } else { qe };
                }
                self.vvec[k * nx + r] = s;
            }
        }
        // forward: f_0 = 0, p_k = K_k f_k + kk_k, f_{k+1} = A f_k + B p_k
        self.f[..nx].fill(0.0);
        for k in 0..n {
            let a = &self.a[k * nx * nx..(k + 1) * nx * nx];
            let b = &self.b[k * nx * nu..(k + 1) * nx * nu];
            let km = &self.kmat[k * nu * nx..(k + 1) * nu * nx];
            for c in 0..nu {
                let mut s = self.kvec[k * nu + c];
                for l in 0..nx {
                    s += km[c * nx + l] * self.f[k * nx + l];
                }
                self.p[k * nu + c] = s;
            }
            let (head, tail) = self.f.split_at_mut((k + 1) * nx);
            let fk = &head[k * nx..];
            for r in 0..nx {
                let mut s = 0.0;
                for l in dim.states_with(r) {
                    s += a[r * nx + l] * fk[l];
                }
                for c in dim.inputs_of_state(r) {
                    s += b[r * nu + c] * self.p[k * nu + c];
                }
                tail[r] = s;
            }
        }
    }

    /// Solve by Mehrotra's predictor–corrector interior-point method (Nocedal & Wright
    /// §14.2 and §16.6): slacks s_l = d − lo, s_u = hi − d and their multipliers stay
    /// positive, and each Newton system (H + Σ) Δd = −∇J + (barrier terms), with Σ the diagonal
    /// z_l/s_l + z_u/s_u, is the LQ problem with input Hessian R + Σ: one Riccati
    /// factorisation and two solves per iteration, O(N) each, for a number of iterations that
    /// hardly depends on N. `d` is the start on entry (moved inside the bounds) and the
    /// solution on exit (within the bounds, on an active one to ~1e-9 of its width).
    pub fn solve(&mut self, d: &mut [f64]) -> (BoxLqStatus, usize) {
        let (n, nx, nu) = (self.n, self.nx, self.nu);
        let nv = n * nu;
        let d = &mut d[..nv];
        for (i, di) in d.iter_mut().enumerate() {
            let w = self.hi[i] - self.lo[i];
            *di = di.clamp(self.lo[i] + 0.1 * w, self.hi[i] - 0.1 * w);
            // the slacks are iterated on their own (d − lo would lose them to cancellation
            // once they are ~1e-16 of the bounds)
            self.sl[i] = *di - self.lo[i];
            self.su[i] = self.hi[i] - *di;
        }
        self.objective(d);
        self.gradient(d);
        let gscale = self.g[..nv].iter().fold(1.0f64, |m, v| m.max(v.abs()));
        // multipliers from the gradient (dual feasibility g − z_l + z_u ≈ 0), kept positive
        let kappa = 0.1 * gscale;
        for i in 0..nv {
            self.zl[i] = self.g[i].max(0.0) + kappa;
            self.zu[i] = (-self.g[i]).max(0.0) + kappa;
        }
        for it in 0..IP_ITERS {
            let mut mu = 0.0;
            let mut rd: f64 = 0.0;
            for i in 0..nv {
                let (sl, su) = (self.sl[i], self.su[i]);
                mu += sl * self.zl[i] + su * self.zu[i];
                rd = rd.max((self.g[i] - self.zl[i] + self.zu[i]).abs());
            }
            mu /= 2.0 * nv as f64;
            if rd <= 1e-12 * gscale && mu <= 1e-14 * gscale {
                self.clamp(d);
                return (BoxLqStatus::Converged, it);
            }
            // predictor (affine scaling)
            for i in 0..nv {
                let (sl, su) = (self.sl[i], self.su[i]);
                self.sig[i] = self.zl[i] / sl + self.zu[i] / su;
                self.rlin[i] = 0.0;
            }
            if !self.factor() {
                self.clamp(d);
                return (BoxLqStatus::NotPositiveDefinite, it);
            }
            self.solve_step(d);
            let (ap, ad) = self.step_lengths(1.0, None);
            let mut mu_aff = 0.0;
            for i in 0..nv {
                let (sl, su) = (self.sl[i], self.su[i]);
                let p = self.p[i];
                let dzl = -self.zl[i] - self.zl[i] / sl * p;
                let dzu = -self.zu[i] + self.zu[i] / su * p;
                mu_aff += (sl + ap * p) * (self.zl[i] + ad * dzl) + (su - ap * p) * (self.zu[i] + ad * dzu);
                // keep the affine step's second-order terms for the corrector
                self.dzl[i] = p * dzl;
                self.dzu[i] = -p * dzu;
            }
            mu_aff /= 2.0 * nv as f64;
            let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
            let tau = sigma * mu;
            // corrector: complementarity targets τ − Δs_aff Δz_aff
            for i in 0..nv {
                let (sl, su) = (self.sl[i], self.su[i]);
                let cl = tau - self.dzl[i];
                let cu = tau - self.dzu[i];
                self.rlin[i] = -(cl / sl - cu / su);
                self.dzl[i] = cl;
                self.dzu[i] = cu;
            }
            self.solve_step(d);
            let (ap, ad) = self.step_lengths(0.995, Some(()));
            for (i, di) in d.iter_mut().enumerate() {
                let (sl, su) = (self.sl[i], self.su[i]);
                let p = self.p[i];
                let dzl = (self.dzl[i] - sl * self.zl[i]) / sl - self.zl[i] / sl * p;
                let dzu = (self.dzu[i] - su * self.zu[i]) / su + self.zu[i] / su * p;
                *di += ap * p;
                self.sl[i] += ap * p;
                self.su[i] -= ap * p;
                self.zl[i] += ad * dzl;
                self.zu[i] += ad * dzu;
            }
            for k in 0..(n + 1) * nx {
                self.e[k] += ap * self.f[k];
            }
            self.gradient(d);
        }
        self.clamp(d);
        (BoxLqStatus::IterationLimit, IP_ITERS)
    }

    /// Clamp `d` into the bounds (it is inside them up to rounding).
    fn clamp(&self, d: &mut [f64]) {
        for (i, di) in d.iter_mut().enumerate() {
            *di = di.clamp(self.lo[i], self.hi[i]);
        }
    }

    /// Largest primal and dual step lengths (at most 1, times `frac`) that keep the slacks and
    /// multipliers positive along `self.p` and the multiplier steps it implies. With
    /// `corrector`, the complementarity targets are in `dzl`/`dzu`; without, they are zero.
    fn step_lengths(&self, frac: f64, corrector: Option<()>) -> (f64, f64) {
        let mut ap: f64 = 1.0;
        let mut ad: f64 = 1.0;
        for i in 0..self.n * self.nu {
            let (sl, su) = (self.sl[i], self.su[i]);
            let p = self.p[i];
            let (cl, cu) = match corrector {
                Some(()) => (self.dzl[i], self.dzu[i]),
                None => (0.0, 0.0),
            };
            let dzl = (cl - sl * self.zl[i]) / sl - self.zl[i] / sl * p;
            let dzu = (cu - su * self.zu[i]) / su + self.zu[i] / su * p;
            if p < 0.0 {
                ap = ap.min(-frac * sl / p);
            } else if p > 0.0 {
                ap = ap.min(frac * su / p);
            }
            if dzl < 0.0 {
                ad = ad.min(-frac * self.zl[i] / dzl);
            }
            if dzu < 0.0 {
                ad = ad.min(-frac * self.zu[i] / dzu);
            }
        }
        (ap, ad)
    }
}

/// Interior-point iteration limit (the stopping rule: dual residual ≤ 1e-12 and mean
/// complementarity ≤ 1e-14 of the largest gradient entry at the start; tighter than the
/// SQP needs, because the QP is ill-conditioned along inputs that barely move the horizon's
/// poses and a looser stop (1e-10 / 1e-12) left steps that differ from the exact minimiser by
/// ~1e-3 of the input range in those directions, enough to change the closed loop of the
/// 3-ego scenario; measured: 6–16 iterations).
const IP_ITERS: usize = 60;

/// Problem dimensions: compile-time for the single-ego models and the cooperative stacks
/// (the loops unroll), run-time otherwise; one code path for both. The states and inputs
/// come in `nb` equal blocks (egos) and A_k, B_k are block diagonal: the ranges below are the
/// nonzero entries of a row or column.
trait Dim: Copy {
    fn nx(self) -> usize;
    fn nu(self) -> usize;
    fn nb(self) -> usize;

    /// The states of state `i`'s block (the nonzero rows of A's column i and columns of its
    /// row i).
    #[inline(always)]
    fn states_with(self, i: usize) -> std::ops::Range<usize> {
        let bx = self.nx() / self.nb();
        let lo = i / bx * bx;
        lo..lo + bx
    }

    /// The states of input `j`'s block (the nonzero rows of B's column j).
    #[inline(always)]
    fn states_of_input(self, j: usize) -> std::ops::Range<usize> {
        let (bx, bu) = (self.nx() / self.nb(), self.nu() / self.nb());
        let lo = j / bu * bx;
        lo..lo + bx
    }

    /// The inputs of state `i`'s block (the nonzero columns of B's row i).
    #[inline(always)]
    fn inputs_of_state(self, i: usize) -> std::ops::Range<usize> {
        let (bx, bu) = (self.nx() / self.nb(), self.nu() / self.nb());
        let lo = i / bx * bu;
        lo..lo + bu
    }
}

#[derive(Clone, Copy)]
struct Fixed<const NX: usize, const NU: usize, const NB: usize>;

impl<const NX: usize, const NU: usize, const NB: usize> Dim for Fixed<NX, NU, NB> {
    #[inline(always)]
    fn nx(self) -> usize {
        NX
    }
    #[inline(always)]
    fn nu(self) -> usize {
        NU
    }
    #[inline(always)]
    fn nb(self) -> usize {
        NB
    }
}

#[derive(Clone, Copy)]
struct Dyn(usize, usize, usize);

impl Dim for Dyn {
    #[inline(always)]
    fn nx(self) -> usize {
        self.0
    }
    #[inline(always)]
    fn nu(self) -> usize {
        self.1
    }
    #[inline(always)]
    fn nb(self) -> usize {
        self.2
    }
}

/// Largest state dimension (the cooperative controller stacks its egos' states).
pub const MAX_NX: usize = 24;

/// Largest input dimension of a stage (the cooperative controller stacks its egos' inputs).
pub const MAX_NU: usize = 8;

/// Every input of a stage, for the dense Cholesky's index list.
const ALL_INPUTS: [usize; MAX_NU] = [0, 1, 2, 3, 4, 5, 6, 7];

#[cfg(test)]
mod tests {
    use super::super::boxqp::{BoxQp, BoxQpStatus};
    use super::*;

    use crate::rng::Rng;

    /// A random LQ problem, and its condensed dense form (H, g) for the box-QP.
    fn random_problem(rng: &mut Rng, n: usize, nx: usize, nu: usize, pose: usize) -> (BoxLq, Vec<f64>, Vec<f64>) {
        let mut lq = BoxLq::new(n, nx, nu);
        for k in 0..n {
            for r in 0..nx {
                for c in 0..nx {
                    lq.a[k * nx * nx + r * nx + c] = if r == c { 1.0 } else { 0.0 } + 0.05 * rng.range(-1.0, 1.0);
                }
                for c in 0..nu {
                    lq.b[k * nx * nu + r * nu + c] = 0.5 * rng.range(-1.0, 1.0);
                }
            }
            for c in 0..nu {
                lq.r_diag[k * nu + c] = 1e-3 + 0.01 * rng.range(-1.0, 1.0).abs();
                lq.r_vec[k * nu + c] = 0.01 * rng.range(-1.0, 1.0);
                lq.lo[k * nu + c] = -0.3 - 0.7 * rng.range(-1.0, 1.0).abs();
                lq.hi[k * nu + c] = 0.3 + 0.7 * rng.range(-1.0, 1.0).abs();
            }
        }
        // Q_k = MᵀM on the first `pose` state components (like the MPC's pose Hessians)
        for k in 1..=n {
            let mut m = vec![0.0; pose * pose];
            for v in m.iter_mut() {
                *v = rng.range(-1.0, 1.0);
            }
            for r in 0..pose {
                for c in 0..pose {
                    let mut s = 0.0;
                    for l in 0..pose {
                        s += m[l * pose + r] * m[l * pose + c];
                    }
                    lq.q_mat[k * nx * nx + r * nx + c] = s;
                }
                lq.q_vec[k * nx + r] = 3.0 * rng.range(-1.0, 1.0);
            }
        }
        // condensed: S (nx × nv) sensitivities of e_k to d
        let nv = n * nu;
        let mut h = vec![0.0; nv * nv];
        let mut g = vec![0.0; nv];
        let mut s = vec![0.0; nx * nv];
        for k in 0..n {
            let mut s2 = vec![0.0; nx * nv];
            for r in 0..nx {
                for c in 0..nv {
                    let mut v = 0.0;
                    for l in 0..nx {
                        v += lq.a[k * nx * nx + r * nx + l] * s[l * nv + c];
                    }
                    s2[r * nv + c] = v;
                }
                for c in 0..nu {
                    s2[r * nv + k * nu + c] = lq.b[k * nx * nu + r * nu + c];
                }
            }
            s = s2;
            let q = &lq.q_mat[(k + 1) * nx * nx..(k + 2) * nx * nx];
            for c1 in 0..nv {
                for c2 in 0..nv {
                    let mut v = 0.0;
                    for r in 0..nx {
                        for l in 0..nx {
                            v += s[r * nv + c1] * q[r * nx + l] * s[l * nv + c2];
                        }
                    }
                    h[c1 * nv + c2] += v;
                }
                for r in 0..nx {
                    g[c1] += s[r * nv + c1] * lq.q_vec[(k + 1) * nx + r];
                }
            }
        }
        for i in 0..nv {
            h[i * nv + i] += lq.r_diag[i];
            g[i] += lq.r_vec[i];
        }
        (lq, h, g)
    }

    #[test]
    fn matches_the_dense_condensed_box_qp() {
        let mut rng = Rng::new(7);
        let mut worst_iters = 0;
        for trial in 0..60 {
            let (n, nx, nu, pose) = [(5, 4, 2, 3), (20, 4, 2, 3), (20, 6, 2, 3), (12, 12, 4, 6)][trial % 4];
            let (mut lq, h, g) = random_problem(&mut rng, n, nx, nu, pose);
            let nv = n * nu;
            let mut d = vec![0.0; nv];
            let (st, it) = lq.solve(&mut d);
            assert_eq!(st, BoxLqStatus::Converged, "trial {trial}: {it} iterations");
            worst_iters = worst_iters.max(it);
            // the dense active-set solver on the condensed form: an exact vertex solution
            let mut qp = BoxQp::new(nv);
            qp.max_iter = 10 * nv;
            let mut x = vec![0.0; nv];
            let (st2, _) = qp.solve(&h, &g, &lq.lo[..nv], &lq.hi[..nv], &mut x);
            assert_eq!(st2, BoxQpStatus::Converged);
            let value = |v: &[f64]| {
                let mut j = 0.0;
                for i in 0..nv {
                    let hx: f64 = (0..nv).map(|jj| h[i * nv + jj] * v[jj]).sum();
                    j += v[i] * (0.5 * hx + g[i]);
                }
                j
            };
            for (i, &di) in d.iter().enumerate() {
                assert!(di >= lq.lo[i] && di <= lq.hi[i], "trial {trial} i {i}: infeasible");
            }
            // the LQ objective is the condensed one, and the interior point reaches its minimum
            let (j_lq, j_d, j_x) = (lq.objective(&d), value(&d), value(&x));
            assert!((j_lq - j_d).abs() < 1e-9 * (1.0 + j_d.abs()), "trial {trial}: {j_lq} vs {j_d}");
            assert!(
                (j_d - j_x).abs() < 1e-9 * (1.0 + j_x.abs()),
                "trial {trial}: interior {j_d} vs dense {j_x}"
            );
            // and the same minimiser where the problem is well conditioned (R ≥ 1e-3 here)
            let scale = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let dmax = d.iter().zip(&x).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(dmax < 1e-3 * scale, "trial {trial}: steps differ by {dmax}");
        }
        assert!(worst_iters <= 20, "interior point: {worst_iters} iterations");
    }

    /// K egos: A_k and B_k block diagonal, Q_k coupling the blocks (the pairs' energy). With
    /// the blocks declared, the solution, its iteration count and the condensed diagonal are
    /// those of the dense recursions to the bit (the zero blocks are skipped, the rest summed
    /// in the same order), on the cooperative stacks and on a run-time shape.
    #[test]
    fn block_diagonal_dynamics_give_the_dense_solution_to_the_bit() {
        let mut rng = Rng::new(29);
        for &(n, nx, nu, blocks) in &[(12, 8, 4, 2), (20, 12, 4, 2), (10, 12, 6, 3), (8, 10, 4, 2)] {
            let (mut dense, _, _) = random_problem(&mut rng, n, nx, nu, nx);
            let (bx, bu) = (nx / blocks, nu / blocks);
            for k in 0..n {
                for r in 0..nx {
                    for c in 0..nx {
                        if r / bx != c / bx {
                            dense.a[k * nx * nx + r * nx + c] = 0.0;
                        }
                    }
                    for c in 0..nu {
                        if r / bx != c / bu {
                            dense.b[k * nx * nu + r * nu + c] = 0.0;
                        }
                    }
                }
            }
            let mut blocked = dense.clone();
            blocked.set_blocks(blocks);
            assert_eq!(blocked.blocks, blocks);
            assert_eq!(dense.condensed_max_diag().to_bits(), blocked.condensed_max_diag().to_bits());
            let (mut d1, mut d2) = (vec![0.0; n * nu], vec![0.0; n * nu]);
            let (s1, it1) = dense.solve(&mut d1);
            let (s2, it2) = blocked.solve(&mut d2);
            assert_eq!((s1, it1), (s2, it2), "{nx}×{nu} in {blocks} blocks");
            assert_eq!(s1, BoxLqStatus::Converged);
            assert!(
                d1.iter().zip(&d2).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{nx}×{nu}: {d1:?} vs {d2:?}"
            );
        }
        // blocks that do not divide the dimensions are refused (dense kept)
        let mut lq = BoxLq::new(4, 12, 4);
        lq.set_blocks(3);
        assert_eq!(lq.blocks, 1);
    }

    #[test]
    fn condensed_diagonal_by_the_backward_recursion() {
        let mut rng = Rng::new(11);
        for &(n, nx, nu) in &[(6, 4, 2), (15, 6, 2)] {
            let (mut lq, h, _) = random_problem(&mut rng, n, nx, nu, 3);
            let nv = n * nu;
            let want = (0..nv).map(|i| h[i * nv + i] - lq.r_diag[i]).fold(0.0f64, f64::max);
            let got = lq.condensed_max_diag();
            assert!((got - want).abs() < 1e-10 * want.max(1.0), "{got} vs {want}");
        }
    }

    #[test]
    fn iterations_do_not_grow_with_the_horizon() {
        // random stage data over longer and longer horizons, with most bounds active
        let mut rng = Rng::new(3);
        let mut iters = vec![];
        for n in [10, 20, 40, 80, 160] {
            let (mut lq, _, _) = random_problem(&mut rng, n, 4, 2, 3);
            for v in lq.q_vec.iter_mut() {
                *v *= 30.0;
            }
            let mut d = vec![0.0; n * 2];
            let (st, it) = lq.solve(&mut d);
            assert_eq!(st, BoxLqStatus::Converged, "N={n}");
            let active = (0..2 * n)
                .filter(|&i| {
                    let tol = 1e-6 * (lq.hi[i] - lq.lo[i]);
                    d[i] <= lq.lo[i] + tol || d[i] >= lq.hi[i] - tol
                })
                .count();
            assert!(active > n / 4, "N={n}: only {active} bounds active");
            iters.push(it);
        }
        // measured: [8, 8, 9, 12, 12]
        assert!(iters.iter().all(|&i| i <= 15), "{iters:?}");
    }
}
