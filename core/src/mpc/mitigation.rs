//! Mitigation mode: when a collision is unavoidable, choose where it happens.
//!
//! **When.** After the SQP (and its multi-start), an ego is in mitigation mode when all of
//! these hold (the explicit test for "collision unavoidable"):
//! 1. the plan predicts a collision of the ego on the horizon (its coarse stages overlap: a
//!    plan the MPC is still refining can graze an obstacle in the sub-stepped rollout alone,
//!    and get through; docs/performance.md, "Why the unavoidability test keeps the coarse
//!    stages");
//! 2. the plan's sub-stepped rollout ([`super::contact`]) has a first contact of the ego;
//! 3. no plan of the escape set (full and zero steering × full braking, hold and full
//!    acceleration, held or reversed or straightened after 0.15–0.5 s; swerves that return,
//!    full steering one way for 0.25–0.3 s and the other for 0.25 s, accelerating, then
//!    straight braking; and the step's warm start, the last step's plan shifted, so that a
//!    plan once found contact-free is not lost when the SQP leaves it; the other egos keep
//!    their plans) has a contact-free sub-stepped rollout for the ego over the horizon;
//! 4. even the latest of those first contacts is at most `mitigation.trigger` ahead (a
//!    collision predicted later may still vanish as the obstacles' inputs change).
//!
//! **What.** The ego's plan is then chosen among the SQP's plan and the escape set by its
//! predicted first contact alone (the stages after it describe a motion through the obstacle
//! that cannot happen): lexicographically, (1) the driver zone is not touched, (2) the contact
//! is at least `mitigation.zone_margin` from the zone (the shortfall below it is minimised),
//! (3) the lowest speed relative to what is hit. The SQP's plan is kept unless a plan of the
//! escape set is strictly better by that order, and, unless `mitigation.slowest_contact`, as
//! soon as its contact keeps the margin. A plan better by (3) alone replaces it only from the
//! second step in mitigation mode on: the test above can fire one step before the MPC finds its
//! way out (measured: unicycle scenario 8 case 11, bicycle scenario 1 case 5), and a slower
//! contact is no reason to leave a plan that may still escape. With the driver unprotected
//! (`q_driver = 0`) only (3) counts: the same controller without the driver terms (with
//! `slowest_contact` off, it then minimises the impact speed where the protected one keeps the
//! MPC's plan: docs/performance.md).

use super::contact::{PredictedContact, Scenery};
use super::engine::{Engine, PlanValue, Which};
use crate::model::{AnyModel, VehicleModel, NU};
use serde::{Deserialize, Serialize};

/// The mode of a control step, per ego.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The MPC's plan (collision-free, or a collision that is not unavoidable yet).
    #[default]
    Avoid,
    /// The collision is unavoidable: the plan was chosen by its first contact.
    Mitigate,
}

/// The mitigation cost of a first contact, compared lexicographically (smaller is better).
fn cost(c: &PredictedContact, protect: bool, margin: f64) -> (bool, f64, f64) {
    if protect {
        (c.driver_zone, (margin - c.zone_distance).max(0.0), c.relative_speed)
    } else {
        (false, 0.0, c.relative_speed)
    }
}

fn less(a: (bool, f64, f64), b: (bool, f64, f64)) -> bool {
    a.partial_cmp(&b) == Some(std::cmp::Ordering::Less)
}

