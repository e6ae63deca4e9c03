//! Oriented rectangles (vehicle footprints), the separating-axis test, penetration depth and
//! convex clipping.

use super::vec2::{v2, V2};
use crate::ad::Real;
use serde::{Deserialize, Serialize};

/// A planar pose: centre position (m) and heading ψ (rad, counter-clockwise from +X).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose<T = f64> {
    pub x: T,
    pub y: T,
    pub psi: T,
}

impl<T: Real> Pose<T> {
    pub fn new(x: T, y: T, psi: T) -> Self {
        Pose { x, y, psi }
    }
    /// World coordinates of a point given in the body frame (x forward, y left).
    #[inline]
    pub fn to_world(&self, local: V2<f64>) -> V2<T> {
        let (s, c) = (self.psi.sin(), self.psi.cos());
        self.to_world_sc(local, s, c)
    }
    #[inline(always)]
    pub fn to_world_sc(&self, local: V2<f64>, s: T, c: T) -> V2<T> {
        v2(self.x + c * local.x - s * local.y, self.y + s * local.x + c * local.y)
    }
    pub fn val(&self) -> Pose<f64> {
        Pose {
            x: self.x.val(),
            y: self.y.val(),
            psi: self.psi.val(),
        }
    }
}

/// An oriented rectangle: a vehicle footprint of `length` × `width` centred on its pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb<T = f64> {
    pub pose: Pose<T>,
    pub length: f64,
    pub width: f64,
}

impl<T: Real> Obb<T> {
    pub fn new(pose: Pose<T>, length: f64, width: f64) -> Self {
        Obb { pose, length, width }
    }
    /// Corners counter-clockwise: front-right, front-left, rear-left, rear-right.
    #[inline]
    pub fn corners(&self) -> [V2<T>; 4] {
        let (hl, hw) = (0.5 * self.length, 0.5 * self.width);
        let (s, c) = (self.pose.psi.sin(), self.pose.psi.cos());
        [
            self.pose.to_world_sc(v2(hl, -hw), s, c),
            self.pose.to_world_sc(v2(hl, hw), s, c),
            self.pose.to_world_sc(v2(-hl, hw), s, c),
            self.pose.to_world_sc(v2(-hl, -hw), s, c),
        ]
    }
}

/// Projection interval of a polygon on an axis.
#[inline]
pub(crate) fn project<T: Real>(poly: &[V2<T>], axis: V2<T>) -> (T, T) {
    project_points(poly.iter().copied(), axis)
}

/// Projection interval of points (at least one) on an axis.
#[inline]
fn project_points<T: Real>(mut points: impl Iterator<Item = V2<T>>, axis: V2<T>) -> (T, T) {
    let mut lo = points.next().expect("a point").dot(axis);
    let mut hi = lo;
    for p in points {
        let d = p.dot(axis);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    (lo, hi)
}

/// The unit normal of the edge vector `e` (None for an edge shorter than 1e-12 m).
#[inline]
fn unit_normal<T: Real>(e: V2<T>) -> Option<V2<T>> {
    let len = e.norm();
    if len.val() <= 1e-12 {
        return None;
    }
    Some(e.perp().scale(T::one() / len))
}

/// The unit normal of edge `i` of `poly` (None for an edge shorter than 1e-12 m).
#[inline]
fn edge_normal<T: Real>(poly: &[V2<T>], i: usize) -> Option<V2<T>> {
    unit_normal(poly[(i + 1) % poly.len()] - poly[i])
}

/// The overlap of two projection intervals (m; negative: the gap between them).
#[inline]
fn overlap<T: Real>((alo, ahi): (T, T), (blo, bhi): (T, T)) -> T {
    ahi.min(bhi) - alo.max(blo)
}

/// The overlap of the projections of `a` and `b` on `axis` (m).
#[inline]
fn overlap_on<T: Real>(a: &[V2<T>], b: &[V2<T>], axis: V2<T>) -> T {
    overlap(project(a, axis), project(b, axis))
}

/// The axes of the separating-axis test of polygons of `na` and `nb` vertices: the edge
/// normals of the first, then of the second, as (polygon, edge).
fn axes(na: usize, nb: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..na).map(|i| (0, i)).chain((0..nb).map(|i| (1, i)))
}

/// The overlaps of the projections of `a` and `b` on the edge normals of both (m), in order
/// (`a`'s edges, then `b`'s; edges shorter than 1e-12 m give no axis).
fn axis_overlaps<'p>(a: &'p [V2], b: &'p [V2]) -> impl Iterator<Item = f64> + 'p {
    axes(a.len(), b.len()).filter_map(move |(k, i)| edge_normal([a, b][k], i).map(|axis| overlap_on(a, b, axis)))
}

