//! Road structures as line charges and off-road regions, read from a network's `road.toml`.
//!
//! ```toml
//! name = "highway-3lane"
//! lane_width = 3.6
//! [[boundary]]          # an infinite line charge through a and b (a highway edge)
//! kind = "line"
//! a = [0.0, 0.0]
//! b = [100.0, 0.0]
//! offroad = "right"     # the side of a→b that is off the road
//! [[boundary]]          # a curb corner: two rays from origin; the cone between them is off-road
//! kind = "corner"
//! origin = [14.4, 10.8]
//! dir1 = [0.0, -1.0]
//! dir2 = [1.0, 0.0]
//! [[boundary]]          # finite line charges along points; offroad side w.r.t. point order
//! kind = "polyline"
//! points = [[0.0, 0.0], [10.0, 1.0]]
//! offroad = "left"
//! ```

use super::ChargeParams;
use crate::ad::Real;
use crate::charge;
use crate::geometry::obb::{clip_convex, penetration};
use crate::geometry::{v2, Line, Ray, V2};
use crate::limits::FieldError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which side of a directed boundary is off the road.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

/// One road structure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Boundary {
    /// Infinite line charge (paper eq. IFLEQ) through `a` and `b`.
    Line { a: [f64; 2], b: [f64; 2], offroad: Side },
    /// Intersection curb corner: two semi-infinite line charges from `origin` along `dir1` and
    /// `dir2`; the convex cone between them (a building block) is off the road.
    Corner { origin: [f64; 2], dir1: [f64; 2], dir2: [f64; 2] },
    /// Finite line charges along `points` (a curved road edge).
    Polyline { points: Vec<[f64; 2]>, offroad: Side },
}

/// Errors reading a road file.
#[derive(Debug, thiserror::Error)]
pub enum RoadError {
    #[error("{path}: cannot read: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {msg}")]
    Parse { path: String, msg: String },
    #[error("{path}: {source}")]
    Invalid { path: String, source: FieldError },
}

/// A road: its boundaries (charges and off-road regions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Road {
    #[serde(default)]
    pub name: String,
    #[serde(default = "default_lane_width")]
    pub lane_width: f64,
    #[serde(default, rename = "boundary")]
    pub boundaries: Vec<Boundary>,
    /// Derived geometry (filled by [`Road::prepare`]).
    #[serde(skip)]
    prepared: Vec<Prepared>,
}

fn default_lane_width() -> f64 {
    3.6
}

/// Far extent used to turn unbounded off-road regions into polygons (m).
const FAR: f64 = 2000.0;

#[derive(Clone, Debug, PartialEq)]
enum Prepared {
    Line {
        line: Line,
        /// +1 when the left side is off-road, −1 for the right.
        sign: f64,
    },
    Corner {
        rays: [Ray; 2],
        block: [V2; 4],
    },
    Polyline {
        segs: Vec<(V2, V2)>,
        sign: f64,
    },
}

fn p2(a: [f64; 2]) -> V2 {
    v2(a[0], a[1])
}

impl Road {
    /// Read and validate a `road.toml`.
    pub fn from_file(path: &Path) -> Result<Road, RoadError> {
        let ps = path.display().to_string();
        let text = crate::limits::read_text(path).map_err(|source| RoadError::Io { path: ps.clone(), source })?;
        Road::from_toml(&text, &ps)
    }

