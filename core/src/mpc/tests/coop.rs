//! The engine with K egos (the cooperative controller).

use super::super::coop::{pair_energy, pair_grad};
use super::super::engine::{Engine, Which};
use super::super::*;
use crate::geometry::Pose;
use crate::model::{Bicycle, Unicycle, NU};
use crate::scene::{EgoBody, Obstacle, Road, Scene};
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn obstacle(state: [f64; 4]) -> Obstacle {
    Obstacle {
        state,
        inputs: [0.0, 0.0],
        length: 4.5,
        width: 1.8,
        weight: 1.0,
    }
}

fn road(rel: &str) -> Road {
    Road::from_file(&repo().join(rel)).expect("road loads")
}

fn settings(horizon: usize) -> MpcSettings {
    MpcSettings::builder().horizon(horizon).dt(0.05).build().expect("valid settings")
}

/// Egos and obstacles of the tests: K = 2 is Case IV, K = 3 adds an ego behind in the left lane.
fn problem(k: usize) -> (Vec<[f64; 4]>, Vec<Obstacle>) {
    let egos = [[4.0, 5.4, 0.0, 30.0], [6.0, 1.8, 0.0, 30.0], [-3.0, 5.6, -0.05, 32.0]];
    (egos[..k].to_vec(), vec![obstacle([19.5, 5.4, 0.0, 0.0])])
}

#[test]
fn pair_energy_is_symmetric_and_its_gradient_matches_finite_differences() {
    let scene = Scene {
        body: EgoBody::default(),
        charges: settings(5).charges,
        road: road("networks/highway-2lane/road.toml"),
    };
    let a = Pose::new(4.0, 5.2, -0.1);
    let b = Pose::new(6.5, 2.3, 0.05);
    let (eab, _, dab) = pair_energy(&scene, a, b);
    let (eba, _, dba) = pair_energy(&scene, b, a);
    assert!(eab.is_finite() && eab > 0.0);
    assert!((eab - eba).abs() <= 1e-12 * eab.abs(), "{eab} vs {eba}");
    assert!((dab - dba).abs() < 1e-12 && dab < 0.0);
    let x = [a.x, a.y, a.psi, b.x, b.y, b.psi];
    let g = pair_grad(&scene, x, 1e3);
    let f = |x: [f64; 6]| {
        let (e, p, _) = pair_energy(&scene, Pose::new(x[0], x[1], x[2]), Pose::new(x[3], x[4], x[5]));
        e + 1e3 * p
    };
    for i in 0..6 {
        let h = 1e-6;
        let (mut xp, mut xm) = (x, x);
        xp[i] += h;
        xm[i] -= h;
        let fd = (f(xp) - f(xm)) / (2.0 * h);
        assert!((fd - g[i]).abs() <= 1e-6 * (1.0 + fd.abs()), "{i}: {} vs {fd}", g[i]);
    }
    // overlapping egos: the penalty's gradient too
    let x = [4.0, 3.0, 0.1, 6.0, 1.8, 0.0];
    let g = pair_grad(&scene, x, 1e3);
    for i in 0..6 {
        let h = 1e-7;
        let (mut xp, mut xm) = (x, x);
        xp[i] += h;
        xm[i] -= h;
        let fd = (f(xp) - f(xm)) / (2.0 * h);
        assert!((fd - g[i]).abs() <= 1e-4 * (1.0 + fd.abs()), "overlap {i}: {} vs {fd}", g[i]);
    }
}

/// A K-ego controller (N = 10) linearised at a wavy plan of the test problem.
fn linearised(k: usize, model: &AnyModel, qp: QpBackend) -> Engine {
    let (egos, obs) = problem(k);
    let mut st = settings(10);
    st.qp = qp;
    let mut c = Engine::new(model.clone(), st, EgoBody::default(), road("networks/highway-2lane/road.toml"), k).expect("engine");
    let x0: Vec<Vec<f64>> = egos.iter().map(|s| model.state_from_unicycle(*s)).collect();
    c.load_states(&x0, &obs).expect("valid inputs");
    c.load_scene(&obs);
    for (i, u) in c.plan.iter_mut().enumerate() {
        let s = (i as f64 * 0.7).sin();
        *u = [c.center[0] + 0.3 * s * c.scale[0], c.center[1] - 0.2 * s * c.scale[1]];
    }
    c.value_of(Which::Plan);
    c.linearise().expect("finite derivatives");
    c
}

#[test]
fn stacked_gradient_matches_finite_differences_of_the_merit() {
    for (k, model) in [
        (2, AnyModel::Unicycle(Unicycle::default())),
        (3, AnyModel::Unicycle(Unicycle::default())),
        (2, AnyModel::Bicycle(Bicycle::default())),
    ] {
        let mut c = linearised(k, &model, QpBackend::default());
        let n = c.settings.horizon;
        let grad = c.ws.grad.clone();
        let base = c.plan.clone();
        let nv = k * n * NU;
        for i in [0, 1, 5, n * NU - 1, n * NU, n * NU + 3, nv - 2, nv - 1] {
            let (kk, j) = (i / NU, i % NU);
            let h = 1e-6 * c.scale[j];
            c.plan[kk][j] = base[kk][j] + h;
            let fp = c.value_of(Which::Plan).merit;
            c.plan[kk][j] = base[kk][j] - h;
            let fm = c.value_of(Which::Plan).merit;
            c.plan[kk][j] = base[kk][j];
            let fd = (fp - fm) / (2.0 * h) * c.scale[j];
            assert!(
                (fd - grad[i]).abs() <= 1e-4 * (1.0 + fd.abs()),
                "K = {k} {:?} var {i}: adjoint {} vs fd {fd}",
                model.kind(),
                grad[i]
            );
        }
    }
}

