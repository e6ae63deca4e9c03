//! Energies of a unit-density ego segment with a unit-density segment, infinite line or ray.

use super::point::ray_pot;
use super::util::{crossc, dotc, eps_corner, eps_form_ok, hv, log1p_div, pot, pot_c, subc, well_separated, CONTACT_GAP};
use crate::ad::Real;
use crate::geometry::{Line, Ray, V2};

/// `|tan ε|` below which segment–segment and segment–ray use the exact near-parallel
/// ("ε-form") closed form instead of the general one (whose rounding error grows like
/// `2e-16/|sin ε|`, and its gradient's like `1e-16/ε²`).
pub const EPS_FORM_TAN: f64 = 1e-2;

/// Interpolation step τ (rad) for near-parallel, near-*collinear* pairs where the ε-form's
/// corner terms are not valid: `|tan ε| < τ` is handled by quartic interpolation in the
/// relative angle through the general closed form at ±τ, ±2τ and the parallel closed form at
/// 0. See `docs/maths.md` for the measurement behind the value.
pub const INTERP_TAU: f64 = 1e-3;

/// Unit direction and length of an ego segment.
#[inline(always)]
fn ego_dir<T: Real>(p1: V2<T>, p2: V2<T>) -> Option<(V2<T>, T)> {
    let d = p2 - p1;
    let l2 = d.norm2();
    if l2.val() == 0.0 {
        return None;
    }
    let l = l2.sqrt();
    let inv = T::one() / l;
    Some((d.scale(inv), l))
}

// ---------------------------------------------------------------------------------------------
// Segment–segment
// ---------------------------------------------------------------------------------------------

/// Mutual energy of two unit-density segments: `∫_{P₁P₂}∫_{Q₁Q₂} dl₁ dl₂ / |x − y|`
/// (paper eq. **FFEQ** with `kλ₁λ₂ = 1`; multiply by `k·λ₁·λ₂`). Units: m (m·m/m).
///
/// Closed form (Grover-type, exact): `I = [h(P₂)V(P₂) − h(P₁)V(P₁) − h'(Q₂)V(Q₂) +
/// h'(Q₁)V(Q₁)] / (ê₁ × ê₂)` with `V` the end points' [`point_segment`](super::point_segment)
/// potentials of the other segment and `h`, `h'` their signed distances from the other
/// carrier line. Near-parallel pairs (`|tan ε| < 1e-2`) use an exact rearrangement free of the
/// `1/sin ε` cancellation (see [`EPS_FORM_TAN`], [`INTERP_TAU`] and `docs/maths.md`).
///
/// Crossing segments and touching ends give finite energies (integrable singularity) and are
/// returned. Collinear overlapping segments count as [`CONTACT_GAP`] apart (finite). A zero-length
/// segment gives `0`.
#[inline]
pub fn segment_segment<T: Real>(p1: V2<T>, p2: V2<T>, q1: V2, q2: V2) -> T {
    let d2 = q2 - q1;
    let l2 = d2.norm();
    if l2 == 0.0 {
        return T::zero();
    }
    let Some((e1, l1)) = ego_dir(p1, p2) else {
        return T::zero();
    };
    let e2 = d2 * (1.0 / l2);
    let cr = crossc(e1, e2);
    let dt = dotc(e1, e2);
    if cr.val().abs() >= EPS_FORM_TAN * dt.val().abs() {
        return ss_general(p1, p2, e1, l1, q1, q2, e2, l2, cr);
    }
    let r11 = subc(p1, q1);
    let r12 = subc(p1, q2);
    let r21 = subc(p2, q1);
    let r22 = subc(p2, q2);
    let (d11, d12, d21, d22) = (r11.norm(), r12.norm(), r21.norm(), r22.norm());
    let (x1, h1) = (dotc(r11, e2), crossc(r11, e2));
    let (x2, h2) = (dotc(r21, e2), crossc(r21, e2));
    let (g1, k1) = (-r11.dot(e1), -r11.cross(e1));
    let (g2, k2) = (-r12.dot(e1), -r12.cross(e1));
    let pd = PairData {
        p1,
        p2,
        e1,
        l1,
        q1,
        q2,
        e2,
        l2,
        d: [d11, d12, d21, d22],
        x: [x1, x2],
        h: [h1, h2],
        k: [k1, k2],
        vp: [pot_c(d11, d12, x1, h1, l2), pot_c(d21, d22, x2, h2, l2)],
        vq: [pot(d11, d21, g1, k1, l1), pot(d12, d22, g2, k2, l1)],
        cr,
        dt,
    };
    ss_near_parallel(&pd)
}

