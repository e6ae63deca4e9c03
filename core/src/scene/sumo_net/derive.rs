//! The road of a SUMO network: the outline of its drivable area.
//!
//! The drivable area is the union of the lanes a vehicle class may drive on (each the mitred
//! offset of its centre line by ± half its width) and the junction shapes, less their walking
//! areas (inside a junction its shape is the authority: the internal lanes' coarse arcs would
//! stick out of it). Candidate curves are the borders of those lanes and the outlines of
//! the junctions and walking areas. Each candidate is sampled every [`STEP`] m; a sample is on the
//! boundary when exactly one of the two points [`PROBE`] m to either side of it is drivable, the
//! other side being off the road. Runs of boundary samples become polylines (refined at their
//! ends), oriented with the road on their left, chained end to start, each place of the outline
//! taken once. Sidewalks, bicycle lanes and other lanes the class may not use are thereby off the
//! road; where two drivable lanes (or a lane and a junction) meet there is no boundary, so the
//! centre line of a two-way road and the mouths of the junctions carry no charge.

use super::{LaneKind, Net, NetLane};
use crate::geometry::{v2, V2};
use crate::limits::FieldError;
use crate::scene::{Boundary, Road, RoadError, Side};
use std::collections::HashMap;

/// Sampling step along candidate curves (m).
pub const STEP: f64 = 0.5;
/// Distance of the two probes on either side of a sample (m).
pub const PROBE: f64 = 0.1;
/// Two boundary pieces closer than this (m), in the same direction, are one.
const COVER: f64 = 0.05;
/// Polyline ends closer than this (m) are joined (more than [`COVER`]: a run cut where it meets a
/// boundary taken before ends that far from it).
const JOIN: f64 = 0.08;
/// Outline pieces shorter than this (m) are dropped (slivers between lanes).
const MIN_LENGTH: f64 = 0.3;
/// The derived polylines keep their points to within this (m; the line charges are simplified
/// further when the road is prepared, `road::POLYLINE_TOLERANCE`).
const SIMPLIFY: f64 = 0.005;
/// Cell size of the spatial index (m).
const CELL: f64 = 5.0;

/// Where to derive the road: within `radius` m of any of `points` (e.g. the egos' routes).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoadWindow {
    pub points: Vec<V2>,
    pub radius: f64,
}

impl RoadWindow {
    /// The distance from `p` to the nearest of the points (infinite when there are none).
    pub fn distance(&self, p: V2) -> f64 {
        self.points.iter().map(|q| (p - *q).norm()).fold(f64::INFINITY, f64::min)
    }
    fn touches(&self, lo: V2, hi: V2, margin: f64) -> bool {
        self.points.iter().any(|q| {
            let dx = (lo.x - q.x).max(q.x - hi.x).max(0.0);
            let dy = (lo.y - q.y).max(q.y - hi.y).max(0.0);
            dx.hypot(dy) <= self.radius + margin
        })
    }
}

/// A piece of the drivable area (or of a walking area, which is not drivable).
enum Area {
    /// A convex quadrilateral (a lane segment, or the mitre joint between two).
    Quad([V2; 4]),
    /// A junction shape.
    Junction(Vec<V2>),
    /// A walking area (taken out of the junction shapes).
    Walking(Vec<V2>),
}

/// The drivable area with a uniform-grid index.
struct Drivable {
    areas: Vec<Area>,
    cells: HashMap<(i64, i64), Vec<usize>>,
}

fn cell(p: V2) -> (i64, i64) {
    ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64)
}

