//! The charged scene: the ego's line charges and driver point charge, obstacles (rectangles
//! with a predicted motion), and road structures (infinite lines, curb corners made of two
//! rays, polylines of finite line charges).
//!
//! The potential energy of the ego at a pose is paper eq. PEEQ:
//!
//! ```text
//! E = Σ_o w_o (λ_e λ_o Σ_{i,j} E_{L_i F_j} + Q λ_o Σ_j E_{p F_j})
//!   + Σ_r w_r (λ_e λ_r Σ_i E_{L_i Inf_r} + Q λ_r E_{p Inf_r})
//! ```
//!
//! with the Coulomb constant k folded into the densities (k = 1).

mod check;
mod contact;
mod road;
mod road_check;
pub mod sumo_net;
pub(crate) use road::simplify;

pub use check::{check_obstacle_inputs, check_pose_speed};
pub(crate) use contact::ego_contact_of;
pub use contact::{ego_contact, EgoContact, Touched};
pub use road::{Boundary, Road, RoadError, Side};

use crate::ad::Real;
use crate::charge;
use crate::geometry::obb::{penetration, Sat};
use crate::geometry::{v2, Obb, Pose, V2};
use crate::model::{Unicycle, VehicleModel};
use serde::{Deserialize, Serialize};

/// The ego's body: footprint, driver's seat and driver zone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EgoBody {
    /// Length (m) and width (m) of the footprint, centred on the pose.
    pub length: f64,
    pub width: f64,
    /// Driver's seat in the body frame (x forward, y left, m). Default: left front seat.
    pub driver_seat: [f64; 2],
    /// Half-extents (m) of the driver zone, a rectangle centred on the seat, clipped to the
    /// body: a collision whose contact region touches it counts as a driver-position collision.
    pub driver_zone_half: [f64; 2],
}

impl Default for EgoBody {
    fn default() -> Self {
        // A 4.5 m × 1.8 m passenger car; the driver sits 0.4 m ahead of the centre, 0.4 m left
        // of it (the left front seat of a left-hand-drive car).
        EgoBody {
            length: 4.5,
            width: 1.8,
            driver_seat: [0.4, 0.4],
            driver_zone_half: [0.6, 0.5],
        }
    }
}

impl EgoBody {
    pub fn obb<T: Real>(&self, pose: Pose<T>) -> Obb<T> {
        Obb::new(pose, self.length, self.width)
    }
    /// The driver zone as a counter-clockwise polygon in world coordinates.
    pub fn driver_zone(&self, pose: Pose) -> [V2; 4] {
        self.driver_zone_t(pose)
    }

    /// [`EgoBody::driver_zone`] for any scalar (for gradients).
    pub fn driver_zone_t<T: Real>(&self, pose: Pose<T>) -> [V2<T>; 4] {
        let (hl, hw) = (0.5 * self.length, 0.5 * self.width);
        let [sx, sy] = self.driver_seat;
        let [zx, zy] = self.driver_zone_half;
        let (x0, x1) = ((sx - zx).max(-hl), (sx + zx).min(hl));
        let (y0, y1) = ((sy - zy).max(-hw), (sy + zy).min(hw));
        [
            pose.to_world(v2(x1, y0)),
            pose.to_world(v2(x1, y1)),
            pose.to_world(v2(x0, y1)),
            pose.to_world(v2(x0, y0)),
        ]
    }
}

/// Charge densities, the driver's point charge and the weights of eq. PEEQ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChargeParams {
    /// Line density of the ego's four sides λ_e (C/m, k = 1).
    pub lambda_ego: f64,
    /// Line density of every obstacle side λ_o (the paper uses one λ for all obstacles).
    pub lambda_obstacle: f64,
    /// Line density of road structures λ_r.
    pub lambda_road: f64,
    /// Point charge Q at the driver's seat (C): 0 = protection off; the paper uses 3 C when on.
    pub q_driver: f64,
    /// Weight w_o of every obstacle (the paper: the same for all).
    pub w_obstacle: f64,
    /// Weight of road structures.
    pub w_road: f64,
    /// Zero-potential distance d0 of infinite and semi-infinite line charges (m). It only
    /// shifts the energy by a constant and does not change the optimum.
    pub d0_road: f64,
    /// Extra collision penalty on the overlap of an obstacle with the driver zone, per coulomb
    /// of Q (our extension of the paper's protection to the collision penalty; 0 = off): with
    /// protection on, an overlap that reaches the driver zone costs Q·driver_penalty·depth²
    /// more (times the MPC's penalty weight), so an unavoidable collision is pushed away from
    /// the driver. Without it the depth penalty, not the energy, decides where an unavoidable
    /// collision happens, and the driver charge has no measurable effect (docs/performance.md).
    /// Off by default: with it, Case I's first move is to the left, not to the right as in the
    /// paper.
    pub driver_penalty: f64,
}

