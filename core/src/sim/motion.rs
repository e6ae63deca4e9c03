//! The plant in motion: the egos' and obstacles' states, integrated one control period at a
//! time under held inputs, with the collision checks at every sub-step and the paper's
//! termination rule. The closed loop and the offline bounds both step it, so they share one
//! plant, one collision test and one rule.

use super::collision::collisions;
use super::outcome::{EndReason, Outcome};
use super::policy::Plant;
use super::SimConfig;
use crate::geometry::{polygon_distance, Pose, V2};
use crate::model::{VehicleModel, NU};
use crate::scene::Obstacle;

/// The largest relative displacement (m) of any vehicle with respect to an ego between two
/// collision checks. At the study's speeds (≤ 65 m/s relative, T = 0.05 s) the default 10
/// sub-steps already keep below it; faster vehicles get more sub-steps.
pub const SWEEP_STEP: f64 = 0.5;

/// What ended a control period.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Event {
    /// Collisions at one sub-step: (ego, its collision outcome) for every ego in one.
    Collision(Vec<(usize, Outcome)>),
    /// The paper's rule ended the run without collision (or the time limit).
    Settled(EndReason),
}

/// The plant between two control periods.
#[derive(Clone, Debug)]
pub(crate) struct Motion<'a> {
    plant: &'a Plant,
    cfg: &'a SimConfig,
    /// scenario index of each obstacle
    ids: &'a [usize],
    pub z: Vec<Vec<f64>>,
    pub obstacles: Vec<Obstacle>,
    pub t: f64,
    /// ego–obstacle and ego–ego distances at `t`
    pub d: Vec<Vec<f64>>,
    pub de: Vec<f64>,
    last_decrease: f64,
}

impl<'a> Motion<'a> {
    /// The plant at t = 0, or the collisions it starts in.
    pub fn start(
        plant: &'a Plant,
        cfg: &'a SimConfig,
        egos: &[Vec<f64>],
        obstacles: &[Obstacle],
        ids: &'a [usize],
    ) -> Result<Self, Vec<(usize, Outcome)>> {
        let z = egos.to_vec();
        let hits = collisions(0.0, &z, obstacles, ids, plant);
        if !hits.is_empty() {
            return Err(hits);
        }
        let (d, de) = distances(plant, cfg, &z, obstacles);
        Ok(Motion {
            plant,
            cfg,
            ids,
            z,
            obstacles: obstacles.to_vec(),
            t: 0.0,
            d,
            de,
            last_decrease: 0.0,
        })
    }

    /// The obstacles' inputs from now on: `schedule(t, id)` of each (None keeps them).
    pub fn schedule(&mut self, schedule: &dyn Fn(f64, usize) -> Option<[f64; 2]>) {
        for (o, &id) in self.obstacles.iter_mut().zip(self.ids) {
            if let Some(u) = schedule(self.t, id) {
                o.inputs = u;
            }
        }
    }

    /// One control period under the egos' inputs `u`: None while the run goes on.
    pub fn period(&mut self, u: &[[f64; NU]]) -> Option<Event> {
        let (plant, dt) = (self.plant, self.plant.dt);
        let substeps = swept_substeps(plant, &self.z, u, &self.obstacles, dt, self.cfg.substeps.max(1));
        let h = dt / substeps as f64;
        for s in 0..substeps {
            for (ze, ue) in self.z.iter_mut().zip(u) {
                plant.model.rk4(ze, ue, h, 1);
            }
            for o in self.obstacles.iter_mut() {
                o.advance(h, 1);
            }
            let ts = self.t + (s + 1) as f64 * h;
            let hits = collisions(ts, &self.z, &self.obstacles, self.ids, plant);
            if !hits.is_empty() {
                self.t = ts;
                return Some(Event::Collision(hits));
            }
        }
        self.t += dt;
        let (d, de) = distances(plant, self.cfg, &self.z, &self.obstacles);
        let eps = self.cfg.eps;
        let dec = d.iter().flatten().zip(self.d.iter().flatten()).any(|(a, b)| *a < *b - eps)
            || de.iter().zip(&self.de).any(|(a, b)| *a < *b - eps);
        if dec {
            self.last_decrease = self.t;
        }
        self.d = d;
        self.de = de;
        if self.t - self.last_decrease >= self.cfg.hold - 1e-9 {
            Some(Event::Settled(EndReason::DistancesNonDecreasing))
        } else if self.t >= self.cfg.t_max - 1e-9 {
            Some(Event::Settled(EndReason::TimeLimit))
        } else {
            None
        }
    }

    /// Whether the time limit is reached.
    pub fn at_time_limit(&self) -> bool {
        self.t >= self.cfg.t_max - 1e-9
    }
}

/// Sub-steps of the coming period: at least `min`, and enough that no vehicle moves by more
/// than [`SWEEP_STEP`] relative to an ego between two checks (speed bounds of the period: the
/// egos' velocity and yaw rate at the start, the obstacles' speed after a period of their
/// acceleration, rotation of the corners about the centre).
pub(crate) fn swept_substeps(plant: &Plant, z: &[Vec<f64>], u: &[[f64; NU]], obstacles: &[Obstacle], dt: f64, min: usize) -> usize {
    let radius = |l: f64, w: f64| 0.5 * l.hypot(w);
    let mut ego_v: f64 = 0.0;
    for (ze, ue) in z.iter().zip(u) {
        let mut dz = vec![0.0; ze.len()];
        plant.model.f(ze, ue, &mut dz);
        let v = dz[0].hypot(dz[1]) + dz[2].abs() * radius(plant.body.length, plant.body.width);
        ego_v = ego_v.max(v);
    }
    let mut obs_v: f64 = 0.0;
    for o in obstacles {
        let v = o.state[3].abs() + o.inputs[1].abs() * dt + o.inputs[0].abs() * radius(o.length, o.width);
        obs_v = obs_v.max(v);
    }
    // relative to an ego: the other egos move like it, obstacles and the road as they do
    let v_rel = if z.len() > 1 { 2.0 * ego_v } else { ego_v } + obs_v;
    let need = (v_rel * dt / SWEEP_STEP).ceil();
    if need.is_finite() && need > min as f64 {
        need.min(1e6) as usize
    } else {
        min
    }
}

/// Distances of every ego to every obstacle (and then to every road boundary, with
/// `cfg.hold_includes_road`), and between the egos (pairs in order).
fn distances(plant: &Plant, cfg: &SimConfig, z: &[Vec<f64>], obs: &[Obstacle]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let c: Vec<[V2; 4]> = z.iter().map(|s| plant.body.obb(Pose::new(s[0], s[1], s[2])).corners()).collect();
    let d = c
        .iter()
        .map(|ce| {
            let to_obstacles = obs.iter().map(|o| polygon_distance(ce, &o.corners()));
            let to_road = cfg.hold_includes_road.then(|| plant.road.boundary_distances(ce));
            to_obstacles.chain(to_road.into_iter().flatten()).collect()
        })
        .collect();
    let mut de = vec![];
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            de.push(polygon_distance(&c[i], &c[j]));
        }
    }
    (d, de)
}
