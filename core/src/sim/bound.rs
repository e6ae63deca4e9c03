//! Offline upper bounds: is a case avoidable at all, and if not, can the driver be protected?
//! A search, with no time limit, over open-loop piecewise-constant input sequences, each
//! simulated by the closed loop's own plant (`sim::motion`: the same sub-steps, collision
//! checks, obstacle schedules and termination rule):
//! 1. every combination of `levels` levels per input over the phases between `switches`, as a
//!    tree (a prefix that already collides prunes its subtree);
//! 2. the `seeds` (e.g. the controller's own inputs of the closed loop), whole and with every
//!    prefix continued by each constant input (by the strict rule also the prefixes at every
//!    [`RECOVERY_PHASE`] by two phases, one input for that long, then another);
//! 3. `random` fixed-seed random sequences switching every `random_phase`.
//!
//! A collision-free sequence proves the case avoidable; a first contact off the driver zone
//! proves the driver protectable. Not finding one is evidence, not proof, of the opposite.
//!
//! **K egos** (a case's `cooperative` vehicles, paper Case IV): the search is over the egos'
//! joint inputs, each candidate one input per ego, and a sequence is free when no ego touches
//! an obstacle, the road or another ego (the closed loop's own checks and rule, for all egos).
//! A joint input of K egos has (levels²)^K values, so the tree switches at
//! [`BoundConfig::joint_switches`] instead (K = 2: two phases, 81² = 6561 sequences like the
//! single ego's 9⁴; K ≥ 3: one phase), and the strict rule's recovery continuations are
//! searched for one ego only. Sequences are flat, period-major: the K inputs of period 0,
//! then of period 1, ...

use super::motion::{Event, Motion};
use super::outcome::Outcome;
use super::policy::Plant;
use super::SimConfig;
use crate::model::{AnyModel, VehicleModel, NU};
use crate::scene::Obstacle;
use serde::{Deserialize, Serialize};

/// Search budget.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundConfig {
    /// Input levels per input in the exhaustive part (≥ 2: the bounds, plus interior levels).
    pub levels: usize,
    /// Phase switch times (s) of the exhaustive part (rounded to control periods).
    pub switches: Vec<f64>,
    /// Random sequences after the exhaustive part.
    pub random: usize,
    /// Random sequences switch every this many seconds (rounded to control periods).
    pub random_phase: f64,
    pub seed: u64,
    /// The rule a collision-free sequence must satisfy.
    #[serde(default)]
    pub rule: BoundRule,
    /// Phase switch times (s) of the exhaustive part for K ≥ 2 egos, of which the first
    /// 4/K − 1 are used (K = 2: one switch, two phases; K ≥ 3: one phase).
    #[serde(default = "default_joint_switches")]
    pub joint_switches: Vec<f64>,
}

fn default_joint_switches() -> Vec<f64> {
    vec![0.3]
}

/// When a sequence counts as collision-free: the closed loop's two rules.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundRule {
    /// The paper's: no contact until the distances to all obstacles have stopped decreasing
    /// (`sim.hold`), or until `sim.t_max`.
    #[default]
    Paper,
    /// The strict rule: no obstacle, road or ego contact until `sim.strict_until` (3 s).
    Strict,
}

impl Default for BoundConfig {
    fn default() -> Self {
        BoundConfig {
            levels: 3,
            switches: vec![0.05, 0.15, 0.3],
            random: 4000,
            random_phase: 0.05,
            seed: 0x5eed,
            rule: BoundRule::Paper,
            joint_switches: default_joint_switches(),
        }
    }
}

/// The most egos whose joint inputs the search takes: each period of a seed is continued by
/// every joint input, (levels²)^K of them (729 for K = 3, 6561 for K = 4).
pub const MAX_JOINT_EGOS: usize = 3;

/// The first phase of the strict rule's recovery continuations of a seed (s, rounded to
/// control periods).
pub const RECOVERY_PHASE: f64 = 0.25;

/// An open-loop plan: inputs held from each start time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreePlan {
    /// The (first) ego's phases.
    pub phases: Vec<(f64, [f64; NU])>,
    /// With K ≥ 2 egos, the phases of egos 1 … K − 1 (absent for one ego).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub others: Vec<Vec<(f64, [f64; NU])>>,
    /// When the run ended (success) or the first contact happened (protecting plan).
    pub t_end: f64,
}

