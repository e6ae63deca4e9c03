//! NSGA-II (Deb, Pratap, Agarwal & Meyarivan, IEEE TEC 6(2), 2002) on bounded real genes:
//! fast non-dominated sorting, crowding distance, binary tournament on the crowded-comparison
//! operator, simulated binary crossover (SBX) and polynomial mutation in their bounded forms
//! (Deb's reference implementation), and elitist (μ + λ) survival.
//!
//! Constraints are handled by constraint-domination: every evaluation carries a violation
//! `v ≥ 0` (0 = feasible); `a` dominates `b` when `v_a < v_b`, or when `v_a == v_b` and `a`
//! Pareto-dominates `b` in the objectives (all minimised). For feasible solutions this is
//! plain Pareto dominance; Deb (2002, section V) leaves equal violations undecided, we compare
//! their objectives, so that among equally bad solutions the better objectives still rank
//! first.
//!
//! Seeded and reproducible: all randomness comes from one [`Rng`] seeded by
//! [`Config::seed`]; offspring are generated (consuming random numbers) before any of them is
//! evaluated, so a run stopped by an evaluation budget is a prefix-exact function of
//! (seed, budget). A wall-clock budget stops at an evaluation boundary; the result is the same
//! as the evaluation budget equal to the count it reached.

use ecam_core::rng::Rng;
use serde::Serialize;
use std::time::{Duration, Instant};

/// The objectives (minimised) and the constraint violation of one candidate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evaluation {
    pub objectives: Vec<f64>,
    /// 0 = feasible; larger = worse.
    pub violation: f64,
}

impl Evaluation {
    pub fn feasible(objectives: Vec<f64>) -> Self {
        Evaluation {
            objectives,
            violation: 0.0,
        }
    }
}

/// A problem: bounds of the genes and the evaluation of a candidate.
pub trait Problem {
    /// Lower and upper bounds of every gene (equal lengths, lo < hi).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Evaluate a candidate inside the bounds. `objectives` must have the same length for
    /// every candidate; NaN objectives are treated as +∞.
    fn evaluate(&mut self, x: &[f64]) -> Evaluation;
}

/// Algorithm settings. Defaults are Deb (2002)'s: p_c = 0.9, η_c = 20, p_m = 1/n, η_m = 20.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Config {
    /// Population size N (even, ≥ 4).
    pub pop_size: usize,
    /// Probability that a pair of parents is crossed over.
    pub crossover_prob: f64,
    /// SBX distribution index η_c.
    pub eta_c: f64,
    /// Per-gene mutation probability; `None` = 1/n.
    pub mutation_prob: Option<f64>,
    /// Polynomial-mutation distribution index η_m.
    pub eta_m: f64,
    pub seed: u64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            pop_size: 100,
            crossover_prob: 0.9,
            eta_c: 20.0,
            mutation_prob: None,
            eta_m: 20.0,
            seed: 0,
        }
    }
}

/// When to stop. Both limits may be set; the first reached stops the run. At least one
/// candidate is always evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
pub struct Budget {
    /// Maximum number of evaluations (exactly reproducible).
    pub evaluations: Option<usize>,
    /// Maximum wall-clock time, checked before every evaluation.
    pub wall_clock: Option<Duration>,
}

impl Budget {
    pub fn evaluations(n: usize) -> Self {
        Budget {
            evaluations: Some(n),
            wall_clock: None,
        }
    }
    pub fn wall_clock(d: Duration) -> Self {
        Budget {
            evaluations: None,
            wall_clock: Some(d),
        }
    }
}

/// What stopped the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    Evaluations,
    WallClock,
}

/// A member of the population.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Individual {
    pub x: Vec<f64>,
    pub eval: Evaluation,
    /// Front index (0 = non-dominated).
    pub rank: usize,
    /// Crowding distance within its front (∞ at the front's extremes).
    pub crowding: f64,
}

/// The result of a run.
#[derive(Clone, Debug, Serialize)]
pub struct RunOutcome {
    /// The final population, sorted by (rank, crowding descending).
    pub population: Vec<Individual>,
    pub evaluations: usize,
    /// Completed generations after the initial population (a generation cut short by the
    /// budget is not counted, its evaluated offspring still compete for survival).
    pub generations: usize,
    pub elapsed: Duration,
    pub stopped_by: StopReason,
}

