//! One SUMO simulation, in process: libsumo (or TraCI with `sumo-gui` for `--gui`) through an
//! embedded CPython (pyo3). Every call is made on the thread that created the session; the type is
//! neither `Send` nor `Sync` (it holds Python objects), so the compiler keeps it that way.
//!
//! Errors: every exception raised by libsumo becomes [`SumoError::Call`] naming the call and its
//! arguments; "Vehicle 'x' is not known" becomes [`SumoError::Vanished`], so callers can treat a
//! vehicle that arrived, teleported or was removed as an event, not a crash.

use crate::coords::{self, SumoPose};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// libsumo / TraCI variable ids (traci/constants.py).
pub mod var {
    pub const CMD_GET_VEHICLE_VARIABLE: i32 = 0xa4;
    pub const VAR_SPEED: i32 = 0x40;
    pub const VAR_POSITION: i32 = 0x42;
    pub const VAR_ANGLE: i32 = 0x43;
    pub const VAR_LENGTH: i32 = 0x44;
    pub const VAR_WIDTH: i32 = 0x4d;
}

/// What went wrong, with the call and its arguments.
#[derive(Debug, thiserror::Error)]
pub enum SumoError {
    #[error("SUMO configuration {path}: {reason}")]
    Config { path: PathBuf, reason: String },
    #[error("Python environment: {0}")]
    Python(String),
    #[error("{call}({args}) failed: {message}")]
    Call { call: String, args: String, message: String },
    #[error("vehicle '{id}' vanished (arrived, teleported or removed) before {call}")]
    Vanished { id: String, call: String },
    #[error("the SUMO session is closed ({call})")]
    Closed { call: String },
}

impl SumoError {
    pub fn is_vanished(&self) -> bool {
        matches!(self, SumoError::Vanished { .. })
    }
}

/// How to start SUMO.
#[derive(Clone, Debug)]
pub struct SessionConfig {
    /// The .sumocfg (net + routes).
    pub sumocfg: PathBuf,
    /// Simulation step (s); the caller passes it in `args` too when it differs from the sumocfg's.
    pub step_length: f64,
    /// Run `sumo-gui` through TraCI instead of libsumo (needs a display).
    pub gui: bool,
    /// SUMO options after `-c FILE` (see [`crate::options::CommandLine`]).
    pub args: Vec<String>,
}

impl SessionConfig {
    /// SUMO on `sumocfg` with `--step-length` and no other option.
    pub fn new(sumocfg: impl Into<PathBuf>, step_length: f64) -> Self {
        SessionConfig {
            sumocfg: sumocfg.into(),
            step_length,
            gui: false,
            args: vec!["--step-length".into(), format!("{step_length}")],
        }
    }

    /// The SUMO command line (program name first).
    pub fn command_line(&self, sumo_home: &str) -> Vec<String> {
        let prog = if self.gui {
            format!("{sumo_home}/bin/sumo-gui")
        } else {
            "sumo".to_string()
        };
        let mut a = vec![prog, "-c".into(), self.sumocfg.display().to_string()];
        a.extend(self.args.iter().cloned());
        if self.gui {
            a.extend(["--start", "true", "--quit-on-end", "true"].map(String::from));
        }
        a
    }
}

/// A surrounding vehicle as read from a context subscription (SUMO conventions).
#[derive(Clone, Debug, PartialEq)]
pub struct RawVehicle {
    pub id: String,
    pub pose: SumoPose,
    pub speed: f64,
    pub length: f64,
    pub width: f64,
}

/// A collision SUMO reported during the last step.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SumoCollision {
    pub collider: String,
    pub victim: String,
    pub kind: String,
    pub lane: String,
    pub collider_speed: f64,
    pub victim_speed: f64,
}

/// Where the venv's site-packages is: `$ECAM_VENV`, else the first `.venv` found walking up from
/// the current directory, else `<repo>/.venv` of this source tree.
pub fn venv_dir() -> PathBuf {
    if let Some(v) = std::env::var_os("ECAM_VENV") {
        return PathBuf::from(v);
    }
    if let Ok(mut d) = std::env::current_dir() {
        loop {
            let c = d.join(".venv");
            if c.join("pyvenv.cfg").exists() {
                return c;
            }
            if !d.pop() {
                break;
            }
        }
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(".venv")
}

/// Python value formatting for error messages.
fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into())
}

