//! The closed loop, for K ≥ 1 egos: the policy decides every control period T, the plant
//! integrates every ego with RK4 sub-steps (inputs held), the obstacles follow their known
//! inputs, and collisions (every ego against obstacles, road and the other egos) are checked
//! at every sub-step and stop the run. A collision-free run ends when no ego–obstacle or
//! ego–ego distance decreased for `hold` seconds (the paper's rule), or at `t_max`.
//! [`run`] is the one-ego case with one-ego records.
//!
//! Swept checks: a period has at least `substeps` sub-steps, and more when the vehicles are
//! fast, so that between two checks no vehicle moves by more than [`SWEEP_STEP`] relative to
//! an ego (translation plus rotation of its corners). An overlap can then only fall between two
//! checks if it is shallower than half of that along the motion: no collision is stepped over.

use super::collision::collisions;
use super::outcome::{EndReason, Outcome};
use super::policy::{Plant, Policy, PolicyError, SolverReport};
use super::SimConfig;
use crate::geometry::{polygon_distance, Pose, V2};
use crate::model::{VehicleModel, NU};
use crate::mpc::{Mode, PredictedContact};
use crate::scene::{EgoBody, Obstacle};
use serde::{Deserialize, Serialize};

/// The largest relative displacement (m) of any vehicle with respect to an ego between two
/// collision checks. At the study's speeds (≤ 65 m/s relative, T = 0.05 s) the default 10
/// sub-steps already keep below it; faster vehicles get more sub-steps.
pub const SWEEP_STEP: f64 = 0.5;

/// Sub-steps of the coming period: at least `min`, and enough that no vehicle moves by more
/// than [`SWEEP_STEP`] relative to an ego between two checks (speed bounds of the period: the
/// egos' velocity and yaw rate at the start, the obstacles' speed after a period of their
/// acceleration, rotation of the corners about the centre).
fn swept_substeps(plant: &Plant, z: &[Vec<f64>], u: &[[f64; NU]], obstacles: &[Obstacle], dt: f64, min: usize) -> usize {
    let radius = |l: f64, w: f64| 0.5 * l.hypot(w);
    let mut ego_v: f64 = 0.0;
    for (ze, ue) in z.iter().zip(u) {
        let mut dz = vec![0.0; ze.len()];
        plant.model.f(ze, ue, &mut dz);
        let v = dz[0].hypot(dz[1]) + dz[2].abs() * radius(plant.body.length, plant.body.width);
        ego_v = ego_v.max(v);
    }
    let mut obs_v: f64 = 0.0;
    for o in obstacles {
        let v = o.state[3].abs() + o.inputs[1].abs() * dt + o.inputs[0].abs() * radius(o.length, o.width);
        obs_v = obs_v.max(v);
    }
    // relative to an ego: the other egos move like it, obstacles and the road as they do
    let v_rel = if z.len() > 1 { 2.0 * ego_v } else { ego_v } + obs_v;
    let need = (v_rel * dt / SWEEP_STEP).ceil();
    if need.is_finite() && need > min as f64 {
        need.min(1e6) as usize
    } else {
        min
    }
}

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
    /// Outcome per ego.
    pub outcomes: Vec<Outcome>,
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
    pub outcome: Outcome,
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
    let (body, dt) = (&plant.body, plant.dt);
    let mut z: Vec<Vec<f64>> = start.egos.to_vec();
    let mut obstacles: Vec<Obstacle> = start.obstacles.to_vec();
    let ids = start.obstacle_ids;
    let ne = z.len();
    let finish = |outcomes: Vec<Outcome>, samples: Vec<CoopSample>, z: Vec<Vec<f64>>, obs: &[Obstacle]| CoopRunResult {
        ego_sources: vec![None; ne],
        obstacle_indices: ids.to_vec(),
        outcomes,
        samples,
        final_egos: z,
        final_obstacles: obs.iter().map(|o| o.state).collect(),
        dt,
    };
    let stopped = |t: f64, hits: Vec<(usize, Outcome)>| -> Vec<Outcome> {
        let mut out = vec![Outcome::Stopped { t }; ne];
        for (e, o) in hits {
            out[e] = o;
        }
        out
    };

    let mut t = 0.0;
    let mut samples = Vec::new();
    let hits = collisions(t, &z, &obstacles, ids, body, &plant.road);
    if !hits.is_empty() {
        return Ok(finish(stopped(t, hits), samples, z, &obstacles));
    }
    let (mut prev_d, mut prev_de) = distances(body, &z, &obstacles);
    let mut last_decrease = 0.0;
    loop {
        for (o, &id) in obstacles.iter_mut().zip(ids) {
            if let Some(u) = (start.schedule)(t, id) {
                o.inputs = u;
            }
        }
        let d = policy.decide(&z, &obstacles).map_err(SimError::Policy)?;
        if d.u.len() != ne {
            return Err(SimError::InputCount { got: d.u.len(), want: ne });
        }
        samples.push(CoopSample {
            t,
            egos: z.clone(),
            u: d.u.clone(),
            obstacles: obstacles.iter().map(|o| o.state).collect(),
            distances: prev_d.clone(),
            ego_distances: prev_de.clone(),
            solve_time: d.solve_time,
            solver: d.solver,
            modes: d.modes,
            contacts: d.contacts,
        });
        // plant and obstacles over one control period, checked at every sub-step
        let substeps = swept_substeps(plant, &z, &d.u, &obstacles, dt, cfg.substeps.max(1));
        let h = dt / substeps as f64;
        for s in 0..substeps {
            for (ze, u) in z.iter_mut().zip(&d.u) {
                plant.model.rk4(ze, u, h, 1);
            }
            for o in obstacles.iter_mut() {
                o.advance(h, 1);
            }
            let ts = t + (s + 1) as f64 * h;
            let hits = collisions(ts, &z, &obstacles, ids, body, &plant.road);
            if !hits.is_empty() {
                return Ok(finish(stopped(ts, hits), samples, z, &obstacles));
            }
        }
        t += dt;
        let (d, de) = distances(body, &z, &obstacles);
        let dec = d.iter().flatten().zip(prev_d.iter().flatten()).any(|(a, b)| *a < *b - cfg.eps)
            || de.iter().zip(&prev_de).any(|(a, b)| *a < *b - cfg.eps);
        if dec {
            last_decrease = t;
        }
        prev_d = d;
        prev_de = de;
        let reason = if t - last_decrease >= cfg.hold - 1e-9 {
            Some(EndReason::DistancesNonDecreasing)
        } else if t >= cfg.t_max - 1e-9 {
            Some(EndReason::TimeLimit)
        } else {
            None
        };
        if let Some(reason) = reason {
            return Ok(finish(vec![Outcome::Success { t_end: t, reason }; ne], samples, z, &obstacles));
        }
    }
}

/// Distances of every ego to every obstacle, and between the egos (pairs in order).
fn distances(body: &EgoBody, z: &[Vec<f64>], obs: &[Obstacle]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let c: Vec<[V2; 4]> = z.iter().map(|s| body.obb(Pose::new(s[0], s[1], s[2])).corners()).collect();
    let d = c
        .iter()
        .map(|ce| obs.iter().map(|o| polygon_distance(ce, &o.corners())).collect())
        .collect();
    let mut de = vec![];
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            de.push(polygon_distance(&c[i], &c[j]));
        }
    }
    (d, de)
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
