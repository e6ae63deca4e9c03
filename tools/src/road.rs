//! `ecam road FILE.net.xml [--plot road.png] [--toml road.toml]`: the road ecam derives from a
//! SUMO network (`ecam_core::scene::sumo_net`), shown as its potential field with the boundaries
//! and written as a `road.toml` (docs/sumo-own-network.md).

use anyhow::{bail, Context, Result};
use clap::Args;
use ecam_core::geometry::v2;
use ecam_core::scenario::{Case, ScenarioFile};
use ecam_core::scene::sumo_net::{Net, RoadWindow};
use ecam_core::scene::{Boundary, Road};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct RoadArgs {
    /// The SUMO network (.net.xml).
    pub net: PathBuf,
    /// Plot the road's potential field and boundaries here (.png or .svg).
    #[arg(long, value_name = "OUT.png")]
    pub plot: Option<PathBuf>,
    /// Write the road as ecam's road.toml here (the format of networks/*/road.toml).
    #[arg(long, value_name = "OUT.toml")]
    pub toml: Option<PathBuf>,
    /// SUMO vehicle class whose lanes are drivable.
    #[arg(long, default_value = "passenger")]
    pub vclass: String,
    /// Only the part within R m of X,Y (as the SUMO bridge windows the road around the egos).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_name = "X,Y,R")]
    pub window: Option<Vec<f64>>,
}

pub fn run(a: &RoadArgs) -> Result<()> {
    // every output is checked before the network is read and anything is written
    let inputs = std::slice::from_ref(&a.net);
    if let Some(t) = &a.toml {
        ecam_study::output::check_file("--toml", t, inputs)?;
    }
    if let Some(p) = &a.plot {
        ecam_study::plot::check_extension("--plot", p)?;
        ecam_study::output::check_file("--plot", p, inputs)?;
    }
    if let (Some(t), Some(p)) = (&a.toml, &a.plot) {
        ecam_study::output::check_apart(&[("--toml", t), ("--plot", p)])?;
    }
    let net = Net::from_file(&a.net)?;
    let window = match &a.window {
        None => None,
        Some(w) if w.len() == 3 && w.iter().all(|v| v.is_finite()) && w[2] > 0.0 => Some(RoadWindow {
            points: vec![v2(w[0], w[1])],
            radius: w[2],
        }),
        Some(w) => bail!("--window {w:?}: must be X,Y,R with R > 0"),
    };
    let road = net.road(&a.vclass, window.as_ref())?;
    let points: usize = road
        .boundaries
        .iter()
        .map(|b| {
            if let Boundary::Polyline { points, .. } = b {
                points.len()
            } else {
                0
            }
        })
        .sum();
    println!(
        "{}: {} boundaries ({} points, {} line charges after simplification) around the {} lanes",
        a.net.display(),
        road.boundaries.len(),
        points,
        road.polyline_segments(),
        a.vclass
    );
    if let Some(t) = &a.toml {
        let text = road_toml(&road, &a.net).with_context(|| t.display().to_string())?;
        ecam_core::output::write_atomic(t, text).with_context(|| t.display().to_string())?;
        println!("wrote {}", t.display());
    }
    if let Some(p) = &a.plot {
        let (lo, hi) = match &window {
            Some(w) => (w.points[0] - v2(w.radius, w.radius), w.points[0] + v2(w.radius, w.radius)),
            None => net.bounds(),
        };
        let pad = 5.0;
        let extent = [lo.x - pad, hi.x + pad, lo.y - pad, hi.y + pad];
        let case = scene_case(road, &a.net, v2(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y)))?;
        ecam_study::plot::plot_field(p, &case, &[], Some(extent), 400).with_context(|| p.display().to_string())?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// The road as `road.toml` text, with a header naming its source.
fn road_toml(road: &Road, net: &Path) -> Result<String, toml::ser::Error> {
    let body = toml::to_string(road)?;
    Ok(format!(
        "# derived by `ecam road` from {}: the outline of the drivable area, off the road on the\n# right of each polyline (ecam coordinates = the network's)\n{body}",
        net.display()
    ))
}

/// A case holding only the road (the plot draws a case's scene).
fn scene_case(road: Road, net: &Path, centre: ecam_core::geometry::V2) -> Result<Case> {
    let mut ego = toml::Table::new();
    ego.insert("state".into(), toml::Value::try_from([centre.x, centre.y, 0.0, 0.0])?);
    let mut t = toml::Table::new();
    t.insert("name".into(), road.name.clone().into());
    t.insert("road".into(), net.display().to_string().into());
    t.insert("ego".into(), ego.into());
    let file: ScenarioFile = t.try_into()?;
    Ok(Case {
        name: road.name.clone(),
        source: net.to_path_buf(),
        grid_index: None,
        params: vec![],
        file,
        road,
        profile: None,
        overrides: vec![],
    })
}