fn bbox(pts: &[V2]) -> (V2, V2) {
    let mut lo = v2(f64::INFINITY, f64::INFINITY);
    let mut hi = v2(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in pts {
        lo = v2(lo.x.min(p.x), lo.y.min(p.y));
        hi = v2(hi.x.max(p.x), hi.y.max(p.y));
    }
    (lo, hi)
}

fn in_convex(q: &[V2; 4], p: V2) -> bool {
    let (mut pos, mut neg) = (false, false);
    for i in 0..4 {
        let c = (q[(i + 1) % 4] - q[i]).cross(p - q[i]);
        pos |= c > 1e-9;
        neg |= c < -1e-9;
    }
    !(pos && neg)
}

fn in_polygon(poly: &[V2], p: V2) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

impl Drivable {
    fn new(areas: Vec<Area>) -> Drivable {
        let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (i, a) in areas.iter().enumerate() {
            let pts: &[V2] = match a {
                Area::Quad(q) => q,
                Area::Junction(p) | Area::Walking(p) => p,
            };
            let (lo, hi) = bbox(pts);
            let (c0, c1) = (cell(lo), cell(hi));
            for x in c0.0..=c1.0 {
                for y in c0.1..=c1.1 {
                    cells.entry((x, y)).or_default().push(i);
                }
            }
        }
        Drivable { areas, cells }
    }

    fn contains(&self, p: V2) -> bool {
        let Some(list) = self.cells.get(&cell(p)) else { return false };
        let mut in_junction = false;
        let mut in_walking = false;
        for &i in list {
            match &self.areas[i] {
                Area::Quad(q) => {
                    if in_convex(q, p) {
                        return true;
                    }
                }
                Area::Junction(poly) => in_junction |= in_polygon(poly, p),
                Area::Walking(poly) => in_walking |= in_polygon(poly, p),
            }
        }
        in_junction && !in_walking
    }
}

/// The shape without repeated points.
fn clean(shape: &[V2]) -> Vec<V2> {
    let mut out: Vec<V2> = Vec::with_capacity(shape.len());
    for &p in shape {
        if out.last().is_none_or(|q| (p - *q).norm() > 1e-6) {
            out.push(p);
        }
    }
    out
}

fn left_normal(a: V2, b: V2) -> V2 {
    let d = b - a;
    d.perp() * (1.0 / d.norm())
}

/// The mitred offset of a polyline by `d` (m, positive to the left); the mitre is capped.
fn offset(shape: &[V2], d: f64) -> Vec<V2> {
    let n = shape.len();
    (0..n)
        .map(|i| {
            let n1 = left_normal(shape[i.saturating_sub(1).min(n - 2)], shape[i.saturating_sub(1).min(n - 2) + 1]);
            let n2 = left_normal(shape[i.min(n - 2)], shape[i.min(n - 2) + 1]);
            let m = n1 + n2;
            if m.norm() < 1e-9 {
                return shape[i] + n1 * d;
            }
            let m = m * (1.0 / m.norm());
            shape[i] + m * (d / m.dot(n1).max(0.25))
        })
        .collect()
}

/// The areas of one lane: a quadrilateral per segment and the mitre joint on the outer side of
/// every bend.
fn lane_areas(lane: &NetLane, out: &mut Vec<Area>) {
    let s = clean(&lane.shape);
    if s.len() < 2 {
        return;
    }
    let h = 0.5 * lane.width;
    for w in s.windows(2) {
        let n = left_normal(w[0], w[1]) * h;
        out.push(Area::Quad([w[0] - n, w[1] - n, w[1] + n, w[0] + n]));
    }
    let (left, right) = (offset(&s, h), offset(&s, -h));
    for i in 1..s.len() - 1 {
        let (n1, n2) = (left_normal(s[i - 1], s[i]) * h, left_normal(s[i], s[i + 1]) * h);
        let turn = (s[i] - s[i - 1]).cross(s[i + 1] - s[i]);
        out.push(Area::Quad(if turn > 0.0 {
            [s[i], s[i] - n1, right[i], s[i] - n2]
        } else {
            [s[i], s[i] + n1, left[i], s[i] + n2]
        }));
    }
}

/// A boundary piece being built: points with the road on the left, and its candidate curve
/// beyond each end (in the piece's direction: `ahead` continues from its last point, `behind`
/// leads to its first), for closing the tips of slivers.
struct Piece {
    pts: Vec<V2>,
    ahead: Vec<V2>,
    behind: Vec<V2>,
}

/// Emitted boundary segments, for the "each place once" rule.
#[derive(Default)]
struct Emitted {
    segs: Vec<(V2, V2)>,
    cells: HashMap<(i64, i64), Vec<usize>>,
}

impl Emitted {
    fn add(&mut self, piece: &[V2]) {
        for w in piece.windows(2) {
            let i = self.segs.len();
            self.segs.push((w[0], w[1]));
            let (lo, hi) = bbox(w);
            let (c0, c1) = (cell(lo - v2(COVER, COVER)), cell(hi + v2(COVER, COVER)));
            for x in c0.0..=c1.0 {
                for y in c0.1..=c1.1 {
                    self.cells.entry((x, y)).or_default().push(i);
                }
            }
        }
    }
    /// Whether a boundary through `p` heading along `dir` (road on its left) is already there.
    fn covers(&self, p: V2, dir: V2) -> bool {
        self.cells.get(&cell(p)).is_some_and(|list| {
            list.iter().any(|&i| {
                let (a, b) = self.segs[i];
                let ab = b - a;
                let t = ((p - a).dot(ab) / ab.norm2()).clamp(0.0, 1.0);
                (p - (a + ab * t)).norm() < COVER && ab.dot(dir) > 0.7 * ab.norm() * dir.norm()
            })
        })
    }
}

/// One sample of a candidate curve: its point, the curve's direction there, and (when it is on
/// the boundary and not yet taken) whether the road is on the curve's left.
#[derive(Clone, Copy)]
struct Sample {
    p: V2,
    dir: V2,
    road_left: Option<bool>,
}

struct Deriver<'a> {
    drivable: Drivable,
    window: Option<&'a RoadWindow>,
    emitted: Emitted,
    pieces: Vec<Piece>,
}