/// Everything the segment–segment closed forms need about one pair, computed once (and shared
/// between the pairs of [`polygon_polygon`](super::polygon_polygon)).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairData<T> {
    pub p1: V2<T>,
    pub p2: V2<T>,
    /// Ego unit direction and length.
    pub e1: V2<T>,
    pub l1: T,
    pub q1: V2,
    pub q2: V2,
    pub e2: V2,
    pub l2: f64,
    /// Corner distances |P₁−Q₁|, |P₁−Q₂|, |P₂−Q₁|, |P₂−Q₂|.
    pub d: [T; 4],
    /// `(P_i − Q₁)·ê₂` and `(P_i − Q₁)×ê₂`.
    pub x: [T; 2],
    pub h: [T; 2],
    /// `(Q_j − P₁)×ê₁`.
    pub k: [T; 2],
    /// `V(P_i; Q₁Q₂)` and `V(Q_j; P₁P₂)`.
    pub vp: [T; 2],
    pub vq: [T; 2],
    /// `ê₁ × ê₂`, `ê₁ · ê₂`.
    pub cr: T,
    pub dt: T,
}

/// Per-corner data of the pair `(P_i, Q_j)`: `r = |P_i − Q_j|` and the components
/// `x = (P_i − Q_j)·ê₂`, `y = (P_i − Q_j)×ê₂` along/across the other segment.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CornerPair<T> {
    pub r: T,
    pub x: T,
    pub y: T,
}

/// Whether a pair of directions `ê₁ × ê₂ = cr`, `ê₁ · ê₂ = dt` takes the general form (not the
/// near-parallel ones).
#[inline(always)]
pub(crate) fn general_form<T: Real>(cr: T, dt: T) -> bool {
    cr.val().abs() >= EPS_FORM_TAN * dt.val().abs()
}

/// The general Grover-type form: `h`, `vp` of the ego side's ends against the other segment,
/// `k`, `vq` of the other segment's ends against the ego side, `cr = ê₁ × ê₂`.
#[inline(always)]
pub(crate) fn general<T: Real>(h: [T; 2], vp: [T; 2], k: [T; 2], vq: [T; 2], cr: T) -> T {
    (hv(h[1], vp[1]) - hv(h[0], vp[0]) - hv(k[1], vq[1]) + hv(k[0], vq[0])) / cr
}

/// The general form from pair data.
#[inline(always)]
fn general_from<T: Real>(pd: &PairData<T>) -> T {
    general(pd.h, pd.vp, pd.k, pd.vq, pd.cr)
}