/// The escape set of one ego: plans of `n` periods of `dt` from its state `x0`.
pub(crate) fn escape_plans(model: &AnyModel, x0: &[f64], n: usize, dt: f64, out: &mut Vec<[f64; NU]>) {
    out.clear();
    let (lo, hi) = model.input_bounds();
    let neutral = model.neutral_input(x0);
    let brake = model.braking_input();
    // steering index: 0 for the unicycle (r), 1 for the bicycle (δ); braking on the other
    let (steer, lon) = match model {
        AnyModel::Unicycle(_) => (0, 1),
        AnyModel::Bicycle(_) => (1, 0),
    };
    let input = |s: f64, l: f64| {
        let mut u = neutral;
        u[steer] = s;
        u[lon] = l;
        u
    };
    // a plan of phases, each an input held until its end (s); the last one to the horizon
    let mut push = |phases: &[([f64; NU], f64)]| {
        let last = phases[phases.len() - 1].0;
        out.extend((0..n).map(|k| {
            phases
                .iter()
                .find(|&&(_, end)| k < (end / dt).round() as usize)
                .map_or(last, |p| p.0)
        }));
    };
    let steers = [hi[steer], neutral[steer], lo[steer]];
    for s in steers {
        for l in [brake[lon], neutral[lon], hi[lon]] {
            push(&[(input(s, l), f64::INFINITY)]);
        }
    }
    for switch in [0.15, 0.3, 0.5] {
        for l in [brake[lon], hi[lon]] {
            push(&[(input(hi[steer], l), switch), (input(lo[steer], l), f64::INFINITY)]);
            push(&[(input(lo[steer], l), switch), (input(hi[steer], l), f64::INFINITY)]);
        }
    }
    for switch in [0.15, 0.3] {
        for l in [brake[lon], neutral[lon]] {
            push(&[(input(hi[steer], l), switch), (input(neutral[steer], l), f64::INFINITY)]);
            push(&[(input(lo[steer], l), switch), (input(neutral[steer], l), f64::INFINITY)]);
        }
    }
    // swerve and return: accelerating, full steering one way, then the other, then straight
    // braking (an oncoming car cutting in, scenario 8)
    let straight = input(neutral[steer], brake[lon]);
    for (swerve, back) in [(0.3, 0.55), (0.25, 0.5)] {
        for (a, b) in [(lo[steer], hi[steer]), (hi[steer], lo[steer])] {
            push(&[(input(a, hi[lon]), swerve), (input(b, hi[lon]), back), (straight, f64::INFINITY)]);
        }
    }
}

