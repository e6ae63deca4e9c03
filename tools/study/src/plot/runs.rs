//! Trajectory plots: one run (footprints and inputs over time), several runs' inputs, and a
//! cooperative run.

use super::canvas::{legend, poly_points, render, road_chart, view, DrawResult, PlotResult};
use ecam_core::geometry::{Obb, Pose, V2};
use ecam_core::model::{VehicleModel, NU};
use ecam_core::scenario::Case;
use ecam_core::sim::{Outcome, RunResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Footprints of ego and obstacles over time, and the inputs over time.
pub fn plot_run(path: &Path, case: &Case, run: &RunResult) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_run(root, case, run);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_run(root, case, run);
    render(path, (1200, 900), &draw_svg, &draw_png)
}

fn draw_run<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, case: &Case, run: &RunResult) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (top, bottom) = root.split_vertically(520);
    let body = case.body();
    let mut ego_polys: Vec<[V2; 4]> = run
        .samples
        .iter()
        .map(|s| body.obb(Pose::new(s.ego[0], s.ego[1], s.ego[2])).corners())
        .collect();
    ego_polys.push(body.obb(Pose::new(run.final_ego[0], run.final_ego[1], run.final_ego[2])).corners());
    let dims: Vec<(f64, f64)> = case.obstacles().iter().map(|o| (o.length, o.width)).collect();
    let mut obs_polys: Vec<Vec<[V2; 4]>> = run
        .samples
        .iter()
        .map(|s| {
            s.obstacles
                .iter()
                .zip(&dims)
                .map(|(st, d)| Obb::new(Pose::new(st[0], st[1], st[2]), d.0, d.1).corners())
                .collect()
        })
        .collect();
    obs_polys.push(
        run.final_obstacles
            .iter()
            .zip(&dims)
            .map(|(st, d)| Obb::new(Pose::new(st[0], st[1], st[2]), d.0, d.1).corners())
            .collect(),
    );
    let (x0, x1, y0, y1) = view(case, ego_polys.iter().flatten().chain(obs_polys.iter().flatten().flatten()));
    let title = format!(
        "{} — {} model, protection {} — {}",
        case.name,
        case.file.model,
        case.file.protection,
        short_outcome(&run.outcome)
    );
    let mut chart = road_chart(&top, case, title, (x0, x1, y0, y1))?;
    // footprints at a few instants (filled, later = darker) and at the end (outlined)
    let n = ego_polys.len();
    let every = n.div_ceil(7).max(1);
    for (i, (e, obs)) in ego_polys.iter().zip(&obs_polys).enumerate() {
        let last = i + 1 == n;
        if i % every != 0 && !last {
            continue;
        }
        let a = 0.15 + 0.45 * (i as f64 / (n.max(2) - 1) as f64);
        let pts: Vec<(f64, f64)> = e.iter().map(|p| (p.x, p.y)).collect();
        chart.draw_series(std::iter::once(Polygon::new(pts, BLUE.mix(a).filled())))?;
        for o in obs {
            let pts: Vec<(f64, f64)> = o.iter().map(|p| (p.x, p.y)).collect();
            chart.draw_series(std::iter::once(Polygon::new(pts, RED.mix(a).filled())))?;
        }
        if last {
            chart.draw_series(std::iter::once(PathElement::new(poly_points(e), BLUE.stroke_width(2))))?;
            for o in obs {
                chart.draw_series(std::iter::once(PathElement::new(poly_points(o), RED.stroke_width(2))))?;
            }
            let dz = body.driver_zone(Pose::new(run.final_ego[0], run.final_ego[1], run.final_ego[2]));
            chart
                .draw_series(std::iter::once(PathElement::new(poly_points(&dz), MAGENTA.stroke_width(1))))?
                .label("driver zone (at the end)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MAGENTA));
        }
    }
    // ego centre path and driver seat
    chart
        .draw_series(LineSeries::new(run.samples.iter().map(|s| (s.ego[0], s.ego[1])), BLUE.mix(0.6)))?
        .label("ego centre path; footprints every few steps (darker = later)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(std::iter::once(PathElement::new(Vec::<(f64, f64)>::new(), RED)))?
        .label("obstacles (red)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    if let Outcome::Collision { contact, driver_zone, .. } = &run.outcome {
        let style = if *driver_zone {
            ShapeStyle::from(&MAGENTA).filled()
        } else {
            ShapeStyle::from(&BLACK).filled()
        };
        chart
            .draw_series(std::iter::once(Cross::new((contact[0], contact[1]), 8, style)))?
            .label(if *driver_zone { "contact (driver zone hit)" } else { "contact" })
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, style));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;

    let steps = run.samples.iter().map(|s| (s.t, s.u)).collect();
    input_panels(&bottom, case, run.dt, &[(None, BLUE, steps)])
}

