//! The reports' charts: rates per scenario beside the paper's, rates against the charge, and
//! the distribution of impact speeds.

use super::canvas::{legend, render, DrawResult, PlotResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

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
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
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
    legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(())
}

/// The empirical distribution of impact speeds per series (the share of the series' collisions
/// at most that fast): one step line each. Each series' speeds are sorted ascending.
pub fn impact_chart(path: &Path, title: &str, series: &[(&str, Vec<f64>)]) -> PlotResult {
    let draw_svg = |root: DrawingArea<SVGBackend, Shift>| draw_impacts(root, title, series);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_impacts(root, title, series);
    render(path, (900, 500), &draw_svg, &draw_png)
}

fn draw_impacts<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, title: &str, series: &[(&str, Vec<f64>)]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let vmax = series.iter().flat_map(|(_, v)| v.iter().copied()).fold(1.0, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..vmax, 0.0..100.0)?;
    chart
        .configure_mesh()
        .x_desc("speed relative to what is hit [m/s]")
        .y_desc("collisions at most that fast [%]")
        .draw()?;
    let colours = [RGBColor(31, 119, 180), RGBColor(255, 127, 14)];
    for (si, (name, speeds)) in series.iter().enumerate() {
        let col = colours[si % colours.len()];
        let v = speeds;
        debug_assert!(v.is_sorted_by(|a, b| a <= b), "{name}: speeds not sorted");
        let n = v.len().max(1) as f64;
        let mut steps = vec![(0.0, 0.0)];
        for (i, &x) in v.iter().enumerate() {
            steps.push((x, 100.0 * i as f64 / n));
            steps.push((x, 100.0 * (i + 1) as f64 / n));
        }
        steps.push((vmax, if v.is_empty() { 0.0 } else { 100.0 }));
        chart
            .draw_series(LineSeries::new(steps, col.stroke_width(3)))?
            .label(format!("{name} ({} collisions)", v.len()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(())
}
