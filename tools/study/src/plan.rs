//! What a campaign runs: the scenarios, models, protection modes and controller ([`Plan`]),
//! and the closed-loop runs it expands into ([`Job`]).

use crate::error::StudyError;
use ecam_batch::ProgressBar;
use ecam_core::model::ModelKind;
use ecam_core::mpc::QpBackend;
use ecam_core::scenario::{self, Case, Profile, Protection};
use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

pub use crate::paper::SCENARIOS;

/// Which controller a campaign runs on the cases.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ControllerKind {
    /// APF+MPC (ecam's controller; both protection modes).
    #[default]
    Mpc,
    /// HJ reachability with system decomposition (baseline; `ecam hj build` first; docs/hj.md).
    Hj,
    /// GA+APF: NSGA-II tunes the potential's weights and Q per case (docs/ga.md).
    Ga,
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ControllerKind::Mpc => "mpc",
            ControllerKind::Hj => "hj",
            ControllerKind::Ga => "ga",
        })
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = StudyError;
    fn from_str(s: &str) -> Result<Self, StudyError> {
        match s {
            "mpc" => Ok(ControllerKind::Mpc),
            "hj" => Ok(ControllerKind::Hj),
            "ga" => Ok(ControllerKind::Ga),
            o => Err(StudyError::invalid(format!("--controller {o}"), "expected mpc, hj or ga")),
        }
    }
}

/// What to run. [`Plan::default`] is the paper's study: every scenario, both models, both
/// protection modes, APF+MPC, one job per core.
#[derive(Clone, Debug)]
pub struct Plan {
    pub controller: ControllerKind,
    /// Where `ecam hj build` cached the value functions (`--controller hj`).
    pub hj_cache: PathBuf,
    /// The networks folder holding the scenario files.
    pub networks: PathBuf,
    pub models: Vec<ModelKind>,
    pub protections: Vec<Protection>,
    /// The scenarios by id: the paper's 1..=8 under `networks`, or with `files` 1..=n.
    pub scenarios: Vec<u32>,
    /// A study of one's own scenario files instead of the paper's (`--file`): scenario i (from
    /// 1) is the i-th file ([`Plan::with_files`]). Empty: the paper's scenarios.
    pub files: Vec<PathBuf>,
    /// Driver charge when protection is on (None: the scenario file's, 3 C).
    pub q_on: Option<f64>,
    /// Parallel jobs (1 ..= [`ecam_batch::max_jobs`]).
    pub jobs: usize,
    /// Show a progress bar.
    pub progress: bool,
    /// Numeric overrides of scenario fields (`--set mpc.penalty_weight=10`).
    pub overrides: Vec<(String, f64)>,
    /// QP backend overriding the files' (`--qp`).
    pub qp: Option<QpBackend>,
    /// Monte Carlo: cases drawn from the scenarios' `[sample]` ranges instead of their grids
    /// (`--sample N --seed S`; [`crate::sample`]).
    pub sample: Option<Sampling>,
    /// A parameter profile set on every case (`--profile paper`).
    pub profile: Option<Profile>,
    /// Run a file's `cooperative` vehicles as egos of one MPC with the scenario's ego (each
    /// case a cooperative run of K egos, paper Case IV); false (`--no-cooperative`): the ego
    /// alone, those vehicles driven as the file scripts them.
    pub cooperative: bool,
    /// Once set (`ecam campaign` sets it on SIGINT and SIGTERM), no new run starts: a
    /// campaign keeps the runs that ended ([`Interruption`]), `ecam bound`'s search the cases
    /// searched, a campaign's bound stops with [`StudyError::Interrupted`]. Never set by
    /// default.
    pub interrupt: ecam_batch::Interrupt,
}

impl Default for Plan {
    fn default() -> Self {
        Plan {
            controller: ControllerKind::Mpc,
            hj_cache: ecam_hj::set::DEFAULT_CACHE.into(),
            networks: "networks".into(),
            models: vec![ModelKind::Unicycle, ModelKind::Bicycle],
            protections: vec![Protection::On, Protection::Off],
            scenarios: SCENARIOS.iter().map(|(id, _)| *id).collect(),
            files: vec![],
            q_on: None,
            jobs: ecam_batch::cores(),
            progress: false,
            overrides: vec![],
            qp: None,
            sample: None,
            profile: None,
            cooperative: true,
            interrupt: ecam_batch::Interrupt::default(),
        }
    }
}

