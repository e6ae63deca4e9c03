//! One experiment in SUMO: background traffic by SUMO, rule breakers injected as declared, egos
//! driven by SUMO until the TTC rule engages ecam's MPC, which then places them every step with
//! `moveToXY(keepRoute=2)` from the state of ecam's plant model.

use crate::coords::{to_ecam, to_sumo, unwrap_near, EcamPose};
use crate::scenario::{BreakerKind, Control, Loaded};
use crate::session::{RawVehicle, Session, SessionConfig, SumoCollision, SumoError};
use crate::ttc::time_to_collision;
use ecam_core::geometry::obb::overlaps;
use ecam_core::geometry::Pose;
use ecam_core::model::{AnyModel, VehicleModel};
use ecam_core::mpc::CoopController;
use ecam_core::mpc::{Controller, MpcError};
use ecam_core::scene::Obstacle;
use ecam_core::sim::{check_collision, Hit, Outcome};
use pyo3::types::PyAnyMethods;
use serde::Serialize;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Sumo(#[from] SumoError),
    #[error("MPC: {0}")]
    Mpc(#[from] MpcError),
    #[error("standalone simulator: {0}")]
    Sim(#[from] ecam_core::sim::SimError),
    #[error("{0}")]
    Options(String),
}

/// An engaged ego is handed back to SUMO only within this distance of a lane centre of its
/// route (m): SUMO then snaps it onto the lane (moveToXY keepRoute=1).
pub const RELEASE_LATERAL: f64 = 0.5;

/// After a warm-up, background vehicles closer than this to a declared ego or breaker state are
/// removed before the experiment's vehicles are inserted (m).
pub const CLEAR_RADIUS: f64 = 15.0;

/// Command-line choices on top of the file.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Use the first N `[[ego]]`s as egos (the rest drive as ordinary SUMO vehicles).
    pub egos: Option<usize>,
    /// One cooperative MPC for all ecam egos.
    pub cooperative: bool,
    /// Stop after this many steps.
    pub steps: Option<usize>,
    pub gui: bool,
    pub fcd: Option<PathBuf>,
    pub collision_output: Option<PathBuf>,
    /// Every ego is driven by SUMO only (the uncontrolled reference).
    pub uncontrolled: bool,
    /// Override the file's `background`.
    pub background: Option<f64>,
    /// Override the file's `warmup` (s).
    pub warmup: Option<f64>,
    pub seed: Option<u64>,
    /// Also run the standalone simulator on the case file and include it in the report.
    pub standalone: bool,
}

/// How an ego's run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum EgoOutcome {
    Success {
        t_end: f64,
    },
    Collision {
        t: f64,
        /// the other vehicle's SUMO id, or "road boundary i"
        with: String,
        /// whether the contact region touches the driver zone
        driver_zone: bool,
        ego_speed: f64,
    },
    Vanished {
        t: f64,
    },
}

impl EgoOutcome {
    pub fn is_success(&self) -> bool {
        matches!(self, EgoOutcome::Success { .. })
    }
    pub fn summary(&self) -> String {
        match self {
            EgoOutcome::Success { t_end } => format!("success (no collision until t = {t_end:.2} s)"),
            EgoOutcome::Collision {
                t,
                with,
                driver_zone,
                ego_speed,
            } => format!(
                "collision with {with} at t = {t:.2} s, ego speed {ego_speed:.1} m/s, driver zone {}",
                if *driver_zone { "HIT" } else { "not hit" }
            ),
            EgoOutcome::Vanished { t } => format!("vanished from SUMO at t = {t:.2} s"),
        }
    }
}

