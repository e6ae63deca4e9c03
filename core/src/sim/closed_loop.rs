//! The closed loop, for K ≥ 1 egos: the policy decides every control period T, the plant
//! integrates every ego with RK4 sub-steps (inputs held), the obstacles follow their known
//! inputs, and collisions (every ego against obstacles, road and the other egos) are checked
//! at every sub-step and stop the run. A collision-free run ends when no ego–obstacle or
//! ego–ego distance decreased for `hold` seconds (the paper's rule), or at `t_max`.
//! [`run`] is the one-ego case with one-ego records.
//!
//! Swept checks: a period has at least `substeps` sub-steps, and more when the vehicles are
//! fast, so that between two checks no vehicle moves by more than [`super::SWEEP_STEP`] relative to
//! an ego (translation plus rotation of its corners). An overlap can then only fall between two
//! checks if it is shallower than half of that along the motion: no collision is stepped over.
//!
//! Two rules decide a run: the paper's (above), and a strict one that runs to the fixed time
//! `strict_until` (3 s) and counts every obstacle, road or ego contact before it. The run goes
//! on until both have decided; the samples cover the whole of it.

use super::motion::{Event, Motion};
use super::outcome::{EndReason, Outcome};
use super::policy::{Plant, Policy, PolicyError, SolverReport};
use super::SimConfig;
use crate::model::NU;
use crate::mpc::{Mode, PredictedContact};
use crate::scene::Obstacle;
use serde::{Deserialize, Serialize};

/// Errors of a run (never a collision or a failed solve: those are outcomes and statuses).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Policy(PolicyError),
    #[error("the policy returned {got} inputs for {want} egos")]
    InputCount { got: usize, want: usize },
}

/// One control period of a run of K egos.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoopSample {
    pub t: f64,
    /// State of each ego at t.
    pub egos: Vec<Vec<f64>>,
    /// Input of each ego applied over [t, t + T).
    pub u: Vec<[f64; NU]>,
    /// Uncontrolled obstacles' states [X, Y, ψ, u] at t.
    pub obstacles: Vec<[f64; 4]>,
    /// `distances[e][o]`: ego e to uncontrolled obstacle o at t (m; 0 when overlapping).
    pub distances: Vec<Vec<f64>>,
    /// Distances between egos at t, pairs (0,1), (0,2), …, (1,2), … (m).
    pub ego_distances: Vec<f64>,
    pub solve_time: f64,
    /// The solver's report (energy_next, status, iterations, predicted_collision), for
    /// policies that solve an optimisation.
    #[serde(flatten)]
    pub solver: Option<SolverReport>,
    /// Each ego's mode and predicted first contact (empty for policies without them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<Mode>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<Option<PredictedContact>>,
}

/// A finished run of K egos.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoopRunResult {
    /// Where each ego comes from: `None` for the scenario's ego, `Some(i)` for obstacle i.
    pub ego_sources: Vec<Option<usize>>,
    /// Scenario indices of the uncontrolled obstacles (the order of `obstacles` in samples).
    pub obstacle_indices: Vec<usize>,
    /// Outcome per ego, by the paper's rule (the run ends once no distance decreased for
    /// `hold`).
    pub outcomes: Vec<Outcome>,
    /// Outcome per ego by the strict rule: every contact until `strict_until` counts.
    pub strict: Vec<Outcome>,
    pub samples: Vec<CoopSample>,
    pub final_egos: Vec<Vec<f64>>,
    pub final_obstacles: Vec<[f64; 4]>,
    pub dt: f64,
}

impl CoopRunResult {
    /// Whether every ego ended without a collision (and the run was not stopped).
    pub fn all_success(&self) -> bool {
        self.outcomes.iter().all(|o| o.is_success())
    }
    /// Solve times of all steps (s).
    pub fn solve_times(&self) -> Vec<f64> {
        self.samples.iter().map(|s| s.solve_time).collect()
    }
    /// The thread CPU times of the steps that measured one (s).
    pub fn cpu_times(&self) -> Vec<f64> {
        self.samples.iter().filter_map(|s| s.solver?.cpu_time).collect()
    }
    /// The state trajectory of ego `e` (one state per control period, then the final state).
    pub fn ego_trajectory(&self, e: usize) -> Vec<Vec<f64>> {
        let mut v: Vec<Vec<f64>> = self.samples.iter().map(|s| s.egos[e].clone()).collect();
        if let Some(f) = self.final_egos.get(e) {
            v.push(f.clone());
        }
        v
    }
}

