//! Curvature of the stage merit: D×D blocks (D = 3 for one ego's pose, 6 for the poses of a
//! pair of egos), seeded by finite differences of the exact AD gradient, clipped to be positive
//! semidefinite (the potential is not convex), then updated by damped BFGS between
//! linearisations.

use nalgebra::{Const, SMatrix};

/// Damped BFGS update (Powell) of a D×D block (row-major) from the step `s = x1 − x0` and the
/// gradient change `y = g1 − g0`; keeps it positive definite. Steps too small to carry
/// curvature information, or non-finite data, leave the block unchanged.
pub(crate) fn bfgs_update<const D: usize>(b: &mut [f64], x0: &[f64; D], x1: &[f64; D], g0: &[f64; D], g1: &[f64; D]) {
    let mut s = [0.0; D];
    let mut y = [0.0; D];
    for i in 0..D {
        s[i] = x1[i] - x0[i];
        y[i] = g1[i] - g0[i];
    }
    let ss = dot(&s, &s);
    if ss < 1e-20 {
        return;
    }
    let mut bs = [0.0; D];
    for (i, v) in bs.iter_mut().enumerate() {
        *v = dot(&b[i * D..(i + 1) * D], &s);
    }
    let sbs = dot(&s, &bs);
    let sy = dot(&s, &y);
    if sbs.is_nan() || sbs <= 1e-300 || !sy.is_finite() {
        return;
    }
    let theta = if sy >= 0.2 * sbs { 1.0 } else { 0.8 * sbs / (sbs - sy) };
    let mut r = [0.0; D];
    for i in 0..D {
        r[i] = theta * y[i] + (1.0 - theta) * bs[i];
    }
    let sr = dot(&s, &r);
    if sr.is_nan() || sr <= 1e-300 {
        return;
    }
    for i in 0..D {
        for j in 0..D {
            b[i * D + j] += -bs[i] * bs[j] / sbs + r[i] * r[j] / sr;
        }
    }
}

/// a·b summed left to right (the same rounding as the written-out sum).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = a[0] * b[0];
    for i in 1..a.len() {
        acc += a[i] * b[i];
    }
    acc
}

/// Symmetrise a D×D block (row-major) and clip its eigenvalues from below at 1e-8 of the
/// largest magnitude, into `out`: the nearest positive semidefinite block.
pub(crate) fn psd_clip<const D: usize>(h: &[f64], out: &mut [f64])
where
    Const<D>: nalgebra::DimSub<nalgebra::U1>,
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<Const<D>, nalgebra::DimDiff<Const<D>, nalgebra::U1>>
        + nalgebra::allocator::Allocator<nalgebra::DimDiff<Const<D>, nalgebra::U1>>,
{
    let m = SMatrix::<f64, D, D>::from_fn(|i, j| 0.5 * (h[i * D + j] + h[j * D + i]));
    let eig = m.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let floor = 1e-8 * lmax;
    let mut d = eig.eigenvalues;
    for v in d.iter_mut() {
        *v = v.max(floor);
    }
    let r = eig.eigenvectors * SMatrix::<f64, D, D>::from_diagonal(&d) * eig.eigenvectors.transpose();
    for i in 0..D {
        for j in 0..D {
            out[i * D + j] = r[(i, j)];
        }
    }
}

/// The indices of the rows of an n×n block (row-major) with a nonzero entry, into `act`;
/// returns how many.
pub(crate) fn active_rows(m: &[f64], n: usize, act: &mut [usize]) -> usize {
    let mut na = 0;
    for i in 0..n {
        if m[i * n..(i + 1) * n].iter().any(|&v| v != 0.0) {
            act[na] = i;
            na += 1;
        }
    }
    na
}

