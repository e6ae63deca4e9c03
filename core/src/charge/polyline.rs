//! Rectangle–polyline energy with shared vertex data; the shared pieces (the ego's sides, a
//! vertex and a segment against them) serve [`super::polygon_polygon`] too.

use super::segment::{ss_pair, PairData};
use super::util::{crossc, dotc, pot, pot_c, subc};
use crate::ad::Real;
use crate::geometry::V2;

/// Energy of a unit-density rectangle outline with each segment of a list of road segments, in
/// order: `each(j, E_j)` with `E_j = Σ_i segment_segment(ego[i], ego[i+1], a_j, b_j)`, the
/// four ego sides summed in order (multiply by `k·λ₁·λ₂`). Units: m.
///
/// Bitwise equal to those calls (the same operations on the same operands), but a vertex
/// shared by consecutive segments (`segs[j].1 == segs[j + 1].0`, a polyline) shares its four
/// distances to the ego corners and the four ego sides' potentials at it; and each ego corner's
/// potential of a segment is shared by the two sides that meet there: per segment of a chain
/// 4 square roots and 8 logarithms instead of 20 and 16. A zero-length segment gives 0.
pub fn polygon_segments<T: Real>(ego: &[V2<T>; 4], segs: &[(V2, V2)], mut each: impl FnMut(usize, T)) {
    let sides = Sides::of(ego);
    let mut start: Option<(V2, Vertex<T>)> = None;
    for (j, &(a, b)) in segs.iter().enumerate() {
        let va = match start.take() {
            Some((q, v)) if q == a => v,
            _ => Vertex::of(&sides, a),
        };
        let vb = Vertex::of(&sides, b);
        each(j, sides.segment_energy(&va, &vb, a, b));
        start = Some((b, vb));
    }
}

/// The ego sides: directions, lengths, and which are non-degenerate.
pub(super) struct Sides<'a, T> {
    corners: &'a [V2<T>; 4],
    e: [V2<T>; 4],
    l: [T; 4],
    pub(super) ok: [bool; 4],
}

/// One road vertex `Q` against the ego: corner vectors `r_i = P_i − Q`, their lengths, and for
/// each ego side `i` the signed distance `k_i = (Q − P_i)×ê_i` and the side's potential at `Q`.
#[derive(Clone, Copy)]
pub(super) struct Vertex<T> {
    r: [V2<T>; 4],
    d: [T; 4],
    k: [T; 4],
    v: [T; 4],
}

impl<'a, T: Real> Sides<'a, T> {
    pub(super) fn of(corners: &'a [V2<T>; 4]) -> Self {
        let zero = V2 {
            x: T::zero(),
            y: T::zero(),
        };
        let mut s = Sides {
            corners,
            e: [zero; 4],
            l: [T::zero(); 4],
            ok: [false; 4],
        };
        for i in 0..4 {
            let d = corners[(i + 1) % 4] - corners[i];
            let n2 = d.norm2();
            if n2.val() > 0.0 {
                let l = n2.sqrt();
                s.l[i] = l;
                s.e[i] = d.scale(T::one() / l);
                s.ok[i] = true;
            }
        }
        s
    }

    /// `Σ_i` over the four sides of the side's energy with the segment `a → b`.
    fn segment_energy(&self, va: &Vertex<T>, vb: &Vertex<T>, a: V2, b: V2) -> T {
        let mut es = T::zero();
        let Some(seg) = Segment::of(va, vb, a, b) else {
            return es;
        };
        for i in 0..4 {
            if !self.ok[i] {
                es += T::zero();
                continue;
            }
            es += ss_pair(&self.pair(i, va, vb, &seg));
        }
        es
    }

    /// The pair data of side `i` (non-degenerate) with the segment `seg` from `va` to `vb`.
    pub(super) fn pair(&self, i: usize, va: &Vertex<T>, vb: &Vertex<T>, seg: &Segment<T>) -> PairData<T> {
        let n = (i + 1) % 4;
        PairData {
            p1: self.corners[i],
            p2: self.corners[n],
            e1: self.e[i],
            l1: self.l[i],
            q1: seg.a,
            q2: seg.b,
            e2: seg.e,
            l2: seg.l,
            d: [va.d[i], vb.d[i], va.d[n], vb.d[n]],
            x: [seg.x[i], seg.x[n]],
            h: [seg.h[i], seg.h[n]],
            k: [va.k[i], vb.k[i]],
            vp: [seg.vp[i], seg.vp[n]],
            vq: [va.v[i], vb.v[i]],
            cr: crossc(self.e[i], seg.e),
            dt: dotc(self.e[i], seg.e),
        }
    }
}

/// A segment `a → b` against the ego's corners: its direction and length, and for each corner
/// `x = (P_i − a)·ê`, `h = (P_i − a)×ê` and the segment's potential at the corner.
pub(super) struct Segment<T> {
    a: V2,
    b: V2,
    e: V2,
    l: f64,
    x: [T; 4],
    h: [T; 4],
    vp: [T; 4],
}

impl<T: Real> Segment<T> {
    /// None for a zero-length segment.
    pub(super) fn of(va: &Vertex<T>, vb: &Vertex<T>, a: V2, b: V2) -> Option<Self> {
        let dq = b - a;
        let l = dq.norm();
        if l == 0.0 {
            return None;
        }
        let e = dq * (1.0 / l);
        let mut s = Segment {
            a,
            b,
            e,
            l,
            x: [T::zero(); 4],
            h: [T::zero(); 4],
            vp: [T::zero(); 4],
        };
        for i in 0..4 {
            s.x[i] = dotc(va.r[i], e);
            s.h[i] = crossc(va.r[i], e);
            s.vp[i] = pot_c(va.d[i], vb.d[i], s.x[i], s.h[i], l);
        }
        Some(s)
    }
}

impl<T: Real> Vertex<T> {
    pub(super) fn of(sides: &Sides<'_, T>, q: V2) -> Self {
        let zero = V2 {
            x: T::zero(),
            y: T::zero(),
        };
        let mut v = Vertex {
            r: [zero; 4],
            d: [T::zero(); 4],
            k: [T::zero(); 4],
            v: [T::zero(); 4],
        };
        for i in 0..4 {
            v.r[i] = subc(sides.corners[i], q);
            v.d[i] = v.r[i].norm();
        }
        for i in 0..4 {
            if sides.ok[i] {
                v.k[i] = -v.r[i].cross(sides.e[i]);
                v.v[i] = pot(v.d[i], v.d[(i + 1) % 4], -v.r[i].dot(sides.e[i]), v.k[i], sides.l[i]);
            }
        }
        v
    }
}
