//! Potentials of a unit point charge in the field of unit-density line charges (kernel 1/R).

use super::util::{crossc, dotc, pot_c, r_minus_x, subc, CONTACT_GAP};
use crate::ad::Real;
use crate::geometry::{Line, Ray, V2};

/// Potential at `p` of the segment `AB` with unit line density: `∫_AB dl/|p − q|`
/// (paper eq. **FLEQ** with `kλ₁ = 1`; multiply by `k·λ₁`, or by `k·λ₁·Q` for eq. **QFEQ**).
///
/// Evaluated as `ln((R_a+R_b+L)/(R_a+R_b−L)) = 2·atanh(L/(R_a+R_b))` with `R_a+R_b−L` formed
/// without cancellation, so it is accurate to rounding up to the segment. Dimensionless
/// (m/m). On the closed segment (contact): [`CONTACT_GAP`](super::CONTACT_GAP) away; `0` for a
/// zero-length segment.
#[inline]
pub fn point_segment<T: Real>(p: V2<T>, a: V2, b: V2) -> T {
    let d = b - a;
    let l = d.norm();
    if l == 0.0 {
        return T::zero();
    }
    let e = d * (1.0 / l);
    let ra_v = subc(p, a);
    let rb_v = subc(p, b);
    let u = dotc(ra_v, e);
    let h = crossc(ra_v, e);
    pot_c(ra_v.norm(), rb_v.norm(), u, h, l)
}

/// Potential at `p` of an infinite unit-density line: `−2·ln(|ρ|/d₀)`, `ρ` the distance of `p`
/// from the line, `d₀` (m) the zero-potential distance (paper eq. **IFLEQ**
/// `V = 2kλ₁ ln(d₀/d)` with `kλ₁ = 1`; eq. **QIEQ** is `Q` times this). On the line: [`CONTACT_GAP`](super::CONTACT_GAP) away.
#[inline]
pub fn point_line<T: Real>(p: V2<T>, line: &Line, d0: f64) -> T {
    let rho = line.signed_distance(p).abs();
    let rho = if rho.val() == 0.0 { T::cst(CONTACT_GAP) } else { rho };
    (rho / d0).ln() * -2.0
}

/// Potential at `p` of a semi-infinite unit-density line (a ray from `E₀` along the unit `f`),
/// regularised like [`point_line`]: `−ln((R − a)/d₀)` with `R = |p − E₀|`, `a = (p − E₀)·f`.
///
/// It is the finite part of the potential of the segment `[E₀, E₀ + M f]` as `M → ∞`
/// (`ln(2M/d₀)` dropped); with this convention two opposite rays from one origin add up to the
/// infinite line: `−ln((R−a)/d₀) − ln((R+a)/d₀) = −2 ln(ρ/d₀)`. `R − a` is formed as
/// `ρ²/(R + a)` when `a > 0`. On the ray (including its origin): [`CONTACT_GAP`](super::CONTACT_GAP) away.
#[inline]
pub fn point_ray<T: Real>(p: V2<T>, ray: &Ray, d0: f64) -> T {
    let r = subc(p, ray.origin);
    let a = dotc(r, ray.dir);
    let y = crossc(r, ray.dir);
    let rma = r_minus_x(r.norm(), a, y);
    let rma = if rma.val() <= 0.0 { T::cst(CONTACT_GAP) } else { rma };
    -(rma / d0).ln()
}

/// Unregularised ray potential `−ln(R − a)` (`d₀ = 1`) from precomputed `R`, `a`, `y`.
#[inline(always)]
pub(crate) fn ray_pot<T: Real>(r: T, a: T, y: T) -> T {
    let rma = r_minus_x(r, a, y);
    let rma = if rma.val() <= 0.0 { T::cst(CONTACT_GAP) } else { rma };
    -rma.ln()
}
