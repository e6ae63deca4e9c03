//! Ranges of a scenario file (see `crate::limits`): its own fields, and those of the structs
//! it holds, each checked by its own `check`; where its road file may be; the table of every
//! range in docs/scenario-format.md.

use super::{EgoSpec, Grid, ObstacleSpec, ScenarioFile, ScheduleEntry};
use crate::limits::{self, Check, Checked, Rule};
use crate::scene::{check_obstacle_inputs, check_pose_speed, Road};
use std::path::{Path, PathBuf};

/// Longest scenario name (characters).
const NAME_MAX: usize = 200;

impl Checked for EgoSpec {
    fn check(&self, c: &mut Check) {
        check_pose_speed(c, "state", &self.state);
        self.body().check(c);
    }
}

impl Checked for ScheduleEntry {
    fn check(&self, c: &mut Check) {
        c.num("t", self.t, limits::TIME);
        check_obstacle_inputs(c, "inputs", &self.inputs);
    }
}

impl Checked for ObstacleSpec {
    fn check(&self, c: &mut Check) {
        self.obstacle().check(c);
        c.each("schedule", &self.schedule);
        c.rule(
            "schedule",
            self.schedule.windows(2).all(|w| w[0].t < w[1].t),
            || format!("t = {:?}", self.schedule.iter().map(|e| e.t).collect::<Vec<_>>()),
            || "entries must be in increasing order of t (each holds until the next)".into(),
        );
    }
}

/// Whether `t` is a whole number of control periods `dt` (up to rounding).
fn whole_periods(t: f64, dt: f64) -> bool {
    let k = t / dt;
    (k - k.round()).abs() <= 1e-6 * k.abs().max(1.0)
}

impl Checked for ScenarioFile {
    /// The file's fields and the structs it holds; not the grid (checked once, before its
    /// cases are made) and not where the road file is (checked when it is read).
    fn check(&self, c: &mut Check) {
        let name = self.name.trim();
        c.rule(
            "name",
            !name.is_empty() && name.chars().count() <= NAME_MAX,
            || format!("{:?}", self.name),
            || format!("must be 1 to {NAME_MAX} characters, not only spaces"),
        );
        c.num("protection_q", self.protection_q, limits::CHARGE);
        c.within("ego", &self.ego);
        c.each("obstacle", &self.obstacles);
        let n = self.obstacles.len();
        c.rule(
            "cooperative",
            self.cooperative_is_valid(),
            || format!("{:?} with {n} obstacles", self.cooperative),
            || "must list distinct indices of the file's obstacles (from 0)".into(),
        );
        c.within("mpc", &self.mpc);
        c.within("sim", &self.sim);
        if c.failed() {
            return;
        }
        // the loop acts, and ends, at the start of a control period: other times would be
        // moved to the next one without a word
        let dt = self.mpc.dt;
        let period =
            || "must be a whole number of control periods mpc.dt (inputs change, and a run ends, only at a period's start)".to_string();
        c.each_with("obstacle", &self.obstacles, |c, label, o| {
            c.each_with(&format!("{label}.schedule"), &o.schedule, |c, l, e| {
                c.rule(&format!("{l}.t"), whole_periods(e.t, dt), || limits::num(e.t), period)
            })
        });
        let sim = &self.sim;
        c.rule("sim.t_max", whole_periods(sim.t_max, dt), || limits::num(sim.t_max), period);
        c.rule(
            "sim.strict_until",
            whole_periods(sim.strict_until, dt),
            || limits::num(sim.strict_until),
            period,
        );
        c.rule(
            "sim.strict_until",
            sim.strict_until <= sim.t_max,
            || format!("{} with sim.t_max = {}", limits::num(sim.strict_until), limits::num(sim.t_max)),
            || "must be at most sim.t_max: the strict rule runs every case to it".into(),
        );
        c.within("unicycle", &self.unicycle);
        c.within("bicycle", &self.bicycle);
    }
}

impl ScenarioFile {
    /// Whether `cooperative` lists distinct indices of the file's obstacles.
    pub fn cooperative_is_valid(&self) -> bool {
        let (k, n) = (&self.cooperative, self.obstacles.len());
        k.iter().enumerate().all(|(j, i)| *i < n && !k[..j].contains(i))
    }
}

