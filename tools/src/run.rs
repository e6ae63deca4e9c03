//! `ecam run` (one case closed-loop: the outcome, its JSON and a plot; with `cooperative`
//! vehicles the K egos of one MPC) and `ecam field` (the potential field of a scene).

use crate::terminal::say;
use anyhow::{bail, Context, Result};
use ecam_core::model::ModelKind;
use ecam_core::mpc::QpBackend;
use ecam_core::scenario::{self, Case, Profile, Protection};
use ecam_core::sim::Outcome;
use ecam_study::output::{check_file, write_json};
use ecam_study::plan::{check_charge, road_file};
use ecam_study::plot;
use ecam_study::run_doc::RunJson;
use ecam_study::stats::SolveTimes;
use std::path::{Path, PathBuf};

/// The longest time `ecam field --t` advances the obstacles by (s).
const FIELD_T_MAX: f64 = 3600.0;

/// Which case of which scenario file, with which settings: the flags `ecam run` and `ecam hj
/// run` share, so that a campaign's replay command picks its run's case as the campaign did.
#[derive(clap::Args, Debug)]
pub struct CaseArgs {
    /// Scenario file (TOML): one case, or a grid (then --case picks one).
    pub file: PathBuf,
    /// Which case of a grid file (0-based).
    #[arg(long, default_value_t = 0)]
    pub case: usize,
    /// Case I of the Monte Carlo sample of --seed instead (`ecam campaign --sample`: drawn from
    /// the file's [sample] ranges).
    #[arg(long, value_name = "I", conflicts_with = "case")]
    pub sample_case: Option<usize>,
    /// The seed of --sample-case.
    #[arg(long, default_value_t = 0, requires = "sample_case")]
    pub seed: u64,
    /// A parameter profile set on the case: NAME reads profiles/NAME.toml of the networks
    /// folder holding FILE (the nearest folder above it with a profiles/ folder; else
    /// ./networks), so that a campaign's replay finds the campaign's profile (`paper`: fitted
    /// to the paper's case outcomes, docs/scenarios.md).
    #[arg(long, value_name = "NAME")]
    pub profile: Option<String>,
    /// Override a numeric scenario field, e.g. --set mpc.horizon=30 (a switch takes 0 or 1;
    /// repeatable; dotted paths as in scenario grids; applied to the file before its grid or
    /// sample, as `ecam campaign --set` does, so a campaign's replay command reproduces its run).
    #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = ecam_core::scenario::parse_override)]
    pub set: Vec<(String, f64)>,
}

impl CaseArgs {
    /// The case: the file's case --case (or its sample's --sample-case), with the overrides
    /// and the profile.
    pub fn load(&self) -> Result<Case> {
        let mut c = match self.sample_case {
            None => pick(&self.file, self.case, &self.set)?,
            Some(i) => ecam_study::sample::sampled_case(&self.file, self.seed, i, &self.set)?,
        };
        if let Some(name) = &self.profile {
            Profile::named(&networks_of(&self.file), name)?.apply(&mut c)?;
        }
        Ok(c)
    }

    /// The seed of the sample the case was drawn from, if it was.
    pub fn sample_seed(&self) -> Option<u64> {
        self.sample_case.map(|_| self.seed)
    }
}

/// The networks folder holding the scenario file `file`: the nearest folder above it with a
/// `profiles` folder, else ./networks (a file of one's own outside any networks folder).
fn networks_of(file: &Path) -> PathBuf {
    file.ancestors()
        .skip(1)
        .find(|d| d.join("profiles").is_dir())
        .map_or_else(|| PathBuf::from("networks"), Path::to_path_buf)
}

/// The flags of `ecam run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub pick: CaseArgs,
    /// Vehicle model, overriding the file's.
    #[arg(long)]
    pub model: Option<ModelKind>,
    /// Driver protection (point charge at the driver's seat), overriding the file's.
    #[arg(long)]
    pub protection: Option<Protection>,
    /// QP backend of the SQP: auto (default: boxqp up to 64 condensed variables, i.e. N ≤ 32,
    /// riccati above), riccati (interior point on the stage-wise QP, O(N)), boxqp (dense
    /// active set on the condensed QP, O(N³)) or clarabel (condensed).
    #[arg(long)]
    pub qp: Option<QpBackend>,
    /// Driver's point charge Q (C) when protection is on (default: the file's, 3 C).
    #[arg(long)]
    pub q: Option<f64>,
    /// Write the trajectory, inputs and solver statistics as JSON (not over an input file).
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    /// Plot the footprints over time and the inputs over time (.svg or .png).
    #[arg(long, value_name = "OUT.svg")]
    pub plot: Option<PathBuf>,
    /// In a case with `cooperative` vehicles (which are run as egos of one shared MPC, paper
    /// Case IV), control the ego alone: those vehicles drive on with their file inputs.
    #[arg(long)]
    pub no_cooperative: bool,
}

/// Case `case` of a scenario file, with the overrides `set`.
fn pick(file: &Path, case: usize, set: &[(String, f64)]) -> Result<Case> {
    ecam_study::sample::check_sample_table(file, set)?;
    let mut cases = scenario::load_with(file, set)?;
    let n = cases.len();
    if case >= n {
        bail!("{}: --case {case} out of range: the file has {n} case(s)", file.display());
    }
    Ok(cases.swap_remove(case))
}

