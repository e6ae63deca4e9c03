//! Closed-loop simulation: the MPC plans every control period T, the plant integrates the
//! same model with finer RK4 sub-steps (inputs held), obstacles follow their known inputs,
//! and collisions are detected at every sub-step.
//!
//! Termination (paper section III.A): the run ends when the distances from the ego to all
//! obstacles have stopped decreasing — here: none decreased over the last `hold` seconds — or
//! at a collision, or at `t_max`.

pub mod bound;
mod config;

pub use config::SimConfig;

use crate::geometry::obb::{area, clip_convex, overlaps};
use crate::geometry::{Pose, V2};
use crate::model::{AnyModel, VehicleModel};
use crate::mpc::{Controller, MpcError, StepOutput};
use crate::scene::{EgoBody, Obstacle, Road};
use serde::{Deserialize, Serialize};

/// What the ego hit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Hit {
    /// Obstacle by index in the scenario.
    Obstacle { index: usize },
    /// A road boundary by index in the road file (road departure).
    Road { index: usize },
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum Outcome {
    /// No collision until the distances to all obstacles stopped decreasing.
    Success { t_end: f64, reason: EndReason },
    /// A collision.
    Collision {
        t: f64,
        with: Hit,
        /// Whether the contact region touches the driver zone.
        driver_zone: bool,
        /// Centroid of the contact region (world, m).
        contact: [f64; 2],
        /// Speed of the ego at impact (m/s).
        ego_speed: f64,
    },
}

impl Outcome {
    pub fn is_success(&self) -> bool {
        matches!(self, Outcome::Success { .. })
    }
    pub fn driver_hit(&self) -> bool {
        matches!(self, Outcome::Collision { driver_zone: true, .. })
    }
    /// One line for humans.
    pub fn summary(&self) -> String {
        match self {
            Outcome::Success { t_end, reason } => format!("success (no collision; ended at t = {t_end:.2} s: {reason})"),
            Outcome::Collision {
                t,
                with,
                driver_zone,
                contact,
                ego_speed,
            } => {
                let w = match with {
                    Hit::Obstacle { index } => format!("obstacle {index}"),
                    Hit::Road { index } => format!("road boundary {index}"),
                };
                format!(
                    "collision with {w} at t = {t:.2} s, contact at ({:.2}, {:.2}), ego speed {ego_speed:.1} m/s, driver zone {}",
                    contact[0],
                    contact[1],
                    if *driver_zone { "HIT" } else { "not hit" }
                )
            }
        }
    }
}

/// Why a successful run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// The paper's criterion: distances to all obstacles non-decreasing.
    DistancesNonDecreasing,
    /// The time limit.
    TimeLimit,
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EndReason::DistancesNonDecreasing => "distances to all obstacles non-decreasing",
            EndReason::TimeLimit => "time limit",
        })
    }
}

/// One control period of the run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    /// Ego state at t.
    pub ego: Vec<f64>,
    /// Input applied over [t, t + T).
    pub u: [f64; 2],
    /// Obstacle states [X, Y, ψ, u] at t.
    pub obstacles: Vec<[f64; 4]>,
    /// Distances from the ego to each obstacle at t (m; 0 when overlapping).
    pub distances: Vec<f64>,
    pub energy_next: f64,
    pub status: crate::mpc::SolveStatus,
    pub iterations: usize,
    pub solve_time: f64,
    pub predicted_collision: bool,
}

/// A finished run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunResult {
    pub outcome: Outcome,
    pub samples: Vec<Sample>,
    /// Final ego state and obstacle states (at the end or at the collision).
    pub final_ego: Vec<f64>,
    pub final_obstacles: Vec<[f64; 4]>,
    pub dt: f64,
}

impl RunResult {
    /// Solve times of all steps (s).
    pub fn solve_times(&self) -> Vec<f64> {
        self.samples.iter().map(|s| s.solve_time).collect()
    }
}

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

fn centroid(poly: &[V2]) -> [f64; 2] {
    let n = poly.len().max(1) as f64;
    let (sx, sy) = poly.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
    [sx / n, sy / n]
}

/// Collision check of the ego at `z` against obstacles and road. Returns the hit, the
/// contact region's centroid and whether the region touches the driver zone.
pub fn check_collision(z: &[f64], obstacles: &[Obstacle], body: &EgoBody, road: &Road) -> Option<(Hit, [f64; 2], bool)> {
    let pose = Pose::new(z[0], z[1], z[2]);
    let ego = body.obb(pose).corners();
    let dz = body.driver_zone(pose);
    for (i, o) in obstacles.iter().enumerate() {
        let oc = o.corners();
        if overlaps(&ego, &oc) {
            let region = clip_convex(&ego, &oc);
            let touches = !region.is_empty() && (area(&clip_convex(&region, &dz)).abs() > 0.0 || region_touches(&region, &dz));
            return Some((Hit::Obstacle { index: i }, centroid(&region), touches));
        }
    }
    let regions = road.offroad_regions(&ego);
    if let Some(region) = regions.first() {
        let index = road_index_of(road, &ego).unwrap_or(0);
        let touches = area(&clip_convex(region, &dz)).abs() > 0.0 || region_touches(region, &dz);
        return Some((Hit::Road { index }, centroid(region), touches));
    }
    None
}

/// A tiny contact region may have zero clipped area with the zone and still touch it.
fn region_touches(region: &[V2], zone: &[V2]) -> bool {
    region.len() >= 3 && overlaps(region, zone)
}

fn road_index_of(road: &Road, ego: &[V2; 4]) -> Option<usize> {
    // the first boundary whose single-boundary road sees the ego off-road
    for (i, b) in road.boundaries.iter().enumerate() {
        if let Ok(r) = Road::new("probe", vec![b.clone()]) {
            if !r.offroad_regions(ego).is_empty() {
                return Some(i);
            }
        }
    }
    None
}

