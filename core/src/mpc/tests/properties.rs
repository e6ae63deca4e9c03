//! Property test: `Controller::step` over random valid settings (horizon 1–400, both models,
//! every QP backend) and random states and obstacles never panics and never hands out a
//! non-finite output.

use super::super::*;
use crate::model::{Bicycle, Unicycle, NU};
use crate::scene::tests::highway_2lane;
use crate::scene::{EgoBody, Obstacle};

use crate::rng::Rng;

#[test]
fn random_settings_states_and_obstacles_never_panic_nor_give_non_finite_outputs() {
    let mut rng = Rng::new(0x1234_5678);
    let backends = [QpBackend::Auto, QpBackend::Boxqp, QpBackend::Riccati, QpBackend::Clarabel];
    let mut horizons = vec![1, 2, 3, 400];
    // log-uniform in 1..=400 for the rest
    horizons.extend((0..28).map(|_| (400f64.powf(rng.uniform())).round().clamp(1.0, 400.0) as usize));
    let (mut checked, mut rejected) = (0, 0);
    for (i, &n) in horizons.iter().enumerate() {
        let qp = backends[i % backends.len()];
        // the dense backends form an N³ condensed QP: keep their long horizons few (debug build)
        let qp = if n > 120 && qp != QpBackend::Riccati {
            QpBackend::Riccati
        } else {
            qp
        };
        let model = if i % 2 == 0 {
            AnyModel::Unicycle(Unicycle::default())
        } else {
            AnyModel::Bicycle(Bicycle::default())
        };
        let settings = MpcSettings::builder()
            .horizon(n)
            .dt(rng.range(0.01, 0.2))
            .max_iter(1 + (rng.uniform() * 4.0) as usize)
            .penalty_weight(10f64.powf(rng.range(0.0, 4.0)))
            .multi_start(rng.uniform() < 0.7)
            .q_driver(rng.range(0.0, 10.0))
            .qp(qp)
            .build()
            .expect("valid settings");
        let built = Controller::new(model.clone(), settings.clone(), EgoBody::default(), highway_2lane());
        if settings.dt >= model.euler_dt_max() {
            // a period the model's Euler prediction cannot take is refused, naming the field
            let e = built.expect_err("an unstable period must be refused").to_string();
            assert!(e.contains("`mpc.dt`") && e.contains("Euler"), "{e}");
            rejected += 1;
            continue;
        }
        let mut c = built.expect("controller");
        let obstacles: Vec<Obstacle> = (0..(rng.uniform() * 4.0) as usize)
            .map(|_| Obstacle {
                state: [
                    rng.range(-10.0, 60.0),
                    rng.range(-2.0, 9.0),
                    rng.range(-3.2, 3.2),
                    rng.range(0.0, 40.0),
                ],
                inputs: [rng.range(-0.8, 0.8), rng.range(-8.0, 4.0)],
                length: rng.range(3.0, 12.0),
                width: rng.range(1.5, 2.6),
                weight: rng.range(0.0, 3.0),
            })
            .collect();
        let mut x = model.state_from_unicycle([
            rng.range(0.0, 20.0),
            rng.range(0.5, 6.7),
            rng.range(-0.6, 0.6),
            rng.range(0.0, 40.0),
        ]);
        let (lo, hi) = model.input_bounds();
        for step in 0..3 {
            let out = c
                .step(&x, &obstacles)
                .unwrap_or_else(|e| panic!("case {i} (N = {n}, {qp:?}) step {step}: {e}"));
            let finite = out.u.iter().all(|v| v.is_finite())
                && out.next_state.iter().all(|v| v.is_finite())
                && out.cost.is_finite()
                && out.energy.is_finite()
                && out.energy_next.is_finite()
                && out.solve_time.is_finite();
            assert!(finite, "case {i} (N = {n}, {qp:?}) step {step}: non-finite output {out:?}");
            for j in 0..NU {
                assert!(
                    out.u[j] >= lo[j] && out.u[j] <= hi[j],
                    "case {i}: input {j} = {} out of bounds",
                    out.u[j]
                );
            }
            x = out.next_state;
            checked += 1;
        }
    }
    assert_eq!(checked + 3 * rejected, 3 * horizons.len());
    assert!(rejected < horizons.len() / 2, "{rejected} of {} cases rejected", horizons.len());
}

/// Regression (found by the scenario fuzz): an ego straight behind an obstacle of the same width
/// in the same lane has exactly collinear sides; braking plans overlapped them on a coarse stage
/// and the energy was +∞ (cost = energy = inf). Contact now counts the charges 1e-9 m apart.
#[test]
fn collinear_contact_gives_a_finite_cost() {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../networks/highway-2lane/scenario-3.toml");
    let ov = vec![("ego.state.0".to_string(), -4.0), ("unicycle.r_max".to_string(), 2.0)];
    let cases = crate::scenario::load_with(&p, &ov).expect("loads");
    for c in cases.iter().filter(|c| [6, 12, 18].contains(&c.grid_index.unwrap_or(0))) {
        let mut ctrl = c.controller().expect("controller");
        let o = ctrl.step(&c.ego_state(), &c.obstacles()).expect("step");
        assert!(o.cost.is_finite() && o.energy.is_finite(), "{}: {o:?}", c.name);
    }
}
