//! The predicted first contact of a plan, located by sub-stepping: the egos follow the plant
//! model (RK4) at `contact_step` under the plan's held inputs, the obstacles their current
//! inputs, and every sub-step is checked with the closed loop's own contact query
//! ([`crate::scene::ego_contact`]). The coarse stages of the MPC (one per control period, 0.6–1.5
//! m of travel) cannot say where a contact happens; this can.

use crate::geometry::obb::project;
use crate::geometry::{polygon_distance, relative_speed, Contact, Pose, V2};
use crate::model::{AnyModel, VehicleModel, NU};
use crate::scene::{ego_contact_of, EgoBody, Obstacle, Road, Touched};
use serde::{Deserialize, Serialize};

/// What a predicted contact is with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ContactWith {
    /// An obstacle, by its index in the obstacles given to the controller.
    Obstacle { index: usize },
    /// A road boundary, by index in the road file.
    Road { index: usize },
    /// Another ego of the same controller.
    Ego { index: usize },
}

/// The first contact of one ego's predicted motion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictedContact {
    /// Time from now (s).
    pub t: f64,
    pub with: ContactWith,
    /// Centroid of the contact region in the ego's body frame (x forward, y left; m).
    pub point: [f64; 2],
    /// Speed of the ego relative to what it hits (m/s; the ego's own speed for the road).
    pub relative_speed: f64,
    /// Whether the contact region touches the driver zone.
    pub driver_zone: bool,
    /// Distance from the contact region to the driver zone (m; 0 when it touches).
    pub zone_distance: f64,
}

/// What the locator needs to know of the scene.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scenery<'a> {
    pub model: &'a AnyModel,
    pub body: &'a EgoBody,
    pub road: &'a Road,
    pub obstacles: &'a [Obstacle],
    /// control period of the plan (s)
    pub dt: f64,
    /// sub-step of the rollout (s)
    pub step: f64,
}

/// Buffers of the locator (reused between calls), and the obstacles' sub-stepped motion, the
/// same for every plan of one control step: computed once, as far as a rollout needs it.
#[derive(Clone, Debug, Default)]
pub(crate) struct Locator {
    z: Vec<f64>,
    /// the obstacles at the last sub-step of `track`
    obs: Vec<Obstacle>,
    /// per sub-step j (from t = 0), the obstacles' corners, velocities (Ẋ, Ẏ) and frames
    track: Vec<Snapshot>,
    /// per ego and obstacle, a lower bound of their distance at the last check of this rollout
    /// (m; 0 when unknown): a check skips the obstacles still clear by more than
    /// [`CLEAR_MARGIN`] (the separating-axis test would find no contact)
    clear: Vec<f64>,
    /// per ego, a lower bound of its distance from the road's off-road regions at the last
    /// check ([`Road::clearance`], less how far it moved since)
    road_clear: Vec<f64>,
    /// the egos' corners at the last check of this rollout
    corners: Vec<[V2; 4]>,
    /// the sub-step of the last check of this rollout
    checked: Option<usize>,
    /// the obstacles a check tests (by index)
    near: Vec<usize>,
    /// this step's rollouts (the first `used`), for plans that share their first periods
    memo: Vec<Rollout>,
    used: usize,
}

/// A rollout of this step: its plan; at the start of each period it reached (after that
/// instant's check found no contact for some ego), the egos' states and the contacts found so
/// far; and its result.
#[derive(Clone, Debug, Default)]
struct Rollout {
    plan: Vec<[f64; NU]>,
    z: Vec<f64>,
    found: Vec<Option<PredictedContact>>,
    periods: usize,
    out: Vec<Option<PredictedContact>>,
}

impl Rollout {
    fn snapshot(&mut self, z: &[f64], out: &[Option<PredictedContact>]) {
        self.z.extend_from_slice(z);
        self.found.extend_from_slice(out);
        self.periods += 1;
    }
}

/// How many first periods the stacked plans `a` and `b` (`ne` egos of `n` periods) share.
fn shared_periods(a: &[[f64; NU]], b: &[[f64; NU]], n: usize, ne: usize) -> usize {
    (0..n).take_while(|&k| (0..ne).all(|e| a[e * n + k] == b[e * n + k])).count()
}

