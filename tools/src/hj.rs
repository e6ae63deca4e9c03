//! `ecam hj …`: build and cache the HJ value functions, the Air3D benchmark, solver timings,
//! and the HJ controller for `ecam campaign --controller hj` (docs/hj.md).

use crate::campaign::CaseResult;
use clap::Subcommand;
use ecam_core::model::Unicycle;
use ecam_core::scenario::Case;
use ecam_hj::cache;
use ecam_hj::controller::{HjController, ValueSet};
use ecam_hj::problems::{build, Kind, Spec};
use ecam_hj::systems::{InputBox, Relative6d, Road4d};
use ecam_hj::{Grid, Settings};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The default cache directory.
pub const DEFAULT_CACHE: &str = "target/hj-cache";
/// The default horizon (s); docs/hj.md explains the choice.
pub const DEFAULT_HORIZON: f64 = 1.0;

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
    /// Run one case closed-loop with the HJ controller (the paper's Figs. COMPHJ1–3): print the
    /// outcome, plot the trajectory and inputs, optionally beside the APF+MPC inputs.
    Run {
        /// Scenario file.
        file: PathBuf,
        /// Case index in the file's grid.
        #[arg(long, default_value_t = 0)]
        case: usize,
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
        #[arg(long, default_value = DEFAULT_CACHE)]
        dir: PathBuf,
    },
    /// Solve Air3D (hj_reachability's `Air3d` defaults, capture radius 5) and write the value
    /// function in the cache format (for the comparison with hj_reachability).
    Air3d {
        /// Nodes per dimension over [−6,20]×[−10,10]×[−π,π).
        #[arg(long, value_delimiter = ',', default_value = "51,40,50")]
        n: Vec<usize>,
        #[arg(long, default_value_t = 1.0)]
        horizon: f64,
        /// hj_reachability accuracy preset: low, medium or very_high.
        #[arg(long, default_value = "very_high")]
        accuracy: String,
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

fn ego_box() -> InputBox {
    InputBox::from_unicycle(&Unicycle::default())
}

/// The spec of one problem with the default physics (the unicycle's input box for both
/// vehicles, 4.5 m × 1.8 m rectangles).
pub fn spec_of(kind: Kind, grid: Grid, settings: Settings, horizon: f64) -> Spec {
    let rel = kind == Kind::Relative6d;
    Spec {
        kind,
        grid,
        ego_inputs: ego_box(),
        obstacle_inputs: rel.then(ego_box),
        ego_size: [4.5, 1.8],
        obstacle_size: rel.then_some([4.5, 1.8]),
        settings,
        horizon,
    }
}

fn settings_for_scheme(s: &str) -> Result<Settings, String> {
    let acc = match s {
        "first" => "low",
        "eno2" => "medium",
        "weno5" => "very_high",
        o => return Err(format!("--scheme {o}: expected first, eno2 or weno5")),
    };
    Settings::with_accuracy(acc)
}

fn parse_n(s: &str, want: usize, flag: &str) -> Result<Vec<usize>, String> {
    let v: Result<Vec<usize>, _> = s.split(',').map(|x| x.trim().parse::<usize>()).collect();
    let v = v.map_err(|e| format!("{flag} {s}: {e}"))?;
    if v.len() != want {
        return Err(format!("{flag} {s}: expected {want} node counts"));
    }
    Ok(v)
}

fn grids(args: &[String]) -> Result<(Grid, Grid), String> {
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
            o => return Err(format!("--grid {o}: expected full, reduced, 6d=n,n,n,n,n,n or 4d=n,n,n,n")),
        }
    }
    for g in [&g6, &g4] {
        Grid::new(g.lo.clone(), g.hi.clone(), g.n.clone(), g.periodic.clone()).map_err(|e| format!("--grid: {e}"))?;
    }
    Ok((g6, g4))
}

const KINDS: [Kind; 3] = [Kind::Relative6d, Kind::RoadHalfPlane, Kind::RoadCorner];

pub fn cache_path(dir: &Path, kind: Kind) -> PathBuf {
    dir.join(format!("{}.hjv", kind.file_stem()))
}

