//! `ecam hj …`: build and cache the HJ value functions, the Air3D benchmark, solver timings,
//! and the HJ controller for `ecam campaign --controller hj` (docs/hj.md).

use crate::terminal::say;
use anyhow::{bail, Context, Result};
use clap::Subcommand;
use ecam_core::model::ModelKind;
use ecam_hj::cache;
use ecam_hj::problems::{build, Kind, Spec};
use ecam_hj::set::{cache_path, ego_box, spec_of, DEFAULT_CACHE, DEFAULT_HORIZON, KINDS};
use ecam_hj::systems::{InputBox, Relative6d, Road4d};
use ecam_hj::{Grid, Settings};
use ecam_study::output::check_file;
use ecam_study::plot;
use ecam_study::policies::Policies;
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum HjCmd {
    /// Compute the value functions of the paper's decomposition (subsystem one, 6D; subsystem
    /// two, 4D, per boundary kind) and cache them in DIR.
    Build {
        /// Grids: full (the paper's 21×31×11×11×11×11 and 41×41×21×41) or reduced
        /// (11×15×7×7×7×7 and 21×21×11×21), or explicit: --grid 6d=21,31,11,11,11,11 --grid 4d=41,41,21,41.
        #[arg(long, default_value = "full")]
        grid: Vec<String>,
        /// Time horizon T (s).
        #[arg(long, default_value_t = DEFAULT_HORIZON)]
        horizon: f64,
        /// Spatial scheme: first, eno2 or weno5 (with TVD-RK1, RK2, RK3 respectively).
        #[arg(long, default_value = "weno5")]
        scheme: String,
        /// Only these problems: relative6d, road4d-half_plane, road4d-corner (default: all).
        #[arg(long, value_delimiter = ',')]
        only: Option<Vec<String>>,
        /// Cache directory.
        #[arg(long, default_value = DEFAULT_CACHE)]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run one case closed-loop with the HJ controller (the paper's Figs. COMPHJ1–3; the unicycle
    /// model, whatever the file's): print the outcome, plot the trajectory and inputs, optionally
    /// beside the APF+MPC inputs. A campaign's `--controller hj` records replay with it.
    Run {
        #[command(flatten)]
        pick: crate::run::CaseArgs,
        /// The value-function cache.
        #[arg(long, default_value = DEFAULT_CACHE)]
        cache: PathBuf,
        /// Plot the HJ run (trajectory and inputs) to this .png/.svg.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Also run APF+MPC and plot both runs' inputs to this .png/.svg.
        #[arg(long)]
        compare: Option<PathBuf>,
    },
    /// Show the headers of the cached value functions in DIR.
    Info {
        /// The value-function cache (`ecam hj build --out`).
        #[arg(long, default_value = DEFAULT_CACHE)]
        dir: PathBuf,
    },
    /// Solve Air3D (hj_reachability's `Air3d` defaults, capture radius 5) and write the value
    /// function in the cache format (for the comparison with hj_reachability).
    Air3d {
        /// Nodes per dimension over [−6,20]×[−10,10]×[−π,π).
        #[arg(long, value_delimiter = ',', default_value = "51,40,50")]
        n: Vec<usize>,
        /// Time horizon T (s) of the backward reachable tube.
        #[arg(long, default_value_t = 1.0)]
        horizon: f64,
        /// hj_reachability accuracy preset: low, medium or very_high.
        #[arg(long, default_value = "very_high")]
        accuracy: String,
        /// The value function's file (the cache format, .hjv).
        #[arg(long)]
        out: PathBuf,
    },
    /// Time our solver per time step on a grid (JSON on stdout; used by tools/bench_hj.py).
    Bench {
        /// relative6d or road4d.
        #[arg(long)]
        kind: String,
        /// Nodes per dimension.
        #[arg(long, value_delimiter = ',')]
        n: Vec<usize>,
        /// low, medium or very_high.
        #[arg(long, default_value = "low")]
        accuracy: String,
        /// Time steps to time.
        #[arg(long, default_value_t = 3)]
        steps: usize,
    },
}

fn settings_for_scheme(s: &str) -> Result<Settings> {
    let acc = match s {
        "first" => "low",
        "eno2" => "medium",
        "weno5" => "very_high",
        o => bail!("--scheme {o}: expected first, eno2 or weno5"),
    };
    Ok(Settings::with_accuracy(acc)?)
}

fn parse_n(s: &str, want: usize, flag: &str) -> Result<Vec<usize>> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{flag} {s}"))?;
    if v.len() != want {
        bail!("{flag} {s}: expected {want} node counts");
    }
    Ok(v)
}

