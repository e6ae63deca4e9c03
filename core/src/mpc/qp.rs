//! The QP seam: the one place where the SQP subproblem's form and solver are chosen.
//!
//! The subproblem is min ½ dᵀH̃d + g̃ᵀd over the scaled input step d, lo ≤ d ≤ hi, with
//! H̃ = D (Σ_k S_kᵀ H_k S_k + Σ_k X_kᵀ M_k X_k) D + 2w I + μ I (S_k the pose sensitivities to
//! the inputs, H_k the stacked stage-Hessian blocks, X_k the full state sensitivities and M_k
//! the dynamics' curvature at stage k when `MpcSettings::dynamics_curvature` is on, D the input
//! scaling). Two forms:
//! - **condensed** (dense H̃, O(N³) to form): solved by the active-set box QP or Clarabel;
//! - **stage-wise** (states kept, dynamics as stage equations): the Riccati interior point, O(N).
//!
//! K egos stack: their dynamics are independent, so H̃ has K×K blocks (e, f) =
//! Σ_k S_ekᵀ H_k[e, f] S_fk, and the stage-wise QP has K·n_x states and K·2 inputs per stage.

use super::boxqp::{BoxQp, BoxQpStatus};
use super::hessian::active_rows;
use super::riccati::{BoxLq, BoxLqStatus, MAX_NU, MAX_NX};
use super::{clarabel_qp, MpcError, QpBackend};
use crate::model::NU;

/// The linearisation the QP is built from (borrowed from the engine's workspace).
pub(crate) struct QpData<'a> {
    pub n_egos: usize,
    pub n: usize,
    pub nx: usize,
    pub pairs: &'a [(usize, usize)],
    /// Jacobians A, B of ego e's stage k at `e·N + k`
    pub a: &'a [f64],
    pub b: &'a [f64],
    /// the egos' own 3×3 stage blocks and the pairs' 6×6 blocks
    pub hk: &'a [[f64; 9]],
    pub hp: &'a [[f64; 36]],
    /// each ego's nx × nx dynamics curvature at each stage (`e·(N+1) + k`), when it counts
    pub hx: Option<&'a [f64]>,
    /// merit gradient w.r.t. each ego's pose at each stage
    pub gz: &'a [[f64; 3]],
    /// the current plan, ego-major
    pub plan: &'a [[f64; NU]],
    pub scale: [f64; NU],
    pub center: [f64; NU],
    pub input_weight: f64,
    pub mu: f64,
}

impl QpData<'_> {
    /// The 3×3 block of stage `k`'s Hessian coupling ego e's pose with ego f's (e ≤ f): the
    /// ego's own and its pairs' curvature on the diagonal, the pair's cross block off it (None
    /// when e and f are not a pair).
    fn pose_block(&self, e: usize, f: usize, k: usize) -> Option<[f64; 9]> {
        let n1 = self.n + 1;
        if e == f {
            let mut hb = self.hk[e * n1 + k];
            for (p, &(i, j)) in self.pairs.iter().enumerate() {
                let off = if i == e {
                    0
                } else if j == e {
                    3
                } else {
                    continue;
                };
                let hp = &self.hp[p * n1 + k];
                for r in 0..3 {
                    for c in 0..3 {
                        hb[r * 3 + c] += hp[(off + r) * 6 + off + c];
                    }
                }
            }
            Some(hb)
        } else {
            let p = self.pairs.iter().position(|&p| p == (e, f))?;
            let hp = &self.hp[p * n1 + k];
            let mut hb = [0.0; 9];
            for r in 0..3 {
                for c in 0..3 {
                    hb[r * 3 + c] = hp[r * 6 + 3 + c];
                }
            }
            Some(hb)
        }
    }
}

/// The subproblem's buffers and solver, by form.
#[derive(Clone, Debug)]
pub(crate) enum QpSeam {
    Condensed {
        /// `Boxqp` or `Clarabel`
        backend: QpBackend,
        /// H̃, row-major nv × nv
        h: Vec<f64>,
        /// pose sensitivities of each ego to its own inputs, ego e row i column c at
        /// `e·nx·nvk + i·nvk + c`
        sens: Vec<f64>,
        sens_next: Vec<f64>,
        /// scratch of the dynamics' curvature through the sensitivities (nx rows of nvk)
        curv: Vec<f64>,
        boxqp: Box<BoxQp>,
    },
    Staged {
        lq: Box<BoxLq>,
        /// the step in the stacked LQ's stage-major order
        d_stage: Vec<f64>,
    },
}