/// The separating-axis test of two convex polygons, by value: the smallest overlap of their
/// projections over the edge normals of both (m; zero or negative when they are separated,
/// then minus the largest gap along those axes, a lower bound of the distance) and the first
/// axis that has it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sat {
    pub depth: f64,
    /// (polygon: 0 for `a`, 1 for `b`; edge)
    axis: (usize, usize),
}

impl Sat {
    /// The test of `a` and `b` (None when neither has an edge of 1e-12 m). The values are
    /// those of the polygons' `f64` parts, with the same operations as [`Sat::depth_of`].
    pub fn of<A: Real, B: Real>(a: &[V2<A>], b: &[V2<B>]) -> Option<Sat> {
        let mut best: Option<Sat> = None;
        for (k, i) in axes(a.len(), b.len()) {
            let e = if k == 0 { edge_val(a, i) } else { edge_val(b, i) };
            let Some(axis) = unit_normal(e) else {
                continue;
            };
            let ov = overlap(project_val(a, axis), project_val(b, axis));
            if best.is_none_or(|b| ov < b.depth) {
                best = Some(Sat { depth: ov, axis: (k, i) });
            }
        }
        best
    }

    /// The depth with its derivatives (`T`): the overlap on the test's axis, which is the
    /// smallest.
    pub fn depth_of<T: Real>(&self, a: &[V2<T>], b: &[V2<T>]) -> T {
        let (k, i) = self.axis;
        edge_normal([a, b][k], i).map_or_else(T::zero, |axis| overlap_on(a, b, axis))
    }
}

/// Edge `i` of `poly` by value.
#[inline]
fn edge_val<T: Real>(poly: &[V2<T>], i: usize) -> V2 {
    poly[(i + 1) % poly.len()].val() - poly[i].val()
}

/// [`project`] of the `f64` parts of `poly`.
#[inline]
fn project_val<T: Real>(poly: &[V2<T>], axis: V2) -> (f64, f64) {
    project_points(poly.iter().map(|p| p.val()), axis)
}

/// Penetration depth of two convex polygons by the separating-axis theorem: the smallest
/// overlap of their projections over the edge normals of both (m). Zero or negative when
/// they are separated (then it is minus the largest gap along those axes, a lower bound of the
/// distance). Differentiable almost everywhere, so usable as a penalty with [`crate::Dual3`];
/// the axis is found by value ([`Sat`]), the derivatives are taken on it alone.
pub fn penetration<T: Real>(a: &[V2<T>], b: &[V2<T>]) -> T {
    Sat::of(a, b).map_or_else(T::zero, |s| s.depth_of(a, b))
}

/// Whether two convex polygons overlap (share interior points): separating-axis test.
/// The same axes and sums as [`penetration`] (so `overlaps(a, b) == (penetration(a, b) > 0)`
/// exactly), stopping at the first separating axis.
pub fn overlaps(a: &[V2], b: &[V2]) -> bool {
    let mut any_axis = false;
    for ov in axis_overlaps(a, b) {
        if ov <= 0.0 {
            return false;
        }
        any_axis = true;
    }
    any_axis
}

/// Intersection of two convex polygons (Sutherland–Hodgman; both counter-clockwise).
/// Empty when they do not overlap.
pub fn clip_convex(subject: &[V2], clip: &[V2]) -> Vec<V2> {
    let mut out: Vec<V2> = subject.to_vec();
    let n = clip.len();
    for i in 0..n {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % n]);
        let e = b - a;
        let inside = |p: V2| e.cross(p - a) >= 0.0;
        let input = std::mem::take(&mut out);
        let m = input.len();
        for j in 0..m {
            let cur = input[j];
            let prev = input[(j + m - 1) % m];
            let (ci, pi) = (inside(cur), inside(prev));
            if ci != pi {
                // intersection of prev→cur with the clip edge line
                let d = cur - prev;
                let den = e.cross(d);
                if den.abs() > 1e-300 {
                    let t = e.cross(a - prev) / den;
                    out.push(prev + d * t);
                }
            }
            if ci {
                out.push(cur);
            }
        }
    }
    out
}

