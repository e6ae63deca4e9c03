//! Offline upper bound: is a case avoidable at all? A search, with no time limit, over
//! open-loop piecewise-constant input sequences (every combination of extreme and middle
//! inputs over a few phases, then fixed-seed random sequences), each simulated with the same
//! plant, obstacle motion, collision checks and termination rule as the closed loop.
//! A found sequence proves the case avoidable; not finding one is evidence (not proof) that it
//! is not.

use super::{check_collision, SimConfig};
use crate::geometry::polygon_distance;
use crate::geometry::Pose;
use crate::model::{AnyModel, VehicleModel, NU};
use crate::scene::{EgoBody, Obstacle, Road};
use serde::{Deserialize, Serialize};

/// Search budget.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundConfig {
    /// Input levels per input in the exhaustive part (≥ 2: the bounds, plus interior levels).
    pub levels: usize,
    /// Phase switch times (s) of the exhaustive part: inputs change at these times.
    pub switches: Vec<f64>,
    /// Random sequences after the exhaustive part.
    pub random: usize,
    /// Random sequences switch every this many seconds.
    pub random_phase: f64,
    /// Integration step (s).
    pub dt: f64,
    pub seed: u64,
}

impl Default for BoundConfig {
    fn default() -> Self {
        BoundConfig {
            levels: 3,
            switches: vec![0.2, 0.5],
            random: 2000,
            random_phase: 0.15,
            dt: 0.01,
            seed: 0x5eed,
        }
    }
}

/// A collision-free open-loop plan: inputs held from each start time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreePlan {
    pub phases: Vec<(f64, [f64; NU])>,
    pub t_end: f64,
}

/// Result of the search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundResult {
    pub avoidable: bool,
    pub plan: Option<FreePlan>,
    pub tried: usize,
}

struct Ctx<'a> {
    model: &'a AnyModel,
    body: &'a EgoBody,
    road: &'a Road,
    ego0: &'a [f64],
    obstacles: &'a [Obstacle],
    sim: &'a SimConfig,
    dt: f64,
}

impl Ctx<'_> {
    /// Simulate open loop; true when the run ends without collision under the paper's
    /// termination rule.
    fn free(&self, phases: &[(f64, [f64; NU])]) -> Option<f64> {
        let mut z = self.ego0.to_vec();
        let mut obs = self.obstacles.to_vec();
        let dist = |z: &[f64], obs: &[Obstacle]| -> Vec<f64> {
            let ego = self.body.obb(Pose::new(z[0], z[1], z[2])).corners();
            obs.iter().map(|o| polygon_distance(&ego, &o.corners())).collect()
        };
        if check_collision(&z, &obs, self.body, self.road).is_some() {
            return None;
        }
        let mut prev = dist(&z, &obs);
        let mut t = 0.0;
        let mut last_decrease = 0.0;
        let mut next_check = 0.05;
        let steps = (self.sim.t_max / self.dt).ceil() as usize;
        for _ in 0..steps {
            let mut u = phases[0].1;
            for (ts, uu) in phases {
                if t + 1e-12 >= *ts {
                    u = *uu;
                }
            }
            self.model.rk4(&mut z, &u, self.dt, 1);
            for o in obs.iter_mut() {
                o.advance(self.dt, 1);
            }
            t += self.dt;
            if check_collision(&z, &obs, self.body, self.road).is_some() {
                return None;
            }
            if t + 1e-12 >= next_check {
                next_check += 0.05;
                let d = dist(&z, &obs);
                if d.iter().zip(&prev).any(|(a, b)| *a < *b - self.sim.eps) {
                    last_decrease = t;
                }
                prev = d;
                if t - last_decrease >= self.sim.hold - 1e-9 {
                    return Some(t);
                }
            }
        }
        Some(t)
    }
}

/// Search for a collision-free open-loop input sequence.
pub fn search(
    model: &AnyModel,
    body: &EgoBody,
    road: &Road,
    ego0: &[f64],
    obstacles: &[Obstacle],
    sim: &SimConfig,
    cfg: &BoundConfig,
) -> BoundResult {
    let ctx = Ctx {
        model,
        body,
        road,
        ego0,
        obstacles,
        sim,
        dt: cfg.dt,
    };
    let (lo, hi) = model.input_bounds();
    let lv = cfg.levels.max(2);
    let level = |j: usize, i: usize| lo[j] + (hi[j] - lo[j]) * i as f64 / (lv - 1) as f64;
    let per_phase = lv * lv;
    let phases_n = cfg.switches.len() + 1;
    let total = per_phase.pow(phases_n as u32);
    let mut tried = 0;
    for code in 0..total {
        let mut c = code;
        let mut phases = Vec::with_capacity(phases_n);
        for p in 0..phases_n {
            let k = c % per_phase;
            c /= per_phase;
            let t = if p == 0 { 0.0 } else { cfg.switches[p - 1] };
            phases.push((t, [level(0, k % lv), level(1, k / lv)]));
        }
        tried += 1;
        if let Some(t_end) = ctx.free(&phases) {
            return BoundResult {
                avoidable: true,
                plan: Some(FreePlan { phases, t_end }),
                tried,
            };
        }
    }
    let mut s = cfg.seed;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let nph = (sim.t_max / cfg.random_phase).ceil() as usize;
    for _ in 0..cfg.random {
        let mut phases = Vec::with_capacity(nph);
        for p in 0..nph {
            // bang-bang-biased: extremes are likelier, as in emergency manoeuvres
            let pick = |j: usize, r: f64, r2: f64| {
                if r2 < 0.6 {
                    if r < 0.5 {
                        lo[j]
                    } else {
                        hi[j]
                    }
                } else {
                    lo[j] + (hi[j] - lo[j]) * r
                }
            };
            let (a, b, c, d) = (rnd(), rnd(), rnd(), rnd());
            phases.push((p as f64 * cfg.random_phase, [pick(0, a, b), pick(1, c, d)]));
        }
        tried += 1;
        if let Some(t_end) = ctx.free(&phases) {
            return BoundResult {
                avoidable: true,
                plan: Some(FreePlan { phases, t_end }),
                tried,
            };
        }
    }
    BoundResult {
        avoidable: false,
        plan: None,
        tried,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Unicycle;
    use crate::scene::{Boundary, Side};

    fn road() -> Road {
        Road::new(
            "2lane",
            vec![
                Boundary::Line {
                    a: [0.0, 0.0],
                    b: [1.0, 0.0],
                    offroad: Side::Right,
                },
                Boundary::Line {
                    a: [0.0, 7.2],
                    b: [1.0, 7.2],
                    offroad: Side::Left,
                },
            ],
        )
        .expect("road")
    }

    #[test]
    fn a_far_still_obstacle_is_avoidable_and_an_overlap_is_not() {
        let m = AnyModel::Unicycle(Unicycle::default());
        let body = EgoBody::default();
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
        let r = search(&m, &body, &road(), &[0.0, 5.4, 0.0, 20.0], &far, &SimConfig::default(), &cfg);
        assert!(r.avoidable, "{r:?}");
        let on_top = [Obstacle {
            state: [2.0, 5.4, 0.0, 0.0],
            ..far[0].clone()
        }];
        let r = search(&m, &body, &road(), &[0.0, 5.4, 0.0, 20.0], &on_top, &SimConfig::default(), &cfg);
        assert!(!r.avoidable);
        assert_eq!(r.tried, 9usize.pow(3) + 50);
    }
}
