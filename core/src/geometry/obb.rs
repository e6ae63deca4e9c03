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
    let mut lo = poly[0].dot(axis);
    let mut hi = lo;
    for p in &poly[1..] {
        let d = p.dot(axis);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    (lo, hi)
}

/// The overlaps of the projections of `a` and `b` on the edge normals of both (m), in order
/// (`a`'s edges, then `b`'s; edges shorter than 1e-12 m give no axis).
fn axis_overlaps<'p, T: Real>(a: &'p [V2<T>], b: &'p [V2<T>]) -> impl Iterator<Item = T> + 'p {
    [a, b].into_iter().flat_map(move |poly| {
        let n = poly.len();
        (0..n).filter_map(move |i| {
            let e = poly[(i + 1) % n] - poly[i];
            let len = e.norm();
            if len.val() <= 1e-12 {
                return None;
            }
            let axis = e.perp().scale(T::one() / len);
            let (alo, ahi) = project(a, axis);
            let (blo, bhi) = project(b, axis);
            Some(ahi.min(bhi) - alo.max(blo))
        })
    })
}

/// Penetration depth of two convex polygons by the separating-axis theorem: the smallest
/// overlap of their projections over the edge normals of both (m). Zero or negative when
/// they are separated (then it is minus the largest gap along those axes, a lower bound of the
/// distance). Differentiable almost everywhere, so usable as a penalty with [`crate::Dual3`].
pub fn penetration<T: Real>(a: &[V2<T>], b: &[V2<T>]) -> T {
    axis_overlaps(a, b).reduce(|best, ov| best.min(ov)).unwrap_or_else(T::zero)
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
