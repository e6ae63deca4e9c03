//! `ecam bench peers`: ecam's MPC against the same optimal control problem written in
//! CasADi and solved by IPOPT (`tools/peers/casadi_mpc.py`, driven as a subprocess of
//! `<repo>/.venv/bin/python` exchanging one JSON object per line).
//!
//! Three parts:
//! 1. per-state: states drawn along ecam's closed-loop trajectories of campaign cases (the
//!    scenarios on straight roads, both models); at each, ecam's step (from the controller's
//!    memory as it ran) and IPOPT (warm started from the plan ecam's SQP starts from,
//!    [`Controller::initial_plan`]) solve the same problem; both plans are scored by ecam's
//!    merit ([`Controller::evaluate_plan`]).
//! 2. closed loop: the same cases driven by ecam's MPC and by the IPOPT MPC.
//! 3. scaling: solve time against the horizon N and the number of obstacles.
//!
//! IPOPT's time is the wall time of the solver call measured inside Python (the graph is
//! built once per problem structure and not counted); ecam's is [`StepOutput::solve_time`].

use crate::plot;
use ecam_core::geometry::Line;
use ecam_core::model::{AnyModel, ModelKind, VehicleModel, NU};
use ecam_core::mpc::{Controller, MpcError, QpBackend, SolveStatus, StepOutput};
use ecam_core::scenario::{self, Case};
use ecam_core::scene::{Boundary, EgoBody, Obstacle, Prediction, Road, Side};
use ecam_core::sim::{Decision, Outcome, Policy, PolicyError, SolverReport};
use plotters::prelude::*;
use serde::Serialize;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// Benchmarks.
#[derive(clap::Subcommand, Debug)]
pub enum BenchCmd {
    /// ecam against the same MPC problem in CasADi/IPOPT (tools/peers/casadi_mpc.py): per-state
    /// solve times and costs, closed-loop success, and (with --scaling) time vs N and obstacles.
    Peers(PeersArgs),
}

#[derive(clap::Args, Debug)]
pub struct PeersArgs {
    /// States per model drawn along the closed-loop trajectories of campaign cases.
    #[arg(long, default_value_t = 40)]
    pub cases: usize,
    /// Campaign cases per model run closed-loop with both controllers (0 = skip).
    #[arg(long, default_value_t = 4)]
    pub closed_loop: usize,
    /// Also measure solve time vs horizon N (10, 20, 40, 80, and 160 for ecam alone) and vs
    /// obstacles (1, 2, 4, 8), for ecam with both QP backends and for IPOPT.
    #[arg(long)]
    pub scaling: bool,
    /// Plot of the scaling study (.svg).
    #[arg(long, value_name = "OUT.svg", default_value = "docs/peers-scaling.svg")]
    pub plot: PathBuf,
    /// Write every measurement as JSON.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    /// The networks folder (scenario files).
    #[arg(long, default_value = "networks")]
    pub networks: PathBuf,
    /// Python interpreter with casadi (default: .venv/bin/python of the working directory).
    #[arg(long, default_value = ".venv/bin/python")]
    pub python: PathBuf,
    /// The CasADi peer script.
    #[arg(long, default_value = "tools/peers/casadi_mpc.py")]
    pub script: PathBuf,
    /// JIT-compile CasADi's functions with the system C compiler (slow to build).
    #[arg(long)]
    pub jit: bool,
    /// Repetitions of each ecam solve (the median time is kept; IPOPT solves once).
    #[arg(long, default_value_t = 3)]
    pub reps: usize,
    /// IPOPT's wall-time limit per solve (s; its `max_wall_time`) in the per-state and
    /// closed-loop parts; IPOPT also stops after 200 iterations.
    #[arg(long, default_value_t = 10.0)]
    pub ipopt_time_limit: f64,
    /// The same limit in the scaling study (large problems need longer to converge).
    #[arg(long, default_value_t = 120.0)]
    pub scaling_time_limit: f64,
    /// Only ecam's side of the scaling study (both QP backends, no Python peer): implies
    /// --scaling, --cases 0 and --closed-loop 0.
    #[arg(long)]
    pub ecam_only: bool,
}

pub fn run(cmd: BenchCmd) -> Result<(), String> {
    match cmd {
        BenchCmd::Peers(a) => run_peers(&a),
    }
}

// ---------------------------------------------------------------------------------------------
// The Python peer
// ---------------------------------------------------------------------------------------------

/// The CasADi/IPOPT peer process.
pub struct Peer {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    pub jit: bool,
    /// IPOPT's max_wall_time (s).
    pub time_limit: f64,
}