impl Default for ChargeParams {
    fn default() -> Self {
        ChargeParams {
            lambda_ego: 1.0,
            lambda_obstacle: 1.0,
            lambda_road: 1.0,
            q_driver: 3.0,
            w_obstacle: 1.0,
            w_road: 1.0,
            d0_road: 20.0,
            driver_penalty: 0.0,
        }
    }
}

/// An obstacle vehicle: a rectangle moving by the unicycle model under known inputs [r, a]
/// (the paper's loss-of-control obstacles, e.g. [−π/2; 3] in Case I).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// Unicycle state [X, Y, ψ, u] (m, m, rad, m/s).
    pub state: [f64; 4],
    /// Inputs [r, a] (rad/s, m/s²), held constant over the prediction.
    pub inputs: [f64; 2],
    pub length: f64,
    pub width: f64,
    /// Obstacle weight multiplier (1 = the scene's `w_obstacle`).
    pub weight: f64,
}

impl Obstacle {
    pub fn pose(&self) -> Pose {
        Pose::new(self.state[0], self.state[1], self.state[2])
    }
    pub fn corners(&self) -> [V2; 4] {
        Obb::new(self.pose(), self.length, self.width).corners()
    }
    /// World velocity (Ẋ, Ẏ) (m/s).
    pub fn velocity(&self) -> [f64; 2] {
        let (s, c) = self.state[2].sin_cos();
        [self.state[3] * c, self.state[3] * s]
    }
    /// Advance the true motion by `dt` (RK4, speed kept ≥ 0).
    pub fn advance(&mut self, dt: f64, substeps: usize) {
        let m = obstacle_model();
        m.rk4(&mut self.state, &self.inputs, dt, substeps);
    }
}

/// Obstacles move by an unconstrained unicycle (their inputs are given, not bounded).
fn obstacle_model() -> Unicycle {
    Unicycle {
        r_max: f64::INFINITY,
        a_min: f64::NEG_INFINITY,
        a_max: f64::INFINITY,
    }
}

/// Predicted obstacle footprints over the horizon, stage by stage (stage k at time k·T).
/// Allocated once with a capacity and refilled every step.
#[derive(Clone, Debug, Default)]
pub struct Prediction {
    /// `corners[k * n_obs + o]`: obstacle `o` at stage `k`.
    pub corners: Vec<[V2; 4]>,
    pub weights: Vec<f64>,
    pub n_obs: usize,
    pub n_stages: usize,
    /// scratch copy of the obstacles being advanced (reused)
    scratch: Vec<Obstacle>,
}

impl Prediction {
    /// Fill stages 0..=n with the obstacles' predicted motion, `t` apart.
    pub fn fill(&mut self, obstacles: &[Obstacle], n: usize, t: f64) {
        self.n_obs = obstacles.len();
        self.n_stages = n + 1;
        self.corners.clear();
        self.weights.clear();
        self.weights.extend(obstacles.iter().map(|o| o.weight));
        self.scratch.clear();
        self.scratch.extend_from_slice(obstacles);
        for k in 0..=n {
            if k > 0 {
                for o in self.scratch.iter_mut() {
                    o.advance(t, 4);
                }
            }
            self.corners.extend(self.scratch.iter().map(|o| o.corners()));
        }
    }
    #[inline]
    pub fn stage(&self, k: usize) -> &[[V2; 4]] {
        &self.corners[k * self.n_obs..(k + 1) * self.n_obs]
    }
}

