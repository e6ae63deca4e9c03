//! Mitigation mode: an unavoidable collision moved off the driver zone, and the predicted
//! first contact against the closed loop's.

use super::super::contact::{Locator, Scenery};
use super::super::*;
use crate::scenario::{self, Case, Protection};
use crate::sim::Outcome;
use std::path::PathBuf;

fn case(rel: &str, index: usize) -> Case {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    scenario::load(&p).expect("scenario loads").remove(index)
}

/// `f` on the locator's view of case `c` at t = 0 and the ego's initial state.
fn with_scenery<R>(c: &Case, f: impl FnOnce(&Scenery, &[f64]) -> R) -> R {
    let (model, body, obstacles, s) = (c.model(), c.body(), c.obstacles(), c.mpc_settings());
    let scenery = Scenery {
        model: &model,
        body: &body,
        road: &c.road,
        obstacles: &obstacles,
        dt: s.dt,
        step: s.mitigation.contact_step,
    };
    f(&scenery, &c.ego_state())
}

fn driver_hit(c: &Case) -> (bool, f64) {
    match c.run().expect("runs").outcome {
        Outcome::Collision { driver_zone, t, .. } => (driver_zone, t),
        other => panic!("{} should be unavoidable: {}", c.name, other.summary()),
    }
}

/// Scenario 5 case 10 (intersection, unicycle): the MPC's own plan (right and accelerate) is
/// hit at the driver's door; mitigation keeps the contact off the driver zone.
#[test]
fn mitigation_moves_an_unavoidable_contact_off_the_driver_zone() {
    let on = case("networks/intersection/scenario-5.toml", 10).with_protection(Protection::On);
    let (hit, t) = driver_hit(&on);
    assert!(!hit, "with mitigation the driver zone must stay clear (contact at {t} s)");
    let mut plain = on.clone();
    plain.file.mpc.mitigation.enabled = false;
    let (hit_plain, _) = driver_hit(&plain);
    assert!(hit_plain, "without mitigation the MPC's plan hits the driver zone (the defect)");
    // the steps of the run say when the mode was on and what contact they expected
    let run = on.run().expect("runs");
    let mitigated: Vec<_> = run.samples.iter().filter(|s| s.mode == Some(Mode::Mitigate)).collect();
    assert!(!mitigated.is_empty(), "the collision is unavoidable: mitigation mode must engage");
    for s in &mitigated {
        let c = s.contact.expect("a mitigation step predicts its contact");
        assert!(
            !c.driver_zone && c.zone_distance >= on.file.mpc.mitigation.zone_margin - 1e-12,
            "{c:?}"
        );
    }
}

/// With the obstacles keeping their inputs, the contact the locator predicts for a plan is the
/// one the closed loop then meets: same time, same driver-zone verdict, same place.
#[test]
fn predicted_first_contact_is_the_closed_loops() {
    let c = case("networks/intersection/scenario-5.toml", 10);
    let p = with_scenery(&c, |scenery, x0| {
        let plan = vec![scenery.model.braking_input(); c.mpc_settings().horizon];
        let mut out = [None];
        Locator::default().first_contacts(scenery, x0, &plan, &mut out);
        out[0].expect("braking straight on is hit")
    });

    struct Brake([f64; 2]);
    impl crate::sim::Policy for Brake {
        fn decide(&mut self, egos: &[Vec<f64>], _: &[crate::scene::Obstacle]) -> Result<crate::sim::Decision, crate::sim::PolicyError> {
            Ok(crate::sim::Decision {
                u: vec![self.0; egos.len()],
                solve_time: 0.0,
                solver: None,
                modes: vec![],
                contacts: vec![],
            })
        }
    }
    let keep = |_: f64, _: usize| None;
    let run = crate::sim::run(
        &mut Brake(c.model().braking_input()),
        &c.plant(),
        &c.ego_state(),
        &c.obstacles(),
        &keep,
        &c.file.sim,
    )
    .expect("runs");
    let Outcome::Collision {
        t, driver_zone, contact, ..
    } = run.outcome
    else {
        panic!("braking straight on must collide: {}", run.outcome.summary());
    };
    assert!((p.t - t).abs() < 1e-9, "predicted {} s, simulated {t} s", p.t);
    assert_eq!(p.driver_zone, driver_zone);
    let z = &run.final_ego;
    let (sn, cs) = z[2].sin_cos();
    let world = [z[0] + cs * p.point[0] - sn * p.point[1], z[1] + sn * p.point[0] + cs * p.point[1]];
    assert!(
        (world[0] - contact[0]).hypot(world[1] - contact[1]) < 1e-9,
        "{world:?} vs {contact:?}"
    );
}