impl Deriver<'_> {
    /// Where the road is at `p` on a curve heading `dir`: Some(true) road on the left only,
    /// Some(false) road on the right only, None both or neither (no boundary), or outside the
    /// window, or a boundary already taken.
    fn classify(&self, p: V2, dir: V2) -> Option<bool> {
        if self.window.is_some_and(|w| w.distance(p) > w.radius) {
            return None;
        }
        let n = dir.perp() * (PROBE / dir.norm());
        let (l, r) = (self.drivable.contains(p + n), self.drivable.contains(p - n));
        if l == r {
            return None;
        }
        let along = if l { dir } else { -dir };
        (!self.emitted.covers(p, along)).then_some(l)
    }

    /// Sample a candidate curve (closed: its last point joins its first) and turn its boundary
    /// runs into pieces.
    fn candidate(&mut self, curve: &[V2], closed: bool) {
        let mut c = clean(curve);
        if closed && polygon_area(&c).abs() < 0.01 {
            return; // a junction drawn as a line (where edges meet end to end)
        }
        if closed && c.len() >= 3 {
            let first = c[0];
            c.push(first);
        }
        if c.len() < 2 {
            return;
        }
        let mut samples: Vec<Sample> = vec![];
        for w in c.windows(2) {
            let (a, b) = (w[0], w[1]);
            let k = ((b - a).norm() / STEP).ceil().max(1.0) as usize;
            for j in 0..k {
                let p = a + (b - a) * (j as f64 / k as f64);
                samples.push(Sample {
                    p,
                    dir: b - a,
                    road_left: self.classify(p, b - a),
                });
            }
        }
        let last = c[c.len() - 1];
        let dir = last - c[c.len() - 2];
        samples.push(Sample {
            p: last,
            dir,
            road_left: self.classify(last, dir),
        });
        if closed {
            // start at a sample off the boundary, so that no run is split at the closing point
            if let Some(k) = samples.iter().position(|s| s.road_left.is_none()) {
                samples.pop();
                samples.rotate_left(k);
                samples.push(samples[0]);
            }
        }
        let mut new_pieces: Vec<Piece> = vec![];
        let pts: Vec<V2> = samples.iter().map(|s| s.p).collect();
        let mut i = 0;
        while i < samples.len() {
            let Some(side) = samples[i].road_left else {
                i += 1;
                continue;
            };
            let mut j = i;
            while j + 1 < samples.len() && samples[j + 1].road_left == Some(side) {
                j += 1;
            }
            let mut piece: Vec<V2> = vec![];
            if i > 0 {
                piece.push(self.refine(samples[i - 1].p, samples[i].p, samples[i].dir, side));
            }
            piece.extend(pts[i..=j].iter().copied());
            if j + 1 < samples.len() {
                piece.push(self.refine(samples[j + 1].p, samples[j].p, samples[j].dir, side));
            }
            let before: Vec<V2> = pts[..i].iter().rev().copied().collect();
            let after: Vec<V2> = pts[j + 1..].to_vec();
            let (ahead, behind) = if side { (after, before) } else { (before, after) };
            if !side {
                piece.reverse();
            }
            new_pieces.push(Piece { pts: piece, ahead, behind });
            i = j + 1;
        }
        for p in new_pieces {
            self.emitted.add(&p.pts);
            self.pieces.push(p);
        }
    }

    /// The end of a boundary run between `out` (not on it) and `inside` (on it), by bisection;
    /// `dir` is the candidate curve's direction.
    fn refine(&self, mut out: V2, mut inside: V2, dir: V2, side: bool) -> V2 {
        for _ in 0..6 {
            let mid = (out + inside) * 0.5;
            if self.classify(mid, dir) == Some(side) {
                inside = mid;
            } else {
                out = mid;
            }
        }
        inside
    }
}