/// Check `ecam run`'s and `ecam field`'s outputs before the run: writable, with a plot
/// extension, and not the scenario or road file the case was read from.
fn check_outputs(case: &Case, json: Option<&Path>, plot_out: Option<&Path>) -> Result<()> {
    let inputs = [case.source.clone(), road_file(case)];
    if let (Some(j), Some(p)) = (json, plot_out) {
        ecam_study::output::check_apart(&[("--json", j), ("--plot", p)])?;
    }
    if let Some(p) = plot_out {
        plot::check_extension("--plot", p)?;
        check_file("--plot", p, &inputs)?;
    }
    if let Some(j) = json {
        check_file("--json", j, &inputs)?;
    }
    Ok(())
}

/// `ecam run`.
pub fn run(a: &RunArgs) -> Result<()> {
    let mut c = a.pick.load()?;
    check_outputs(&c, a.json.as_deref(), a.plot.as_deref())?;
    if let Some(m) = a.model {
        c = c.with_model(m);
    }
    if let Some(p) = a.protection {
        c = c.with_protection(p);
    }
    if let Some(b) = a.qp {
        c.file.mpc.qp = b;
    }
    if let Some(q) = a.q {
        if c.file.protection == Protection::Off {
            bail!("--q {q} with protection off: the driver's charge is 0 without protection (give --protection on)");
        }
        c.file.protection_q = check_charge(q)?;
    }
    if !c.file.cooperative.is_empty() && !a.no_cooperative {
        return run_cooperative(a, &c);
    }
    let run = c.run().with_context(|| a.pick.file.display().to_string())?;
    say!(
        "{} [{} model, protection {}]: {}; {}",
        c.name,
        c.file.model,
        c.file.protection,
        by_both_rules(&c, &run.outcome, &run.strict),
        steps(run.solve_times())
    );
    if let Some(j) = &a.json {
        write_json(j, &RunJson::of(&c, &run, a.pick.sample_seed()))?;
        say!("wrote {}", j.display());
    }
    if let Some(p) = &a.plot {
        plot::plot_run(p, &c, &run)?;
        say!("wrote {}", p.display());
    }
    Ok(())
}

/// The outcome by the paper's rule, and the strict rule's collision where that is another (a
/// success by the paper's rule can meet the road or an obstacle later).
pub fn by_both_rules(c: &Case, paper: &Outcome, strict: &Outcome) -> String {
    if paper == strict || !matches!(strict, Outcome::Collision { .. }) {
        return paper.summary();
    }
    format!(
        "{}; strict rule (every contact until t = {} s): {}",
        paper.summary(),
        ecam_core::limits::num(c.file.sim.strict_until),
        strict.summary()
    )
}

/// "N control steps, solve time median …" of a run's solve times (the run goes on until both
/// rules have decided).
fn steps(times: Vec<f64>) -> String {
    match SolveTimes::of(times) {
        Some(t) => format!("{} control steps, solve time {}", t.steps, t.summary()),
        None => "no control step (the run ended at t = 0)".into(),
    }
}

/// `ecam run` on a case with `cooperative` vehicles: the ego and those vehicles as the egos of
/// one MPC (`Case::run_cooperative`), an outcome line per ego.
fn run_cooperative(a: &RunArgs, c: &Case) -> Result<()> {
    let run = c.run_cooperative().with_context(|| a.pick.file.display().to_string())?;
    say!(
        "{} [{} model, protection {}, {} cooperating egos]: {}",
        c.name,
        c.file.model,
        c.file.protection,
        run.outcomes.len(),
        steps(run.solve_times())
    );
    for (e, (o, src)) in run.outcomes.iter().zip(&run.ego_sources).enumerate() {
        let who = match src {
            None => "the scenario's ego".to_string(),
            Some(i) => format!("obstacle {i} of the file"),
        };
        say!("  ego {e} ({who}): {}", by_both_rules(c, o, &run.strict[e]));
    }
    if let Some(j) = &a.json {
        write_json(j, &RunJson::of_cooperative(c, &run, a.pick.sample_seed()))?;
        say!("wrote {}", j.display());
    }
    if let Some(p) = &a.plot {
        plot::plot_coop(p, c, &run)?;
        say!("wrote {}", p.display());
    }
    Ok(())
}

/// `--extent x0,x1,y0,y1`: four finite numbers with x1 > x0 and y1 > y0.
pub fn parse_extent(s: &str) -> Result<[f64; 4]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{s:?}: expected four numbers x0,x1,y0,y1"))?;
    match v[..] {
        [x0, x1, y0, y1] if v.iter().all(|x| x.is_finite()) && x1 > x0 && y1 > y0 => Ok([x0, x1, y0, y1]),
        _ => bail!("{s:?}: expected x0,x1,y0,y1 (m), finite, with x1 > x0 and y1 > y0"),
    }
}

/// `ecam field`.
pub fn field(file: &Path, out: &Path, case: usize, t: f64, extent: Option<[f64; 4]>, cells: usize) -> Result<()> {
    if !(0.0..=FIELD_T_MAX).contains(&t) {
        bail!("--t {t:?}: must be a time from 0 to {FIELD_T_MAX} s");
    }
    if !(10..=4000).contains(&cells) {
        bail!("--cells {cells}: must be in 10..=4000");
    }
    let c = pick(file, case, &[])?;
    check_outputs(&c, None, Some(out))?;
    let mut obs = c.obstacles();
    if t > 0.0 {
        for o in obs.iter_mut() {
            o.advance(t, (t / 0.005).ceil() as usize);
        }
    }
    plot::plot_field(out, &c, &obs, extent, cells)?;
    say!("wrote {}", out.display());
    Ok(())
}