impl Peer {
    pub fn spawn(python: &Path, script: &Path) -> Result<Peer, String> {
        if !python.exists() {
            return Err(format!("--python {}: not found (run tools/setup-python.sh)", python.display()));
        }
        if !script.exists() {
            return Err(format!("--script {}: not found", script.display()));
        }
        let mut child = Command::new(python)
            .arg(script)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("{}: cannot start: {e}", python.display()))?;
        let stdin = child.stdin.take().ok_or("peer: no stdin")?;
        let stdout = BufReader::new(child.stdout.take().ok_or("peer: no stdout")?);
        let mut p = Peer {
            child,
            stdin,
            stdout,
            jit: false,
            time_limit: 10.0,
        };
        p.call(&json!({"cmd": "ping"}))?;
        Ok(p)
    }

    pub fn call(&mut self, req: &Value) -> Result<Value, String> {
        let line = serde_json::to_string(req).map_err(|e| e.to_string())?;
        writeln!(self.stdin, "{line}").map_err(|e| format!("peer: write: {e}"))?;
        self.stdin.flush().map_err(|e| format!("peer: write: {e}"))?;
        let mut reply = String::new();
        self.stdout.read_line(&mut reply).map_err(|e| format!("peer: read: {e}"))?;
        if reply.is_empty() {
            return Err("peer: the Python process ended".into());
        }
        let v: Value = serde_json::from_str(&reply).map_err(|e| format!("peer: bad reply {reply:?}: {e}"))?;
        if let Some(e) = v.get("error") {
            return Err(format!("peer: {e}"));
        }
        Ok(v)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The problem description the peer builds its NLP from (see casadi_mpc.py).
pub fn problem_json(ctrl: &Controller, n_obs: usize, jit: bool, time_limit: f64) -> Result<Value, String> {
    let s = ctrl.settings();
    let rho = s.penalty_weight;
    Ok(json!({
        "model": ctrl.model(),
        "horizon": s.horizon,
        "dt": s.dt,
        "rho": rho,
        "rho_road": s.penalty_weight,
        "input_weight": s.input_weight,
        "body": ctrl.scene().body,
        "charges": s.charges,
        "lines": road_lines(ctrl.road())?,
        "n_obs": n_obs,
        "jit": jit,
        "ipopt": {"max_iter": 200, "max_wall_time": time_limit},
    }))
}

/// The road's infinite lines as `[ox, oy, dx, dy, sign]` (sign +1: left of dir is off-road).
pub fn road_lines(road: &Road) -> Result<Vec<[f64; 5]>, String> {
    road.boundaries
        .iter()
        .enumerate()
        .map(|(i, b)| match b {
            Boundary::Line { a, b, offroad } => {
                let l = Line::through(ecam_core::geometry::v2(a[0], a[1]), ecam_core::geometry::v2(b[0], b[1]));
                let sign = if *offroad == Side::Left { 1.0 } else { -1.0 };
                Ok([l.origin.x, l.origin.y, l.dir.x, l.dir.y, sign])
            }
            _ => Err(format!(
                "road {:?} boundary[{i}]: only kind = \"line\" is implemented in the CasADi peer",
                road.name
            )),
        })
        .collect()
}

/// Predicted obstacle corners of stages 0..=N, as ecam predicts them.
pub fn stage_corners(obstacles: &[Obstacle], n: usize, dt: f64) -> Value {
    let mut pred = Prediction::default();
    pred.fill(obstacles, n, dt);
    let stages: Vec<Value> = (0..=n)
        .map(|k| {
            let st: Vec<Value> = pred
                .stage(k)
                .iter()
                .map(|c| json!(c.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()))
                .collect();
            json!(st)
        })
        .collect();
    json!(stages)
}

/// One IPOPT solve.
#[derive(Clone, Debug, Serialize)]
pub struct PeerSolve {
    pub plan: Vec<[f64; NU]>,
    pub objective: f64,
    pub iterations: i64,
    pub status: String,
    pub success: bool,
    pub solve_time: f64,
}

impl Peer {
    pub fn solve(&mut self, ctrl: &Controller, x0: &[f64], obstacles: &[Obstacle], warm: &[[f64; NU]]) -> Result<PeerSolve, String> {
        let s = ctrl.settings();
        let req = json!({
            "cmd": "solve",
            "problem": problem_json(ctrl, obstacles.len(), self.jit, self.time_limit)?,
            "x0": x0,
            "obstacles": stage_corners(obstacles, s.horizon, s.dt),
            "weights": obstacles.iter().map(|o| o.weight).collect::<Vec<_>>(),
            "warm": warm,
        });
        let v = self.call(&req)?;
        if let Some(b) = v.get("build_time").and_then(Value::as_f64) {
            eprintln!("  (CasADi/IPOPT problem built in {b:.1} s, not counted in solve times)");
        }
        let plan: Vec<[f64; NU]> = serde_json::from_value(v["plan"].clone()).map_err(|e| format!("peer: plan: {e}"))?;
        Ok(PeerSolve {
            plan,
            objective: v["objective"].as_f64().unwrap_or(f64::NAN),
            iterations: v["iterations"].as_i64().unwrap_or(-1),
            status: v["status"].as_str().unwrap_or("?").to_string(),
            success: v["success"].as_bool().unwrap_or(false),
            solve_time: v["solve_time"].as_f64().unwrap_or(f64::NAN),
        })
    }

    /// Stage energy and penalties of the CasADi expressions at `poses` (for the energy test).
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn stage_values(
        &mut self,
        ctrl: &Controller,
        poses: &[[f64; 3]],
        corners: &[[[f64; 2]; 4]],
        weights: &[f64],
    ) -> Result<Value, String> {
        let req = json!({
            "cmd": "stage",
            "problem": problem_json(ctrl, corners.len(), false, 10.0)?,
            "poses": poses,
            "obstacles": corners,
            "weights": weights,
        });
        self.call(&req)
    }
}

// ---------------------------------------------------------------------------------------------
// Per-state comparison
// ---------------------------------------------------------------------------------------------

/// Scenarios on roads of infinite lines (the road structures the CasADi peer implements).
const PEER_SCENARIOS: [u32; 4] = [1, 3, 4, 8];

fn scenario_cases(networks: &Path, id: u32) -> Result<Vec<Case>, String> {
    let (_, file) = crate::campaign::SCENARIOS
        .iter()
        .find(|(i, _)| *i == id)
        .ok_or_else(|| format!("scenario {id}: unknown"))?;
    scenario::load(&networks.join(file)).map_err(|e| e.to_string())
}

/// `⌈k/4⌉` cases from each of the 4 peer scenarios, spread evenly over its grid, for `model`.
fn pick_cases(networks: &Path, model: ModelKind, k: usize) -> Result<Vec<(u32, usize, Case)>, String> {
    let mut out = vec![];
    let per = k.div_ceil(PEER_SCENARIOS.len()).max(1);
    for (si, &id) in PEER_SCENARIOS.iter().enumerate() {
        let cases = scenario_cases(networks, id)?;
        for j in 0..per {
            // stride through the grid, offset per scenario so that different grid corners appear
            let idx = ((2 * j + 1) * cases.len() / (2 * per) + si) % cases.len();
            out.push((id, idx, cases[idx].clone().with_model(model)));
        }
    }
    Ok(out)
}

/// A policy wrapper recording the controller before some steps.
struct Recorder {
    ctrl: Controller,
    every: usize,
    step: usize,
    snaps: Vec<(f64, Controller, Vec<f64>, Vec<Obstacle>)>,
}

impl Policy for Recorder {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        if self.step % self.every == 0 {
            let t = self.step as f64 * self.ctrl.settings().dt;
            self.snaps.push((t, self.ctrl.clone(), egos[0].clone(), obstacles.to_vec()));
        }
        self.step += 1;
        self.ctrl.decide(egos, obstacles)
    }
}

