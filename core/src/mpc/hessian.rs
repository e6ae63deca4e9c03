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
