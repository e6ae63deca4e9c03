//! Rectangle–polyline energy with shared vertex data; the shared pieces (the ego's sides, a
//! vertex and a segment against them) serve [`super::polygon_polygon`] too.

use super::segment::{general, general_form, ss_near_parallel, PairData};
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
    // two vertex buffers, filled in place (a `Vertex<Dual3>` is 640 bytes: moving it costs
    // more than some of its arithmetic); `prev` is the end of the last segment
    let mut buf = [Vertex::zero(), Vertex::zero()];
    let mut prev: Option<(V2, usize)> = None;
    let mut seg = Segment::zero();
    for (j, &(a, b)) in segs.iter().enumerate() {
        let ia = match prev {
            Some((q, i)) if q == a => i,
            _ => {
                buf[0].set(&sides, a);
                0
            }
        };
        let ib = 1 - ia;
        buf[ib].set(&sides, b);
        each(j, sides.segment_energy(&buf[ia], &buf[ib], a, b, &mut seg));
        prev = Some((b, ib));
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
    /// `seg` is scratch.
    fn segment_energy(&self, va: &Vertex<T>, vb: &Vertex<T>, a: V2, b: V2, seg: &mut Segment<T>) -> T {
        let mut es = T::zero();
        if !seg.set(va, vb, a, b) {
            return es;
        }
        for i in 0..4 {
            if !self.ok[i] {
                es += T::zero();
                continue;
            }
            es += self.pair_energy(i, va, vb, seg);
        }
        es
    }

    /// The energy of side `i` (non-degenerate) with the segment `seg` from `va` to `vb`, as
    /// [`super::segment_segment`] computes it: the general form from the shared data in place,
    /// the pair data ([`Sides::pair`]) gathered only for a near-parallel pair (copying its 24
    /// numbers, 768 bytes for `Dual3`, for every pair cost 9 % of an MPC step).
    #[inline(always)]
    pub(super) fn pair_energy(&self, i: usize, va: &Vertex<T>, vb: &Vertex<T>, seg: &Segment<T>) -> T {
        let n = (i + 1) % 4;
        let (cr, dt) = (crossc(self.e[i], seg.e), dotc(self.e[i], seg.e));
        if general_form(cr, dt) {
            return general(
                [seg.h[i], seg.h[n]],
                [seg.vp[i], seg.vp[n]],
                [va.k[i], vb.k[i]],
                [va.v[i], vb.v[i]],
                cr,
            );
        }
        ss_near_parallel(&self.pair(i, va, vb, seg))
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
    #[inline(always)]
    pub(super) fn of(va: &Vertex<T>, vb: &Vertex<T>, a: V2, b: V2) -> Option<Self> {
        let mut s = Segment::zero();
        s.set(va, vb, a, b).then_some(s)
    }

    pub(super) fn zero() -> Self {
        let o = V2 { x: 0.0, y: 0.0 };
        Segment {
            a: o,
            b: o,
            e: o,
            l: 0.0,
            x: [T::zero(); 4],
            h: [T::zero(); 4],
            vp: [T::zero(); 4],
        }
    }

    /// Fill in place for the segment `a → b` (`va`, `vb` its vertices); false (and `self`
    /// unusable) for a zero-length segment.
    #[inline(always)]
    pub(super) fn set(&mut self, va: &Vertex<T>, vb: &Vertex<T>, a: V2, b: V2) -> bool {
        let dq = b - a;
        let l = dq.norm();
        if l == 0.0 {
            return false;
        }
        let e = dq * (1.0 / l);
        (self.a, self.b, self.e, self.l) = (a, b, e, l);
        for i in 0..4 {
            self.x[i] = dotc(va.r[i], e);
            self.h[i] = crossc(va.r[i], e);
            self.vp[i] = pot_c(va.d[i], vb.d[i], self.x[i], self.h[i], l);
        }
        true
    }
}

impl<T: Real> Vertex<T> {
    #[inline(always)]
    pub(super) fn of(sides: &Sides<'_, T>, q: V2) -> Self {
        let mut v = Vertex::zero();
        v.set(sides, q);
        v
    }

    pub(super) fn zero() -> Self {
        let zero = V2 {
            x: T::zero(),
            y: T::zero(),
        };
        Vertex {
            r: [zero; 4],
            d: [T::zero(); 4],
            k: [T::zero(); 4],
            v: [T::zero(); 4],
        }
    }

    /// Fill in place for the road vertex `q`.
    #[inline(always)]
    pub(super) fn set(&mut self, sides: &Sides<'_, T>, q: V2) {
        for i in 0..4 {
            self.r[i] = subc(sides.corners[i], q);
            self.d[i] = self.r[i].norm();
        }
        for i in 0..4 {
            if sides.ok[i] {
                self.k[i] = -self.r[i].cross(sides.e[i]);
                self.v[i] = pot(self.d[i], self.d[(i + 1) % 4], -self.r[i].dot(sides.e[i]), self.k[i], sides.l[i]);
            } else {
                (self.k[i], self.v[i]) = (T::zero(), T::zero());
            }
        }
    }
}