/// One control period of a one-ego run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    /// Ego state at t.
    pub ego: Vec<f64>,
    /// Input applied over [t, t + T).
    pub u: [f64; NU],
    /// Obstacle states [X, Y, ψ, u] at t.
    pub obstacles: Vec<[f64; 4]>,
    /// Distances from the ego to each obstacle at t (m; 0 when overlapping).
    pub distances: Vec<f64>,
    pub solve_time: f64,
    /// The solver's report, for policies that solve an optimisation.
    #[serde(flatten)]
    pub solver: Option<SolverReport>,
    /// The mode of the step (avoidance or mitigation), for the MPC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<Mode>,
    /// The plan's predicted first contact, when it predicted a collision.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<PredictedContact>,
}

/// A finished one-ego run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunResult {
    /// The outcome by the paper's rule (the run ends once no distance decreased for `hold`).
    pub outcome: Outcome,
    /// The outcome by the strict rule: every contact until `strict_until` counts.
    pub strict: Outcome,
    /// Every control period of the run (it goes on until both rules have decided).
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
    /// The thread CPU times of the steps that measured one (s).
    pub fn cpu_times(&self) -> Vec<f64> {
        self.samples.iter().filter_map(|s| s.solver?.cpu_time).collect()
    }
    /// The input applied in each control period (a seed for the offline bound).
    pub fn inputs(&self) -> Vec<[f64; NU]> {
        self.samples.iter().map(|s| s.u).collect()
    }
    /// Control periods the MPC spent in mitigation mode.
    pub fn mitigation_steps(&self) -> usize {
        self.samples.iter().filter(|s| s.mode == Some(Mode::Mitigate)).count()
    }
}

/// The start of a run.
#[derive(Clone, Copy)]
pub struct Start<'a> {
    /// Initial state of each ego.
    pub egos: &'a [Vec<f64>],
    /// The uncontrolled obstacles' initial states, sizes and inputs.
    pub obstacles: &'a [Obstacle],
    /// Each obstacle's index in the scenario (reported in hits, passed to `schedule`).
    pub obstacle_ids: &'a [usize],
    /// `schedule(t, id)`: the inputs of obstacle `id` from time t on (None keeps them).
    pub schedule: &'a dyn Fn(f64, usize) -> Option<[f64; 2]>,
}

impl std::fmt::Debug for Start<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Start")
            .field("egos", &self.egos)
            .field("obstacles", &self.obstacles)
            .field("obstacle_ids", &self.obstacle_ids)
            .finish_non_exhaustive()
    }
}

/// Run the closed loop of K egos under `policy` (see the module docs).
pub fn run_egos(policy: &mut dyn Policy, plant: &Plant, start: Start, cfg: &SimConfig) -> Result<CoopRunResult, SimError> {
    let ne = start.egos.len();
    let ids = start.obstacle_ids;
    let finish =
        |outcomes: Vec<Outcome>, strict: Vec<Outcome>, samples: Vec<CoopSample>, z: Vec<Vec<f64>>, obs: &[Obstacle]| CoopRunResult {
            ego_sources: vec![None; ne],
            obstacle_indices: ids.to_vec(),
            outcomes,
            strict,
            samples,
            final_egos: z,
            final_obstacles: obs.iter().map(|o| o.state).collect(),
            dt: plant.dt,
        };
    let stopped = |t: f64, hits: Vec<(usize, Outcome)>| -> Vec<Outcome> {
        let mut out = vec![Outcome::Stopped { t }; ne];
        for (e, o) in hits {
            out[e] = o;
        }
        out
    };
    let mut m = match Motion::start(plant, cfg, start.egos, start.obstacles, ids) {
        Ok(m) => m,
        Err(hits) => {
            let out = stopped(0.0, hits);
            return Ok(finish(out.clone(), out, vec![], start.egos.to_vec(), start.obstacles));
        }
    };
    let mut samples = Vec::new();
    // the paper's rule and the strict rule each decide once; the run goes on until both have
    let (mut paper, mut strict): (Option<Vec<Outcome>>, Option<Vec<Outcome>>) = (None, None);
    loop {
        m.schedule(start.schedule);
        let d = policy.decide(&m.z, &m.obstacles).map_err(SimError::Policy)?;
        if d.u.len() != ne {
            return Err(SimError::InputCount { got: d.u.len(), want: ne });
        }
        samples.push(CoopSample {
            t: m.t,
            egos: m.z.clone(),
            u: d.u.clone(),
            obstacles: m.obstacles.iter().map(|o| o.state).collect(),
            distances: m.d.clone(),
            ego_distances: m.de.clone(),
            solve_time: d.solve_time,
            solver: d.solver,
            modes: d.modes,
            contacts: d.contacts,
        });
        match m.period(&d.u) {
            Some(Event::Collision(hits)) => {
                let out = stopped(m.t, hits);
                let p = paper.unwrap_or_else(|| out.clone());
                let s = strict.unwrap_or(out);
                return Ok(finish(p, s, samples, m.z, &m.obstacles));
            }
            Some(Event::Settled(reason)) => {
                paper.get_or_insert_with(|| vec![Outcome::Success { t_end: m.t, reason }; ne]);
            }
            None => {}
        }
        if strict.is_none() && (m.t >= cfg.strict_until - 1e-9 || m.at_time_limit()) {
            let reason = if m.at_time_limit() {
                EndReason::TimeLimit
            } else {
                EndReason::FixedTime
            };
            strict = Some(vec![Outcome::Success { t_end: m.t, reason }; ne]);
        }
        if m.at_time_limit() {
            paper.get_or_insert_with(|| {
                vec![
                    Outcome::Success {
                        t_end: m.t,
                        reason: EndReason::TimeLimit
                    };
                    ne
                ]
            });
        }
        if let (Some(p), Some(s)) = (&paper, &strict) {
            return Ok(finish(p.clone(), s.clone(), samples, m.z, &m.obstacles));
        }
    }
}