impl QpSeam {
    /// The seam for `settings.qp` (`Auto` resolved by the condensed size) and K egos.
    pub fn new(backend: QpBackend, n_egos: usize, n: usize, nx: usize) -> Result<Self, MpcError> {
        let nvk = n * NU;
        let nv = n_egos * nvk;
        Ok(match backend.resolve(nv) {
            QpBackend::Riccati => {
                if n_egos * nx > MAX_NX || n_egos * NU > MAX_NU {
                    return Err(MpcError::Memory {
                        why: format!(
                            "{n_egos} egos stack {} states and {} inputs per stage, more than the Riccati QP's {MAX_NX} and {MAX_NU}: use qp = \"boxqp\"",
                            n_egos * nx,
                            n_egos * NU
                        ),
                    });
                }
                QpSeam::Staged {
                    lq: Box::new(BoxLq::new(n, n_egos * nx, n_egos * NU)),
                    d_stage: vec![0.0; nv],
                }
            }
            other => QpSeam::Condensed {
                backend: other,
                h: vec![0.0; nv * nv],
                sens: vec![0.0; n_egos * nx * nvk],
                sens_next: vec![0.0; n_egos * nx * nvk],
                curv: vec![0.0; nx * nvk],
                boxqp: Box::new(BoxQp::new(nv)),
            },
        })
    }

    /// The backend that runs.
    pub fn backend(&self) -> QpBackend {
        match self {
            QpSeam::Condensed { backend, .. } => *backend,
            QpSeam::Staged { .. } => QpBackend::Riccati,
        }
    }

    /// The condensed Hessian H̃ (tests compare the backends on it).
    #[cfg(test)]
    pub fn dense_h(&self) -> &[f64] {
        match self {
            QpSeam::Condensed { h, .. } => h,
            QpSeam::Staged { .. } => &[],
        }
    }

    /// Build the subproblem from the linearisation (the gradient g̃ is the engine's).
    pub fn assemble(&mut self, q: &QpData) {
        match self {
            QpSeam::Condensed {
                h, sens, sens_next, curv, ..
            } => condense(q, h, sens, sens_next, curv),
            QpSeam::Staged { lq, .. } => stage_wise(q, lq),
        }
    }

    /// Solve for the scaled step `d` (ego-major); returns the QP iterations, None when the
    /// solver failed or the step is not finite.
    pub fn solve(&mut self, q_egos: usize, n: usize, grad: &[f64], lo: &[f64], hi: &[f64], d: &mut [f64]) -> Option<usize> {
        d.fill(0.0);
        let iters = match self {
            QpSeam::Condensed { backend, h, boxqp, .. } => match backend {
                QpBackend::Clarabel => {
                    clarabel_qp::solve(h, grad, lo, hi, d)?;
                    0
                }
                _ => {
                    let (st, it) = boxqp.solve(h, grad, lo, hi, d);
                    if st == BoxQpStatus::NotPositiveDefinite {
                        return None;
                    }
                    it
                }
            },
            QpSeam::Staged { lq, d_stage } => {
                // ego-major (the plan's order) ↔ stage-major (the stacked LQ's)
                let nvk = n * NU;
                for e in 0..q_egos {
                    for k in 0..n {
                        for j in 0..NU {
                            let (i, t) = (e * nvk + k * NU + j, k * q_egos * NU + e * NU + j);
                            lq.lo[t] = lo[i];
                            lq.hi[t] = hi[i];
                        }
                    }
                }
                d_stage.fill(0.0);
                let (st, it) = lq.solve(d_stage);
                if st == BoxLqStatus::NotPositiveDefinite {
                    return None;
                }
                for e in 0..q_egos {
                    for k in 0..n {
                        for j in 0..NU {
                            d[e * nvk + k * NU + j] = d_stage[k * q_egos * NU + e * NU + j];
                        }
                    }
                }
                it
            }
        };
        d.iter().all(|v| v.is_finite()).then_some(iters)
    }
}