/// The most cases per scenario a sampled campaign may ask for.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Monte Carlo: how many cases per scenario, drawn from which seed ([`crate::sample`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Sampling {
    pub n: usize,
    pub seed: u64,
}

impl Sampling {
    /// `n` between 1 and [`MAX_SAMPLES`]; the error names `--sample`.
    pub fn check(&self) -> Result<(), StudyError> {
        if self.n == 0 || self.n > MAX_SAMPLES {
            return Err(StudyError::invalid(
                format!("--sample {}", self.n),
                format!("must be between 1 and {MAX_SAMPLES} cases per scenario"),
            ));
        }
        Ok(())
    }
}

/// One closed-loop run of a campaign: a case of a scenario, set to its model, protection and
/// charge.
#[derive(Clone, Debug)]
pub struct Job {
    pub scenario: u32,
    pub case: Case,
    /// The seed of a sampled case (its grid index is then its index in the sample).
    pub sample_seed: Option<u64>,
    /// The case's `cooperative` vehicles run as egos of one MPC with its ego (it has some and
    /// the plan is [`Plan::cooperative`]).
    pub cooperative: bool,
}

/// Whether a plan that is [`Plan::cooperative`] or not runs `case` with several egos (its file
/// names `cooperative` vehicles).
pub fn runs_egos(cooperative: bool, case: &Case) -> bool {
    cooperative && !case.file.cooperative.is_empty()
}

impl Job {
    /// The job of `case` of `scenario` in a plan that is [`Plan::cooperative`] or not.
    pub fn new(scenario: u32, case: Case, sample_seed: Option<u64>, cooperative: bool) -> Job {
        Job {
            scenario,
            cooperative: runs_egos(cooperative, &case),
            case,
            sample_seed,
        }
    }

    /// The command that replays this run on its own with APF+MPC.
    pub fn replay(&self) -> String {
        replay_command(&self.case, self.sample_seed, self.cooperative)
    }
}

/// The flag of `ecam run` and the study commands that controls the ego alone in a case with
/// `cooperative` vehicles.
pub const NO_COOPERATIVE: &str = "--no-cooperative";

impl Plan {
    /// `f` over `items` on the plan's jobs, advancing `bar`, starting none once
    /// [`Plan::interrupt`] is set: the results of the items that ran, in the items' order, and
    /// what the interrupt left undone (None when every item ran).
    pub(crate) fn par_map<T: Sync, R: Send>(
        &self,
        items: &[T],
        bar: &ProgressBar,
        f: impl Fn(&T) -> R + Sync + Send,
    ) -> Result<(Vec<R>, Option<Interruption>), StudyError> {
        let out = ecam_batch::par_map_until(self.jobs, items, bar, &self.interrupt, f)?;
        let ran: Vec<R> = out.into_iter().flatten().collect();
        let undone = Interruption::of(&self.interrupt, items.len() - ran.len());
        Ok((ran, undone))
    }
}

/// What a signal left undone ([`Plan::interrupt`]; a campaign's `interrupted`), or the runs
/// that records merged from elsewhere did not cover ([`crate::campaign::merge`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interruption {
    /// "SIGINT" or "SIGTERM"; [`MISSING_RECORDS`] when no signal stopped the runs but some
    /// had no record.
    pub signal: String,
    /// How many of the plan's runs did not start: those absent from `cases`.
    pub not_run: usize,
}

/// The [`Interruption::signal`] of a campaign merged from records that do not cover every run
/// of its plan: "Interrupted by missing records: 3 of the 24 runs did not run".
pub const MISSING_RECORDS: &str = "missing records";