impl Locator {
    /// Forget the obstacles' motion and the rollouts: the next rollout starts from
    /// `Scenery::obstacles`. Call it when the obstacles, the states or the periods change (at
    /// each control step).
    pub fn forget(&mut self) {
        self.track.clear();
        self.used = 0;
    }

    /// Compute the obstacles' corners, velocities and motion up to sub-step `j` of `h` s (on
    /// first use): they are `track[j·m..(j + 1)·m]`.
    fn track_to(&mut self, s: &Scenery, j: usize, h: f64) {
        let m = s.obstacles.len();
        if self.track.is_empty() {
            self.obs.clear();
            self.obs.extend_from_slice(s.obstacles);
            self.track.extend(self.obs.iter().map(snapshot));
        }
        while self.track.len() < (j + 1) * m {
            for o in self.obs.iter_mut() {
                o.advance(h, 1);
                self.track.push(snapshot(o));
            }
        }
    }

    /// The first contact of each of the K egos (initial states `x0`, `nx` each) under the
    /// stacked plan `plan` (ego e's input k at `e·N + k`) over its N periods; None for an ego
    /// without contact on the horizon. The rollout stops once every ego has its contact. A plan
    /// that shares its first periods with an earlier rollout of this step (since
    /// [`Locator::forget`]) starts where that one was at the end of them: the same states, the
    /// same result, fewer sub-steps.
    pub fn first_contacts(&mut self, s: &Scenery, x0: &[f64], plan: &[[f64; NU]], out: &mut [Option<PredictedContact>]) {
        let nx = s.model.nx();
        let ne = x0.len() / nx;
        let n = plan.len() / ne;
        let sub = ((s.dt / s.step).round() as usize).max(1);
        let h = s.dt / sub as f64;
        // the earlier rollout sharing the most periods, and where this one starts
        let (from, shared) = self.memo[..self.used]
            .iter()
            .enumerate()
            .map(|(i, r)| (i, shared_periods(&r.plan, plan, n, ne)))
            .max_by_key(|&(i, k)| (k, std::cmp::Reverse(i)))
            .filter(|&(_, k)| k > 0)
            .unzip();
        if self.memo.len() == self.used {
            self.memo.push(Rollout::default());
        }
        let mut r = std::mem::take(&mut self.memo[self.used]);
        self.checked = None;
        r.plan.clear();
        r.plan.extend_from_slice(plan);
        r.z.clear();
        r.found.clear();
        r.periods = 0;
        let start = match (from, shared) {
            (Some(i), Some(k)) => {
                let p = &self.memo[i];
                if p.periods <= k {
                    // it ended within the shared periods: so does this one
                    out.copy_from_slice(&p.out);
                    r.out.clear();
                    r.out.extend_from_slice(out);
                    r.periods = p.periods;
                    r.z.extend_from_slice(&p.z);
                    r.found.extend_from_slice(&p.found);
                    self.keep(r);
                    return;
                }
                r.z.extend_from_slice(&p.z[..(k + 1) * ne * nx]);
                r.found.extend_from_slice(&p.found[..(k + 1) * ne]);
                r.periods = k + 1;
                self.z.clear();
                self.z.extend_from_slice(&p.z[k * ne * nx..(k + 1) * ne * nx]);
                out.copy_from_slice(&p.found[k * ne..(k + 1) * ne]);
                k
            }
            _ => {
                self.z.clear();
                self.z.extend_from_slice(x0);
                out.fill(None);
                if self.check(s, 0, h, out) {
                    r.out.clear();
                    r.out.extend_from_slice(out);
                    self.keep(r);
                    return;
                }
                r.snapshot(&self.z, out);
                0
            }
        };
        'periods: for k in start..n {
            for i in 0..sub {
                for e in 0..ne {
                    if out[e].is_none() {
                        s.model.rk4(&mut self.z[e * nx..(e + 1) * nx], &plan[e * n + k], h, 1);
                    }
                }
                if self.check(s, k * sub + i + 1, h, out) {
                    break 'periods;
                }
            }
            r.snapshot(&self.z, out);
        }
        r.out.clear();
        r.out.extend_from_slice(out);
        self.keep(r);
    }

    /// Remember rollout `r` for the rest of this step.
    fn keep(&mut self, r: Rollout) {
        self.memo[self.used] = r;
        self.used += 1;
    }

    /// Record the contacts at sub-step j (time j·h) of the egos without one yet; true when all
    /// have one. `u` holds the inputs in force (ego e's at `e·N`), for the relative speed.
    ///
    /// The same contacts as [`crate::scene::ego_contact`] with every obstacle and the road,
    /// faster: an obstacle whose distance from the ego was at least `d` at the last check, less
    /// how far any point of the ego moved since relative to the obstacle ([`relative_move`]: in
    /// the obstacle's frame the ego's motion is rigid and moves no point farther than its
    /// farthest corner), is still clear when that exceeds [`CLEAR_MARGIN`], and is not tested;
    /// so is the road by its [`Road::clearance`] less how far the ego moved.
    fn check(&mut self, s: &Scenery, j: usize, h: f64, out: &mut [Option<PredictedContact>]) -> bool {
        let nx = s.model.nx();
        let ne = out.len();
        let m = s.obstacles.len();
        let t = j as f64 * h;
        self.track_to(s, j, h);
        let obstacles = &self.track[j * m..(j + 1) * m];
        let consecutive = j > 0 && self.checked == Some(j - 1);
        self.checked = Some(j);
        self.clear.resize(ne * m, 0.0);
        self.road_clear.resize(ne, 0.0);
        self.corners.resize(ne, [V2 { x: 0.0, y: 0.0 }; 4]);
        let z = &self.z;
        for e in 0..ne {
            if out[e].is_some() {
                continue;
            }
            let ze = &z[e * nx..(e + 1) * nx];
            let pose = Pose::new(ze[0], ze[1], ze[2]);
            let ego_v = || s.model.velocity(ze);
            let ego = s.body.obb(pose).corners();
            let clear = &mut self.clear[e * m..(e + 1) * m];
            let road_clear = &mut self.road_clear[e];
            if consecutive {
                let before = &self.track[(j - 1) * m..j * m];
                for ((c, o), b) in clear.iter_mut().zip(obstacles).zip(before) {
                    *c -= relative_move(&self.corners[e], &ego, b, o);
                }
                *road_clear -= farthest_move(&self.corners[e], &ego);
            } else {
                clear.fill(0.0);
                *road_clear = 0.0;
            }
            self.corners[e] = ego;
            self.near.clear();
            self.near.extend((0..m).filter(|&i| clear[i] <= CLEAR_MARGIN));
            let near = &self.near;
            let road = (*road_clear <= CLEAR_MARGIN).then_some(s.road);
            let hit = if near.is_empty() && road.is_none() {
                None
            } else {
                ego_contact_of(s.body, pose, &ego, near.iter().map(|&i| obstacles[i].corners), road)
            };
            if let Some(c) = hit {
                let (with, other_v) = match c.with {
                    Touched::Obstacle(k) => (ContactWith::Obstacle { index: near[k] }, obstacles[near[k]].velocity),
                    Touched::Road(i) => (ContactWith::Road { index: i }, [0.0, 0.0]),
                };
                out[e] = Some(predicted(s.body, pose, t, with, &c.contact, c.driver_zone, ego_v(), other_v));
                continue;
            }
            for &i in near {
                clear[i] = separation(&ego, &obstacles[i].corners);
            }
            if road.is_some() {
                *road_clear = s.road.clearance(&ego);
            }
            // the other egos
            for f in (0..ne).filter(|&f| f != e) {
                let zf = &z[f * nx..(f + 1) * nx];
                let other = s.body.obb(Pose::new(zf[0], zf[1], zf[2])).corners();
                if let Some(c) = Contact::between(&ego, &other) {
                    let dz = c.touches(&s.body.driver_zone(pose));
                    let other_v = s.model.velocity(zf);
                    out[e] = Some(predicted(s.body, pose, t, ContactWith::Ego { index: f }, &c, dz, ego_v(), other_v));
                    break;
                }
            }
        }
        out.iter().all(|c| c.is_some())
    }
}