#[derive(Clone, Debug, Serialize)]
struct StateRecord {
    model: String,
    scenario: u32,
    case: usize,
    t: f64,
    ecam_time: f64,
    ecam_status: SolveStatus,
    ecam_iterations: usize,
    ecam_cost: f64,
    ipopt_time: f64,
    ipopt_status: String,
    ipopt_iterations: i64,
    ipopt_objective: f64,
    /// IPOPT's plan scored by ecam's merit.
    ipopt_cost: f64,
    warm_cost: f64,
    /// (ecam − IPOPT)/|IPOPT| of the merit.
    rel_gap: f64,
    /// Diagnosis: ecam's step from the same memory with 200 SQP iterations allowed instead
    /// of `max_iter` (is a gap the iteration budget or another local minimum?).
    ecam_long_cost: f64,
    ecam_long_iterations: usize,
    ratio: f64,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() as f64 - 1.0) * q).ceil() as usize;
    v[i.min(v.len() - 1)]
}

/// Time ecam's step `reps` times from the same controller state; the median time and the
/// first solve's output.
fn ecam_solve(snap: &Controller, x0: &[f64], obs: &[Obstacle], reps: usize) -> Result<(StepOutput, Controller, f64), String> {
    let mut times = vec![];
    let mut first = None;
    for _ in 0..reps.max(1) {
        let mut c = snap.clone();
        let out = c.step(x0, obs).map_err(|e| e.to_string())?;
        times.push(out.solve_time);
        if first.is_none() {
            first = Some((out, c));
        }
    }
    let (out, c) = first.expect("at least one rep");
    Ok((out, c, median(&mut times)))
}

fn per_state(a: &PeersArgs, peer: &mut Peer, model: ModelKind, records: &mut Vec<StateRecord>) -> Result<(), String> {
    // enough cases that ~`a.cases` states come out at a stride of 2 steps (0.1 s)
    let n_cases = (a.cases / 5).max(PEER_SCENARIOS.len());
    let cases = pick_cases(&a.networks, model, n_cases)?;
    let mut states = vec![];
    for (id, idx, case) in &cases {
        let mut rec = Recorder {
            ctrl: case.controller().map_err(|e| e.to_string())?,
            every: 2,
            step: 0,
            snaps: vec![],
        };
        case.run_policy(&mut rec).map_err(|e| e.to_string())?;
        for s in rec.snaps {
            states.push((*id, *idx, s));
        }
    }
    // thin to the requested count, evenly
    let take = a.cases.min(states.len());
    let chosen: Vec<usize> = (0..take).map(|i| i * states.len() / take.max(1)).collect();
    for (done, &i) in chosen.iter().enumerate() {
        let (id, idx, (t, snap, x0, obs)) = &states[i];
        let warm = snap.initial_plan(x0, obs).map_err(|e| e.to_string())?;
        let (out, after, ecam_time) = ecam_solve(snap, x0, obs, a.reps)?;
        let mut judge = snap.clone();
        let ecam_cost = judge.evaluate_plan(x0, obs, after.plan()).map_err(|e| e.to_string())?.merit;
        let warm_cost = judge.evaluate_plan(x0, obs, &warm).map_err(|e| e.to_string())?.merit;
        let ip = peer.solve(snap, x0, obs, &warm)?;
        let ipopt_cost = if ip.plan.iter().all(|u| u[0].is_finite() && u[1].is_finite()) {
            judge.evaluate_plan(x0, obs, &ip.plan).map_err(|e| e.to_string())?.merit
        } else {
            f64::INFINITY
        };
        let rel_gap = (ecam_cost - ipopt_cost) / ipopt_cost.abs().max(1e-12);
        let (ecam_long_cost, ecam_long_iterations) = {
            let mut st = snap.settings().clone();
            st.max_iter = 200;
            let mut c =
                Controller::new(snap.model().clone(), st, snap.scene().body.clone(), snap.road().clone()).map_err(|e| e.to_string())?;
            c.restore_memory(&snap.memory()).map_err(|e| e.to_string())?;
            let o = c.step(x0, obs).map_err(|e| e.to_string())?;
            (
                judge.evaluate_plan(x0, obs, c.plan()).map_err(|e| e.to_string())?.merit,
                o.iterations,
            )
        };
        let r = StateRecord {
            model: model.to_string(),
            scenario: *id,
            case: *idx,
            t: *t,
            ecam_time,
            ecam_status: out.status,
            ecam_iterations: out.iterations,
            ecam_cost,
            ipopt_time: ip.solve_time,
            ipopt_status: ip.status.clone(),
            ipopt_iterations: ip.iterations,
            ipopt_objective: ip.objective,
            ipopt_cost,
            warm_cost,
            rel_gap,
            ecam_long_cost,
            ecam_long_iterations,
            ratio: ip.solve_time / ecam_time,
        };
        eprintln!(
            "  {model} {}/{take}: scenario {id} case {idx}: ecam {:.2} ms cost {:.6e} | IPOPT {:.1} ms ({} it, {}) cost {:.6e} | gap {:+.2e}",
            done + 1,
            ecam_time * 1e3,
            ecam_cost,
            ip.solve_time * 1e3,
            ip.iterations,
            ip.status,
            ipopt_cost,
            rel_gap
        );
        records.push(r);
    }
    Ok(())
}