impl Interruption {
    /// What `interrupt` left undone: `not_run` items, when it is set and some did not run.
    pub fn of(interrupt: &ecam_batch::Interrupt, not_run: usize) -> Option<Interruption> {
        interrupt.signal().filter(|_| not_run > 0).map(|signal| Interruption {
            signal: signal.into(),
            not_run,
        })
    }

    /// "SIGINT: 578 of the 768 runs did not run", when `ran` of `what` ("runs", "sampled
    /// runs", "GA+APF cases") did.
    pub fn what_ran(&self, ran: usize, what: &str) -> String {
        format!("{}: {} of the {} {what} did not run", self.signal, self.not_run, self.not_run + ran)
    }
}

/// The error for a list with a repeated or no entry: `--scenarios 1,1` would count scenario 1
/// twice in the text and once in the JSON.
fn check_list<T: Ord + fmt::Display>(flag: &str, items: &[T]) -> Result<(), StudyError> {
    let shown = || items.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
    if items.is_empty() {
        return Err(StudyError::invalid(format!("{flag} (empty)"), "needs at least one value"));
    }
    let mut seen = BTreeSet::new();
    for x in items {
        if !seen.insert(x) {
            return Err(StudyError::invalid(format!("{flag} {}", shown()), format!("{x} is listed twice")));
        }
    }
    Ok(())
}

/// A driver charge: finite and >= 0 (the error names `--q`).
pub fn check_charge(q: f64) -> Result<f64, StudyError> {
    if q >= 0.0 && q.is_finite() {
        Ok(q)
    } else {
        Err(StudyError::invalid(format!("--q {q}"), "must be a finite charge >= 0"))
    }
}

impl Plan {
    /// The plan over one's own scenario files (scenario i is the i-th), instead of the paper's.
    pub fn with_files(self, files: Vec<PathBuf>) -> Plan {
        Plan {
            scenarios: (1..=files.len() as u32).collect(),
            files,
            ..self
        }
    }

    /// Whether the study is the paper's (its scenarios, compared with its published rates).
    pub fn is_paper(&self) -> bool {
        self.files.is_empty()
    }

    /// The scenario file of scenario `id`.
    pub fn scenario_file(&self, id: u32) -> Result<PathBuf, StudyError> {
        scenario_file(&self.networks, &self.files, id)
    }

    /// Check every setting before anything runs.
    pub fn validate(&self) -> Result<(), StudyError> {
        ecam_batch::check_jobs(self.jobs)?;
        check_list("--scenarios", &self.scenarios)?;
        if let Some((i, earlier)) = crate::output::first_repeat(&self.files) {
            return Err(StudyError::invalid(
                format!("--file {}", self.files[i].display()),
                format!(
                    "the same file as --file {}: each file is listed once",
                    self.files[earlier].display()
                ),
            ));
        }
        for id in &self.scenarios {
            crate::sample::check_sample_table(&self.scenario_file(*id)?, &self.overrides)?;
        }
        let models: Vec<String> = self.models.iter().map(|m| m.to_string()).collect();
        check_list("--model", &models)?;
        let protections: Vec<String> = self.protections.iter().map(|p| p.to_string()).collect();
        check_list("--protection", &protections)?;
        if let Some(q) = self.q_on {
            check_charge(q)?;
            if self.controller != ControllerKind::Ga && !self.protections.contains(&Protection::On) {
                return Err(StudyError::invalid(
                    format!("--q {q} with --protection off"),
                    "the driver's charge is 0 without protection: --q sets it for protection on",
                ));
            }
        }
        if let Some(s) = self.sample {
            s.check()?;
        }
        if self.controller == ControllerKind::Hj && self.models.contains(&ModelKind::Bicycle) {
            let given = if self.models.len() > 1 { "both" } else { "bicycle" };
            return Err(StudyError::invalid(
                format!("--controller hj with --model {given}"),
                "the HJ baseline controls the unicycle model only (the paper's comparison): give --model unicycle",
            ));
        }
        Ok(())
    }