fn polygon_area(p: &[V2]) -> f64 {
    let n = p.len();
    0.5 * (0..n).map(|i| p[i].cross(p[(i + 1) % n])).sum::<f64>()
}

/// The first crossing of polyline `a` with polyline `b` (as points along `a`): `a` up to it.
fn run_to_crossing(a: &[V2], b: &[V2]) -> Option<(Vec<V2>, Vec<V2>)> {
    for i in 0..a.len().saturating_sub(1) {
        for j in 0..b.len().saturating_sub(1) {
            let (p, r, q, s) = (a[i], a[i + 1] - a[i], b[j], b[j + 1] - b[j]);
            let den = r.cross(s);
            if den.abs() < 1e-12 {
                continue;
            }
            let t = (q - p).cross(s) / den;
            let u = (q - p).cross(r) / den;
            if (-1e-9..=1.0 + 1e-9).contains(&t) && (-1e-9..=1.0 + 1e-9).contains(&u) {
                let x = p + r * t;
                let mut ra = a[..=i].to_vec();
                ra.push(x);
                let mut rb = b[..=j].to_vec();
                rb.push(x);
                return Some((ra, rb));
            }
        }
    }
    // curves that meet tangentially end to end (within rounding) meet at the first one's end
    let (ea, eb) = (a[a.len() - 1], b[b.len() - 1]);
    if (ea - eb).norm() <= JOIN {
        let mut rb = b.to_vec();
        let n = rb.len();
        rb[n - 1] = ea;
        return Some((a.to_vec(), rb));
    }
    None
}

/// Close the tips of slivers: where a piece ends and another starts within 3 probes of it (the
/// two sides of a strip too narrow to be seen by the probes, e.g. the gore between a ramp and the
/// main road), both run on along their curves to where those cross.
fn close_tips(pieces: &mut [Piece]) {
    const REACH: f64 = 60.0;
    let cut = |c: &[V2], from: V2| {
        let mut out = vec![from];
        let mut len = 0.0;
        for &p in c {
            len += (p - out[out.len() - 1]).norm();
            out.push(p);
            if len > REACH {
                break;
            }
        }
        out
    };
    for a in 0..pieces.len() {
        for b in 0..pieces.len() {
            if a == b {
                continue;
            }
            let (e, s) = (pieces[a].pts[pieces[a].pts.len() - 1], pieces[b].pts[0]);
            if (e - s).norm() > 3.0 * PROBE || (e - s).norm() <= JOIN {
                continue;
            }
            let ahead = cut(&pieces[a].ahead, e);
            let behind = cut(&pieces[b].behind, s);
            if let Some((ra, rb)) = run_to_crossing(&ahead, &behind) {
                pieces[a].pts.extend(ra.into_iter().skip(1));
                pieces[a].ahead.clear();
                let mut head: Vec<V2> = rb.into_iter().rev().collect();
                head.pop();
                head.extend(pieces[b].pts.iter().copied());
                pieces[b].pts = head;
                pieces[b].behind.clear();
            }
        }
    }
}

