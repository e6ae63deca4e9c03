//! Distance between two convex polygons.

use super::obb::overlaps;
use super::V2;

/// Minimum distance between two convex polygons (0 when they overlap).
pub fn polygon_distance(a: &[V2], b: &[V2]) -> f64 {
    if overlaps(a, b) {
        return 0.0;
    }
    let mut d = f64::INFINITY;
    for (p, q) in [(a, b), (b, a)] {
        for &v in p {
            for j in 0..q.len() {
                let (s, e) = (q[j], q[(j + 1) % q.len()]);
                let ab = e - s;
                let t = ((v - s).dot(ab) / ab.norm2()).clamp(0.0, 1.0);
                d = d.min((v - (s + ab * t)).norm());
            }
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Obb, Pose};

    #[test]
    fn polygon_distance_of_boxes() {
        let a = Obb::new(Pose::new(0.0, 0.0, 0.0), 4.5, 1.8).corners();
        let b = Obb::new(Pose::new(0.0, 3.6, 0.0), 4.5, 1.8).corners();
        assert!((polygon_distance(&a, &b) - 1.8).abs() < 1e-12);
        let c = Obb::new(Pose::new(10.0, 0.0, 0.0), 4.5, 1.8).corners();
        assert!((polygon_distance(&a, &c) - 5.5).abs() < 1e-12);
        assert_eq!(polygon_distance(&a, &Obb::new(Pose::new(1.0, 0.5, 0.3), 4.5, 1.8).corners()), 0.0);
    }
}