    /// Every case of the plan's scenarios (in the file's model and protection), with the
    /// overrides and the QP backend applied.
    pub fn cases(&self) -> Result<Vec<(u32, Case)>, StudyError> {
        let mut cases = load_cases(&self.networks, &self.files, &self.scenarios, &self.overrides)?;
        if let Some((_, c)) = cases
            .iter()
            .find(|(_, c)| self.controller != ControllerKind::Mpc && runs_egos(self.cooperative, c))
        {
            return Err(StudyError::invalid(
                format!("--controller {} with {}", self.controller, c.source.display()),
                format!("its `cooperative` vehicles make each case a cooperative run, and only APF+MPC controls several egos: add {NO_COOPERATIVE} (the ego alone, those vehicles driven as the file scripts them)"),
            ));
        }
        for (_, c) in cases.iter_mut() {
            self.set_profile_and_qp(c)?;
        }
        Ok(cases)
    }

    /// The case in model `m` and protection `p`, with the plan's charge (`--q`) if it has one.
    pub fn with_config(&self, c: Case, m: ModelKind, p: Protection) -> Case {
        let mut case = c.with_model(m).with_protection(p);
        if let Some(q) = self.q_on {
            case.file.protection_q = q;
        }
        case
    }

    /// Set the plan's profile and QP backend on a case of its scenarios (a grid case or a
    /// sampled one).
    pub fn set_profile_and_qp(&self, c: &mut Case) -> Result<(), StudyError> {
        if let Some(p) = &self.profile {
            p.apply(c)?;
        }
        if let Some(qp) = self.qp {
            c.file.mpc.qp = qp;
        }
        Ok(())
    }

    /// The runs of the plan, model by model, protection by protection, then scenario and case.
    pub fn jobs(&self) -> Result<Vec<Job>, StudyError> {
        self.validate()?;
        let base = self.cases()?;
        let mut jobs = vec![];
        for &m in &self.models {
            for &p in &self.protections {
                for (id, c) in &base {
                    jobs.push(Job::new(*id, self.with_config(c.clone(), m, p), None, self.cooperative));
                }
            }
        }
        Ok(jobs)
    }

    /// The files the plan reads (scenario and road files, its profile's, and the HJ cache with
    /// `--controller hj`): no output may overwrite one of them.
    pub fn input_files(&self) -> Result<Vec<PathBuf>, StudyError> {
        let mut files = BTreeSet::new();
        for (_, c) in load_cases(&self.networks, &self.files, &self.scenarios, &[])? {
            files.insert(road_file(&c));
            files.insert(c.source);
        }
        if let Some(p) = &self.profile {
            files.insert(Profile::path(&self.networks, &p.name));
        }
        if self.controller == ControllerKind::Hj {
            for kind in ecam_hj::set::KINDS {
                files.insert(ecam_hj::set::cache_path(&self.hj_cache, kind));
            }
        }
        Ok(files.into_iter().collect())
    }
}

/// The road file a case was read with.
pub fn road_file(case: &Case) -> PathBuf {
    case.source.parent().unwrap_or(Path::new("")).join(&case.file.road)
}

/// "the paper's scenarios", or the scenario files of a study of one's own, for messages.
pub fn scenarios_named(files: &[PathBuf]) -> String {
    match files {
        [] => "the paper's scenarios".to_string(),
        f => f.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
    }
}

/// The scenario file of scenario `id` under `networks`.
pub fn scenario_path(networks: &Path, id: u32) -> Result<PathBuf, StudyError> {
    let (_, rel) = SCENARIOS
        .iter()
        .find(|(i, _)| *i == id)
        .ok_or_else(|| StudyError::invalid(format!("--scenarios {id}"), "no such scenario (expected 1..=8)"))?;
    Ok(networks.join(rel))
}

/// The scenario file of scenario `id`: the `id`-th of `files`, or without files the paper's
/// scenario `id` under `networks`.
pub fn scenario_file(networks: &Path, files: &[PathBuf], id: u32) -> Result<PathBuf, StudyError> {
    if files.is_empty() {
        return scenario_path(networks, id);
    }
    files.get((id as usize).wrapping_sub(1)).cloned().ok_or_else(|| {
        StudyError::invalid(
            format!("--scenarios {id}"),
            format!("no such scenario (expected 1..={}, one per --file)", files.len()),
        )
    })
}

