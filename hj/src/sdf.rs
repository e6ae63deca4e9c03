//! Avoid sets as signed distances (negative inside), the initial values g of the HJ problems,
//! and the frames in which the road subsystem is solved.
//!
//! Road subsystem frames: the paper's 4D window [−5,25]² cannot hold a 100–200 m road, so the
//! road problem is solved once per *boundary kind* in that boundary's frame and composed at run
//! time by the minimum over the road's boundaries (the same decomposition as over obstacles):
//! * a half-plane (a `line` boundary, or the nearest segment of a `polyline`): frame with x
//!   along the boundary and y the distance into the road; off-road is y < 0; the value is
//!   invariant in x (extrapolated boundaries keep it so);
//! * a 90° curb corner (`corner`): frame with the corner at the origin and the off-road cone
//!   {x ≤ 0, y ≤ 0}; the window [−5,25]² covers the road around the corner.

use ecam_core::geometry::obb::penetration;
use ecam_core::geometry::{polygon_distance, v2, Obb, Pose, V2};
use ecam_core::scene::Road;
use ecam_core::scene::{Boundary, Side};
use serde::{Deserialize, Serialize};

/// Signed distance between two rectangles: the gap when apart, minus the SAT penetration
/// depth when they overlap.
pub fn rect_signed_distance(a: &[V2; 4], b: &[V2; 4]) -> f64 {
    let pen = penetration(a, b);
    if pen > 0.0 {
        -pen
    } else {
        polygon_distance(a, b)
    }
}

/// g of subsystem one at (x_rel, y_rel, ψ_e, ψ_o): ego at the origin, obstacle at (x_rel, y_rel).
pub fn relative_g(x: &[f64], ego: (f64, f64), obstacle: (f64, f64)) -> f64 {
    let e = Obb::new(Pose::new(0.0, 0.0, x[2]), ego.0, ego.1).corners();
    let o = Obb::new(Pose::new(x[0], x[1], x[3]), obstacle.0, obstacle.1).corners();
    rect_signed_distance(&e, &o)
}

/// The boundary kinds the road subsystem is solved for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum RoadKind {
    HalfPlane,
    Corner,
}

impl RoadKind {
    pub fn name(self) -> &'static str {
        match self {
            RoadKind::HalfPlane => "half_plane",
            RoadKind::Corner => "corner",
        }
    }
}

/// g of subsystem two in a boundary frame at (x, y, ψ): the ego rectangle against the off-road
/// region of that kind.
pub fn road_g(kind: RoadKind, x: &[f64], ego: (f64, f64)) -> f64 {
    let c = Obb::new(Pose::new(x[0], x[1], x[2]), ego.0, ego.1).corners();
    match kind {
        // min over corners of y: the gap when positive, minus the depth when negative (exact)
        RoadKind::HalfPlane => c.iter().map(|p| p.y).fold(f64::INFINITY, f64::min),
        RoadKind::Corner => {
            let far = 200.0;
            let cone = [v2(0.0, 0.0), v2(0.0, -far), v2(-far, -far), v2(-far, 0.0)];
            if penetration(&c, &cone) > 0.0 {
                // minus the depth: the shorter of the two exits (all corners to x ≥ 0, or to y ≥ 0)
                let mnx = c.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
                let mny = c.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
                mnx.max(mny).min(0.0)
            } else {
                polygon_distance(&c, &cone)
            }
        }
    }
}

/// A rigid frame: world = origin + R(θ)·local.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadFrame {
    pub kind: RoadKind,
    pub origin: V2,
    pub theta: f64,
}

impl RoadFrame {
    /// Local pose of a world pose.
    pub fn to_local(&self, x: f64, y: f64, psi: f64) -> [f64; 3] {
        let (s, c) = self.theta.sin_cos();
        let (dx, dy) = (x - self.origin.x, y - self.origin.y);
        [c * dx + s * dy, -s * dx + c * dy, wrap(psi - self.theta)]
    }
}

/// Wrap an angle into [−π, π).
pub fn wrap(a: f64) -> f64 {
    let tp = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(tp) - std::f64::consts::PI
}

fn line_frame(a: V2, b: V2, offroad: Side) -> RoadFrame {
    // local y must point into the road: the road is on the left of a→b when off-road is right
    let d = b - a;
    let (a, d) = match offroad {
        Side::Right => (a, d),
        Side::Left => (b, a - b),
    };
    let _ = d.norm();
    RoadFrame {
        kind: RoadKind::HalfPlane,
        origin: a,
        theta: d.y.atan2(d.x),
    }
}