fn short_outcome(o: &Outcome) -> String {
    match o {
        Outcome::Success { .. } => "success".into(),
        Outcome::Stopped { t } => format!("stopped at {t:.2} s"),
        Outcome::Collision { t, driver_zone, .. } => {
            format!("collision at {t:.2} s{}", if *driver_zone { ", driver zone hit" } else { "" })
        }
    }
}

/// Inputs over time of several runs of one case (Figs. CONINPUT*): one panel per input.
pub fn plot_inputs_compare(path: &Path, title: &str, case: &Case, runs: &[(&str, &RunResult)]) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_inputs_compare(root, title, case, runs);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_inputs_compare(root, title, case, runs);
    render(path, (1200, 500), &draw_svg, &draw_png)
}

fn draw_inputs_compare<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    case: &Case,
    runs: &[(&str, &RunResult)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = root.titled(title, ("sans-serif", 20))?;
    let colours = [BLUE, RED, RGBColor(0, 150, 0), MAGENTA];
    let dt = runs.first().map(|(_, r)| r.dt).unwrap_or(0.05);
    let series: Vec<InputSeries> = runs
        .iter()
        .zip(colours.iter().cycle())
        .map(|((label, r), col)| (Some(label.to_string()), *col, r.samples.iter().map(|s| (s.t, s.u)).collect()))
        .collect();
    input_panels(&root, case, dt, &series)
}

/// A cooperative run (paper Figs. MVCC and CONINPUT4): the footprints of every ego (one colour
/// each) and of the uncontrolled obstacles over time, and every ego's inputs over time.
pub fn plot_coop(path: &Path, case: &Case, run: &ecam_core::sim::CoopRunResult) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_coop(root, case, run);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_coop(root, case, run);
    render(path, (1200, 900), &draw_svg, &draw_png)
}

/// Egos' states and obstacles' states at one instant.
type Frame = (Vec<Vec<f64>>, Vec<[f64; 4]>);

const EGO_COLOURS: [RGBColor; 4] = [BLUE, GREEN, RGBColor(230, 140, 0), CYAN];

