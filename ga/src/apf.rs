//! GA+APF (paper section IV.B, Table 3): per case, NSGA-II tunes the potential function's
//! parameters, each candidate judged by running the APF+MPC closed loop with them.
//!
//! **Genes** (m = number of obstacles of the case; bounds in [`GaApfConfig`]):
//!
//! | gene | meaning | bounds (default) |
//! |---|---|---|
//! | g_i, i < m | log10 of obstacle i's weight multiplier: w_i = w_i,file · 10^g_i (eq. PEEQ's w_o, per obstacle) | [−1, 1] |
//! | g_m | log10 of the road weight multiplier: w_r = w_r,file · 10^g_m | [−1, 1] |
//! | g_{m+1} | the driver's point charge Q (C) | [0, 10] |
//!
//! Only the products λ_e λ_o w_o and Q λ_o w_o enter the energy, so the densities λ are not
//! separate genes: the weights already scale every term.
//!
//! **Objectives** (both minimised), measured along the closed-loop path (every control
//! period's state and the final one) in the *reference* field — the case's own charges and
//! weights, not the candidate's, since otherwise shrinking the weights would shrink the
//! energy without moving the path:
//!
//! - f1: the maximum potential energy of the whole ego (its four line charges, Q = 0) in the
//!   field of the obstacles and the road;
//! - f2: the maximum potential at the driver's seat (a unit point charge there).
//!
//! **Collisions** are a constraint (constraint-domination, see [`crate::nsga2`]): violation 0
//! for a collision-free run, 1 for a collision outside the driver zone, 2 for a collision
//! that touches the driver zone. A collision-free candidate therefore beats every colliding
//! one, a collision away from the driver beats one at the driver, and among equals the
//! objectives (measured up to the collision) decide.
//!
//! **Information**: the GA is an online method, so candidates are evaluated with what the
//! controller knows at t = 0: the obstacles' current states and inputs, held (their later
//! input changes, a case's `schedule`, are not known). The reported outcome is the true
//! closed loop (with the schedule) of the chosen parameters.
//!
//! **Choice** from the final population's first front: normalise each objective over the
//! front to [0, 1] and take the member closest (Euclidean) to the ideal point (0, 0); ties go
//! to the smaller f2 (driver), then to the earlier member of the population order.

use crate::nsga2::{self, Budget, Config, ConfigError, Evaluation, Problem, RunOutcome, StopReason};
use ecam_core::geometry::{v2, Pose, V2};
use ecam_core::scenario::{Case, Protection};
use ecam_core::scene::{Obstacle, Scene};
use ecam_core::sim::SimError;
use ecam_core::sim::{Outcome, RunResult};
use serde::Serialize;
use std::time::Instant;

/// Settings of GA+APF.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GaApfConfig {
    /// NSGA-II settings (population size, operators, seed).
    pub nsga: Config,
    /// Stop rule per case (the paper: 60 s wall clock).
    pub budget: Budget,
    /// Bounds of the log10 weight genes (obstacles and road).
    pub log10_weight: [f64; 2],
    /// Bounds of the driver charge Q (C).
    pub q: [f64; 2],
}

impl Default for GaApfConfig {
    fn default() -> Self {
        GaApfConfig {
            nsga: Config {
                pop_size: 16,
                ..Config::default()
            },
            budget: Budget::wall_clock(std::time::Duration::from_secs(60)),
            log10_weight: [-1.0, 1.0],
            q: [0.0, 10.0],
        }
    }
}

/// The potential-function parameters a gene vector stands for.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ApfParams {
    /// Per-obstacle weight multipliers (absolute: file weight × 10^g).
    pub obstacle_weights: Vec<f64>,
    /// Road weight w_r.
    pub w_road: f64,
    /// Driver charge Q (C).
    pub q_driver: f64,
}

/// One member of the final first front.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontMember {
    pub genes: Vec<f64>,
    pub params: ApfParams,
    /// [f1, f2]
    pub objectives: Vec<f64>,
    pub violation: f64,
}