#[inline(never)]
pub(crate) fn ss_near_parallel<T: Real>(pd: &PairData<T>) -> T {
    let l2 = pd.l2;
    let [d11, d12, d21, d22] = pd.d;
    let [x1, x2] = pd.x;
    let [h1, h2] = pd.h;
    // Orient Q along the ego direction (the energy is symmetric in Q₁ ↔ Q₂).
    let fwd = pd.dt.val() >= 0.0;
    let (q1, q2, e2, cr, dt, corners, vq) = if fwd {
        let c = [
            CornerPair { r: d11, x: x1, y: h1 },
            CornerPair { r: d12, x: x1 - l2, y: h1 },
            CornerPair { r: d21, x: x2, y: h2 },
            CornerPair { r: d22, x: x2 - l2, y: h2 },
        ];
        (pd.q1, pd.q2, pd.e2, pd.cr, pd.dt, c, pd.vq)
    } else {
        let c = [
            CornerPair {
                r: d12,
                x: -(x1 - l2),
                y: -h1,
            },
            CornerPair { r: d11, x: -x1, y: -h1 },
            CornerPair {
                r: d22,
                x: -(x2 - l2),
                y: -h2,
            },
            CornerPair { r: d21, x: -x2, y: -h2 },
        ];
        (pd.q2, pd.q1, -pd.e2, -pd.cr, -pd.dt, c, [pd.vq[1], pd.vq[0]])
    };
    let th = -cr / (dt + 1.0); // tan(ε/2), sin ε = ê₂ × ê₁ = −cr
    let thv = th.val();
    let valid = corners.iter().all(|k| eps_form_ok(k.r.val(), k.x.val(), k.y.val(), thv));
    let separated = corners.iter().all(|k| well_separated(k.r.val(), k.y.val()));
    let noise = corners.iter().any(|k| k.y.val().abs() < 1e-12 * k.r.val());
    let (xa, xb) = (corners[0].x.val(), corners[2].x.val());
    let gap = (xa.min(xb) - l2).max(-xa.max(xb));
    let apart = gap >= 10.0 * INTERP_TAU * pd.l1.val();
    let (p1, p2, e1, l1) = (pd.p1, pd.p2, pd.e1, pd.l1);
    match route(valid, separated, noise, cr.val(), dt.val(), apart) {
        Route::EpsForm => ss_eps_form(p1, p2, &corners, pd.vp, vq, l1, q1, q2, e2, l2, th, dt),
        Route::General => general_from(pd),
        Route::Interp => ss_interp(INTERP_TAU, p1, p2, e1, l1, q1, q2, e2, l2, cr, dt),
        Route::Parallel => ss_parallel((p1 + p2) * 0.5, l1 * 0.5, q1, e2, l2),
    }
}

/// The general Grover-type closed form (non-parallel; any `cr ≠ 0`) from end points.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn ss_general<T: Real>(p1: V2<T>, p2: V2<T>, e1: V2<T>, l1: T, q1: V2, q2: V2, e2: V2, l2: f64, cr: T) -> T {
    let r11 = subc(p1, q1);
    let r12 = subc(p1, q2);
    let r21 = subc(p2, q1);
    let r22 = subc(p2, q2);
    let d11 = r11.norm();
    let d12 = r12.norm();
    let d21 = r21.norm();
    let d22 = r22.norm();
    // Ego end points in the field of Q.
    let h1 = crossc(r11, e2);
    let h2 = crossc(r21, e2);
    let vp1 = pot_c(d11, d12, dotc(r11, e2), h1, l2);
    let vp2 = pot_c(d21, d22, dotc(r21, e2), h2, l2);
    // Q's end points in the field of the ego segment: Q_j − P₁ = −r_1j.
    let k1 = -r11.cross(e1);
    let k2 = -r12.cross(e1);
    let vq1 = pot(d11, d21, -r11.dot(e1), k1, l1);
    let vq2 = pot(d12, d22, -r12.dot(e1), k2, l1);
    (hv(h2, vp2) - hv(h1, vp1) - hv(k2, vq2) + hv(k1, vq1)) / cr
}

/// The exact near-parallel rearrangement ("ε-form"), valid when no corner vector is carried
/// across a carrier line by the relative rotation (checked by the caller). `ê₁·ê₂ > 0` here,
/// `ê₁ = rot(ε)·ê₂`, `th = tan(ε/2)`, `dt = cos ε`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn ss_eps_form<T: Real>(
    p1: V2<T>,
    p2: V2<T>,
    c: &[CornerPair<T>; 4], // (1,1), (1,2), (2,1), (2,2)
    vp: [T; 2],
    vq: [T; 2],
    l1: T,
    q1: V2,
    q2: V2,
    e2: V2,
    l2: f64,
    th: T,
    dt: T,
) -> T {
    let inv_c2 = T::cst(2.0) / (dt + 1.0); // 1/cos²(ε/2)
    let a = |k: &CornerPair<T>| eps_corner(k.r, k.x, k.y, th, inv_c2);
    let kk = a(&c[2]) + a(&c[1]) - a(&c[0]) - a(&c[3]);
    let m1 = (p1 + p2) * 0.5;
    let m2 = (q1 + q2) * 0.5;
    let d = subc(m1, m2);
    let hbar = crossc(d, e2);
    let dd = dotc(d, e2);
    let dvq = vq[1] - vq[0];
    l1 * 0.5 * (vp[0] + vp[1]) + (vq[0] + vq[1]) * (0.5 * l2) - hbar * kk + hbar * th * dvq - dd * dvq
}