#[derive(Clone, Debug, Serialize)]
struct ModelSummary {
    model: String,
    states: usize,
    ecam_median_ms: f64,
    ecam_p99_ms: f64,
    ipopt_median_ms: f64,
    ipopt_p99_ms: f64,
    ratio_median: f64,
    ratio_min: f64,
    within_1pct: f64,
    worst_gap: f64,
    ipopt_not_converged: usize,
}

fn summarise(model: &str, recs: &[&StateRecord]) -> ModelSummary {
    let mut et: Vec<f64> = recs.iter().map(|r| r.ecam_time * 1e3).collect();
    let mut it: Vec<f64> = recs.iter().map(|r| r.ipopt_time * 1e3).collect();
    let ratio: Vec<f64> = recs.iter().map(|r| r.ratio).collect();
    let within = recs.iter().filter(|r| r.rel_gap <= 0.01).count();
    let worst = recs.iter().map(|r| r.rel_gap).fold(f64::NEG_INFINITY, f64::max);
    ModelSummary {
        model: model.to_string(),
        states: recs.len(),
        ecam_median_ms: median(&mut et.clone()),
        ecam_p99_ms: quantile(&mut et, 0.99),
        ipopt_median_ms: median(&mut it.clone()),
        ipopt_p99_ms: quantile(&mut it, 0.99),
        ratio_median: median(&mut ratio.clone()),
        ratio_min: ratio.iter().cloned().fold(f64::INFINITY, f64::min),
        within_1pct: 100.0 * within as f64 / recs.len().max(1) as f64,
        worst_gap: worst,
        ipopt_not_converged: recs.iter().filter(|r| r.ipopt_status != "Solve_Succeeded").count(),
    }
}

// ---------------------------------------------------------------------------------------------
// Closed loop: the IPOPT MPC as a policy
// ---------------------------------------------------------------------------------------------

/// The IPOPT MPC: warm started every step exactly as ecam's step starts its SQP (shift of the
/// previous plan, multi-start on the first step and on a newly predicted collision), with an
/// ecam controller used only to build that warm start and to score the plan.
struct IpoptPolicy<'a> {
    peer: &'a mut Peer,
    ctrl: Controller,
    plan: Vec<[f64; NU]>,
    has_plan: bool,
    collision_predicted: bool,
}

impl Policy for IpoptPolicy<'_> {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        let z: &[f64] = &egos[0];
        let mut m = self.ctrl.memory();
        m.plan.clone_from(&self.plan);
        m.has_plan = self.has_plan;
        m.collision_predicted = self.collision_predicted;
        m.hk_valid.fill(false);
        self.ctrl.restore_memory(&m)?;
        let warm = self.ctrl.initial_plan(z, obstacles)?;
        let sol = self.peer.solve(&self.ctrl, z, obstacles, &warm).map_err(|why| MpcError::Memory {
            why: format!("IPOPT peer: {why}"),
        })?;
        let finite = sol.plan.iter().all(|u| u[0].is_finite() && u[1].is_finite());
        self.plan = if finite { sol.plan.clone() } else { warm };
        self.has_plan = true;
        let v = self.ctrl.evaluate_plan(z, obstacles, &self.plan)?;
        self.collision_predicted = v.max_penetration > 0.0;
        Ok(Decision {
            u: vec![self.plan[0]],
            solve_time: sol.solve_time,
            solver: Some(SolverReport {
                energy_next: 0.0,
                status: if sol.success {
                    SolveStatus::Converged
                } else {
                    SolveStatus::IterationLimit
                },
                iterations: sol.iterations.max(0) as usize,
                predicted_collision: self.collision_predicted,
            }),
            modes: vec![],
            contacts: vec![],
        })
    }
}

#[derive(Clone, Debug, Serialize)]
struct LoopRecord {
    model: String,
    scenario: u32,
    case: usize,
    ecam_success: bool,
    ipopt_success: bool,
    ecam_outcome: String,
    ipopt_outcome: String,
    ecam_steps: usize,
    ipopt_steps: usize,
    /// Largest |Δu| between the two runs' inputs over their common steps, per input.
    max_input_diff: [f64; NU],
    first_divergence_t: Option<f64>,
}

