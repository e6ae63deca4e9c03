//! Plots: closed-loop footprints and inputs (like the paper's Case figures, [`runs`]), the
//! potential field of a scene (Figs. PFH/PFI), and the report's charts. SVG or PNG by the
//! output's extension, drawn in memory and written atomically; the font (DejaVu Sans) is
//! embedded, so PNGs render the same on a machine without fonts.

mod runs;

pub use runs::{plot_coop, plot_inputs_compare, plot_run};

use crate::error::StudyError;
use ecam_core::geometry::{Pose, V2};
use ecam_core::output::{write_atomic, write_atomic_with};
use ecam_core::scenario::Case;
use ecam_core::scene::{Boundary, Obstacle};
use image::ImageEncoder;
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

/// What a drawing function returns (plotters' errors, boxed).
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;
/// What a plot returns.
pub type PlotResult = Result<(), StudyError>;

/// Whether `path` ends in .svg or .png (the error names `flag`).
pub fn check_extension(flag: &str, path: &Path) -> Result<(), StudyError> {
    match extension(path).as_deref() {
        Some("svg" | "png") => Ok(()),
        _ => Err(StudyError::Path {
            flag: flag.into(),
            path: path.into(),
            why: "plot file must end in .svg or .png".into(),
        }),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase())
}

/// Draw a plot of `size` pixels in memory with the backend of `path`'s extension (`svg` or
/// `png`: the same drawing code for both), and write it atomically.
pub fn render(
    path: &Path,
    size: (u32, u32),
    svg: &dyn Fn(DrawingArea<SVGBackend, Shift>) -> DrawResult,
    png: &dyn Fn(DrawingArea<BitMapBackend, Shift>) -> DrawResult,
) -> PlotResult {
    init_font();
    check_extension("plot", path)?;
    let drawn = |e: Box<dyn std::error::Error>| StudyError::Plot {
        path: path.into(),
        why: e.to_string(),
    };
    if extension(path).as_deref() == Some("svg") {
        let mut text = String::new();
        (|| -> DrawResult {
            let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
            root.fill(&WHITE)?;
            svg(root.clone())?;
            root.present()?;
            Ok(())
        })()
        .map_err(drawn)?;
        return write_atomic(path, text).map_err(StudyError::io(path, "cannot write"));
    }
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    (|| -> DrawResult {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE)?;
        png(root.clone())?;
        root.present()?;
        Ok(())
    })()
    .map_err(drawn)?;
    write_atomic_with(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(&rgb, size.0, size.1, image::ColorType::Rgb8)
            .map_err(std::io::Error::other)
    })
    .map_err(StudyError::io(path, "cannot write"))
}

pub(crate) fn poly_points(c: &[V2]) -> Vec<(f64, f64)> {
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
pub(crate) fn view<'a>(case: &Case, points: impl Iterator<Item = &'a V2>) -> (f64, f64, f64, f64) {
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
pub(crate) fn road_chart<'a, DB: DrawingBackend>(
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

/// The potential of the scene's obstacles and road at a unit point charge, as a heat map.
pub fn plot_field(path: &Path, case: &Case, obstacles: &[Obstacle], extent: Option<[f64; 4]>, cells: usize) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_field(root, case, obstacles, extent, cells);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_field(root, case, obstacles, extent, cells);
    render(path, (1200, 700), &draw_svg, &draw_png)
}

fn draw_field<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    case: &Case,
    obstacles: &[Obstacle],
    extent: Option<[f64; 4]>,
    cells: usize,
) -> DrawResult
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
    render(path, (1100, 550), &draw_svg, &draw_png)
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    ids: &[u32],
    ours: &[(&str, Vec<f64>)],
    paper: &[(&str, Vec<f64>)],
    ylabel: &str,
) -> DrawResult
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
    render(path, (900, 500), &draw_svg, &draw_png)
}

fn draw_sweep<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, charges: &[f64], success: &[f64], driver: &[f64]) -> DrawResult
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
