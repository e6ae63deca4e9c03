//! Linearisation of the stacked problem at the current plan: rollout and Euler Jacobians,
//! exact stage gradients (forward-mode AD), stage-Hessian blocks, the gradient in the scaled
//! inputs by an adjoint sweep per ego, and the QP subproblem (through the QP seam).

use super::coop::pair_grad;
use super::engine::Engine;
use super::hessian::{bfgs_update, psd_clip_sparse, seed};
use super::problem::stage_grad;
use super::qp::QpData;
use super::PairHessian;
use crate::model::{VehicleModel, NU, NX_MAX};

impl Engine {
    /// Linearise and assemble the QP. Returns the scaled projected-gradient norm, or None when
    /// the derivatives are not finite.
    pub(crate) fn linearise(&mut self) -> Option<f64> {
        self.jacobians();
        self.stage_derivatives()?;
        self.adjoint_gradient();
        if self.settings.dynamics_curvature {
            self.dynamics_curvature();
        }
        let ws = &mut self.ws;
        let data = QpData {
            n_egos: self.n_egos,
            n: self.settings.horizon,
            nx: self.model.nx(),
            pairs: &self.pairs,
            a: &ws.a,
            b: &ws.b,
            hk: &ws.hq,
            hp: &ws.hpq,
            hx: self.settings.dynamics_curvature.then_some(&ws.hx[..]),
            gz: &ws.gz,
            plan: &self.plan,
            scale: self.scale,
            center: self.center,
            input_weight: self.settings.input_weight,
            mu: ws.mu,
        };
        ws.qp.assemble(&data);
        self.step_bounds()
    }

