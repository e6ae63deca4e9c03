//! The predicted first contact of a plan, located by sub-stepping: the egos follow the plant
//! model (RK4) at `contact_step` under the plan's held inputs, the obstacles their current
//! inputs, and every sub-step is checked with the closed loop's own contact query
//! ([`crate::scene::ego_contact`]). The coarse stages of the MPC (one per control period, 0.6–1.5
//! m of travel) cannot say where a contact happens; this can.

use crate::geometry::{polygon_distance, Contact, Pose, V2};
use crate::model::{AnyModel, VehicleModel, NU, NX_MAX};
use crate::scene::{ego_contact, EgoBody, Obstacle, Road, Touched};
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
    /// per sub-step j (from t = 0), the obstacles' corners and velocities (Ẋ, Ẏ)
    track: Vec<([V2; 4], [f64; 2])>,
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

    /// The obstacles' corners and velocities at sub-step `j` of `h` s (computed on first use).
    fn obstacles_at(&mut self, s: &Scenery, j: usize, h: f64) -> &[([V2; 4], [f64; 2])] {
        let m = s.obstacles.len();
        if self.track.is_empty() {
            self.obs.clear();
            self.obs.extend_from_slice(s.obstacles);
            self.track.extend(self.obs.iter().map(snapshot));
        }
        while self.track.len() < (j + 1) * m {
            for o in self.obs.iter_mut() {
                o.advance(h, 1);
            }
            self.track.extend(self.obs.iter().map(snapshot));
        }
        &self.track[j * m..(j + 1) * m]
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
                if self.check(s, 0, h, plan, n, out) {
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
                if self.check(s, k * sub + i + 1, h, &plan[k..], n, out) {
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
    #[allow(clippy::too_many_arguments)]
    fn check(&mut self, s: &Scenery, j: usize, h: f64, u: &[[f64; NU]], n: usize, out: &mut [Option<PredictedContact>]) -> bool {
        let nx = s.model.nx();
        let ne = out.len();
        let t = j as f64 * h;
        let z = std::mem::take(&mut self.z);
        let obstacles = self.obstacles_at(s, j, h);
        for e in 0..ne {
            if out[e].is_some() {
                continue;
            }
            let ze = &z[e * nx..(e + 1) * nx];
            let pose = Pose::new(ze[0], ze[1], ze[2]);
            let ego_v = || velocity(s.model, ze, &u[e * n]);
            if let Some(c) = ego_contact(s.body, pose, obstacles.iter().map(|o| o.0), s.road) {
                let (with, other_v) = match c.with {
                    Touched::Obstacle(i) => (ContactWith::Obstacle { index: i }, obstacles[i].1),
                    Touched::Road(i) => (ContactWith::Road { index: i }, [0.0, 0.0]),
                };
                out[e] = Some(predicted(s.body, pose, t, with, &c.contact, c.driver_zone, ego_v(), other_v));
                continue;
            }
            // the other egos
            let ego = s.body.obb(pose).corners();
            for f in (0..ne).filter(|&f| f != e) {
                let zf = &z[f * nx..(f + 1) * nx];
                let other = s.body.obb(Pose::new(zf[0], zf[1], zf[2])).corners();
                if let Some(c) = Contact::between(&ego, &other) {
                    let dz = c.touches(&s.body.driver_zone(pose));
                    let other_v = velocity(s.model, zf, &u[f * n]);
                    out[e] = Some(predicted(s.body, pose, t, ContactWith::Ego { index: f }, &c, dz, ego_v(), other_v));
                    break;
                }
            }
        }
        self.z = z;
        out.iter().all(|c| c.is_some())
    }
}

/// An obstacle's corners and world velocity.
fn snapshot(o: &Obstacle) -> ([V2; 4], [f64; 2]) {
    (o.corners(), [o.state[3] * o.state[2].cos(), o.state[3] * o.state[2].sin()])
}

/// World velocity (Ẋ, Ẏ) of a vehicle of `model` in state `z` under `u`.
fn velocity(model: &AnyModel, z: &[f64], u: &[f64; NU]) -> [f64; 2] {
    let mut dz = [0.0; NX_MAX];
    model.f(z, u, &mut dz[..z.len()]);
    [dz[0], dz[1]]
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
        relative_speed: (v[0] - other_v[0]).hypot(v[1] - other_v[1]),
        driver_zone,
        zone_distance,
    }
}
