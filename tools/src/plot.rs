//! Plots: closed-loop footprints and inputs (like the paper's Case figures), and the
//! potential field of a scene (Figs. PFH/PFI). SVG or PNG by the output's extension; the font
//! (DejaVu Sans) is embedded, so PNGs render the same on a machine without fonts.

use ecam_core::geometry::{Obb, Pose, V2};
use ecam_core::model::VehicleModel;
use ecam_core::scenario::Case;
use ecam_core::scene::{Boundary, Obstacle};
use ecam_core::sim::{Outcome, RunResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Register the embedded font once.
pub fn init_font() {
    FONT.call_once(|| {
        // An embedded, valid TTF: registration cannot fail on valid bytes; if it did, text
        // would be missing from PNGs but nothing else breaks.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

type PlotResult = Result<(), Box<dyn std::error::Error>>;

fn with_backend(
    path: &Path,
    size: (u32, u32),
    f: &dyn Fn(DrawingArea<SVGBackend, Shift>) -> PlotResult,
    g: &dyn Fn(DrawingArea<BitMapBackend, Shift>) -> PlotResult,
) -> PlotResult {
    init_font();
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) {
        Some(e) if e == "png" => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            root.fill(&WHITE)?;
            g(root.clone())?;
            root.present()?;
            Ok(())
        }
        Some(e) if e == "svg" => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            root.fill(&WHITE)?;
            f(root.clone())?;
            root.present()?;
            Ok(())
        }
        _ => Err(format!("{}: plot file must end in .svg or .png", path.display()).into()),
    }
}

fn poly_points(c: &[V2]) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = c.iter().map(|p| (p.x, p.y)).collect();
    if let Some(f) = v.first().copied() {
        v.push(f);
    }
    v
}

/// Road boundaries clipped to the view, as polylines.
fn road_lines(case: &Case, x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![];
    let far = 4.0 * ((x1 - x0).abs() + (y1 - y0).abs());
    for b in &case.road.boundaries {
        match b {
            Boundary::Line { a, b, .. } => {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let n = (dx * dx + dy * dy).sqrt();
                let (ux, uy) = (dx / n, dy / n);
                out.push(vec![(a[0] - far * ux, a[1] - far * uy), (a[0] + far * ux, a[1] + far * uy)]);
            }
            Boundary::Corner { origin, dir1, dir2 } => {
                for d in [dir1, dir2] {
                    let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
                    out.push(vec![
                        (origin[0], origin[1]),
                        (origin[0] + far * d[0] / n, origin[1] + far * d[1] / n),
                    ]);
                }
            }
            Boundary::Polyline { points, .. } => out.push(points.iter().map(|p| (p[0], p[1])).collect()),
        }
    }
    out
}

/// The view of a trajectory plot: the bounding box of `points` and of the road's horizontal
/// lines, padded by 2 m, widened to equal axes in the 1160 × 440 chart.
fn view<'a>(case: &Case, points: impl Iterator<Item = &'a V2>) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    // include nearby road lines
    for b in &case.road.boundaries {
        if let Boundary::Line { a, b, .. } = b {
            if (a[1] - b[1]).abs() < 1e-9 {
                y0 = y0.min(a[1]);
                y1 = y1.max(a[1]);
            }
        }
    }
    let pad = 2.0;
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // equal axes: widen the shorter span
    let (w, h) = (x1 - x0, y1 - y0);
    let aspect = 1160.0 / 440.0;
    if w / h > aspect {
        let c = 0.5 * (y0 + y1);
        (x0, x1, c - 0.5 * w / aspect, c + 0.5 * w / aspect)
    } else {
        let c = 0.5 * (x0 + x1);
        (c - 0.5 * h * aspect, c + 0.5 * h * aspect, y0, y1)
    }
}

type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A trajectory chart over the view `(x0, x1, y0, y1)` with the road's boundaries drawn.
fn road_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    case: &Case,
    title: String,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Result<XyChart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("X [m]")
        .y_desc("Y [m]")
        .light_line_style(WHITE)
        .draw()?;
    for l in road_lines(case, x0, x1, y0, y1) {
        chart.draw_series(LineSeries::new(l, BLACK.stroke_width(2)))?;
    }
    Ok(chart)
}

