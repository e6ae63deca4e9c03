//! One experiment in SUMO: background traffic by SUMO, rule breakers injected as declared, egos
//! driven by SUMO until the TTC rule engages ecam's MPC, which then places them every step with
//! `moveToXY(keepRoute=2)` from the state of ecam's plant model; once the threat is over the
//! bridge steers them back to a lane centre and hands them back to SUMO.
//!
//! [`Experiment`] holds the run; its phases are methods: [`Experiment::setup`] (SUMO, road,
//! bodies), [`Experiment::warm_up`], [`Experiment::insert`], then per step the breakers'
//! triggers, the observation of the world (`world.rs`), [`Experiment::engage`] (TTC, release
//! decisions), [`Experiment::control_step`] (MPC or tracking, plant, placement) with the
//! hand-back (`release.rs`), the breakers' motion, SUMO's step; and [`Experiment::outcome`].

mod phases;
mod release;
pub mod report;
mod road;
mod world;

pub use road::ROAD_WINDOW;

pub use report::*;

use crate::control::Controllers;
use crate::coords::{to_ecam, to_sumo, EcamPose};
use crate::handback::Target;
use crate::options::{CommandLine, OptionsError, Origin};
use crate::scenario::{Control, Loaded, RouteSpec};
use crate::session::{RawVehicle, Session, SessionConfig, SumoError};
use crate::temp::Owned;
use ecam_core::model::AnyModel;
use ecam_core::mpc::MpcError;
use ecam_core::scene::sumo_net::{Net, NetError, RoadWindow};
use ecam_core::scene::{EgoBody, Obstacle, Road, RoadError};
use ecam_core::sim::Outcome;
use std::collections::HashMap;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Sumo(#[from] SumoError),
    #[error("MPC: {0}")]
    Mpc(#[from] MpcError),
    #[error("standalone simulator: {0}")]
    Sim(#[from] ecam_core::sim::SimError),
    #[error(transparent)]
    Sumocfg(#[from] OptionsError),
    #[error("network: {0}")]
    Net(#[from] NetError),
    #[error("road derived from the network: {0}")]
    Road(#[from] RoadError),
    #[error("--egos {n}: {path} declares {declared} [[ego]] (need 1..={declared})")]
    Egos { n: usize, path: String, declared: usize },
    #[error("{what} '{id}' was not inserted by SUMO ({route}, depart_pos {pos:?}): the place is taken or invalid")]
    NotInserted {
        what: &'static str,
        id: String,
        route: String,
        pos: String,
    },
    #[error("{what} '{id}': the id is already used by a vehicle of the route files; rename it in {path}")]
    IdTaken { what: &'static str, id: String, path: String },
    #[error("{path}: vtype = \"{vtype}\" (the egos' vehicle type) is none of SUMO's: {known}")]
    VType { vtype: String, path: String, known: String },
    #[error("{path}: sumo_options sets --step-length {value}: SUMO steps once per MPC step, so the step length is the case's T = {dt} s (leave it to the bridge)")]
    StepLength { value: String, dt: f64, path: String },
    #[error("ego '{id}': its state ({x}, {y}) in {path} is off its {route}: SUMO put it on edge '{edge}' (and would drive it on that edge alone); move the state onto the route or give a route through '{edge}'")]
    OffRoute {
        id: String,
        x: f64,
        y: f64,
        path: String,
        route: String,
        edge: String,
    },
}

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
    /// Set to a signal number (SIGINT, SIGTERM) to end the run cleanly at the next step.
    pub interrupt: Option<ecam_batch::Interrupt>,
}

/// One ego during the run.
#[derive(Debug)]
struct EgoRun {
    id: String,
    control: Control,
    z: Vec<f64>,
    mode: Mode,
    engaged_at: Option<f64>,
    last_threat: f64,
    u: [f64; 2],
    outcome: Option<EgoOutcome>,
    sumo_reported: Option<SumoReported>,
    /// the route's edges: at insertion; from ecam's engagement on, the route still ahead of the
    /// ego when ecam took it (it is handed back to it); after a hand-back, the route SUMO got
    route: Vec<String>,
    /// inserted at a declared state
    declared: bool,
    samples: Vec<EgoSample>,
    solve_time_max: f64,
    length: f64,
    /// the lane it returns to, while returning
    target: Option<Target>,
    /// distances to the vehicles around it at the last step (the threat-over rule)
    distances: HashMap<String, f64>,
    distances_growing: bool,
    releases: Vec<Release>,
    deferred: bool,
}

impl EgoRun {
    /// Whether the bridge places it (ecam's MPC or the tracking controller drives it).
    fn bridge_driven(&self) -> bool {
        self.outcome.is_none() && self.mode != Mode::Sumo
    }
}

#[derive(Debug)]
struct BreakerRun {
    triggered_at: Option<f64>,
    state: Option<[f64; 4]>,
    gone: bool,
    length: f64,
    width: f64,
}

/// A running experiment.
#[derive(Debug)]
pub struct Experiment<'a> {
    loaded: &'a Loaded,
    opt: &'a RunOptions,
    session: Session,
    sumo_command: Vec<String>,
    notes: Vec<String>,
    model: AnyModel,
    body: EgoBody,
    road: Road,
    /// where the road was derived from the network (empty when the file gives the road)
    window: RoadWindow,
    net: Net,
    dt: f64,
    substeps: usize,
    egos: Vec<EgoRun>,
    ego_ids: Vec<String>,
    breakers: Vec<BreakerRun>,
    controllers: Option<Controllers>,
    /// heading and speed of every vehicle seen at the last step (input estimates)
    prev: HashMap<String, (f64, f64)>,
    raw: Vec<RawVehicle>,
    /// per ego: the vehicles around it, by id
    obs_of: Vec<Vec<(String, Obstacle)>>,
    events: Vec<Event>,
    collisions: Vec<CollisionRecord>,
    /// reasons why the declared emergency did not happen as declared
    void: Vec<String>,
    /// ... and those that happened at a time: they void the success of an ego that ecam had
    /// not engaged by then (the emergency never reached it)
    void_at: Vec<(f64, String)>,
    cost_total: f64,
    cost_max: f64,
    ctx_total: usize,
    steps_done: usize,
    t0_sumo: f64,
    /// SUMO's error log (teleport reasons) and how far it has been read
    error_log: PathBuf,
    log_read: usize,
    /// the error log the bridge named itself (the sumocfg names none): removed with the experiment
    own_log: Option<Owned>,
    /// driver-zone check of a contact SUMO reported: the obstacle only, no road
    no_road: Road,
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

/// Run the experiment. Errors before SUMO runs are errors; an error during the run ends it, and
/// the report says so (`ended`), with everything run until then.
pub fn run(loaded: &Loaded, opt: &RunOptions) -> Result<Report, RunError> {
    let mut x = Experiment::setup(loaded, opt)?;
    let ended = match x.warm_up().and_then(|_| x.insert()).and_then(|_| x.steps()) {
        Ok(why) => why,
        Err(e) => format!("error: {e}"),
    };
    x.outcome(ended)
}

impl<'a> Experiment<'a> {
    /// Start SUMO with the experiment's command line and set up the road and the bodies.
    pub fn setup(loaded: &'a Loaded, opt: &'a RunOptions) -> Result<Self, RunError> {
        let f = &loaded.file;
        let case = &loaded.case;
        let settings = case.mpc_settings();
        let dt = settings.dt;
        let n_egos = opt.egos.unwrap_or(f.egos.len());
        if n_egos == 0 || n_egos > f.egos.len() {
            return Err(RunError::Egos {
                n: n_egos,
                path: loaded.path.display().to_string(),
                declared: f.egos.len(),
            });
        }
        let cfg_options = crate::options::read_sumocfg(&loaded.sumocfg)?;
        let cfg_dir = loaded.sumocfg.parent().unwrap_or(std::path::Path::new(".")).to_path_buf();
        let mut cl = CommandLine::new(cfg_options);
        let (exp, def) = (Origin::Experiment, Origin::Default);
        let step_set = cl.from_cfg("step-length").and_then(|v| v.parse::<f64>().ok());
        if step_set.is_none_or(|s| (s - dt).abs() > 1e-12) {
            cl.set("step-length", &format!("{dt}"), exp, "the case's MPC period");
        }
        if let Some(seed) = opt.seed.or(f.seed) {
            cl.set("seed", &seed.to_string(), exp, "the experiment's seed");
        }
        if let Some(b) = opt.background.or(f.background) {
            cl.set("scale", &format!("{b}"), exp, "the experiment's background");
        }
        // physical overlaps only, reported and not teleported, junctions checked (docs/sumo.md)
        for (k, v) in [
            ("collision.action", "warn"),
            ("collision.check-junctions", "true"),
            ("collision.mingap-factor", "0"),
            ("no-step-log", "true"),
        ] {
            cl.set(k, v, def, "bridge default");
        }
        if let Some(p) = &opt.fcd {
            cl.set("fcd-output", &p.display().to_string(), exp, "--fcd");
        }
        if let Some(p) = &opt.collision_output {
            cl.set("collision-output", &p.display().to_string(), exp, "--collision-output");
        }
        cl.extra(&loaded.sumo_options);
        // SUMO steps once per MPC step: another step length would run the plant at its pace
        if let Some(v) = cl
            .value("step-length")
            .filter(|v| v.parse::<f64>().map_or(true, |s| (s - dt).abs() > 1e-12))
        {
            return Err(RunError::StepLength {
                value: v.to_string(),
                dt,
                path: loaded.path.display().to_string(),
            });
        }
        // SUMO's warnings carry the teleport reasons: read them from its error log
        let (error_log, own_log) = match cl.value("error-log").or(cl.value("log")) {
            Some(p) => (cfg_dir.join(p), None),
            None => {
                let log = Owned::in_temp_dir("ecam-sumo", Some("log"));
                cl.set("error-log", &log.path().display().to_string(), def, "teleport reasons");
                (log.path().to_path_buf(), Some(log))
            }
        };
        let mut notes = cl.notes.clone();
        if let Some(action) = cl.value("collision.action").filter(|a| *a != "warn" && *a != "none") {
            notes.push(format!(
                "warning: collision.action {action} (the sumocfg's or sumo_options'): SUMO takes a colliding vehicle out, so an ego's collision is reported as vanished; `warn` keeps it"
            ));
        }
        let net_file = cl
            .value("net-file")
            .or(cl.value("n"))
            .ok_or_else(|| SumoError::Config {
                path: loaded.sumocfg.clone(),
                reason: "names no net-file".into(),
            })?
            .to_string();
        let scfg = SessionConfig {
            sumocfg: loaded.sumocfg.clone(),
            step_length: dt,
            gui: opt.gui,
            args: cl.args(),
        };
        let session = Session::start(&scfg)?;
        // (after SUMO started: SUMO's own message for a broken sumocfg comes first)
        let net = Net::from_file(&cfg_dir.join(net_file.split(',').next().unwrap_or_default()))?;
        let sumo_command = scfg.command_line("$SUMO_HOME");
        // ecam's body: the case's, or the egos' vType
        let vtype = f.vtype_of(&f.egos[0].vtype);
        let (vl, vw) = session.vtype_dims(&vtype).map_err(|e| match e {
            SumoError::Call { message, .. } if message.contains("is not known") => RunError::VType {
                vtype: vtype.clone(),
                path: loaded.path.display().to_string(),
                known: session.vtype_ids().map(|v| v.join(", ")).unwrap_or_default(),
            },
            other => other.into(),
        })?;
        let mut body = case.body();
        if !loaded.has_case {
            body.length = vl;
            body.width = vw;
        } else if (body.length - vl).abs() > 0.1 || (body.width - vw).abs() > 0.1 {
            notes.push(format!(
                "warning: vType '{vtype}' is {vl} × {vw} m, ecam's body (the case's) {} × {} m",
                body.length, body.width
            ));
        }
        let no_road = Road::new("none", vec![])?;
        Ok(Experiment {
            loaded,
            opt,
            session,
            sumo_command,
            notes,
            model: case.model(),
            body,
            road: case.road.clone(),
            window: RoadWindow::default(),
            net,
            dt,
            substeps: case.file.sim.substeps.max(1),
            egos: vec![],
            ego_ids: vec![],
            breakers: vec![],
            controllers: None,
            prev: HashMap::new(),
            raw: vec![],
            obs_of: vec![],
            events: vec![],
            collisions: vec![],
            void: vec![],
            void_at: vec![],
            cost_total: 0.0,
            cost_max: 0.0,
            ctx_total: 0,
            steps_done: 0,
            t0_sumo: 0.0,
            error_log,
            log_read: 0,
            own_log,
            no_road,
        })
    }

    fn event(&mut self, t: f64, vehicle: &str, what: String) {
        self.events.push(Event {
            t,
            sumo_t: self.t0_sumo + t,
            vehicle: vehicle.to_string(),
            what,
        });
    }

    /// SUMO time of `t`: before insertion the clock is read.
    fn route_id(&self, id: &str, spec: &RouteSpec) -> Result<String, SumoError> {
        match spec {
            RouteSpec::Named(r) => Ok(r.clone()),
            RouteSpec::Edges(e) => {
                let rid = format!("{id}_route");
                self.session.call("route.add", (rid.as_str(), e.clone()))?;
                Ok(rid)
            }
        }
    }

    /// Warm-up: SUMO runs alone for the file's (or the command line's) warm-up; background
    /// vehicles near the declared states are then removed.
    pub fn warm_up(&mut self) -> Result<(), RunError> {
        let f = &self.loaded.file;
        let warmup = self.opt.warmup.unwrap_or(f.warmup);
        let warm = (warmup / self.dt).round() as usize;
        for _ in 0..warm {
            if self.interrupted().is_some() {
                return Ok(());
            }
            self.session.step()?;
        }
        if warm > 0 {
            let places: Vec<[f64; 4]> = f
                .egos
                .iter()
                .filter_map(|e| e.state)
                .chain(f.breakers.iter().filter_map(|b| b.state))
                .collect();
            let mut removed = 0;
            for id in self.session.vehicle_ids()? {
                let Some((p, _, l)) = self.session.vehicle_state(&id)? else {
                    continue;
                };
                let q = to_ecam(&p, l);
                if places.iter().any(|s| (s[0] - q.x).hypot(s[1] - q.y) < CLEAR_RADIUS) {
                    self.session.call("vehicle.remove", (id.as_str(),))?;
                    removed += 1;
                }
            }
            let n = self.session.vehicle_ids()?.len();
            self.t0_sumo = self.session.time()? + 2.0 * self.dt;
            self.event(
                0.0,
                "",
                format!("after {warmup} s of warm-up: {n} background vehicles, {removed} removed within {CLEAR_RADIUS} m of the declared states"),
            );
        }
        Ok(())
    }
}

impl Experiment<'_> {
    /// Run the steps until `t_max` (or `--steps`, a signal, or every ego done); why it ended.
    fn steps(&mut self) -> Result<String, RunError> {
        if let Some(sig) = self.interrupted() {
            return Ok(format!("signal {sig} (in the warm-up)"));
        }
        let f = &self.loaded.file;
        let n_steps = self.opt.steps.unwrap_or((f.t_max / self.dt).round() as usize);
        for k in 0..n_steps {
            if let Some(sig) = self.interrupted() {
                return Ok(format!("signal {sig}"));
            }
            self.steps_done = k + 1;
            if self.step(k)? {
                return Ok("all egos done".into());
            }
        }
        Ok(if self.opt.steps.is_some() { "steps".into() } else { "t_max".into() })
    }

    /// The signal that asked the run to end, if any.
    fn interrupted(&self) -> Option<&'static str> {
        self.opt.interrupt.as_ref().and_then(ecam_batch::Interrupt::signal)
    }

    fn new_controllers(&mut self) -> Result<(), RunError> {
        let case = &self.loaded.case;
        let ecam: Vec<usize> = (0..self.egos.len()).filter(|&i| self.egos[i].control == Control::Ecam).collect();
        let coop =
            (self.opt.cooperative && !ecam.is_empty()).then(|| (ecam.clone(), ecam.iter().map(|&i| self.egos[i].id.clone()).collect()));
        self.controllers = Some(Controllers::new(
            self.model.clone(),
            case.mpc_settings(),
            self.body.clone(),
            self.road.clone(),
            self.egos.len(),
            coop,
        )?);
        Ok(())
    }

    /// The report.
    pub fn outcome(mut self, ended: String) -> Result<Report, RunError> {
        let t_end = self.steps_done as f64 * self.dt;
        let never: Vec<(String, bool)> = self
            .loaded
            .file
            .breakers
            .iter()
            .zip(&self.breakers)
            .filter(|(_, b)| b.triggered_at.is_none())
            .map(|(d, b)| (d.id.clone(), b.gone && d.remove_at.is_some()))
            .collect();
        for (id, removed) in never {
            if removed {
                self.event(t_end, &id, "trigger never fired (removed before it, as declared)".into());
            } else {
                self.event(t_end, &id, "trigger never fired".into());
                self.void.push(format!("the trigger of {id} never fired"));
            }
        }
        if let Err(e) = self.session.close() {
            self.notes.push(format!("closing SUMO: {e}"));
        }
        drop(self.own_log.take());
        let standalone = if self.opt.standalone {
            Some(run_standalone(self.loaded, self.opt.cooperative)?)
        } else {
            None
        };
        let steps = self.steps_done.max(1) as f64;
        let (void, void_at) = (self.void, self.void_at);
        // why an ego's success does not count: the emergency did not happen as declared, or a
        // breaker's collision or teleport took place before ecam was engaged for it
        let void_of = |engaged: Option<f64>| -> String {
            let mut r = void.clone();
            r.extend(
                void_at
                    .iter()
                    .filter(|(t, _)| engaged.is_none_or(|e| *t < e))
                    .map(|(_, w)| w.clone()),
            );
            r.join("; ")
        };
        Ok(Report {
            scenario: self.loaded.path.display().to_string(),
            name: self.loaded.file.name.clone(),
            dt: self.dt,
            steps: self.steps_done,
            sumo_time_offset: self.t0_sumo,
            ended,
            cooperative: self.opt.cooperative,
            notes: self.notes,
            sumo_command: self.sumo_command,
            egos: self
                .egos
                .into_iter()
                .map(|e| EgoReport {
                    outcome: match (e.outcome, void_of(e.engaged_at)) {
                        (Some(o), _) => o,
                        (None, reason) if !reason.is_empty() => EgoOutcome::Inconclusive { t_end, reason },
                        (None, _) => EgoOutcome::Success { t_end },
                    },
                    id: e.id,
                    control: e.control,
                    sumo_reported: e.sumo_reported,
                    engaged_at: e.engaged_at,
                    releases: e.releases,
                    samples: e.samples,
                    solve_time_max: e.solve_time_max,
                })
                .collect(),
            events: self.events,
            sumo_collisions: self.collisions,
            bridge_cost: CostStats {
                steps: self.steps_done,
                mean_us: self.cost_total / steps * 1e6,
                max_us: self.cost_max * 1e6,
                mean_context_vehicles: self.ctx_total as f64 / steps,
            },
            standalone,
        })
    }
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