#[test]
fn riccati_and_boxqp_give_the_same_stacked_qp_step() {
    // 2 and 3 egos: the stacked stage-wise QP is the condensed one, permuted
    for (k, model) in [
        (2, AnyModel::Unicycle(Unicycle::default())),
        (3, AnyModel::Unicycle(Unicycle::default())),
        (2, AnyModel::Bicycle(Bicycle::default())),
    ] {
        let mut cs = vec![];
        for qp in [QpBackend::Boxqp, QpBackend::Riccati] {
            let mut c = linearised(k, &model, qp);
            c.qp_step().expect("qp");
            cs.push(c);
        }
        let (a, b) = (&cs[0], &cs[1]);
        let nv = a.ws.grad.len();
        assert_eq!(a.ws.grad, b.ws.grad);
        let value = |d: &[f64]| {
            let mut v = 0.0;
            for i in 0..nv {
                let hd: f64 = (0..nv).map(|j| a.ws.qp.dense_h()[i * nv + j] * d[j]).sum();
                v += d[i] * (0.5 * hd + a.ws.grad[i]);
            }
            v
        };
        // the reference minimum: Clarabel on the condensed QP (the dense active-set solver
        // stops at its iteration limit for 3 egos, −3955 against −3992)
        let mut x = vec![0.0; nv];
        super::super::clarabel_qp::solve(a.ws.qp.dense_h(), &a.ws.grad, &a.ws.lo, &a.ws.hi, &mut x).expect("clarabel");
        let (vx, va, vb) = (value(&x), value(&a.ws.d), value(&b.ws.d));
        assert!(vx < 0.0 && va <= 0.0, "{k} egos: the step must descend ({vx}, {va})");
        assert!(
            (vx - vb).abs() <= 1e-6 * vx.abs(),
            "{k} egos {model:?}: QP minimum {vx}, Riccati {vb}"
        );
        assert!(vb <= va + 1e-9 * va.abs(), "{k} egos: Riccati {vb} worse than the box-QP {va}");
        for i in 0..nv {
            assert!(
                b.ws.d[i] >= b.ws.lo[i] && b.ws.d[i] <= b.ws.hi[i],
                "{k} egos: Riccati step infeasible at {i}"
            );
        }
    }
}

#[test]
fn one_ego_gives_the_single_ego_controllers_step_exactly() {
    let road = road("networks/highway-2lane/road.toml");
    for model in [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())] {
        let s = settings(12);
        let mut single = Controller::new(model.clone(), s.clone(), EgoBody::default(), road.clone()).expect("controller");
        let mut coop = CoopController::new(model.clone(), s, EgoBody::default(), road.clone(), 1).expect("controller");
        let obs = vec![obstacle([19.5, 5.4, 0.0, 0.0]), obstacle([6.0, 1.8, 0.0, 30.0])];
        let mut x = model.state_from_unicycle([4.0, 5.4, 0.0, 30.0]);
        // a few warm-started steps along the single-ego controller's own closed loop
        for step in 0..4 {
            let a = single.step(&x, &obs).expect("single step");
            let b = coop.step(&[x.clone()], &obs).expect("coop step");
            // one engine: the K = 1 view is the single-ego controller to the last bit
            assert_eq!(a.u, b.u[0], "{:?} step {step}", model.kind());
            assert_eq!(a.next_state, b.next_states[0]);
            assert_eq!(a.solve.cost.to_bits(), b.solve.cost.to_bits());
            assert_eq!(a.solve.qp_iterations, b.solve.qp_iterations);
            assert_eq!(a.solve.status, b.solve.status);
            assert_eq!(a.solve.predicted_collision, b.solve.predicted_collision);
            x = a.next_state;
        }
    }
}

#[test]
fn two_and_three_ego_steps_are_finite_bounded_and_descend() {
    for k in [2, 3] {
        let model = AnyModel::Unicycle(Unicycle::default());
        let (egos, obs) = problem(k);
        let x0: Vec<Vec<f64>> = egos.iter().map(|s| model.state_from_unicycle(*s)).collect();
        let mut c = CoopController::new(
            model.clone(),
            settings(12),
            EgoBody::default(),
            road("networks/highway-2lane/road.toml"),
            k,
        )
        .expect("controller");
        let (lo, hi) = model.input_bounds();
        let out = c.step(&x0, &obs).expect("step");
        assert!(!out.solve.status.is_fallback(), "{:?}", out.solve.status);
        assert_eq!(out.u.len(), k);
        for u in &out.u {
            for j in 0..NU {
                assert!(u[j].is_finite() && u[j] >= lo[j] && u[j] <= hi[j], "{u:?}");
            }
        }
        // no worse than every ego holding its inputs
        let mut hold = Engine::new(
            model.clone(),
            settings(12),
            EgoBody::default(),
            road("networks/highway-2lane/road.toml"),
            k,
        )
        .expect("engine");
        hold.load_states(&x0, &obs).expect("valid inputs");
        hold.load_scene(&obs);
        hold.plan.fill(model.neutral_input(&x0[0]));
        let v0 = hold.value_of(Which::Plan);
        assert!(out.solve.cost <= v0.merit + 1e-9, "K = {k}: {} > {}", out.solve.cost, v0.merit);
        assert!(out.solve.cost.is_finite() && out.solve.energy.is_finite());
        let out2 = c.step(&out.next_states, &obs).expect("step 2");
        assert!(out2.u.iter().flatten().all(|v| v.is_finite()));
        assert!(c.step(&x0[..1], &obs).is_err(), "wrong number of egos is an error");
    }
}