/// Footprints of ego and obstacles over time, and the inputs over time.
pub fn plot_run(path: &Path, case: &Case, run: &RunResult) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_run(root, case, run);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_run(root, case, run);
    with_backend(path, (1200, 900), &draw_svg, &draw_png)
}

fn draw_run<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, case: &Case, run: &RunResult) -> PlotResult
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
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;

    // inputs over time
    let model = case.model();
    let names = model.input_names();
    let (b_lo, b_hi) = model.input_bounds();
    let parts = bottom.split_evenly((1, 2));
    for j in 0..2 {
        let t_end = run.samples.last().map(|s| s.t + run.dt).unwrap_or(1.0).max(run.dt);
        let (lo, hi) = (b_lo[j] * 1.05, b_hi[j] * 1.05);
        let mut c = ChartBuilder::on(&parts[j])
            .caption(format!("{} vs time", names[j]), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        c.configure_mesh().x_desc("t [s]").y_desc(names[j]).draw()?;
        let mut pts = vec![];
        for s in &run.samples {
            pts.push((s.t, s.u[j]));
            pts.push((s.t + run.dt, s.u[j]));
        }
        c.draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))?;
        for b in [b_lo[j], b_hi[j]] {
            c.draw_series(LineSeries::new(vec![(0.0, b), (t_end, b)], BLACK.mix(0.4)))?;
        }
    }
    Ok(())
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

/// The potential of the scene's obstacles and road at a unit point charge, as a heat map.
pub fn plot_field(path: &Path, case: &Case, obstacles: &[Obstacle], extent: Option<[f64; 4]>, cells: usize) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_field(root, case, obstacles, extent, cells);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_field(root, case, obstacles, extent, cells);
    with_backend(path, (1200, 700), &draw_svg, &draw_png)
}

fn draw_field<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    case: &Case,
    obstacles: &[Obstacle],
    extent: Option<[f64; 4]>,
    cells: usize,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    let scene = ecam_core::scene::Scene {
        body: case.body(),
        charges: case.mpc_settings().charges,
        road: case.road.clone(),
    };
    let corners: Vec<[V2; 4]> = obstacles.iter().map(|o| o.corners()).collect();
    let weights: Vec<f64> = obstacles.iter().map(|o| o.weight).collect();
    let [x0, x1, y0, y1] = extent.unwrap_or_else(|| {
        let e = case.file.ego.state;
        let mut xs = vec![e[0]];
        let mut ys = vec![e[1]];
        for o in obstacles {
            xs.push(o.state[0]);
            ys.push(o.state[1]);
        }
        let (a, b) = (
            xs.iter().cloned().fold(f64::INFINITY, f64::min),
            xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        let (c, d) = (
            ys.iter().cloned().fold(f64::INFINITY, f64::min),
            ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        [a - 15.0, b + 15.0, c - 8.0, d + 8.0]
    });
    let nx = cells.max(10);
    let ny = ((nx as f64) * (y1 - y0) / (x1 - x0)).ceil().max(10.0) as usize;
    let mut vals = vec![0.0; nx * ny];
    for j in 0..ny {
        for i in 0..nx {
            let p = V2 {
                x: x0 + (i as f64 + 0.5) * (x1 - x0) / nx as f64,
                y: y0 + (j as f64 + 0.5) * (y1 - y0) / ny as f64,
            };
            vals[j * nx + i] = scene.potential_at(p, &corners, &weights);
        }
    }
    let mut sorted: Vec<f64> = vals.iter().cloned().filter(|v| v.is_finite()).collect();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let (lo, hi) = if sorted.is_empty() {
        (0.0, 1.0)
    } else {
        (sorted[sorted.len() / 50], sorted[sorted.len() * 49 / 50])
    };
    let (plot_area, bar) = root.split_horizontally(1080);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(format!("Potential field (unit point charge) — {}", case.name), ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.configure_mesh().disable_mesh().x_desc("X [m]").y_desc("Y [m]").draw()?;
    let (dx, dy) = ((x1 - x0) / nx as f64, (y1 - y0) / ny as f64);
    let cmap = |v: f64| {
        let s = if hi > lo { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
        ViridisRGB::get_color(s)
    };
    chart.draw_series((0..ny).flat_map(|j| (0..nx).map(move |i| (i, j))).map(|(i, j)| {
        let v = vals[j * nx + i];
        let (cx, cy) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
        Rectangle::new([(cx, cy), (cx + dx, cy + dy)], cmap(v).filled())
    }))?;
    for l in road_lines(case, x0, x1, y0, y1) {
        chart.draw_series(LineSeries::new(l, WHITE.stroke_width(2)))?;
    }
    for c in &corners {
        chart.draw_series(std::iter::once(PathElement::new(poly_points(c), RED.stroke_width(2))))?;
    }
    let e = case.file.ego.state;
    let ego = case.body().obb(Pose::new(e[0], e[1], e[2])).corners();
    chart.draw_series(std::iter::once(PathElement::new(poly_points(&ego), WHITE.stroke_width(2))))?;
    // colour bar
    let mut cb = ChartBuilder::on(&bar)
        .margin(10)
        .margin_top(40)
        .y_label_area_size(0)
        .x_label_area_size(35)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_style(("sans-serif", 14))
        .draw()?;
    let steps = 100;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new([(0.0, a), (1.0, b)], cmap(0.5 * (a + b)).filled())
    }))?;
    Ok(())
}

