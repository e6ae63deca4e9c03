//! Small shared kernels: mixed `T`/`f64` vector products, the stable point–segment potential
//! from precomputed corner data, `ln(1+w)/w`, and the near-parallel corner term.

use crate::ad::Real;
use crate::geometry::V2;

/// `p − q` with `q` constant.
#[inline(always)]
pub(crate) fn subc<T: Real>(p: V2<T>, q: V2) -> V2<T> {
    V2 {
        x: p.x - q.x,
        y: p.y - q.y,
    }
}

/// `a · b` with `b` constant.
#[inline(always)]
pub(crate) fn dotc<T: Real>(a: V2<T>, b: V2) -> T {
    a.x * b.x + a.y * b.y
}

/// `a × b = a.x·b.y − a.y·b.x` with `b` constant.
#[inline(always)]
pub(crate) fn crossc<T: Real>(a: V2<T>, b: V2) -> T {
    a.x * b.y - a.y * b.x
}

/// The closest two charges are taken to be (m): exactly touching charges (a point on a
/// segment, collinear overlapping segments, a segment on a line) count as this far apart, so
/// that every energy is finite. The singularity is logarithmic: at this gap the potentials are
/// about 41 (ln of 10⁹·2L), far above any configuration without contact, and the collision
/// penalty, not the energy, drives the plan out of contact.
pub const CONTACT_GAP: f64 = 1e-9;

/// `R − x ≥ 0` for `R = |(x, y)|`, without cancellation: directly while `x ≤ R/2` (relative
/// error ≤ 4 ulp), as `y²/(R + x)` beyond.
#[inline(always)]
pub(crate) fn r_minus_x<T: Real>(r: T, x: T, y: T) -> T {
    if x.val() <= 0.5 * r.val() {
        r - x
    } else {
        y * y / (r + x)
    }
}

/// Point–segment potential `∫ dl/|p − q| = ln((S+L)/(S−L))`, `S = R_a + R_b`, from the
/// distances `ra = |p − A|`, `rb = |p − B|`, the along-segment coordinate `u = (p − A)·ê`, the
/// signed perpendicular distance `h = (p − A) × ê` and the length `l`.
///
/// `S − L = (R_a − u) + (R_b − (L − u))` is evaluated term by term without cancellation
/// (`R − u = h²/(R + u)` when `u > 0`), so the potential stays accurate to rounding however
/// close `p` is to the segment. A point on the closed segment (`S = L`) counts as [`CONTACT_GAP`]
/// away.
#[inline(always)]
pub(crate) fn pot<T: Real>(ra: T, rb: T, u: T, h: T, l: T) -> T {
    let s = ra + rb;
    let direct = s - l;
    // S − L directly when that loses at most a factor 2 (S ≥ 2L), else term by term.
    let den = if direct.val() >= l.val() {
        direct
    } else {
        let a = r_minus_x(ra, u, h);
        let b = r_minus_x(rb, l - u, h);
        a + b
    };
    // on the segment: `CONTACT_GAP` away from it (S − L ≈ h²/R for a small distance h)
    let den = if den.val() <= 0.0 { T::cst(CONTACT_GAP * CONTACT_GAP) } else { den };
    // ln((S+L)/(S−L)) = ln(1 + 2L/(S−L)); log1p where the argument is small (far away,
    // V ≈ L/R), the plain logarithm of the ratio elsewhere (cheaper).
    let q = l * 2.0 / den;
    if q.val() < 1.0 {
        q.ln_1p()
    } else {
        (q + 1.0).ln()
    }
}

/// [`pot`] with a constant length (the other segment's): saves the dual arithmetic on `l`.
#[inline(always)]
pub(crate) fn pot_c<T: Real>(ra: T, rb: T, u: T, h: T, l: f64) -> T {
    let s = ra + rb;
    let direct = s - l;
    let den = if direct.val() >= l {
        direct
    } else {
        let a = r_minus_x(ra, u, h);
        let b = r_minus_x(rb, -(u - l), h);
        a + b
    };
    let den = if den.val() <= 0.0 { T::cst(CONTACT_GAP * CONTACT_GAP) } else { den };
    let q = T::cst(2.0 * l) / den;
    if q.val() < 1.0 {
        q.ln_1p()
    } else {
        (q + 1.0).ln()
    }
}

/// `h · V` with the limit `0 · ∞ = 0` (an end point touching the other segment: the energy of
/// non-parallel segments stays finite there).
#[inline(always)]
pub(crate) fn hv<T: Real>(h: T, v: T) -> T {
    if h.val() == 0.0 {
        T::zero()
    } else {
        h * v
    }
}

/// `ln(1 + w)/w`, smooth through `w = 0` (value 1) with an accurate derivative: a Taylor
/// polynomial for `|w| < 1e-3` (truncation < 2e-19), the direct quotient elsewhere.
#[inline(always)]
pub(crate) fn log1p_div<T: Real>(w: T) -> T {
    if w.val().abs() < 1e-3 {
        // 1 − w/2 + w²/3 − w³/4 + w⁴/5 − w⁵/6
        let p = (((((w * (-1.0 / 6.0)) + 0.2) * w - 0.25) * w + 1.0 / 3.0) * w - 0.5) * w;
        p + 1.0
    } else {
        w.ln_1p() / w
    }
}

/// Near-parallel corner term. For a corner pair with `r = P − Q`, `x = r·ê`, `y = r×ê` (`ê` the
/// unit direction that the other segment is measured against), `R = |r|`, and the relative
/// angle `ε` of the first segment's direction `ê₁ = rot(ε)·ê`, returns
///
/// `A = [asinh(x/|y|) − asinh(x_ε/|y_ε|)] / sin ε`, `(x_ε, y_ε) = rot(ε)(x, y)`,
///
/// evaluated without cancellation as `s·log1p_div(w)·R/(cos²(ε/2)·den)`,
/// `w = 2R t/den`, `den = |y| − (R − x)t`, `t = s·tan(ε/2)`, `s = sign y`.
/// `th = tan(ε/2)`, `inv_c2 = 1/cos²(ε/2)`. Valid while the rotation does not carry `r` across the
/// line (checked by the caller with [`eps_form_ok`]).
#[inline(always)]
pub(crate) fn eps_corner<T: Real>(r: T, x: T, y: T, th: T, inv_c2: T) -> T {
    let pos = y.val() > 0.0;
    let ay = if pos { y } else { -y };
    let t = if pos { th } else { -th };
    let inv_den = T::one() / (ay - r_minus_x(r, x, y) * t);
    let rd = r * inv_den;
    let a = log1p_div(rd * t * 2.0) * rd * inv_c2;
    if pos {
        a
    } else {
        -a
    }
}

/// Margin test for [`eps_corner`]: `(R + |x|)·|tan(ε/2)| ≤ |y|/2`, i.e. rotating `r` by ±ε
/// keeps it well on its side of the line (both `ln(1+w)` arguments bounded away from 0).
#[inline(always)]
pub(crate) fn eps_form_ok(r: f64, x: f64, y: f64, th: f64) -> bool {
    y != 0.0 && (r + x.abs()) * th.abs() <= 0.5 * y.abs()
}

/// `|y| ≥ 1e-5·R`: the corner is far enough from the other carrier line that the rounding
/// error of `y` (≈ 1e-16·R) costs the ε-form less than ~1e-11.
#[inline(always)]
pub(crate) fn well_separated(r: f64, y: f64) -> bool {
    y.abs() >= 1e-5 * r
}