impl RunOutcome {
    /// The first front (rank 0) of the final population.
    pub fn front(&self) -> Vec<&Individual> {
        self.population.iter().filter(|i| i.rank == 0).collect()
    }
}

fn obj(e: &Evaluation, k: usize) -> f64 {
    let v = e.objectives[k];
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

/// Constraint-domination (module docs): does `a` dominate `b`?
pub fn dominates(a: &Evaluation, b: &Evaluation) -> bool {
    if a.violation < b.violation {
        return true;
    }
    if a.violation > b.violation {
        return false;
    }
    let mut better = false;
    for k in 0..a.objectives.len() {
        let (x, y) = (obj(a, k), obj(b, k));
        if x > y {
            return false;
        }
        if x < y {
            better = true;
        }
    }
    better
}

/// Fast non-dominated sort: the fronts as index lists, best first (Deb 2002, Fig. 1).
pub fn fast_non_dominated_sort(evals: &[&Evaluation]) -> Vec<Vec<usize>> {
    let n = evals.len();
    let mut dominated_by: Vec<Vec<usize>> = vec![vec![]; n];
    let mut count = vec![0usize; n];
    let mut fronts: Vec<Vec<usize>> = vec![vec![]];
    for p in 0..n {
        for q in 0..n {
            if p == q {
                continue;
            }
            if dominates(evals[p], evals[q]) {
                dominated_by[p].push(q);
            } else if dominates(evals[q], evals[p]) {
                count[p] += 1;
            }
        }
        if count[p] == 0 {
            fronts[0].push(p);
        }
    }
    let mut i = 0;
    while !fronts[i].is_empty() {
        let mut next = vec![];
        for &p in &fronts[i] {
            for &q in &dominated_by[p] {
                count[q] -= 1;
                if count[q] == 0 {
                    next.push(q);
                }
            }
        }
        i += 1;
        fronts.push(next);
    }
    fronts.pop();
    fronts
}

/// Crowding distances of the members `front` of `evals` (same order as `front`).
pub fn crowding_distance(evals: &[&Evaluation], front: &[usize]) -> Vec<f64> {
    let l = front.len();
    let mut d = vec![0.0; l];
    if l == 0 {
        return d;
    }
    if l <= 2 {
        return vec![f64::INFINITY; l];
    }
    let m = evals[front[0]].objectives.len();
    let mut order: Vec<usize> = (0..l).collect();
    for k in 0..m {
        order.sort_by(|&a, &b| obj(evals[front[a]], k).total_cmp(&obj(evals[front[b]], k)));
        let lo = obj(evals[front[order[0]]], k);
        let hi = obj(evals[front[order[l - 1]]], k);
        d[order[0]] = f64::INFINITY;
        d[order[l - 1]] = f64::INFINITY;
        let range = hi - lo;
        if !(range > 0.0 && range.is_finite()) {
            continue;
        }
        for w in 1..l - 1 {
            let gap = obj(evals[front[order[w + 1]]], k) - obj(evals[front[order[w - 1]]], k);
            d[order[w]] += gap / range;
        }
    }
    d
}

/// Rank and crowd `pool`, and keep the best `n` (all of them when fewer): whole fronts first,
/// the last front cut by crowding distance (larger first; ties by pool order).
fn survive(pool: Vec<(Vec<f64>, Evaluation)>, n: usize) -> Vec<Individual> {
    let evals: Vec<&Evaluation> = pool.iter().map(|p| &p.1).collect();
    let fronts = fast_non_dominated_sort(&evals);
    let mut keep: Vec<(usize, usize, f64)> = vec![]; // (pool index, rank, crowding)
    for (r, f) in fronts.iter().enumerate() {
        if keep.len() >= n {
            break;
        }
        let cd = crowding_distance(&evals, f);
        let mut members: Vec<(usize, f64)> = f.iter().copied().zip(cd).collect();
        if keep.len() + members.len() > n {
            members.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            members.truncate(n - keep.len());
        }
        keep.extend(members.into_iter().map(|(i, c)| (i, r, c)));
    }
    keep.sort_by(|a, b| a.1.cmp(&b.1).then(b.2.total_cmp(&a.2)).then(a.0.cmp(&b.0)));
    let mut slots: Vec<Option<(Vec<f64>, Evaluation)>> = pool.into_iter().map(Some).collect();
    keep.into_iter()
        .filter_map(|(i, rank, crowding)| slots[i].take().map(|(x, eval)| Individual { x, eval, rank, crowding }))
        .collect()
}

/// Crowded-comparison binary tournament: lower rank wins, then larger crowding, else a coin.
fn tournament<'a>(pop: &'a [Individual], rng: &mut Rng) -> &'a Individual {
    let a = &pop[rng.below(pop.len())];
    let b = &pop[rng.below(pop.len())];
    if a.rank != b.rank {
        return if a.rank < b.rank { a } else { b };
    }
    if a.crowding != b.crowding {
        return if a.crowding > b.crowding { a } else { b };
    }
    if rng.uniform() < 0.5 {
        a
    } else {
        b
    }
}