/// Run the closed loop of one ego from `ego0` with `obstacles` (their inputs follow
/// `schedule(t, i)`, i their index in `obstacles`).
pub fn run(
    policy: &mut dyn Policy,
    plant: &Plant,
    ego0: &[f64],
    obstacles: &[Obstacle],
    schedule: &dyn Fn(f64, usize) -> Option<[f64; 2]>,
    cfg: &SimConfig,
) -> Result<RunResult, SimError> {
    let ids: Vec<usize> = (0..obstacles.len()).collect();
    let egos = [ego0.to_vec()];
    let start = Start {
        egos: &egos,
        obstacles,
        obstacle_ids: &ids,
        schedule,
    };
    let r = run_egos(policy, plant, start, cfg)?;
    let mut final_egos = r.final_egos;
    Ok(RunResult {
        outcome: r.outcomes.into_iter().next().unwrap_or(Outcome::Stopped { t: 0.0 }),
        strict: r.strict.into_iter().next().unwrap_or(Outcome::Stopped { t: 0.0 }),
        samples: r
            .samples
            .into_iter()
            .map(|s| Sample {
                t: s.t,
                ego: s.egos.into_iter().next().unwrap_or_default(),
                u: s.u[0],
                obstacles: s.obstacles,
                distances: s.distances.into_iter().next().unwrap_or_default(),
                solve_time: s.solve_time,
                solver: s.solver,
                mode: s.modes.first().copied(),
                contact: s.contacts.into_iter().next().flatten(),
            })
            .collect(),
        final_ego: final_egos.pop().unwrap_or_default(),
        final_obstacles: r.final_obstacles,
        dt: r.dt,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{AnyModel, Unicycle};
    use crate::scene::tests::highway_2lane;
    use crate::scene::EgoBody;
    use crate::sim::motion::swept_substeps;
    use crate::sim::{Decision, Hit};

    /// Holds the inputs at zero.
    struct Coast;
    impl Policy for Coast {
        fn decide(&mut self, egos: &[Vec<f64>], _: &[Obstacle]) -> Result<Decision, PolicyError> {
            Ok(Decision {
                u: vec![[0.0; NU]; egos.len()],
                solve_time: 0.0,
                solver: None,
                modes: vec![],
                contacts: vec![],
            })
        }
    }

    #[test]
    fn a_1000_m_per_s_obstacle_cannot_pass_through_the_ego_between_checks() {
        // A 1 m × 1 m object crossing the ego's lane at 1000 m/s: with 10 sub-steps of 5 ms it
        // would jump 5 m per check, over the 2.8 m in which it overlaps the ego (at y = −3, 2,
        // 7, … against the ego's 4.0 … 6.8).
        let plant = Plant {
            model: AnyModel::Unicycle(Unicycle::default()),
            body: EgoBody::default(),
            road: highway_2lane(),
            dt: 0.05,
        };
        let debris = Obstacle {
            state: [0.5, -18.0, std::f64::consts::FRAC_PI_2, 1000.0],
            inputs: [0.0, 0.0],
            length: 1.0,
            width: 1.0,
            weight: 1.0,
        };
        let keep = |_: f64, _: usize| None;
        let r = run(
            &mut Coast,
            &plant,
            &[0.0, 5.4, 0.0, 20.0],
            std::slice::from_ref(&debris),
            &keep,
            &SimConfig::default(),
        )
        .expect("runs");
        match r.outcome {
            Outcome::Collision { t, with, .. } => {
                assert_eq!(with, Hit::Obstacle { index: 0 });
                assert!((0.02..0.03).contains(&t), "crossing at t = {t}");
            }
            other => panic!("the crossing must be a collision, got {}", other.summary()),
        }
        // at the study's speeds the period keeps its 10 sub-steps
        let z = vec![vec![0.0, 5.4, 0.0, 30.0]];
        let o = Obstacle {
            state: [40.0, 5.4, std::f64::consts::PI, 30.0],
            ..debris
        };
        assert_eq!(swept_substeps(&plant, &z, &[[0.5, 4.0]], &[o], 0.05, 10), 10);
    }
}
