//! The stacked problem's values: rollout of a plan and its merit
//!
//! Σ_{k=1..N} [ Σ_e (E_e(z_ek) + ρ_e·pen_e + ρ·pen_road,e) + Σ_{i<j} (E_ij + ρ·pen_ij) ] + w Σ ũ²,
//!
//! with E_e the energy of ego e among the obstacles and the road ([`Scene::eval`]), E_ij the
//! mutual energy of a pair of egos ([`super::pair`]), the penalties ρ·Σ depth² and the input
//! regularisation in the scaled inputs ũ.

use super::coop::pair_energy;
use super::engine::{Engine, PlanValue, Which};
use crate::ad::Dual3;
use crate::geometry::Pose;
use crate::model::VehicleModel;
use crate::scene::{Prediction, Scene};

impl Engine {
    /// Pose of ego `e` at stage `k` in the state buffer `z`.
    #[inline]
    pub(crate) fn pose_in(&self, z: &[f64], e: usize, k: usize) -> [f64; 3] {
        let nx = self.model.nx();
        let o = (e * (self.settings.horizon + 1) + k) * nx;
        [z[o], z[o + 1], z[o + 2]]
    }

    /// Euler rollout of `which` plan from the egos' initial states into its state buffer.
    pub(crate) fn rollout(&mut self, which: Which) {
        let (nx, n, dt) = (self.model.nx(), self.settings.horizon, self.settings.dt);
        let (u, z) = match which {
            Which::Plan => (&self.plan, &mut self.ws.z),
            Which::Try => (&self.ws.u_try, &mut self.ws.z_try),
        };
        for e in 0..self.n_egos {
            let zo = e * (n + 1) * nx;
            z[zo..zo + nx].copy_from_slice(&self.ws.x0[e * nx..(e + 1) * nx]);
            for k in 0..n {
                let (head, tail) = z.split_at_mut(zo + (k + 1) * nx);
                self.model.euler_step(&head[zo + k * nx..], &u[e * n + k], dt, &mut tail[..nx]);
            }
        }
    }

    /// Rollout of `which` plan and its value.
    pub(crate) fn value_of(&mut self, which: Which) -> PlanValue {
        self.value_of_impl(which, false)
    }

    /// Rollout and value; with `grad`, each ego's own stage gradients too (into `g_own_try`),
    /// by the same AD evaluation, so an accepted line-search step needs no second evaluation.
    /// (The pairs' gradients take two more AD evaluations each and are not cached: measured on
    /// the 3-ego scenario, caching them costs 7.7 % more instructions per run, as the full
    /// step is rejected often enough.)
    pub(crate) fn value_of_impl(&mut self, which: Which, grad: bool) -> PlanValue {
        self.rollout(which);
        let (n, ne) = (self.settings.horizon, self.n_egos);
        // full weight for the road's and the ego–ego penalties, also in mitigation
        let rho_road = self.settings.penalty_weight;
        let rho = rho_road;
        let freeze = self.freeze;
        let mut merit = 0.0;
        let mut energy = 0.0;
        let mut energy1 = 0.0;
        let mut max_pen = f64::NEG_INFINITY;
        let mut hits = std::mem::take(if which == Which::Plan {
            &mut self.ws.hit
        } else {
            &mut self.ws.hit_try
        });
        hits.fill(n + 1);
        let mut frozen = std::mem::take(&mut self.ws.frozen);
        for k in 1..=n {
            for e in 0..ne {
                if hits[e] < k {
                    // after its first contact the ego stays where it hit: the stages of a motion
                    // through the obstacle repeat the contact stage's merit
                    merit += frozen[e].0;
                    energy += frozen[e].1;
                    continue;
                }
                let z = if which == Which::Plan { &self.ws.z } else { &self.ws.z_try };
                let p = self.pose_in(z, e, k);
                let (en, pen, mp, pen_road) = if grad {
                    let dp = Pose::new(Dual3::var(p[0], 0), Dual3::var(p[1], 1), Dual3::var(p[2], 2));
                    let ev = self.scene.eval(dp, self.ws.pred.stage(k), &self.ws.pred.weights);
                    self.ws.g_own_try[e * (n + 1) + k] = (ev.energy + (ev.penalty - ev.penalty_road) * rho + ev.penalty_road * rho_road).g;
                    (ev.energy.v, ev.penalty.v - ev.penalty_road.v, ev.max_penetration, ev.penalty_road.v)
                } else {
                    let ev = self
                        .scene
                        .eval(Pose::new(p[0], p[1], p[2]), self.ws.pred.stage(k), &self.ws.pred.weights);
                    (ev.energy, ev.penalty - ev.penalty_road, ev.max_penetration, ev.penalty_road)
                };
                let m = en + rho * pen + rho_road * pen_road;
                merit += m;
                energy += en;
                if k == 1 {
                    energy1 += en;
                }
                max_pen = max_pen.max(mp);
                if freeze && mp > 0.0 {
                    hits[e] = k;
                    frozen[e] = (m, en);
                }
            }
            for (pi, &(i, j)) in self.pairs.iter().enumerate() {
                let q = ne + pi;
                if hits[q] < k {
                    merit += frozen[q].0;
                    energy += frozen[q].1;
                    continue;
                }
                let z = if which == Which::Plan { &self.ws.z } else { &self.ws.z_try };
                let (a, b) = (self.pose_in(z, i, k), self.pose_in(z, j, k));
                let (en, pen, depth) = pair_energy(&self.scene, Pose::new(a[0], a[1], a[2]), Pose::new(b[0], b[1], b[2]));
                let m = en + rho_road * pen;
                merit += m;
                energy += en;
                if k == 1 {
                    energy1 += en;
                }
                max_pen = max_pen.max(depth);
                if freeze && depth > 0.0 {
                    hits[q] = k;
                    frozen[q] = (m, en);
                }
            }
        }
        self.ws.frozen = frozen;
        if which == Which::Plan {
            self.ws.hit = hits;
        } else {
            self.ws.hit_try = hits;
        }
        let u = if which == Which::Plan { &self.plan } else { &self.ws.u_try };
        let w = self.settings.input_weight;
        for uk in u.iter() {
            for ((ukj, c), sc) in uk.iter().zip(&self.center).zip(&self.scale) {
                let s = (ukj - c) / sc;
                merit += w * s * s;
            }
        }
        if !merit.is_finite() {
            merit = f64::INFINITY;
        }
        PlanValue {
            merit,
            energy,
            energy1,
            max_pen,
        }
    }
}

/// Gradient of an ego's stage merit among obstacles and road (energy + ρ·obstacle penalty +
/// ρ_road·road penalty) w.r.t. its pose, by forward-mode AD.
#[inline]
pub(crate) fn stage_grad(scene: &Scene, pred: &Prediction, k: usize, pose: &[f64; 3], (rho, rho_road): (f64, f64)) -> [f64; 3] {
    let p = Pose::new(Dual3::var(pose[0], 0), Dual3::var(pose[1], 1), Dual3::var(pose[2], 2));
    let ev = scene.eval(p, pred.stage(k), &pred.weights);
    let m = ev.energy + (ev.penalty - ev.penalty_road) * rho + ev.penalty_road * rho_road;
    m.g
}