/// Bounded SBX of two parents (Deb & Agrawal 1995; the bounded form of Deb's NSGA-II code):
/// each gene is crossed with probability 1/2; children stay in [lo, hi].
pub fn sbx(p1: &[f64], p2: &[f64], lo: &[f64], hi: &[f64], eta: f64, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let mut c1 = p1.to_vec();
    let mut c2 = p2.to_vec();
    for i in 0..p1.len() {
        if rng.uniform() > 0.5 || (p1[i] - p2[i]).abs() <= 1e-14 {
            continue;
        }
        let (y1, y2) = if p1[i] < p2[i] { (p1[i], p2[i]) } else { (p2[i], p1[i]) };
        let (yl, yu) = (lo[i], hi[i]);
        let u = rng.uniform();
        let betaq = |beta: f64| -> f64 {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            if u <= 1.0 / alpha {
                (u * alpha).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
            }
        };
        let bq1 = betaq(1.0 + 2.0 * (y1 - yl) / (y2 - y1));
        let a = (0.5 * ((y1 + y2) - bq1 * (y2 - y1))).clamp(yl, yu);
        let bq2 = betaq(1.0 + 2.0 * (yu - y2) / (y2 - y1));
        let b = (0.5 * ((y1 + y2) + bq2 * (y2 - y1))).clamp(yl, yu);
        if rng.uniform() <= 0.5 {
            c1[i] = b;
            c2[i] = a;
        } else {
            c1[i] = a;
            c2[i] = b;
        }
    }
    (c1, c2)
}

/// Bounded polynomial mutation (Deb & Goyal 1996; the form of Deb's NSGA-II code): each gene
/// mutates with probability `pm`; the result stays in [lo, hi].
pub fn polynomial_mutation(x: &mut [f64], lo: &[f64], hi: &[f64], eta: f64, pm: f64, rng: &mut Rng) {
    for i in 0..x.len() {
        if rng.uniform() >= pm {
            continue;
        }
        let (yl, yu) = (lo[i], hi[i]);
        let y = x[i];
        let d1 = (y - yl) / (yu - yl);
        let d2 = (yu - y) / (yu - yl);
        let u = rng.uniform();
        let p = 1.0 / (eta + 1.0);
        let dq = if u <= 0.5 {
            let v = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0);
            v.powf(p) - 1.0
        } else {
            let v = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0);
            1.0 - v.powf(p)
        };
        x[i] = (y + dq * (yu - yl)).clamp(yl, yu);
    }
}

/// Invalid settings or bounds: the setting, its value and what it must be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("NSGA-II {field} = {value}: {why}")]
pub struct ConfigError {
    pub field: String,
    pub value: String,
    pub why: String,
}

