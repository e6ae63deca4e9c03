use super::engine::{Engine, Which};
use super::*;
use crate::model::{Bicycle, Unicycle};
use crate::scene::tests::highway_2lane;
use crate::scene::{EgoBody, Road};

mod coop;
mod mitigation;
mod properties;

fn case_ii_obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle {
            state: [19.5, 5.4, 0.0, 0.0],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        },
        Obstacle {
            state: [6.0, 1.8, 0.0, 30.0],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        },
    ]
}

fn controller(model: AnyModel, qp: QpBackend) -> Controller {
    let s = MpcSettings::builder().horizon(12).dt(0.05).qp(qp).build().expect("valid settings");
    Controller::new(model, s, EgoBody::default(), highway_2lane()).expect("controller")
}

/// The one-ego engine of [`controller`], with its initial state and obstacles loaded.
fn engine(model: AnyModel, qp: QpBackend, x0: &[f64], obs: &[Obstacle]) -> Engine {
    let s = MpcSettings::builder().horizon(12).dt(0.05).qp(qp).build().expect("valid settings");
    let mut c = Engine::new(model, s, EgoBody::default(), highway_2lane(), 1).expect("engine");
    c.load_states(&[x0], obs).expect("valid inputs");
    c.load_scene(obs);
    c
}

#[test]
fn adjoint_gradient_matches_finite_differences_of_the_merit() {
    for model in [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())] {
        let x0 = model.state_from_unicycle([4.0, 5.4, 0.05, 30.0]);
        let obs = case_ii_obstacles();
        let mut c = engine(model.clone(), QpBackend::Boxqp, &x0, &obs);
        let (lo, hi) = model.input_bounds();
        let n = c.settings.horizon;
        for k in 0..n {
            let s = (k as f64 * 0.7).sin();
            c.plan[k] = [c.center[0] + 0.3 * s * c.scale[0], c.center[1] - 0.2 * s * c.scale[1]];
            for j in 0..NU {
                assert!(c.plan[k][j] > lo[j] && c.plan[k][j] < hi[j]);
            }
        }
        c.value_of(Which::Plan);
        c.linearise().expect("finite derivatives");
        let grad = c.ws.grad.clone();
        let base = c.plan.clone();
        for i in [0, 1, 5, 2 * n - 3] {
            let (k, j) = (i / NU, i % NU);
            let h = 1e-6 * c.scale[j];
            c.plan[k][j] = base[k][j] + h;
            let fp = c.value_of(Which::Plan).merit;
            c.plan[k][j] = base[k][j] - h;
            let fm = c.value_of(Which::Plan).merit;
            c.plan[k][j] = base[k][j];
            let fd = (fp - fm) / (2.0 * h) * c.scale[j];
            assert!(
                (fd - grad[i]).abs() <= 1e-4 * (1.0 + fd.abs()),
                "{:?} var {i}: adjoint {} vs fd {fd}",
                model.kind(),
                grad[i]
            );
        }
    }
}