/// [`psd_clip`] of a symmetric n×n block (n ≤ 6) that is zero outside its active rows and
/// columns: the clip of the compact active block, scattered back (zero elsewhere).
pub(crate) fn psd_clip_sparse(m: &[f64], n: usize, out: &mut [f64]) {
    let mut act = [0; 6];
    let na = active_rows(m, n, &mut act);
    out[..n * n].fill(0.0);
    let mut c = [0.0; 36];
    for (r, &i) in act[..na].iter().enumerate() {
        for (k, &j) in act[..na].iter().enumerate() {
            c[r * na + k] = m[i * n + j];
        }
    }
    let mut o = [0.0; 36];
    match na {
        0 => return,
        // psd_clip's floor: 1e-8 of the largest magnitude
        1 => o[0] = c[0].max(1e-8 * c[0].abs()),
        2 => psd_clip_2(&c[..4], &mut o),
        3 => psd_clip::<3>(&c[..9], &mut o),
        4 => psd_clip::<4>(&c[..16], &mut o),
        5 => psd_clip::<5>(&c[..25], &mut o),
        _ => psd_clip::<6>(&c[..36], &mut o),
    }
    for (r, &i) in act[..na].iter().enumerate() {
        for (k, &j) in act[..na].iter().enumerate() {
            out[i * n + j] = o[r * na + k];
        }
    }
}

/// [`psd_clip`] of a 2×2 block in closed form: eigenvalues `m ± r` of the symmetrised block
/// (`m` the mean of the diagonal, `r = √(((a − c)/2)² + b²)`), the eigenvector of the larger
/// `(b, λ₁ − a)` or `(λ₁ − c, b)` (the longer of the two), the smaller raised to the floor.
fn psd_clip_2(h: &[f64], out: &mut [f64]) {
    let (a, b, c) = (h[0], 0.5 * (h[1] + h[2]), h[3]);
    let (mean, half) = (0.5 * (a + c), 0.5 * (a - c));
    let r = half.hypot(b);
    let (l1, l2) = (mean + r, mean - r);
    let floor = 1e-8 * l1.abs().max(l2.abs());
    if l2 >= floor {
        out[..4].copy_from_slice(&[a, b, b, c]);
        return;
    }
    let (d1, d2) = (l1.max(floor), floor);
    // unit eigenvector of l1
    let (p, q) = if half >= 0.0 { (l1 - c, b) } else { (b, l1 - a) };
    let n = p.hypot(q);
    let (x, y) = if n > 0.0 { (p / n, q / n) } else { (1.0, 0.0) };
    // d1·v vᵀ + d2·w wᵀ with w = (−y, x)
    out[0] = d1 * x * x + d2 * y * y;
    out[1] = (d1 - d2) * x * y;
    out[2] = out[1];
    out[3] = d1 * y * y + d2 * x * x;
}

