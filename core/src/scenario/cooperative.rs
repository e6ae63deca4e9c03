//! A case with `cooperative` obstacles run as K egos of one cooperative MPC (paper Case IV).

use super::Case;
use crate::mpc::{CoopController, MpcError, PairHessian};
use crate::scene::Obstacle;
use crate::sim::{self, CoopRunResult, SimError};

/// The controlled egos of a case and the obstacles among them ([`Case::parties`]).
#[derive(Clone, Debug)]
pub struct Parties {
    /// The egos' initial states: the scenario's ego first.
    pub egos: Vec<Vec<f64>>,
    /// The uncontrolled obstacles, and the scenario index of each.
    pub obstacles: Vec<Obstacle>,
    pub obstacle_ids: Vec<usize>,
    /// Where each ego comes from: `None` for the scenario's ego, `Some(i)` for obstacle i.
    pub sources: Vec<Option<usize>>,
}

impl Case {
    /// The closed loop with the scenario's ego and its `cooperative` obstacles as egos of one
    /// [`CoopController`] (same model and body as the ego; the obstacles' states as initial
    /// states, their inputs ignored); the other obstacles follow their inputs and schedules.
    pub fn run_cooperative(&self) -> Result<CoopRunResult, SimError> {
        self.run_cooperative_with(PairHessian::default())
    }

    /// [`Case::run_cooperative`] with a chosen approximation of the ego–ego Hessian blocks.
    pub fn run_cooperative_with(&self, pair_hessian: PairHessian) -> Result<CoopRunResult, SimError> {
        let mut ctrl = self.cooperative_controller().map_err(|e| SimError::Policy(e.into()))?;
        ctrl.set_pair_hessian(pair_hessian);
        self.run_cooperative_policy(&mut ctrl)
    }

    /// The [`CoopController`] of the case's egos ([`Case::parties`] with its cooperative
    /// vehicles): the case's model, settings, body and road.
    pub fn cooperative_controller(&self) -> Result<CoopController, MpcError> {
        let k = 1 + self.cooperative_indices()?.len();
        CoopController::new(self.model(), self.mpc_settings(), self.body(), self.road.clone(), k)
    }

    /// The closed loop of the case's egos (the scenario's ego and its `cooperative` vehicles)
    /// driven by `policy` among the other obstacles, which follow their inputs and schedules.
    pub fn run_cooperative_policy(&self, policy: &mut dyn sim::Policy) -> Result<CoopRunResult, SimError> {
        let p = self.parties(true).map_err(|e| SimError::Policy(e.into()))?;
        let schedule = self.schedule();
        let start = sim::Start {
            egos: &p.egos,
            obstacles: &p.obstacles,
            obstacle_ids: &p.obstacle_ids,
            schedule: &schedule,
        };
        let mut r = sim::run_egos(policy, &self.plant(), start, &self.file.sim)?;
        r.ego_sources = p.sources;
        Ok(r)
    }

    /// Who is controlled and who is not: with `cooperative` the scenario's ego and the file's
    /// `cooperative` vehicles as egos (same model as the ego; the vehicles' states as initial
    /// states, their inputs ignored) among the other obstacles; without, or when the file
    /// names none, the ego alone among all obstacles.
    pub fn parties(&self, cooperative: bool) -> Result<Parties, MpcError> {
        let all = self.obstacles();
        let coop = if cooperative { self.cooperative_indices()? } else { vec![] };
        let model = self.model();
        let mut egos = vec![self.ego_state()];
        egos.extend(coop.iter().map(|&i| model.state_from_unicycle(all[i].state)));
        let obstacle_ids: Vec<usize> = (0..all.len()).filter(|i| !coop.contains(i)).collect();
        Ok(Parties {
            egos,
            obstacles: obstacle_ids.iter().map(|&i| all[i].clone()).collect(),
            obstacle_ids,
            sources: std::iter::once(None).chain(coop.iter().map(|&i| Some(i))).collect(),
        })
    }

    /// The `cooperative` obstacle indices, checked (as loading does): distinct indices of
    /// obstacles in the file.
    pub fn cooperative_indices(&self) -> Result<Vec<usize>, MpcError> {
        let f = &self.file;
        if !f.cooperative_is_valid() {
            return Err(MpcError::Obstacle {
                index: f.cooperative.iter().copied().max().unwrap_or(0),
                field: "cooperative",
                value: format!("{:?}", f.cooperative),
                why: "must list distinct indices of obstacles in the file",
            });
        }
        Ok(f.cooperative.clone())
    }
}

#[cfg(test)]
mod tests {
    use crate::mpc::PairHessian;
    use crate::scenario::Case;
    use crate::sim::{Hit, Outcome};
    use std::path::PathBuf;
    use std::time::Instant;

    fn load(rel: &str) -> Case {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
        crate::scenario::load(&path).expect("scenario loads").remove(0)
    }

    /// The paper's Case IV claim: one controlled ego collides, two cooperating egos do not
    /// (met since the sub-stepped escape check of every plan; before it, the two egos touched
    /// at t = 0.60 s).
    #[test]
    fn case_iv_cooperation_avoids_the_collision_of_case_ii() {
        let single = load("networks/highway-2lane/case-ii.toml").run().expect("case II runs");
        assert!(!single.outcome.is_success(), "Case II with one controlled ego should collide");
        let r = load("networks/highway-2lane/case-iv.toml").run_cooperative().expect("case IV runs");
        assert!(r.all_success(), "{:?}", r.outcomes);
    }