    /// Rollout of the plan with the Euler Jacobians A_k, B_k of every ego.
    fn jacobians(&mut self) {
        let (nx, n, dt) = (self.model.nx(), self.settings.horizon, self.settings.dt);
        let ws = &mut self.ws;
        for e in 0..self.n_egos {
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
    }

    /// Stage gradients (each ego's own, plus its pairs') into `gz`, and the Hessian blocks:
    /// finite differences of the exact gradient at a block's first linearisation, then damped
    /// BFGS (or finite differences every time for the pairs, see [`PairHessian`]).
    fn stage_derivatives(&mut self) -> Option<()> {
        let (n, ne) = (self.settings.horizon, self.n_egos);
        let rho_road = self.settings.penalty_weight;
        let cached = self.ws.grad_cached;
        self.ws.grad_cached = false;
        // how often stage k counts in the merit for a first contact at stage h (problem.rs)
        let weight = |h: usize, k: usize| -> f64 {
            if k < h {
                1.0
            } else if k == h {
                (n - h + 1) as f64
            } else {
                0.0
            }
        };
        for k in 1..=n {
            for e in 0..ne {
                let idx = e * (n + 1) + k;
                let w = weight(self.ws.hit[e], k);
                if w == 0.0 {
                    self.ws.gz[idx] = [0.0; 3];
                    self.ws.hq[idx] = [0.0; 9];
                    continue;
                }
                let p = self.pose_in(&self.ws.z, e, k);
                let rho = (rho_road, rho_road);
                let ws = &mut self.ws;
                let g0 = if cached {
                    ws.g_own[idx]
                } else {
                    stage_grad(&self.scene, &ws.pred, k, &p, rho)
                };
                if !g0.iter().all(|v| v.is_finite()) {
                    return None;
                }
                if ws.hk_valid[idx] {
                    bfgs_update::<3>(&mut ws.hk[idx], &ws.pose_prev[idx], &p, &ws.g_prev[idx], &g0);
                } else {
                    let (scene, pred) = (&self.scene, &ws.pred);
                    seed::<3>(&p, &g0, |x| stage_grad(scene, pred, k, x, rho), &mut ws.hk[idx])?;
                    ws.hk_valid[idx] = true;
                }
                ws.pose_prev[idx] = p;
                ws.g_prev[idx] = g0;
                ws.gz[idx] = g0.map(|v| w * v);
                ws.hq[idx] = ws.hk[idx].map(|v| w * v);
            }
            for (pi, &(i, j)) in self.pairs.iter().enumerate() {
                let idx = pi * (n + 1) + k;
                let w = weight(self.ws.hit[ne + pi], k);
                if w == 0.0 {
                    self.ws.hpq[idx] = [0.0; 36];
                    continue;
                }
                let (a, b) = (self.pose_in(&self.ws.z, i, k), self.pose_in(&self.ws.z, j, k));
                let x6 = [a[0], a[1], a[2], b[0], b[1], b[2]];
                let ws = &mut self.ws;
                // ego–ego contact is never a mitigation (both are controlled): full weight
                let g = pair_grad(&self.scene, x6, rho_road);
                if !g.iter().all(|v| v.is_finite()) {
                    return None;
                }
                if ws.hp_valid[idx] && self.pair_hessian == PairHessian::Bfgs {
                    bfgs_update::<6>(&mut ws.hp[idx], &ws.pp_prev[idx], &x6, &ws.gp_prev[idx], &g);
                } else {
                    let scene = &self.scene;
                    seed::<6>(&x6, &g, |x| pair_grad(scene, *x, rho_road), &mut ws.hp[idx])?;
                    ws.hp_valid[idx] = true;
                }
                ws.pp_prev[idx] = x6;
                ws.gp_prev[idx] = g;
                ws.hpq[idx] = ws.hp[idx].map(|v| w * v);
                for r in 0..3 {
                    ws.gz[i * (n + 1) + k][r] += w * g[r];
                    ws.gz[j * (n + 1) + k][r] += w * g[3 + r];
                }
            }
        }
        Some(())
    }

    /// ∇J in the scaled inputs: an adjoint sweep per ego (the dynamics do not couple them),
    /// plus the regularisation's gradient.
    fn adjoint_gradient(&mut self) {
        let (nx, n) = (self.model.nx(), self.settings.horizon);
        let nvk = n * NU;
        let ws = &mut self.ws;
        for e in 0..self.n_egos {
            let mut lam = [0.0; NX_MAX];
            let mut lam_next = [0.0; NX_MAX];
            lam_next[..3].copy_from_slice(&ws.gz[e * (n + 1) + n]);
            for k in (0..n).rev() {
                let ab = e * n + k;
                ws.lam[ab * nx..(ab + 1) * nx].copy_from_slice(&lam_next[..nx]);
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
        // regularisation gradient, then scale: g̃ = g ⊙ s
        let w = self.settings.input_weight;
        for (i, g) in ws.grad.iter_mut().enumerate() {
            let j = i % NU;
            let s = self.scale[j];
            let uu = (self.plan[i / NU][j] - self.center[j]) / s;
            *g = *g * s + 2.0 * w * uu;
        }
    }

    /// Each ego's dynamics curvature at stages 1..n−1 (the state z_k's through its step k,
    /// weighted by that step's adjoint λ_{k+1}), clipped positive semidefinite, into `hx`: the
    /// positive part of the second-order term that Gauss–Newton leaves out of the Hessian of
    /// the Lagrangian (the inputs enter the dynamics linearly, so the state blocks hold all
    /// of it). Clipping the stage's whole block (energy + dynamics) instead was measured
    /// worse: more SQP iterations on Case II's bicycle closed loop (158 vs 124).
    fn dynamics_curvature(&mut self) {
        let (nx, n, dt) = (self.model.nx(), self.settings.horizon, self.settings.dt);
        let ws = &mut self.ws;
        let mut m = [0.0; NX_MAX * NX_MAX];
        for e in 0..self.n_egos {
            for k in 0..=n {
                let hx = &mut ws.hx[(e * (n + 1) + k) * nx * nx..][..nx * nx];
                if k == 0 || k == n {
                    hx.fill(0.0);
                    continue;
                }
                let zk = &ws.z[(e * (n + 1) + k) * nx..][..nx];
                let ab = e * n + k;
                self.model
                    .euler_curvature(zk, &self.plan[ab], dt, &ws.lam[ab * nx..(ab + 1) * nx], &mut m);
                psd_clip_sparse(&m[..nx * nx], nx, hx);
            }
        }
    }

    /// Bounds of the scaled step and the projected-gradient norm (None if not finite).
    fn step_bounds(&mut self) -> Option<f64> {
        let ws = &mut self.ws;
        let (lo, hi) = self.model.input_bounds();
        let mut pg: f64 = 0.0;
        for i in 0..ws.grad.len() {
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
}