fn grids(args: &[String]) -> Result<(Grid, Grid)> {
    let mut g6 = Relative6d::paper_grid();
    let mut g4 = Road4d::paper_grid();
    for a in args {
        match a.as_str() {
            "full" => {}
            "reduced" => {
                g6 = Relative6d::grid_with(&[11, 15, 7, 7, 7, 7]);
                g4 = Road4d::grid_with(&[21, 21, 11, 21]);
            }
            o if o.starts_with("6d=") => g6 = Relative6d::grid_with(&parse_n(&o[3..], 6, "--grid 6d=")?),
            o if o.starts_with("4d=") => g4 = Road4d::grid_with(&parse_n(&o[3..], 4, "--grid 4d=")?),
            o => bail!("--grid {o}: expected full, reduced, 6d=n,n,n,n,n,n or 4d=n,n,n,n"),
        }
    }
    for g in [&g6, &g4] {
        Grid::new(g.lo.clone(), g.hi.clone(), g.n.clone(), g.periodic.clone()).context("--grid")?;
    }
    Ok((g6, g4))
}

/// Check an optional plot output before anything runs.
fn check_plot(flag: &str, p: Option<&PathBuf>, inputs: &[PathBuf]) -> Result<()> {
    if let Some(p) = p {
        plot::check_extension(flag, p)?;
        check_file(flag, p, inputs)?;
    }
    Ok(())
}