/// A skipped obstacle is clear of the ego by more than this (m): far above the rounding of the
/// separating-axis test at road coordinates (~1e-13 m), so skipping never changes a result.
pub(crate) const CLEAR_MARGIN: f64 = 1e-6;

/// One obstacle at one sub-step.
#[derive(Clone, Copy, Debug)]
struct Snapshot {
    corners: [V2; 4],
    /// world velocity (Ẋ, Ẏ)
    velocity: [f64; 2],
    /// its frame: the centre and the unit direction of its first side (of its second when the
    /// first has no length)
    centre: V2,
    dir: V2,
}

/// How far the farthest-moving point of a rectangle moved from corners `a` to `b`: the
/// displacement of a rigid motion is affine in the point, so its length is largest at a corner.
fn farthest_move(a: &[V2; 4], b: &[V2; 4]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (*q - *p).norm2()).fold(0.0, f64::max).sqrt()
}

/// A lower bound of the distance between two separated rectangles (m): the larger of their
/// bounding circles' gap and the widest gap of their projections on their four side
/// directions (any axis's gap is a lower bound; these are the separating axes' candidates).
fn separation(a: &[V2; 4], b: &[V2; 4]) -> f64 {
    let circle = |p: &[V2; 4]| ((p[0] + p[2]) * 0.5, 0.5 * (p[2] - p[0]).norm());
    let ((ca, ra), (cb, rb)) = (circle(a), circle(b));
    let gap = (ca - cb).norm() - ra - rb;
    if gap > 0.0 {
        return gap;
    }
    let mut best = 0.0f64;
    for axis in [a[1] - a[0], a[2] - a[1], b[1] - b[0], b[2] - b[1]] {
        let len = axis.norm();
        if len <= 1e-12 {
            continue;
        }
        let axis = axis * (1.0 / len);
        let ((alo, ahi), (blo, bhi)) = (project(a, axis), project(b, axis));
        best = best.max(blo - ahi).max(alo - bhi);
    }
    best
}