/// The result of GA+APF on one case.
#[derive(Clone, Debug, Serialize)]
pub struct GaApfResult {
    /// The chosen member (selection rule in the module docs).
    pub chosen: FrontMember,
    /// The whole first front of the final population.
    pub front: Vec<FrontMember>,
    pub evaluations: usize,
    pub generations: usize,
    /// Wall time of the GA (the budget's clock), s.
    pub ga_time_s: f64,
    /// Wall time of the final closed-loop run with the chosen parameters, s.
    pub final_run_s: f64,
    pub stopped_by: StopReason,
    /// The closed loop of the chosen parameters on the true case (the reported outcome).
    pub run: RunResult,
}

impl GaApfResult {
    pub fn outcome(&self) -> &Outcome {
        &self.run.outcome
    }
}

/// Errors of GA+APF: bad settings or a controller error.
#[derive(Debug, Clone)]
pub enum GaApfError {
    Config(ConfigError),
    Mpc(String),
}

impl std::fmt::Display for GaApfError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GaApfError::Config(e) => write!(f, "{e}"),
            GaApfError::Mpc(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for GaApfError {}

/// Number of genes for a case.
pub fn n_genes(case: &Case) -> usize {
    case.file.obstacles.len() + 2
}

/// The parameters a gene vector stands for, on `case`.
pub fn params_of(case: &Case, genes: &[f64]) -> ApfParams {
    let m = case.file.obstacles.len();
    ApfParams {
        obstacle_weights: case
            .file
            .obstacles
            .iter()
            .zip(genes)
            .map(|(o, g)| o.weight * 10f64.powf(*g))
            .collect(),
        w_road: case.file.mpc.charges.w_road * 10f64.powf(genes[m]),
        q_driver: genes[m + 1],
    }
}

/// `case` with the candidate's parameters (protection on with Q = the gene).
pub fn apply(case: &Case, p: &ApfParams) -> Case {
    let mut c = case.clone().with_protection(Protection::On);
    for (o, w) in c.file.obstacles.iter_mut().zip(&p.obstacle_weights) {
        o.weight = *w;
    }
    c.file.mpc.charges.w_road = p.w_road;
    c.file.protection_q = p.q_driver;
    c
}

/// The two objectives of a run, in the reference field of `case` (module docs).
pub fn objectives(case: &Case, run: &RunResult) -> [f64; 2] {
    let mut charges = case.file.mpc.charges.clone();
    charges.q_driver = 0.0;
    let scene = Scene {
        body: case.body(),
        charges,
        road: case.road.clone(),
    };
    let shapes: Vec<Obstacle> = case.obstacles();
    let weights: Vec<f64> = shapes.iter().map(|o| o.weight).collect();
    let seat = scene.body.driver_seat;
    let mut f = [f64::NEG_INFINITY; 2];
    let mut corners: Vec<[V2; 4]> = Vec::with_capacity(shapes.len());
    let points = run
        .samples
        .iter()
        .map(|s| (&s.ego[..], &s.obstacles[..]))
        .chain(std::iter::once((&run.final_ego[..], &run.final_obstacles[..])));
    for (z, obs) in points {
        corners.clear();
        for (o, st) in shapes.iter().zip(obs) {
            let mut o = o.clone();
            o.state = *st;
            corners.push(o.corners());
        }
        let pose = Pose::new(z[0], z[1], z[2]);
        let e = scene.eval(pose, &corners, &weights).energy;
        let p = scene.potential_at(pose.to_world(v2(seat[0], seat[1])), &corners, &weights);
        f[0] = f[0].max(e);
        f[1] = f[1].max(p);
    }
    f
}

/// The constraint violation of an outcome (module docs).
pub fn violation(o: &Outcome) -> f64 {
    match o {
        Outcome::Success { .. } => 0.0,
        Outcome::Collision { driver_zone: false, .. } => 1.0,
        Outcome::Collision { driver_zone: true, .. } => 2.0,
        // one ego: never stopped by another ego's collision
        Outcome::Stopped { .. } => 1.0,
    }
}

/// The GA's view of a case: what the controller knows at t = 0 (no input schedule).
pub fn online_view(case: &Case) -> Case {
    let mut c = case.clone();
    for o in c.file.obstacles.iter_mut() {
        o.schedule.clear();
    }
    c
}

struct CaseProblem<'a> {
    view: Case,
    reference: &'a Case,
    cfg: &'a GaApfConfig,
    error: Option<SimError>,
}

