//! The potential field of a scene (paper Figs. PFH/PFI) as a heat map.

use super::canvas::{poly_points, render, road_lines, DrawResult, PlotResult};
use ecam_core::geometry::{Pose, V2};
use ecam_core::scenario::Case;
use ecam_core::scene::Obstacle;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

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