fn length(p: &[V2]) -> f64 {
    p.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Append `next` to `line` whose end it meets (within [`JOIN`]): at a corner both are cut back or
/// run on to where their end segments' lines cross, else the gap is bridged.
fn join(line: &mut Vec<V2>, next: Vec<V2>) {
    let (n, m) = (line.len(), next.len());
    if n >= 2 && m >= 2 {
        let (a, b, c, d) = (line[n - 2], line[n - 1], next[0], next[1]);
        let (r, s) = (b - a, d - c);
        let den = r.cross(s);
        if den.abs() > 1e-9 * r.norm() * s.norm() {
            let x = a + r * ((c - a).cross(s) / den);
            if (x - b).norm() <= 2.0 * JOIN && (x - c).norm() <= 2.0 * JOIN {
                line[n - 1] = x;
                line.extend(next.into_iter().skip(1));
                return;
            }
        }
    }
    let skip = usize::from((line[n - 1] - next[0]).norm() < 1e-9);
    line.extend(next.into_iter().skip(skip));
}

/// Join pieces end to start; a chain that comes back to its start is closed (last = first).
fn chain(mut pieces: Vec<Vec<V2>>) -> Vec<Vec<V2>> {
    let mut out = vec![];
    let mut used = vec![false; pieces.len()];
    let mut by_start: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let key = |p: V2| ((p.x / JOIN).round() as i64, (p.y / JOIN).round() as i64);
    for (i, p) in pieces.iter().enumerate() {
        by_start.entry(key(p[0])).or_default().push(i);
    }
    let find = |p: V2, used: &[bool], pieces: &[Vec<V2>]| -> Option<usize> {
        let (kx, ky) = key(p);
        (-1..=1)
            .flat_map(|dx| (-1..=1).map(move |dy| (kx + dx, ky + dy)))
            .filter_map(|k| by_start.get(&k))
            .flatten()
            .copied()
            .find(|&j| !used[j] && (pieces[j][0] - p).norm() <= JOIN)
    };
    for i in 0..pieces.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let mut line = std::mem::take(&mut pieces[i]);
        while let Some(j) = find(line[line.len() - 1], &used, &pieces) {
            used[j] = true;
            let next = std::mem::take(&mut pieces[j]);
            join(&mut line, next);
        }
        if line.len() > 2 && (line[line.len() - 1] - line[0]).norm() <= JOIN {
            let n = line.len();
            line[n - 1] = line[0];
        }
        out.push(line);
    }
    // pieces whose start met the end of a later chain: join those chains too
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for a in 0..out.len() {
            for b in 0..out.len() {
                if a != b && (out[a][out[a].len() - 1] - out[b][0]).norm() <= JOIN && out[a][0] != out[a][out[a].len() - 1] {
                    let tail = out.remove(b);
                    let a = if b < a { a - 1 } else { a };
                    join(&mut out[a], tail);
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    out
}

impl Net {
    /// The road of this network for vehicle class `vclass` (SUMO's, e.g. `passenger`), within
    /// `window` (the whole network when `None`): polylines around the drivable area, off the road
    /// on their right.
    pub fn road(&self, vclass: &str, window: Option<&RoadWindow>) -> Result<Road, RoadError> {
        if !super::VEHICLE_CLASSES.contains(&vclass) {
            return Err(RoadError::Invalid {
                path: self.path.display().to_string(),
                source: FieldError {
                    field: "vclass".into(),
                    value: format!("{vclass:?}"),
                    why: format!("not one of SUMO's vehicle classes ({})", super::VEHICLE_CLASSES.join(", ")),
                },
            });
        }
        let near = |pts: &[V2]| {
            let (lo, hi) = bbox(pts);
            window.is_none_or(|w| w.touches(lo, hi, 10.0))
        };
        let lanes: Vec<&NetLane> = self
            .lanes
            .iter()
            .filter(|l| l.allows(vclass) && l.kind == LaneKind::Normal && near(&l.shape))
            .collect();
        let walking: Vec<&NetLane> = self
            .lanes
            .iter()
            .filter(|l| l.kind == LaneKind::WalkingArea && l.shape.len() >= 3 && near(&l.shape))
            .collect();
        let dead_ends: Vec<&str> = self
            .junctions
            .iter()
            .filter(|j| j.kind == "dead_end")
            .map(|j| j.id.as_str())
            .collect();
        // dead ends are where the network stops, not curbs
        let junctions: Vec<&[V2]> = self
            .junctions
            .iter()
            .filter(|j| j.kind != "dead_end" && j.shape.len() >= 3 && near(&j.shape))
            .map(|j| j.shape.as_slice())
            .collect();
        let mut areas = vec![];
        for l in &lanes {
            lane_areas(l, &mut areas);
        }
        areas.extend(junctions.iter().map(|j| Area::Junction(j.to_vec())));
        areas.extend(walking.iter().map(|w| Area::Walking(w.shape.clone())));
        let mut d = Deriver {
            drivable: Drivable::new(areas),
            window,
            emitted: Emitted::default(),
            pieces: vec![],
        };
        // lanes first (the long edge borders), then junctions and walking areas
        {
            let kind = LaneKind::Normal;
            for l in &lanes {
                let s = clean(&l.shape);
                if s.len() < 2 {
                    continue;
                }
                let (left, right) = (offset(&s, 0.5 * l.width), offset(&s, -0.5 * l.width));
                d.candidate(&left, false);
                d.candidate(&right, false);
                // where a lane ends other than at the network's edge (a dropped lane)
                let dead = |j: &Option<String>| j.as_ref().is_some_and(|j| dead_ends.contains(&j.as_str()));
                if kind == LaneKind::Normal && !dead(&l.from) {
                    d.candidate(&[right[0], left[0]], false);
                }
                if kind == LaneKind::Normal && !dead(&l.to) {
                    d.candidate(&[left[left.len() - 1], right[right.len() - 1]], false);
                }
            }
            for j in &junctions {
                d.candidate(j, true);
            }
            for w in &walking {
                d.candidate(&w.shape, true);
            }
        }
        // slivers first (a short piece is a rounding artefact, e.g. the degenerate inner border
        // of a turn whose radius is half its width), then the tips of narrow strips
        d.pieces.retain(|p| length(&p.pts) >= MIN_LENGTH);
        close_tips(&mut d.pieces);
        let boundaries = chain(d.pieces.into_iter().map(|p| p.pts).collect())
            .into_iter()
            .filter(|p| p.len() >= 2 && length(p) >= MIN_LENGTH)
            .map(|p| Boundary::Polyline {
                points: crate::scene::simplify(&p, SIMPLIFY)
                    .iter()
                    .map(|q| [round(q.x), round(q.y)])
                    .collect(),
                offroad: Side::Right,
            })
            .collect();
        let name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().trim_end_matches(".net.xml").to_string())
            .unwrap_or_default();
        let mut road = Road::new(&name, boundaries)?;
        if let Some(l) = lanes.iter().find(|l| l.kind == LaneKind::Normal) {
            road.lane_width = l.width;
        }
        Ok(road)
    }
}

/// Coordinates to 0.1 mm (SUMO writes 0.01 m).
fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}
