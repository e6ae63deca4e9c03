//! Cooperative control of K ≥ 1 egos by one MPC (paper Case IV).
//!
//! The variables are all egos' inputs over the horizon, U = (U_1 … U_K), U_i = (u_i0 … u_i,N−1)
//! (K·2·N numbers); the cost is the total potential energy of the system over the horizon,
//!
//! Σ_{k=1..N} [ Σ_i E_i(z_ik) + Σ_{i<j} E_ij(z_ik, z_jk) ] + ρ·(collision penalties) + regularisation,
//!
//! with E_i the energy of ego i among the (uncontrolled) obstacles and the road, exactly as
//! [`Scene::eval`], and E_ij the mutual energy of egos i and j: λ_e² Σ FFEQ over their 4×4 sides,
//! the driver charge of each in the field of the other's sides (Q·λ_e·FLEQ, both ways), and the
//! point–point term Q_i·Q_j/r between the two driver charges, weighted like an obstacle
//! (`w_obstacle`). The penalties are ρ·Σ depth² for ego–obstacle, ego–road and ego–ego overlaps.
//!
//! The solver is the SQP engine of [`super::Controller`] on the stacked problem (one engine: `Controller` is its K = 1 view, `CoopController` its K-ego view): the egos'
//! dynamics are independent, so the condensed Hessian Σ_k S_kᵀ H_k S_k has K×K blocks, block
//! (i, j) = Σ_k S_ikᵀ H_k[i, j] S_jk with S_ik the pose sensitivities of ego i to its own inputs.
//! The stage Hessian H_k (3K × 3K) is the sum of one 3×3 block per ego (its obstacles and road:
//! finite differences of the exact AD gradient at the first linearisation, then damped BFGS,
//! clipped PSD, as in the single-ego controller) and one 6×6 block per ego pair (the same, on
//! the 6 poses of the pair; or finite differences every iteration, see [`PairHessian`]). Each
//! piece is PSD, so their sum is. The single-ego controller's multi-start plans are tried ego by
//! ego, and its mitigation mode applies ego by ego (road and ego–ego penalties always keep the
//! full weight). With K = 1 the controller is the single-ego one, step for step. See
//! `docs/cooperative.md` for the formulation, timings and the Case IV outcome.

use super::{Mode, PredictedContact, SolveReport};
use crate::ad::{Dual3, Real};
use crate::charge;
use crate::geometry::obb::penetration;
use crate::geometry::{v2, Obb, Pose, V2};
use crate::model::NU;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};

/// How the ego–ego (pair) blocks of the stage Hessian are approximated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PairHessian {
    /// Finite differences of the exact pair gradient at a stage's first linearisation, then
    /// damped-BFGS updates (like the ego–obstacle blocks). Two AD evaluations per pair and stage.
    #[default]
    Bfgs,
    /// Finite differences of the exact pair gradient at every linearisation (14 AD evaluations
    /// per pair and stage).
    FiniteDifference,
}

/// The outcome of one cooperative control step.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoopStepOutput {
    /// First input of each ego's plan, to apply now.
    pub u: Vec<[f64; NU]>,
    /// How the joint solve went (in the JSON its fields stand beside `u`).
    #[serde(flatten)]
    pub solve: SolveReport,
    /// Predicted next state z_1 of each ego.
    pub next_states: Vec<Vec<f64>>,
    /// Avoidance or mitigation, per ego.
    #[serde(default)]
    pub modes: Vec<Mode>,
    /// Each ego's predicted first contact (sub-stepped), when its plan predicts a collision.
    #[serde(default)]
    pub contacts: Vec<Option<PredictedContact>>,
}

/// Mutual energy, squared-overlap penalty and overlap depth (SAT, ≤ 0 when apart) of two egos
/// of the scene's body at poses `a` (any scalar) and `b`.
///
/// E_ab = w_o·[λ_e² Σ_{4×4 sides} FFEQ + Q λ_e Σ_j FLEQ(seat_a; side_j of b)
///        + Q λ_e Σ_i FLEQ(seat_b; side_i of a) + Q²/|seat_a − seat_b|].
/// Symmetric in (a, b); the third term is evaluated in a's body frame so that the moving side
/// is the point (the kernels take the segment as constants).
pub fn pair_energy<T: Real>(scene: &Scene, a: Pose<T>, b: Pose<f64>) -> (T, T, f64) {
    let c = &scene.charges;
    let body = &scene.body;
    let ca = body.obb(a).corners();
    let cb = body.obb(b).corners();
    let mut e = charge::polygon_polygon(&ca, &cb) * (c.lambda_ego * c.lambda_ego);
    let q = c.q_driver;
    if q != 0.0 {
        let seat_l = v2(body.driver_seat[0], body.driver_seat[1]);
        let (sa, co) = (a.psi.sin(), a.psi.cos());
        let seat_a = a.to_world_sc(seat_l, sa, co);
        let seat_b: V2 = b.to_world(seat_l);
        let mut ep = T::zero();
        for j in 0..4 {
            ep += charge::point_segment(seat_a, cb[j], cb[(j + 1) % 4]);
        }
        // seat_b in a's body frame, against a's sides as constants
        let dx = -(a.x - seat_b.x);
        let dy = -(a.y - seat_b.y);
        let local = v2(co * dx + sa * dy, co * dy - sa * dx);
        let al = Obb::new(Pose::new(0.0, 0.0, 0.0), body.length, body.width).corners();
        for i in 0..4 {
            ep += charge::point_segment(local, al[i], al[(i + 1) % 4]);
        }
        e += ep * (q * c.lambda_ego);
        let r = (seat_a - V2::<T>::cst(seat_b)).norm();
        e += (T::one() / r) * (q * q);
    }
    e = e * c.w_obstacle;
    let p = penetration(&ca, &cb.map(V2::<T>::cst));
    let pen = if p.val() > 0.0 { p * p } else { T::zero() };
    (e, pen, p.val())
}

/// Gradient of the pair merit (energy + ρ·penalty) w.r.t. the 6 poses (a then b): AD with a
/// as the moving side, and with b (the energy and penalty are symmetric).
pub(crate) fn pair_grad(scene: &Scene, x: [f64; 6], rho: f64) -> [f64; 6] {
    let da = Pose::new(Dual3::var(x[0], 0), Dual3::var(x[1], 1), Dual3::var(x[2], 2));
    let db = Pose::new(Dual3::var(x[3], 0), Dual3::var(x[4], 1), Dual3::var(x[5], 2));
    let (ea, pa, _) = pair_energy(scene, da, Pose::new(x[3], x[4], x[5]));
    let (eb, pb, _) = pair_energy(scene, db, Pose::new(x[0], x[1], x[2]));
    let ga = (ea + pa * rho).g;
    let gb = (eb + pb * rho).g;
    [ga[0], ga[1], ga[2], gb[0], gb[1], gb[2]]
}
