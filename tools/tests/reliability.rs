//! Regression tests of the CLI's reliability findings (issue 15): outputs that are checked
//! before anything runs, never overwrite an input, are written atomically and whole; capped
//! resources; flags in the form the help gives; no NaN or null for a run without a step.

mod common;

use common::{ecam, repo, scratch, within, SCENARIO_8};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Refused with exit code 2 and a message holding every one of `words`.
fn refused(o: &Output, words: &[&str]) {
    failed_with(o, 2, words);
}

/// Cut short by SIGTERM once its outputs are written: exit code 128 + 15, as the shells report
/// a process the signal ended, and a message holding every one of `words`.
fn terminated(o: &Output, words: &[&str]) {
    failed_with(o, 143, words);
}

/// Ended with exit code `code` and a message holding every one of `words`, no debug value.
fn failed_with(o: &Output, code: i32, words: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stdout: {} stderr: {e}", stdout(o));
    for w in words {
        assert!(e.contains(w), "{w:?} not in: {e}");
    }
    assert!(
        !e.contains("Os {") && !e.contains("Error {") && !e.contains("BackendError"),
        "a debug value: {e}"
    );
}

/// A copy of Case I (scenario and road file) in `dir`, with the ego's state replaced.
fn case_i_copy(dir: &Path, ego: Option<&str>) -> PathBuf {
    let src = repo().join("networks/highway-3lane");
    let mut text = std::fs::read_to_string(src.join("case-i.toml")).expect("case I");
    if let Some(e) = ego {
        text = text.replace("state = [7.0, 5.4, 0.0, 25.0]", e);
    }
    std::fs::copy(src.join("road.toml"), dir.join("road.toml")).expect("road");
    let p = dir.join("case-i.toml");
    std::fs::write(&p, text).expect("write");
    p
}

const QUICK: Duration = Duration::from_secs(20);

#[test]
fn run_never_overwrites_its_scenario_file() {
    let d = scratch("run-input");
    let scenario = case_i_copy(&d, None);
    let before = std::fs::read(&scenario).expect("read");
    let mut c = ecam();
    c.arg("run").arg(&scenario).arg("--json").arg(&scenario);
    refused(&within(c, QUICK), &["--json", "is an input"]);
    assert_eq!(std::fs::read(&scenario).expect("read"), before);
}

/// `campaign --json` into a scenario file, or into a directory that cannot hold it, is refused
/// before any case runs (nothing printed, nothing computed, the file intact).
#[test]
fn campaign_outputs_are_checked_before_any_case_runs() {
    // a copy of scenario 8's files: a build with the bug must not destroy the repository's
    let d = scratch("campaign-input");
    let folder = d.join("networks/two-lane-two-way");
    std::fs::create_dir_all(&folder).expect("dir");
    for f in ["scenario-8.toml", "road.toml"] {
        std::fs::copy(repo().join("networks/two-lane-two-way").join(f), folder.join(f)).expect("copy");
    }
    let scenario = folder.join("scenario-8.toml");
    let before = std::fs::read(&scenario).expect("read");
    let base = SCENARIO_8;
    let mut c = ecam();
    c.args(base).arg("--networks").arg(d.join("networks")).arg("--json").arg(&scenario);
    let o = within(c, QUICK);
    refused(&o, &["--json", "scenario-8.toml", "is an input"]);
    assert!(stdout(&o).is_empty(), "{}", stdout(&o));
    assert_eq!(std::fs::read(&scenario).expect("read"), before);
    // the profile is an input too
    let profiles = d.join("networks/profiles");
    std::fs::create_dir_all(&profiles).expect("dir");
    let profile = profiles.join("paper.toml");
    std::fs::copy(repo().join("networks/profiles/paper.toml"), &profile).expect("copy");
    let mut c = ecam();
    c.args(base)
        .arg("--networks")
        .arg(d.join("networks"))
        .args(["--profile", "paper", "--json"])
        .arg(&profile);
    refused(&within(c, QUICK), &["--json", "paper.toml", "is an input"]);
    // a profile file whose name is not its file's (the replay commands name the profile)
    std::fs::copy(&profile, profiles.join("mine.toml")).expect("copy");
    let mut c = ecam();
    c.args(base).arg("--networks").arg(d.join("networks")).args(["--profile", "mine"]);
    refused(
        &within(c, QUICK),
        &["mine.toml", "`name` = \"paper\"", "must be the file's name, \"mine\""],
    );
    // a --json whose directory is a file: refused up front, not after every case has run
    let file = d.join("not-a-dir");
    std::fs::write(&file, "x").expect("write");
    let mut c = ecam();
    c.args(base).arg("--json").arg(file.join("out.json"));
    let o = within(c, QUICK);
    refused(&o, &["--json", "not-a-dir", "is a file, not a directory"]);
    assert!(!stdout(&o).contains("runs in"), "{}", stdout(&o));
    // a --json inside --report would be removed with the old report: refused, spelled either
    // way, the report directory not even created
    for json in ["out/report/c.json", "out/x/../report/c.json"] {
        let mut c = ecam();
        c.args(base)
            .arg("--json")
            .arg(d.join(json))
            .arg("--report")
            .arg(d.join("out/report"));
        let o = within(c, QUICK);
        refused(&o, &["--json", "c.json", "is inside --report", "put the JSON beside the report"]);
        assert!(!d.join("out/report").exists());
    }
}