    /// Parse and validate road TOML; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Road, RoadError> {
        let mut r: Road = toml::from_str(text).map_err(|e| RoadError::Parse {
            path: origin.to_string(),
            msg: e.to_string(),
        })?;
        r.validate().map_err(|source| RoadError::Invalid {
            path: origin.to_string(),
            source,
        })?;
        r.prepare();
        Ok(r)
    }

    /// Build from boundaries (validated, prepared).
    pub fn new(name: &str, boundaries: Vec<Boundary>) -> Result<Road, RoadError> {
        let mut r = Road {
            name: name.to_string(),
            lane_width: 3.6,
            boundaries,
            prepared: vec![],
        };
        r.validate().map_err(|source| RoadError::Invalid {
            path: name.to_string(),
            source,
        })?;
        r.prepare();
        Ok(r)
    }

    /// Compute the derived geometry (called by the constructors; call again after editing
    /// `boundaries` by hand).
    pub fn prepare(&mut self) {
        self.prepared = self
            .boundaries
            .iter()
            .map(|b| match b {
                Boundary::Line { a, b, offroad } => Prepared::Line {
                    line: Line::through(p2(*a), p2(*b)),
                    sign: if *offroad == Side::Left { 1.0 } else { -1.0 },
                },
                Boundary::Corner { origin, dir1, dir2 } => {
                    let o = p2(*origin);
                    let r1 = Ray::new(o, p2(*dir1));
                    let r2 = Ray::new(o, p2(*dir2));
                    let (d1, d2) = (r1.dir * FAR, r2.dir * FAR);
                    // counter-clockwise block polygon
                    let block = if r1.dir.cross(r2.dir) > 0.0 {
                        [o, o + d1, o + d1 + d2, o + d2]
                    } else {
                        [o, o + d2, o + d1 + d2, o + d1]
                    };
                    Prepared::Corner { rays: [r1, r2], block }
                }
                Boundary::Polyline { points, offroad } => {
                    let mut pts: Vec<V2> = points.iter().map(|p| p2(*p)).collect();
                    pts.dedup();
                    let kept = simplify(&pts, POLYLINE_TOLERANCE);
                    Prepared::Polyline {
                        segs: kept.windows(2).map(|w| (w[0], w[1])).collect(),
                        sign: if *offroad == Side::Left { 1.0 } else { -1.0 },
                    }
                }
            })
            .collect();
    }

    /// Road energy of the ego polygon (4 line charges) and driver seat, the squared off-road
    /// depth penalty, and the largest off-road depth (m, ≤ 0 when on the road).
    pub fn eval<T: Real>(&self, ego: &[V2<T>; 4], seat: V2<T>, c: &ChargeParams) -> (T, T, f64) {
        let (le, lr, q, d0) = (c.lambda_ego, c.lambda_road, c.q_driver, c.d0_road);
        let mut e = T::zero();
        let mut pen = T::zero();
        let mut maxd = f64::NEG_INFINITY;
        // the energy of each line charge added in turn (the order fixes the rounding)
        let mut add = |es: T, ep: T| {
            e += es * (le * lr);
            if q != 0.0 {
                e += ep * (q * lr);
            }
        };
        for p in &self.prepared {
            match p {
                Prepared::Line { line, .. } => {
                    let mut es = T::zero();
                    for i in 0..4 {
                        es += charge::segment_line(ego[i], ego[(i + 1) % 4], line, d0);
                    }
                    add(es, if q != 0.0 { charge::point_line(seat, line, d0) } else { T::zero() });
                }
                Prepared::Corner { rays, .. } => {
                    for ray in rays {
                        let mut es = T::zero();
                        for i in 0..4 {
                            es += charge::segment_ray(ego[i], ego[(i + 1) % 4], ray, d0);
                        }
                        add(es, if q != 0.0 { charge::point_ray(seat, ray, d0) } else { T::zero() });
                    }
                }
                Prepared::Polyline { segs, .. } => charge::polygon_segments(ego, segs, |j, es| {
                    let (a, b) = segs[j];
                    add(es, if q != 0.0 { charge::point_segment(seat, a, b) } else { T::zero() });
                }),
            }
            let depth = boundary_depth(p, ego);
            maxd = maxd.max(depth.val());
            if depth.val() > 0.0 {
                pen += depth * depth;
            }
        }
        (e, pen, maxd)
    }

    /// A lower bound of the distance from the ego polygon to every off-road region (m; 0 when
    /// it is off the road or the bound is unknown): beyond it the polygon can move that far
    /// without [`Road::offroad_regions`] finding anything. Exact for a line (the distance to its
    /// half-plane), the widest separating-axis gap for a corner's block; for a polyline
    /// [`polyline_clearance`].
    pub fn clearance(&self, ego: &[V2; 4]) -> f64 {
        let mut clear = f64::INFINITY;
        for p in &self.prepared {
            let d = match p {
                Prepared::Line { .. } | Prepared::Corner { .. } => -boundary_depth(p, ego),
                Prepared::Polyline { segs, sign } => polyline_clearance(segs, *sign, ego),
            };
            clear = clear.min(d.max(0.0));
        }
        clear
    }

    /// The part of the ego polygon that is off the road, per boundary (empty when none):
    /// the contact region of a road departure. A boundary gives a region exactly when its
    /// depth ([`Road::eval`]'s rule, `boundary_depth`) is positive: one rule for the MPC's
    /// penalty and the closed loop's road-departure check.
    pub fn offroad_regions(&self, ego: &[V2; 4]) -> Vec<Vec<V2>> {
        self.prepared
            .iter()
            .filter(|p| boundary_depth(p, ego) > 0.0)
            .map(|p| offroad_region(p, ego))
            .collect()
    }

    /// The first boundary the ego polygon leaves the road over (its index in the road file)
    /// and the contact region, as [`Road::offroad_regions`]' first one; None on the road.
    pub fn first_offroad(&self, ego: &[V2; 4]) -> Option<(usize, Vec<V2>)> {
        let i = self.prepared.iter().position(|p| boundary_depth(p, ego) > 0.0)?;
        Some((i, offroad_region(&self.prepared[i], ego)))
    }

    /// Per boundary, how far the ego polygon is from its off-road region (m; negative when part
    /// of it is off the road): minus the depth of [`Road::offroad_regions`]' rule, i.e. the
    /// deepest corner's signed distance for a line or a polyline.
    pub fn boundary_distances(&self, ego: &[V2; 4]) -> impl Iterator<Item = f64> + '_ {
        let ego = *ego;
        self.prepared.iter().map(move |p| -boundary_depth(p, &ego))
    }

    /// The (simplified) points of boundary `i` when it is a polyline.
    #[cfg(test)]
    pub(crate) fn prepared_polyline_points(&self, i: usize) -> Vec<V2> {
        match &self.prepared[i] {
            Prepared::Polyline { segs, .. } => segs.iter().map(|s| s.0).chain(segs.last().map(|s| s.1)).collect(),
            _ => vec![],
        }
    }

    /// Number of finite line charges in polylines (the part of a road whose cost grows with
    /// its detail).
    pub fn polyline_segments(&self) -> usize {
        self.prepared
            .iter()
            .map(|p| if let Prepared::Polyline { segs, .. } = p { segs.len() } else { 0 })
            .sum()
    }

    /// Fill `out` with this road, keeping of each polyline only the segments within `radius`
    /// of `center` (lines and corners are kept whole). Used once per control step: the
    /// horizon covers at most a few tens of metres, and far segments add a nearly constant
    /// energy. `out`'s buffers are reused.
    pub fn window_into(&self, center: V2, radius: f64, out: &mut Road) {
        out.name.clone_from(&self.name);
        out.lane_width = self.lane_width;
        out.boundaries.clear();
        out.prepared.truncate(self.prepared.len());
        while out.prepared.len() < self.prepared.len() {
            out.prepared.push(Prepared::Polyline { segs: vec![], sign: 1.0 });
        }
        for (dst, src) in out.prepared.iter_mut().zip(&self.prepared) {
            match src {
                Prepared::Polyline { segs, sign } => {
                    let mut kept = match std::mem::replace(dst, Prepared::Polyline { segs: vec![], sign: *sign }) {
                        Prepared::Polyline { segs, .. } => segs,
                        _ => vec![],
                    };
                    kept.clear();
                    kept.extend(
                        segs.iter()
                            .copied()
                            .filter(|(a, b)| point_segment_distance(center, *a, *b) <= radius),
                    );
                    if kept.is_empty() {
                        // keep the nearest one so that the side test still has a reference
                        kept.push(nearest_segment(segs, center));
                    }
                    *dst = Prepared::Polyline { segs: kept, sign: *sign };
                }
                other => *dst = other.clone(),
            }
        }
    }

    /// Potential at a point (unit charge) of all road structures, for field plots.
    pub fn potential_at(&self, p: V2, c: &ChargeParams) -> f64 {
        let mut v = 0.0;
        for b in &self.prepared {
            match b {
                Prepared::Line { line, .. } => v += charge::point_line(p, line, c.d0_road),
                Prepared::Corner { rays, .. } => {
                    for r in rays {
                        v += charge::point_ray(p, r, c.d0_road);
                    }
                }
                Prepared::Polyline { segs, .. } => {
                    for (a, b) in segs {
                        v += charge::point_segment(p, *a, *b);
                    }
                }
            }
        }
        v * c.lambda_road
    }

    /// Whether a point is on the road (not inside any off-road region).
    pub fn on_road(&self, p: V2) -> bool {
        let mut z = [p; 4];
        // a degenerate polygon at p: penetration of a point = its depth
        z[1] = p + v2(1e-9, 0.0);
        z[2] = p + v2(1e-9, 1e-9);
        z[3] = p + v2(0.0, 1e-9);
        let c = ChargeParams {
            q_driver: 0.0,
            ..ChargeParams::default()
        };
        let (_, _, d) = self.eval_geometry_only(&z, &c);
        d <= 0.0
    }

    fn eval_geometry_only(&self, ego: &[V2; 4], _c: &ChargeParams) -> (f64, f64, f64) {
        let maxd = self
            .prepared
            .iter()
            .map(|p| boundary_depth(p, ego))
            .fold(f64::NEG_INFINITY, f64::max);
        (0.0, 0.0, maxd)
    }
}