fn check(cfg: &Config, budget: &Budget, lo: &[f64], hi: &[f64]) -> Result<(), ConfigError> {
    let e = |field: &str, value: String, why: &str| {
        Err(ConfigError {
            field: field.into(),
            value,
            why: why.into(),
        })
    };
    if cfg.pop_size < 4 || cfg.pop_size % 2 != 0 {
        return e("pop_size", cfg.pop_size.to_string(), "must be even and >= 4");
    }
    if !(0.0..=1.0).contains(&cfg.crossover_prob) {
        return e("crossover_prob", cfg.crossover_prob.to_string(), "must be in [0, 1]");
    }
    if let Some(p) = cfg.mutation_prob {
        if !(0.0..=1.0).contains(&p) {
            return e("mutation_prob", p.to_string(), "must be in [0, 1]");
        }
    }
    for (name, v) in [("eta_c", cfg.eta_c), ("eta_m", cfg.eta_m)] {
        if !(v >= 0.0 && v.is_finite()) {
            return e(name, v.to_string(), "must be finite and >= 0");
        }
    }
    if budget.evaluations.is_none() && budget.wall_clock.is_none() {
        return e("budget", "none".into(), "set an evaluation count, a wall-clock limit, or both");
    }
    if budget.evaluations == Some(0) {
        return e("budget.evaluations", "0".into(), "must be >= 1");
    }
    if lo.len() != hi.len() || lo.is_empty() {
        return e(
            "bounds",
            format!("{} lower and {} upper", lo.len(), hi.len()),
            "need equal counts, >= 1",
        );
    }
    for i in 0..lo.len() {
        if !(lo[i] < hi[i] && lo[i].is_finite() && hi[i].is_finite()) {
            return e(
                &format!("bounds of gene {i}"),
                format!("[{}, {}]", lo[i], hi[i]),
                "need finite lo < hi",
            );
        }
    }
    Ok(())
}

/// Run NSGA-II on `problem` until the budget is spent.
pub fn run(problem: &mut dyn Problem, cfg: &Config, budget: Budget) -> Result<RunOutcome, ConfigError> {
    let (lo, hi) = problem.bounds();
    check(cfg, &budget, &lo, &hi)?;
    let n = lo.len();
    let pm = cfg.mutation_prob.unwrap_or(1.0 / n as f64);
    let mut rng = Rng::new(cfg.seed);
    let t0 = Instant::now();
    let mut evaluations = 0usize;
    let spent = |evaluations: usize| -> Option<StopReason> {
        if evaluations >= 1 {
            if budget.evaluations.is_some_and(|m| evaluations >= m) {
                return Some(StopReason::Evaluations);
            }
            if budget.wall_clock.is_some_and(|w| t0.elapsed() >= w) {
                return Some(StopReason::WallClock);
            }
        }
        None
    };
    // initial population: uniform in the bounds
    let init: Vec<Vec<f64>> = (0..cfg.pop_size)
        .map(|_| (0..n).map(|i| rng.range(lo[i], hi[i])).collect())
        .collect();
    let mut pool = vec![];
    let mut stop = None;
    for x in init {
        if let Some(s) = spent(evaluations) {
            stop = Some(s);
            break;
        }
        let e = problem.evaluate(&x);
        evaluations += 1;
        pool.push((x, e));
    }
    let mut pop = survive(pool, cfg.pop_size);
    let mut generations = 0;
    while stop.is_none() {
        // offspring: all random numbers drawn before any evaluation
        let mut kids: Vec<Vec<f64>> = Vec::with_capacity(cfg.pop_size);
        while kids.len() < cfg.pop_size {
            let a = tournament(&pop, &mut rng);
            let b = tournament(&pop, &mut rng);
            let (mut c1, mut c2) = if rng.uniform() < cfg.crossover_prob {
                sbx(&a.x, &b.x, &lo, &hi, cfg.eta_c, &mut rng)
            } else {
                (a.x.clone(), b.x.clone())
            };
            polynomial_mutation(&mut c1, &lo, &hi, cfg.eta_m, pm, &mut rng);
            polynomial_mutation(&mut c2, &lo, &hi, cfg.eta_m, pm, &mut rng);
            kids.push(c1);
            kids.push(c2);
        }
        let mut pool: Vec<(Vec<f64>, Evaluation)> = pop.into_iter().map(|i| (i.x, i.eval)).collect();
        let mut complete = true;
        for x in kids {
            if let Some(s) = spent(evaluations) {
                stop = Some(s);
                complete = false;
                break;
            }
            let e = problem.evaluate(&x);
            evaluations += 1;
            pool.push((x, e));
        }
        pop = survive(pool, cfg.pop_size);
        if complete {
            generations += 1;
            stop = spent(evaluations);
        }
    }
    Ok(RunOutcome {
        population: pop,
        evaluations,
        generations,
        elapsed: t0.elapsed(),
        stopped_by: stop.unwrap_or(StopReason::Evaluations),
    })
}
