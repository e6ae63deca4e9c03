//! A polyline road boundary: finite line charges along its points, the side of them that is
//! off the road, and the queries on it (an ego's off-road depth, its contact region, how far
//! it can move before leaving the road). Its convex vertices (the curb corners pointing into
//! the road, and the open ends) are found once, when it is made or windowed.

use crate::ad::Real;
use crate::geometry::{Line, V2};

/// A prepared polyline boundary.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Polyline {
    /// its (simplified) segments, in point order
    pub segs: Vec<(V2, V2)>,
    /// +1 when the left of the point order is off the road, −1 for the right
    sign: f64,
    /// the vertices where the off-road region is convex ([`convex_vertices`])
    convex: Vec<V2>,
}

impl Polyline {
    /// The boundary through `points` (repeated points dropped, simplified to within
    /// [`POLYLINE_TOLERANCE`]) with the off-road side `sign`.
    pub fn new(points: &[V2], sign: f64) -> Polyline {
        let mut pts = points.to_vec();
        pts.dedup();
        let kept = simplify(&pts, POLYLINE_TOLERANCE);
        let segs: Vec<(V2, V2)> = kept.windows(2).map(|w| (w[0], w[1])).collect();
        let convex = convex_vertices(&segs, sign).collect();
        Polyline { segs, sign, convex }
    }

    /// Fill `out` with the segments within `radius` of `center` (the nearest one when none is,
    /// so that the side test still has a reference); `out`'s buffers are reused.
    pub fn window_into(&self, center: V2, radius: f64, out: &mut Polyline) {
        out.sign = self.sign;
        out.segs.clear();
        out.segs.extend(
            self.segs
                .iter()
                .copied()
                .filter(|(a, b)| point_segment_distance(center, *a, *b) <= radius),
        );
        if out.segs.is_empty() {
            out.segs.push(nearest_segment(&self.segs, center));
        }
        out.convex.clear();
        out.convex.extend(convex_vertices(&out.segs, out.sign));
    }

    /// Off-road depth of the ego polygon (m, positive when part of it is off the road): the
    /// deepest corner ([`polyline_point_depth`]), or the deepest convex vertex of the off-road
    /// region inside the polygon (a rounded curb touching the ego's side between its corners).
    pub fn depth<T: Real>(&self, ego: &[V2<T>; 4]) -> T {
        let (segs, sign) = (&self.segs[..], self.sign);
        let mut depth = polyline_point_depth(segs, sign, ego[0]);
        for c in &ego[1..] {
            depth = depth.max(polyline_point_depth(segs, sign, *c));
        }
        let centre = (ego[0].val() + ego[2].val()) * 0.5;
        let reach = 0.5 * (ego[2].val() - ego[0].val()).norm();
        for &v in &self.convex {
            if (v - centre).norm() < reach {
                depth = depth.max(inside_depth(ego, v));
            }
        }
        depth
    }

    /// A lower bound of how far the ego polygon can move (no point farther) before
    /// [`Polyline::depth`] turns positive (m; 0 when it is). The depth of a point `q` is decided by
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
    pub fn clearance(&self, ego: &[V2; 4]) -> f64 {
        let (segs, sign) = (&self.segs[..], self.sign);
        let centre = (ego[0] + ego[2]) * 0.5;
        let radius = 0.5 * (ego[2] - ego[0]).norm();
        let mut clear = f64::INFINITY;
        for &v in &self.convex {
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
                let (nearest_seg, a) = dist
                    .iter()
                    .copied()
                    .enumerate()
                    .fold((0, f64::INFINITY), |(k, a), (i, d)| if d < a { (i, d) } else { (k, a) });
                // a line at road-side distance g bounds δ from the threshold on
                let bound = |clear: &mut f64, g: f64, threshold: f64| *clear = clear.min(g.max(threshold));
                // the nearest segment first: every bound of segment i is at least its `near`, so
                // once that is no less than `clear` the segment cannot lower it (the minimum, hence
                // the result, is the same as over every segment)
                let order = std::iter::once(nearest_seg).chain((0..segs.len()).filter(|&i| i != nearest_seg));
                for i in order.filter(real) {
                    let near = 0.5 * (dist[i] - a);
                    if near >= clear {
                        continue;
                    }
                    let (s0, s1) = segs[i];
                    let len = (s1 - s0).norm();
                    let t = (p - s0).dot(s1 - s0) / len;
                    let slab = (-t).max(t - len).max(0.0);
                    bound(&mut clear, -Line::through(s0, s1).signed_distance(p) * sign, near.max(slab));
                    for (v, zone, back) in [(s0, t.max(0.0), true), (s1, (len - t).max(0.0), false)] {
                        if let Some(j) = neighbour(segs, i, back).filter(real) {
                            let n = normal(segs[i]) + normal(segs[j]);
                            if n.norm() > 0.0 {
                                let nearest = 0.5 * ((p - v).norm() - a);
                                bound(&mut clear, -(p - v).dot(n) / n.norm(), near.max(zone).max(nearest));
                            }
                        }
                    }
                }
            }
        });
        clear.max(0.0)
    }

    /// The contact region of an ego polygon with positive [`Polyline::depth`]: the convex hull of its
    /// corners off the road, the polyline's vertices inside it and the polyline's crossings of its
    /// edges (the part of the polygon beyond the curb).
    pub fn contact(&self, ego: &[V2; 4]) -> Vec<V2> {
        let (segs, sign) = (&self.segs[..], self.sign);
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

thread_local! {
    static SEGMENT_DISTANCES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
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
