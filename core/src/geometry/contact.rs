//! The contact region of two overlapping convex polygons, and whether it touches a zone (the
//! driver zone of a car).

use super::obb::{area, clip_convex, overlaps};
use super::V2;

/// The overlap of two convex polygons: the region and its centroid (world frame).
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    pub region: Vec<V2>,
    pub centroid: [f64; 2],
}

impl Contact {
    /// The contact of `a` and `b`, None when they do not overlap.
    pub fn between(a: &[V2], b: &[V2]) -> Option<Contact> {
        (!circles_apart(a, b) && overlaps(a, b)).then(|| Contact::of_region(clip_convex(a, b)))
    }

    /// A contact whose region is already known (e.g. the off-road part of a footprint).
    pub fn of_region(region: Vec<V2>) -> Contact {
        let centroid = centroid(&region);
        Contact { region, centroid }
    }

    /// Whether the region touches the convex `zone`: a common area, or (for a sliver of zero
    /// clipped area) an overlap by the separating-axis test.
    pub fn touches(&self, zone: &[V2]) -> bool {
        let r = &self.region;
        !r.is_empty() && (area(&clip_convex(r, zone)).abs() > 0.0 || (r.len() >= 3 && overlaps(r, zone)))
    }
}

/// Whether the circles around the vertex centroids of `a` and `b` through their farthest
/// vertices are apart: then the polygons are too (a cheap test before the separating axes).
fn circles_apart(a: &[V2], b: &[V2]) -> bool {
    let circle = |p: &[V2]| {
        let [x, y] = centroid(p);
        let r2 = p.iter().map(|v| (v.x - x).powi(2) + (v.y - y).powi(2)).fold(0.0, f64::max);
        (x, y, r2.sqrt())
    };
    let ((xa, ya, ra), (xb, yb, rb)) = (circle(a), circle(b));
    (xa - xb).hypot(ya - yb) > ra + rb
}

/// Vertex centroid of a polygon (the origin for an empty one).
pub fn centroid(poly: &[V2]) -> [f64; 2] {
    let n = poly.len().max(1) as f64;
    let (sx, sy) = poly.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
    [sx / n, sy / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Obb, Pose};

    #[test]
    fn contact_of_two_overlapping_boxes_and_its_zone() {
        let a = Obb::new(Pose::new(0.0, 0.0, 0.0), 4.0, 2.0).corners();
        let b = Obb::new(Pose::new(3.0, 0.0, 0.0), 4.0, 2.0).corners();
        let c = Contact::between(&a, &b).expect("overlap");
        assert!(
            (c.centroid[0] - 1.5).abs() < 1e-12 && c.centroid[1].abs() < 1e-12,
            "{:?}",
            c.centroid
        );
        let near = Obb::new(Pose::new(1.5, 0.0, 0.0), 0.4, 0.4).corners();
        let far = Obb::new(Pose::new(-1.5, 0.0, 0.0), 0.4, 0.4).corners();
        assert!(c.touches(&near));
        assert!(!c.touches(&far));
        let apart = Obb::new(Pose::new(10.0, 0.0, 0.0), 4.0, 2.0).corners();
        assert!(Contact::between(&a, &apart).is_none());
    }
}