pub fn run(cmd: HjCmd) -> Result<()> {
    match cmd {
        HjCmd::Build {
            grid,
            horizon,
            scheme,
            only,
            out,
            quiet,
        } => {
            if !(horizon > 0.0 && horizon.is_finite()) {
                bail!("--horizon {horizon}: must be a positive number of seconds");
            }
            let settings = settings_for_scheme(&scheme)?;
            let (g6, g4) = grids(&grid)?;
            if let Some(o) = &only {
                if let Some(bad) = o.iter().find(|s| !KINDS.iter().any(|k| k.file_stem() == s.as_str())) {
                    bail!("--only {bad}: expected relative6d, road4d-half_plane or road4d-corner");
                }
            }
            for kind in KINDS {
                check_file("--out", &cache_path(&out, kind), &[])?;
            }
            for kind in KINDS {
                if let Some(o) = &only {
                    if !o.iter().any(|s| s == kind.file_stem()) {
                        continue;
                    }
                }
                let g = if kind == Kind::Relative6d { g6.clone() } else { g4.clone() };
                let spec = spec_of(kind, g, settings.clone(), horizon);
                let pb = ecam_batch::progress_bar(!quiet, 1, "steps");
                pb.set_message(format!("{} {}", kind.file_stem(), spec.grid.shape_string()));
                let (v, info) = build(&spec, &mut |k, n| {
                    pb.set_length(n as u64);
                    pb.set_position(k as u64);
                })?;
                pb.finish_and_clear();
                let p = cache_path(&out, kind);
                cache::write(&p, &spec, &info, &v)?;
                say!(
                    "{}: {} grid ({} nodes), T = {horizon} s, {} steps of {:.4} s, {:.1} s ({:.3} s/step) → {} [hash {}]",
                    kind.file_stem(),
                    spec.grid.shape_string(),
                    spec.grid.len(),
                    info.steps,
                    info.dt,
                    info.seconds,
                    info.seconds / info.steps.max(1) as f64,
                    p.display(),
                    spec.hash()
                );
            }
            Ok(())
        }
        HjCmd::Run {
            pick,
            cache,
            plot,
            compare,
        } => {
            let c = pick.load()?.with_model(ModelKind::Unicycle);
            let inputs = [c.source.clone(), ecam_study::plan::road_file(&c)];
            check_plot("--plot", plot.as_ref(), &inputs)?;
            check_plot("--compare", compare.as_ref(), &inputs)?;
            if !c.file.cooperative.is_empty() {
                say!(
                    "note: the HJ controller controls one ego; the file's cooperative vehicles {:?} drive as the file scripts them (as ecam run --no-cooperative; so does --compare's APF+MPC run)",
                    c.file.cooperative
                );
            }
            let run = Policies::hj(&cache)?.run(&c)?;
            let switches = run.samples.windows(2).filter(|w| w[0].u[0] != w[1].u[0]).count();
            say!(
                "{} (HJ): {} — {} steps, yaw-rate input switched {switches} times",
                c.name,
                crate::run::by_both_rules(&c, &run.outcome, &run.strict),
                run.samples.len()
            );
            if let Some(p) = &plot {
                plot::plot_run(p, &c, &run)?;
                say!("wrote {}", p.display());
            }
            if let Some(p) = &compare {
                let mpc = Policies::Mpc.run(&c)?;
                say!("{} (APF+MPC): {}", c.name, crate::run::by_both_rules(&c, &mpc.outcome, &mpc.strict));
                plot::plot_inputs_compare(
                    p,
                    &format!("{}: inputs, HJ vs APF+MPC", c.name),
                    &c,
                    &[("HJ", &run), ("APF+MPC", &mpc)],
                )?;
                say!("wrote {}", p.display());
            }
            Ok(())
        }
        HjCmd::Info { dir } => {
            let mut unread = 0;
            for kind in KINDS {
                let p = cache_path(&dir, kind);
                match cache::read_header(&p) {
                    Ok(h) => say!("{}: {}", p.display(), serde_json::to_string(&h)?),
                    Err(e) => {
                        say!("{e}");
                        unread += 1;
                    }
                }
            }
            if unread > 0 {
                bail!(
                    "{}: {unread} of the {} value functions cannot be read (above)",
                    dir.display(),
                    KINDS.len()
                );
            }
            Ok(())
        }
        HjCmd::Air3d { n, horizon, accuracy, out } => {
            if n.len() != 3 {
                bail!("--n {n:?}: expected 3 node counts");
            }
            check_file("--out", &out, &[])?;
            let pi = std::f64::consts::PI;
            let grid = Grid::new(vec![-6.0, -10.0, -pi], vec![20.0, 10.0, pi], n, vec![false, false, true])?;
            let spec = Spec {
                kind: Kind::Air3d,
                grid,
                ego_inputs: InputBox {
                    r_max: 1.0,
                    a_min: 0.0,
                    a_max: 0.0,
                },
                obstacle_inputs: None,
                ego_size: [0.0, 0.0],
                obstacle_size: None,
                settings: Settings::with_accuracy(&accuracy).context("--accuracy")?,
                horizon,
            };
            let (v, info) = build(&spec, &mut |_, _| {})?;
            cache::write(&out, &spec, &info, &v)?;
            say!(
                "{{\"steps\": {}, \"dt\": {}, \"seconds\": {}, \"out\": {:?}}}",
                info.steps,
                info.dt,
                info.seconds,
                out.display().to_string()
            );
            Ok(())
        }
        HjCmd::Bench { kind, n, accuracy, steps } => {
            let (k, grid) = match kind.as_str() {
                "relative6d" if n.len() == 6 => (Kind::Relative6d, Relative6d::grid_with(&n)),
                "road4d" if n.len() == 4 => (Kind::RoadHalfPlane, Road4d::grid_with(&n)),
                o => bail!("--kind {o} with --n {n:?}: expected relative6d with 6 counts or road4d with 4"),
            };
            let settings = Settings::with_accuracy(&accuracy).context("--accuracy")?;
            let spec = spec_of(k, grid.clone(), settings.clone(), 1.0);
            let g = spec.initial();
            let t = match k {
                Kind::Relative6d => {
                    let d = Relative6d::new(&grid, ego_box(), ego_box());
                    time_steps(grid, &d, settings, g, steps)?
                }
                _ => {
                    let d = Road4d::new(&grid, ego_box());
                    time_steps(grid, &d, settings, g, steps)?
                }
            };
            say!(
                "{{\"kind\": {kind:?}, \"points\": {}, \"accuracy\": {accuracy:?}, \"steps\": {steps}, \"dt\": {}, \"sec_per_step\": {}, \"threads\": {}}}",
                spec.grid.len(),
                t.1,
                t.0,
                rayon::current_num_threads()
            );
            Ok(())
        }
    }
}

fn time_steps<D: ecam_hj::Dynamics>(grid: Grid, d: &D, s: Settings, g: Vec<f32>, steps: usize) -> Result<(f64, f64)> {
    let mut solver = ecam_hj::Solver::new(grid, d, s, g)?;
    let dt = solver.dt();
    // one warm-up step (first touch of the work buffers), as hj_reachability gets its JIT call
    solver.step(dt);
    let t0 = std::time::Instant::now();
    for _ in 0..steps.max(1) {
        solver.step(dt);
    }
    Ok((t0.elapsed().as_secs_f64() / steps.max(1) as f64, dt))
}
