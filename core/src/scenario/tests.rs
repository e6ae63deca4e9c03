use super::*;
use crate::limits;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn shipped_case_i_loads_with_the_papers_states() {
    let cases = load(&repo().join("networks/highway-3lane/case-i.toml")).expect("case-i.toml loads");
    assert_eq!(cases.len(), 1);
    let c = &cases[0];
    assert_eq!(c.file.ego.state, [7.0, 5.4, 0.0, 25.0]);
    assert_eq!(c.file.obstacles[0].state, [9.0, 9.0, 0.0, 25.0]);
    assert!((c.file.obstacles[0].inputs[0] + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert_eq!(c.mpc_settings().charges.q_driver, 3.0);
    assert_eq!(c.clone().with_protection(Protection::Off).mpc_settings().charges.q_driver, 0.0);
    assert_eq!(c.road.boundaries.len(), 2);
    let c2 = load(&repo().join("networks/highway-2lane/case-ii.toml")).expect("case-ii.toml loads");
    assert_eq!(c2[0].file.obstacles.len(), 2);
}

fn base() -> String {
    r#"
name = "grid test"
road = "road.toml"
[ego]
state = [0.0, 5.4, 0.0, 20.0]
[[obstacle]]
state = [10.0, 9.0, 0.0, 20.0]
inputs = [-1.0, 0.0]
"#
    .to_string()
}

fn in_3lane(text: &str) -> Result<Vec<Case>, ScenarioError> {
    load_str(text, &repo().join("networks/highway-3lane/inline-test.toml"))
}

#[test]
fn grids_expand_as_products_with_units() {
    let text = base()
        + r#"
[grid]
[[grid.axis]]
field = "ego.state.3"
unit = "mph"
values = [45, 60, 80]
[[grid.axis]]
field = "obstacle.0.state.1"
values = [7.4, 9.0]
"#;
    let cases = in_3lane(&text).expect("grid loads");
    assert_eq!(cases.len(), 6);
    assert!((cases[0].file.ego.state[3] - 45.0 * MPH).abs() < 1e-12);
    assert_eq!(cases[5].file.obstacles[0].state[1], 9.0);
    assert!((cases[5].file.ego.state[3] - 80.0 * MPH).abs() < 1e-12);
    assert_eq!(cases[3].grid_index, Some(3));
    assert_eq!(cases[3].params.len(), 2);
}

#[test]
fn zip_grids_pair_values() {
    let text = base()
        + r#"
[grid]
mode = "zip"
[[grid.axis]]
field = "ego.state.3"
values = [20, 30]
[[grid.axis]]
field = "obstacle.0.state.0"
values = [5, 6]
"#;
    let cases = in_3lane(&text).expect("zip grid");
    assert_eq!(cases.len(), 2);
    assert_eq!(cases[1].file.obstacles[0].state[0], 6.0);
}

#[test]
fn errors_name_the_file_the_field_and_the_value() {
    let e = in_3lane(&base().replace("[ego]", "[ego]\nspeeed = 3")).unwrap_err().to_string();
    assert!(e.contains("inline-test.toml") && e.contains("speeed"), "{e}");
    let e = in_3lane(&base().replace("20.0]\n[[obstacle]]", "-3.0]\n[[obstacle]]"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ego.state[3]") && e.contains("-3"), "{e}");
    let e = in_3lane(&(base() + "[mpc]\nhorizon = 0\n")).unwrap_err().to_string();
    assert!(e.contains("mpc.horizon") && e.contains('0'), "{e}");
    let e = in_3lane(&base().replace("road.toml", "nope.toml")).unwrap_err().to_string();
    assert!(e.contains("nope.toml"), "{e}");
    let e = in_3lane(&(base() + "[grid]\n[[grid.axis]]\nfield = \"ego.stat.3\"\nvalues = [1]\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ego.stat.3") && e.contains("stat"), "{e}");
    let e = in_3lane(
        &base()
            .replace("model", "x")
            .replace("name = \"grid test\"", "name = \"g\"\nmodel = \"tricycle\""),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("tricycle"), "{e}");
}

#[test]
fn axes_can_set_several_fields_with_offsets_and_factors() {
    let text = base()
        + r#"
[grid]
[[grid.axis]]
field = "ego.state.3"
also = ["obstacle.0.state.3"]
factor = [1.0, 0.5]
unit = "mph"
values = [40, 80]
[[grid.axis]]
field = "obstacle.0.state.0"
offset = [7.0]
values = [-2, 4]
"#;
    let cases = in_3lane(&text).expect("grid");
    assert_eq!(cases.len(), 4);
    let c = &cases[3];
    assert!((c.file.ego.state[3] - 80.0 * MPH).abs() < 1e-12);
    assert!((c.file.obstacles[0].state[3] - 40.0 * MPH).abs() < 1e-12);
    assert_eq!(c.file.obstacles[0].state[0], 11.0);
    let bad = text.replace("offset = [7.0]", "offset = [7.0, 1.0, 2.0]");
    assert!(in_3lane(&bad).unwrap_err().to_string().contains("offset/factor"));
}

/// Case I with `extra` appended (a table or fields of the last table).
fn case_i_with(extra: &str) -> Result<Vec<Case>, ScenarioError> {
    let text = std::fs::read_to_string(repo().join("networks/highway-3lane/case-i.toml")).expect("case-i.toml");
    in_3lane(&(text + extra))
}

fn err(r: Result<Vec<Case>, ScenarioError>) -> String {
    match r {
        Ok(c) => panic!("accepted ({} cases)", c.len()),
        Err(e) => e.to_string(),
    }
}

/// Every scenario file shipped in `networks/<road>/` (not the roads, SUMO experiments or
/// `networks/profiles/`), sorted.
pub(super) fn shipped_scenario_files() -> Vec<PathBuf> {
    let mut out = vec![];
    for net in std::fs::read_dir(repo().join("networks")).expect("networks/").flatten() {
        if net.file_name() == "profiles" {
            continue;
        }
        for f in std::fs::read_dir(net.path()).into_iter().flatten().flatten() {
            let name = f.file_name().to_string_lossy().into_owned();
            if name.ends_with(".toml") && name != "road.toml" && !name.starts_with("sumo-") {
                out.push(f.path());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_scenario_file_loads() {
    let files = shipped_scenario_files();
    for f in &files {
        load(f).unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(files.len() >= 20, "only {} scenario files found", files.len());
}

#[test]
fn sim_settings_that_turn_case_i_into_a_false_success_are_refused() {
    // Regression (issue 15): each of these made Case I's collision a "success" at 0.05-0.25 s.
    for (sim, field) in [("eps = nan", "sim.eps"), ("eps = 1e9", "sim.eps"), ("hold = 1e-9", "sim.hold")] {
        let e = err(case_i_with(&format!("{sim}\n")));
        assert!(e.contains(field) && e.contains("must be in"), "{sim}: {e}");
    }
    let e = err(in_3lane(&(base() + "[sim]\nt_max = 1e300\n")));
    assert!(e.contains("sim.t_max") && e.contains("1e300"), "{e}");
}

#[test]
fn steps_too_small_to_finish_are_refused() {
    // Regression: on main, Case I with contact_step = 1e-7 s (accepted: in (0, dt]) had not
    // finished after 60 s; dt = 1e-6 s makes 5e6 control steps of t_max = 5 s.
    let e = err(case_i_with("[mpc.mitigation]\ncontact_step = 1e-7\n"));
    assert!(e.contains("mpc.mitigation.contact_step") && e.contains("1e-7"), "{e}");
    let e = err(in_3lane(&(base() + "[mpc]\ndt = 1e-6\n")));
    assert!(e.contains("mpc.dt") && e.contains("1e-6"), "{e}");
}

#[test]
fn nan_in_the_driver_seat_and_zone_is_refused() {
    // Regression (issue 15): comparisons used as checks let NaN through.
    let e = err(in_3lane(
        &base().replace("20.0]\n[[obstacle]]", "20.0]\ndriver_seat = [nan, 0.0]\n[[obstacle]]"),
    ));
    assert!(e.contains("ego.driver_seat[0]") && e.contains("NaN"), "{e}");
    let e = err(in_3lane(
        &base().replace("20.0]\n[[obstacle]]", "20.0]\ndriver_zone_half = [-1.0, nan]\n[[obstacle]]"),
    ));
    assert!(e.contains("ego.driver_zone_half[0]") && e.contains("-1"), "{e}");
}

#[test]
fn huge_finite_numbers_are_out_of_range() {
    // Regression (issue 15): 1e300 counted as finite (an obstacle covering the ego at t = 0 was
    // a "success"; a_max = 1e300 jumped the ego past the obstacle).
    let e = err(in_3lane(&base().replace("[10.0, 9.0, 0.0, 20.0]", "[1e300, 9.0, 0.0, 20.0]")));
    assert!(e.contains("obstacle[0].state[0] (X)") && e.contains("1e300"), "{e}");
    let e = err(in_3lane(
        &base().replace("inputs = [-1.0, 0.0]", "inputs = [-1.0, 0.0]\nlength = 1e300"),
    ));
    assert!(e.contains("obstacle[0].length"), "{e}");
    let e = err(case_i_with("[unicycle]\na_max = 1e300\n"));
    assert!(e.contains("unicycle.a_max") && e.contains("1e300"), "{e}");
    let e = err(in_3lane(&base().replace("20.0]\n[[obstacle]]", "1e6]\n[[obstacle]]")));
    assert!(e.contains("ego.state[3] (u)") && e.contains("[0, 100] m/s"), "{e}");
    let e = err(case_i_with("[mpc.charges]\ndriver_penalty = 1e300\n"));
    assert!(e.contains("mpc.charges.driver_penalty"), "{e}");
    let e = Road::from_toml(
        "[[boundary]]\nkind = \"line\"\na = [0.0, 1e300]\nb = [100.0, 0.0]\noffroad = \"right\"\n",
        "r.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("boundary[0].a[1]") && e.contains("1e300"), "{e}");
}

#[test]
fn set_errors_name_the_override_and_its_value() {
    let path = repo().join("networks/highway-3lane/case-i.toml");
    // Regression (issue 15): `--set` errors blamed the scenario file.
    let e = load_with(&path, &[("sim.t_max".into(), 4.0), ("mpc.horizon".into(), 0.0)])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("--set mpc.horizon=0 (on ") && e.contains("case-i.toml"), "{e}");
    // Regression (issue 15): 1e300 into an integer field showed 9223372036854775807.
    let e = load_with(&path, &[("mpc.horizon".into(), 1e300)]).unwrap_err().to_string();
    assert!(
        e.starts_with("--set mpc.horizon=1e300") && !e.contains("9223372036854775807"),
        "{e}"
    );
    // an override that breaks a rule between fields is still the override's fault
    let e = load_with(&path, &[("ego.length".into(), 0.5)]).unwrap_err().to_string();
    assert!(e.starts_with("--set ego.length=0.5") && e.contains("ego.driver_seat[0]"), "{e}");
    let e = load_with(&path, &[("name".into(), 3.0)]).unwrap_err().to_string();
    assert!(e.starts_with("--set name=3"), "{e}");
    let e = load_with(&path, &[("ego.state.x".into(), 3.0)]).unwrap_err().to_string();
    assert!(e.starts_with("--set ego.state.x=3"), "{e}");
    // the file's own errors still name the file
    let bad = std::fs::read_to_string(&path)
        .expect("case-i")
        .replace("horizon = 20", "horizon = 0");
    let e = load_str_with(&bad, &path, &[("sim.t_max".into(), 2.0)]).unwrap_err().to_string();
    assert!(e.starts_with(&path.display().to_string()) && e.contains("mpc.horizon"), "{e}");
    let ok = load_with(&path, &[("mpc.horizon".into(), 30.0)]).expect("a valid override");
    assert_eq!(ok[0].file.mpc.horizon, 30);
    // a switch takes 0 or 1
    let on = load_with(&path, &[("sim.hold_includes_road".into(), 1.0)]).expect("a switch on");
    assert!(on[0].file.sim.hold_includes_road && !ok[0].file.sim.hold_includes_road);
    let e = load_with(&path, &[("sim.hold_includes_road".into(), 0.5)]).unwrap_err().to_string();
    assert!(e.starts_with("--set sim.hold_includes_road=0.5") && e.contains("0 or 1"), "{e}");
    assert_eq!(parse_override("mpc.dt=0.1"), Ok(("mpc.dt".to_string(), 0.1)));
    assert!(parse_override("mpc.dt=nan").is_err() && parse_override("=1").is_err());
}

/// The boolean leaves of `t`, as dotted paths under `prefix`, with their values.
fn switches(prefix: &str, t: &toml::Table, out: &mut Vec<(String, bool)>) {
    for (k, v) in t {
        match v {
            toml::Value::Boolean(b) => out.push((format!("{prefix}.{k}"), *b)),
            toml::Value::Table(tt) => switches(&format!("{prefix}.{k}"), tt, out),
            _ => {}
        }
    }
}

/// Every switch of `[mpc]` and `[sim]` (each boolean of their defaults, found by serialising
/// them) is set by `--set` as 0 or 1, also where the file does not name it; each is in
/// `SWITCH_FIELDS`, so that a switch added later and not listed fails here.
#[test]
fn every_switch_of_the_format_is_set_as_0_or_1() {
    let path = repo().join("networks/highway-3lane/case-i.toml");
    let c = &load(&path).expect("case-i")[0];
    let tables = |c: &Case| {
        let mut out = vec![];
        switches("mpc", &toml::Table::try_from(&c.file.mpc).expect("mpc"), &mut out);
        switches("sim", &toml::Table::try_from(&c.file.sim).expect("sim"), &mut out);
        out
    };
    let all = tables(c);
    assert!(all.len() >= 7, "{all:?}");
    for (field, value) in &all {
        let last = field.rsplit('.').next().expect("a key");
        assert!(paths::SWITCH_FIELDS.contains(&last), "{field} is not in SWITCH_FIELDS");
        let set = load_with(&path, &[(field.clone(), if *value { 0.0 } else { 1.0 })]).unwrap_or_else(|e| panic!("{field}: {e}"));
        let flipped: Vec<(String, bool)> = all.iter().map(|(f, v)| (f.clone(), if f == field { !v } else { *v })).collect();
        assert_eq!(tables(&set[0]), flipped, "{field}");
    }
}

#[test]
fn cooperative_grid_and_name_mistakes_are_refused() {
    // Regression (issue 15): each of these was accepted.
    let text = std::fs::read_to_string(repo().join("networks/highway-3lane/case-i.toml")).expect("case-i");
    let e = err(in_3lane(
        &text.replace("protection_q = 3.0", "protection_q = 3.0\ncooperative = [7]"),
    ));
    assert!(e.contains("cooperative") && e.contains("[7] with 1 obstacles"), "{e}");
    let also = base() + "[grid]\n[[grid.axis]]\nfield = \"ego.state.3\"\nalso = [\"ego.state.3\"]\nvalues = [20]\n";
    let e = err(in_3lane(&also));
    assert!(e.contains("grid.axis[0].also") && e.contains("ego.state.3"), "{e}");
    let e = err(in_3lane(&base().replace("name = \"grid test\"", "name = \"\"")));
    assert!(e.contains("`name`"), "{e}");
    let e = err(in_3lane(&base().replace("name = \"grid test\"", "name = \"   \"")));
    assert!(e.contains("`name`"), "{e}");
}

#[test]
fn grids_are_capped_before_their_cases_are_made() {
    let axis = |f: &str| format!("[[grid.axis]]\nfield = \"{f}\"\nvalues = [{}]\n", vec!["20"; 50].join(", "));
    let text = base() + "[grid]\n" + &axis("ego.state.3") + &axis("ego.state.1") + &axis("ego.state.0");
    let t0 = std::time::Instant::now();
    let e = err(in_3lane(&text));
    assert!(e.contains("125000 cases") && e.contains("at most 100000"), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 1.0, "{:?}", t0.elapsed());
}

#[test]
fn road_paths_stay_in_the_scenario_tree_and_nothing_else_is_echoed() {
    // Regression (issue 15): `road = "../../../etc/passwd"` was read and its first line
    // echoed; `road = ""` said "Is a directory".
    for road in [
        "../../../../../../../../etc/passwd",
        "../../Cargo.toml",
        "/etc/hostname.toml",
        "road.md",
    ] {
        let e = err(in_3lane(&base().replace("road.toml", road)));
        assert!(e.contains("`road`") && e.contains("inside the scenario's folder"), "{road}: {e}");
        assert!(!e.contains("root") && !e.contains("parse error"), "{road}: {e}");
    }
    let e = err(in_3lane(&base().replace("\"road.toml\"", "\"\"")));
    assert!(e.contains("must name the road file") && !e.contains("directory"), "{e}");
    // another network's road is inside networks/
    let other = in_3lane(&base().replace("road.toml", "../highway-2lane/road.toml")).expect("networks/ road");
    assert_eq!(other[0].road.name, "highway-2lane");
}

#[test]
fn road_and_scenario_files_have_a_size_cap() {
    let dir = std::env::temp_dir().join(format!("ecam-scenario-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let big = format!("# {}\n", "x".repeat(1000)).repeat(5000);
    std::fs::write(dir.join("road.toml"), &big).expect("write");
    let e = Road::from_file(&dir.join("road.toml")).unwrap_err().to_string();
    assert!(e.contains("MiB"), "{e}");
    std::fs::write(dir.join("big.toml"), base() + &big).expect("write");
    let e = load(&dir.join("big.toml")).unwrap_err().to_string();
    assert!(e.contains("big.toml") && e.contains("MiB"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_ranges_table_in_the_docs_matches_the_code() {
    let doc_path = repo().join("docs/scenario-format.md");
    let doc = std::fs::read_to_string(&doc_path).expect("docs/scenario-format.md");
    let (begin, end) = ("<!-- ranges: begin -->\n", "<!-- ranges: end -->");
    let a = doc.find(begin).expect("the begin marker") + begin.len();
    let b = doc.find(end).expect("the end marker");
    let table = ranges_table();
    if std::env::var_os("ECAM_BLESS_DOCS").is_some() {
        let text = format!("{}{table}{}", &doc[..a], &doc[b..]);
        crate::output::write_atomic(&doc_path, text.as_bytes()).expect("write the docs");
        return;
    }
    let first_diff = doc[a..b].lines().zip(table.lines()).find(|(d, c)| d != c);
    assert!(
        doc[a..b] == table,
        "docs/scenario-format.md's ranges differ from the code (first: {first_diff:?}); regenerate \
         them with ECAM_BLESS_DOCS=1 cargo test -p ecam-core the_ranges_table"
    );
    for row in [
        "`sim.hold` | in [0.1, 60] s",
        "`ego.state[3] (u)` | in [0, 100] m/s",
        "`cooperative`",
    ] {
        assert!(table.contains(row), "{row} missing from\n{table}");
    }
}

/// Every number of `v` as a path with its list indices blanked: `obstacle[].state[]`.
fn number_paths(v: &toml::Value, path: String, out: &mut Vec<String>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path),
        toml::Value::Array(a) => a.iter().for_each(|x| number_paths(x, format!("{path}[]"), out)),
        toml::Value::Table(t) => {
            for (k, x) in t {
                number_paths(x, if path.is_empty() { k.clone() } else { format!("{path}.{k}") }, out)
            }
        }
        _ => {}
    }
}

/// A rule's field in the same form (`obstacle[i].state[0] (X)` → `obstacle[].state[]`).
fn blank(field: &str) -> String {
    let head = field.split(' ').next().unwrap_or_default();
    let mut out = String::new();
    let mut in_index = false;
    for ch in head.chars() {
        match ch {
            '[' => {
                in_index = true;
                out.push_str("[]");
            }
            ']' => in_index = false,
            _ if !in_index => out.push(ch),
            _ => {}
        }
    }
    out
}

#[test]
fn every_number_of_scenario_and_road_files_has_a_range() {
    let (mut file, road) = check::samples();
    file.grid = None; // grid values have the ranges of the fields they set
    let ruled = |x: &dyn Fn() -> Vec<(String, limits::Rule)>| x().iter().map(|(f, _)| blank(f)).collect::<Vec<_>>();
    for (value, fields) in [
        (toml::Value::try_from(&file).expect("serialises"), ruled(&|| limits::rules(&file))),
        (toml::Value::try_from(&road).expect("serialises"), ruled(&|| limits::rules(&road))),
    ] {
        let mut numbers = vec![];
        number_paths(&value, String::new(), &mut numbers);
        assert!(numbers.len() > 10, "{numbers:?}");
        for n in numbers {
            // a list of indices has one rule for the list (`cooperative`)
            let list = n.strip_suffix("[]").unwrap_or(&n).to_string();
            assert!(
                fields.contains(&n) || fields.contains(&list),
                "`{n}` has no range: give it one in its struct's check"
            );
        }
    }
}

/// A schedule out of order, a schedule time, `t_max` or `strict_until` between two control
/// periods, and a strict rule longer than the run are refused, each naming its field: the loop
/// would have applied the last entry in file order, or moved the time to the next period.
#[test]
fn schedule_and_end_times_off_the_control_periods_are_refused() {
    let path = repo().join("networks/highway-merge/case-cut-in.toml");
    assert!(load_with(&path, &[]).is_ok());
    for (set, field, value) in [
        (
            vec![("obstacle.0.schedule.0.t", 0.8)],
            "obstacle[0].schedule",
            "t = [0.8, 0.6, 1.0]",
        ),
        (vec![("obstacle.0.schedule.0.t", 0.22)], "obstacle[0].schedule[0].t", "0.22"),
        (vec![("sim.t_max", 3.37)], "sim.t_max", "3.37"),
        (vec![("sim.strict_until", 0.37)], "sim.strict_until", "0.37"),
        (vec![("sim.t_max", 2.0)], "sim.strict_until", "3 with sim.t_max = 2"),
    ] {
        let set: Vec<(String, f64)> = set.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        let e = load_with(&path, &set).expect_err(field).to_string();
        assert!(e.contains(&format!("`{field}` = {value}")), "{field}: {e}");
    }
    let fine = [("sim.t_max".to_string(), 3.5), ("sim.strict_until".to_string(), 0.35)];
    assert!(load_with(&path, &fine).is_ok());
}

/// A profile whose footprint leaves the file's driver seat outside it is refused, as the same
/// length given by `--set` is, naming the file, the profile and the field.
#[test]
fn a_profile_that_leaves_the_seat_outside_the_car_is_refused() {
    let profile = Profile::named(&repo().join("networks"), "paper").expect("the paper profile");
    let x = 0.5 * profile.length + 0.1;
    let text = base().replace("20.0]\n[[obstacle]]", &format!("20.0]\ndriver_seat = [{x}, 0.4]\n[[obstacle]]"));
    let mut c = in_3lane(&text).expect("the seat is inside the file's own car").remove(0);
    let e = profile.apply(&mut c).expect_err("outside the profile's car").to_string();
    assert!(
        e.contains("inline-test.toml with --profile paper") && e.contains("ego.driver_seat[0]"),
        "{e}"
    );
}

/// A `--set` that the grid or the profile would overwrite in every case is refused, naming the
/// field and what sets it; one on a field neither sets is taken.
#[test]
fn a_set_that_the_grid_or_the_profile_overwrites_is_refused() {
    let grid_file = repo().join("networks/highway-3lane/scenario-1.toml");
    let set = |f: &str, v: f64| vec![(f.to_string(), v)];
    let e = load_with(&grid_file, &set("obstacle.0.state.3", 30.0))
        .expect_err("an axis's `also`")
        .to_string();
    assert!(
        e.contains("--set obstacle.0.state.3=30") && e.contains("[grid] sets `obstacle.0.state.3`"),
        "{e}"
    );
    assert!(load_with(&grid_file, &set("mpc.horizon", 10.0)).is_ok());
    let profile = Profile::named(&repo().join("networks"), "paper").expect("the paper profile");
    let one_case = repo().join("networks/highway-3lane/case-i.toml");
    for field in ["ego.length", "unicycle.r_max"] {
        let mut c = load_with(&one_case, &set(field, 1.7)).expect("the file takes it").remove(0);
        let e = profile.apply(&mut c).expect_err(field).to_string();
        assert!(e.contains(&format!("--profile paper sets `{field}`")), "{e}");
    }
    let mut c = load_with(&one_case, &set("mpc.horizon", 10.0)).expect("loads").remove(0);
    assert!(profile.apply(&mut c).is_ok());
}