/// A collision SUMO reported for an ego.
#[derive(Clone, Debug, Serialize)]
pub struct SumoReported {
    pub t: f64,
    pub with: String,
    /// SUMO's collision type (collision, frontal, side, junction, ...)
    pub kind: String,
    /// whether ecam's footprints of the two overlap at that step
    pub footprints_overlap: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct EgoSample {
    pub t: f64,
    /// ecam state [X, Y, ψ, u] at t (centre)
    pub state: [f64; 4],
    pub engaged: bool,
    /// input applied over [t, t + dt) while engaged
    pub u: Option<[f64; 2]>,
    pub ttc: Option<f64>,
    /// vehicles in the ego's context (its surroundings) at t
    pub context: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct EgoReport {
    pub id: String,
    pub control: Control,
    pub outcome: EgoOutcome,
    /// the first collision SUMO reported for this ego (its lane-based check)
    pub sumo_reported: Option<SumoReported>,
    pub engaged_at: Option<f64>,
    pub samples: Vec<EgoSample>,
    pub solve_time_max: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Event {
    pub t: f64,
    pub vehicle: String,
    pub what: String,
}

/// The standalone simulator on the same case file, for comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Standalone {
    pub outcomes: Vec<String>,
    pub success: Vec<bool>,
    /// per ego: [t, X, Y, ψ, u]
    pub trajectories: Vec<Vec<[f64; 5]>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CostStats {
    pub steps: usize,
    pub mean_us: f64,
    pub max_us: f64,
    pub mean_context_vehicles: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub scenario: String,
    pub name: String,
    pub dt: f64,
    pub steps: usize,
    pub cooperative: bool,
    pub egos: Vec<EgoReport>,
    pub events: Vec<Event>,
    pub sumo_collisions: Vec<(f64, SumoCollision)>,
    /// the bridge's own cost per step: context reads + conversion + ego writes
    pub bridge_cost: CostStats,
    pub standalone: Option<Standalone>,
}

struct EgoRun {
    id: String,
    control: Control,
    z: Vec<f64>,
    engaged: bool,
    engaged_at: Option<f64>,
    last_threat: f64,
    u: [f64; 2],
    ctrl: Option<Controller>,
    outcome: Option<EgoOutcome>,
    sumo_reported: Option<SumoReported>,
    /// the route's edges at insertion (restored when ecam hands the ego back to SUMO)
    route: Vec<String>,
    release_deferred: bool,
    /// inserted at a declared state
    declared: bool,
    samples: Vec<EgoSample>,
    solve_time_max: f64,
    length: f64,
}

struct BreakerRun {
    triggered_at: Option<f64>,
    state: Option<[f64; 4]>,
    gone: bool,
}

fn state_from_raw(v: &RawVehicle) -> [f64; 4] {
    let p = to_ecam(&v.pose, v.length);
    [p.x, p.y, p.psi, v.speed]
}

fn place(session: &Session, id: &str, s: &[f64], length: f64, keep_route: i32) -> Result<(), SumoError> {
    let p = to_sumo(
        &EcamPose {
            x: s[0],
            y: s[1],
            psi: s[2],
        },
        length,
    );
    session.move_to_xy(id, &p, keep_route)
}

/// Run the experiment.
pub fn run(loaded: &Loaded, opt: &RunOptions) -> Result<Report, RunError> {
    let f = &loaded.file;
    let case = &loaded.case;
    let settings = case.mpc_settings();
    let dt = settings.dt;
    let model: AnyModel = case.model();
    let body = case.body();
    let road = case.road.clone();
    let substeps = case.file.sim.substeps.max(1);
    let n_egos = opt.egos.unwrap_or(f.egos.len());
    if n_egos == 0 || n_egos > f.egos.len() {
        return Err(RunError::Options(format!(
            "--egos {n_egos}: {} declares {} [[ego]] (need 1..={})",
            loaded.path.display(),
            f.egos.len(),
            f.egos.len()
        )));
    }
    let mut cfg = SessionConfig::new(&loaded.sumocfg, dt);
    cfg.seed = opt.seed.unwrap_or(f.seed);
    cfg.scale = opt.background.unwrap_or(f.background);
    cfg.gui = opt.gui;
    cfg.fcd = opt.fcd.clone();
    cfg.collision_output = opt.collision_output.clone();
    cfg.extra = f.sumo_options.clone();
    let mut session = Session::start(&cfg)?;
    let mut events: Vec<Event> = vec![];

    // warm-up, then insert egos and breakers at their declared places
    let warmup = opt.warmup.unwrap_or(f.warmup);
    let warm = (warmup / dt).round() as usize;
    for _ in 0..warm {
        session.step()?;
    }
    if warm > 0 {
        // make room for the experiment: background vehicles near a declared state are removed
        let places: Vec<[f64; 4]> = f
            .egos
            .iter()
            .filter_map(|e| e.state)
            .chain(f.breakers.iter().filter_map(|b| b.state))
            .collect();
        let mut removed = 0;
        for id in session.vehicle_ids()? {
            let Some((p, _, l)) = session.vehicle_state(&id)? else { continue };
            let q = to_ecam(&p, l);
            if places.iter().any(|s| (s[0] - q.x).hypot(s[1] - q.y) < CLEAR_RADIUS) {
                session.call("vehicle.remove", (id.as_str(),))?;
                removed += 1;
            }
        }
        events.push(Event {
            t: 0.0,
            vehicle: String::new(),
            what: format!(
                "after {warmup} s of warm-up: {} background vehicles, {removed} removed within {CLEAR_RADIUS} m of the declared states",
                session.vehicle_ids()?.len()
            ),
        });
    }
    let all_egos = &f.egos;
    for e in all_egos {
        let speed = e.state.map(|s| format!("{}", s[3])).unwrap_or(e.depart_speed.clone());
        session.add_vehicle(&e.id, &e.route, &e.depart_pos, &speed, &e.depart_lane)?;
    }
    for b in &f.breakers {
        let speed = b.state.map(|s| format!("{}", s[3])).unwrap_or(b.depart_speed.clone());
        session.add_vehicle(&b.id, &b.route, &b.depart_pos, &speed, &b.depart_lane)?;
    }
    let length_of =
        |session: &Session, id: &str| -> Result<f64, SumoError> { session.call_with("vehicle.getLength", (id,), |r| r.extract()) };
    // Insertion takes two steps: SUMO inserts the vehicles in the first (context subscriptions
    // need a vehicle in the network and deliver results from the next step on); vehicles with a
    // declared `state` are placed one step of straight motion before it, then at it, so that at
    // t = 0 they are exactly at their state with SUMO's speed (displacement per step) equal to u.
    let back = |s: &[f64; 4]| [s[0] - s[3] * dt * s[2].cos(), s[1] - s[3] * dt * s[2].sin(), s[2], s[3]];
    let declared: Vec<(&str, Option<[f64; 4]>)> = all_egos
        .iter()
        .map(|e| (e.id.as_str(), e.state))
        .chain(f.breakers.iter().map(|b| (b.id.as_str(), b.state)))
        .collect();
    let mut lengths: HashMap<&str, f64> = HashMap::new();
    for &(id, st) in &declared {
        let l = length_of(&session, id)?;
        lengths.insert(id, l);
        if let Some(s) = st {
            place(&session, id, &back(&s), l, 2)?;
        }
    }
    session.step()?;
    for (i, e) in all_egos.iter().enumerate().take(n_egos) {
        session.subscribe_context(&e.id, f.context_range).map_err(|err| match err {
            SumoError::Vanished { .. } => RunError::Options(format!(
                "ego[{i}] '{}' was not inserted by SUMO (route {:?}, depart_pos {:?}): the place is taken or invalid",
                e.id, e.route, e.depart_pos
            )),
            other => other.into(),
        })?;
    }
    for &(id, st) in &declared {
        if let Some(s) = st {
            place(&session, id, &s, lengths[id], 2)?;
        }
    }
    session.step()?;

    let mut egos: Vec<EgoRun> = vec![];
    for (i, e) in all_egos.iter().enumerate().take(n_egos) {
        let control = if opt.uncontrolled { Control::Sumo } else { e.control };
        let Some((p, v, l)) = session.vehicle_state(&e.id)? else {
            return Err(RunError::Options(format!(
                "ego[{i}] '{}' was not inserted by SUMO (route {:?}, depart_pos {:?}): the place is taken or invalid",
                e.id, e.route, e.depart_pos
            )));
        };
        let q = to_ecam(&p, l);
        let ctrl = if control == Control::Ecam && !opt.cooperative {
            Some(case.controller()?)
        } else {
            None
        };
        egos.push(EgoRun {
            id: e.id.clone(),
            control,
            // a declared state is exact at t = 0 (SUMO may cap the reported speed at the lane's
            // allowed speed, e.g. inside a junction)
            z: model.state_from_unicycle(e.state.unwrap_or([q.x, q.y, q.psi, v])),
            engaged: false,
            engaged_at: None,
            last_threat: f64::NEG_INFINITY,
            u: [0.0, 0.0],
            ctrl,
            outcome: None,
            sumo_reported: None,
            route: session.call_with("vehicle.getRoute", (e.id.as_str(),), |r| r.extract())?,
            release_deferred: false,
            declared: e.state.is_some(),
            samples: vec![],
            solve_time_max: 0.0,
            length: l,
        });
    }
    let coop_idx: Vec<usize> = (0..egos.len()).filter(|&i| egos[i].control == Control::Ecam).collect();
    let mut coop = if opt.cooperative && !coop_idx.is_empty() {
        Some(CoopController::new(
            model.clone(),
            settings.clone(),
            body.clone(),
            road.clone(),
            coop_idx.len(),
        )?)
    } else {
        None
    };
    let ego_ids: Vec<String> = egos.iter().map(|e| e.id.clone()).collect();
    let mut breakers: Vec<BreakerRun> = f
        .breakers
        .iter()
        .map(|_| BreakerRun {
            triggered_at: None,
            state: None,
            gone: false,
        })
        .collect();

    let n_steps = opt.steps.unwrap_or((f.t_max / dt).round() as usize);
    let mut prev: HashMap<String, (f64, f64)> = HashMap::new();
    let mut raw: Vec<RawVehicle> = Vec::new();
    let mut sumo_collisions = vec![];
    let mut cost_total = 0.0;
    let mut cost_max: f64 = 0.0;
    let mut ctx_total = 0usize;
    let mut steps_done = 0;
    let mut obs_of: Vec<Vec<(String, Obstacle)>> = vec![vec![]; egos.len()];
    // driver-zone check of a contact SUMO reported: the obstacle only, no road
    let no_road = ecam_core::scene::Road::new("none", vec![]).map_err(|e| RunError::Options(e.to_string()))?;

    for k in 0..n_steps {
        let t = k as f64 * dt;
        steps_done = k + 1;
        // 0. rule breakers: triggers and removals (distance triggers use the egos' last states)
        for (j, b) in f.breakers.iter().enumerate() {
            let br = &mut breakers[j];
            if br.gone {
                continue;
            }
            if let Some(tr) = b.remove_at {
                if t + 1e-9 >= tr {
                    match session.call("vehicle.remove", (b.id.as_str(),)) {
                        Ok(()) => events.push(Event {
                            t,
                            vehicle: b.id.clone(),
                            what: "removed (remove_at)".into(),
                        }),
                        Err(e) if e.is_vanished() => {}
                        Err(e) => return Err(e.into()),
                    }
                    br.gone = true;
                    continue;
                }
            }
            if br.triggered_at.is_some() {
                continue;
            }
            let Some((p, v, l)) = session.vehicle_state(&b.id)? else {
                events.push(Event {
                    t,
                    vehicle: b.id.clone(),
                    what: "breaker vanished before its trigger".into(),
                });
                br.gone = true;
                continue;
            };
            let q = to_ecam(&p, l);
            let by_time = b.trigger.time.is_some_and(|tt| t + 1e-9 >= tt);
            let by_dist = b.trigger.distance.is_some_and(|d| {
                egos.iter()
                    .filter(|e| e.outcome.is_none())
                    .any(|e| (e.z[0] - q.x).hypot(e.z[1] - q.y) <= d)
            });
            if !(by_time || by_dist) {
                continue;
            }
            br.triggered_at = Some(t);
            let id = b.id.as_str();
            let r: Result<(), SumoError> = (|| {
                match b.kind {
                    BreakerKind::RedLight => {
                        session.call("vehicle.setSpeedMode", (id, 39))?;
                        session.call("vehicle.setLaneChangeMode", (id, 0))?;
                        if let Some(s) = b.speed {
                            session.call("vehicle.setSpeed", (id, s))?;
                        }
                    }
                    BreakerKind::CutIn => {
                        session.call("vehicle.setLaneChangeMode", (id, 0))?;
                        session.call("vehicle.setSpeedMode", (id, 32))?;
                        if let Some(s) = b.speed {
                            session.call("vehicle.setSpeed", (id, s))?;
                        }
                        session.call("vehicle.changeLane", (id, b.target_lane.unwrap_or(0), b.duration.unwrap_or(1.0)))?;
                    }
                    BreakerKind::SuddenStop => {
                        let d = b.decel.unwrap_or(8.0);
                        session.call("vehicle.setDecel", (id, d))?;
                        session.call("vehicle.setEmergencyDecel", (id, d.max(9.0)))?;
                        session.call("vehicle.setLaneChangeMode", (id, 0))?;
                        session.call("vehicle.setSpeed", (id, 0.0))?;
                    }
                    BreakerKind::LossOfControl | BreakerKind::WrongWay => {
                        session.call("vehicle.setLaneChangeMode", (id, 0))?;
                        session.call("vehicle.setSpeedMode", (id, 0))?;
                    }
                }
                Ok(())
            })();
            match r {
                Err(e) if e.is_vanished() => {
                    br.gone = true;
                    continue;
                }
                Err(e) => return Err(e.into()),
                Ok(()) => {}
            }
            if b.leaves_sumo() {
                // at t = 0 a declared state is exact (SUMO may cap the reported speed)
                br.state = Some(if k == 0 {
                    b.state.unwrap_or([q.x, q.y, q.psi, v])
                } else {
                    [q.x, q.y, q.psi, v]
                });
            }
            events.push(Event {
                t,
                vehicle: b.id.clone(),
                what: format!("{:?} triggered", b.kind),
            });
        }

        let tic = Instant::now();
        // 1. the world at t: every live ego's context -> obstacles (inputs estimated from the previous step)
        let mut seen: HashMap<String, (f64, f64)> = HashMap::new();
        for (i, e) in egos.iter().enumerate() {
            obs_of[i].clear();
            if e.outcome.is_some() {
                continue;
            }
            session.context_into(&e.id, &mut raw)?;
            ctx_total += raw.len();
            for v in &raw {
                let mut s = state_from_raw(v);
                // A vehicle the bridge places itself is where the bridge put it (position and
                // angle read back from SUMO), but SUMO caps its reported speed at the lane's
                // allowed speed (a car placed at 10 m/s on a 6.3 m/s left-turn lane reads 6.8)
                // or reports the chord over the last step: use the bridge's own speed for it.
                if let Some(own) = f
                    .breakers
                    .iter()
                    .zip(&breakers)
                    .find(|(b, br)| b.id == v.id && b.leaves_sumo() && !br.gone)
                    .and_then(|(_, br)| br.state)
                {
                    s[3] = own[3];
                }
                let known = f
                    .breakers
                    .iter()
                    .zip(&breakers)
                    .find(|(b, br)| b.id == v.id && b.known_inputs && b.leaves_sumo() && br.triggered_at.is_some() && !br.gone)
                    .and_then(|(b, br)| br.triggered_at.map(|t0| b.inputs_at(t - t0)));
                let inputs = match prev.get(&v.id) {
                    Some(&(psi0, u0)) => {
                        s[2] = unwrap_near(s[2], psi0);
                        [(s[2] - psi0) / dt, (s[3] - u0) / dt]
                    }
                    None => [0.0, 0.0],
                };
                seen.insert(v.id.clone(), (s[2], s[3]));
                let inputs = known.unwrap_or(inputs);
                obs_of[i].push((
                    v.id.clone(),
                    Obstacle {
                        state: s,
                        inputs,
                        length: v.length,
                        width: v.width,
                        weight: 1.0,
                    },
                ));
            }
        }
        cost_total += tic.elapsed().as_secs_f64();
        let mut cost_step = tic.elapsed().as_secs_f64();
        // Context subscriptions search lanes: a vehicle placed off the road (a breaker out of
        // SUMO's control that left the road) is not in any context. The breakers the bridge
        // drives itself are therefore added from their SUMO state when they are within range.
        for (b, br) in f.breakers.iter().zip(&breakers) {
            if !(b.leaves_sumo() && br.triggered_at.is_some() && !br.gone) {
                continue;
            }
            let missing: Vec<usize> = (0..egos.len())
                .filter(|&i| egos[i].outcome.is_none() && !obs_of[i].iter().any(|(id, _)| *id == b.id))
                .collect();
            if missing.is_empty() {
                continue;
            }
            // the bridge's own state of the car (what it placed in SUMO)
            let Some(mut st) = br.state else {
                continue;
            };
            let l = lengths.get(b.id.as_str()).copied().unwrap_or(4.5);
            let inputs = match prev.get(&b.id) {
                _ if b.known_inputs => b.inputs_at(t - br.triggered_at.unwrap_or(t)),
                Some(&(psi0, u0)) => {
                    st[2] = unwrap_near(st[2], psi0);
                    [(st[2] - psi0) / dt, (st[3] - u0) / dt]
                }
                None => [0.0, 0.0],
            };
            seen.insert(b.id.clone(), (st[2], st[3]));
            for i in missing {
                if (egos[i].z[0] - st[0]).hypot(egos[i].z[1] - st[1]) <= f.context_range {
                    obs_of[i].push((
                        b.id.clone(),
                        Obstacle {
                            state: st,
                            inputs,
                            length: l,
                            width: 1.8,
                            weight: 1.0,
                        },
                    ));
                }
            }
        }

        // 2. the egos' own states (engaged egos: the plant; others: SUMO)
        for e in egos.iter_mut() {
            if e.outcome.is_some() || e.engaged || (k == 0 && e.declared) {
                continue;
            }
            match session.vehicle_state(&e.id)? {
                None => {
                    events.push(Event {
                        t,
                        vehicle: e.id.clone(),
                        what: "ego vanished".into(),
                    });
                    e.outcome = Some(EgoOutcome::Vanished { t });
                }
                Some((p, v, l)) => {
                    let q = to_ecam(&p, l);
                    let psi = unwrap_near(q.psi, e.z[2]);
                    let mut s = model.state_from_unicycle([q.x, q.y, psi, v]);
                    if k > 0 {
                        // keep the yaw rate estimate for the TTC prediction
                        e.u = [(psi - e.z[2]) / dt, (v - e.z[3]) / dt];
                    }
                    std::mem::swap(&mut e.z, &mut s);
                }
            }
        }
        for e in &egos {
            seen.insert(e.id.clone(), (e.z[2], e.z[3]));
        }
        prev = seen;

        // 3. collisions. The outcome is ecam's footprint check (the standalone simulator's):
        // SUMO's own check is along lanes (a negative gap between leader and follower on a lane),
        // which reports contacts that are not there for vehicles placed off their lane centre (a
        // turning loss-of-control car). SUMO's reports are kept beside it (`sumo_reported`).
        if k > 0 {
            for c in session.collisions()? {
                for (i, e) in egos.iter_mut().enumerate() {
                    if e.sumo_reported.is_some() || (c.collider != e.id && c.victim != e.id) {
                        continue;
                    }
                    let other = if c.collider == e.id { &c.victim } else { &c.collider };
                    let obs: Vec<Obstacle> = obs_of[i].iter().filter(|(id, _)| id == other).map(|(_, o)| o.clone()).collect();
                    let overlap = check_collision(&e.z, &obs, &body, &no_road).map(|(_, _, dz)| dz);
                    e.sumo_reported = Some(SumoReported {
                        t,
                        with: other.clone(),
                        kind: c.kind.clone(),
                        footprints_overlap: overlap.is_some(),
                    });
                }
                events.push(Event {
                    t,
                    vehicle: c.collider.clone(),
                    what: format!("SUMO reports a {} collision with {} on {}", c.kind, c.victim, c.lane),
                });
                sumo_collisions.push((t, c));
            }
        }
        for (i, e) in egos.iter_mut().enumerate() {
            if e.outcome.is_some() {
                continue;
            }
            let obs: Vec<Obstacle> = obs_of[i].iter().map(|(_, o)| o.clone()).collect();
            if let Some((hit, _, dz)) = check_collision(&e.z, &obs, &body, &road) {
                e.outcome = Some(EgoOutcome::Collision {
                    t,
                    with: match hit {
                        Hit::Obstacle { index } => obs_of[i][index].0.clone(),
                        Hit::Road { index } => format!("road boundary {index}"),
                        Hit::Ego { index } => format!("ego {index}"),
                    },
                    driver_zone: dz,
                    ego_speed: e.z[3],
                });
            }
        }
        if egos.iter().all(|e| e.outcome.is_some()) {
            break;
        }

        // 5. threats: TTC per ego (against everything around it, other egos included)
        let horizon = f.ttc;
        let mut ttcs: Vec<Option<f64>> = vec![None; egos.len()];
        for (i, e) in egos.iter().enumerate() {
            if e.outcome.is_some() || e.control != Control::Ecam {
                continue;
            }
            let me = Obstacle {
                state: [e.z[0], e.z[1], e.z[2], e.z[3]],
                inputs: e.u,
                length: body.length,
                width: body.width,
                weight: 1.0,
            };
            let obs: Vec<Obstacle> = obs_of[i].iter().map(|(_, o)| o.clone()).collect();
            ttcs[i] = time_to_collision(&me, &obs, horizon, dt).map(|(t, _)| t);
        }
        let threat: Vec<bool> = ttcs.iter().map(|t| t.is_some_and(|t| t <= f.ttc)).collect();
        let any_threat = threat.iter().any(|&b| b);
        for (i, e) in egos.iter_mut().enumerate() {
            if e.outcome.is_some() || e.control != Control::Ecam {
                continue;
            }
            let th = if coop.is_some() { any_threat } else { threat[i] };
            if th {
                e.last_threat = t;
                if !e.engaged {
                    e.engaged = true;
                    e.engaged_at.get_or_insert(t);
                    if let Some(c) = e.ctrl.as_mut() {
                        c.reset();
                    }
                    events.push(Event {
                        t,
                        vehicle: e.id.clone(),
                        what: format!("ecam engaged (TTC {:.2} s)", ttcs[i].unwrap_or(0.0)),
                    });
                }
            } else if e.engaged && t - e.last_threat >= f.release - 1e-9 {
                // Back to SUMO's driving, on the ego's own route. While placed with keepRoute=2,
                // SUMO may have mapped the ego onto another edge and replaced its route by that
                // edge; the release therefore waits until the ego is on an edge of its original
                // route, restores the rest of that route, and snaps it there (keepRoute=1).
                let edge: String = match session.call_with("vehicle.getRoadID", (e.id.as_str(),), |r| r.extract()) {
                    Ok(x) => x,
                    Err(err) if err.is_vanished() => continue,
                    Err(err) => return Err(err.into()),
                };
                let Some(pos) = e.route.iter().position(|x| *x == edge) else {
                    if !e.release_deferred {
                        e.release_deferred = true;
                        events.push(Event {
                            t,
                            vehicle: e.id.clone(),
                            what: format!("release deferred: the ego is on '{edge}', not on its route"),
                        });
                    }
                    continue;
                };
                let lat: f64 = match session.call_with("vehicle.getLateralLanePosition", (e.id.as_str(),), |r| r.extract()) {
                    Ok(x) => x,
                    Err(err) if err.is_vanished() => continue,
                    Err(err) => return Err(err.into()),
                };
                if lat.abs() > RELEASE_LATERAL {
                    if !e.release_deferred {
                        e.release_deferred = true;
                        events.push(Event {
                            t,
                            vehicle: e.id.clone(),
                            what: format!("release deferred: the ego is {lat:.2} m off its lane centre"),
                        });
                    }
                    continue;
                }
                e.engaged = false;
                e.release_deferred = false;
                let rest: Vec<String> = e.route[pos..].to_vec();
                let r = session
                    .call("vehicle.setRoute", (e.id.as_str(), rest))
                    .and_then(|_| place(&session, &e.id, &e.z, e.length, 1))
                    .and_then(|_| session.call("vehicle.setSpeed", (e.id.as_str(), -1.0)));
                match r {
                    Err(err) if !err.is_vanished() => return Err(err.into()),
                    _ => {}
                }
                events.push(Event {
                    t,
                    vehicle: e.id.clone(),
                    what: "ecam released: back to SUMO's driving".into(),
                });
            }
        }

        // 6. control of the engaged egos, plant over one step with collision checks at the sub-steps
        let live: Vec<usize> = (0..egos.len()).filter(|&i| egos[i].outcome.is_none()).collect();
        let engaged: Vec<usize> = live.iter().copied().filter(|&i| egos[i].engaged).collect();
        // the egos the cooperative MPC controls in this step (all of the group, engaged together)
        let mut coop_ran: Vec<usize> = vec![];
        if let Some(cc) = coop.as_mut() {
            let idx: Vec<usize> = coop_idx.iter().copied().filter(|&i| egos[i].outcome.is_none()).collect();
            if idx.len() == coop_idx.len() && idx.iter().all(|&i| egos[i].engaged) {
                let mut obs: Vec<Obstacle> = vec![];
                let mut ids: Vec<&str> = vec![];
                for &i in &idx {
                    for (id, o) in &obs_of[i] {
                        if !ego_ids.iter().any(|e| e == id) && !ids.contains(&id.as_str()) {
                            ids.push(id);
                            obs.push(o.clone());
                        }
                    }
                }
                let zs: Vec<Vec<f64>> = idx.iter().map(|&i| egos[i].z.clone()).collect();
                let out = cc.step(&zs, &obs)?;
                for (n, &i) in idx.iter().enumerate() {
                    egos[i].u = out.u[n];
                    egos[i].solve_time_max = egos[i].solve_time_max.max(out.solve_time);
                }
                coop_ran = idx;
            } else if idx.len() != coop_idx.len() {
                // an ego of the cooperative group ended (collision/vanished): the rest go on alone
                for &i in &idx {
                    if egos[i].ctrl.is_none() {
                        egos[i].ctrl = Some(case.controller()?);
                    }
                }
                coop = None;
            }
        }
        for &i in &engaged {
            if coop_ran.contains(&i) {
                continue;
            }
            // an engaged ego outside a cooperative step (its group is not engaged as a whole,
            // e.g. one member's release was deferred): its own MPC, the others as obstacles
            if egos[i].ctrl.is_none() {
                egos[i].ctrl = Some(case.controller()?);
            }
            let e = &mut egos[i];
            if let Some(c) = e.ctrl.as_mut() {
                let obs: Vec<Obstacle> = obs_of[i].iter().map(|(_, o)| o.clone()).collect();
                let out = c.step(&e.z, &obs)?;
                e.u = out.u;
                e.solve_time_max = e.solve_time_max.max(out.solve_time);
            }
        }
        for &i in &live {
            let e = &mut egos[i];
            let sample = EgoSample {
                t,
                state: [e.z[0], e.z[1], e.z[2], e.z[3]],
                engaged: e.engaged,
                u: e.engaged.then_some(e.u),
                ttc: ttcs[i],
                context: obs_of[i].len(),
            };
            e.samples.push(sample);
        }
        if !engaged.is_empty() {
            let h = dt / substeps as f64;
            let mut obs: Vec<Vec<Obstacle>> = engaged
                .iter()
                .map(|&i| {
                    obs_of[i]
                        .iter()
                        .filter(|(id, _)| !(coop_ran.contains(&i) && ego_ids.iter().any(|e| e == id)))
                        .map(|(_, o)| o.clone())
                        .collect()
                })
                .collect();
            for s in 0..substeps {
                let ts = t + (s + 1) as f64 * h;
                for &i in &engaged {
                    if egos[i].outcome.is_none() {
                        let u = egos[i].u;
                        model.rk4(&mut egos[i].z, &u, h, 1);
                    }
                }
                for (n, &i) in engaged.iter().enumerate() {
                    for o in obs[n].iter_mut() {
                        o.advance(h, 1);
                    }
                    if egos[i].outcome.is_some() {
                        continue;
                    }
                    if let Some((hit, _, dz)) = check_collision(&egos[i].z, &obs[n], &body, &road) {
                        let ids: Vec<&String> = obs_of[i]
                            .iter()
                            .filter(|(id, _)| !(coop_ran.contains(&i) && ego_ids.iter().any(|e| e == id)))
                            .map(|(id, _)| id)
                            .collect();
                        egos[i].outcome = Some(EgoOutcome::Collision {
                            t: ts,
                            with: match hit {
                                Hit::Obstacle { index } => ids[index].clone(),
                                Hit::Road { index } => format!("road boundary {index}"),
                                Hit::Ego { index } => format!("ego {index}"),
                            },
                            driver_zone: dz,
                            ego_speed: egos[i].z[3],
                        });
                    }
                }
                // ego-ego contact inside the cooperative group
                if !coop_ran.is_empty() {
                    for a in 0..engaged.len() {
                        for b in a + 1..engaged.len() {
                            let (ia, ib) = (engaged[a], engaged[b]);
                            let ca = body.obb(Pose::new(egos[ia].z[0], egos[ia].z[1], egos[ia].z[2])).corners();
                            let cb = body.obb(Pose::new(egos[ib].z[0], egos[ib].z[1], egos[ib].z[2])).corners();
                            if overlaps(&ca, &cb) {
                                for (x, y) in [(ia, ib), (ib, ia)] {
                                    if egos[x].outcome.is_none() {
                                        let other = Obstacle {
                                            state: [egos[y].z[0], egos[y].z[1], egos[y].z[2], egos[y].z[3]],
                                            inputs: [0.0, 0.0],
                                            length: body.length,
                                            width: body.width,
                                            weight: 1.0,
                                        };
                                        let dz = check_collision(&egos[x].z, &[other], &body, &no_road).is_some_and(|(_, _, d)| d);
                                        egos[x].outcome = Some(EgoOutcome::Collision {
                                            t: ts,
                                            with: egos[y].id.clone(),
                                            driver_zone: dz,
                                            ego_speed: egos[x].z[3],
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
            // the ego write: place every engaged ego at its plant state
            let tic = Instant::now();
            for &i in &engaged {
                match place(&session, &egos[i].id, &egos[i].z, egos[i].length, 2) {
                    Ok(()) => {}
                    Err(e) if e.is_vanished() => {
                        egos[i].outcome.get_or_insert(EgoOutcome::Vanished { t });
                    }
                    Err(e) => return Err(e.into()),
                }
            }
            cost_total += tic.elapsed().as_secs_f64();
            cost_step += tic.elapsed().as_secs_f64();
        }
        cost_max = cost_max.max(cost_step);

        // 7. breakers out of SUMO's control: unicycle under their inputs, re-placed every step
        for (j, b) in f.breakers.iter().enumerate() {
            let br = &mut breakers[j];
            if br.gone {
                continue;
            }
            let (Some(t0), Some(s)) = (br.triggered_at, br.state.as_mut()) else {
                continue;
            };
            let mut o = Obstacle {
                state: *s,
                inputs: b.inputs_at(t - t0),
                length: 4.5,
                width: 1.8,
                weight: 1.0,
            };
            o.advance(dt, substeps);
            *s = o.state;
            let l = length_of(&session, &b.id);
            match l.and_then(|l| place(&session, &b.id, s, l, 2)) {
                Ok(()) => {}
                Err(e) if e.is_vanished() => {
                    br.gone = true;
                    events.push(Event {
                        t,
                        vehicle: b.id.clone(),
                        what: "breaker vanished".into(),
                    });
                }
                Err(e) => return Err(e.into()),
            }
        }

        session.step()?;
    }
    let t_end = steps_done as f64 * dt;
    session.close()?;

    let standalone = if opt.standalone {
        Some(run_standalone(loaded, opt.cooperative)?)
    } else {
        None
    };
    Ok(Report {
        scenario: loaded.path.display().to_string(),
        name: f.name.clone(),
        dt,
        steps: steps_done,
        cooperative: opt.cooperative,
        egos: egos
            .into_iter()
            .map(|e| EgoReport {
                id: e.id,
                control: e.control,
                outcome: e.outcome.unwrap_or(EgoOutcome::Success { t_end }),
                sumo_reported: e.sumo_reported,
                engaged_at: e.engaged_at,
                samples: e.samples,
                solve_time_max: e.solve_time_max,
            })
            .collect(),
        events,
        sumo_collisions,
        bridge_cost: CostStats {
            steps: steps_done,
            mean_us: cost_total / steps_done.max(1) as f64 * 1e6,
            max_us: cost_max * 1e6,
            mean_context_vehicles: ctx_total as f64 / steps_done.max(1) as f64,
        },
        standalone,
    })
}

fn traj(samples: impl Iterator<Item = (f64, Vec<f64>)>) -> Vec<[f64; 5]> {
    samples.map(|(t, z)| [t, z[0], z[1], z[2], z[3]]).collect()
}

/// The standalone simulator on the experiment's case file (single ego, or cooperative).
pub fn run_standalone(loaded: &Loaded, cooperative: bool) -> Result<Standalone, ecam_core::sim::SimError> {
    let case = &loaded.case;
    if cooperative && !case.file.cooperative.is_empty() {
        let r = case.run_cooperative()?;
        let n = r.outcomes.len();
        Ok(Standalone {
            outcomes: r.outcomes.iter().map(|o| o.summary()).collect(),
            success: r.outcomes.iter().map(|o| o.is_success()).collect(),
            trajectories: (0..n)
                .map(|e| {
                    let mut v = traj(r.samples.iter().map(|s| (s.t, s.egos[e].clone())));
                    let z = &r.final_egos[e];
                    v.push([v.last().map(|l| l[0] + r.dt).unwrap_or(0.0), z[0], z[1], z[2], z[3]]);
                    v
                })
                .collect(),
        })
    } else {
        let r = case.run()?;
        let mut v = traj(r.samples.iter().map(|s| (s.t, s.ego.clone())));
        let t_last = match &r.outcome {
            Outcome::Collision { t, .. } | Outcome::Stopped { t } => *t,
            Outcome::Success { t_end, .. } => *t_end,
        };
        let z = &r.final_ego;
        v.push([t_last, z[0], z[1], z[2], z[3]]);
        Ok(Standalone {
            outcomes: vec![r.outcome.summary()],
            success: vec![r.outcome.is_success()],
            trajectories: vec![v],
        })
    }
}