fn outcome_str(o: &Outcome) -> String {
    match o {
        Outcome::Success { t_end, .. } => format!("success at {t_end:.2} s"),
        Outcome::Collision { t, with, driver_zone, .. } => {
            format!(
                "collision with {with:?} at {t:.2} s{}",
                if *driver_zone { " (driver zone)" } else { "" }
            )
        }
        Outcome::Stopped { t } => format!("stopped at {t:.2} s"),
    }
}

fn closed_loop(a: &PeersArgs, peer: &mut Peer, model: ModelKind, out: &mut Vec<LoopRecord>) -> Result<(), String> {
    let cases = pick_cases(&a.networks, model, a.closed_loop)?;
    for (id, idx, case) in cases {
        let re = case.run().map_err(|e| e.to_string())?;
        let mut pol = IpoptPolicy {
            peer,
            ctrl: case.controller().map_err(|e| e.to_string())?,
            plan: vec![[0.0; NU]; case.mpc_settings().horizon],
            has_plan: false,
            collision_predicted: false,
        };
        let ri = case.run_policy(&mut pol).map_err(|e| e.to_string())?;
        let mut diff = [0.0f64; NU];
        let mut first = None;
        let (lo, hi) = case.model().input_bounds();
        for (s1, s2) in re.samples.iter().zip(&ri.samples) {
            for j in 0..NU {
                let d = (s1.u[j] - s2.u[j]).abs();
                diff[j] = diff[j].max(d);
                if first.is_none() && d > 0.05 * (hi[j] - lo[j]) {
                    first = Some(s1.t);
                }
            }
        }
        let r = LoopRecord {
            model: model.to_string(),
            scenario: id,
            case: idx,
            ecam_success: re.outcome.is_success(),
            ipopt_success: ri.outcome.is_success(),
            ecam_outcome: outcome_str(&re.outcome),
            ipopt_outcome: outcome_str(&ri.outcome),
            ecam_steps: re.samples.len(),
            ipopt_steps: ri.samples.len(),
            max_input_diff: diff,
            first_divergence_t: first,
        };
        eprintln!(
            "  closed loop {model} scenario {id} case {idx}: ecam {} | IPOPT {} | max |du| {:.3}/{:.3}",
            r.ecam_outcome, r.ipopt_outcome, diff[0], diff[1]
        );
        out.push(r);
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Scaling
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Debug, Serialize)]
struct ScalePoint {
    model: String,
    axis: String,
    horizon: usize,
    obstacles: usize,
    /// ecam with its default QP backend (Riccati)
    ecam_ms: f64,
    ecam_iterations: usize,
    ecam_qp_iterations: usize,
    ecam_cost: f64,
    /// ecam with the dense condensed box-QP (`qp = "boxqp"`)
    dense_ms: f64,
    dense_iterations: usize,
    dense_qp_iterations: usize,
    dense_cost: f64,
    /// IPOPT (None with --ecam-only)
    ipopt_ms: Option<f64>,
    ipopt_iterations: Option<i64>,
    ipopt_cost: Option<f64>,
    ipopt_status: Option<String>,
}

/// A straight 2-lane highway scene (the road of Case II) with `n_obs` obstacles ahead of an
/// ego at 20 m/s, 0.3 m right of its lane centre: obstacles alternate between the lanes, 12 m
/// apart, at 19 m/s, so that even the longest horizon (N = 160, 8 s) ends short of them (the
/// ego closes 8 m of the 9.5 m gap to the first one).
fn scaling_scene(
    networks: &Path,
    model: ModelKind,
    n: usize,
    n_obs: usize,
    qp: QpBackend,
) -> Result<(Controller, Vec<f64>, Vec<Obstacle>), String> {
    let road = Road::from_file(&networks.join("highway-2lane/road.toml")).map_err(|e| e.to_string())?;
    let m = AnyModel::default_of(model);
    let settings = ecam_core::mpc::MpcSettings::builder()
        .horizon(n)
        .qp(qp)
        .build()
        .map_err(|e| e.to_string())?;
    let ctrl = Controller::new(m.clone(), settings, EgoBody::default(), road.clone()).map_err(|e| e.to_string())?;
    let w = road.lane_width;
    let x0 = m.state_from_unicycle([0.0, 0.5 * w - 0.3, 0.0, 20.0]);
    let obs = (0..n_obs)
        .map(|i| Obstacle {
            state: [14.0 + 12.0 * i as f64, if i % 2 == 0 { 0.5 * w } else { 1.5 * w }, 0.0, 19.0],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        })
        .collect();
    Ok((ctrl, x0, obs))
}

/// ecam's solve of a scaling scene from the neutral plan.
struct ScaleSolve {
    /// median time of the repetitions [ms]
    ms: f64,
    sqp_iterations: usize,
    qp_iterations: usize,
    /// the plan's merit
    cost: f64,
    /// the warm start (the neutral plan)
    warm: Vec<[f64; NU]>,
}