/// Every case of the scenarios `ids` ([`scenario_file`]), with numeric overrides (`--set`).
pub fn load_cases(networks: &Path, files: &[PathBuf], ids: &[u32], overrides: &[(String, f64)]) -> Result<Vec<(u32, Case)>, StudyError> {
    let mut out = vec![];
    for &id in ids {
        let path = scenario_file(networks, files, id)?;
        let cases = scenario::load_with(&path, overrides)?;
        out.extend(cases.into_iter().map(|c| (id, c)));
    }
    Ok(out)
}

/// The `ecam run` command that replays a case on its own (its grid index, or its index in the
/// sample of seed `sample_seed`, model, protection, the charge with protection on and the QP
/// backend (always: they may differ from the file's), the overrides it was loaded with, its
/// profile, and [`NO_COOPERATIVE`]
/// when the case has `cooperative` vehicles and the run is not `cooperative`).
pub fn replay_command(case: &Case, sample_seed: Option<u64>, cooperative: bool) -> String {
    let mut s = format!("ecam run {}", case_pick(case, sample_seed));
    s += &format!(" --model {} --protection {}", case.file.model, case.file.protection);
    // the charge and the QP backend always: the file's own may differ from what the run used
    if case.file.protection == Protection::On {
        s += &format!(" --q {}", ecam_core::limits::num(case.file.protection_q));
    }
    s += &format!(" --qp {}", format!("{:?}", case.file.mpc.qp).to_lowercase());
    s += &case_settings(case);
    if !cooperative && !case.file.cooperative.is_empty() {
        s += &format!(" {NO_COOPERATIVE}");
    }
    s
}

/// The scenario file and the case of it (`--case I`, or `--sample-case I --seed S` for a case
/// drawn from the sample of seed `sample_seed`), as `ecam run` and `ecam hj run` take them.
pub fn case_pick(case: &Case, sample_seed: Option<u64>) -> String {
    let mut s = case.source.display().to_string();
    match (case.grid_index, sample_seed) {
        (Some(i), Some(seed)) => s += &format!(" --sample-case {i} --seed {seed}"),
        (Some(i), None) => s += &format!(" --case {i}"),
        (None, _) => {}
    }
    s
}

/// The `--set` and `--profile` flags of a replay command (its [`case_settings`], without
/// [`NO_COOPERATIVE`]; "" for none): what a baseline or a bound must share with the campaign
/// it is compared with.
pub fn replay_settings(replay: &str) -> &str {
    let tail = replay.strip_suffix(NO_COOPERATIVE).unwrap_or(replay).trim_end();
    let at = [" --set ", " --profile "].iter().filter_map(|f| tail.find(f)).min();
    at.map_or("", |i| tail[i..].trim_start())
}

/// `settings` as an error message names them.
pub fn settings_named(settings: &str) -> String {
    if settings.is_empty() {
        "no --set or --profile".into()
    } else {
        format!("`{settings}`")
    }
}

/// The overrides a case was loaded with and its profile, as `--set` and `--profile` flags.
pub fn case_settings(case: &Case) -> String {
    let mut s = String::new();
    for (field, v) in &case.overrides {
        s += &format!(" --set {field}={}", ecam_core::limits::num(*v));
    }
    if let Some(p) = &case.profile {
        s += &format!(" --profile {p}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A replay's settings are its `--set` and `--profile` flags, whatever comes before them
    /// and without the trailing `--no-cooperative`; none: "".
    #[test]
    fn replay_settings_are_the_set_and_profile_flags() {
        let mpc = "ecam run a.toml --case 2 --model unicycle --protection on --q 3 --qp auto --set mpc.horizon=10 --profile paper --no-cooperative";
        assert_eq!(replay_settings(mpc), "--set mpc.horizon=10 --profile paper");
        assert_eq!(replay_settings("ecam hj run a.toml --case 2 --profile paper"), "--profile paper");
        assert_eq!(
            replay_settings("ecam run a.toml --case 2 --model bicycle --protection off --qp auto"),
            ""
        );
        assert_eq!(settings_named(""), "no --set or --profile");
    }
}