pub fn run(cmd: HjCmd) -> Result<(), String> {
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
                return Err(format!("--horizon {horizon}: must be a positive number of seconds"));
            }
            let settings = settings_for_scheme(&scheme)?;
            let (g6, g4) = grids(&grid)?;
            if let Some(o) = &only {
                if let Some(bad) = o.iter().find(|s| !KINDS.iter().any(|k| k.file_stem() == s.as_str())) {
                    return Err(format!("--only {bad}: expected relative6d, road4d-half_plane or road4d-corner"));
                }
            }
            for kind in KINDS {
                if let Some(o) = &only {
                    if !o.iter().any(|s| s == kind.file_stem()) {
                        continue;
                    }
                }
                let g = if kind == Kind::Relative6d { g6.clone() } else { g4.clone() };
                let spec = spec_of(kind, g, settings.clone(), horizon);
                let pb = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1) };
                pb.set_style(
                    ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps ({eta} left) {msg}")
                        .map_err(|e| e.to_string())?
                        .progress_chars("=> "),
                );
                pb.set_message(format!("{} {}", kind.file_stem(), spec.grid.shape_string()));
                let (v, info) = build(&spec, &mut |k, n| {
                    pb.set_length(n as u64);
                    pb.set_position(k as u64);
                })?;
                pb.finish_and_clear();
                let p = cache_path(&out, kind);
                cache::write(&p, &spec, &info, &v)?;
                println!(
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
            file,
            case,
            cache,
            plot,
            compare,
        } => {
            let mut cases = ecam_core::scenario::load(&file).map_err(|e| e.to_string())?;
            if case >= cases.len() {
                return Err(format!(
                    "{}: --case {case} out of range: the file has {} case(s)",
                    file.display(),
                    cases.len()
                ));
            }
            let c = cases.swap_remove(case);
            let set = load_set(&cache)?;
            let r = run_case(0, &c, true, &set)?;
            let run = r.run.ok_or("no run kept")?;
            let switches = run.samples.windows(2).filter(|w| w[0].u[0] != w[1].u[0]).count();
            println!(
                "{} (HJ): {} — {} steps, yaw-rate input switched {switches} times",
                c.name,
                run.outcome.summary(),
                run.samples.len()
            );
            if let Some(p) = &plot {
                crate::plot::plot_run(p, &c, &run).map_err(|e| format!("{}: {e}", p.display()))?;
                println!("wrote {}", p.display());
            }
            if let Some(p) = &compare {
                let mpc = c.run().map_err(|e| format!("{}: {e}", c.name))?;
                println!("{} (APF+MPC): {}", c.name, mpc.outcome.summary());
                crate::plot::plot_inputs_compare(
                    p,
                    &format!("{}: inputs, HJ vs APF+MPC", c.name),
                    &c,
                    &[("HJ", &run), ("APF+MPC", &mpc)],
                )
                .map_err(|e| format!("{}: {e}", p.display()))?;
                println!("wrote {}", p.display());
            }
            Ok(())
        }
        HjCmd::Info { dir } => {
            for kind in KINDS {
                let p = cache_path(&dir, kind);
                match cache::read_header(&p) {
                    Ok(h) => println!("{}: {}", p.display(), serde_json::to_string(&h).map_err(|e| e.to_string())?),
                    Err(e) => println!("{e}"),
                }
            }
            Ok(())
        }
        HjCmd::Air3d { n, horizon, accuracy, out } => {
            if n.len() != 3 {
                return Err(format!("--n {n:?}: expected 3 node counts"));
            }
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
                settings: Settings::with_accuracy(&accuracy).map_err(|e| format!("--accuracy: {e}"))?,
                horizon,
            };
            let (v, info) = build(&spec, &mut |_, _| {})?;
            cache::write(&out, &spec, &info, &v)?;
            println!(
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
                o => {
                    return Err(format!(
                        "--kind {o} with --n {n:?}: expected relative6d with 6 counts or road4d with 4"
                    ))
                }
            };
            let settings = Settings::with_accuracy(&accuracy).map_err(|e| format!("--accuracy: {e}"))?;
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
            println!(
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

fn time_steps<D: ecam_hj::Dynamics>(grid: Grid, d: &D, s: Settings, g: Vec<f32>, steps: usize) -> Result<(f64, f64), String> {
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

/// Load the cached value functions for the campaign. The grid, scheme and horizon are the
/// build's choice (read from the headers); the physics must be the cases' (checked per case).
pub fn load_set(dir: &Path) -> Result<Arc<ValueSet>, String> {
    let mut vals = vec![];
    for kind in KINDS {
        let p = cache_path(dir, kind);
        let h = cache::read_header(&p)?;
        let expected = spec_of(kind, h.spec.grid.clone(), h.spec.settings.clone(), h.spec.horizon);
        let (_, v) = cache::read(&p, &expected)?;
        vals.push(v);
    }
    let corner = vals.pop().ok_or("no corner value function")?;
    let half_plane = vals.pop().ok_or("no half-plane value function")?;
    let relative = vals.pop().ok_or("no relative value function")?;
    Ok(Arc::new(ValueSet {
        relative,
        half_plane,
        corner,
        ego_inputs: ego_box(),
    }))
}

/// Whether the cached physics fit the case (same input box and rectangles).
fn check_case(case: &Case) -> Result<(), String> {
    let u = &case.file.unicycle;
    let d = Unicycle::default();
    if u != &d {
        return Err(format!(
            "{}: unicycle input limits {u:?} differ from the cached value functions' {d:?}",
            case.source.display()
        ));
    }
    let b = case.body();
    if (b.length, b.width) != (4.5, 1.8) {
        return Err(format!(
            "{}: ego {} × {} m, the cache is for 4.5 × 1.8 m",
            case.source.display(),
            b.length,
            b.width
        ));
    }
    for (i, o) in case.file.obstacles.iter().enumerate() {
        if (o.length, o.width) != (4.5, 1.8) {
            return Err(format!(
                "{}: obstacle[{i}] {} × {} m, the cache is for 4.5 × 1.8 m",
                case.source.display(),
                o.length,
                o.width
            ));
        }
    }
    Ok(())
}

/// Run one case with the HJ controller.
pub fn run_case(id: u32, case: &Case, keep_run: bool, set: &Arc<ValueSet>) -> Result<CaseResult, String> {
    check_case(case)?;
    let mut ctrl = HjController::new(&case.model(), case.road.clone(), set.clone()).map_err(|e| format!("{}: {e}", case.name))?;
    let run = case.run_policy(&mut ctrl).map_err(|e| format!("{}: {e}", case.name))?;
    let mut r = crate::campaign::case_result(id, case, run, keep_run);
    r.replay = format!("ecam campaign --controller hj --model unicycle --protection on --scenarios {id}");
    Ok(r)
}