fn scaling_ecam(ctrl: &Controller, x0: &[f64], obs: &[Obstacle], reps: usize) -> Result<ScaleSolve, String> {
    let n = ctrl.settings().horizon;
    let warm = vec![ctrl.model().neutral_input(x0); n];
    let mut times = vec![];
    let mut plan = vec![];
    let mut iterations = [0; 2];
    for _ in 0..reps.max(1) {
        let mut c = ctrl.clone();
        let o = c.solve_from(x0, obs, &warm).map_err(|e| e.to_string())?;
        times.push(o.solve_time);
        plan = c.plan().to_vec();
        iterations = [o.iterations, o.qp_iterations];
    }
    let mut judge = ctrl.clone();
    let cost = judge.evaluate_plan(x0, obs, &plan).map_err(|e| e.to_string())?.merit;
    Ok(ScaleSolve {
        ms: median(&mut times) * 1e3,
        sqp_iterations: iterations[0],
        qp_iterations: iterations[1],
        cost,
        warm,
    })
}

fn scaling(a: &PeersArgs, mut peer: Option<&mut Peer>, out: &mut Vec<ScalePoint>) -> Result<(), String> {
    for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
        let mut grid = vec![];
        for n in [10, 20, 40, 80, 160] {
            grid.push(("horizon", n, 2));
        }
        for k in [1, 2, 4, 8] {
            grid.push(("obstacles", 20, k));
        }
        for (axis, n, k) in grid {
            let (ctrl, x0, obs) = scaling_scene(&a.networks, model, n, k, QpBackend::Riccati)?;
            let e = scaling_ecam(&ctrl, &x0, &obs, a.reps)?;
            let (dense, _, _) = scaling_scene(&a.networks, model, n, k, QpBackend::Boxqp)?;
            let dq = scaling_ecam(&dense, &x0, &obs, a.reps)?;
            let warm = e.warm.clone();
            let mut p = ScalePoint {
                model: model.to_string(),
                axis: axis.to_string(),
                horizon: n,
                obstacles: k,
                ecam_ms: e.ms,
                ecam_iterations: e.sqp_iterations,
                ecam_qp_iterations: e.qp_iterations,
                ecam_cost: e.cost,
                dense_ms: dq.ms,
                dense_iterations: dq.sqp_iterations,
                dense_qp_iterations: dq.qp_iterations,
                dense_cost: dq.cost,
                ipopt_ms: None,
                ipopt_iterations: None,
                ipopt_cost: None,
                ipopt_status: None,
            };
            // IPOPT at N = 160 would take minutes per solve here: ecam only
            if let Some(peer) = peer.as_deref_mut().filter(|_| n <= 80) {
                let ip = peer.solve(&ctrl, &x0, &obs, &warm)?;
                let mut judge = ctrl.clone();
                p.ipopt_cost = Some(judge.evaluate_plan(&x0, &obs, &ip.plan).map_err(|e| e.to_string())?.merit);
                p.ipopt_ms = Some(ip.solve_time * 1e3);
                p.ipopt_iterations = Some(ip.iterations);
                p.ipopt_status = Some(ip.status.clone());
            }
            eprintln!(
                "  scaling {model} N={n} obstacles={k}: ecam {:.2} ms ({} it, cost {:.6e}) | dense QP {:.2} ms ({} it, cost {:.6e}) | IPOPT {}",
                p.ecam_ms,
                p.ecam_iterations,
                p.ecam_cost,
                p.dense_ms,
                p.dense_iterations,
                p.dense_cost,
                match (p.ipopt_ms, p.ipopt_cost, &p.ipopt_status) {
                    (Some(t), Some(c), Some(st)) => format!("{t:.1} ms (cost {c:.6e}, {st})"),
                    _ => "not run".into(),
                }
            );
            out.push(p);
        }
    }
    Ok(())
}