/// The finite-difference seed of a D×D block: column c is (∇m(x + h_c e_c) − ∇m(x))/h_c with
/// h_c = 1e-6·min(1 + |x_c|, 10), clipped PSD into `out`. None when a gradient is not finite.
pub(crate) fn seed<const D: usize>(x: &[f64; D], g: &[f64; D], grad: impl Fn(&[f64; D]) -> [f64; D], out: &mut [f64]) -> Option<()>
where
    Const<D>: nalgebra::DimSub<nalgebra::U1>,
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<Const<D>, nalgebra::DimDiff<Const<D>, nalgebra::U1>>
        + nalgebra::allocator::Allocator<nalgebra::DimDiff<Const<D>, nalgebra::U1>>,
{
    let mut hm = [[0.0; D]; D];
    for c in 0..D {
        let h = 1e-6 * (1.0 + x[c].abs()).min(10.0);
        let mut xp = *x;
        xp[c] += h;
        let gc = grad(&xp);
        for r in 0..D {
            hm[r][c] = (gc[r] - g[r]) / h;
        }
    }
    if !hm.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    psd_clip::<D>(hm.as_flattened(), out);
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psd_clip_keeps_a_positive_definite_block_and_lifts_negative_eigenvalues() {
        let spd = [4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0];
        let mut out = [0.0; 9];
        psd_clip::<3>(&spd, &mut out);
        for (a, b) in spd.iter().zip(&out) {
            assert!((a - b).abs() < 1e-12, "{spd:?} -> {out:?}");
        }
        // eigenvalues 3 and −1: the −1 goes to the floor
        let indef = [1.0, 2.0, 2.0, 1.0];
        let mut m = [0.0; 36];
        m[0] = indef[0];
        m[1] = indef[1];
        m[6] = indef[2];
        m[7] = indef[3];
        let mut out6 = [0.0; 36];
        psd_clip::<6>(&m, &mut out6);
        let v = [1.0, -1.0, 0.0, 0.0, 0.0, 0.0];
        let mut q = 0.0;
        for i in 0..6 {
            for j in 0..6 {
                q += v[i] * out6[i * 6 + j] * v[j];
            }
        }
        assert!((0.0..1e-6).contains(&q), "quadratic form {q}");
    }

    #[test]
    fn the_closed_form_2x2_clip_is_the_eigen_clip() {
        let mut rng = crate::rng::Rng::new(5);
        for _ in 0..2000 {
            let (a, b, c) = (rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), rng.range(-3.0, 3.0));
            let h = [a, b, b, c];
            let (mut closed, mut eigen) = ([0.0; 4], [0.0; 4]);
            psd_clip_2(&h, &mut closed);
            psd_clip::<2>(&h, &mut eigen);
            for (x, y) in closed.iter().zip(&eigen) {
                assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{h:?}: {closed:?} vs {eigen:?}");
            }
        }
        // diagonal, zero and already semidefinite blocks
        for h in [[-1.0, 0.0, 0.0, 2.0], [0.0; 4], [2.0, 1.0, 1.0, 2.0], [0.0, 1.0, 1.0, 0.0]] {
            let (mut closed, mut eigen) = ([0.0; 4], [0.0; 4]);
            psd_clip_2(&h, &mut closed);
            psd_clip::<2>(&h, &mut eigen);
            for (x, y) in closed.iter().zip(&eigen) {
                assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{h:?}: {closed:?} vs {eigen:?}");
            }
        }
    }

    #[test]
    fn the_sparse_clip_is_the_full_clip() {
        // a 6×6 block zero outside rows/columns 2..6 (the bicycle's curvature)
        let mut rng = crate::rng::Rng::new(6);
        for _ in 0..200 {
            let mut m = [0.0; 36];
            for i in 2..6 {
                for j in i..6 {
                    let v = rng.range(-2.0, 2.0);
                    m[i * 6 + j] = v;
                    m[j * 6 + i] = v;
                }
            }
            let (mut sparse, mut full) = ([0.0; 36], [0.0; 36]);
            psd_clip_sparse(&m, 6, &mut sparse);
            psd_clip::<6>(&m, &mut full);
            // the full clip lifts the zero eigenvalues of the inactive rows to its floor
            let lmax = full.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for (x, y) in sparse.iter().zip(&full) {
                assert!((x - y).abs() <= 1e-7 * lmax, "{sparse:?} vs {full:?}");
            }
        }
    }

    #[test]
    fn bfgs_update_satisfies_the_secant_condition_on_convex_data() {
        let mut b = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let x0 = [0.0; 3];
        let x1 = [0.1, -0.2, 0.05];
        // gradient of ½ xᵀ diag(2, 3, 5) x
        let g = |x: &[f64; 3]| [2.0 * x[0], 3.0 * x[1], 5.0 * x[2]];
        bfgs_update::<3>(&mut b, &x0, &x1, &g(&x0), &g(&x1));
        let y = g(&x1);
        for i in 0..3 {
            let bs: f64 = (0..3).map(|j| b[i * 3 + j] * x1[j]).sum();
            assert!((bs - y[i]).abs() < 1e-12, "row {i}: {bs} vs {}", y[i]);
        }
    }
}
