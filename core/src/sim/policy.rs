//! What the closed loop drives: a [`Policy`] decides the inputs of the egos for one control
//! period; the [`Plant`] says what the loop integrates and checks. The MPC (one ego or K
//! cooperating egos) and the baselines (HJ reachability, GA+APF) are policies.

use crate::model::{AnyModel, NU};
use crate::mpc::{Controller, CoopController, Mode, PredictedContact, SolveStatus};
use crate::scene::{EgoBody, Obstacle, Road};
use serde::{Deserialize, Serialize};

/// What the closed loop integrates and checks: every ego's vehicle model and body, the road
/// (road departures), and the control period (s).
#[derive(Clone, Debug)]
pub struct Plant {
    pub model: AnyModel,
    pub body: EgoBody,
    pub road: Road,
    pub dt: f64,
}

/// The report of a policy that solves an optimisation (the MPC).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverReport {
    /// Energy at the first predicted state of the plan.
    pub energy_next: f64,
    pub status: SolveStatus,
    pub iterations: usize,
    /// Whether the plan still predicts a collision on the horizon.
    pub predicted_collision: bool,
    /// The thread's CPU time of the decision (s; the wall time is the sample's
    /// `solve_time`); null when the policy or the platform does not measure it.
    #[serde(default)]
    pub cpu_time: Option<f64>,
}

/// A policy's decision for one control period.
#[derive(Clone, Debug)]
pub struct Decision {
    /// The input of each ego, held over the period.
    pub u: Vec<[f64; NU]>,
    /// Wall-clock time the decision took (s).
    pub solve_time: f64,
    /// The solver's report, for policies that solve an optimisation.
    pub solver: Option<SolverReport>,
    /// Each ego's mode and predicted first contact (empty for policies without them).
    pub modes: Vec<Mode>,
    pub contacts: Vec<Option<PredictedContact>>,
}

/// The error a policy may return (bad input it was given, a missing resource).
pub type PolicyError = Box<dyn std::error::Error + Send + Sync>;

/// A closed-loop controller the simulator can drive: all policies run on the same plant, the
/// same collision checks and the same termination rule.
pub trait Policy {
    /// Decide the inputs to hold over the next period from the egos' states (one per ego) and
    /// the obstacles (current states and inputs).
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError>;
}

impl Policy for Controller {
    /// The one-ego view decides as the cooperative controller it is (K = 1).
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        CoopController::decide(self, egos, obstacles)
    }
}

impl Policy for CoopController {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        let o = self.step(egos, obstacles)?;
        Ok(Decision {
            u: o.u,
            solve_time: o.solve.solve_time,
            solver: Some(SolverReport {
                energy_next: o.solve.energy_next,
                status: o.solve.status,
                iterations: o.solve.iterations,
                predicted_collision: o.solve.predicted_collision,
                cpu_time: o.solve.cpu_time,
            }),
            modes: o.modes,
            contacts: o.contacts,
        })
    }
}

/// A policy whose first periods are given: each ego with an input in `first` (one entry per
/// ego, None: `inner`'s) holds it for `periods` control periods, then `inner` drives. `inner`
/// decides at every period, so that it is warm when it takes over (and drives the other egos
/// meanwhile). The offline bound uses it to continue other first moves with the controller
/// (`ecam bound`'s seeds).
#[derive(Clone, Debug)]
pub struct Prefixed<P> {
    pub inner: P,
    pub first: Vec<Option<[f64; NU]>>,
    pub periods: usize,
    done: usize,
}

impl<P: Policy> Prefixed<P> {
    pub fn new(inner: P, first: Vec<Option<[f64; NU]>>, periods: usize) -> Self {
        Prefixed {
            inner,
            first,
            periods,
            done: 0,
        }
    }
}

impl<P: Policy> Policy for Prefixed<P> {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        let mut d = self.inner.decide(egos, obstacles)?;
        if self.done < self.periods {
            for (u, f) in d.u.iter_mut().zip(&self.first) {
                if let Some(f) = f {
                    *u = *f;
                }
            }
        }
        self.done += 1;
        Ok(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Always decides `u` for every ego.
    struct Constant([f64; NU]);

    impl Policy for Constant {
        fn decide(&mut self, egos: &[Vec<f64>], _: &[Obstacle]) -> Result<Decision, PolicyError> {
            Ok(Decision {
                u: vec![self.0; egos.len()],
                solve_time: 0.0,
                solver: None,
                modes: vec![],
                contacts: vec![],
            })
        }
    }

    #[test]
    fn a_prefixed_policy_holds_its_first_inputs_then_defers() {
        let mut p = Prefixed::new(Constant([1.0, 2.0]), vec![Some([-1.0, 0.0]), Some([3.0, 4.0])], 2);
        let egos = vec![vec![0.0; 4]; 2];
        let us: Vec<Vec<[f64; NU]>> = (0..4).map(|_| p.decide(&egos, &[]).expect("decide").u).collect();
        assert_eq!(us[0], vec![[-1.0, 0.0], [3.0, 4.0]]);
        assert_eq!(us[1], us[0]);
        assert_eq!(us[2], vec![[1.0, 2.0]; 2]);
        assert_eq!(us[3], us[2]);
        // one ego's first move: the other is the inner policy's from the start
        let mut p = Prefixed::new(Constant([1.0, 2.0]), vec![None, Some([3.0, 4.0])], 1);
        assert_eq!(p.decide(&egos, &[]).expect("decide").u, vec![[1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(p.decide(&egos, &[]).expect("decide").u, vec![[1.0, 2.0]; 2]);
    }
}