/// A closed-loop controller the simulator can drive: the MPC ([`Controller`]) and the
/// baselines (HJ reachability, GA+APF) all implement it, so they run on the same plant, the
/// same collision checks and the same termination rule.
pub trait Policy {
    /// The plant model (the simulator integrates it with RK4 under the returned input).
    fn model(&self) -> &AnyModel;
    /// The ego's body (collision checks, driver zone).
    fn body(&self) -> &EgoBody;
    /// The road (road departure checks).
    fn road(&self) -> &Road;
    /// Control period (s).
    fn dt(&self) -> f64;
    /// Decide the input to hold over the next period from the ego state `z` and the obstacles
    /// (current states and inputs). Fields of [`StepOutput`] a policy has no notion of (cost,
    /// energy) may be 0; `solve_time` must be measured.
    fn step(&mut self, z: &[f64], obstacles: &[Obstacle]) -> Result<StepOutput, MpcError>;
}

impl Policy for Controller {
    fn model(&self) -> &AnyModel {
        Controller::model(self)
    }
    fn body(&self) -> &EgoBody {
        &self.scene().body
    }
    fn road(&self) -> &Road {
        Controller::road(self)
    }
    fn dt(&self) -> f64 {
        self.settings().dt
    }
    fn step(&mut self, z: &[f64], obstacles: &[Obstacle]) -> Result<StepOutput, MpcError> {
        Controller::step(self, z, obstacles)
    }
}

/// Run the closed loop from the ego state `ego0` with `obstacles` (initial states; their inputs
/// follow `schedule(t, i)`, which returns obstacle `i`'s inputs at time t).
pub fn run(
    ctrl: &mut Controller,
    ego0: &[f64],
    obstacles: Vec<Obstacle>,
    schedule: &dyn Fn(f64, usize) -> Option<[f64; 2]>,
    cfg: &SimConfig,
) -> Result<RunResult, MpcError> {
    run_policy(ctrl, ego0, obstacles, schedule, cfg)
}

/// [`run`] with any [`Policy`].
pub fn run_policy(
    ctrl: &mut dyn Policy,
    ego0: &[f64],
    mut obstacles: Vec<Obstacle>,
    schedule: &dyn Fn(f64, usize) -> Option<[f64; 2]>,
    cfg: &SimConfig,
) -> Result<RunResult, MpcError> {
    let model: AnyModel = ctrl.model().clone();
    let body = ctrl.body().clone();
    let road = ctrl.road().clone();
    let dt = ctrl.dt();
    let mut z = ego0.to_vec();
    let mut t = 0.0;
    let mut samples = Vec::new();
    let mut last_decrease = 0.0;
    let distances = |z: &[f64], obs: &[Obstacle]| -> Vec<f64> {
        let ego = body.obb(Pose::new(z[0], z[1], z[2])).corners();
        obs.iter().map(|o| polygon_distance(&ego, &o.corners())).collect()
    };
    if let Some((with, contact, dz)) = check_collision(&z, &obstacles, &body, &road) {
        return Ok(RunResult {
            outcome: Outcome::Collision {
                t,
                with,
                driver_zone: dz,
                contact,
                ego_speed: z[3],
            },
            samples,
            final_ego: z,
            final_obstacles: obstacles.iter().map(|o| o.state).collect(),
            dt,
        });
    }
    let mut prev_d = distances(&z, &obstacles);
    let h = dt / cfg.substeps.max(1) as f64;
    loop {
        for (i, o) in obstacles.iter_mut().enumerate() {
            if let Some(u) = schedule(t, i) {
                o.inputs = u;
            }
        }
        let out = ctrl.step(&z, &obstacles)?;
        let u = out.u;
        samples.push(Sample {
            t,
            ego: z.clone(),
            u,
            obstacles: obstacles.iter().map(|o| o.state).collect(),
            distances: prev_d.clone(),
            energy_next: out.energy_next,
            status: out.status,
            iterations: out.iterations,
            solve_time: out.solve_time,
            predicted_collision: out.predicted_collision,
        });
        // plant and obstacles over one control period, checked at every sub-step
        for s in 0..cfg.substeps.max(1) {
            model.rk4(&mut z, &u, h, 1);
            for o in obstacles.iter_mut() {
                o.advance(h, 1);
            }
            let ts = t + (s + 1) as f64 * h;
            if let Some((with, contact, dzh)) = check_collision(&z, &obstacles, &body, &road) {
                return Ok(RunResult {
                    outcome: Outcome::Collision {
                        t: ts,
                        with,
                        driver_zone: dzh,
                        contact,
                        ego_speed: z[3],
                    },
                    samples,
                    final_ego: z,
                    final_obstacles: obstacles.iter().map(|o| o.state).collect(),
                    dt,
                });
            }
        }
        t += dt;
        let d = distances(&z, &obstacles);
        if d.iter().zip(&prev_d).any(|(a, b)| *a < *b - cfg.eps) {
            last_decrease = t;
        }
        prev_d = d;
        let reason = if t - last_decrease >= cfg.hold - 1e-9 {
            Some(EndReason::DistancesNonDecreasing)
        } else if t >= cfg.t_max - 1e-9 {
            Some(EndReason::TimeLimit)
        } else {
            None
        };
        if let Some(reason) = reason {
            return Ok(RunResult {
                outcome: Outcome::Success { t_end: t, reason },
                samples,
                final_ego: z,
                final_obstacles: obstacles.iter().map(|o| o.state).collect(),
                dt,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Obb;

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