/// The report directory is written whole: a stale figure of an earlier report does not survive
/// beside the new report, every figure the new report names is there and non-empty, and no
/// temporary directory is left. A file, or a directory that is not a report, is refused.
#[test]
fn the_report_directory_is_replaced_whole() {
    let d = scratch("report");
    let dir = d.join("campaign");
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(dir.join("report.md"), "old report").expect("write");
    std::fs::write(dir.join(".ecam-report"), "").expect("write");
    std::fs::write(dir.join("scenario-3.png"), "").expect("write");
    let mut c = ecam();
    c.args([
        "campaign",
        "--scenarios",
        "8",
        "--model",
        "unicycle",
        "--no-bound",
        "--quiet",
        "--report",
    ])
    .arg(&dir);
    let o = within(c, Duration::from_secs(300));
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report");
    assert!(md.starts_with("# ecam campaign report"), "{md}");
    assert!(
        !dir.join("scenario-3.png").exists(),
        "a stale figure survived beside the new report"
    );
    let mut figures = 0;
    for name in md.split("](").skip(1).filter_map(|s| s.split(')').next()) {
        let len = std::fs::metadata(dir.join(name)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{name}: {len} bytes");
        figures += 1;
    }
    assert!(figures >= 3, "{md}");
    let left: Vec<String> = std::fs::read_dir(&d)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["campaign"]);
    // a file, and a directory of other things, are refused before any case runs
    let file = d.join("report.txt");
    std::fs::write(&file, "x").expect("write");
    let mut c = ecam();
    c.args(["campaign", "--scenarios", "8", "--quiet", "--report"]).arg(&file);
    refused(&within(c, QUICK), &["--report", "report.txt", "is a file"]);
    let mine = d.join("mine");
    std::fs::create_dir_all(&mine).expect("dir");
    std::fs::write(mine.join("notes.txt"), "keep").expect("write");
    let mut c = ecam();
    c.args(["campaign", "--scenarios", "8", "--quiet", "--report"]).arg(&mine);
    refused(&within(c, QUICK), &["--report", "not an earlier report"]);
    // a report.md of one's own does not make a directory a report
    std::fs::write(mine.join("report.md"), "my own notes").expect("write");
    let mut c = ecam();
    c.args(["campaign", "--scenarios", "8", "--quiet", "--report"]).arg(&mine);
    refused(&within(c, QUICK), &["--report", "not an earlier report", ".ecam-report"]);
    assert_eq!(std::fs::read_to_string(mine.join("notes.txt")).expect("kept"), "keep");
}