/// The part of the ego polygon beyond boundary `p` (`p`'s depth is positive): a positive depth
/// always has a contact, so when clipping round-off leaves a sliver the whole polygon counts.
fn offroad_region(p: &Prepared, ego: &[V2; 4]) -> Vec<V2> {
    let poly: Option<Vec<V2>> = match p {
        Prepared::Line { line, sign } => {
            let n = line.dir.perp() * *sign; // points off-road
            let base = line.origin;
            let t = line.dir * FAR;
            let half = [base - t, base + t, base + t + n * FAR, base - t + n * FAR];
            ccw_clip(ego, &half)
        }
        Prepared::Corner { block, .. } => ccw_clip(ego, block),
        Prepared::Polyline { segs, sign } => Some(polyline_contact(segs, *sign, ego)),
    };
    poly.filter(|c| !c.is_empty()).unwrap_or_else(|| ego.to_vec())
}

/// Off-road depth of the ego polygon for one boundary (m; positive when part of the polygon is
/// off the road): the rule of both [`Road::eval`] (the MPC's penalty) and
/// [`Road::offroad_regions`] (the closed loop's check). A line: the deepest corner beyond it; a
/// corner: the separating-axis penetration into its block; a polyline: [`polyline_depth`].
fn boundary_depth<T: Real>(p: &Prepared, ego: &[V2<T>; 4]) -> T {
    match p {
        Prepared::Line { line, sign } => {
            let mut depth = line.signed_distance(ego[0]) * *sign;
            for corner in &ego[1..] {
                depth = depth.max(line.signed_distance(*corner) * *sign);
            }
            depth
        }
        Prepared::Corner { block, .. } => penetration(ego, &block.map(V2::<T>::cst)),
        Prepared::Polyline { segs, sign } => polyline_depth(segs, *sign, ego),
    }
}