/// Everything the energy needs that does not change within one solve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Scene {
    pub body: EgoBody,
    pub charges: ChargeParams,
    pub road: Road,
}

/// Energy and collision measures of one pose.
#[derive(Clone, Copy, Debug)]
pub struct StageEval<T> {
    /// Potential energy E (paper eq. PEEQ).
    pub energy: T,
    /// Collision penalty measure: Σ (penetration depth)² over obstacles and road (m²).
    pub penalty: T,
    /// The road's part of `penalty` (off-road depth²).
    pub penalty_road: T,
    /// Largest penetration into an obstacle or off the road (m); ≤ 0 when collision-free.
    pub max_penetration: f64,
}

impl Scene {
    /// Energy and penalty of the ego at `pose` among `obstacles` (stage corners).
    pub fn eval<T: Real>(&self, pose: Pose<T>, obstacles: &[[V2; 4]], weights: &[f64]) -> StageEval<T> {
        let c = &self.charges;
        let ego = self.body.obb(pose).corners();
        let (s, co) = (pose.psi.sin(), pose.psi.cos());
        let seat = pose.to_world_sc(v2(self.body.driver_seat[0], self.body.driver_seat[1]), s, co);
        let q = c.q_driver;
        let mut e = T::zero();
        let mut pen = T::zero();
        let mut maxp = f64::NEG_INFINITY;
        let pose_c = v2(pose.x.val(), pose.y.val());
        let re = 0.5 * self.body.length.hypot(self.body.width);
        for (o, w) in obstacles.iter().zip(weights) {
            let wo = c.w_obstacle * w;
            let mut eo = charge::polygon_polygon(&ego, o) * (c.lambda_ego * c.lambda_obstacle);
            if q != 0.0 {
                let mut ep = T::zero();
                for j in 0..4 {
                    ep += charge::point_segment(seat, o[j], o[(j + 1) % 4]);
                }
                eo += ep * (q * c.lambda_obstacle);
            }
            e += eo * wo;
            // bounding circles first: separated circles mean no overlap (the exact SAT depth is
            // only needed near contact; its sign is all that counts when clear)
            let oc = (o[0] + o[2]) * 0.5;
            let ro = 0.5 * (o[2] - o[0]).norm();
            let gap = (pose_c - oc).norm() - re - ro;
            if gap > 0.0 {
                maxp = maxp.max(-gap);
                continue;
            }
            // the depth by value; its derivatives only where it is a penalty
            let Some(sat) = Sat::of(&ego, o) else {
                maxp = maxp.max(0.0);
                continue;
            };
            maxp = maxp.max(sat.depth);
            if sat.depth > 0.0 {
                let oc = o.map(V2::<T>::cst);
                let p = sat.depth_of(&ego, &oc);
                pen += p * p;
                if q > 0.0 && c.driver_penalty > 0.0 {
                    let dz = self.body.driver_zone_t(pose);
                    let pd = penetration(&dz, &oc);
                    if pd.val() > 0.0 {
                        pen += pd * pd * (q * c.driver_penalty);
                    }
                }
            }
        }
        let (er, pr, mr) = self.road.eval(&ego, seat, c);
        e += er * c.w_road;
        pen += pr;
        maxp = maxp.max(mr);
        StageEval {
            energy: e,
            penalty: pen,
            penalty_road: pr,
            max_penetration: maxp,
        }
    }

    /// Energy only, at a point charge `q` placed at `p` (for field plots, Figs. PFH/PFI):
    /// the potential of obstacles and road at `p`, times a unit charge.
    pub fn potential_at(&self, p: V2, obstacles: &[[V2; 4]], weights: &[f64]) -> f64 {
        let c = &self.charges;
        let mut v = 0.0;
        for (o, w) in obstacles.iter().zip(weights) {
            let mut vo = 0.0;
            for j in 0..4 {
                vo += charge::point_segment(p, o[j], o[(j + 1) % 4]);
            }
            v += vo * c.lambda_obstacle * c.w_obstacle * w;
        }
        v + self.road.potential_at(p, c) * c.w_road
    }
}

#[cfg(test)]
pub(crate) mod tests;