fn args_text(args: &Bound<'_, PyTuple>) -> String {
    let mut s = String::new();
    for (i, a) in args.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{}", repr(&a));
    }
    s
}

/// Make `import libsumo` work: add the venv's site-packages with `site.addsitedir` (never
/// PYTHONHOME) and set SUMO_HOME from the `sumo` package when unset.
fn prepare_python(py: Python<'_>) -> Result<String, SumoError> {
    let venv = venv_dir();
    let sys = py.import("sys").map_err(|e| SumoError::Python(e.to_string()))?;
    let vi = sys.getattr("version_info").map_err(|e| SumoError::Python(e.to_string()))?;
    let (maj, min): (u32, u32) = (
        vi.get_item(0).and_then(|x| x.extract()).unwrap_or(3),
        vi.get_item(1).and_then(|x| x.extract()).unwrap_or(11),
    );
    let sp = venv.join("lib").join(format!("python{maj}.{min}")).join("site-packages");
    if !sp.is_dir() {
        return Err(SumoError::Python(format!(
            "no site-packages at {} (embedded Python is {maj}.{min}); create the venv with tools/setup-python.sh or set ECAM_VENV",
            sp.display()
        )));
    }
    let site = py.import("site").map_err(|e| SumoError::Python(e.to_string()))?;
    site.call_method1("addsitedir", (sp.display().to_string(),))
        .map_err(|e| SumoError::Python(format!("site.addsitedir({}): {e}", sp.display())))?;
    let sumo = py
        .import("sumo")
        .map_err(|e| SumoError::Python(format!("import sumo (eclipse-sumo) from {}: {e}", sp.display())))?;
    let home: String = sumo
        .getattr("SUMO_HOME")
        .and_then(|h| h.extract())
        .map_err(|e| SumoError::Python(format!("sumo.SUMO_HOME: {e}")))?;
    let os = py.import("os").map_err(|e| SumoError::Python(e.to_string()))?;
    let environ = os.getattr("environ").map_err(|e| SumoError::Python(e.to_string()))?;
    if !environ.contains("SUMO_HOME").unwrap_or(false) {
        environ
            .set_item("SUMO_HOME", &home)
            .map_err(|e| SumoError::Python(format!("os.environ['SUMO_HOME']: {e}")))?;
    }
    Ok(home)
}

/// The SUMO installation the embedded Python sees (`sumo.SUMO_HOME`).
pub fn sumo_home() -> Result<String, SumoError> {
    Python::attach(prepare_python)
}

/// One running simulation.
#[derive(Debug)]
pub struct Session {
    module: Py<PyModule>,
    /// cached bound functions of the hot path
    f_step: Py<PyAny>,
    f_move: Py<PyAny>,
    f_ctx: Py<PyAny>,
    open: bool,
    step_length: f64,
    /// length and width per vehicle id (constant; read once)
    dims: std::cell::RefCell<std::collections::HashMap<String, (f64, f64)>>,
    /// the module used: "libsumo" or "traci"
    backend: &'static str,
    /// libsumo is not thread-safe: keep the session on the thread that started it (!Send, !Sync)
    _one_thread: std::marker::PhantomData<*const ()>,
}