/// Which near-parallel route to take for a pair (see `docs/maths.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Route {
    EpsForm,
    General,
    Interp,
    Parallel,
}

/// Route choice: the ε-form when every corner passes the margin test and is well separated
/// from the other carrier line; otherwise the general form when `|tan ε| ≥ τ`; otherwise
/// (nearly collinear) angle interpolation if the projections on the common direction are
/// apart by at least `10·τ·L₁` (the interpolated function is then analytic well beyond ±2τ).
/// Otherwise the pair is nearly collinear and overlapping or touching, i.e. near contact: the
/// ε-form if its margin test passes and no corner is within rounding noise of the other carrier
/// line (`|y| < 1e-12·R`), else the general form if `|tan ε| ≥ 1e-8`, else the parallel form
/// ([`CONTACT_GAP`] apart on exact contact).
#[inline(always)]
pub(crate) fn route(valid: bool, separated: bool, noise: bool, cr: f64, dt: f64, apart: bool) -> Route {
    if valid && separated {
        Route::EpsForm
    } else if cr.abs() >= INTERP_TAU * dt {
        Route::General
    } else if apart {
        Route::Interp
    } else if valid && !noise {
        Route::EpsForm
    } else if cr.abs() >= 1e-8 * dt {
        Route::General
    } else {
        Route::Parallel
    }
}

/// Lagrange weights at `x` (in units of τ) for the nodes −2, −1, 0, 1, 2.
#[inline(always)]
fn lagrange5<T: Real>(x: T) -> [T; 5] {
    let xm2 = x - 2.0;
    let xm1 = x - 1.0;
    let xp1 = x + 1.0;
    let xp2 = x + 2.0;
    [
        x * xm1 * xp1 * xm2 * (1.0 / 24.0),
        x * xm1 * xp2 * xm2 * (-1.0 / 6.0),
        xm1 * xp1 * xm2 * xp2 * 0.25,
        x * xp1 * xp2 * xm2 * (-1.0 / 6.0),
        x * xm1 * xp1 * xp2 * (1.0 / 24.0),
    ]
}

/// `rot(α)·v`.
#[inline(always)]
fn rot(v: V2, alpha: f64) -> V2 {
    let (s, c) = alpha.sin_cos();
    V2 {
        x: c * v.x - s * v.y,
        y: s * v.x + c * v.y,
    }
}

/// Quartic interpolation in the relative angle α of an energy `f(α)` of the ego segment
/// rotated about its mid-point to direction `rot(α)·ê`: nodes ±τ, ±2τ by `general`, node 0 by
/// `parallel`. `eps` is the actual relative angle. `None` if the parallel node is singular.
#[inline(always)]
fn interp_angle<T: Real>(
    tau: f64,
    eps: T,
    m: V2<T>,
    half: T,
    e: V2,
    general: impl Fn(V2<T>, V2<T>, V2) -> T,
    parallel: impl Fn(V2<T>, T) -> T,
) -> Option<T> {
    let f0 = parallel(m, half);
    if !f0.val().is_finite() {
        return None;
    }
    let w = lagrange5(eps / tau);
    let mut acc = w[2] * f0;
    for (k, wk) in [(-2.0, w[0]), (-1.0, w[1]), (1.0, w[3]), (2.0, w[4])] {
        let dir = rot(e, k * tau);
        let off = V2 {
            x: half * dir.x,
            y: half * dir.y,
        };
        acc += wk * general(m - off, m + off, dir);
    }
    Some(acc)
}