/// Grouped bar chart per scenario: our series, then the paper's (hatched lighter colours).
pub fn bar_chart(
    path: &Path,
    title: &str,
    ids: &[u32],
    ours: &[(&str, Vec<f64>)],
    paper: Vec<(&str, Vec<f64>)>,
    ylabel: &str,
) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_bars(root, title, ids, ours, &paper, ylabel);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_bars(root, title, ids, ours, &paper, ylabel);
    with_backend(path, (1100, 550), &draw_svg, &draw_png)
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    ids: &[u32],
    ours: &[(&str, Vec<f64>)],
    paper: &[(&str, Vec<f64>)],
    ylabel: &str,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    let n = ids.len().max(1);
    let series = ours.len() + paper.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n as f64, 0.0..105.0)?;
    chart.configure_mesh().disable_x_mesh().x_labels(0).y_desc(ylabel).draw()?;
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(150, 190, 230),
        RGBColor(255, 200, 150),
        RGBColor(170, 170, 170),
    ];
    let w = 0.8 / series.max(1) as f64;
    for (si, (name, vals)) in ours
        .iter()
        .map(|(a, b)| (*a, b))
        .chain(paper.iter().map(|(a, b)| (*a, b)))
        .enumerate()
    {
        let col = colours[si % colours.len()];
        chart
            .draw_series(ids.iter().enumerate().map(|(k, id)| {
                let v = vals
                    .get(if si < ours.len() { k } else { (*id - 1) as usize })
                    .copied()
                    .unwrap_or(0.0);
                let x0 = k as f64 + 0.1 + si as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w * 0.95, v)], col.filled())
            }))?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], col.filled()));
    }
    chart.draw_series(
        ids.iter()
            .enumerate()
            .map(|(k, id)| Text::new(format!("scenario {id}"), (k as f64 + 0.3, -4.0), ("sans-serif", 15))),
    )?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// A line plot of rates against the driver charge (Fig. SRDC).
pub fn sweep_chart(path: &Path, charges: &[f64], success: &[f64], driver: &[f64]) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_sweep(root, charges, success, driver);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_sweep(root, charges, success, driver);
    with_backend(path, (900, 500), &draw_svg, &draw_png)
}