impl Engine {
    /// What the sub-stepped rollouts of this step see.
    fn scenery(&self) -> Scenery<'_> {
        Scenery {
            model: &self.model,
            body: &self.scene.body,
            road: &self.scene.road,
            obstacles: &self.ws.obstacles,
            dt: self.settings.dt,
            step: self.settings.mitigation.contact_step,
        }
    }

    /// Of the escape plans `tied` for ego `e` (equal by the mitigation's measures), the one the
    /// MPC prefers: collision-free on the coarse stages first, then by merit, then the first.
    /// Evaluated only when there is a choice.
    fn preferred(&mut self, e: usize, cands: &[[f64; NU]], tied: impl Iterator<Item = usize>) -> Option<usize> {
        let mut ties = std::mem::take(&mut self.ws.tied);
        ties.clear();
        ties.extend(tied);
        let n = self.settings.horizon;
        let mut best: Option<(bool, f64, usize)> = None;
        if ties.len() > 1 {
            for &ci in &ties {
                self.ws.u_try.copy_from_slice(&self.plan);
                self.ws.u_try[e * n..(e + 1) * n].copy_from_slice(&cands[ci * n..(ci + 1) * n]);
                let v = self.value_of(Which::Try);
                let key = (v.max_pen > 0.0, v.merit, ci);
                if best.is_none_or(|b| key.partial_cmp(&b) == Some(std::cmp::Ordering::Less)) {
                    best = Some(key);
                }
            }
        }
        let choice = if ties.len() > 1 { best.map(|b| b.2) } else { ties.first().copied() };
        self.ws.tied = ties;
        choice
    }

    /// The mitigation decision of a step (module docs), after the SQP: sets each ego's mode and
    /// predicted contact, and replaces the plan of an ego in mitigation mode by its choice;
    /// returns the new plan's value when a plan was replaced.
    pub(crate) fn mitigate(&mut self, predicted: bool) -> Option<PlanValue> {
        let (n, nx, ne) = (self.settings.horizon, self.model.nx(), self.n_egos);
        let m = self.settings.mitigation.clone();
        let mut was = std::mem::take(&mut self.ws.mode_before);
        was.copy_from_slice(&self.mode);
        self.mode.fill(Mode::Avoid);
        self.contact.fill(None);
        if !m.enabled || !(predicted || m.escape) {
            self.ws.mode_before = was;
            return None;
        }
        let protect = self.settings.charges.q_driver > 0.0;
        let mut loc = std::mem::take(&mut self.ws.locator);
        loc.forget();
        let mut cands = std::mem::take(&mut self.ws.candidates);
        let mut contacts = std::mem::take(&mut self.ws.contacts);
        let mut firsts = std::mem::take(&mut self.ws.firsts);
        let mut replaced = std::mem::take(&mut self.ws.replaced);
        replaced.fill(false);
        loc.first_contacts(&self.scenery(), &self.ws.x0, &self.plan, &mut contacts);
        self.contact.copy_from_slice(&contacts);
        for e in 0..ne {
            let Some(own) = self.contact[e] else {
                continue;
            };
            escape_plans(&self.model, &self.ws.x0[e * nx..(e + 1) * nx], n, self.settings.dt, &mut cands);
            // and the step's warm start (the last step's plan, shifted): a plan once found
            // contact-free stays at hand when the SQP leaves it
            cands.extend_from_slice(&self.ws.u_best[e * n..(e + 1) * n]);
            // each escape plan's first contact (the other egos keep their plans)
            firsts.clear();
            for cand in cands.chunks(n) {
                self.ws.u_try.copy_from_slice(&self.plan);
                self.ws.u_try[e * n..(e + 1) * n].copy_from_slice(cand);
                loc.first_contacts(&self.scenery(), &self.ws.x0, &self.ws.u_try, &mut contacts);
                firsts.push(contacts[e]);
            }
            let escape = self.preferred(e, &cands, (0..firsts.len()).filter(|&ci| firsts[ci].is_none()));
            let hits = || firsts.iter().enumerate().filter_map(|(ci, c)| c.map(|c| (ci, c)));
            let latest = hits().map(|(_, c)| c.t).fold(own.t, f64::max);
            if let Some(ci) = escape {
                // the collision is avoidable: take the escape when the MPC's plan does not
                if m.escape {
                    self.plan[e * n..(e + 1) * n].copy_from_slice(&cands[ci * n..(ci + 1) * n]);
                    self.contact[e] = None;
                    replaced[e] = true;
                }
                continue;
            }
            if latest > m.trigger + 1e-9 {
                // not imminent: postpone the contact when an escape plan does by more than
                // `delay` (the receding horizon re-plans before it comes)
                let postpones = m.escape && latest > own.t && latest >= own.t + m.postpone;
                let later = || hits().filter(|(_, c)| c.t == latest).map(|(ci, _)| ci);
                if let Some(ci) = if postpones { self.preferred(e, &cands, later()) } else { None } {
                    self.plan[e * n..(e + 1) * n].copy_from_slice(&cands[ci * n..(ci + 1) * n]);
                    self.contact[e] = None;
                    replaced[e] = true;
                }
                continue;
            }
            if !predicted {
                continue;
            }
            self.mode[e] = Mode::Mitigate;
            let keeps_margin = protect && !own.driver_zone && own.zone_distance >= m.zone_margin;
            let own_cost = cost(&own, protect, m.zone_margin);
            let best_cost = hits()
                .map(|(_, c)| cost(&c, protect, m.zone_margin))
                .reduce(|a, b| if less(b, a) { b } else { a });
            // better by the impact speed alone: only from the second mitigation step on
            let speed_only = |bc: (bool, f64, f64)| (bc.0, bc.1) == (own_cost.0, own_cost.1);
            if let Some(bc) = best_cost
                .filter(|&bc| (m.slowest_contact || !keeps_margin) && less(bc, own_cost) && (!speed_only(bc) || was[e] == Mode::Mitigate))
            {
                let cheapest = || hits().filter(|(_, c)| cost(c, protect, m.zone_margin) == bc).map(|(ci, _)| ci);
                if let Some(ci) = self.preferred(e, &cands, cheapest()) {
                    self.plan[e * n..(e + 1) * n].copy_from_slice(&cands[ci * n..(ci + 1) * n]);
                    self.contact[e] = firsts[ci];
                    replaced[e] = true;
                }
            }
        }
        self.ws.locator = loc;
        self.ws.candidates = cands;
        self.ws.contacts = contacts;
        self.ws.firsts = firsts;
        self.ws.mode_before = was;
        let any = replaced.iter().any(|&r| r);
        // the curvature memory belongs to the poses of the replaced plans
        for (e, _) in replaced.iter().enumerate().filter(|(_, &r)| r) {
            let r = e * (n + 1)..(e + 1) * (n + 1);
            self.ws.hk_valid[r].fill(false);
        }
        for (p, &(i, j)) in self.pairs.iter().enumerate() {
            if replaced[i] || replaced[j] {
                self.ws.hp_valid[p * (n + 1)..(p + 1) * (n + 1)].fill(false);
            }
        }
        self.ws.replaced = replaced;
        if !any {
            return None;
        }
        self.ws.grad_cached = false;
        Some(self.value_of(Which::Plan))
    }
}
