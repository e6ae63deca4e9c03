//! The world at a step, as the egos see it: their contexts converted to ecam obstacles, their
//! own states, the collisions (ecam's footprint check and SUMO's reports) and teleports.

use super::*;
use crate::coords::unwrap_near;
use ecam_core::sim::{check_collision, impact_speed, Hit};
use std::time::Instant;

/// Distances to vehicles farther than this do not count in the threat-over rule (m).
const NEAR: f64 = 50.0;

impl Experiment<'_> {
    /// Every live ego's context → obstacles (inputs estimated from the previous step; the
    /// breakers the bridge drives with their own speed and, when declared known, inputs), and the
    /// egos' own states (bridge-driven: the plant; the others: SUMO).
    pub(super) fn observe(&mut self, k: usize, t: f64) -> Result<(), RunError> {
        let f = &self.loaded.file;
        let dt = self.dt;
        let tic = Instant::now();
        let mut seen: HashMap<String, (f64, f64)> = HashMap::new();
        for i in 0..self.egos.len() {
            self.obs_of[i].clear();
            if self.egos[i].outcome.is_some() {
                continue;
            }
            self.session.context_into(&self.egos[i].id, &mut self.raw)?;
            self.ctx_total += self.raw.len();
            for v in &self.raw {
                let mut s = state_from_raw(v);
                // A vehicle the bridge places itself is where the bridge put it (position and
                // angle read back from SUMO), but SUMO caps its reported speed at the lane's
                // allowed speed or reports the chord over the last step: use the bridge's own.
                let own = f
                    .breakers
                    .iter()
                    .zip(&self.breakers)
                    .find(|(b, br)| b.id == v.id && b.leaves_sumo() && !br.gone);
                if let Some(st) = own.and_then(|(_, br)| br.state) {
                    s[3] = st[3];
                }
                let known = own
                    .filter(|(b, br)| b.known_inputs && br.triggered_at.is_some())
                    .and_then(|(b, br)| br.triggered_at.map(|t0| b.inputs_at(t - t0)));
                let inputs = match self.prev.get(&v.id) {
                    Some(&(psi0, u0)) => {
                        s[2] = unwrap_near(s[2], psi0);
                        [(s[2] - psi0) / dt, (s[3] - u0) / dt]
                    }
                    None => [0.0, 0.0],
                };
                seen.insert(v.id.clone(), (s[2], s[3]));
                self.obs_of[i].push((
                    v.id.clone(),
                    Obstacle {
                        state: s,
                        inputs: known.unwrap_or(inputs),
                        length: v.length,
                        width: v.width,
                        weight: 1.0,
                    },
                ));
            }
        }
        let c = tic.elapsed().as_secs_f64();
        self.cost_total += c;
        self.cost_max = self.cost_max.max(c);
        // Context subscriptions search lanes: a vehicle placed off the road (a breaker out of
        // SUMO's control that left the road) is in no context; the breakers the bridge drives
        // itself are added from the bridge's state when within range.
        for (b, br) in f.breakers.iter().zip(&self.breakers) {
            if !(b.leaves_sumo() && br.triggered_at.is_some() && !br.gone) {
                continue;
            }
            let missing: Vec<usize> = (0..self.egos.len())
                .filter(|&i| self.egos[i].outcome.is_none() && !self.obs_of[i].iter().any(|(id, _)| *id == b.id))
                .collect();
            let Some(mut st) = br.state.filter(|_| !missing.is_empty()) else {
                continue;
            };
            let inputs = match self.prev.get(&b.id) {
                _ if b.known_inputs => b.inputs_at(t - br.triggered_at.unwrap_or(t)),
                Some(&(psi0, u0)) => {
                    st[2] = unwrap_near(st[2], psi0);
                    [(st[2] - psi0) / dt, (st[3] - u0) / dt]
                }
                None => [0.0, 0.0],
            };
            seen.insert(b.id.clone(), (st[2], st[3]));
            for i in missing {
                if (self.egos[i].z[0] - st[0]).hypot(self.egos[i].z[1] - st[1]) <= f.context_range {
                    self.obs_of[i].push((
                        b.id.clone(),
                        Obstacle {
                            state: st,
                            inputs,
                            length: br.length,
                            width: br.width,
                            weight: 1.0,
                        },
                    ));
                }
            }
        }
        // the egos' own states (bridge-driven: the plant; others: SUMO)
        for i in 0..self.egos.len() {
            let e = &self.egos[i];
            if e.outcome.is_some() || e.mode != Mode::Sumo || (k == 0 && e.declared) {
                continue;
            }
            match self.session.vehicle_state(&e.id)? {
                None => {
                    let id = e.id.clone();
                    if self.session.arrived()?.contains(&id) {
                        self.event(t, &id, "ego arrived at the end of its route".into());
                        self.egos[i].outcome = Some(EgoOutcome::Arrived { t });
                    } else {
                        self.event(t, &id, "ego vanished".into());
                        self.egos[i].outcome = Some(EgoOutcome::Vanished { t });
                    }
                    if let Some(c) = self.controllers.as_mut() {
                        c.drop_ego(i);
                    }
                }
                Some((p, v, l)) => {
                    let q = to_ecam(&p, l);
                    let e = &mut self.egos[i];
                    let psi = unwrap_near(q.psi, e.z[2]);
                    let mut s = self.model.state_from_unicycle([q.x, q.y, psi, v]);
                    if k > 0 {
                        // keep the yaw rate estimate for the TTC prediction
                        e.u = [(psi - e.z[2]) / dt, (v - e.z[3]) / dt];
                    }
                    std::mem::swap(&mut e.z, &mut s);
                }
            }
        }
        for e in &self.egos {
            seen.insert(e.id.clone(), (e.z[2], e.z[3]));
        }
        self.prev = seen;
        // distances to everything near: do they grow (the threat-over rule)?
        for i in 0..self.egos.len() {
            let e = &mut self.egos[i];
            let now: HashMap<String, f64> = self.obs_of[i]
                .iter()
                .map(|(id, o)| (id.clone(), (o.state[0] - e.z[0]).hypot(o.state[1] - e.z[1])))
                .filter(|(_, d)| *d < NEAR)
                .collect();
            e.distances_growing = now.iter().all(|(id, d)| e.distances.get(id).is_none_or(|d0| *d >= d0 - 1e-6));
            e.distances = now;
        }
        Ok(())
    }

    /// Collisions. The outcome is ecam's footprint check (the standalone simulator's): SUMO's
    /// own check is along lanes, which reports contacts that are not there for vehicles placed
    /// off their lane centre. SUMO's reports are kept beside it (`sumo_reported`), once per pair;
    /// a rule breaker's collision with a third party makes the experiment inconclusive. Teleports
    /// of egos and breakers are events with SUMO's reason.
    pub(super) fn check_collisions(&mut self, k: usize, t: f64) -> Result<(), RunError> {
        if k > 0 {
            for c in self.session.collisions()? {
                if let Some(r) = self
                    .collisions
                    .iter_mut()
                    .find(|r| r.collision.collider == c.collider && r.collision.victim == c.victim)
                {
                    r.steps += 1;
                    continue;
                }
                for (i, e) in self.egos.iter_mut().enumerate() {
                    if e.sumo_reported.is_some() || (c.collider != e.id && c.victim != e.id) {
                        continue;
                    }
                    let other = if c.collider == e.id { &c.victim } else { &c.collider };
                    let obs: Vec<Obstacle> = self.obs_of[i]
                        .iter()
                        .filter(|(id, _)| id == other)
                        .map(|(_, o)| o.clone())
                        .collect();
                    let overlap = check_collision(&e.z, &obs, &self.body, &self.no_road).is_some();
                    e.sumo_reported = Some(SumoReported {
                        t,
                        with: other.clone(),
                        kind: c.kind.clone(),
                        footprints_overlap: overlap,
                    });
                }
                let breaker = |id: &str| self.loaded.file.breakers.iter().any(|b| b.id == id);
                let ego = |id: &str| self.ego_ids.iter().any(|e| e == id);
                for (a, b) in [(&c.collider, &c.victim), (&c.victim, &c.collider)] {
                    if breaker(a) && !ego(b) && !breaker(b) {
                        self.void_at
                            .push((t, format!("rule breaker {a} collided with {b} (a third party) at t = {t:.2} s")));
                    }
                }
                self.event(
                    t,
                    &c.collider,
                    format!("SUMO reports a {} collision with {} on {}", c.kind, c.victim, c.lane),
                );
                self.collisions.push(CollisionRecord {
                    t,
                    sumo_t: self.t0_sumo + t,
                    collision: c,
                    steps: 1,
                });
            }
            self.teleports(t)?;
        }
        for i in 0..self.egos.len() {
            if self.egos[i].outcome.is_none() {
                let named = std::mem::take(&mut self.obs_of[i]);
                self.check_ego(i, t, &named);
                self.obs_of[i] = named;
            }
        }
        Ok(())
    }

    /// Ego `i` at `t` against `named` (SUMO id, obstacle) and the road (ecam's footprint
    /// check): on a contact its outcome is recorded, what it hit named by SUMO id, and its
    /// cooperative group dissolved.
    pub(super) fn check_ego(&mut self, i: usize, t: f64, named: &[(String, Obstacle)]) {
        let obs: Vec<Obstacle> = named.iter().map(|(_, o)| o.clone()).collect();
        let z = &self.egos[i].z;
        let Some((hit, _, driver_zone)) = check_collision(z, &obs, &self.body, &self.road) else {
            return;
        };
        let with = match hit {
            Hit::Obstacle { index } => named[index].0.clone(),
            Hit::Road { index } => format!("road boundary {index}"),
            Hit::Ego { index } => format!("ego {index}"),
        };
        let relative_speed = impact_speed(&self.model, z, &obs, &hit);
        self.egos[i].outcome = Some(EgoOutcome::Collision {
            t,
            with,
            driver_zone,
            ego_speed: z[3],
            relative_speed,
        });
        if let Some(c) = self.controllers.as_mut() {
            c.drop_ego(i);
        }
    }

    /// Egos and breakers whose teleport started in the last step, with SUMO's reason.
    fn teleports(&mut self, t: f64) -> Result<(), RunError> {
        let ids = self.session.teleports()?;
        for id in ids {
            let is_ego = self.egos.iter().position(|e| e.id == id && e.outcome.is_none());
            let is_breaker = self.loaded.file.breakers.iter().any(|b| b.id == id);
            if is_ego.is_none() && !is_breaker {
                continue;
            }
            let reason = self.teleport_reason(&id);
            self.event(t, &id, format!("teleported by SUMO: {reason}"));
            if let Some(i) = is_ego {
                self.egos[i].outcome = Some(EgoOutcome::Teleported { t, reason });
                if let Some(c) = self.controllers.as_mut() {
                    c.drop_ego(i);
                }
            } else {
                self.void
                    .push(format!("rule breaker {id} was teleported at t = {t:.2} s ({reason})"));
            }
        }
        Ok(())
    }

    /// SUMO's reason for teleporting `id`, from its warnings in the error log ("Teleporting
    /// vehicle 'x'; waited too long (jam), lane=..."); SUMO writes them out when it flushes.
    fn teleport_reason(&mut self, id: &str) -> String {
        let text = std::fs::read_to_string(&self.error_log).unwrap_or_default();
        let key = format!("Teleporting vehicle '{id}'; ");
        let found = text[self.log_read.min(text.len())..].rfind(&key).map(|p| {
            let rest = &text[self.log_read + p + key.len()..];
            rest.lines().next().unwrap_or_default().to_string()
        });
        self.log_read = text.len();
        found.unwrap_or_else(|| "reason not in SUMO's log (warnings off?)".into())
    }
}