/// Paper Case I: "the ego vehicle will turn right and decelerate in the beginning. Then the ego
/// vehicle will turn left and hit the obstacle vehicle" — with the contact off the driver zone.
#[test]
fn case_i_turns_right_and_brakes_then_left_and_is_hit_off_the_driver_zone() {
    let c = case("networks/highway-3lane/case-i.toml", 0);
    let r = c.run().expect("runs");
    let Outcome::Collision { driver_zone, .. } = r.outcome else {
        panic!("Case I is a collision in the paper: {}", r.outcome.summary());
    };
    assert!(!driver_zone, "{}", r.outcome.summary());
    let first = &r.samples[0];
    assert!(first.u[0] < 0.0 && first.u[1] < 0.0, "right and brake first: {:?}", first.u);
    let last = r.samples.last().expect("steps");
    assert!(last.u[0] > 0.0, "then left: {:?}", last.u);
}

/// The locator's rollouts of one step share their common first periods: every escape plan
/// (and one of them twice) gets the contact a fresh locator finds, on a case where some plans
/// are hit and some escape.
#[test]
fn shared_rollouts_give_the_contacts_of_fresh_ones() {
    for (rel, index) in [
        ("networks/intersection/scenario-5.toml", 10),
        ("networks/highway-2lane/case-ii.toml", 0),
    ] {
        let c = case(rel, index);
        let s = c.mpc_settings();
        let (hit, free) = with_scenery(&c, |scenery, x0| {
            let mut plans = vec![];
            super::super::mitigation::escape_plans(scenery.model, x0, s.horizon, s.dt, &mut plans);
            plans.extend_from_within(3 * s.horizon..4 * s.horizon);
            let mut shared = Locator::default();
            let (mut hit, mut free) = (0, 0);
            for plan in plans.chunks(s.horizon) {
                let (mut a, mut b) = ([None], [None]);
                shared.first_contacts(scenery, x0, plan, &mut a);
                Locator::default().first_contacts(scenery, x0, plan, &mut b);
                assert_eq!(a, b, "{rel} #{index}");
                if a[0].is_some() {
                    hit += 1;
                } else {
                    free += 1;
                }
            }
            (hit, free)
        });
        assert!(hit > 0, "{rel} #{index}: {hit} hit, {free} free");
    }
}

/// The locator skips the obstacles and the road it knows to be clear (their last distance less how far
/// either moved since): its first contacts are exactly those of a plain rollout that tests every
/// obstacle and the road at every sub-step, on cases with one and two obstacles, moving and
/// still, for every escape plan of both models.
#[test]
fn skipping_what_is_clear_changes_no_contact() {
    use crate::model::ModelKind;
    use crate::scene::{ego_contact, Touched};
    let (mut compared, mut road, mut obstacle) = (0, 0, 0);
    for (rel, index) in [
        ("networks/highway-2lane/case-ii.toml", 0),
        ("networks/highway-2lane/scenario-3.toml", 5),
        ("networks/highway-3lane/scenario-4.toml", 12),
        ("networks/intersection/scenario-5.toml", 10),
        ("networks/curved-road/scenario-7.toml", 16),
    ] {
        for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
            let c = case(rel, index).with_model(model);
            let s = c.mpc_settings();
            with_scenery(&c, |scenery, x0| {
                let mut plans = vec![];
                super::super::mitigation::escape_plans(scenery.model, x0, s.horizon, s.dt, &mut plans);
                let mut loc = Locator::default();
                let sub = ((s.dt / s.mitigation.contact_step).round() as usize).max(1);
                let h = s.dt / sub as f64;
                for plan in plans.chunks(s.horizon) {
                    let mut got = [None];
                    loc.first_contacts(scenery, x0, plan, &mut got);
                    // the plain rollout: every sub-step, every obstacle
                    let (mut z, mut obs) = (x0.to_vec(), scenery.obstacles.to_vec());
                    let hit_at = |z: &[f64], obs: &[crate::scene::Obstacle], j: usize| {
                        let pose = crate::geometry::Pose::new(z[0], z[1], z[2]);
                        ego_contact(scenery.body, pose, obs.iter().map(|o| o.corners()), scenery.road)
                            .map(|hit| (j as f64 * h, hit.with, hit.driver_zone))
                    };
                    let mut want = hit_at(&z, &obs, 0);
                    'steps: for (k, u) in plan.iter().enumerate() {
                        for i in 0..sub {
                            if want.is_some() {
                                break 'steps;
                            }
                            scenery.model.rk4(&mut z, u, h, 1);
                            obs.iter_mut().for_each(|o| o.advance(h, 1));
                            want = hit_at(&z, &obs, k * sub + i + 1);
                        }
                    }
                    let got = got[0].map(|p| {
                        let with = match p.with {
                            super::super::ContactWith::Obstacle { index } => Touched::Obstacle(index),
                            super::super::ContactWith::Road { index } => Touched::Road(index),
                            other => panic!("one ego: {other:?}"),
                        };
                        (p.t, with, p.driver_zone)
                    });
                    assert_eq!(got, want, "{rel} #{index} {model}");
                    compared += 1;
                    match want {
                        Some((_, Touched::Road(_), _)) => road += 1,
                        Some((_, Touched::Obstacle(_), _)) => obstacle += 1,
                        None => {}
                    }
                }
            });
        }
    }
    assert!(
        compared >= 200 && road >= 20 && obstacle >= 20,
        "{compared} plans: {road} hit the road, {obstacle} an obstacle"
    );
}