/// The condensed Hessian: block (e, f) = Σ_k P_ekᵀ H_k[e, f] P_fk (scaled columns), with the
/// damping and the regularisation on the diagonal.
fn condense(q: &QpData, h: &mut [f64], sens: &mut Vec<f64>, sens_next: &mut Vec<f64>, curv: &mut [f64]) {
    let (nx, n, ne) = (q.nx, q.n, q.n_egos);
    let nvk = n * NU;
    let nv = ne * nvk;
    let scale = q.scale;
    h[..nv * nv].fill(0.0);
    sens.fill(0.0);
    for k in 0..n {
        // S_{k+1} = A_k S_k + B_k E_k, columns 0..(k+1)·NU, ego by ego
        for e in 0..ne {
            let ab = e * n + k;
            let a = &q.a[ab * nx * nx..(ab + 1) * nx * nx];
            let b = &q.b[ab * nx * NU..(ab + 1) * nx * NU];
            let so = e * nx * nvk;
            for i in 0..nx {
                // row i of A_k S_k, summed over l in order for every column at once
                let out = &mut sens_next[so + i * nvk..][..k * NU];
                out.fill(0.0);
                for l in 0..nx {
                    let ail = a[i * nx + l];
                    for (o, s) in out.iter_mut().zip(&sens[so + l * nvk..][..k * NU]) {
                        *o += ail * s;
                    }
                }
                for j in 0..NU {
                    sens_next[so + i * nvk + k * NU + j] = b[i * NU + j];
                }
            }
        }
        std::mem::swap(sens, sens_next);
        let cols = (k + 1) * NU;
        if let Some(hx) = q.hx {
            // the state's own curvature block: S_{k+1}ᵀ M S_{k+1} on each ego's diagonal block
            for e in 0..ne {
                let m = &hx[(e * (n + 1) + k + 1) * nx * nx..][..nx * nx];
                let se = &sens[e * nx * nvk..][..nx * nvk];
                add_state_block(m, se, nx, nvk, cols, scale, &mut h[e * nvk * nv + e * nvk..], nv, curv);
            }
        }
        for e in 0..ne {
            for f in e..ne {
                let Some(hb) = q.pose_block(e, f, k + 1) else {
                    continue;
                };
                let (se, sf) = (e * nx * nvk, f * nx * nvk);
                for c1 in 0..cols {
                    let s1 = scale[c1 % NU];
                    let p1 = [sens[se + c1] * s1, sens[se + nvk + c1] * s1, sens[se + 2 * nvk + c1] * s1];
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
                    // one row of the block, element by element (slices: no bounds checks inside)
                    let span = c2_start..cols;
                    let (r0, r1, r2) = (
                        &sens[sf..][span.clone()],
                        &sens[sf + nvk..][span.clone()],
                        &sens[sf + 2 * nvk..][span.clone()],
                    );
                    let out = &mut h[row..][span];
                    let term = |i: usize, s2: f64| (hp[0] * r0[i] + hp[1] * r1[i] + hp[2] * r2[i]) * s2;
                    // the columns alternate between the two inputs' scales: an odd first column
                    // alone, then pairs (the same operations per element, in a form that
                    // vectorises)
                    let first = c2_start % NU;
                    if first == 1 {
                        out[0] += term(0, scale[1]);
                    }
                    const { assert!(NU == 2) };
                    debug_assert_eq!((out.len() - first) % NU, 0, "a row ends with a whole stage");
                    let pairs = out[first..].chunks_exact_mut(NU);
                    for (p, pair) in pairs.enumerate() {
                        let i = first + p * NU;
                        pair[0] += term(i, scale[0]);
                        pair[1] += term(i + 1, scale[1]);
                    }
                }
            }
        }
    }
    let mut maxdiag: f64 = 0.0;
    for i in 0..nv {
        maxdiag = maxdiag.max(h[i * nv + i]);
    }
    let mu = q.mu * (1.0 + maxdiag);
    for i in 0..nv {
        for j in 0..i {
            h[i * nv + j] = h[j * nv + i];
        }
        h[i * nv + i] += 2.0 * q.input_weight + mu;
    }
}