impl FreePlan {
    /// The plan of `joint` phases (K consecutive entries, one per ego, for each start time).
    fn of(joint: &[(f64, [f64; NU])], k: usize, t_end: f64) -> FreePlan {
        let ego = |e: usize| joint.iter().skip(e).step_by(k).copied().collect::<Vec<_>>();
        FreePlan {
            phases: ego(0),
            others: (1..k).map(ego).collect(),
            t_end,
        }
    }

    /// How many egos it drives.
    pub fn n_egos(&self) -> usize {
        1 + self.others.len()
    }

    /// Its inputs, one per control period of `dt` until `t_end`, each period's K inputs in ego
    /// order (a seed of another search).
    pub fn inputs(&self, dt: f64) -> Vec<[f64; NU]> {
        let periods = ((self.t_end / dt).round() as usize).max(1);
        let at = |phases: &[(f64, [f64; NU])], t: f64| phases.iter().rev().find(|(start, _)| *start <= t).map_or(phases[0].1, |(_, u)| *u);
        (0..periods)
            .flat_map(|k| {
                let t = k as f64 * dt + 1e-9;
                std::iter::once(at(&self.phases, t)).chain(self.others.iter().map(move |p| at(p, t)))
            })
            .collect()
    }
}

/// Result of the search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundResult {
    /// A collision-free sequence exists (by the search's [`BoundRule`]).
    pub avoidable: bool,
    /// The collision-free sequence found.
    pub plan: Option<FreePlan>,
    /// For a case not found avoidable: whether some sequence's first contact stays off the
    /// driver zone (None for avoidable cases).
    #[serde(default)]
    pub protectable: Option<bool>,
    /// The sequence whose first contact stays off the driver zone.
    #[serde(default)]
    pub protecting: Option<FreePlan>,
    /// Sequences simulated (tree nodes count once per leaf reached).
    pub tried: usize,
}

/// The case to search: the plant, the egos' starts and the obstacles with their schedule.
#[derive(Clone, Copy)]
pub struct BoundCase<'a> {
    pub plant: &'a Plant,
    pub sim: &'a SimConfig,
    /// The egos' initial states (one ego, or the K egos of a cooperative case).
    pub egos: &'a [Vec<f64>],
    pub obstacles: &'a [Obstacle],
    /// The scenario index of each obstacle (what the schedule and the outcomes name).
    pub obstacle_ids: &'a [usize],
    /// `schedule(t, i)`: obstacle i's inputs from time t on (None keeps them).
    pub schedule: &'a dyn Fn(f64, usize) -> Option<[f64; 2]>,
}

impl std::fmt::Debug for BoundCase<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoundCase")
            .field("egos", &self.egos)
            .field("obstacles", &self.obstacles)
            .finish_non_exhaustive()
    }
}

/// What the search has found so far.
#[derive(Debug, Default)]
struct Found {
    free: Option<FreePlan>,
    protecting: Option<FreePlan>,
    tried: usize,
}

struct Search<'a> {
    case: BoundCase<'a>,
    rule: BoundRule,
    found: Found,
    /// Egos (inputs per period and per phase start).
    k: usize,
}