fn draw_coop<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, case: &Case, run: &ecam_core::sim::CoopRunResult) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (top, bottom) = root.split_vertically(520);
    let body = case.body();
    let k = run.ego_sources.len();
    let all_obs = case.obstacles();
    let dims: Vec<(f64, f64)> = run
        .obstacle_indices
        .iter()
        .map(|&i| (all_obs[i].length, all_obs[i].width))
        .collect();
    // frames: the samples, then the final states
    let mut frames: Vec<Frame> = run.samples.iter().map(|s| (s.egos.clone(), s.obstacles.clone())).collect();
    frames.push((run.final_egos.clone(), run.final_obstacles.clone()));
    let ego_poly = |z: &[f64]| body.obb(Pose::new(z[0], z[1], z[2])).corners();
    let obs_poly = |st: &[f64; 4], d: &(f64, f64)| Obb::new(Pose::new(st[0], st[1], st[2]), d.0, d.1).corners();
    let polys: Vec<[V2; 4]> = frames
        .iter()
        .flat_map(|(egos, obs)| {
            egos.iter()
                .map(|z| ego_poly(z))
                .chain(obs.iter().zip(&dims).map(|(st, d)| obs_poly(st, d)))
                .collect::<Vec<_>>()
        })
        .collect();
    let (x0, x1, y0, y1) = view(case, polys.iter().flatten());
    let verdict = if run.all_success() {
        "all egos collision-free".to_string()
    } else {
        "collision".to_string()
    };
    let mut chart = road_chart(
        &top,
        case,
        format!("{} — {k} egos, cooperative MPC — {verdict}", case.name),
        (x0, x1, y0, y1),
    )?;
    let n = frames.len();
    let every = n.div_ceil(7).max(1);
    for (i, (egos, obs)) in frames.iter().enumerate() {
        let last = i + 1 == n;
        if i % every != 0 && !last {
            continue;
        }
        let a = 0.15 + 0.45 * (i as f64 / (n.max(2) - 1) as f64);
        for (e, z) in egos.iter().enumerate() {
            let c = EGO_COLOURS[e % EGO_COLOURS.len()];
            let p = ego_poly(z);
            chart.draw_series(std::iter::once(Polygon::new(
                p.iter().map(|q| (q.x, q.y)).collect::<Vec<_>>(),
                c.mix(a).filled(),
            )))?;
            if last {
                chart.draw_series(std::iter::once(PathElement::new(poly_points(&p), c.stroke_width(2))))?;
            }
        }
        for (s, d) in obs.iter().zip(&dims) {
            let p = obs_poly(s, d);
            chart.draw_series(std::iter::once(Polygon::new(
                p.iter().map(|q| (q.x, q.y)).collect::<Vec<_>>(),
                RED.mix(a).filled(),
            )))?;
        }
    }
    for e in 0..k {
        let c = EGO_COLOURS[e % EGO_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                run.samples.iter().map(|s| (s.egos[e][0], s.egos[e][1])),
                c.mix(0.7),
            ))?
            .label(format!("ego {e} centre path and footprints: {}", short_outcome(&run.outcomes[e])))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .draw_series(std::iter::once(PathElement::new(Vec::<(f64, f64)>::new(), RED)))?
        .label("uncontrolled obstacles (red); darker = later")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    for o in &run.outcomes {
        if let Outcome::Collision { contact, .. } = o {
            chart.draw_series(std::iter::once(Cross::new(
                (contact[0], contact[1]),
                8,
                ShapeStyle::from(&BLACK).filled(),
            )))?;
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    let series: Vec<InputSeries> = (0..k)
        .map(|e| {
            let steps = run.samples.iter().map(|s| (s.t, s.u[e])).collect();
            (Some(format!("ego {e}")), EGO_COLOURS[e % EGO_COLOURS.len()], steps)
        })
        .collect();
    input_panels(&bottom, case, run.dt, &series)
}

/// One run's inputs over time: its legend label, its colour, and each control step's start
/// time and input (held for the control period).
type InputSeries = (Option<String>, RGBColor, Vec<(f64, [f64; NU])>);

/// One panel per input of the case's model: every series' inputs over time (held over the
/// control period `dt`), and the input bounds.
fn input_panels<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, case: &Case, dt: f64, series: &[InputSeries]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let model = case.model();
    let names = model.input_names();
    let (b_lo, b_hi) = model.input_bounds();
    let t_end = series
        .iter()
        .filter_map(|(_, _, steps)| steps.last().map(|(t, _)| t + dt))
        .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.max(t))))
        .unwrap_or(1.0)
        .max(dt);
    let parts = area.split_evenly((1, NU));
    for j in 0..NU {
        let mut c = ChartBuilder::on(&parts[j])
            .caption(format!("{} vs time", names[j]), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (b_lo[j] * 1.05)..(b_hi[j] * 1.05))?;
        c.configure_mesh().x_desc("t [s]").y_desc(names[j]).draw()?;
        for (label, col, steps) in series {
            let pts: Vec<(f64, f64)> = steps.iter().flat_map(|(t, u)| [(*t, u[j]), (t + dt, u[j])]).collect();
            let drawn = c.draw_series(LineSeries::new(pts, col.stroke_width(2)))?;
            if let Some(label) = label {
                let col = *col;
                drawn
                    .label(label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
            }
        }
        for b in [b_lo[j], b_hi[j]] {
            c.draw_series(LineSeries::new(vec![(0.0, b), (t_end, b)], BLACK.mix(0.4)))?;
        }
        if series.iter().any(|(label, _, _)| label.is_some()) {
            legend(&mut c, SeriesLabelPosition::MiddleRight)?;
        }
    }
    Ok(())
}
