//! What every plot shares: the embedded font, the in-memory backends written atomically, and
//! the trajectory chart with the road drawn.

use crate::error::StudyError;
use ecam_core::geometry::V2;
use ecam_core::output::{write_atomic, write_atomic_with};
use ecam_core::scenario::Case;
use ecam_core::scene::Boundary;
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
        draw_on(SVGBackend::with_string(&mut text, size).into_drawing_area(), svg).map_err(drawn)?;
        return write_atomic(path, text).map_err(StudyError::io(path, "cannot write"));
    }
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw_on(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(), png).map_err(drawn)?;
    write_atomic_with(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(&rgb, size.0, size.1, image::ColorType::Rgb8)
            .map_err(std::io::Error::other)
    })
    .map_err(StudyError::io(path, "cannot write"))
}

/// `draw` on a white `root`, then flush it.
fn draw_on<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, draw: &dyn Fn(DrawingArea<DB, Shift>) -> DrawResult) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    draw(root.clone())?;
    root.present()?;
    Ok(())
}

pub(crate) fn poly_points(c: &[V2]) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = c.iter().map(|p| (p.x, p.y)).collect();
    if let Some(f) = v.first().copied() {
        v.push(f);
    }
    v
}

/// Road boundaries clipped to the view, as polylines.
pub(crate) fn road_lines(case: &Case, x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Vec<(f64, f64)>> {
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

pub(crate) type XyChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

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

/// The legend of a chart, framed on a light background, at `at`.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut XyChart<'a, DB>, at: SeriesLabelPosition) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(at)
        .draw()?;
    Ok(())
}