/// The frames relevant for the ego at `p`: one per line and corner, the nearest segment of each
/// polyline. Errors name the boundary when it is not supported (a corner that is not 90°).
pub fn frames_at(road: &Road, p: V2) -> Result<Vec<RoadFrame>, String> {
    let mut out = Vec::with_capacity(road.boundaries.len());
    for (i, b) in road.boundaries.iter().enumerate() {
        match b {
            Boundary::Line { a, b, offroad } => out.push(line_frame(v2(a[0], a[1]), v2(b[0], b[1]), *offroad)),
            Boundary::Polyline { points, offroad } => {
                let mut best = (f64::INFINITY, 0);
                for k in 0..points.len() - 1 {
                    let (s, e) = (v2(points[k][0], points[k][1]), v2(points[k + 1][0], points[k + 1][1]));
                    let ab = e - s;
                    let t = ((p - s).dot(ab) / ab.norm2()).clamp(0.0, 1.0);
                    let dd = (p - (s + ab * t)).norm();
                    if dd < best.0 {
                        best = (dd, k);
                    }
                }
                let k = best.1;
                out.push(line_frame(
                    v2(points[k][0], points[k][1]),
                    v2(points[k + 1][0], points[k + 1][1]),
                    *offroad,
                ));
            }
            Boundary::Corner { origin, dir1, dir2 } => {
                let (mut d1, mut d2) = (v2(dir1[0], dir1[1]), v2(dir2[0], dir2[1]));
                d1 = d1 * (1.0 / d1.norm());
                d2 = d2 * (1.0 / d2.norm());
                if d1.dot(d2).abs() > 1e-6 {
                    return Err(format!(
                        "road {:?}: boundary[{i}] (corner) dir1 = {dir1:?}, dir2 = {dir2:?}: the HJ road subsystem supports 90° corners only",
                        road.name
                    ));
                }
                if d1.cross(d2) < 0.0 {
                    std::mem::swap(&mut d1, &mut d2);
                }
                // local (−1, 0) → d1, (0, −1) → d2: local x axis = −d1
                let ex = d1 * -1.0;
                out.push(RoadFrame {
                    kind: RoadKind::Corner,
                    origin: v2(origin[0], origin[1]),
                    theta: ex.y.atan2(ex.x),
                });
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_signed_distance() {
        // side by side 1.8 m apart centre to centre → touching; 3.6 → 1.8 gap
        assert!((relative_g(&[0.0, 3.6, 0.0, 0.0], (4.5, 1.8), (4.5, 1.8)) - 1.8).abs() < 1e-12);
        assert!((relative_g(&[10.0, 0.0, 0.0, 0.0], (4.5, 1.8), (4.5, 1.8)) - 5.5).abs() < 1e-12);
        // overlapping by 1 m laterally
        assert!((relative_g(&[0.0, 0.8, 0.0, 0.0], (4.5, 1.8), (4.5, 1.8)) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn road_frames_map_the_off_road_side_to_negative_values() {
        let road = Road::from_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../networks/highway-3lane/road.toml"
        )))
        .expect("road");
        // ego in the middle lane, heading +x: 5.4 − 0.9 = 4.5 m to the right edge, the same to the left
        let fr = frames_at(&road, v2(7.0, 5.4)).expect("frames");
        for f in &fr {
            let l = f.to_local(7.0, 5.4, 0.0);
            assert!((road_g(f.kind, &l, (4.5, 1.8)) - 4.5).abs() < 1e-9, "{f:?} {l:?}");
        }
        let inter = Road::from_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../networks/intersection/road.toml"
        )))
        .expect("road");
        // the intersection centre (10.8, 14.4) is on the road, the corner block (20, 5) is off it
        let c = v2(10.8, 14.4);
        for f in frames_at(&inter, c).expect("frames") {
            let l = f.to_local(c.x, c.y, 0.0);
            assert!(road_g(f.kind, &l, (1.0, 1.0)) > 2.0);
        }
        let off = frames_at(&inter, v2(20.0, 5.0)).expect("frames");
        let vals: Vec<f64> = off
            .iter()
            .map(|f| road_g(f.kind, &f.to_local(20.0, 5.0, 0.0), (1.0, 1.0)))
            .collect();
        assert!(vals.iter().cloned().fold(f64::INFINITY, f64::min) < -4.0, "{vals:?}");
    }
}