#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(crate) fn ss_interp<T: Real>(tau: f64, p1: V2<T>, p2: V2<T>, e1: V2<T>, l1: T, q1: V2, q2: V2, e2: V2, l2: f64, cr: T, dt: T) -> T {
    let eps = (-cr).atan2(dt);
    let m = (p1 + p2) * 0.5;
    let half = l1 * 0.5;
    let general = |a: V2<T>, b: V2<T>, dir: V2| ss_general(a, b, V2::cst(dir), l1, q1, q2, e2, l2, crossc(V2::<T>::cst(dir), e2));
    let parallel = |m: V2<T>, half: T| ss_parallel(m, half, q1, e2, l2);
    match interp_angle(tau, eps, m, half, e2, general, parallel) {
        Some(v) => v,
        None if cr.val() != 0.0 => ss_general(p1, p2, e1, l1, q1, q2, e2, l2, cr),
        None => ss_parallel(m, half, q1, e2, l2),
    }
}

/// Exactly parallel segments: the ego segment `[m − half·ê, m + half·ê]` and `[q1, q1 + l2·ê]`,
/// gap `h ≥ 0`. `I = G(x₂−y₁) + G(x₁−y₂) − G(x₁−y₁) − G(x₂−y₂)`, `G(u) = u·asinh(u/h) −
/// √(u²+h²)`, evaluated as `Σ± [|u| ln(|u| + R_u) − R_u] − c·ln h` with `c = Σ±|u|` (twice the
/// overlap length, exactly 0 when the projections do not overlap): no `1/h` cancellation in
/// the value or the gradient as `h → 0`, and `h = 0` (collinear, `G₀(u) = |u| ln|u|` up to
/// terms that cancel) needs no special case. Collinear and overlapping: [`CONTACT_GAP`] apart.
#[inline]
pub(crate) fn ss_parallel<T: Real>(m: V2<T>, half: T, q1: V2, e: V2, l2: f64) -> T {
    let r = subc(m, q1);
    let xc = dotc(r, e);
    let h = crossc(r, e).abs();
    let x1 = xc - half;
    let x2 = xc + half;
    let overlap = x2.val() > 0.0 && x1.val() < l2;
    // collinear and overlapping: `CONTACT_GAP` apart
    let h = if overlap && h.val() == 0.0 { T::cst(CONTACT_GAP) } else { h };
    let h2 = h * h;
    let g = |u: T| {
        let a = u.abs();
        let ru = (u * u + h2).sqrt();
        if a.val() == 0.0 {
            -ru
        } else {
            a * (a + ru).ln() - ru
        }
    };
    let (u1, u2, u3, u4) = (x2, x1 - l2, x1, x2 - l2); // + + − −
    let mut v = g(u1) + g(u2) - g(u3) - g(u4);
    if overlap {
        let c = u1.abs() + u2.abs() - u3.abs() - u4.abs();
        v -= c * h.ln();
    }
    v
}

// ---------------------------------------------------------------------------------------------
// Segment–line
// ---------------------------------------------------------------------------------------------

/// Energy of a unit-density segment in the field of a unit-density infinite line:
/// `∫_{P₁P₂} −2 ln(|ρ(s)|/d₀) ds` (paper eq. **FIEQ** with `2kλ₁λ₂ = 2`; multiply by
/// `k·λ₁·λ₂`). Units: m. `d₀` (m) is the zero-potential distance of [`point_line`](super::point_line).
///
/// `= −2L·(⟨ln|ρ|⟩ − ln d₀)` with the mean of `ln|ρ|` along the segment evaluated stably:
/// both ends on one side: `ln ρ_big + log1p(r)/r − 1`, `r = (ρ_big − ρ_small)/ρ_small` (exact at
/// θ = 0); crossing or touching the line: `(g(ρ₂) − g(ρ₁))/(ρ₂ − ρ₁)`, `g(ρ) = ρ ln|ρ| − ρ`
/// (finite). A segment lying on the line: [`CONTACT_GAP`] from it. Zero length: `0`.
#[inline]
pub fn segment_line<T: Real>(p1: V2<T>, p2: V2<T>, line: &Line, d0: f64) -> T {
    let l = (p2 - p1).norm();
    if l.val() == 0.0 {
        return T::zero();
    }
    let r1 = line.signed_distance(p1);
    let r2 = line.signed_distance(p2);
    // a segment on the line: `CONTACT_GAP` from it
    let m = mean_ln_abs(r1, r2).unwrap_or_else(|| T::cst(CONTACT_GAP.ln()));
    (m - d0.ln()) * l * -2.0
}