#[test]
fn jobs_are_capped_and_scenarios_are_not_repeated() {
    let mut c = ecam();
    c.args(["campaign", "--jobs", "5000", "--quiet"]);
    refused(&within(c, QUICK), &["--jobs 5000", "must be between 1 and"]);
    for cmd in ["campaign", "sweep", "bound"] {
        let mut c = ecam();
        c.args([cmd, "--scenarios", "1,1", "--quiet"]);
        refused(&within(c, QUICK), &["--scenarios 1,1", "1 is listed twice"]);
    }
    // one file spelt two ways, and a charge given twice
    let f = "networks/highway-3lane/case-i.toml";
    let mut c = ecam();
    c.args(["campaign", "--no-bound", "--quiet", "--file", f, "--file", &format!("./{f}")]);
    refused(
        &within(c, QUICK),
        &["--file ./networks/highway-3lane/case-i.toml", "the same file as --file"],
    );
    let mut c = ecam();
    c.args(["sweep", "--charges", "1,1", "--scenarios", "4", "--quiet"]);
    refused(&within(c, QUICK), &["--charges 1", "listed twice"]);
}

/// Two outputs of one command in one file are refused before anything is written, and `ecam
/// road` checks every output before it writes any.
#[test]
fn outputs_in_one_file_and_a_late_bad_extension_are_refused_first() {
    let d = scratch("apart");
    let same = d.join("same.svg");
    let mut c = ecam();
    c.args(["run", "networks/highway-3lane/case-i.toml", "--json"])
        .arg(&same)
        .arg("--plot")
        .arg(d.join("x/../same.svg"));
    refused(&within(c, QUICK), &["--plot", "is also given as --json"]);
    assert!(!same.exists());
    let toml = d.join("road.toml");
    let mut c = ecam();
    c.args(["road", "networks/highway-3lane/highway-3lane.net.xml", "--toml"])
        .arg(&toml)
        .arg("--plot")
        .arg(d.join("road.jpg"));
    refused(&within(c, QUICK), &["--plot", "road.jpg"]);
    assert!(!toml.exists(), "the road was written before the plot's name was refused");
}

#[test]
fn field_caps_its_time_and_takes_the_helps_extent() {
    let d = scratch("field");
    let png = d.join("field.png");
    let mut c = ecam();
    c.args(["field", "networks/highway-2lane/case-ii.toml", "--t", "1e300", "--plot"])
        .arg(&png);
    refused(&within(c, QUICK), &["--t 1e300", "3600"]);
    for extent in [&["--extent", "0,40,0,11"][..], &["--extent=-10,40,-5,11"][..]] {
        let mut c = ecam();
        c.args(["field", "networks/highway-2lane/case-ii.toml", "--cells", "40", "--plot"])
            .arg(&png)
            .args(extent);
        let o = within(c, QUICK);
        assert!(o.status.success(), "{extent:?}: {}", stderr(&o));
        assert_eq!(&std::fs::read(&png).expect("png")[..4], b"\x89PNG");
    }
    let mut c = ecam();
    c.args(["field", "networks/highway-2lane/case-ii.toml", "--extent", "40,0,0,11", "--plot"])
        .arg(&png);
    refused(&within(c, QUICK), &["40,0,0,11", "x1 > x0"]);
}

/// A plot that cannot be written gives a clear message naming the path (no Rust debug value).
#[test]
fn an_unwritable_plot_gives_a_clear_message() {
    let d = scratch("unwritable");
    let file = d.join("plain-file");
    std::fs::write(&file, "x").expect("write");
    let mut c = ecam();
    c.args(["field", "networks/highway-2lane/case-ii.toml", "--plot"])
        .arg(file.join("f.png"));
    refused(&within(c, QUICK), &["--plot", "plain-file", "is a file, not a directory"]);
    // a read-only directory (root may write anyway: then the plot is simply written)
    use std::os::unix::fs::PermissionsExt;
    let ro = d.join("read-only");
    std::fs::create_dir_all(&ro).expect("dir");
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).expect("chmod");
    let probe_ok = std::fs::write(ro.join("probe"), "x").is_ok();
    let mut c = ecam();
    c.args(["field", "networks/highway-2lane/case-ii.toml", "--cells", "40", "--plot"])
        .arg(ro.join("f.png"));
    let o = within(c, QUICK);
    if probe_ok {
        assert!(o.status.success(), "{}", stderr(&o));
    } else {
        refused(&o, &["--plot", "read-only", "cannot write"]);
    }
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).expect("chmod");
}