impl Session {
    /// Start SUMO with `cfg`.
    pub fn start(cfg: &SessionConfig) -> Result<Session, SumoError> {
        if !cfg.sumocfg.is_file() {
            return Err(SumoError::Config {
                path: cfg.sumocfg.clone(),
                reason: "no such file".into(),
            });
        }
        if !(cfg.step_length > 0.0 && cfg.step_length.is_finite()) {
            return Err(SumoError::Config {
                path: cfg.sumocfg.clone(),
                reason: format!("step length {} must be positive", cfg.step_length),
            });
        }
        if cfg.gui && std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
            return Err(SumoError::Config {
                path: cfg.sumocfg.clone(),
                reason: "--gui needs a display (DISPLAY or WAYLAND_DISPLAY is not set)".into(),
            });
        }
        Python::attach(|py| {
            let home = prepare_python(py)?;
            let backend = if cfg.gui { "traci" } else { "libsumo" };
            let m = py
                .import(backend)
                .map_err(|e| SumoError::Python(format!("import {backend}: {e}")))?;
            let cmd = cfg.command_line(&home);
            let list = PyList::new(py, &cmd).map_err(|e| SumoError::Python(e.to_string()))?;
            m.call_method1("start", (list,)).map_err(|e| SumoError::Call {
                call: format!("{backend}.start"),
                args: cmd.join(" "),
                message: e.value(py).to_string(),
            })?;
            let get = |path: &str| -> Result<Py<PyAny>, SumoError> {
                let mut o: Bound<'_, PyAny> = m.clone().into_any();
                for p in path.split('.') {
                    o = o.getattr(p).map_err(|e| SumoError::Python(format!("{backend}.{path}: {e}")))?;
                }
                Ok(o.unbind())
            };
            Ok(Session {
                f_step: get("simulationStep")?,
                f_move: get("vehicle.moveToXY")?,
                f_ctx: get("vehicle.getContextSubscriptionResults")?,
                module: m.unbind(),
                open: true,
                step_length: cfg.step_length,
                dims: Default::default(),
                backend,
                _one_thread: std::marker::PhantomData,
            })
        })
    }

    pub fn step_length(&self) -> f64 {
        self.step_length
    }

    pub fn is_open(&self) -> bool {
        self.open
    }

    fn error(&self, py: Python<'_>, call: &str, args: &Bound<'_, PyTuple>, e: PyErr) -> SumoError {
        let message = e.value(py).to_string();
        // libsumo's "Vehicle 'ID' is not known." for the vehicle the call names (not, say, a
        // vehicle type or a route that is not known: those are errors of the experiment)
        if let Ok(a0) = args.get_item(0).and_then(|a| a.extract::<String>()) {
            if message.contains(&format!("Vehicle '{a0}' is not known")) {
                return SumoError::Vanished {
                    id: a0,
                    call: call.to_string(),
                };
            }
        }
        SumoError::Call {
            call: format!("{}.{call}", self.backend),
            args: args_text(args),
            message,
        }
    }

    /// Call `<backend>.<path>(*args)` and convert the result with `f`.
    pub fn call_with<A, R>(&self, path: &str, args: A, f: impl for<'py> FnOnce(&Bound<'py, PyAny>) -> PyResult<R>) -> Result<R, SumoError>
    where
        A: for<'py> IntoPyObject<'py, Target = PyTuple, Output = Bound<'py, PyTuple>>,
    {
        if !self.open {
            return Err(SumoError::Closed { call: path.to_string() });
        }
        Python::attach(|py| {
            let args = args
                .into_pyobject(py)
                .map_err(|e| SumoError::Python(format!("{path}: arguments: {}", e.into())))?;
            let mut o: Bound<'_, PyAny> = self.module.bind(py).clone().into_any();
            for p in path.split('.') {
                o = o
                    .getattr(p)
                    .map_err(|e| SumoError::Python(format!("{}.{path}: {e}", self.backend)))?;
            }
            let r = o.call1(args.clone()).map_err(|e| self.error(py, path, &args, e))?;
            f(&r).map_err(|e| SumoError::Call {
                call: format!("{}.{path}", self.backend),
                args: args_text(&args),
                message: format!("unexpected result {}: {e}", repr(&r)),
            })
        })
    }

    /// Call and ignore the result.
    pub fn call<A>(&self, path: &str, args: A) -> Result<(), SumoError>
    where
        A: for<'py> IntoPyObject<'py, Target = PyTuple, Output = Bound<'py, PyTuple>>,
    {
        self.call_with(path, args, |_| Ok(()))
    }

    /// Advance one step.
    pub fn step(&mut self) -> Result<(), SumoError> {
        if !self.open {
            return Err(SumoError::Closed {
                call: "simulationStep".into(),
            });
        }
        Python::attach(|py| {
            self.f_step.bind(py).call0().map_err(|e| SumoError::Call {
                call: format!("{}.simulationStep", self.backend),
                args: String::new(),
                message: e.value(py).to_string(),
            })?;
            Ok(())
        })
    }

    /// SUMO's current time (s).
    pub fn time(&self) -> Result<f64, SumoError> {
        self.call_with("simulation.getTime", (), |r| r.extract())
    }

    /// Ids of the vehicles in the network.
    pub fn vehicle_ids(&self) -> Result<Vec<String>, SumoError> {
        self.call_with("vehicle.getIDList", (), |r| r.extract())
    }

    /// Ids of the vehicles SUMO has loaded: in the network and waiting for their departure.
    pub fn loaded_ids(&self) -> Result<Vec<String>, SumoError> {
        self.call_with("vehicle.getLoadedIDList", (), |r| r.extract())
    }

    /// Whether vehicle `id` is in the network now.
    pub fn has_vehicle(&self, id: &str) -> Result<bool, SumoError> {
        Ok(self.vehicle_ids()?.iter().any(|v| v == id))
    }

    /// Add a vehicle of type `vtype` on `route` (SUMO's depart attributes as strings, e.g.
    /// "now", "max", "100").
    pub fn add_vehicle(
        &self,
        id: &str,
        route: &str,
        vtype: &str,
        depart_pos: &str,
        depart_speed: &str,
        depart_lane: &str,
    ) -> Result<(), SumoError> {
        self.call("vehicle.add", (id, route, vtype, "now", depart_lane, depart_pos, depart_speed))
    }

    /// Length and width of a vehicle (m).
    pub fn vehicle_dims(&self, id: &str) -> Result<(f64, f64), SumoError> {
        let l = self.call_with("vehicle.getLength", (id,), |r| r.extract())?;
        let w = self.call_with("vehicle.getWidth", (id,), |r| r.extract())?;
        Ok((l, w))
    }

    /// The edges of a vehicle's route.
    pub fn route_of(&self, id: &str) -> Result<Vec<String>, SumoError> {
        self.call_with("vehicle.getRoute", (id,), |r| r.extract())
    }

    /// The index in its route of the edge a vehicle is on (-1 before it departs).
    pub fn route_index(&self, id: &str) -> Result<i32, SumoError> {
        self.call_with("vehicle.getRouteIndex", (id,), |r| r.extract())
    }

    /// SUMO's fastest way from edge `from` to edge `to` (both included); empty when there is none.
    pub fn find_route(&self, from: &str, to: &str) -> Result<Vec<String>, SumoError> {
        self.call_with("simulation.findRoute", (from, to), |r| r.getattr("edges")?.extract())
    }

    /// The edge (or junction-internal lane) a vehicle is on.
    pub fn road_of(&self, id: &str) -> Result<String, SumoError> {
        self.call_with("vehicle.getRoadID", (id,), |r| r.extract())
    }

    /// The lane a vehicle is on.
    pub fn lane_of(&self, id: &str) -> Result<String, SumoError> {
        self.call_with("vehicle.getLaneID", (id,), |r| r.extract())
    }

    /// The edges of a route of the route files.
    pub fn route_edges(&self, route: &str) -> Result<Vec<String>, SumoError> {
        self.call_with("route.getEdges", (route,), |r| r.extract())
    }

    /// The vehicle types SUMO knows (its own defaults and the route files').
    pub fn vtype_ids(&self) -> Result<Vec<String>, SumoError> {
        self.call_with("vehicletype.getIDList", (), |r| r.extract())
    }

    /// Length and width of a vType (m).
    pub fn vtype_dims(&self, vtype: &str) -> Result<(f64, f64), SumoError> {
        let l = self.call_with("vehicletype.getLength", (vtype,), |r| r.extract())?;
        let w = self.call_with("vehicletype.getWidth", (vtype,), |r| r.extract())?;
        Ok((l, w))
    }

    /// Vehicles that arrived at the end of their route in the last step.
    pub fn arrived(&self) -> Result<Vec<String>, SumoError> {
        self.call_with("simulation.getArrivedIDList", (), |r| r.extract())
    }

    /// Vehicles that started a teleport in the last step.
    pub fn teleports(&self) -> Result<Vec<String>, SumoError> {
        self.call_with("simulation.getStartingTeleportIDList", (), |r| r.extract())
    }

    /// The next traffic light on a vehicle's route: (signal id, link index, distance, state).
    pub fn next_signal(&self, id: &str) -> Result<Option<(String, i32, f64, String)>, SumoError> {
        let v: Vec<(String, i32, f64, String)> = self.call_with("vehicle.getNextTLS", (id,), |r| r.extract())?;
        Ok(v.into_iter().next())
    }

    /// The phases of a signal's current program (their states, e.g. "GGgrrr").
    pub fn signal_phases(&self, tls: &str) -> Result<Vec<String>, SumoError> {
        let program: String = self.call_with("trafficlight.getProgram", (tls,), |r| r.extract())?;
        self.call_with("trafficlight.getAllProgramLogics", (tls,), |logics| {
            for l in logics.try_iter()? {
                let l = l?;
                let id: String = l.getattr("programID")?.extract()?;
                if id == program {
                    let mut out = vec![];
                    for ph in l.getattr("phases")?.try_iter()? {
                        out.push(ph?.getattr("state")?.extract()?);
                    }
                    return Ok(out);
                }
            }
            Ok(vec![])
        })
    }

    /// `vehicle.moveToXY(id, "", -1, x, y, angle, keepRoute)` with SUMO's front-bumper pose.
    pub fn move_to_xy(&self, id: &str, p: &SumoPose, keep_route: i32) -> Result<(), SumoError> {
        if !self.open {
            return Err(SumoError::Closed {
                call: "vehicle.moveToXY".into(),
            });
        }
        Python::attach(|py| {
            let args = (id, "", -1, p.x, p.y, p.angle_deg, keep_route)
                .into_pyobject(py)
                .map_err(|e| SumoError::Python(e.to_string()))?;
            self.f_move
                .bind(py)
                .call1(args.clone())
                .map_err(|e| self.error(py, "vehicle.moveToXY", &args, e))?;
            Ok(())
        })
    }

    /// Front-bumper pose, speed and length of one vehicle; `None` if it is not in the network.
    pub fn vehicle_state(&self, id: &str) -> Result<Option<(SumoPose, f64, f64)>, SumoError> {
        let r = (|| {
            let (x, y): (f64, f64) = self.call_with("vehicle.getPosition", (id,), |r| r.extract())?;
            let a: f64 = self.call_with("vehicle.getAngle", (id,), |r| r.extract())?;
            let s: f64 = self.call_with("vehicle.getSpeed", (id,), |r| r.extract())?;
            let l: f64 = self.call_with("vehicle.getLength", (id,), |r| r.extract())?;
            Ok::<_, SumoError>((SumoPose { x, y, angle_deg: a }, s, l))
        })();
        match r {
            Ok((p, s, _)) if coords::is_invalid(p.x) || coords::is_invalid(s) => Ok(None),
            Ok(v) => Ok(Some(v)),
            Err(e) if e.is_vanished() => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Subscribe to the vehicles within `range` m of `ego`: position, angle and speed every step;
    /// length and width are constant per vehicle and read once, on first sight, by getters.
    pub fn subscribe_context(&self, ego: &str, range: f64) -> Result<(), SumoError> {
        let vars = vec![var::VAR_POSITION, var::VAR_ANGLE, var::VAR_SPEED];
        self.call("vehicle.subscribeContext", (ego, var::CMD_GET_VEHICLE_VARIABLE, range, vars))
    }

    /// The context of `ego` after the last step, into `out` (cleared first; `ego` itself is left
    /// out). An ego without results (it vanished) gives an empty context.
    pub fn context_into(&self, ego: &str, out: &mut Vec<RawVehicle>) -> Result<(), SumoError> {
        out.clear();
        if !self.open {
            return Err(SumoError::Closed {
                call: "vehicle.getContextSubscriptionResults".into(),
            });
        }
        Python::attach(|py| {
            let args = (ego,).into_pyobject(py).map_err(|e| SumoError::Python(e.to_string()))?;
            let r = self
                .f_ctx
                .bind(py)
                .call1(args.clone())
                .map_err(|e| self.error(py, "vehicle.getContextSubscriptionResults", &args, e))?;
            let bad = |what: &str| SumoError::Call {
                call: format!("{}.vehicle.getContextSubscriptionResults", self.backend),
                args: format!("'{ego}'"),
                message: format!("unexpected result: {what}"),
            };
            let Ok(d) = r.cast::<PyDict>() else {
                return if r.is_none() { Ok(()) } else { Err(bad("not a dict")) };
            };
            for (k, v) in d.iter() {
                let id: String = k.extract().map_err(|_| bad("vehicle id"))?;
                if id == ego {
                    continue;
                }
                let vd = v.cast::<PyDict>().map_err(|_| bad("variables"))?;
                let get = |key: i32| -> Result<Bound<'_, PyAny>, SumoError> {
                    vd.get_item(key)
                        .map_err(|_| bad("variable"))?
                        .ok_or_else(|| bad(&format!("variable {key:#x} missing for '{id}'")))
                };
                let (x, y): (f64, f64) = get(var::VAR_POSITION)?.extract().map_err(|_| bad("position"))?;
                let angle_deg: f64 = get(var::VAR_ANGLE)?.extract().map_err(|_| bad("angle"))?;
                let speed: f64 = get(var::VAR_SPEED)?.extract().map_err(|_| bad("speed"))?;
                if coords::is_invalid(x) || coords::is_invalid(speed) {
                    continue;
                }
                let cached = self.dims.borrow().get(&id).copied();
                let (length, width) = match cached {
                    Some(d) => d,
                    None => {
                        let m = self.module.bind(py).getattr("vehicle").map_err(|_| bad("vehicle module"))?;
                        let (Ok(l), Ok(w)) = (
                            m.call_method1("getLength", (id.as_str(),)),
                            m.call_method1("getWidth", (id.as_str(),)),
                        ) else {
                            continue;
                        };
                        let d: (f64, f64) = (l.extract().map_err(|_| bad("length"))?, w.extract().map_err(|_| bad("width"))?);
                        self.dims.borrow_mut().insert(id.clone(), d);
                        d
                    }
                };
                out.push(RawVehicle {
                    id,
                    pose: SumoPose { x, y, angle_deg },
                    speed,
                    length,
                    width,
                });
            }
            Ok(())
        })
    }

    /// Collisions SUMO detected in the last step.
    pub fn collisions(&self) -> Result<Vec<SumoCollision>, SumoError> {
        self.call_with("simulation.getCollisions", (), |r| {
            let mut v = Vec::new();
            for c in r.try_iter()? {
                let c = c?;
                v.push(SumoCollision {
                    collider: c.getattr("collider")?.extract()?,
                    victim: c.getattr("victim")?.extract()?,
                    kind: c.getattr("type")?.extract()?,
                    lane: c.getattr("lane")?.extract()?,
                    collider_speed: c.getattr("colliderSpeed")?.extract()?,
                    victim_speed: c.getattr("victimSpeed")?.extract()?,
                });
            }
            Ok(v)
        })
    }

    /// Close SUMO (idempotent).
    pub fn close(&mut self) -> Result<(), SumoError> {
        if !self.open {
            return Ok(());
        }
        self.open = false;
        Python::attach(|py| {
            self.module.bind(py).call_method0("close").map_err(|e| SumoError::Call {
                call: format!("{}.close", self.backend),
                args: String::new(),
                message: e.value(py).to_string(),
            })?;
            Ok(())
        })
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            eprintln!("ecam-sumo: closing SUMO: {e}");
        }
    }
}