/// Mean of `ln|ρ|` over a linear `ρ` from `r1` to `r2`; `None` if `r1 = r2 = 0`.
#[inline(always)]
pub(crate) fn mean_ln_abs<T: Real>(r1: T, r2: T) -> Option<T> {
    let (v1, v2) = (r1.val(), r2.val());
    if v1 * v2 > 0.0 {
        let (a1, a2) = (r1.abs(), r2.abs());
        let (big, small) = if a1.val() >= a2.val() { (a1, a2) } else { (a2, a1) };
        let r = (big - small) / small;
        Some(big.ln() + log1p_div(r) - 1.0)
    } else if v1 == 0.0 && v2 == 0.0 {
        None
    } else {
        let g = |x: T| {
            if x.val() == 0.0 {
                T::zero()
            } else {
                x * (x.abs().ln() - 1.0)
            }
        };
        Some((g(r2) - g(r1)) / (r2 - r1))
    }
}

// ---------------------------------------------------------------------------------------------
// Segment–ray
// ---------------------------------------------------------------------------------------------

/// Energy of a unit-density segment in the field of a unit-density ray (semi-infinite line from
/// `E₀` along `f`), with the regularisation of [`point_ray`](super::point_ray):
/// `∫_{P₁P₂} −ln((R − a)/d₀) ds`. Units: m. For two opposite rays from one origin the sum
/// equals [`segment_line`].
///
/// Closed form (limit of [`segment_segment`] with the far end → ∞, the divergent `L₁ ln 2M`
/// dropped): `[y₂V_r(P₂) − y₁V_r(P₁) + h'V(E₀)]/(ê₁ × f) + L₁ + L₁ ln d₀`, with `V_r` the
/// unregularised ray potential, `V(E₀)` the ego segment's potential at the ray origin, `y_k`,
/// `h'` signed distances from the other carrier line. Near-parallel pairs use the exact ε-form
/// or, near-collinear, the angle interpolation of [`segment_segment`]. [`CONTACT_GAP`] apart when the segment
/// overlaps the ray on a positive length; finite when crossing it.
#[inline]
pub fn segment_ray<T: Real>(p1: V2<T>, p2: V2<T>, ray: &Ray, d0: f64) -> T {
    let Some((e1, l1)) = ego_dir(p1, p2) else {
        return T::zero();
    };
    let f = ray.dir;
    let cr = crossc(e1, f);
    let dt = dotc(e1, f);
    let core = if cr.val().abs() >= EPS_FORM_TAN * dt.val().abs() {
        sr_general(p1, p2, e1, l1, ray.origin, f, cr)
    } else if dt.val() >= 0.0 {
        sr_near_parallel(p1, p2, e1, l1, ray.origin, f, cr, dt)
    } else {
        sr_near_parallel(p2, p1, -e1, l1, ray.origin, f, -cr, -dt)
    };
    core + l1 * d0.ln()
}