/// Polylines are simplified (Douglas–Peucker) to within this distance (m) before they become
/// line charges: finely sampled arcs and ramps otherwise multiply the cost per stage.
pub const POLYLINE_TOLERANCE: f64 = 0.05;

/// Douglas–Peucker simplification keeping the end points (a closed polyline, whose last point
/// is its first, keeps its point farthest from the start too).
pub(crate) fn simplify(pts: &[V2], tol: f64) -> Vec<V2> {
    if pts.len() <= 2 {
        return pts.to_vec();
    }
    if pts[0] == pts[pts.len() - 1] {
        let far = (1..pts.len() - 1)
            .max_by(|&i, &j| (pts[i] - pts[0]).norm().total_cmp(&(pts[j] - pts[0]).norm()))
            .unwrap_or(1);
        let mut out = simplify(&pts[..=far], tol);
        out.extend(simplify(&pts[far..], tol).into_iter().skip(1));
        return out;
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0usize, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (mut worst, mut wd) = (a, 0.0);
        for i in a + 1..b {
            let d = point_segment_distance(pts[i], pts[a], pts[b]);
            if d > wd {
                wd = d;
                worst = i;
            }
        }
        if wd > tol {
            keep[worst] = true;
            stack.push((a, worst));
            stack.push((worst, b));
        }
    }
    pts.iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| *p).collect()
}