/// A run that collides at t = 0 makes no control step: no "median NaN ms", and its JSON has no
/// solve-time statistics (no null).
#[test]
fn a_collision_at_t0_prints_no_nan_and_writes_no_null() {
    let d = scratch("t0");
    let scenario = case_i_copy(&d, Some("state = [9.0, 9.0, 0.0, 25.0]"));
    let json = d.join("run.json");
    let mut c = ecam();
    c.arg("run").arg(&scenario).arg("--json").arg(&json);
    let o = within(c, QUICK);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("at t = 0.00 s") && out.contains("no control step"), "{out}");
    assert!(!out.contains("NaN"), "{out}");
    let text = std::fs::read_to_string(&json).expect("json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid");
    assert!(v.get("solve_time").is_none(), "{text}");
    assert_eq!(v["samples"].as_array().map(Vec::len), Some(0));
}

/// `bound --against` takes only a campaign of the same cases, and says so before the search.
#[test]
fn bound_against_takes_a_campaign_of_the_same_cases_only() {
    let d = scratch("against");
    let other = d.join("other.json");
    std::fs::write(&other, r#"{"model": "unicycle", "sweep": []}"#).expect("write");
    let mut c = ecam();
    c.args(["bound", "--scenarios", "1", "--quiet", "--against"]).arg(&other);
    refused(
        &within(c, QUICK),
        &["--against", "other.json", "not the JSON of `ecam campaign --json`"],
    );
    // a campaign of scenario 8, against the bound of scenario 1
    let camp = d.join("campaign-8.json");
    let mut c = ecam();
    c.args(SCENARIO_8).arg("--json").arg(&camp);
    let o = within(c, Duration::from_secs(300));
    assert!(o.status.success(), "{}", stderr(&o));
    let mut c = ecam();
    c.args(["bound", "--scenarios", "1", "--quiet", "--against"]).arg(&camp);
    refused(
        &within(c, QUICK),
        &["--against", "are not the bound's", "24 of the bound's cases missing"],
    );
    let mut c = ecam();
    c.args(["bound", "--model", "bicycle", "--scenarios", "8", "--quiet", "--against"])
        .arg(&camp);
    refused(&within(c, QUICK), &["--against", "no bicycle runs"]);
    // the same cases with other settings
    let mut c = ecam();
    c.args(["bound", "--scenarios", "8", "--set", "mpc.horizon=10", "--quiet", "--against"])
        .arg(&camp);
    refused(
        &within(c, QUICK),
        &[
            "--against",
            "ran with no --set or --profile, the bound's cases with `--set mpc.horizon=10`",
        ],
    );
    // the same cases: compared, scenario by scenario
    let mut c = ecam();
    c.args(["bound", "--scenarios", "8", "--random", "20", "--quiet", "--against"])
        .arg(&camp);
    let o = within(c, Duration::from_secs(120));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("scenario 8: ") && stdout(&o).contains("protection on: MPC solved"),
        "{}",
        stdout(&o)
    );
    // by the strict rule: no more cases than by the paper's (scenario 8's escapes end on the
    // road), compared with the strict successes
    let count = |out: &str| -> usize {
        let all = out.lines().find(|l| l.starts_with("all: ")).expect("the total line");
        all["all: ".len()..]
            .split('/')
            .next()
            .and_then(|n| n.parse().ok())
            .expect("a count")
    };
    let paper = count(&stdout(&o));
    let mut c = ecam();
    c.args(["bound", "--strict", "--scenarios", "8", "--random", "20", "--quiet", "--against"])
        .arg(&camp);
    let o = within(c, Duration::from_secs(120));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("avoidable by the strict rule") && out.contains("protection on: MPC solved"),
        "{out}"
    );
    assert!(count(&out) <= paper, "strict {} > paper {paper}", count(&out));
}

