//! The condensed box-QP solved by Clarabel (interior point), for comparison with the
//! projected-Newton [`super::boxqp`] and as a reference solution.
//!
//! min ½ dᵀHd + gᵀd  s.t.  [I; −I] d + s = [hi; −lo],  s ≥ 0.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};

/// Solve into `d`; None if Clarabel did not report (almost) solved.
pub(super) fn solve(h: &[f64], g: &[f64], lo: &[f64], hi: &[f64], d: &mut [f64]) -> Option<()> {
    let n = g.len();
    // upper triangle of H, column by column
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(n * (n + 1) / 2);
    let mut nzval = Vec::with_capacity(n * (n + 1) / 2);
    colptr.push(0);
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(h[i * n + j]);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(n, n, colptr, rowval, nzval);
    let mut acol = Vec::with_capacity(n + 1);
    let mut arow = Vec::with_capacity(2 * n);
    let mut aval = Vec::with_capacity(2 * n);
    acol.push(0);
    for j in 0..n {
        arow.push(j);
        aval.push(1.0);
        arow.push(n + j);
        aval.push(-1.0);
        acol.push(arow.len());
    }
    let a = CscMatrix::new(2 * n, n, acol, arow, aval);
    let mut b = Vec::with_capacity(2 * n);
    b.extend_from_slice(hi);
    b.extend(lo.iter().map(|v| -v));
    let cones = [NonnegativeConeT(2 * n)];
    let settings = DefaultSettingsBuilder::default().verbose(false).build().ok()?;
    let mut solver = DefaultSolver::new(&p, g, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            d[..n].copy_from_slice(&solver.solution.x[..n]);
            Some(())
        }
        _ => None,
    }
}