limits::validate_method!(EgoSpec, ObstacleSpec, ScenarioFile);

/// Where a road file may be ([`road_path`]).
const ROAD_RULE: &str = "a `.toml` file inside the scenario's folder or the `networks/` folder that holds it";

/// The road file of a scenario at `scenario` with `road = "…"`: a `.toml` file inside the
/// scenario's folder, or inside the `networks/` folder that holds it (`../other/road.toml`).
/// Anything else is refused before it is read, so that no other file's content can show in an
/// error. A road file that does not exist is left to the reader's error.
pub fn road_path(scenario: &Path, road: &str) -> Result<PathBuf, String> {
    if road.trim().is_empty() {
        return Err("must name the road file, e.g. \"road.toml\"".into());
    }
    if !road.ends_with(".toml") {
        return Err(format!("must be {ROAD_RULE}"));
    }
    let dir = match scenario.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let path = dir.join(road);
    let (Ok(real), Ok(home)) = (path.canonicalize(), dir.canonicalize()) else {
        // not there: the reader will say so, unless the path points out of the tree anyway
        let outward = Path::new(road)
            .components()
            .any(|c| !matches!(c, std::path::Component::Normal(_) | std::path::Component::CurDir));
        return if outward { Err(format!("must be {ROAD_RULE}")) } else { Ok(path) };
    };
    let networks = home.ancestors().find(|a| a.file_name().is_some_and(|n| n == "networks"));
    if real.starts_with(&home) || networks.is_some_and(|n| real.starts_with(n)) {
        Ok(path)
    } else {
        Err(format!("must be {ROAD_RULE}"))
    }
}

/// A sample scenario with one of every list element, for [`ranges_table`].
const SAMPLE: &str = r#"
name = "sample"
road = "road.toml"
cooperative = [0]
[ego]
state = [0.0, 0.0, 0.0, 0.0]
[[obstacle]]
state = [0.0, 0.0, 0.0, 0.0]
schedule = [{ t = 0.0, inputs = [0.0, 0.0] }]
[grid]
[[grid.axis]]
field = "ego.state.3"
values = [0.0]
"#;

/// A sample road with one boundary of every kind, for [`ranges_table`].
const SAMPLE_ROAD: &str = r#"
[[boundary]]
kind = "line"
a = [0.0, 0.0]
b = [1.0, 0.0]
offroad = "right"
[[boundary]]
kind = "corner"
origin = [0.0, 0.0]
dir1 = [0.0, -1.0]
dir2 = [1.0, 0.0]
[[boundary]]
kind = "polyline"
points = [[0.0, 0.0], [1.0, 0.0]]
offroad = "left"
"#;

/// The samples of [`ranges_table`]: a scenario file and a road with one of every list element.
pub(super) fn samples() -> (ScenarioFile, Road) {
    let file = toml::from_str(SAMPLE).expect("the sample scenario parses");
    let road = toml::from_str(SAMPLE_ROAD).expect("the sample road parses");
    (file, road)
}

/// The Markdown table of every range and rule of scenario and road files, as
/// docs/scenario-format.md shows it (a test keeps the two equal).
pub fn ranges_table() -> String {
    let (file, road) = samples();
    let grid = file.grid.clone().unwrap_or(Grid { axis: vec![], mode: None });
    let mut rows: Vec<(String, Rule)> = limits::rules(&file);
    rows.extend(limits::rules(&grid).into_iter().map(|(f, r)| (format!("grid.{f}"), r)));
    rows.insert(1, ("road".into(), Rule::Text(ROAD_RULE.into())));
    rows.extend(limits::rules(&road).into_iter().map(|(f, r)| (format!("road file: {f}"), r)));
    let mut out = String::from("| field | allowed |\n|---|---|\n");
    for (f, r) in rows {
        out += &format!("| `{f}` | {r} |\n");
    }
    out += &format!("| scenario and road files | at most {} MiB |\n", limits::FILE_MAX_BYTES >> 20);
    out
}