/// General closed form of `∫ −ln(R − a) ds` (d₀ = 1).
#[inline(always)]
fn sr_general<T: Real>(p1: V2<T>, p2: V2<T>, e1: V2<T>, l1: T, o: V2, f: V2, cr: T) -> T {
    let r1 = subc(p1, o);
    let r2 = subc(p2, o);
    let (d1, d2) = (r1.norm(), r2.norm());
    let (a1, a2) = (dotc(r1, f), dotc(r2, f));
    let (y1, y2) = (crossc(r1, f), crossc(r2, f));
    let vr1 = ray_pot(d1, a1, y1);
    let vr2 = ray_pot(d2, a2, y2);
    let hp = -r1.cross(e1);
    let ve = pot(d1, d2, -r1.dot(e1), hp, l1);
    (hv(y2, vr2) - hv(y1, vr1) + hv(hp, ve)) / cr + l1
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sr_near_parallel<T: Real>(p1: V2<T>, p2: V2<T>, e1: V2<T>, l1: T, o: V2, f: V2, cr: T, dt: T) -> T {
    let r1 = subc(p1, o);
    let r2 = subc(p2, o);
    let (d1, d2) = (r1.norm(), r2.norm());
    let (a1, a2) = (dotc(r1, f), dotc(r2, f));
    let (y1, y2) = (crossc(r1, f), crossc(r2, f));
    let se = -cr;
    let th = se / (dt + 1.0);
    let thv = th.val();
    let valid =
        y1.val() * y2.val() > 0.0 && eps_form_ok(d1.val(), a1.val(), y1.val(), thv) && eps_form_ok(d2.val(), a2.val(), y2.val(), thv);
    let separated = well_separated(d1.val(), y1.val()) && well_separated(d2.val(), y2.val());
    let noise = y1.val().abs() < 1e-12 * d1.val() || y2.val().abs() < 1e-12 * d2.val();
    let apart = -a1.val().max(a2.val()) >= 10.0 * INTERP_TAU * l1.val();
    match route(valid, separated, noise, cr.val(), dt.val(), apart) {
        Route::EpsForm => {
            let c2 = T::cst(2.0) / (dt + 1.0); // 1/cos²(ε/2)
            let vr1 = ray_pot(d1, a1, y1);
            let vr2 = ray_pot(d2, a2, y2);
            let ve = pot(d1, d2, -r1.dot(e1), -r1.cross(e1), l1);
            let kr = eps_corner(d2, a2, y2, th, c2) - eps_corner(d1, a1, y1, th, c2) + log1p_div(-(l1 * se) / y1) * l1 / y1;
            let m1 = (p1 + p2) * 0.5;
            let dm = subc(m1, o);
            let hbar = crossc(dm, f);
            let dd = dotc(dm, f);
            l1 * 0.5 * (vr1 + vr2) + dd * ve - hbar * (kr + th * ve) + l1
        }
        Route::General => sr_general(p1, p2, e1, l1, o, f, cr),
        Route::Interp => {
            let eps = (-cr).atan2(dt);
            let m = (p1 + p2) * 0.5;
            let half = l1 * 0.5;
            let general = |a: V2<T>, b: V2<T>, dir: V2| sr_general(a, b, V2::cst(dir), l1, o, f, crossc(V2::<T>::cst(dir), f));
            let parallel = |m: V2<T>, half: T| sr_parallel(m, half, o, f);
            match interp_angle(INTERP_TAU, eps, m, half, f, general, parallel) {
                Some(v) => v,
                None if cr.val() != 0.0 => sr_general(p1, p2, e1, l1, o, f, cr),
                None => sr_parallel(m, half, o, f),
            }
        }
        Route::Parallel => sr_parallel((p1 + p2) * 0.5, l1 * 0.5, o, f),
    }
}

/// Segment `[m − half·f, m + half·f]` parallel to the ray at distance `h ≥ 0`:
/// `∫ −ln(R − a) da = [a·asinh(a/h) − R]_{a₁}^{a₂} − (a₂−a₁) ln h`, evaluated as
/// `[|a| ln(|a| + R) − R]_{a₁}^{a₂} − c·ln h`, `c = |a₂| − |a₁| + a₂ − a₁` (exactly 0 when the
/// segment lies behind the origin), so that nearly collinear segments behind the ray are
/// accurate in value and gradient. On the ray itself (`h = 0`, `a₂ > 0`): [`CONTACT_GAP`] from it.
#[inline]
fn sr_parallel<T: Real>(m: V2<T>, half: T, o: V2, f: V2) -> T {
    let r = subc(m, o);
    let ac = dotc(r, f);
    let h = crossc(r, f).abs();
    let a1 = ac - half;
    let a2 = ac + half;
    let overlap = a2.val() > 0.0;
    // on the ray: `CONTACT_GAP` from it
    let h = if overlap && h.val() == 0.0 { T::cst(CONTACT_GAP) } else { h };
    let h2 = h * h;
    let g = |u: T| {
        let a = u.abs();
        let ru = (u * u + h2).sqrt();
        if a.val() == 0.0 {
            -ru
        } else {
            a * (a + ru).ln() - ru
        }
    };
    let mut v = g(a2) - g(a1);
    if overlap {
        let c = a2.abs() - a1.abs() + a2 - a1;
        v -= c * h.ln();
    }
    v
}
