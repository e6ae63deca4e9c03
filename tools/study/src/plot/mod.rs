//! Plots: closed-loop footprints and inputs (like the paper's Case figures), the potential
//! field of a scene (Figs. PFH/PFI), and the reports' charts. SVG or PNG by the output's
//! extension, drawn in memory and written atomically; the font (DejaVu Sans) is embedded, so
//! PNGs render the same on a machine without fonts.

mod canvas;
mod charts;
mod field;
mod runs;

pub use canvas::{check_extension, init_font, render, DrawResult, PlotResult};
pub use charts::{bar_chart, impact_chart, sweep_chart};
pub use field::plot_field;
pub use runs::{plot_coop, plot_inputs_compare, plot_run};