impl<'a> Search<'a> {
    /// Continue `m` under the egos' inputs `u` for `periods` periods (None: until the run
    /// ends). Returns the motion when the run goes on, None when it ended (recorded in
    /// `found`).
    fn hold(&mut self, mut m: Motion<'a>, u: &[[f64; NU]], periods: Option<usize>, phases: &[(f64, [f64; NU])]) -> Option<Motion<'a>> {
        let mut k = 0;
        loop {
            if periods.is_some_and(|p| k >= p) {
                return Some(m);
            }
            m.schedule(self.case.schedule);
            match m.period(u) {
                Some(Event::Collision(hits)) => {
                    let off_zone = spares_the_driver(&hits);
                    if off_zone && self.found.protecting.is_none() {
                        self.found.protecting = Some(FreePlan::of(phases, self.k, m.t));
                    }
                    return None;
                }
                settled => {
                    let free = match self.rule {
                        BoundRule::Paper => settled.is_some(),
                        BoundRule::Strict => m.t >= self.case.sim.strict_until - 1e-9 || m.at_time_limit(),
                    };
                    if free {
                        self.found.free = Some(FreePlan::of(phases, self.k, m.t));
                        return None;
                    }
                }
            }
            k += 1;
        }
    }

    /// The tree of the exhaustive part from phase `p` on (`joint`: the candidates, K inputs
    /// each).
    fn tree(&mut self, m: &Motion<'a>, p: usize, bounds: &[usize], joint: &[[f64; NU]], phases: &mut Vec<(f64, [f64; NU])>) {
        let k = self.k;
        for u in joint.chunks(k) {
            if self.found.free.is_some() {
                return;
            }
            let t = bounds[p] as f64 * self.case.plant.dt;
            phases.extend(u.iter().map(|ue| (t, *ue)));
            let last = p + 1 == bounds.len();
            let len = if last { None } else { Some(bounds[p + 1] - bounds[p]) };
            if last {
                self.found.tried += 1;
            }
            if let Some(next) = self.hold(m.clone(), u, len, phases) {
                self.tree(&next, p + 1, bounds, joint, phases);
            } else if !last {
                // the prefix ended the run: every sequence below it ends alike
                self.found.tried += (joint.len() / k).pow((bounds.len() - p - 1) as u32);
            }
            phases.truncate(phases.len() - k);
        }
    }

    /// One sequence: the K inputs of each period from period 0 (flat, period-major), the last
    /// held until the run ends.
    fn sequence(&mut self, start: &Motion<'a>, per_period: &[[f64; NU]]) {
        let k = self.k;
        if self.found.free.is_some() || per_period.len() < k {
            return;
        }
        self.found.tried += 1;
        let dt = self.case.plant.dt;
        let phases: Vec<(f64, [f64; NU])> = per_period.iter().enumerate().map(|(i, u)| ((i / k) as f64 * dt, *u)).collect();
        let periods = per_period.len() / k;
        let mut m = start.clone();
        for j in 0..periods {
            let hold = if j + 1 == periods { None } else { Some(1) };
            match self.hold(m, &per_period[j * k..(j + 1) * k], hold, &phases[..(j + 1) * k]) {
                Some(next) => m = next,
                None => return,
            }
        }
    }
}

/// The inputs of the exhaustive part: every combination of `levels` (≥ 2) evenly spaced
/// levels per input, bounds included.
pub fn level_inputs(model: &AnyModel, levels: usize) -> Vec<[f64; NU]> {
    let (lo, hi) = model.input_bounds();
    let lv = levels.max(2);
    let level = |j: usize, i: usize| lo[j] + (hi[j] - lo[j]) * i as f64 / (lv - 1) as f64;
    (0..lv * lv).map(|k| [level(0, k % lv), level(1, k / lv)]).collect()
}

/// The joint inputs of `k` egos: every combination of one of `inputs` per ego, flat (K
/// entries per candidate, ego 0 first; ego 0 varies slowest).
pub fn joint_inputs(inputs: &[[f64; NU]], k: usize) -> Vec<[f64; NU]> {
    let n = inputs.len().pow(k as u32);
    let mut out = Vec::with_capacity(n * k);
    for c in 0..n {
        out.extend((0..k).map(|e| inputs[c / inputs.len().pow((k - 1 - e) as u32) % inputs.len()]));
    }
    out
}

/// Whether every ego's first contact in `hits` is off its driver zone.
fn spares_the_driver(hits: &[(usize, Outcome)]) -> bool {
    hits.iter().all(|(_, o)| !o.driver_hit())
}

/// Search for a collision-free open-loop input sequence, and for a protecting one when none
/// is found (module docs). `seeds` are sequences to try besides: the K egos' inputs of each
/// period, flat (one input per period for one ego).
pub fn search(case: BoundCase, seeds: &[Vec<[f64; NU]>], cfg: &BoundConfig) -> BoundResult {
    let k = case.egos.len().max(1);
    let dt = case.plant.dt;
    let model = &case.plant.model;
    let (lo, hi) = model.input_bounds();
    let inputs = level_inputs(model, cfg.levels);
    let joint = joint_inputs(&inputs, k);
    let mut s = Search {
        case,
        rule: cfg.rule,
        found: Found::default(),
        k,
    };
    let start = match Motion::start(case.plant, case.sim, case.egos, case.obstacles, case.obstacle_ids) {
        Ok(m) => m,
        Err(hits) => {
            // touching at t = 0: no input changes the first contact, which is off the driver
            // zone or not (as the closed loop reports it)
            let off_zone = spares_the_driver(&hits);
            return BoundResult {
                avoidable: false,
                plan: None,
                protectable: Some(off_zone),
                protecting: off_zone.then(|| FreePlan::of(&[], k, 0.0)),
                tried: 0,
            };
        }
    };
    // 1. the exhaustive tree
    let switches = if k == 1 {
        &cfg.switches[..]
    } else {
        &cfg.joint_switches[..cfg.joint_switches.len().min((4 / k).saturating_sub(1))]
    };
    let mut bounds: Vec<usize> = vec![0];
    for &t in switches {
        let b = (t / dt).round() as usize;
        if b > *bounds.last().unwrap_or(&0) {
            bounds.push(b);
        }
    }
    s.tree(&start, 0, &bounds, &joint, &mut vec![]);
    // 2. the seeds, whole and as prefixes continued by each constant input; by the strict
    //    rule (one ego) also every fifth prefix continued by two phases (a recovery: one input
    //    for `RECOVERY_PHASE`, then another held)
    let recovery = ((RECOVERY_PHASE / dt).round() as usize).max(1);
    for seed in seeds {
        s.sequence(&start, seed);
        let periods = seed.len() / k;
        for j in 0..periods {
            for u in joint.chunks(k) {
                let mut q = seed[..j * k].to_vec();
                q.extend_from_slice(u);
                s.sequence(&start, &q);
            }
        }
        if cfg.rule == BoundRule::Strict && k == 1 {
            for j in (0..seed.len()).step_by(recovery) {
                for &u1 in &inputs {
                    for &u2 in &inputs {
                        let mut q = seed[..j].to_vec();
                        q.extend(std::iter::repeat_n(u1, recovery));
                        q.push(u2);
                        s.sequence(&start, &q);
                    }
                }
            }
        }
    }
    // 3. random sequences, bang-bang-biased (extremes are likelier in emergency manoeuvres)
    let mut rng = crate::rng::Rng::new(cfg.seed);
    let mut rnd = || rng.uniform();
    let per_phase = ((cfg.random_phase / dt).round() as usize).max(1);
    let horizon = match cfg.rule {
        BoundRule::Paper => case.sim.t_max,
        BoundRule::Strict => case.sim.strict_until.min(case.sim.t_max),
    };
    let periods = (horizon / dt).ceil() as usize;
    let mut phase = vec![[0.0; NU]; k];
    for _ in 0..cfg.random {
        if s.found.free.is_some() {
            break;
        }
        let mut seq = Vec::with_capacity(periods * k);
        while seq.len() < periods * k {
            for u in phase.iter_mut() {
                for (j, uj) in u.iter_mut().enumerate() {
                    let (r, r2) = (rnd(), rnd());
                    *uj = if r2 < 0.6 {
                        if r < 0.5 {
                            lo[j]
                        } else {
                            hi[j]
                        }
                    } else {
                        lo[j] + (hi[j] - lo[j]) * r
                    };
                }
            }
            for _ in 0..per_phase {
                seq.extend_from_slice(&phase);
            }
        }
        seq.truncate(periods * k);
        s.sequence(&start, &seq);
    }
    let f = s.found;
    let avoidable = f.free.is_some();
    BoundResult {
        avoidable,
        plan: f.free,
        protectable: (!avoidable).then_some(f.protecting.is_some()),
        protecting: if avoidable { None } else { f.protecting },
        tried: f.tried,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{AnyModel, Unicycle};
    use crate::scene::{Boundary, EgoBody, Road, Side};

    /// A straight road along x from y = 0 to y = `width`.
    fn straight_road(width: f64) -> Road {
        let edge = |y: f64, offroad| Boundary::Line {
            a: [0.0, y],
            b: [1.0, y],
            offroad,
        };
        Road::new("straight", vec![edge(0.0, Side::Right), edge(width, Side::Left)]).expect("road")
    }

    fn plant() -> Plant {
        Plant {
            model: AnyModel::Unicycle(Unicycle::default()),
            body: EgoBody::default(),
            road: straight_road(7.2),
            dt: 0.05,
        }
    }

    #[test]
    fn a_far_still_obstacle_is_avoidable_and_an_overlap_is_not() {
        let plant = plant();
        let far = [Obstacle {
            state: [60.0, 5.4, 0.0, 0.0],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        }];
        let cfg = BoundConfig {
            random: 50,
            ..BoundConfig::default()
        };
        let keep = |_: f64, _: usize| None;
        let sim = SimConfig::default();
        let c = BoundCase {
            plant: &plant,
            sim: &sim,
            egos: &[vec![0.0, 5.4, 0.0, 20.0]],
            obstacle_ids: &[0],
            obstacles: &far,
            schedule: &keep,
        };
        let r = search(c, &[], &cfg);
        assert!(r.avoidable, "{r:?}");
        assert_eq!(r.protectable, None);
        let on_top = [Obstacle {
            state: [2.0, 5.4, 0.0, 0.0],
            ..far[0].clone()
        }];
        let r = search(BoundCase { obstacles: &on_top, ..c }, &[], &cfg);
        assert!(!r.avoidable);
        assert_eq!(r.protectable, Some(false), "overlapping from the start");
        // touching at the rear bumper only, off the driver zone: protectable as it starts
        let behind = [Obstacle {
            state: [-4.4, 5.4, 0.0, 0.0],
            ..far[0].clone()
        }];
        let r = search(BoundCase { obstacles: &behind, ..c }, &[], &cfg);
        assert!(!r.avoidable);
        assert_eq!(r.protectable, Some(true), "{r:?}");
        assert_eq!(r.protecting.map(|p| p.t_end), Some(0.0));
    }

    /// Heading for the road's edge with a far obstacle behind: the paper's rule ends the run
    /// once the distances have not decreased for `sim.hold` (before the road is reached), the
    /// strict rule runs to 3 s, which no sequence survives; on a straight lane both agree.
    #[test]
    fn the_strict_rule_counts_the_road_after_the_papers_end() {
        let plant = plant();
        let behind = [Obstacle {
            state: [-80.0, 5.4, 0.0, 0.0],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        }];
        let keep = |_: f64, _: usize| None;
        let sim = SimConfig::default();
        let cfg = |rule| BoundConfig {
            random: 100,
            rule,
            ..BoundConfig::default()
        };
        let c = BoundCase {
            plant: &plant,
            sim: &sim,
            egos: &[vec![0.0, 5.4, -0.45, 40.0]],
            obstacle_ids: &[0],
            obstacles: &behind,
            schedule: &keep,
        };
        let paper = search(c, &[], &cfg(BoundRule::Paper));
        assert!(paper.avoidable, "{paper:?}");
        assert!(paper.plan.expect("plan").t_end < 1.0);
        let strict = search(c, &[], &cfg(BoundRule::Strict));
        assert!(!strict.avoidable, "{strict:?}");
        let straight = search(
            BoundCase {
                egos: &[vec![0.0, 5.4, 0.0, 40.0]],
                ..c
            },
            &[],
            &cfg(BoundRule::Strict),
        );
        assert!(straight.avoidable, "{straight:?}");
        assert!(straight.plan.expect("plan").t_end >= sim.strict_until - 1e-9);
        // the paper's rule waiting for the road's distances too runs into the edge
        let road = SimConfig {
            hold_includes_road: true,
            ..SimConfig::default()
        };
        let paper_road = search(BoundCase { sim: &road, ..c }, &[], &cfg(BoundRule::Paper));
        assert!(!paper_road.avoidable, "{paper_road:?}");
        let straight = search(
            BoundCase {
                sim: &road,
                egos: &[vec![0.0, 5.4, 0.0, 40.0]],
                ..c
            },
            &[],
            &cfg(BoundRule::Paper),
        );
        assert!(straight.avoidable, "{straight:?}");
    }

    /// A wall of a car just ahead, across the lane: the collision cannot be avoided, but turning
    /// keeps the contact on the passenger's side (the driver sits front left).
    #[test]
    fn an_unavoidable_crash_can_be_protectable() {
        let plant = plant();
        let wall = [Obstacle {
            state: [9.0, 3.6, std::f64::consts::FRAC_PI_2, 0.0],
            inputs: [0.0, 0.0],
            length: 12.0,
            width: 1.0,
            weight: 1.0,
        }];
        let keep = |_: f64, _: usize| None;
        let sim = SimConfig::default();
        let c = BoundCase {
            plant: &plant,
            sim: &sim,
            egos: &[vec![0.0, 3.6, 0.0, 25.0]],
            obstacle_ids: &[0],
            obstacles: &wall,
            schedule: &keep,
        };
        let r = search(
            c,
            &[],
            &BoundConfig {
                random: 200,
                ..BoundConfig::default()
            },
        );
        assert!(!r.avoidable, "{r:?}");
        assert_eq!(r.protectable, Some(true), "{r:?}");
        let p = r.protecting.expect("the protecting plan");
        assert!(p.t_end > 0.0 && p.t_end < 1.0);
        assert_eq!(r.tried, 9usize.pow(4) + 200);
        // a seed: tried whole, each prefix continued by each input and, by the strict rule,
        // every fifth prefix by each pair of inputs (0.25 s of the first)
        let seed = vec![[0.0, -8.0]; 20];
        let cfg = |rule| BoundConfig {
            random: 0,
            rule,
            ..BoundConfig::default()
        };
        let paper = search(c, std::slice::from_ref(&seed), &cfg(BoundRule::Paper));
        assert_eq!(paper.tried, 9usize.pow(4) + 1 + 20 * 9);
        let strict = search(c, std::slice::from_ref(&seed), &cfg(BoundRule::Strict));
        assert!(!strict.avoidable);
        assert_eq!(strict.tried, 9usize.pow(4) + 1 + 20 * 9 + 4 * 81);
    }

    /// Two egos head-on in one lane, 60 m apart at 20 m/s: the ego alone, the other driving
    /// on, cannot avoid it (it can only stop); both braking can. The joint plan found drives
    /// both egos, and replayed by the plant it touches nothing before its end.
    #[test]
    fn two_egos_avoid_together_what_one_cannot() {
        let plant = Plant {
            road: straight_road(3.6),
            ..plant()
        };
        let sim = SimConfig::default();
        let keep = |_: f64, _: usize| None;
        let (ego, other) = (vec![0.0, 1.8, 0.0, 20.0], vec![60.0, 1.8, std::f64::consts::PI, 20.0]);
        let cfg = BoundConfig {
            random: 20,
            ..BoundConfig::default()
        };
        let driving_on = [Obstacle {
            state: [other[0], other[1], other[2], other[3]],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        }];
        let alone = BoundCase {
            plant: &plant,
            sim: &sim,
            egos: std::slice::from_ref(&ego),
            obstacles: &driving_on,
            obstacle_ids: &[1],
            schedule: &keep,
        };
        assert!(!search(alone, &[], &cfg).avoidable);
        let egos = [ego.clone(), other.clone()];
        let both = BoundCase {
            egos: &egos,
            obstacles: &[],
            obstacle_ids: &[],
            ..alone
        };
        let r = search(both, &[], &cfg);
        assert!(r.avoidable, "{r:?}");
        let plan = r.plan.expect("the joint plan");
        assert_eq!(plan.n_egos(), 2);
        // the plan replayed: no contact of either ego before the run ends
        let inputs = plan.inputs(plant.dt);
        assert_eq!(inputs.len() % 2, 0);
        let mut m = Motion::start(&plant, &sim, &egos, &[], &[]).expect("start");
        for (j, u) in inputs.chunks(2).enumerate() {
            match m.period(u) {
                Some(Event::Collision(hits)) => panic!("period {j}: {hits:?}"),
                Some(Event::Settled(_)) => break,
                None => {}
            }
        }
        // K = 2 egos: a tree of two phases, 81 joint inputs each
        let cfg = BoundConfig {
            random: 0,
            ..BoundConfig::default()
        };
        let jammed = [ego.clone(), vec![3.0, 1.8, std::f64::consts::PI, 20.0]];
        let r = search(BoundCase { egos: &jammed, ..both }, &[], &cfg);
        assert_eq!((r.avoidable, r.tried), (false, 0), "overlapping egos from the start");
        assert_eq!(joint_inputs(&level_inputs(&plant.model, 3), 2).len(), 81 * 2);
    }
}