impl Problem for CaseProblem<'_> {
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let m = self.view.file.obstacles.len();
        let mut lo = vec![self.cfg.log10_weight[0]; m + 1];
        let mut hi = vec![self.cfg.log10_weight[1]; m + 1];
        lo.push(self.cfg.q[0]);
        hi.push(self.cfg.q[1]);
        (lo, hi)
    }
    fn evaluate(&mut self, x: &[f64]) -> Evaluation {
        let c = apply(&self.view, &params_of(&self.view, x));
        match c.run() {
            Ok(run) => Evaluation {
                objectives: objectives(self.reference, &run).to_vec(),
                violation: violation(&run.outcome),
            },
            Err(e) => {
                self.error.get_or_insert(e);
                Evaluation {
                    objectives: vec![f64::INFINITY; 2],
                    violation: f64::INFINITY,
                }
            }
        }
    }
}

/// The selection rule (module docs): index into `front` of the chosen member.
pub fn choose(front: &[&nsga2::Individual]) -> usize {
    let m = front[0].eval.objectives.len();
    let mut lo = vec![f64::INFINITY; m];
    let mut hi = vec![f64::NEG_INFINITY; m];
    for i in front {
        for k in 0..m {
            lo[k] = lo[k].min(i.eval.objectives[k]);
            hi[k] = hi[k].max(i.eval.objectives[k]);
        }
    }
    let dist = |i: &nsga2::Individual| -> f64 {
        (0..m)
            .map(|k| {
                let r = hi[k] - lo[k];
                let v = if r > 0.0 && r.is_finite() {
                    (i.eval.objectives[k] - lo[k]) / r
                } else {
                    0.0
                };
                v * v
            })
            .sum::<f64>()
            .sqrt()
    };
    let mut best = 0;
    for j in 1..front.len() {
        let (a, b) = (dist(front[j]), dist(front[best]));
        let f2 = |i: &nsga2::Individual| i.eval.objectives[m - 1];
        if a < b || (a == b && f2(front[j]) < f2(front[best])) {
            best = j;
        }
    }
    best
}

