//! Dense box-constrained QP: min ½ xᵀHx + gᵀx s.t. lo ≤ x ≤ hi, H positive definite.
//!
//! A primal active-set method (Nocedal & Wright, *Numerical Optimization*, 2nd ed., §16.5,
//! specialised to bounds): the free block of H is factored by a dense Cholesky each
//! iteration. All buffers live in [`BoxQp`] and are sized once.

/// Result of a box-QP solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxQpStatus {
    /// The KKT conditions hold (multipliers of the fixed variables within `tol`).
    Converged,
    /// Iteration limit reached (the iterate is still feasible and no worse than the start).
    IterationLimit,
    /// The free block of H was not positive definite.
    NotPositiveDefinite,
}

/// Reusable workspace for problems up to `cap` variables.
#[derive(Clone, Debug)]
pub struct BoxQp {
    cap: usize,
    grad: Vec<f64>,
    free: Vec<bool>,
    idx: Vec<usize>,
    chol: Vec<f64>,
    rhs: Vec<f64>,
    pub max_iter: usize,
    pub tol: f64,
}

impl BoxQp {
    pub fn new(cap: usize) -> Self {
        BoxQp {
            cap,
            grad: vec![0.0; cap],
            free: vec![false; cap],
            idx: vec![0; cap],
            chol: vec![0.0; cap * cap],
            rhs: vec![0.0; cap],
            max_iter: 80,
            tol: 1e-10,
        }
    }

    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Solve in place: `x` holds the start on entry (it is projected) and the solution on exit.
    /// `h` is row-major `n × n` (symmetric positive definite).
    ///
    /// Primal active-set method: Newton steps on the free variables, stopping at the first
    /// bound that blocks (which becomes fixed), and releasing the fixed variable whose
    /// multiplier has the wrong sign once the free subproblem is solved. Finite termination
    /// for a strictly convex QP; every iterate is feasible and no worse than the previous one.
    pub fn solve(&mut self, h: &[f64], g: &[f64], lo: &[f64], hi: &[f64], x: &mut [f64]) -> (BoxQpStatus, usize) {
        let n = g.len();
        assert!(n <= self.cap, "box-QP capacity {} < {}", self.cap, n);
        for i in 0..n {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
        self.gradient(h, g, x, n);
        // initial working set: variables on a bound whose gradient pushes outwards
        for i in 0..n {
            let at_lo = x[i] <= lo[i] && self.grad[i] > 0.0;
            let at_hi = x[i] >= hi[i] && self.grad[i] < 0.0;
            self.free[i] = !(at_lo || at_hi);
        }
        let max_iter = self.max_iter.min(4 * n).max(n);
        // The iterate minimises the QP over the free variables: the last step was a full,
        // unblocked Newton step. Another Newton step would only be rounding noise (of order
        // cond(H_ff)·ε, which can stay above any fixed threshold and stall the method).
        let mut on_free_minimum = false;
        for iter in 0..max_iter {
            let mut nf = 0usize;
            for i in 0..n {
                if self.free[i] {
                    self.idx[nf] = i;
                    nf += 1;
                }
            }
            // Newton step on the free variables: H_ff p_f = −grad_f
            let mut pmax: f64 = 0.0;
            if nf > 0 && !on_free_minimum {
                if !cholesky(h, n, &self.idx[..nf], &mut self.chol) {
                    return (BoxQpStatus::NotPositiveDefinite, iter);
                }
                for (k, &i) in self.idx[..nf].iter().enumerate() {
                    self.rhs[k] = -self.grad[i];
                }
                chol_solve(&self.chol, nf, &mut self.rhs[..nf]);
                for k in 0..nf {
                    pmax = pmax.max(self.rhs[k].abs());
                }
            }
            let xscale = 1.0 + x.iter().take(n).fold(0.0f64, |a, v| a.max(v.abs()));
            if on_free_minimum || pmax <= 1e-14 * xscale {
                // free subproblem solved: check the multipliers of the fixed variables
                let mut worst = 0usize;
                let mut wv = self.tol;
                for i in 0..n {
                    if self.free[i] {
                        continue;
                    }
                    // at a lower bound the gradient must be ≥ 0, at an upper ≤ 0
                    let viol = if x[i] <= lo[i] { -self.grad[i] } else { self.grad[i] };
                    if viol > wv {
                        wv = viol;
                        worst = i;
                    }
                }
                if wv <= self.tol {
                    return (BoxQpStatus::Converged, iter);
                }
                self.free[worst] = true;
                on_free_minimum = false;
                continue;
            }
            // longest feasible step along p (≤ 1), and the blocking variable
            let mut alpha = 1.0;
            let mut block = usize::MAX;
            for (k, &i) in self.idx[..nf].iter().enumerate() {
                let p = self.rhs[k];
                let room = if p > 0.0 {
                    (hi[i] - x[i]) / p
                } else if p < 0.0 {
                    (lo[i] - x[i]) / p
                } else {
                    f64::INFINITY
                };
                if room < alpha {
                    alpha = room.max(0.0);
                    block = i;
                }
            }
            for (k, &i) in self.idx[..nf].iter().enumerate() {
                x[i] = (x[i] + alpha * self.rhs[k]).clamp(lo[i], hi[i]);
            }
            if block != usize::MAX {
                let p = self.rhs[self.idx[..nf].iter().position(|&i| i == block).unwrap_or(0)];
                x[block] = if p > 0.0 { hi[block] } else { lo[block] };
                self.free[block] = false;
            }
            on_free_minimum = block == usize::MAX;
            self.gradient(h, g, x, n);
        }
        (BoxQpStatus::IterationLimit, max_iter)
    }

    fn gradient(&mut self, h: &[f64], g: &[f64], x: &[f64], n: usize) {
        for i in 0..n {
            let mut s = g[i];
            let row = &h[i * n..(i + 1) * n];
            for j in 0..n {
                s += row[j] * x[j];
            }
            self.grad[i] = s;
        }
    }
}

/// Cholesky factor (lower, row-major `m × m`) of the submatrix of `h` on `idx`.
pub(super) fn cholesky(h: &[f64], n: usize, idx: &[usize], l: &mut [f64]) -> bool {
    let m = idx.len();
    for a in 0..m {
        for b in 0..=a {
            let mut s = h[idx[a] * n + idx[b]];
            for k in 0..b {
                s -= l[a * m + k] * l[b * m + k];
            }
            if a == b {
                if s <= 0.0 || !s.is_finite() {
                    return false;
                }
                l[a * m + a] = s.sqrt();
            } else {
                l[a * m + b] = s / l[b * m + b];
            }
        }
    }
    true
}

/// Solve L Lᵀ x = b in place (L lower, row-major m × m). Inlined, so that the Riccati
/// recursion's stage solves (m a compile-time constant there) unroll.
#[inline(always)]
pub(super) fn chol_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * m + k] * b[k];
        }
        b[i] = s / l[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in i + 1..m {
            s -= l[k * m + i] * b[k];
        }
        b[i] = s / l[i * m + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unconstrained_and_bound_constrained_optima() {
        // H = [[2,0.5],[0.5,1]], g = [-2,-1]: unconstrained optimum solves H x = -g.
        let h = [2.0, 0.5, 0.5, 1.0];
        let g = [-2.0, -1.0];
        let mut qp = BoxQp::new(2);
        let mut x = [0.0, 0.0];
        let (s, _) = qp.solve(&h, &g, &[-10.0, -10.0], &[10.0, 10.0], &mut x);
        assert_eq!(s, BoxQpStatus::Converged);
        let det = 2.0 - 0.25;
        let xs = [(2.0 * 1.0 - 0.5 * 1.0) / det, (2.0 * 1.0 - 0.5 * 2.0) / det];
        assert!((x[0] - xs[0]).abs() < 1e-9 && (x[1] - xs[1]).abs() < 1e-9, "{x:?}");
        // with x0 ≤ 0.5 active: x1 minimises ½·1·x1² + 0.5·0.5·x1 − x1 → x1 = 0.75
        let mut x = [0.0, 0.0];
        qp.solve(&h, &g, &[-10.0, -10.0], &[0.5, 10.0], &mut x);
        assert!((x[0] - 0.5).abs() < 1e-12 && (x[1] - 0.75).abs() < 1e-9, "{x:?}");
    }

    #[test]
    fn an_ill_conditioned_problem_ends_after_its_newton_step() {
        // H = Mᵀ diag(10^(−6…4)) M (condition 1e10) with its minimiser inside the box: the
        // Newton step reaches it, and a second one would be rounding noise above the step
        // threshold (the iteration limit of 80 was hit so, at ~60 % of a bicycle step's time).
        let n = 40;
        let mut rng = crate::rng::Rng::new(7);
        let m: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let mut h = vec![0.0; n * n];
        for k in 0..n {
            let w = 10f64.powf(-6.0 + 10.0 * k as f64 / (n - 1) as f64);
            for i in 0..n {
                for j in 0..n {
                    h[i * n + j] += w * m[k * n + i] * m[k * n + j];
                }
            }
        }
        let g: Vec<f64> = (0..n).map(|_| rng.range(-1e-3, 1e-3)).collect();
        let mut qp = BoxQp::new(n);
        let mut x = vec![0.0; n];
        let (status, iters) = qp.solve(&h, &g, &vec![-1e9; n], &vec![1e9; n], &mut x);
        assert_eq!((status, iters), (BoxQpStatus::Converged, 1));
    }

    #[test]
    fn matches_brute_force_on_random_problems() {
        let mut rng = crate::rng::Rng::new(12345);
        let mut rnd = || rng.range(-1.0, 1.0);
        let n = 6;
        let mut qp = BoxQp::new(n);
        for _ in 0..50 {
            let mut m = vec![0.0; n * n];
            for v in m.iter_mut() {
                *v = rnd();
            }
            let mut h = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    for k in 0..n {
                        h[i * n + j] += m[k * n + i] * m[k * n + j];
                    }
                }
                h[i * n + i] += 0.1;
            }
            let g: Vec<f64> = (0..n).map(|_| 3.0 * rnd()).collect();
            let lo = vec![-0.5; n];
            let hi = vec![0.5; n];
            let mut x = vec![0.0; n];
            qp.solve(&h, &g, &lo, &hi, &mut x);
            // KKT: projected gradient is zero
            for i in 0..n {
                let mut gi = g[i];
                for j in 0..n {
                    gi += h[i * n + j] * x[j];
                }
                let ok = (x[i] > lo[i] + 1e-12 && x[i] < hi[i] - 1e-12 && gi.abs() < 1e-7)
                    || (x[i] <= lo[i] + 1e-12 && gi >= -1e-7)
                    || (x[i] >= hi[i] - 1e-12 && gi <= 1e-7);
                assert!(ok, "i={i} x={} g={gi}", x[i]);
            }
        }
    }
}