/// Every file the tools write goes through the atomic writer: no direct `fs::write`,
/// `File::create` or file-backed plot backend outside the tests.
#[test]
fn every_output_is_written_atomically() {
    let dirs = ["src", "study/src", "hj/src", "ga/src"];
    let banned = [
        "fs::write(",
        "File::create(",
        "BitMapBackend::new(",
        "SVGBackend::new(",
        "fs::copy(",
    ];
    let mut found = vec![];
    let mut files = vec![];
    for d in dirs {
        let mut stack = vec![PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(d)];
        while let Some(p) = stack.pop() {
            for e in std::fs::read_dir(&p).expect("dir") {
                let path = e.expect("entry").path();
                if path.is_dir() {
                    stack.push(path);
                } else if path.extension().is_some_and(|x| x == "rs") && !path.ends_with("tests.rs") {
                    files.push(path);
                }
            }
        }
    }
    for f in &files {
        let text = std::fs::read_to_string(f).expect("source");
        // unit tests sit at the end of each file, after `#[cfg(test)]`
        let code = text.split("#[cfg(test)]").next().unwrap_or_default();
        for (i, line) in code.lines().enumerate() {
            if banned.iter().any(|b| line.contains(b)) && !line.trim_start().starts_with("//") {
                found.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    assert!(files.len() > 20, "{files:?}");
    assert!(found.is_empty(), "non-atomic writes:\n{}", found.join("\n"));
}

/// `ecam road --window X,Y,R` took three separate values, so the form its help shows was
/// refused ("3 values required ... but 1 was provided"); two numbers are refused by name.
#[test]
fn road_window_takes_the_helps_form() {
    let net = repo().join("networks/highway-2lane/highway-2lane.net.xml");
    let mut c = ecam();
    c.arg("road").arg(&net).arg("--window").arg("1,2,30");
    let o = within(c, QUICK);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("boundaries"), "{}", stdout(&o));
    // a negative first coordinate is a value, not a flag
    let mut c = ecam();
    c.arg("road").arg(&net).arg("--window").arg("-5,2,30");
    let o = within(c, QUICK);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("boundaries"), "{}", stdout(&o));
    let mut c = ecam();
    c.arg("road").arg(&net).arg("--window").arg("1,2");
    refused(&within(c, QUICK), &["--window", "X,Y,R"]);
}

/// `ecam campaign` stopped by a signal: SIGTERM starts no new run, and the JSON and the report
/// of the runs that ended are written, the others counted; such a campaign is refused as
/// `--against`; a second signal ends the process at once.
#[test]
fn an_interrupted_campaign_writes_what_ran_and_a_second_signal_kills() {
    let d = scratch("interrupt");
    let (json, report) = (d.join("c.json"), d.join("report"));
    let start = |extra: &[&str]| {
        let mut c = ecam();
        c.args(["campaign", "--no-bound", "--jobs", "1", "--json"])
            .arg(&json)
            .args(extra)
            .arg("--report")
            .arg(&report)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped());
        c.spawn().expect("starts")
    };
    let term = |pid: u32| {
        let ok = std::process::Command::new("kill")
            .args(["-TERM", &pid.to_string()])
            .status()
            .expect("kill");
        assert!(ok.success());
    };
    // the 768 runs of the default plan take minutes on one job: the signal lands among them
    let child = start(&[]);
    std::thread::sleep(Duration::from_secs(3));
    term(child.id());
    let o = child.wait_with_output().expect("ends");
    terminated(
        &o,
        &["interrupted by SIGTERM: ", " of the 768 runs did not run", "without the bound"],
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("the JSON is written")).expect("JSON");
    let (ran, not_run) = (
        v["cases"].as_array().expect("cases").len(),
        v["interrupted"]["not_run"].as_u64().expect("not_run") as usize,
    );
    assert_eq!(v["interrupted"]["signal"], "SIGTERM");
    assert!(ran > 0 && not_run > 0 && ran + not_run == 768, "{ran} ran, {not_run} not run");
    let counted: u64 = v["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .map(|r| r["cases"].as_u64().expect("cases"))
        .sum();
    assert_eq!(counted as usize, ran, "the counts are of the runs that ended");
    let printed = stdout(&o);
    assert!(!printed.contains("0/0"), "a rate of no run: {printed}");
    assert!(v["bound"].as_array().is_some_and(|b| b.is_empty()));
    let md = std::fs::read_to_string(report.join("report.md")).expect("the report is written");
    assert!(!md.contains("(0/0)"), "a rate of no run in the report");
    assert!(
        md.contains(&format!("Interrupted by SIGTERM: {not_run} of the 768 runs did not run")),
        "{md}"
    );
    let mut c = ecam();
    c.args(["bound", "--scenarios", "1", "--quiet", "--against"]).arg(&json);
    refused(
        &within(c, QUICK),
        &[
            "--against",
            "c.json",
            "the campaign was interrupted by SIGTERM",
            "run it again in full",
        ],
    );
    // two signals: the second ends the process at once (128 + 15), before anything is written.
    // The two must land in the same run: a cooperative bicycle run takes ~5 s in a test build
    // (a paper run ~0.3 s: one ended within the 20 ms between the signals once, and its JSON
    // was written before the second)
    std::fs::remove_file(&json).expect("rm");
    let child = start(&["--file", "networks/highway-2lane/scenario-3-cooperative.toml", "--model", "bicycle"]);
    std::thread::sleep(Duration::from_secs(3));
    term(child.id());
    std::thread::sleep(Duration::from_millis(20));
    term(child.id());
    let o = child.wait_with_output().expect("ends");
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert!(!json.exists());
}

/// The output of `c` sent SIGTERM once `after` has passed.
fn terminated_after(mut c: std::process::Command, after: Duration) -> Output {
    let child = c
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starts");
    std::thread::sleep(after);
    let ok = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(ok.success());
    child.wait_with_output().expect("ends")
}

/// `ecam bound` stopped by a signal: the cases searched are written (the JSON says how many
/// were not), the counts printed are of them, and the comparison with a campaign is left out.
#[test]
fn an_interrupted_bound_writes_the_cases_searched() {
    let d = scratch("interrupt-bound");
    let json = d.join("b.json");
    let mut c = ecam();
    c.args(["bound", "--scenarios", "5,4", "--jobs", "1", "--quiet", "--json"])
        .arg(&json);
    let o = terminated_after(c, Duration::from_secs(4));
    terminated(
        &o,
        &[
            "interrupted by SIGTERM: ",
            " of the 48 cases did not run",
            "the JSON's `per_case` has those searched",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("the JSON is written")).expect("JSON");
    let searched = v["per_case"].as_array().expect("per_case").len();
    let not_run = v["interrupted"]["not_run"].as_u64().expect("not_run") as usize;
    assert_eq!(v["interrupted"]["signal"], "SIGTERM");
    assert!(not_run > 0 && searched + not_run == 48, "{searched} searched, {not_run} not");
    assert_eq!(v["cases"].as_u64(), Some(searched as u64));
    let printed = stdout(&o);
    assert!(!printed.contains("/0 avoidable"), "a scenario without a searched case: {printed}");
    if searched > 0 {
        assert!(printed.contains("cases avoidable"), "{printed}");
    } else {
        assert!(printed.contains("no case searched"), "{printed}");
    }
}

/// `ecam sweep` stopped by a signal during its first charge: that charge is left out, so
/// nothing is written, and the exit code says so (the charges that ended are written:
/// `tools/study/tests/interrupt.rs` and docs).
#[test]
fn a_sweep_stopped_in_its_first_charge_writes_nothing() {
    let d = scratch("interrupt-sweep");
    let json = d.join("s.json");
    let mut c = ecam();
    c.args(["sweep", "--charges", "1,3", "--jobs", "1", "--quiet", "--json"]).arg(&json);
    // 192 runs at the first charge take longer than this in any build
    let o = terminated_after(c, Duration::from_secs(2));
    terminated(&o, &["interrupted by SIGTERM: 2 of the 2 charges did not run: nothing written"]);
    assert!(!json.exists());
}

/// `ecam profile fit` stopped by a signal: the best of the profiles tried is not the fit, so
/// `--write` writes nothing, and the exit code says so.
#[test]
fn an_interrupted_profile_fit_writes_no_profile() {
    let d = scratch("interrupt-fit");
    let out = d.join("paper.toml");
    let mut c = ecam();
    c.args(["profile", "fit", "--jobs", "2", "--write"]).arg(&out);
    // 1620 profiles of 7 cases take minutes in any build; a few end in 10 s (a test build
    // tries one in about 3 s per job)
    let o = terminated_after(c, Duration::from_secs(10));
    terminated(
        &o,
        &[
            "interrupted by SIGTERM: ",
            " of the 1620 profiles did not run",
            "--write not written",
        ],
    );
    let said = stdout(&o);
    assert!(
        said.contains("best of ") && said.contains("profiles tried before SIGTERM (not the fit)"),
        "{said}"
    );
    assert!(!out.exists(), "a fit of part of the grid was written");
}