fn draw_sweep<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, charges: &[f64], success: &[f64], driver: &[f64]) -> PlotResult
where
    DB::ErrorType: 'static,
{
    let qmax = charges.iter().cloned().fold(1.0, f64::max) + 1.0;
    let mut chart = ChartBuilder::on(&root)
        .caption("Success and driver-position collision rate vs driver charge Q", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..qmax, 0.0..100.0)?;
    chart.configure_mesh().x_desc("Q [C]").y_desc("rate [%]").draw()?;
    chart
        .draw_series(LineSeries::new(charges.iter().copied().zip(success.iter().copied()), BLUE.stroke_width(3)).point_size(5))?
        .label("success rate")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(LineSeries::new(charges.iter().copied().zip(driver.iter().copied()), RED.stroke_width(3)).point_size(5))?
        .label("driver-position collision rate")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Inputs over time of several runs of one case (Figs. CONINPUT*): one panel per input.
pub fn plot_inputs_compare(path: &Path, title: &str, case: &Case, runs: &[(&str, &RunResult)]) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_inputs_compare(root, title, case, runs);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_inputs_compare(root, title, case, runs);
    with_backend(path, (1200, 500), &draw_svg, &draw_png)
}

fn draw_inputs_compare<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    case: &Case,
    runs: &[(&str, &RunResult)],
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    let model = case.model();
    let names = model.input_names();
    let (b_lo, b_hi) = model.input_bounds();
    let root = root.titled(title, ("sans-serif", 20))?;
    let parts = root.split_evenly((1, 2));
    let colours = [BLUE, RED, RGBColor(0, 150, 0), MAGENTA];
    let t_end = runs
        .iter()
        .filter_map(|(_, r)| r.samples.last().map(|s| s.t + r.dt))
        .fold(0.1, f64::max);
    for j in 0..2 {
        let (lo, hi) = (b_lo[j] * 1.05, b_hi[j] * 1.05);
        let mut c = ChartBuilder::on(&parts[j])
            .caption(format!("{} vs time", names[j]), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        c.configure_mesh().x_desc("t [s]").y_desc(names[j]).draw()?;
        for (k, (label, run)) in runs.iter().enumerate() {
            let col = colours[k % colours.len()];
            let mut pts = vec![];
            for s in &run.samples {
                pts.push((s.t, s.u[j]));
                pts.push((s.t + run.dt, s.u[j]));
            }
            c.draw_series(LineSeries::new(pts, col.stroke_width(2)))?
                .label(*label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// A cooperative run (paper Figs. MVCC and CONINPUT4): the footprints of every ego (one colour
/// each) and of the uncontrolled obstacles over time, and every ego's inputs over time.
pub fn plot_coop(path: &Path, case: &Case, run: &ecam_core::sim::CoopRunResult) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_coop(root, case, run);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_coop(root, case, run);
    with_backend(path, (1200, 900), &draw_svg, &draw_png)
}

/// Egos' states and obstacles' states at one instant.
type Frame = (Vec<Vec<f64>>, Vec<[f64; 4]>);

const EGO_COLOURS: [RGBColor; 4] = [BLUE, GREEN, RGBColor(230, 140, 0), CYAN];

fn draw_coop<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, case: &Case, run: &ecam_core::sim::CoopRunResult) -> PlotResult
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
            .label(format!(
                "ego {} centre path and footprints: {}",
                e + 1,
                short_outcome(&run.outcomes[e])
            ))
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
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    let model = case.model();
    let names = model.input_names();
    let (b_lo, b_hi) = model.input_bounds();
    let parts = bottom.split_evenly((1, 2));
    let t_end = run.samples.last().map(|s| s.t + run.dt).unwrap_or(1.0).max(run.dt);
    for j in 0..2 {
        let mut c = ChartBuilder::on(&parts[j])
            .caption(format!("{} vs time", names[j]), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (b_lo[j] * 1.05)..(b_hi[j] * 1.05))?;
        c.configure_mesh().x_desc("t [s]").y_desc(names[j]).draw()?;
        for e in 0..k {
            let col = EGO_COLOURS[e % EGO_COLOURS.len()];
            let mut pts = vec![];
            for s in &run.samples {
                pts.push((s.t, s.u[e][j]));
                pts.push((s.t + run.dt, s.u[e][j]));
            }
            c.draw_series(LineSeries::new(pts, col.stroke_width(2)))?
                .label(format!("ego {}", e + 1))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        for b in [b_lo[j], b_hi[j]] {
            c.draw_series(LineSeries::new(vec![(0.0, b), (t_end, b)], BLACK.mix(0.4)))?;
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}
