//! The phases of a step: insertion (once), the breakers' triggers, engagement and release
//! decisions, the control step (MPC or tracking, plant, placement), the hand-back, the breakers'
//! own motion.

use super::*;
use crate::control::EgoInput;
use crate::handback;
use crate::scenario::BreakerKind;
use crate::ttc::time_to_collision;
use ecam_core::geometry::obb::overlaps;
use ecam_core::geometry::{relative_speed, Pose};
use ecam_core::model::{VehicleModel, NX_MAX};
use ecam_core::sim::check_collision;
use std::time::Instant;

/// An ego slower than this is at rest for the threat-over rule (m/s).
const AT_REST: f64 = 0.1;

/// A vehicle the experiment declares, as inserted.
struct Decl<'a> {
    what: &'static str,
    id: &'a str,
    spec: RouteSpec,
    vtype: String,
    state: Option<[f64; 4]>,
    /// depart position, speed and lane
    depart: [&'a str; 3],
}

impl Experiment<'_> {
    /// Insert the egos and breakers (two SUMO steps: placed one step of straight motion before
    /// their declared states, then at them, so that at t = 0 they are exactly there with SUMO's
    /// speed, the displacement per step, equal to u), subscribe the egos' contexts, derive the
    /// road, make the controllers, and give the first ego green when the experiment asks.
    pub fn insert(&mut self) -> Result<(), RunError> {
        let f = &self.loaded.file;
        let dt = self.dt;
        let n_egos = self.opt.egos.unwrap_or(f.egos.len());
        let present = self.session.loaded_ids()?;
        let decls: Vec<Decl> = f
            .egos
            .iter()
            .map(|e| Decl {
                what: "ego",
                id: &e.id,
                spec: e.route_spec(),
                vtype: f.vtype_of(&e.vtype),
                state: e.state,
                depart: [&e.depart_pos, &e.depart_speed, &e.depart_lane],
            })
            .chain(f.breakers.iter().map(|b| Decl {
                what: "breaker",
                id: &b.id,
                spec: b.route_spec(),
                vtype: f.vtype_of(&b.vtype),
                state: b.state,
                depart: [&b.depart_pos, &b.depart_speed, &b.depart_lane],
            }))
            .collect();
        for d in &decls {
            if present.iter().any(|p| p == d.id) {
                return Err(RunError::IdTaken {
                    what: d.what,
                    id: d.id.to_string(),
                    path: self.loaded.path.display().to_string(),
                });
            }
            let route = self.route_id(d.id, &d.spec)?;
            let [pos, speed, lane] = d.depart;
            let speed = d.state.map(|s| format!("{}", s[3])).unwrap_or(speed.to_string());
            self.session.add_vehicle(d.id, &route, &d.vtype, pos, &speed, lane)?;
        }
        let back = |s: &[f64; 4]| [s[0] - s[3] * dt * s[2].cos(), s[1] - s[3] * dt * s[2].sin(), s[2], s[3]];
        let mut dims: HashMap<String, (f64, f64)> = HashMap::new();
        for d in &decls {
            let (l, w) = self.session.vehicle_dims(d.id)?;
            dims.insert(d.id.to_string(), (l, w));
            if let Some(s) = &d.state {
                place(&self.session, d.id, &back(s), l, 2)?;
            }
        }
        self.session.step()?;
        let not_inserted = |what: &'static str, id: &str, spec: &RouteSpec, pos: &str| RunError::NotInserted {
            what,
            id: id.to_string(),
            route: spec.to_string(),
            pos: pos.to_string(),
        };
        for e in f.egos.iter().take(n_egos) {
            self.session.subscribe_context(&e.id, f.context_range).map_err(|err| match err {
                SumoError::Vanished { .. } => not_inserted("ego", &e.id, &e.route_spec(), &e.depart_pos),
                other => other.into(),
            })?;
        }
        // a breaker SUMO has not inserted (its place taken) would come later as ordinary traffic
        let running = self.session.vehicle_ids()?;
        if let Some(b) = f.breakers.iter().find(|b| !running.contains(&b.id)) {
            return Err(not_inserted("breaker", &b.id, &b.route_spec(), &b.depart_pos));
        }
        for d in &decls {
            if let Some(s) = &d.state {
                place(&self.session, d.id, s, dims[d.id].0, 2)?;
            }
        }
        self.session.step()?;
        self.t0_sumo = self.session.time()?;
        for e in f.egos.iter().take(n_egos) {
            let control = if self.opt.uncontrolled { Control::Sumo } else { e.control };
            let Some((p, v, l)) = self.session.vehicle_state(&e.id)? else {
                return Err(not_inserted("ego", &e.id, &e.route_spec(), &e.depart_pos));
            };
            let q = to_ecam(&p, l);
            let route = self.session.route_of(&e.id)?;
            if let Some(s) = e.state {
                // placing a declared state (keepRoute=2) off the route makes SUMO replace the
                // route by the edge it finds there: refused, not driven on that edge alone
                let declared = match e.route_spec() {
                    RouteSpec::Named(r) => self.session.route_edges(&r)?,
                    RouteSpec::Edges(edges) => edges,
                };
                let edge = self.session.road_of(&e.id)?;
                if !edge.starts_with(':') && !declared.contains(&edge) {
                    return Err(RunError::OffRoute {
                        id: e.id.clone(),
                        x: s[0],
                        y: s[1],
                        path: self.loaded.path.display().to_string(),
                        route: e.route_spec().to_string(),
                        edge,
                    });
                }
            }
            self.egos.push(EgoRun {
                id: e.id.clone(),
                control,
                // a declared state is exact at t = 0 (SUMO may cap the reported speed at the
                // lane's allowed speed, e.g. inside a junction)
                z: self.model.state_from_unicycle(e.state.unwrap_or([q.x, q.y, q.psi, v])),
                mode: Mode::Sumo,
                engaged_at: None,
                last_threat: f64::NEG_INFINITY,
                u: [0.0, 0.0],
                outcome: None,
                sumo_reported: None,
                route,
                declared: e.state.is_some(),
                samples: vec![],
                solve_time_max: 0.0,
                length: l,
                target: None,
                distances: HashMap::new(),
                distances_growing: false,
                releases: vec![],
                deferred: false,
            });
        }
        self.ego_ids = self.egos.iter().map(|e| e.id.clone()).collect();
        self.obs_of = vec![vec![]; self.egos.len()];
        self.breakers = f
            .breakers
            .iter()
            .map(|b| BreakerRun {
                triggered_at: None,
                state: None,
                gone: false,
                length: dims[&b.id].0,
                width: dims[&b.id].1,
            })
            .collect();
        self.derive_road()?;
        self.new_controllers()?;
        if f.ego_green() {
            self.green_for_ego()?;
        }
        Ok(())
    }

    /// Switch the first ego's next signal to the first phase of its program in which the ego
    /// has green (whatever the warm-up left), and say what the red-light runners get there.
    fn green_for_ego(&mut self) -> Result<(), RunError> {
        let ego = self.egos[0].id.clone();
        let Some((tls, link, _, state)) = self.session.next_signal(&ego)? else {
            self.notes.push(format!("ego_green: {ego} has no traffic light ahead on its route"));
            return Ok(());
        };
        let phases = self.session.signal_phases(&tls)?;
        let char_at = |s: &str| s.chars().nth(link.max(0) as usize).unwrap_or('?');
        let Some(i) = phases.iter().position(|p| matches!(char_at(p), 'G' | 'g')) else {
            self.notes.push(format!("ego_green: no phase of signal {tls} gives {ego} green"));
            return Ok(());
        };
        if !matches!(state.chars().next(), Some('G' | 'g')) {
            self.session.call("trafficlight.setPhase", (tls.as_str(), i as i32))?;
            self.event(
                0.0,
                &ego,
                format!(
                    "signal {tls} switched to phase {i} ({}): green for the ego (it had '{state}')",
                    phases[i]
                ),
            );
        }
        for b in self.loaded.file.breakers.iter().filter(|b| b.kind == BreakerKind::RedLight) {
            if let Some((bt, bl, _, _)) = self.session.next_signal(&b.id)? {
                let c = if bt == tls {
                    phases[i].chars().nth(bl.max(0) as usize).unwrap_or('?')
                } else {
                    '?'
                };
                if c != 'r' {
                    self.notes.push(format!(
                        "warning: red-light runner {} has '{c}' at signal {bt} while the ego has green",
                        b.id
                    ));
                }
            }
        }
        Ok(())
    }

    /// One step at t = k·dt; true when every ego is done.
    pub(super) fn step(&mut self, k: usize) -> Result<bool, RunError> {
        let t = k as f64 * self.dt;
        self.breaker_triggers(k, t)?;
        self.observe(k, t)?;
        self.check_collisions(k, t)?;
        if self.egos.iter().all(|e| e.outcome.is_some()) {
            return Ok(true);
        }
        let ttcs = self.engage(t)?;
        self.cover_egos(t)?;
        self.control_step(t, &ttcs)?;
        self.move_breakers(t)?;
        self.session.step()?;
        Ok(false)
    }

    /// Rule breakers: triggers and removals (distance triggers use the egos' last states).
    fn breaker_triggers(&mut self, k: usize, t: f64) -> Result<(), RunError> {
        let f = &self.loaded.file;
        for (j, b) in f.breakers.iter().enumerate() {
            if self.breakers[j].gone {
                continue;
            }
            if let Some(tr) = b.remove_at {
                if t + 1e-9 >= tr {
                    match self.session.call("vehicle.remove", (b.id.as_str(),)) {
                        Ok(()) => self.event(t, &b.id, "removed (remove_at)".into()),
                        Err(e) if e.is_vanished() => {}
                        Err(e) => return Err(e.into()),
                    }
                    self.breakers[j].gone = true;
                    continue;
                }
            }
            if self.breakers[j].triggered_at.is_some() {
                continue;
            }
            let Some((p, v, l)) = self.session.vehicle_state(&b.id)? else {
                self.event(t, &b.id, "breaker vanished before its trigger".into());
                self.breakers[j].gone = true;
                continue;
            };
            let q = to_ecam(&p, l);
            let by_time = b.trigger.time.is_some_and(|tt| t + 1e-9 >= tt);
            let by_dist = b.trigger.distance.is_some_and(|d| {
                self.egos
                    .iter()
                    .filter(|e| e.outcome.is_none())
                    .any(|e| (e.z[0] - q.x).hypot(e.z[1] - q.y) <= d)
            });
            if !(by_time || by_dist) {
                continue;
            }
            self.breakers[j].triggered_at = Some(t);
            let id = b.id.as_str();
            let s = &self.session;
            let r: Result<(), SumoError> = (|| {
                match b.kind {
                    BreakerKind::RedLight => {
                        s.call("vehicle.setSpeedMode", (id, 39))?;
                        s.call("vehicle.setLaneChangeMode", (id, 0))?;
                        if let Some(v) = b.speed {
                            s.call("vehicle.setSpeed", (id, v))?;
                        }
                    }
                    BreakerKind::CutIn => {
                        s.call("vehicle.setLaneChangeMode", (id, 0))?;
                        s.call("vehicle.setSpeedMode", (id, 32))?;
                        if let Some(v) = b.speed {
                            s.call("vehicle.setSpeed", (id, v))?;
                        }
                        s.call("vehicle.changeLane", (id, b.target_lane.unwrap_or(0), b.duration.unwrap_or(1.0)))?;
                    }
                    BreakerKind::SuddenStop => {
                        let d = b.decel.unwrap_or(8.0);
                        s.call("vehicle.setDecel", (id, d))?;
                        s.call("vehicle.setEmergencyDecel", (id, d.max(9.0)))?;
                        s.call("vehicle.setLaneChangeMode", (id, 0))?;
                        s.call("vehicle.setSpeed", (id, 0.0))?;
                    }
                    BreakerKind::LossOfControl | BreakerKind::WrongWay => {
                        s.call("vehicle.setLaneChangeMode", (id, 0))?;
                        s.call("vehicle.setSpeedMode", (id, 0))?;
                    }
                }
                Ok(())
            })();
            match r {
                Err(e) if e.is_vanished() => {
                    self.breakers[j].gone = true;
                    continue;
                }
                Err(e) => return Err(e.into()),
                Ok(()) => {}
            }
            if b.leaves_sumo() {
                // at t = 0 a declared state is exact (SUMO may cap the reported speed)
                self.breakers[j].state = Some(if k == 0 {
                    b.state.unwrap_or([q.x, q.y, q.psi, v])
                } else {
                    [q.x, q.y, q.psi, v]
                });
            }
            self.event(t, &b.id, format!("{:?} triggered", b.kind));
        }
        Ok(())
    }

    /// Threats (TTC per ego, against everything around it, other egos included), engagement, the
    /// end of a threat (steering back), the hand-back; the TTCs.
    fn engage(&mut self, t: f64) -> Result<Vec<Option<f64>>, RunError> {
        let f = &self.loaded.file;
        let mut ttcs: Vec<Option<f64>> = vec![None; self.egos.len()];
        for (i, e) in self.egos.iter().enumerate() {
            if e.outcome.is_some() || e.control != Control::Ecam {
                continue;
            }
            // the ego's motion as the TTC's unicycle sees it: its yaw rate and acceleration now
            // under its inputs (for the bicycle, whose inputs are a force and a steering angle)
            let mut dz = [0.0; NX_MAX];
            self.model.f(&e.z, &e.u, &mut dz[..e.z.len()]);
            let me = Obstacle {
                state: [e.z[0], e.z[1], e.z[2], e.z[3]],
                inputs: [dz[2], dz[3]],
                length: self.body.length,
                width: self.body.width,
                weight: 1.0,
            };
            let obs: Vec<Obstacle> = self.obs_of[i].iter().map(|(_, o)| o.clone()).collect();
            ttcs[i] = time_to_collision(&me, &obs, f.ttc, self.dt).map(|(t, _)| t);
        }
        let threat: Vec<bool> = ttcs.iter().map(|t| t.is_some_and(|t| t <= f.ttc)).collect();
        let group: Vec<usize> = self
            .controllers
            .as_ref()
            .and_then(|c| c.group())
            .map(|g| g.to_vec())
            .unwrap_or_default();
        let group_threat = group.iter().any(|&i| threat[i]);
        for i in 0..self.egos.len() {
            let e = &self.egos[i];
            if e.outcome.is_some() || e.control != Control::Ecam {
                continue;
            }
            let th = if group.contains(&i) { group_threat } else { threat[i] };
            if th {
                let e = &mut self.egos[i];
                e.last_threat = t;
                if e.mode != Mode::Ecam {
                    if e.mode == Mode::Sumo {
                        self.keep_route_ahead(i)?;
                    }
                    let e = &mut self.egos[i];
                    e.mode = Mode::Ecam;
                    e.target = None;
                    e.engaged_at.get_or_insert(t);
                    let id = e.id.clone();
                    if let Some(c) = self.controllers.as_mut() {
                        c.engage(i);
                    }
                    self.event(t, &id, format!("ecam engaged (TTC {:.2} s)", ttcs[i].unwrap_or(0.0)));
                }
                continue;
            }
            // an ego at rest closes in on nothing: the vehicles queueing behind it or crossing
            // ahead of it do not hold it (else it stood where ecam stopped it for good)
            let at_rest = e.z[3] < AT_REST;
            let distances_growing = e.distances_growing;
            let over = t - e.last_threat >= f.release - 1e-9 && (distances_growing || at_rest);
            match e.mode {
                Mode::Ecam if over => match self.return_target(i) {
                    Some(target) => {
                        let lane = target.lane.clone();
                        let e = &mut self.egos[i];
                        e.mode = Mode::Returning;
                        e.target = Some(target);
                        e.deferred = false;
                        let id = e.id.clone();
                        self.event(
                            t,
                            &id,
                            format!(
                                "threat over (no TTC below {} s for {} s, {}): back to lane {lane}",
                                f.ttc,
                                f.release,
                                if distances_growing { "distances non-decreasing" } else { "at rest" }
                            ),
                        );
                    }
                    None => self.defer(i, t, format!("no lane along its heading within {} m", handback::REACH)),
                },
                Mode::Returning => self.returning(i, t)?,
                _ => {}
            }
        }
        Ok(ttcs)
    }

    /// Inputs of the bridge-driven egos (MPC or tracking), the plant over one step with the
    /// collision check at every sub-step, and their placement in SUMO.
    fn control_step(&mut self, t: f64, ttcs: &[Option<f64>]) -> Result<(), RunError> {
        let engaged: Vec<usize> = (0..self.egos.len())
            .filter(|&i| self.egos[i].outcome.is_none() && self.egos[i].mode == Mode::Ecam)
            .collect();
        let inputs: Vec<EgoInput> = engaged
            .iter()
            .map(|&i| EgoInput {
                index: i,
                state: &self.egos[i].z,
                context: &self.obs_of[i],
            })
            .collect();
        let cmds = match self.controllers.as_mut() {
            Some(c) if !inputs.is_empty() => c.step(&inputs)?,
            _ => vec![],
        };
        let coop_ran: Vec<usize> = cmds.iter().filter(|c| c.cooperative).map(|c| c.index).collect();
        for c in &cmds {
            let e = &mut self.egos[c.index];
            e.u = c.u;
            e.solve_time_max = e.solve_time_max.max(c.solve_time);
        }
        for i in 0..self.egos.len() {
            let e = &self.egos[i];
            if e.outcome.is_none() && e.mode == Mode::Returning {
                if let Some(target) = &e.target {
                    let around: Vec<Obstacle> = self.obs_of[i].iter().map(|(_, o)| o.clone()).collect();
                    let v = handback::safe_speed(target, &e.z, self.body.length, &around);
                    let u = handback::track(&self.model, &e.z, target, v);
                    self.egos[i].u = u;
                }
            }
        }
        for (i, ttc) in ttcs.iter().enumerate() {
            let e = &self.egos[i];
            if e.outcome.is_some() {
                continue;
            }
            let p = to_sumo(
                &EcamPose {
                    x: e.z[0],
                    y: e.z[1],
                    psi: e.z[2],
                },
                e.length,
            );
            let sample = EgoSample {
                t,
                sumo_t: self.t0_sumo + t,
                state: [e.z[0], e.z[1], e.z[2], e.z[3]],
                sumo_pose: [p.x, p.y, p.angle_deg],
                mode: e.mode,
                engaged: e.mode == Mode::Ecam,
                u: (e.mode != Mode::Sumo).then_some(e.u),
                ttc: *ttc,
                context: self.obs_of[i].len(),
            };
            self.egos[i].samples.push(sample);
        }
        let driven: Vec<usize> = (0..self.egos.len()).filter(|&i| self.egos[i].bridge_driven()).collect();
        if driven.is_empty() {
            return Ok(());
        }
        self.plant(t, &driven, &coop_ran);
        let tic = Instant::now();
        for &i in &driven {
            if self.egos[i].outcome.is_some() {
                continue;
            }
            match place(&self.session, &self.egos[i].id, &self.egos[i].z, self.egos[i].length, 2) {
                Ok(()) => {}
                Err(e) if e.is_vanished() => {
                    self.egos[i].outcome.get_or_insert(EgoOutcome::Vanished { t });
                }
                Err(e) => return Err(e.into()),
            }
        }
        let c = tic.elapsed().as_secs_f64();
        self.cost_total += c;
        self.cost_max = self.cost_max.max(c);
        Ok(())
    }

    /// The plant of the bridge-driven egos over one step: RK4 sub-steps, the obstacles advanced
    /// by their estimated inputs, the collision check at every sub-step (the standalone
    /// simulator's), and ego–ego contact inside the cooperative group.
    fn plant(&mut self, t: f64, driven: &[usize], coop_ran: &[usize]) {
        let h = self.dt / self.substeps as f64;
        let in_group = |i: usize, id: &str, ids: &[String]| coop_ran.contains(&i) && ids.iter().any(|e| e == id);
        let mut obs: Vec<Vec<(String, Obstacle)>> = driven
            .iter()
            .map(|&i| {
                self.obs_of[i]
                    .iter()
                    .filter(|(id, _)| !in_group(i, id, &self.ego_ids))
                    .cloned()
                    .collect()
            })
            .collect();
        for s in 0..self.substeps {
            let ts = t + (s + 1) as f64 * h;
            for &i in driven {
                if self.egos[i].outcome.is_none() {
                    let u = self.egos[i].u;
                    self.model.rk4(&mut self.egos[i].z, &u, h, 1);
                }
            }
            for (n, &i) in driven.iter().enumerate() {
                for (_, o) in obs[n].iter_mut() {
                    o.advance(h, 1);
                }
                if self.egos[i].outcome.is_none() {
                    self.check_ego(i, ts, &obs[n]);
                }
            }
            for a in 0..coop_ran.len() {
                for b in a + 1..coop_ran.len() {
                    self.ego_contact(coop_ran[a], coop_ran[b], ts);
                }
            }
        }
    }

    /// Contact between two egos of the cooperative group at `ts`.
    fn ego_contact(&mut self, ia: usize, ib: usize, ts: f64) {
        let pose = |z: &[f64]| Pose::new(z[0], z[1], z[2]);
        let ca = self.body.obb(pose(&self.egos[ia].z)).corners();
        let cb = self.body.obb(pose(&self.egos[ib].z)).corners();
        if !overlaps(&ca, &cb) {
            return;
        }
        for (x, y) in [(ia, ib), (ib, ia)] {
            if self.egos[x].outcome.is_some() {
                continue;
            }
            let zy = &self.egos[y].z;
            let other = Obstacle {
                state: [zy[0], zy[1], zy[2], zy[3]],
                inputs: [0.0, 0.0],
                length: self.body.length,
                width: self.body.width,
                weight: 1.0,
            };
            let dz = check_collision(&self.egos[x].z, &[other], &self.body, &self.no_road).is_some_and(|(_, _, d)| d);
            self.egos[x].outcome = Some(EgoOutcome::Collision {
                t: ts,
                with: self.egos[y].id.clone(),
                driver_zone: dz,
                ego_speed: self.egos[x].z[3],
                relative_speed: relative_speed(self.model.velocity(&self.egos[x].z), self.model.velocity(zy)),
            });
        }
        if let Some(c) = self.controllers.as_mut() {
            c.drop_ego(ia);
        }
    }

    /// Breakers out of SUMO's control: unicycle under their inputs, re-placed every step.
    fn move_breakers(&mut self, t: f64) -> Result<(), RunError> {
        let f = &self.loaded.file;
        for (j, b) in f.breakers.iter().enumerate() {
            let br = &mut self.breakers[j];
            if br.gone {
                continue;
            }
            let (Some(t0), Some(s)) = (br.triggered_at, br.state.as_mut()) else {
                continue;
            };
            let mut o = Obstacle {
                state: *s,
                inputs: b.inputs_at(t - t0),
                length: br.length,
                width: br.width,
                weight: 1.0,
            };
            o.advance(self.dt, self.substeps);
            *s = o.state;
            let s = *s;
            let l = br.length;
            match place(&self.session, &b.id, &s, l, 2) {
                Ok(()) => {}
                Err(e) if e.is_vanished() => {
                    self.breakers[j].gone = true;
                    self.event(t, &b.id, "breaker vanished".into());
                }
                Err(e) => return Err(e.into()),
            }
        }
        Ok(())
    }
}