    /// The paper's Case IV claim with the yaw-rate limit at 1 rad/s (the paper states no
    /// limits): one controlled ego collides, two cooperating egos do not.
    #[test]
    fn case_iv_with_one_rad_per_s_cooperation_avoids_the_collision() {
        let case = load("networks/highway-2lane/case-iv-r1.toml");
        assert_eq!(case.file.unicycle.r_max, 1.0);
        let single = case.run().expect("single-ego run");
        assert!(
            !single.outcome.is_success(),
            "one controlled ego should collide: {:?}",
            single.outcome
        );
        let r = case.run_cooperative().expect("case IV runs");
        assert!(r.all_success(), "{:?}", r.outcomes);
        // the egos keep apart over the whole run
        let closest = r
            .samples
            .iter()
            .flat_map(|s| s.ego_distances.iter().copied())
            .fold(f64::INFINITY, f64::min);
        eprintln!("Case IV (|r| <= 1): closest ego-ego distance {closest:.3} m");
        assert!(closest > 0.0);
    }

    /// What Case IV measures now: the single ego collides; with cooperation obstacle one is
    /// avoided (ego one passes under it), and the (later) contact is between the two egos.
    #[test]
    fn case_iv_measured_outcomes() {
        let single = load("networks/highway-2lane/case-ii.toml").run().expect("case II runs");
        eprintln!("Case II single ego: {}", single.outcome.summary());
        assert!(!single.outcome.is_success(), "{:?}", single.outcome);
        let case = load("networks/highway-2lane/case-iv.toml");
        assert_eq!(case.file.cooperative, vec![1]);
        let r = case.run_cooperative().expect("case IV runs");
        for (e, o) in r.outcomes.iter().enumerate() {
            eprintln!("Case IV ego {e}: {}", o.summary());
        }
        assert_eq!(r.ego_sources, vec![None, Some(1)]);
        assert_eq!(r.obstacle_indices, vec![0]);
        // obstacle one is not hit by either ego
        assert!(!r.outcomes.iter().any(|o| matches!(
            o,
            Outcome::Collision {
                with: Hit::Obstacle { .. },
                ..
            }
        )));
        let t_single = match single.outcome {
            Outcome::Collision { t, .. } => t,
            _ => f64::INFINITY,
        };
        let t_coop = r
            .outcomes
            .iter()
            .filter_map(|o| match o {
                Outcome::Collision { t, .. } => Some(*t),
                _ => None,
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            t_coop > t_single,
            "cooperation should at least delay the first contact: {t_coop} vs {t_single}"
        );
        let json = serde_json::to_string(&r).expect("serialisable");
        assert!(json.contains("outcomes") && json.contains("ego_distances"));
    }

    /// The 3-ego scenario: the single ego (`Case::run`, the other two as obstacles driving
    /// straight on) collides; the three egos together do not.
    #[test]
    fn three_ego_scenario_runs() {
        let case = load("networks/highway-3lane/case-iv-3egos.toml");
        assert_eq!(case.file.cooperative.len(), 2);
        let single = case.run().expect("single-ego run");
        eprintln!("3 egos, single-ego run: {}", single.outcome.summary());
        assert!(!single.outcome.is_success(), "{:?}", single.outcome);
        let r = case.run_cooperative().expect("3-ego case runs");
        for (e, o) in r.outcomes.iter().enumerate() {
            eprintln!("3 egos, ego {e}: {}", o.summary());
        }
        assert_eq!(r.outcomes.len(), 3);
        assert!(r.all_success(), "{:?}", r.outcomes);
        assert!(!r.samples.is_empty());
        assert!(r.samples.iter().all(|s| s.u.iter().flatten().all(|v| v.is_finite())));
    }

    /// Step times for K = 1, 2, 3 and both pair-Hessian options (run with `--release
    /// --ignored --nocapture`; figures in docs/cooperative.md).
    #[test]
    #[ignore]
    fn timing_k1_k2_k3() {
        for p in [PairHessian::Bfgs, PairHessian::FiniteDifference] {
            for (rel, name) in [
                ("networks/highway-2lane/case-ii.toml", "K=1 case-ii"),
                ("networks/highway-2lane/case-iv.toml", "K=2 case-iv"),
                ("networks/highway-3lane/case-iv-3egos.toml", "K=3 3egos"),
            ] {
                let mut case = load(rel);
                if name.starts_with("K=1") {
                    case.file.cooperative.clear();
                }
                let t0 = Instant::now();
                let r = case.run_cooperative_with(p).expect("runs");
                let mut ts = r.solve_times();
                ts.sort_by(|a, b| a.total_cmp(b));
                let med = ts[ts.len() / 2];
                let iters: usize = r.samples.iter().map(|s| s.solver.map_or(0, |r| r.iterations)).sum();
                let per_it: Vec<f64> = r
                    .samples
                    .iter()
                    .map(|s| s.solve_time / s.solver.map_or(1, |r| r.iterations.max(1)) as f64)
                    .collect();
                let mut pi = per_it.clone();
                pi.sort_by(|a, b| a.total_cmp(b));
                eprintln!(
                    "{p:?} {name}: {} steps, step median {:.2} ms, max {:.2} ms, {:.1} SQP iterations/step, median per iteration {:.3} ms, run {:.1} ms; {:?}",
                    ts.len(),
                    med * 1e3,
                    ts[ts.len() - 1] * 1e3,
                    iters as f64 / ts.len() as f64,
                    pi[pi.len() / 2] * 1e3,
                    t0.elapsed().as_secs_f64() * 1e3,
                    r.outcomes.iter().map(|o| o.summary()).collect::<Vec<_>>()
                );
            }
        }
    }
}