#[test]
fn steps_are_finite_bounded_and_descend() {
    for model in [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())] {
        let mut c = controller(model.clone(), QpBackend::Boxqp);
        let x0 = model.state_from_unicycle([4.0, 5.4, 0.0, 30.0]);
        let obs = case_ii_obstacles();
        let (lo, hi) = model.input_bounds();
        let out = c.step(&x0, &obs).expect("step");
        assert!(!out.solve.status.is_fallback(), "{:?}", out.solve.status);
        for j in 0..NU {
            assert!(out.u[j].is_finite() && out.u[j] >= lo[j] && out.u[j] <= hi[j]);
        }
        // the optimised plan is no worse than holding the inputs
        let mut hold = engine(model.clone(), QpBackend::Boxqp, &x0, &obs);
        let neutral = model.neutral_input(&x0);
        hold.plan.fill(neutral);
        let v0 = hold.value_of(Which::Plan);
        assert!(out.solve.cost <= v0.merit + 1e-9, "{} > {}", out.solve.cost, v0.merit);
        // warm-started second step
        let out2 = c.step(&out.next_state, &obs).expect("step 2");
        assert!(out2.u.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn clarabel_and_boxqp_agree_on_the_qp_step() {
    let model = AnyModel::Unicycle(Unicycle::default());
    let x0 = model.state_from_unicycle([4.0, 5.4, 0.02, 30.0]);
    let obs = case_ii_obstacles();
    let mut a = engine(model.clone(), QpBackend::Boxqp, &x0, &obs);
    let mut b = engine(model.clone(), QpBackend::Clarabel, &x0, &obs);
    for c in [&mut a, &mut b] {
        c.plan.fill([0.1, -1.0]);
        c.linearise().expect("linearise");
        c.qp_step().expect("qp");
    }
    // both must satisfy the QP's KKT conditions; then they are the same minimiser
    // (measured: box-QP KKT residual ~3e-13, Clarabel ~2e-6 at its default 1e-8 tolerances;
    // the condensed Hessian is ill-conditioned along inputs that barely move the horizon's
    // poses, so Clarabel's step differs by ~2e-4 in those directions at equal QP value)
    let ka = kkt_residual(a.ws.qp.dense_h(), &a.ws.grad, &a.ws.lo, &a.ws.hi, &a.ws.d);
    let kb = kkt_residual(b.ws.qp.dense_h(), &b.ws.grad, &b.ws.lo, &b.ws.hi, &b.ws.d);
    assert!(ka < 1e-9, "box-QP KKT residual {ka}");
    assert!(kb < 1e-4, "Clarabel KKT residual {kb}");
    let (va, vb) = (
        qp_value(a.ws.qp.dense_h(), &a.ws.grad, &a.ws.d),
        qp_value(b.ws.qp.dense_h(), &b.ws.grad, &b.ws.d),
    );
    assert!((va - vb).abs() <= 1e-7 * (1.0 + va.abs()), "QP values {va} vs {vb}");
    assert!(
        va <= vb + 1e-9 * (1.0 + va.abs()),
        "box-QP should be at least as good: {va} vs {vb}"
    );
    let dmax = a.ws.d.iter().zip(&b.ws.d).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(dmax < 1e-2, "steps differ by {dmax}");
}

#[test]
fn riccati_and_boxqp_give_the_same_qp_step() {
    // the unicycle and the bicycle, plans inside and on the bounds, near two obstacles
    for model in [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())] {
        let x0 = model.state_from_unicycle([4.0, 5.4, 0.02, 30.0]);
        let obs = case_ii_obstacles();
        let (lo, hi) = model.input_bounds();
        for plan in [[0.0, 0.0], [0.1, -1.0], [lo[0], lo[1]], [hi[0], 0.5 * hi[1]]] {
            let mut a = engine(model.clone(), QpBackend::Boxqp, &x0, &obs);
            let mut b = engine(model.clone(), QpBackend::Riccati, &x0, &obs);
            for c in [&mut a, &mut b] {
                c.plan.fill(plan);
                c.linearise().expect("linearise");
                c.qp_step().expect("qp");
            }
            // the Riccati step solves the dense solver's condensed QP
            assert_eq!(a.ws.grad, b.ws.grad);
            let ka = kkt_residual(a.ws.qp.dense_h(), &a.ws.grad, &a.ws.lo, &a.ws.hi, &a.ws.d);
            let kb = kkt_residual(a.ws.qp.dense_h(), &a.ws.grad, &a.ws.lo, &a.ws.hi, &b.ws.d);
            // (the interior point stops at a dual residual of 1e-10 and a complementarity of
            // 1e-12 of the largest gradient entry; a variable 1e-6 from its bound may keep a
            // multiplier ~1e-6 of it, so the projected-gradient residual is larger than that)
            let gmax = a.ws.grad.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            assert!(
                ka < 1e-9 && kb < 1e-7 * gmax,
                "{model:?} plan {plan:?}: KKT residuals box-QP {ka}, Riccati {kb} (gradient up to {gmax})"
            );
            let (va, vb) = (
                qp_value(a.ws.qp.dense_h(), &a.ws.grad, &a.ws.d),
                qp_value(a.ws.qp.dense_h(), &a.ws.grad, &b.ws.d),
            );
            assert!((va - vb).abs() <= 1e-9 * (1.0 + va.abs()), "QP values {va} vs {vb}");
        }
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let mut c = controller(AnyModel::Unicycle(Unicycle::default()), QpBackend::Boxqp);
    assert!(matches!(
        c.step(&[0.0, 0.0, 0.0], &[]),
        Err(MpcError::StateLength { got: 3, want: 4, .. })
    ));
    assert!(matches!(
        c.step(&[0.0, f64::NAN, 0.0, 1.0], &[]),
        Err(MpcError::StateNotFinite { index: 1, .. })
    ));
    let mut o = case_ii_obstacles();
    o[1].width = -1.0;
    let e = c.step(&[0.0, 5.4, 0.0, 20.0], &o).unwrap_err();
    assert!(e.to_string().contains("obstacle 1"), "{e}");
}

#[test]
fn a_collision_free_plan_stays_collision_free() {
    // Still obstacle 40 m ahead at 20 m/s: easily avoidable by braking; the plan must not
    // predict a collision and must keep clear of it at every SQP iterate.
    let model = AnyModel::Unicycle(Unicycle::default());
    let mut c = controller(model.clone(), QpBackend::Boxqp);
    let obs = vec![Obstacle {
        state: [30.0, 5.4, 0.0, 0.0],
        inputs: [0.0, 0.0],
        length: 4.5,
        width: 1.8,
        weight: 1.0,
    }];
    let mut x = model.state_from_unicycle([0.0, 5.4, 0.0, 20.0]);
    for _ in 0..10 {
        let out = c.step(&x, &obs).expect("step");
        assert!(!out.solve.predicted_collision, "{out:?}");
        x = out.next_state;
    }
}

#[test]
fn first_move_in_case_i_is_to_the_right() {
    // Paper Case I: the ego "first tries to turn right to get some space".
    let model = AnyModel::Unicycle(Unicycle::default());
    let road = Road::new(
        "3lane",
        vec![
            crate::scene::Boundary::Line {
                a: [0.0, 0.0],
                b: [1.0, 0.0],
                offroad: crate::scene::Side::Right,
            },
            crate::scene::Boundary::Line {
                a: [0.0, 10.8],
                b: [1.0, 10.8],
                offroad: crate::scene::Side::Left,
            },
        ],
    )
    .expect("road");
    let s = MpcSettings::builder().build().expect("settings");
    let mut c = Controller::new(model, s, EgoBody::default(), road).expect("controller");
    let obs = vec![Obstacle {
        state: [10.0, 9.0, 0.0, 25.0],
        inputs: [-std::f64::consts::FRAC_PI_2, 3.0],
        length: 4.5,
        width: 1.8,
        weight: 1.0,
    }];
    let out = c.step(&[7.0, 5.4, 0.0, 25.0], &obs).expect("step");
    assert!(out.u[0] < 0.0, "yaw rate {} should be negative (right turn)", out.u[0]);
}

fn qp_value(h: &[f64], g: &[f64], d: &[f64]) -> f64 {
    let n = g.len();
    let mut v = 0.0;
    for i in 0..n {
        let mut hd = 0.0;
        for j in 0..n {
            hd += h[i * n + j] * d[j];
        }
        v += d[i] * (g[i] + 0.5 * hd);
    }
    v
}

/// Largest violation of the box-QP optimality conditions at d.
fn kkt_residual(h: &[f64], g: &[f64], lo: &[f64], hi: &[f64], d: &[f64]) -> f64 {
    let n = g.len();
    let mut r: f64 = 0.0;
    for i in 0..n {
        let mut gi = g[i];
        for j in 0..n {
            gi += h[i * n + j] * d[j];
        }
        // projected gradient step
        let p = d[i] - (d[i] - gi).clamp(lo[i], hi[i]);
        r = r.max(p.abs());
    }
    r
}

#[test]
fn memory_round_trip_reproduces_the_run_exactly() {
    let model = AnyModel::Unicycle(Unicycle::default());
    let obs = case_ii_obstacles();
    let mut a = controller(model.clone(), QpBackend::Boxqp);
    let x0 = model.state_from_unicycle([4.0, 5.4, 0.0, 30.0]);
    let o1 = a.step(&x0, &obs).expect("step");
    let saved = a.memory();
    let o2 = a.step(&o1.next_state, &obs).expect("step");
    let mut b = controller(model.clone(), QpBackend::Boxqp);
    b.restore_memory(&saved).expect("restore");
    let o2b = b.step(&o1.next_state, &obs).expect("step");
    assert_eq!(o2.u, o2b.u);
    assert_eq!(o2.solve.cost, o2b.solve.cost);
    let bad = ControllerMemory {
        plan: vec![[0.0; NU]; 3],
        ..saved
    };
    assert!(b.restore_memory(&bad).is_err());
}

#[test]
fn evaluate_plan_initial_plan_and_solve_from_agree_with_step() {
    for model in [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())] {
        let mut c = controller(model.clone(), QpBackend::Boxqp);
        let x0 = model.state_from_unicycle([4.0, 5.4, 0.05, 30.0]);
        let obs = case_ii_obstacles();
        // the warm start a step would use, without changing the controller
        let before = c.memory();
        let warm = c.initial_plan(&x0, &obs).expect("valid inputs");
        assert_eq!(c.memory(), before, "initial_plan leaves the controller unchanged");
        let mut d = c.clone();
        let out = d.step(&x0, &obs).expect("step");
        // the merit of the step's plan, re-evaluated from outside, is the step's cost
        let m = c.evaluate_plan(&x0, &obs, d.plan()).expect("evaluate");
        assert!(
            (m.merit - out.solve.cost).abs() <= 1e-12 * out.solve.cost.abs(),
            "{} vs {}",
            m.merit,
            out.solve.cost
        );
        assert!((m.energy - out.solve.energy).abs() <= 1e-12 * out.solve.energy.abs());
        // the step started from `warm` (the best multi-start plan of this cold start): its
        // result is no worse, and solve_from from the same plan reaches a plan at least as good
        let mw = c.evaluate_plan(&x0, &obs, &warm).expect("evaluate").merit;
        assert!(out.solve.cost <= mw + 1e-9 * mw.abs(), "{} vs warm {}", out.solve.cost, mw);
        let mut e = c.clone();
        let o2 = e.solve_from(&x0, &obs, &warm).expect("solve_from");
        assert!(o2.solve.cost <= mw + 1e-9 * mw.abs());
        assert!(o2.solve.cost.is_finite() && !o2.solve.status.is_fallback());
        // a wrong plan length is an error naming the lengths
        let err = c.evaluate_plan(&x0, &obs, &warm[1..]).unwrap_err().to_string();
        assert!(err.contains("11") && err.contains("12"), "{err}");
    }
}

/// The bicycle's SQP with the dynamics' curvature (`MpcSettings::dynamics_curvature`) against
/// Gauss–Newton on the same closed loops (scenario 7, the curved road: the plans turn the
/// heading by far more than the unicycle's, and the predicted path bends): fewer SQP
/// iterations and fewer steps that end at the iteration limit. (Measured on all of scenario
/// 7: docs/performance.md.)
#[test]
fn the_dynamics_curvature_speeds_up_the_bicycle_sqp_on_a_curve() {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../networks/curved-road/scenario-7.toml");
    let cases = crate::scenario::load(&p).expect("scenario 7 loads");
    let mut totals = vec![];
    for on in [false, true] {
        let (mut iters, mut limits) = (0, 0);
        for i in [8, 16] {
            let c = cases[i].clone().with_model(crate::model::ModelKind::Bicycle);
            let mut s = c.mpc_settings();
            s.dynamics_curvature = on;
            let mut ctrl = Controller::new(c.model(), s, c.body(), c.road.clone()).expect("controller");
            let run = c.run_policy(&mut ctrl).expect("runs");
            for r in run.samples.iter().filter_map(|sm| sm.solver.as_ref()) {
                iters += r.iterations;
                limits += usize::from(r.status == SolveStatus::IterationLimit);
            }
        }
        totals.push((iters, limits));
    }
    let ((i0, l0), (i1, l1)) = (totals[0], totals[1]);
    assert!(
        (i1 as f64) < 0.8 * i0 as f64 && 2 * l1 <= l0,
        "(SQP iterations, steps at the limit) without / with the curvature: {totals:?}"
    );
}