/// Area of a simple polygon (positive when counter-clockwise).
pub fn area(poly: &[V2]) -> f64 {
    let n = poly.len();
    let mut s = 0.0;
    for i in 0..n {
        s += poly[i].cross(poly[(i + 1) % n]);
    }
    0.5 * s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Dual3;

    fn rect(x: f64, y: f64, psi: f64) -> [V2; 4] {
        Obb::new(Pose::new(x, y, psi), 4.5, 1.8).corners()
    }

    #[test]
    fn corners_are_counter_clockwise_with_the_right_area() {
        let c = rect(3.0, -1.0, 0.7);
        assert!((area(&c) - 4.5 * 1.8).abs() < 1e-12);
    }

    #[test]
    fn sat_separated_touching_and_overlapping() {
        let a = rect(0.0, 0.0, 0.0);
        assert!(!overlaps(&a, &rect(0.0, 1.9, 0.0)));
        assert!(!overlaps(&a, &rect(4.5, 0.0, 0.0)), "touching is not overlap");
        assert!(overlaps(&a, &rect(4.4, 0.0, 0.0)));
        assert!(overlaps(&a, &rect(0.0, 0.0, 1.3)));
        // corner-to-corner at 45°: separated by a diagonal axis only of... the boxes' own normals
        assert!(!overlaps(&a, &rect(5.0, 3.0, 0.785)));
        let p = penetration(&a, &rect(4.0, 0.0, 0.0));
        assert!((p - 0.5).abs() < 1e-12);
    }

    #[test]
    fn clipping_gives_the_overlap_region() {
        let a = rect(0.0, 0.0, 0.0);
        let b = rect(4.0, 0.9, 0.0);
        let c = clip_convex(&a, &b);
        assert!((area(&c) - 0.5 * 0.9).abs() < 1e-12, "{c:?}");
        assert!(clip_convex(&a, &rect(10.0, 0.0, 0.0)).is_empty());
    }

    #[test]
    fn the_axis_found_by_value_gives_the_depth_of_the_smallest_dual_overlap_bitwise() {
        // the reference: the dual overlap on every axis, the first smallest kept
        fn all_axes(a: &[V2<Dual3>], b: &[V2<Dual3>]) -> Dual3 {
            let mut best: Option<Dual3> = None;
            for (k, i) in axes(a.len(), b.len()) {
                if let Some(axis) = edge_normal([a, b][k], i) {
                    let ov = overlap_on(a, b, axis);
                    best = Some(best.map_or(ov, |b| b.min(ov)));
                }
            }
            best.unwrap_or_else(Dual3::zero)
        }
        let mut rng = crate::rng::Rng::new(7);
        let (mut hits, mut clear) = (0, 0);
        for _ in 0..2000 {
            let pose = Pose::new(
                Dual3::var(rng.range(-6.0, 6.0), 0),
                Dual3::var(rng.range(-3.0, 3.0), 1),
                Dual3::var(rng.range(-3.2, 3.2), 2),
            );
            let a = Obb::new(pose, 4.5, 1.8).corners();
            let b = rect(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-3.2, 3.2)).map(V2::<Dual3>::cst);
            let (got, want) = (penetration(&a, &b), all_axes(&a, &b));
            assert_eq!(got.v.to_bits(), want.v.to_bits());
            assert!(
                got.g.iter().zip(want.g).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{got:?} vs {want:?}"
            );
            let sat = Sat::of(&a, &b).expect("axes");
            assert_eq!(sat.depth.to_bits(), want.v.to_bits());
            assert_eq!(overlaps(&a.map(|p| p.val()), &b.map(|p| p.val())), sat.depth > 0.0);
            if sat.depth > 0.0 {
                hits += 1
            } else {
                clear += 1
            }
        }
        assert!(hits > 200 && clear > 200, "{hits} overlapping, {clear} clear");
    }

    #[test]
    fn penetration_gradient_matches_finite_differences() {
        let b = rect(3.9, 0.6, 0.2);
        let f = |x: f64, y: f64, p: f64| penetration(&Obb::new(Pose::new(x, y, p), 4.5, 1.8).corners(), &b);
        let pose = Pose::new(Dual3::var(0.1, 0), Dual3::var(-0.2, 1), Dual3::var(0.05, 2));
        let bd = b.map(V2::<Dual3>::cst);
        let d = penetration(&Obb::new(pose, 4.5, 1.8).corners(), &bd);
        let h = 1e-7;
        let fd = [
            (f(0.1 + h, -0.2, 0.05) - f(0.1 - h, -0.2, 0.05)) / (2.0 * h),
            (f(0.1, -0.2 + h, 0.05) - f(0.1, -0.2 - h, 0.05)) / (2.0 * h),
            (f(0.1, -0.2, 0.05 + h) - f(0.1, -0.2, 0.05 - h)) / (2.0 * h),
        ];
        for i in 0..3 {
            assert!((d.g[i] - fd[i]).abs() < 1e-6, "{i}: {:?} vs {fd:?}", d.g);
        }
    }
}