fn scaling_plot(path: &Path, pts: &[ScalePoint]) -> Result<(), String> {
    plot::init_font();
    let root = SVGBackend::new(path, (1200, 500)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| e.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let parts = root.split_evenly((1, 2));
    let all = |p: &ScalePoint| {
        [Some(p.ecam_ms), Some(p.dense_ms), p.ipopt_ms]
            .into_iter()
            .flatten()
            .collect::<Vec<f64>>()
    };
    let ymin = pts.iter().flat_map(all).fold(f64::INFINITY, f64::min) * 0.5;
    let ymax = pts.iter().flat_map(all).fold(0.0, f64::max) * 2.0;
    for (panel, (axis, xlabel, xs)) in [
        ("horizon", "horizon N", [10.0, 20.0, 40.0, 160.0]),
        ("obstacles", "obstacles (N = 20)", [1.0, 2.0, 4.0, 8.0]),
    ]
    .into_iter()
    .enumerate()
    {
        let mut c = ChartBuilder::on(&parts[panel])
            .caption(format!("solve time vs {xlabel}"), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((xs[0] * 0.8..xs[3] * 1.25).log_scale(), (ymin..ymax).log_scale())
            .map_err(|x| e(&x))?;
        c.configure_mesh()
            .x_desc(xlabel)
            .y_desc("solve time [ms] (log)")
            .draw()
            .map_err(|x| e(&x))?;
        // (model, solver: 0 ecam, 1 ecam dense QP, 2 IPOPT, colour)
        let series = [
            ("unicycle", 0, BLUE),
            ("unicycle", 1, RGBColor(0, 170, 200)),
            ("unicycle", 2, RGBColor(120, 160, 255)),
            ("bicycle", 0, RED),
            ("bicycle", 1, RGBColor(200, 120, 0)),
            ("bicycle", 2, RGBColor(255, 150, 120)),
        ];
        for (model, solver, col) in series {
            let line: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.axis == axis && p.model == model)
                .filter_map(|p| {
                    let x = if axis == "horizon" { p.horizon as f64 } else { p.obstacles as f64 };
                    let y = match solver {
                        0 => Some(p.ecam_ms),
                        1 => Some(p.dense_ms),
                        _ => p.ipopt_ms,
                    };
                    y.map(|y| (x, y))
                })
                .collect();
            if line.is_empty() {
                continue;
            }
            let name = ["ecam (Riccati QP)", "ecam (dense QP)", "IPOPT"][solver];
            let label = format!("{name} {model}");
            c.draw_series(LineSeries::new(line.clone(), col.stroke_width(if solver == 0 { 3 } else { 2 })).point_size(4))
                .map_err(|x| e(&x))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------

fn run_peers(a: &PeersArgs) -> Result<(), String> {
    let mut records = vec![];
    let mut loops = vec![];
    let mut scale = vec![];
    if a.ecam_only {
        eprintln!("scaling (ecam only):");
        scaling(a, None, &mut scale)?;
        scaling_table(&scale);
        scaling_plot(&a.plot, &scale)?;
        println!("wrote {}", a.plot.display());
        return write_json(a, &records, &[], &loops, &scale);
    }
    let mut peer = Peer::spawn(&a.python, &a.script)?;
    peer.jit = a.jit;
    peer.time_limit = a.ipopt_time_limit;
    for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
        if a.cases > 0 {
            eprintln!("per-state comparison, {model}:");
            per_state(a, &mut peer, model, &mut records)?;
        }
    }
    let mut summaries = vec![];
    for model in ["unicycle", "bicycle"] {
        let recs: Vec<&StateRecord> = records.iter().filter(|r| r.model == model).collect();
        if !recs.is_empty() {
            summaries.push(summarise(model, &recs));
        }
    }
    if !summaries.is_empty() {
        println!("| model | states | ecam median / p99 [ms] | IPOPT median / p99 [ms] | IPOPT/ecam (median of per-state ratios; min) | ecam cost within 1 % of IPOPT or better | worst relative gap | IPOPT not Solve_Succeeded |");
        println!("|---|---|---|---|---|---|---|---|");
        for s in &summaries {
            println!(
                "| {} | {} | {:.3} / {:.3} | {:.1} / {:.1} | {:.0}× ({:.0}×) | {:.1} % | {:+.2e} | {} |",
                s.model,
                s.states,
                s.ecam_median_ms,
                s.ecam_p99_ms,
                s.ipopt_median_ms,
                s.ipopt_p99_ms,
                s.ratio_median,
                s.ratio_min,
                s.within_1pct,
                s.worst_gap,
                s.ipopt_not_converged
            );
        }
    }
    if a.closed_loop > 0 {
        for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
            eprintln!("closed loop, {model}:");
            closed_loop(a, &mut peer, model, &mut loops)?;
        }
        println!();
        println!("| model | cases | ecam MPC success | IPOPT MPC success | disagreements |");
        println!("|---|---|---|---|---|");
        for model in ["unicycle", "bicycle"] {
            let l: Vec<&LoopRecord> = loops.iter().filter(|r| r.model == model).collect();
            let se = l.iter().filter(|r| r.ecam_success).count();
            let si = l.iter().filter(|r| r.ipopt_success).count();
            let dis: Vec<String> = l
                .iter()
                .filter(|r| r.ecam_success != r.ipopt_success)
                .map(|r| format!("scenario {} case {}", r.scenario, r.case))
                .collect();
            println!(
                "| {model} | {} | {se}/{} | {si}/{} | {} |",
                l.len(),
                l.len(),
                l.len(),
                if dis.is_empty() { "none".into() } else { dis.join(", ") }
            );
        }
    }
    if a.scaling {
        eprintln!("scaling:");
        peer.time_limit = a.scaling_time_limit;
        scaling(a, Some(&mut peer), &mut scale)?;
        scaling_table(&scale);
        scaling_plot(&a.plot, &scale)?;
        println!("wrote {}", a.plot.display());
    }
    write_json(a, &records, &summaries, &loops, &scale)
}

fn write_json(
    a: &PeersArgs,
    records: &[StateRecord],
    summaries: &[ModelSummary],
    loops: &[LoopRecord],
    scale: &[ScalePoint],
) -> Result<(), String> {
    if let Some(j) = &a.json {
        let v = json!({"states": records, "summaries": summaries, "closed_loop": loops, "scaling": scale});
        std::fs::write(j, serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?)
            .map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
        println!("wrote {}", j.display());
    }
    Ok(())
}

fn scaling_table(scale: &[ScalePoint]) {
    println!();
    println!("| model | N | obstacles | ecam (Riccati QP) [ms] (SQP it. / QP it.) | per SQP it. [ms] | ecam (dense QP) [ms] (SQP it. / QP it.) | per SQP it. [ms] | IPOPT [ms] (it.) | IPOPT/ecam | ecam cost | dense-QP cost | IPOPT cost (ecam's merit) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_else(|| "–".into());
    let per = |ms: f64, it: usize| ms / it.max(1) as f64;
    for p in scale {
        println!(
            "| {} | {} | {} | {:.2} ({} / {}) | {:.3} | {:.2} ({} / {}) | {:.3} | {} | {} | {:.6e} | {:.6e} | {} |",
            p.model,
            p.horizon,
            p.obstacles,
            p.ecam_ms,
            p.ecam_iterations,
            p.ecam_qp_iterations,
            per(p.ecam_ms, p.ecam_iterations),
            p.dense_ms,
            p.dense_iterations,
            p.dense_qp_iterations,
            per(p.dense_ms, p.dense_iterations),
            match (p.ipopt_ms, p.ipopt_iterations) {
                (Some(t), Some(i)) => format!("{t:.1} ({i})"),
                _ => "–".into(),
            },
            opt(p.ipopt_ms, &|t| format!("{:.0}×", t / p.ecam_ms)),
            p.ecam_cost,
            p.dense_cost,
            opt(p.ipopt_cost, &|c| format!("{c:.6e}")),
        );
    }
    // growth factors (the target: at most linear, i.e. ≤ 8× over 8× the size)
    for model in ["unicycle", "bicycle"] {
        let at = |axis: &str, n: usize, k: usize| {
            scale
                .iter()
                .find(|p| p.model == model && p.axis == axis && p.horizon == n && p.obstacles == k)
        };
        for (what, lo, hi) in [
            ("N 10 → 80", at("horizon", 10, 2), at("horizon", 80, 2)),
            ("N 20 → 160", at("horizon", 20, 2), at("horizon", 160, 2)),
            ("obstacles 1 → 8", at("obstacles", 20, 1), at("obstacles", 20, 8)),
        ] {
            if let (Some(a), Some(b)) = (lo, hi) {
                println!(
                    "{model}: {what} (8×): ecam {:.1}× in all, {:.1}× per SQP iteration, {:.1}× per QP iteration; dense QP {:.1}× in all, {:.1}× per SQP iteration",
                    b.ecam_ms / a.ecam_ms,
                    per(b.ecam_ms, b.ecam_iterations) / per(a.ecam_ms, a.ecam_iterations),
                    per(b.ecam_ms, b.ecam_qp_iterations) / per(a.ecam_ms, a.ecam_qp_iterations),
                    b.dense_ms / a.dense_ms,
                    per(b.dense_ms, b.dense_iterations) / per(a.dense_ms, a.dense_iterations),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CasADi expressions of casadi_mpc.py give ecam's stage energy and penalties (the two
    /// solvers minimise the same function): poses around two obstacles on Case II's road,
    /// including exactly parallel, nearly parallel (|ε| < 2e-3: the interpolation branch),
    /// generic and overlapping (penalty active) configurations, and off-road.
    #[test]
    fn casadi_energies_match_ecam() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut peer = Peer::spawn(&root.join(".venv/bin/python"), &root.join("tools/peers/casadi_mpc.py"))
            .expect("the CasADi peer needs the Python venv (tools/setup-python.sh)");
        let road = Road::from_file(&root.join("networks/highway-2lane/road.toml")).expect("Case II's road");
        for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
            let ctrl = Controller::new(
                AnyModel::default_of(model),
                ecam_core::mpc::MpcSettings::default(),
                EgoBody::default(),
                road.clone(),
            )
            .expect("controller");
            let obs = [
                Obstacle {
                    state: [12.0, 1.8, 0.0, 10.0],
                    inputs: [0.0, 0.0],
                    length: 4.5,
                    width: 1.8,
                    weight: 1.0,
                },
                Obstacle {
                    state: [4.0, 5.4, 0.3, 10.0],
                    inputs: [0.0, 0.0],
                    length: 4.5,
                    width: 1.8,
                    weight: 1.5,
                },
            ];
            let corners: Vec<[[f64; 2]; 4]> = obs.iter().map(|o| o.corners().map(|p| [p.x, p.y])).collect();
            let weights: Vec<f64> = obs.iter().map(|o| o.weight).collect();
            let poses = [
                [0.0, 1.8, 0.0],
                [0.0, 1.8, 4e-4],
                [0.0, 1.9, -1.3e-3],
                [2.0, 3.0, 0.2],
                [5.0, 2.6, 0.05],
                [9.0, 2.2, 0.1],
                [3.0, 5.0, 0.3 + 5e-4],
                [1.0, 0.7, -0.4],
                [-3.0, 6.5, 1.0],
            ];
            let v = peer.stage_values(&ctrl, &poses, &corners, &weights).expect("CasADi stage values");
            let scene = ctrl.scene();
            let oc: Vec<[ecam_core::geometry::V2; 4]> = obs.iter().map(|o| o.corners()).collect();
            let mut any_pen = false;
            for (i, p) in poses.iter().enumerate() {
                let ev = scene.eval(ecam_core::geometry::Pose::new(p[0], p[1], p[2]), &oc, &weights);
                let e_py = v["energy"][i].as_f64().expect("energy is a number");
                let po_py = v["penalty_obs"][i].as_f64().expect("penalty_obs is a number");
                let pr_py = v["penalty_road"][i].as_f64().expect("penalty_road is a number");
                let rel = (e_py - ev.energy).abs() / ev.energy.abs().max(1.0);
                assert!(
                    rel < 1e-10,
                    "{model} pose {p:?}: energy CasADi {e_py} vs ecam {} (rel {rel:.2e})",
                    ev.energy
                );
                let po = ev.penalty - ev.penalty_road;
                assert!(
                    (po_py - po).abs() <= 1e-12 * (1.0 + po),
                    "{model} pose {p:?}: obstacle penalty {po_py} vs {po}"
                );
                assert!(
                    (pr_py - ev.penalty_road).abs() <= 1e-12 * (1.0 + ev.penalty_road),
                    "{model} pose {p:?}: road penalty {pr_py} vs {}",
                    ev.penalty_road
                );
                any_pen |= po > 0.0;
            }
            assert!(any_pen, "the poses include an overlap (penalty active)");
        }
    }
}