/// An obstacle's corners, world velocity and frame.
fn snapshot(o: &Obstacle) -> Snapshot {
    Snapshot::new(o.corners(), o.velocity())
}

impl Snapshot {
    fn new(corners: [V2; 4], velocity: [f64; 2]) -> Self {
        let c = corners;
        let side = if (c[1] - c[0]).norm() > 1e-9 { c[1] - c[0] } else { c[2] - c[1] };
        let len = side.norm();
        Snapshot {
            corners,
            velocity,
            centre: (c[0] + c[2]) * 0.5,
            dir: if len > 0.0 { side * (1.0 / len) } else { V2 { x: 1.0, y: 0.0 } },
        }
    }
}

/// How far the farthest-moving point of the ego (corners `a` then `b`) moved relative to an
/// obstacle (`p` then `q`): the ego's motion seen in the obstacle's frame, a rigid motion, so
/// its largest displacement is at a corner, and their distance shrank by at most that. Two cars
/// driving side by side move little relative to each other however fast they drive.
fn relative_move(a: &[V2; 4], b: &[V2; 4], p: &Snapshot, q: &Snapshot) -> f64 {
    // the obstacle's rotation from p to q, undone: y ↦ R(−Δψ)(y − q.centre) + p.centre
    let (c, s) = (p.dir.dot(q.dir), p.dir.cross(q.dir));
    let back = |y: V2| {
        let d = y - q.centre;
        V2 {
            x: p.centre.x + c * d.x + s * d.y,
            y: p.centre.y - s * d.x + c * d.y,
        }
    };
    a.iter().zip(b).map(|(&u, &v)| (back(v) - u).norm2()).fold(0.0, f64::max).sqrt()
}

