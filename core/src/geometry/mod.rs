//! Plane geometry: vectors, segments, lines and rays, oriented boxes, separating-axis tests,
//! and the queries of the closed loop (one per file): polygon distance, contact region.

pub mod contact;
pub mod distance;
pub mod obb;
pub mod vec2;

pub use contact::Contact;
pub use distance::polygon_distance;
pub use obb::{Obb, Pose};
pub use vec2::{v2, V2};

/// The speed of a body of velocity `v` relative to one of velocity `other` (same units).
pub fn relative_speed(v: [f64; 2], other: [f64; 2]) -> f64 {
    (v[0] - other[0]).hypot(v[1] - other[1])
}

/// An infinite straight line through `origin` along the unit vector `dir` (a highway edge).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Line {
    pub origin: V2,
    /// Unit direction.
    pub dir: V2,
}

/// A semi-infinite line (ray) starting at `origin` along the unit vector `dir` (an intersection
/// curb).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ray {
    pub origin: V2,
    /// Unit direction.
    pub dir: V2,
}

impl Line {
    /// A line through `a` and `b` (`a != b`).
    pub fn through(a: V2, b: V2) -> Self {
        let d = b - a;
        let n = d.norm();
        Line {
            origin: a,
            dir: d * (1.0 / n),
        }
    }
    /// Signed distance of `p`: positive on the left of `dir`.
    #[inline]
    pub fn signed_distance<T: crate::ad::Real>(&self, p: V2<T>) -> T {
        V2::<T>::cst(self.dir).cross(p - V2::cst(self.origin))
    }
}

impl Ray {
    pub fn new(origin: V2, dir: V2) -> Self {
        let n = dir.norm();
        Ray {
            origin,
            dir: dir * (1.0 / n),
        }
    }
    /// Signed distance of `p` from the carrier line: positive on the left of `dir`.
    #[inline]
    pub fn signed_distance<T: crate::ad::Real>(&self, p: V2<T>) -> T {
        V2::<T>::cst(self.dir).cross(p - V2::cst(self.origin))
    }
}