/// Run GA+APF on `case`: tune, choose, and run the chosen parameters on the true case.
pub fn run_case(case: &Case, cfg: &GaApfConfig) -> Result<GaApfResult, GaApfError> {
    let mut problem = CaseProblem {
        view: online_view(case),
        reference: case,
        cfg,
        error: None,
    };
    let out: RunOutcome = nsga2::run(&mut problem, &cfg.nsga, cfg.budget).map_err(GaApfError::Config)?;
    if let Some(e) = problem.error {
        return Err(GaApfError::Mpc(format!("{}: {e}", case.name)));
    }
    let front = out.front();
    let k = choose(&front);
    let member = |i: &nsga2::Individual| FrontMember {
        genes: i.x.clone(),
        params: params_of(case, &i.x),
        objectives: i.eval.objectives.clone(),
        violation: i.eval.violation,
    };
    let chosen = member(front[k]);
    let t0 = Instant::now();
    let run = apply(case, &chosen.params)
        .run()
        .map_err(|e| GaApfError::Mpc(format!("{}: {e}", case.name)))?;
    Ok(GaApfResult {
        front: front.iter().map(|i| member(i)).collect(),
        chosen,
        evaluations: out.evaluations,
        generations: out.generations,
        ga_time_s: out.elapsed.as_secs_f64(),
        final_run_s: t0.elapsed().as_secs_f64(),
        stopped_by: out.stopped_by,
        run,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecam_core::scenario;
    use std::path::Path;

    fn case_i() -> Case {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks/highway-3lane/case-i.toml");
        scenario::load(&p).unwrap().remove(0)
    }

    #[test]
    fn neutral_genes_reproduce_apf_mpc_with_protection_on() {
        // multipliers 10^0 = 1 and Q = the file's 3 C: the candidate is the plain controller
        let c = case_i();
        let p = params_of(&c, &[0.0, 0.0, 3.0]);
        assert_eq!(p.obstacle_weights, vec![1.0]);
        assert_eq!(p.w_road, 1.0);
        let a = apply(&c, &p).run().unwrap();
        let b = c.clone().with_protection(Protection::On).run().unwrap();
        assert_eq!(a.outcome, b.outcome);
        assert_eq!(a.samples.len(), b.samples.len());
        // why the objectives are measured in the reference field: in the candidate's own field,
        // ten times the weights would give ten times the objectives on the very same path
        let heavy = apply(&c, &params_of(&c, &[1.0, 1.0, 3.0]));
        let [f1, f2] = objectives(&c, &a);
        let [h1, h2] = objectives(&heavy, &a);
        assert!((h1 - 10.0 * f1).abs() < 1e-9 * h1.abs() && (h2 - 10.0 * f2).abs() < 1e-9 * h2.abs());
        assert!(f1.is_finite() && f2.is_finite());
        // f2 is at least the seat potential at the start (the maximum includes t = 0)
        let mut charges = c.file.mpc.charges.clone();
        charges.q_driver = 0.0;
        let scene = Scene {
            body: c.body(),
            charges,
            road: c.road.clone(),
        };
        let z = &c.file.ego.state;
        let pose = Pose::new(z[0], z[1], z[2]);
        let seat = pose.to_world(v2(scene.body.driver_seat[0], scene.body.driver_seat[1]));
        let obs: Vec<[V2; 4]> = c.obstacles().iter().map(|o| o.corners()).collect();
        let p0 = scene.potential_at(seat, &obs, &[1.0]);
        assert!(f2 >= p0 && p0 > 0.0, "f2 = {f2}, start {p0}");
    }

    #[test]
    fn same_seed_and_evaluation_count_give_the_same_result() {
        let mut c = case_i();
        c.file.sim.t_max = 1.0; // keep the debug-build test short
        let cfg = |seed| GaApfConfig {
            nsga: Config {
                pop_size: 4,
                seed,
                ..Config::default()
            },
            budget: Budget::evaluations(6),
            ..GaApfConfig::default()
        };
        let a = run_case(&c, &cfg(7)).unwrap();
        let b = run_case(&c, &cfg(7)).unwrap();
        let d = run_case(&c, &cfg(8)).unwrap();
        assert_eq!(a.evaluations, 6);
        assert_eq!(a.generations, 0); // 4 initial + 2 of the first generation's 4 offspring
        assert_eq!(a.chosen, b.chosen);
        assert_eq!(a.front, b.front);
        assert_eq!(a.run.outcome, b.run.outcome);
        assert_ne!(a.chosen.genes, d.chosen.genes);
        // genes stay in their bounds; the chosen member is on the front
        for m in &a.front {
            assert!(m.genes[..2].iter().all(|g| (-1.0..=1.0).contains(g)));
            assert!((0.0..=10.0).contains(&m.genes[2]));
        }
        assert!(a.front.contains(&a.chosen));
        // no schedule in Case I: the evaluated violation is the reported outcome's
        assert_eq!(a.chosen.violation, violation(&a.run.outcome));
    }

    #[test]
    fn selection_rule_picks_the_compromise() {
        let ind = |f1: f64, f2: f64| nsga2::Individual {
            x: vec![f1],
            eval: Evaluation::feasible(vec![f1, f2]),
            rank: 0,
            crowding: 0.0,
        };
        // normalised: (0,1), (0.25,0.3), (0.5,0.1), (1,0): distances 1, 0.39, 0.51, 1
        let f = [ind(0.0, 10.0), ind(1.0, 3.0), ind(2.0, 1.0), ind(4.0, 0.0)];
        let r: Vec<&nsga2::Individual> = f.iter().collect();
        assert_eq!(choose(&r), 1);
        // a tie in distance goes to the smaller f2
        let g = [ind(0.0, 1.0), ind(1.0, 0.0)];
        let r: Vec<&nsga2::Individual> = g.iter().collect();
        assert_eq!(choose(&r), 1);
        // a single member
        assert_eq!(choose(&[&f[0]]), 0);
    }

    #[test]
    fn the_online_view_drops_later_input_changes_only() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks/highway-3lane/scenario-4.toml");
        let c = scenario::load(&p).unwrap().remove(0);
        assert!(c.file.obstacles.iter().any(|o| !o.schedule.is_empty()));
        let v = online_view(&c);
        assert!(v.file.obstacles.iter().all(|o| o.schedule.is_empty()));
        assert_eq!(v.obstacles(), c.obstacles());
    }
}