#[allow(clippy::too_many_arguments)]
fn predicted(
    body: &EgoBody,
    pose: Pose,
    t: f64,
    with: ContactWith,
    c: &Contact,
    driver_zone: bool,
    v: [f64; 2],
    other_v: [f64; 2],
) -> PredictedContact {
    let (s, co) = (pose.psi.sin(), pose.psi.cos());
    let (dx, dy) = (c.centroid[0] - pose.x, c.centroid[1] - pose.y);
    let zone_distance = if driver_zone {
        0.0
    } else {
        polygon_distance(&c.region, &body.driver_zone(pose))
    };
    PredictedContact {
        t,
        with,
        point: [co * dx + s * dy, -s * dx + co * dy],
        relative_speed: relative_speed(v, other_v),
        driver_zone,
        zone_distance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Obb, Pose};
    use crate::rng::Rng;

    /// A pose anywhere near the origin, heading any way.
    fn pose(rng: &mut Rng) -> Pose {
        Pose::new(rng.range(-8.0, 8.0), rng.range(-4.0, 4.0), rng.range(-3.2, 3.2))
    }

    /// Two rectangles that both move rigidly get closer by at most the ego's `relative_move`,
    /// and a common translation (cars side by side at the same speed) is no relative move.
    #[test]
    fn relative_move_bounds_how_much_closer_two_moving_rectangles_get() {
        let mut rng = Rng::new(11);
        let mut closer = 0;
        for _ in 0..2000 {
            let (pa, pb) = (pose(&mut rng), pose(&mut rng));
            let (la, wa, lb, wb) = (rng.range(0.5, 5.0), rng.range(0.5, 2.0), rng.range(0.5, 5.0), rng.range(0.0, 2.0));
            let step =
                |p: Pose, rng: &mut Rng| Pose::new(p.x + rng.range(-1.0, 1.0), p.y + rng.range(-1.0, 1.0), p.psi + rng.range(-0.5, 0.5));
            let (qa, qb) = (step(pa, &mut rng), step(pb, &mut rng));
            let rect = |p: Pose, l: f64, w: f64| Obb::new(p, l, w).corners();
            let (a, b) = (rect(pa, la, wa), rect(qa, la, wa));
            let (p, q) = (Snapshot::new(rect(pb, lb, wb), [0.0; 2]), Snapshot::new(rect(qb, lb, wb), [0.0; 2]));
            let m = relative_move(&a, &b, &p, &q);
            let (before, after) = (polygon_distance(&a, &p.corners), polygon_distance(&b, &q.corners));
            assert!(after >= before - m - 1e-9, "distance {before} -> {after}, relative move {m}");
            if after < before {
                closer += 1;
            }
            // the same translation for both
            let (dx, dy) = (rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
            let shift = |p: Pose| Pose::new(p.x + dx, p.y + dy, p.psi);
            let q = Snapshot::new(rect(shift(pb), lb, wb), [0.0; 2]);
            assert!(relative_move(&a, &rect(shift(pa), la, wa), &p, &q) < 1e-9);
        }
        assert!(closer > 500, "{closer}");
    }

    /// The skipping bounds hold: `separation` never exceeds the rectangles' distance, and
    /// `farthest_move` is the largest displacement of any point of a rigidly moved rectangle.
    #[test]
    fn separation_and_farthest_move_are_bounds() {
        let mut rng = Rng::new(5);
        let mut apart = 0;
        for _ in 0..2000 {
            let a = Obb::new(pose(&mut rng), rng.range(0.5, 5.0), rng.range(0.5, 2.0)).corners();
            let b = Obb::new(pose(&mut rng), rng.range(0.5, 5.0), rng.range(0.5, 2.0)).corners();
            let d = polygon_distance(&a, &b);
            let s = separation(&a, &b);
            assert!(s <= d + 1e-12, "separation {s} > distance {d}");
            if d > 0.0 {
                apart += 1;
            }
            // a rigid motion of `a`: any point's displacement is at most the farthest corner's
            let (dx, dy, dpsi) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-0.5, 0.5));
            let moved_pose = |p: V2| {
                let c = (a[0] + a[2]) * 0.5;
                let (sn, cs) = dpsi.sin_cos();
                let r = p - c;
                V2 {
                    x: c.x + dx + cs * r.x - sn * r.y,
                    y: c.y + dy + sn * r.x + cs * r.y,
                }
            };
            let m = farthest_move(&a, &a.map(moved_pose));
            for _ in 0..5 {
                let (u, v) = (rng.range(0.0, 1.0), rng.range(0.0, 1.0));
                let p = a[0] + (a[1] - a[0]) * u + (a[3] - a[0]) * v;
                assert!((moved_pose(p) - p).norm() <= m + 1e-12);
            }
        }
        assert!(apart > 500, "{apart}");
    }
}
