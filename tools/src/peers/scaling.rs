//! Scaling: solve time against the horizon N and the number of obstacles.

use super::peer::Peer;
use super::setup::PeersArgs;
use crate::terminal::say;
use anyhow::Result;
use ecam_core::model::{AnyModel, ModelKind, VehicleModel, NU};
use ecam_core::mpc::{Controller, QpBackend};
use ecam_core::scene::{EgoBody, Obstacle, Road};
use ecam_study::plot::{self, DrawResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;

#[derive(Clone, Debug, Serialize)]
pub(super) struct ScalePoint {
    pub(super) model: String,
    pub(super) axis: String,
    pub(super) horizon: usize,
    pub(super) obstacles: usize,
    /// ecam with its default QP backend (Riccati)
    pub(super) ecam_ms: f64,
    pub(super) ecam_iterations: usize,
    pub(super) ecam_qp_iterations: usize,
    pub(super) ecam_cost: f64,
    /// ecam with the dense condensed box-QP (`qp = "boxqp"`)
    pub(super) dense_ms: f64,
    pub(super) dense_iterations: usize,
    pub(super) dense_qp_iterations: usize,
    pub(super) dense_cost: f64,
    /// IPOPT (None with --ecam-only)
    pub(super) ipopt_ms: Option<f64>,
    pub(super) ipopt_iterations: Option<i64>,
    pub(super) ipopt_cost: Option<f64>,
    pub(super) ipopt_status: Option<String>,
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
) -> Result<(Controller, Vec<f64>, Vec<Obstacle>)> {
    let road = Road::from_file(&networks.join("highway-2lane/road.toml"))?;
    let m = AnyModel::default_of(model);
    let settings = ecam_core::mpc::MpcSettings::builder().horizon(n).qp(qp).build()?;
    let ctrl = Controller::new(m.clone(), settings, EgoBody::default(), road.clone())?;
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

fn scaling_ecam(ctrl: &Controller, x0: &[f64], obs: &[Obstacle], reps: usize) -> Result<ScaleSolve> {
    let n = ctrl.settings().horizon;
    let warm = vec![ctrl.model().neutral_input(x0); n];
    let mut times = vec![];
    let mut plan = vec![];
    let mut iterations = [0; 2];
    for _ in 0..reps.max(1) {
        let mut c = ctrl.clone();
        let o = c.solve_from(x0, obs, &warm)?;
        times.push(o.solve.solve_time);
        plan = c.plan().to_vec();
        iterations = [o.solve.iterations, o.solve.qp_iterations];
    }
    let mut judge = ctrl.clone();
    let cost = judge.evaluate_plan(x0, obs, &plan)?.merit;
    Ok(ScaleSolve {
        ms: super::per_state::median(&times) * 1e3,
        sqp_iterations: iterations[0],
        qp_iterations: iterations[1],
        cost,
        warm,
    })
}

pub(super) fn scaling(a: &PeersArgs, mut peer: Option<&mut Peer>, out: &mut Vec<ScalePoint>) -> Result<()> {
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
                p.ipopt_cost = Some(judge.evaluate_plan(&x0, &obs, &ip.plan)?.merit);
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

/// The scaling study's plot (.svg or .png): solve time against N and against the obstacles.
pub(super) fn scaling_plot(path: &Path, pts: &[ScalePoint]) -> Result<()> {
    let svg = |root: DrawingArea<SVGBackend, Shift>| draw_scaling(root, pts);
    let png = |root: DrawingArea<BitMapBackend, Shift>| draw_scaling(root, pts);
    Ok(plot::render(path, (1200, 500), &svg, &png)?)
}

fn draw_scaling<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, pts: &[ScalePoint]) -> DrawResult
where
    DB::ErrorType: 'static,
{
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
            .build_cartesian_2d((xs[0] * 0.8..xs[3] * 1.25).log_scale(), (ymin..ymax).log_scale())?;
        c.configure_mesh().x_desc(xlabel).y_desc("solve time [ms] (log)").draw()?;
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
            c.draw_series(LineSeries::new(line.clone(), col.stroke_width(if solver == 0 { 3 } else { 2 })).point_size(4))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

pub(super) fn scaling_table(scale: &[ScalePoint]) {
    say!();
    say!("| model | N | obstacles | ecam (Riccati QP) [ms] (SQP it. / QP it.) | per SQP it. [ms] | ecam (dense QP) [ms] (SQP it. / QP it.) | per SQP it. [ms] | IPOPT [ms] (it.) | IPOPT/ecam | ecam cost | dense-QP cost | IPOPT cost (ecam's merit) |");
    say!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_else(|| "–".into());
    let per = |ms: f64, it: usize| ms / it.max(1) as f64;
    for p in scale {
        say!(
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
                say!(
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
