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

mod polyline;
pub(crate) use polyline::simplify;
use polyline::Polyline;

/// Which side of a directed boundary is off the road.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// +1 when the left of the boundary's direction is off the road, −1 for the right: the
    /// sign of the signed distances beyond it.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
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
    Polyline(Polyline),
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
                    sign: offroad.sign(),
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
                    let pts: Vec<V2> = points.iter().map(|p| p2(*p)).collect();
                    Prepared::Polyline(Polyline::new(&pts, offroad.sign()))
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
                Prepared::Polyline(pl) => charge::polygon_segments(ego, &pl.segs, |j, es| {
                    let (a, b) = pl.segs[j];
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
    /// [`Polyline::clearance`].
    pub fn clearance(&self, ego: &[V2; 4]) -> f64 {
        let mut clear = f64::INFINITY;
        for p in &self.prepared {
            let d = match p {
                Prepared::Line { .. } | Prepared::Corner { .. } => -boundary_depth(p, ego),
                Prepared::Polyline(pl) => pl.clearance(ego),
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
            Prepared::Polyline(pl) => pl.segs.iter().map(|s| s.0).chain(pl.segs.last().map(|s| s.1)).collect(),
            _ => vec![],
        }
    }

    /// Number of finite line charges in polylines (the part of a road whose cost grows with
    /// its detail).
    pub fn polyline_segments(&self) -> usize {
        self.prepared
            .iter()
            .map(|p| if let Prepared::Polyline(pl) = p { pl.segs.len() } else { 0 })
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
            out.prepared.push(Prepared::Polyline(Polyline::default()));
        }
        for (dst, src) in out.prepared.iter_mut().zip(&self.prepared) {
            match (src, &mut *dst) {
                (Prepared::Polyline(pl), Prepared::Polyline(kept)) => pl.window_into(center, radius, kept),
                (Prepared::Polyline(pl), _) => {
                    let mut kept = Polyline::default();
                    pl.window_into(center, radius, &mut kept);
                    *dst = Prepared::Polyline(kept);
                }
                (other, _) => *dst = other.clone(),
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
                Prepared::Polyline(pl) => {
                    for (a, b) in &pl.segs {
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
        Prepared::Polyline(pl) => Some(pl.contact(ego)),
    };
    poly.filter(|c| !c.is_empty()).unwrap_or_else(|| ego.to_vec())
}

/// Off-road depth of the ego polygon for one boundary (m; positive when part of the polygon is
/// off the road): the rule of both [`Road::eval`] (the MPC's penalty) and
/// [`Road::offroad_regions`] (the closed loop's check). A line: the deepest corner beyond it; a
/// corner: the separating-axis penetration into its block; a polyline: [`Polyline::depth`].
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
        Prepared::Polyline(pl) => pl.depth(ego),
    }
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
