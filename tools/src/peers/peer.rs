//! The CasADi/IPOPT peer: `tools/peers/casadi_mpc.py` as a subprocess exchanging one JSON
//! object per line, and the problem description it builds its NLP from.

use anyhow::{anyhow, bail, Result};
use ecam_core::geometry::Line;
use ecam_core::model::NU;
use ecam_core::mpc::Controller;
use ecam_core::scene::{Boundary, Obstacle, Prediction, Road};
use serde::Serialize;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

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
    pub fn spawn(python: &Path, script: &Path) -> Result<Peer> {
        if !python.exists() {
            return Err(anyhow!("--python {}: not found (run tools/setup-python.sh)", python.display()));
        }
        if !script.exists() {
            return Err(anyhow!("--script {}: not found", script.display()));
        }
        let mut child = Command::new(python)
            .arg(script)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| anyhow!("{}: cannot start: {e}", python.display()))?;
        let stdin = child.stdin.take().ok_or_else(|| anyhow!("peer: no stdin"))?;
        let stdout = BufReader::new(child.stdout.take().ok_or_else(|| anyhow!("peer: no stdout"))?);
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

    pub fn call(&mut self, req: &Value) -> Result<Value> {
        let line = serde_json::to_string(req)?;
        writeln!(self.stdin, "{line}").map_err(|e| anyhow!("peer: write: {e}"))?;
        self.stdin.flush().map_err(|e| anyhow!("peer: write: {e}"))?;
        let mut reply = String::new();
        self.stdout.read_line(&mut reply).map_err(|e| anyhow!("peer: read: {e}"))?;
        if reply.is_empty() {
            bail!("peer: the Python process ended");
        }
        let v: Value = serde_json::from_str(&reply).map_err(|e| anyhow!("peer: bad reply {reply:?}: {e}"))?;
        if let Some(e) = v.get("error") {
            return Err(anyhow!("peer: {e}"));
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
pub fn problem_json(ctrl: &Controller, n_obs: usize, jit: bool, time_limit: f64) -> Result<Value> {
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
pub fn road_lines(road: &Road) -> Result<Vec<[f64; 5]>> {
    road.boundaries
        .iter()
        .enumerate()
        .map(|(i, b)| match b {
            Boundary::Line { a, b, offroad } => {
                let l = Line::through(ecam_core::geometry::v2(a[0], a[1]), ecam_core::geometry::v2(b[0], b[1]));
                Ok([l.origin.x, l.origin.y, l.dir.x, l.dir.y, offroad.sign()])
            }
            _ => Err(anyhow!(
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
    pub fn solve(&mut self, ctrl: &Controller, x0: &[f64], obstacles: &[Obstacle], warm: &[[f64; NU]]) -> Result<PeerSolve> {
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
        let plan: Vec<[f64; NU]> = serde_json::from_value(v["plan"].clone()).map_err(|e| anyhow!("peer: plan: {e}"))?;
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
    pub fn stage_values(&mut self, ctrl: &Controller, poses: &[[f64; 3]], corners: &[[[f64; 2]; 4]], weights: &[f64]) -> Result<Value> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use ecam_core::model::{AnyModel, ModelKind};
    use ecam_core::scene::EgoBody;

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
