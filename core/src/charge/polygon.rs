//! Rectangle–rectangle energy with shared corner data.

use super::segment::{ss_pair, PairData};
use super::util::{crossc, dotc, pot, pot_c, subc};
use crate::ad::Real;
use crate::geometry::V2;

/// Mutual energy of two unit-density rectangle outlines: the sum of eq. **FFEQ** over the
/// 4×4 side pairs (multiply by `k·λ₁·λ₂`). Units: m. Corners in order, either winding; a
/// degenerate (zero-length) side contributes 0.
///
/// Equal (to rounding) to the 16 [`segment_segment`](super::segment_segment) calls, but the 16
/// corner-to-corner distances, the 4 + 4 side directions and the 32 corner-to-side potentials
/// are computed once and shared between the pairs (each potential is used by two pairs): 20
/// square roots and 32 logarithms instead of 96 and 64.
pub fn polygon_polygon<T: Real>(ego: &[V2<T>; 4], other: &[V2; 4]) -> T {
    // Side directions and lengths.
    let mut e1 = [V2::<T>::default_zero(); 4];
    let mut l1 = [T::zero(); 4];
    let mut ok1 = [false; 4];
    let mut e2 = [V2 { x: 0.0, y: 0.0 }; 4];
    let mut l2 = [0.0; 4];
    for i in 0..4 {
        let d = ego[(i + 1) % 4] - ego[i];
        let n2 = d.norm2();
        if n2.val() > 0.0 {
            let l = n2.sqrt();
            l1[i] = l;
            e1[i] = d.scale(T::one() / l);
            ok1[i] = true;
        }
        let d = other[(i + 1) % 4] - other[i];
        let l = d.norm();
        if l > 0.0 {
            l2[i] = l;
            e2[i] = d * (1.0 / l);
        }
    }
    // Corner vectors and distances r[i][j] = P_i − Q_j.
    let mut r = [[V2::<T>::default_zero(); 4]; 4];
    let mut d = [[T::zero(); 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            r[i][j] = subc(ego[i], other[j]);
            d[i][j] = r[i][j].norm();
        }
    }
    // Ego corner i in the field of other side j: u, h, V.
    let mut xp = [[T::zero(); 4]; 4];
    let mut hp = [[T::zero(); 4]; 4];
    let mut vp = [[T::zero(); 4]; 4];
    // Other corner j in the field of ego side i: k, V.
    let mut kq = [[T::zero(); 4]; 4];
    let mut vq = [[T::zero(); 4]; 4];
    for j in 0..4 {
        if l2[j] == 0.0 {
            continue;
        }
        let jn = (j + 1) % 4;
        for i in 0..4 {
            let x = dotc(r[i][j], e2[j]);
            let h = crossc(r[i][j], e2[j]);
            xp[i][j] = x;
            hp[i][j] = h;
            vp[i][j] = pot_c(d[i][j], d[i][jn], x, h, l2[j]);
        }
    }
    for i in 0..4 {
        if !ok1[i] {
            continue;
        }
        let inx = (i + 1) % 4;
        for j in 0..4 {
            let g = -r[i][j].dot(e1[i]);
            let k = -r[i][j].cross(e1[i]);
            kq[j][i] = k;
            vq[j][i] = pot(d[i][j], d[inx][j], g, k, l1[i]);
        }
    }
    let mut acc = T::zero();
    for i in 0..4 {
        if !ok1[i] {
            continue;
        }
        let inx = (i + 1) % 4;
        for j in 0..4 {
            if l2[j] == 0.0 {
                continue;
            }
            let jn = (j + 1) % 4;
            let pd = PairData {
                p1: ego[i],
                p2: ego[inx],
                e1: e1[i],
                l1: l1[i],
                q1: other[j],
                q2: other[jn],
                e2: e2[j],
                l2: l2[j],
                d: [d[i][j], d[i][jn], d[inx][j], d[inx][jn]],
                x: [xp[i][j], xp[inx][j]],
                h: [hp[i][j], hp[inx][j]],
                k: [kq[j][i], kq[jn][i]],
                vp: [vp[i][j], vp[inx][j]],
                vq: [vq[j][i], vq[jn][i]],
                cr: crossc(e1[i], e2[j]),
                dt: dotc(e1[i], e2[j]),
            };
            acc += ss_pair(&pd);
        }
    }
    acc
}

/// `V2` of zeros for any `T` (array initialisation).
trait ZeroV2 {
    fn default_zero() -> Self;
}
impl<T: Real> ZeroV2 for V2<T> {
    #[inline(always)]
    fn default_zero() -> Self {
        V2 {
            x: T::zero(),
            y: T::zero(),
        }
    }
}