/// `h[c1, c2] += s_{c1}·s_{c2}·(Sᵀ M S)[c1, c2]` for `c1 ≤ c2 < cols`: a state block `M`
/// (nx × nx) seen through the sensitivities `S` (nx rows of `nvk`), with the input scaling `s`,
/// into the upper triangle of the block starting at `h[0]` (row stride `nv`). Only the states
/// the curvature involves count (ψ and u; v and r too for the bicycle); `tmp` holds
/// `T = M S` scaled by column (nx rows of `nvk`).
#[allow(clippy::too_many_arguments)]
fn add_state_block(
    m: &[f64],
    sens: &[f64],
    nx: usize,
    nvk: usize,
    cols: usize,
    scale: [f64; NU],
    h: &mut [f64],
    nv: usize,
    tmp: &mut [f64],
) {
    let mut act = [0; MAX_NX];
    let na = active_rows(m, nx, &mut act);
    let act = &act[..na];
    for (r, &i) in act.iter().enumerate() {
        let t = &mut tmp[r * nvk..][..cols];
        t.fill(0.0);
        for &j in act {
            let mij = m[i * nx + j];
            for (tc, sc) in t.iter_mut().zip(&sens[j * nvk..][..cols]) {
                *tc += mij * sc;
            }
        }
        for (c, tc) in t.iter_mut().enumerate() {
            *tc *= scale[c % NU];
        }
    }
    for c1 in 0..cols {
        let s1 = scale[c1 % NU];
        let out = &mut h[c1 * nv..][c1..cols];
        for (r, &i) in act.iter().enumerate() {
            let w = sens[i * nvk + c1] * s1;
            for (o, tc) in out.iter_mut().zip(&tmp[r * nvk..][c1..cols]) {
                *o += w * tc;
            }
        }
    }
}

/// The QP before condensing, for the Riccati backend: the egos' states stacked (K·nx per
/// stage), their inputs too (K·2, stage-major), block-diagonal dynamics, the stage Hessians
/// with the pairs' cross blocks.
fn stage_wise(q: &QpData, lq: &mut BoxLq) {
    let (nx, n, ne) = (q.nx, q.n, q.n_egos);
    let (nxs, nus) = (ne * nx, ne * NU);
    let w = q.input_weight;
    lq.resize(n, nxs, nus);
    lq.set_blocks(ne);
    for k in 1..=n {
        let qm = &mut lq.q_mat[k * nxs * nxs..(k + 1) * nxs * nxs];
        qm.fill(0.0);
        for e in 0..ne {
            for f in e..ne {
                let Some(hb) = q.pose_block(e, f, k) else {
                    continue;
                };
                for r in 0..3 {
                    for c in 0..3 {
                        qm[(e * nx + r) * nxs + f * nx + c] = hb[r * 3 + c];
                        if e != f {
                            qm[(f * nx + c) * nxs + e * nx + r] = hb[r * 3 + c];
                        }
                    }
                }
            }
        }
        if let Some(hx) = q.hx {
            for e in 0..ne {
                let m = &hx[(e * (n + 1) + k) * nx * nx..][..nx * nx];
                for r in 0..nx {
                    for c in 0..nx {
                        qm[(e * nx + r) * nxs + e * nx + c] += m[r * nx + c];
                    }
                }
            }
        }
        let qv = &mut lq.q_vec[k * nxs..(k + 1) * nxs];
        qv.fill(0.0);
        for e in 0..ne {
            qv[e * nx..e * nx + 3].copy_from_slice(&q.gz[e * (n + 1) + k]);
        }
    }
    lq.a[..n * nxs * nxs].fill(0.0);
    lq.b[..n * nxs * nus].fill(0.0);
    for k in 0..n {
        for e in 0..ne {
            let ab = e * n + k;
            let a = &q.a[ab * nx * nx..(ab + 1) * nx * nx];
            let b = &q.b[ab * nx * NU..(ab + 1) * nx * NU];
            for r in 0..nx {
                for c in 0..nx {
                    lq.a[k * nxs * nxs + (e * nx + r) * nxs + e * nx + c] = a[r * nx + c];
                }
                for j in 0..NU {
                    lq.b[k * nxs * nus + (e * nx + r) * nus + e * NU + j] = b[r * NU + j] * q.scale[j];
                }
            }
        }
    }
    let maxdiag = lq.condensed_max_diag();
    let mu = q.mu * (1.0 + maxdiag);
    for k in 0..n {
        for e in 0..ne {
            for j in 0..NU {
                let uu = (q.plan[e * n + k][j] - q.center[j]) / q.scale[j];
                lq.r_diag[k * nus + e * NU + j] = 2.0 * w + mu;
                lq.r_vec[k * nus + e * NU + j] = 2.0 * w * uu;
            }
        }
    }
}