/// The escape set holds the step's warm start: given a plan that is contact-free (scenario 8
/// case 11, unicycle: the offline bound's escape — brake and turn right, accelerate right,
/// straight, then left and brake), the controller hands out a contact-free plan, although its
/// SQP alone leaves that plan for one that is hit.
#[test]
fn a_contact_free_warm_start_is_not_lost() {
    let c = case("networks/two-lane-two-way/scenario-8.toml", 11);
    let s = c.mpc_settings();
    let (r, a) = (std::f64::consts::FRAC_PI_4, 4.0);
    let phases = [
        (1, [-r, -8.0]),
        (3, [-r, a]),
        (6, [0.0, a]),
        (10, [r, -8.0]),
        (s.horizon, [0.0, -8.0]),
    ];
    let warm: Vec<[f64; NU]> = (0..s.horizon).map(|k| phases.iter().find(|p| k < p.0).expect("phase").1).collect();
    let contact = |plan: &[[f64; NU]]| {
        with_scenery(&c, |scenery, x0| {
            let mut out = [None];
            Locator::default().first_contacts(scenery, x0, plan, &mut out);
            out[0]
        })
    };
    assert_eq!(contact(&warm), None, "the warm start is contact-free");
    let (x0, obstacles) = (c.ego_state(), c.obstacles());
    let mut sqp_only = c.clone();
    sqp_only.file.mpc.mitigation.escape = false;
    let mut ctrl = sqp_only.controller().expect("controller");
    ctrl.solve_from(&x0, &obstacles, &warm).expect("solves");
    let left = contact(ctrl.plan());
    assert!(left.is_some(), "the SQP alone leaves the warm start for a plan that is hit");
    let mut ctrl = c.controller().expect("controller");
    let out = ctrl.solve_from(&x0, &obstacles, &warm).expect("solves");
    assert_eq!((out.contact, contact(ctrl.plan())), (None, None), "SQP alone: {left:?}");
}

/// Scenario 8 case 3 (unicycle): the oncoming car cuts into the ego's lane; the escape is to
/// accelerate turning right, then turn back left into the lane. The escape set's swerves that
/// return find it where the SQP turns back too early: avoided by both rules.
#[test]
fn a_swerve_that_returns_avoids_the_car_cutting_in() {
    let c = case("networks/two-lane-two-way/scenario-8.toml", 3).with_protection(Protection::On);
    let r = c.run().expect("runs");
    assert!(matches!(r.outcome, Outcome::Success { .. }), "{}", r.outcome.summary());
    assert!(matches!(r.strict, Outcome::Success { .. }), "strict rule: {}", r.strict.summary());
    let rightmost = r.samples.iter().map(|s| s.ego[2]).fold(f64::INFINITY, f64::min);
    let last = r.samples.last().expect("steps");
    assert!(
        rightmost < -0.1 && last.ego[2] > rightmost + 0.1,
        "swerve right, then back: ψ min {rightmost}, last {}",
        last.ego[2]
    );
}

fn impact(c: &Case) -> (Outcome, f64) {
    let o = c.run().expect("runs").outcome;
    match o {
        Outcome::Collision { relative_speed, .. } => (o, relative_speed),
        other => panic!("{} should be unavoidable: {}", c.name, other.summary()),
    }
}

/// Scenario 3 case 8 (unicycle, protection on): the MPC's plan drives into the stopped car at
/// 27 m/s relative, off the driver zone, so by default it is kept; `slowest_contact` takes the
/// side-swipe of the moving car instead, still off the driver zone and far slower. Protection
/// off takes the side-swipe already. The reported speed is the relative one: the stopped car's
/// is the ego's own speed.
#[test]
fn slowest_contact_takes_the_slower_of_two_contacts_that_protect_the_driver() {
    let on = case("networks/highway-2lane/scenario-3.toml", 8).with_protection(Protection::On);
    let (kept, kept_speed) = impact(&on);
    let Outcome::Collision {
        ego_speed, driver_zone, ..
    } = kept
    else {
        unreachable!()
    };
    assert!(!driver_zone && (kept_speed - ego_speed).abs() < 1e-9, "{}", kept.summary());
    let mut slowest = on.clone();
    slowest.file.mpc.mitigation.slowest_contact = true;
    let (o, speed) = impact(&slowest);
    assert!(!o.driver_hit() && speed < 0.5 * kept_speed, "{} vs {}", o.summary(), kept.summary());
    let (off, off_speed) = impact(&on.clone().with_protection(Protection::Off));
    assert!(off_speed < 0.5 * kept_speed, "{} vs {}", off.summary(), kept.summary());
}
