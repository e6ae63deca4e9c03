//! Ranges of road files (see `crate::limits`): coordinates in the scene's range, real
//! directions and segments.

use super::{Boundary, Road};
use crate::geometry::v2;
use crate::limits::{self, Check, Checked};

/// Shortest boundary segment (m): the line through two closer points has no usable direction.
pub const MIN_SEGMENT: f64 = 1e-3;

/// Smallest sine of the angle between a corner's two rays.
const MIN_CORNER_SINE: f64 = 1e-6;

impl Checked for Road {
    fn check(&self, c: &mut Check) {
        c.num("lane_width", self.lane_width, limits::SIZE);
        c.each("boundary", &self.boundaries);
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl Checked for Boundary {
    fn check(&self, c: &mut Check) {
        match self {
            Boundary::Line { a, b, .. } => {
                c.nums("a", a, limits::POSITION);
                c.nums("b", b, limits::POSITION);
                c.rule(
                    "b",
                    distance(*a, *b) >= MIN_SEGMENT,
                    || format!("{b:?}"),
                    || format!("must be at least {MIN_SEGMENT} m from a"),
                );
            }
            Boundary::Corner { origin, dir1, dir2 } => {
                c.nums("origin", origin, limits::POSITION);
                for (f, d) in [("dir1", dir1), ("dir2", dir2)] {
                    c.nums(f, d, limits::POSITION);
                    c.rule(
                        f,
                        d[0] != 0.0 || d[1] != 0.0,
                        || format!("{d:?}"),
                        || "must be a non-zero direction".into(),
                    );
                }
                if c.failed() {
                    return;
                }
                let (u1, u2) = (v2(dir1[0], dir1[1]), v2(dir2[0], dir2[1]));
                let sine = u1.cross(u2) / (u1.norm() * u2.norm());
                c.rule(
                    "dir2",
                    sine.abs() >= MIN_CORNER_SINE,
                    || format!("{dir2:?}"),
                    || "must not be parallel to dir1".into(),
                );
            }
            Boundary::Polyline { points, .. } => {
                c.rule(
                    "points",
                    points.len() >= 2,
                    || format!("{} points", points.len()),
                    || "needs at least 2 points".into(),
                );
                c.each_with("points", points, |c, label, p| c.nums(label, p, limits::POSITION));
                // (points out of range have failed above)
                let short = points.windows(2).position(|w| distance(w[0], w[1]) < MIN_SEGMENT);
                c.rule(
                    "points",
                    short.is_none(),
                    || {
                        let j = short.unwrap_or(0);
                        format!("[{j}] = {:?}, [{}] = {:?}", points[j], j + 1, points[j + 1])
                    },
                    || format!("consecutive points must be at least {MIN_SEGMENT} m apart"),
                );
            }
        }
    }
}

limits::validate_method!(Road);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{RoadError, Side};

    fn polyline(points: Vec<[f64; 2]>) -> Result<Road, RoadError> {
        Road::new(
            "t",
            vec![Boundary::Polyline {
                points,
                offroad: Side::Left,
            }],
        )
    }

    #[test]
    fn degenerate_and_huge_boundaries_are_refused() {
        // Regression (issue 15): two identical points were accepted.
        let e = polyline(vec![[1.0, 2.0], [1.0, 2.0]]).unwrap_err().to_string();
        assert!(e.contains("boundary[0].points") && e.contains("apart"), "{e}");
        // Regression (issue 15): road coordinates of 1e300 gave a spurious road collision.
        let e = polyline(vec![[0.0, 0.0], [1e300, 0.0]]).unwrap_err().to_string();
        assert!(e.contains("boundary[0].points[1][0]") && e.contains("1e300"), "{e}");
        assert!(polyline(vec![[0.0, 0.0], [10.0, 1.0], [20.0, 1.0]]).is_ok());
        let line = |b: [f64; 2]| {
            Road::new(
                "t",
                vec![Boundary::Line {
                    a: [0.0, 0.0],
                    b,
                    offroad: Side::Right,
                }],
            )
        };
        assert!(line([0.0, 0.0]).is_err() && line([f64::NAN, 0.0]).is_err() && line([100.0, 0.0]).is_ok());
        let corner = |dir2: [f64; 2]| {
            Road::new(
                "t",
                vec![Boundary::Corner {
                    origin: [14.4, 10.8],
                    dir1: [0.0, -1.0],
                    dir2,
                }],
            )
        };
        assert!(corner([0.0, 2.0]).unwrap_err().to_string().contains("parallel"));
        assert!(corner([0.0, 0.0]).unwrap_err().to_string().contains("non-zero"));
        assert!(corner([1.0, 0.0]).is_ok());
    }

    #[test]
    fn road_files_have_a_size_cap() {
        if std::path::Path::new("/dev/zero").exists() {
            let e = Road::from_file(std::path::Path::new("/dev/zero")).unwrap_err().to_string();
            assert!(e.contains("MiB"), "{e}");
        }
    }
}