fn ccw_clip(ego: &[V2; 4], region: &[V2; 4]) -> Option<Vec<V2>> {
    let mut r = region.to_vec();
    if crate::geometry::obb::area(&r) < 0.0 {
        r.reverse();
    }
    let c = clip_convex(ego, &r);
    if c.is_empty() {
        None
    } else {
        Some(c)
    }
}

fn nearest_segment(segs: &[(V2, V2)], p: V2) -> (V2, V2) {
    let mut best = segs[0];
    let mut bd = f64::INFINITY;
    for &(a, b) in segs {
        let d = point_segment_distance(p, a, b);
        if d < bd {
            bd = d;
            best = (a, b);
        }
    }
    best
}

fn point_segment_distance(p: V2, a: V2, b: V2) -> f64 {
    let ab = b - a;
    if ab.norm2() == 0.0 {
        return (p - a).norm();
    }
    let t = ((p - a).dot(ab) / ab.norm2()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

/// The polyline's neighbour of segment `i` before it (`back`) or after it, when the two share
/// the vertex (a closed polyline's last segment is followed by its first).
fn neighbour(segs: &[(V2, V2)], i: usize, back: bool) -> Option<usize> {
    let n = segs.len();
    let j = if back { (i + n - 1) % n } else { (i + 1) % n };
    let shared = if back { segs[j].1 == segs[i].0 } else { segs[i].1 == segs[j].0 };
    (j != i && shared).then_some(j)
}

/// How far from an open polyline its side still counts (m): farther, a curb says nothing (a
/// short piece would otherwise claim a half-plane of the world). An ego's corner is never that
/// deep off the road without its collision having been found on the way.
pub const POLYLINE_REACH: f64 = 10.0;

/// Signed off-road distance of a point to a polyline (m, positive off the road): the distance to
/// the nearest point of the polyline, signed by the off-road side there (at a vertex between two
/// segments: the side of the sum of their off-road normals). A point whose nearest point is one
/// of the polyline's two ends is beyond the curb's end, and a point farther than
/// [`POLYLINE_REACH`] from an open polyline is away from it: the polyline says nothing there
/// (negative distance). `sign` is +1 when the left of the point order is off the road.
fn polyline_point_depth<T: Real>(segs: &[(V2, V2)], sign: f64, p: V2<T>) -> T {
    let pv = p.val();
    let (mut best, mut bd, mut bt) = (0, f64::INFINITY, 0.0);
    // the nearest segment by squared distance (no square root per segment)
    for (i, &(a, b)) in segs.iter().enumerate() {
        let ab = b - a;
        let t = ((pv - a).dot(ab) / ab.norm2()).clamp(0.0, 1.0);
        let d2 = (pv - (a + ab * t)).norm2();
        if d2 < bd {
            (best, bd, bt) = (i, d2, t);
        }
    }
    let bd = bd.sqrt();
    let (a, b) = segs[best];
    let normal = |(a, b): (V2, V2)| (b - a).perp() * (sign / (b - a).norm());
    let closed = neighbour(segs, 0, true).is_some();
    if bd > POLYLINE_REACH && !closed {
        return T::cst(-bd);
    }
    if bt > 0.0 && bt < 1.0 {
        return Line::through(a, b).signed_distance(p) * sign;
    }
    let (v, other) = if bt == 0.0 {
        (a, neighbour(segs, best, true))
    } else {
        (b, neighbour(segs, best, false))
    };
    let r = p - V2::cst(v);
    if r.val().norm() < 1e-12 {
        return T::zero();
    }
    match other {
        None => -r.norm(),
        Some(j) => {
            let n = normal(segs[best]) + normal(segs[j]);
            if r.val().dot(n) > 0.0 {
                r.norm()
            } else {
                -r.norm()
            }
        }
    }
}

/// How deep a point lies inside a convex counter-clockwise polygon (m, positive inside).
fn inside_depth<T: Real>(poly: &[V2<T>; 4], p: V2) -> T {
    let mut d: Option<T> = None;
    for i in 0..4 {
        let (a, b) = (poly[i], poly[(i + 1) % 4]);
        let e = b - a;
        let di = e.cross(V2::cst(p) - a) / e.norm();
        d = Some(match d {
            None => di,
            Some(x) => x.min(di),
        });
    }
    d.unwrap_or_else(T::zero)
}

/// The vertices where the off-road region of a polyline is convex (its curb corners pointing
/// into the road, and the two ends): they can reach into the ego polygon between its corners.
fn convex_vertices(segs: &[(V2, V2)], sign: f64) -> impl Iterator<Item = V2> + '_ {
    segs.iter().enumerate().flat_map(move |(i, &(a, b))| {
        let start = neighbour(segs, i, true).is_none().then_some(a);
        let end = match neighbour(segs, i, false) {
            None => Some(b),
            Some(j) => ((b - a).cross(segs[j].1 - segs[j].0) * sign > 0.0).then_some(b),
        };
        start.into_iter().chain(end)
    })
}

/// Off-road depth of the ego polygon for a polyline (m, positive when part of the polygon is off
/// the road): the deepest corner ([`polyline_point_depth`]), or the deepest convex vertex of the
/// off-road region inside the polygon (a rounded curb touching the ego's side between its corners).
fn polyline_depth<T: Real>(segs: &[(V2, V2)], sign: f64, ego: &[V2<T>; 4]) -> T {
    let mut depth = polyline_point_depth(segs, sign, ego[0]);
    for c in &ego[1..] {
        depth = depth.max(polyline_point_depth(segs, sign, *c));
    }
    let centre = (ego[0].val() + ego[2].val()) * 0.5;
    let reach = 0.5 * (ego[2].val() - ego[0].val()).norm();
    for v in convex_vertices(segs, sign) {
        if (v - centre).norm() < reach {
            depth = depth.max(inside_depth(ego, v));
        }
    }
    depth
}

/// A lower bound of how far the ego polygon can move (no point farther) before
/// [`polyline_depth`] turns positive (m; 0 when it is). The depth of a point `q` is decided by
/// its nearest segment `s`: when `q` projects inside `s`, by the side of `s`'s line; when onto a
/// vertex `v` shared with the next segment, by the side of the line through `v` across the two
/// normals' sum; at an open end, or beyond [`POLYLINE_REACH`], `q` is on the road. For a corner
/// `p` at distance `a` from the polyline and a move `δ`, `q` is at most `a + δ` from the
/// polyline, so its nearest segment is within `a + 2δ` of `p`, and so is a vertex that is its
/// nearest point; `q` reaches the segment's slab (or the zone beyond a vertex) only when `p` is
/// nearer to it than `δ`. Each such line bounds `δ` by `p`'s distance from it on the road's side
/// only for the `δ` above those thresholds. The off-road region's convex vertices stay out of
/// the polygon while they are farther outside one of its edges than it moves. Zero-length
/// segments are never a point's nearest segment and are skipped.
fn polyline_clearance(segs: &[(V2, V2)], sign: f64, ego: &[V2; 4]) -> f64 {
    let centre = (ego[0] + ego[2]) * 0.5;
    let radius = 0.5 * (ego[2] - ego[0]).norm();
    let mut clear = f64::INFINITY;
    for v in convex_vertices(segs, sign) {
        // the bounding circle first; then the largest distance outside one of its edges
        if (v - centre).norm() - radius < clear {
            clear = clear.min(-inside_depth(ego, v));
        }
    }
    let normal = |(a, b): (V2, V2)| (b - a).perp() * (sign / (b - a).norm());
    let real = |i: &usize| (segs[*i].1 - segs[*i].0).norm2() > 0.0;
    // each segment's distance from the corner, computed once for `a` and the thresholds (in a
    // buffer of the thread's: the check runs at every sub-step of the contact locator)
    SEGMENT_DISTANCES.with_borrow_mut(|dist| {
        dist.clear();
        dist.resize(segs.len(), f64::INFINITY);
        for &p in ego {
            for i in (0..segs.len()).filter(real) {
                dist[i] = point_segment_distance(p, segs[i].0, segs[i].1);
            }
            let a = dist.iter().copied().fold(f64::INFINITY, f64::min);
            // a line at road-side distance g bounds δ from the threshold on
            let mut bound = |g: f64, threshold: f64| clear = clear.min(g.max(threshold));
            for i in (0..segs.len()).filter(real) {
                let (s0, s1) = segs[i];
                let near = 0.5 * (dist[i] - a);
                let len = (s1 - s0).norm();
                let t = (p - s0).dot(s1 - s0) / len;
                let slab = (-t).max(t - len).max(0.0);
                bound(-Line::through(s0, s1).signed_distance(p) * sign, near.max(slab));
                for (v, zone, back) in [(s0, t.max(0.0), true), (s1, (len - t).max(0.0), false)] {
                    if let Some(j) = neighbour(segs, i, back).filter(real) {
                        let n = normal(segs[i]) + normal(segs[j]);
                        if n.norm() > 0.0 {
                            let nearest = 0.5 * ((p - v).norm() - a);
                            bound(-(p - v).dot(n) / n.norm(), near.max(zone).max(nearest));
                        }
                    }
                }
            }
        }
    });
    clear.max(0.0)
}

thread_local! {
    static SEGMENT_DISTANCES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The contact region of an ego polygon with positive [`polyline_depth`]: the convex hull of its
/// corners off the road, the polyline's vertices inside it and the polyline's crossings of its
/// edges (the part of the polygon beyond the curb).
fn polyline_contact(segs: &[(V2, V2)], sign: f64, ego: &[V2; 4]) -> Vec<V2> {
    let mut pts: Vec<V2> = ego.iter().copied().filter(|c| polyline_point_depth(segs, sign, *c) > 0.0).collect();
    for &(a, b) in segs {
        for v in [a, b] {
            if inside_depth(ego, v) > 0.0 {
                pts.push(v);
            }
        }
        for i in 0..4 {
            let (c, d) = (ego[i], ego[(i + 1) % 4]);
            if let Some(x) = segment_crossing(a, b, c, d) {
                pts.push(x);
            }
        }
    }
    convex_hull(pts)
}

/// The crossing point of segments ab and cd, if they cross.
fn segment_crossing(a: V2, b: V2, c: V2, d: V2) -> Option<V2> {
    let (r, s) = (b - a, d - c);
    let den = r.cross(s);
    if den.abs() < 1e-15 {
        return None;
    }
    let t = (c - a).cross(s) / den;
    let u = (c - a).cross(r) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| a + r * t)
}

/// Convex hull, counter-clockwise (Andrew's monotone chain).
fn convex_hull(mut pts: Vec<V2>) -> Vec<V2> {
    pts.sort_by(|p, q| p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let turn = |h: &[V2], p: V2| (h[h.len() - 1] - h[h.len() - 2]).cross(p - h[h.len() - 2]);
    let mut hull: Vec<V2> = Vec::with_capacity(2 * pts.len());
    for &p in &pts {
        while hull.len() >= 2 && turn(&hull, p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && turn(&hull, p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}
