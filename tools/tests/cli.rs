//! End-to-end tests of the `ecam` binary: the README's main command, its outputs, and clear
//! errors on bad input.

mod common;

use common::{ecam, repo, scratch, SCENARIO_8};

#[test]
fn run_case_i_writes_json_and_plots() {
    let d = scratch("case-i");
    let json = d.join("case-i.json");
    let svg = d.join("case-i.svg");
    let png = d.join("case-i.png");
    let out = ecam()
        .args(["run", "networks/highway-3lane/case-i.toml", "--json"])
        .arg(&json)
        .arg("--plot")
        .arg(&svg)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.starts_with("Case I [unicycle model, protection on]: "), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    let samples = v["samples"].as_array().expect("samples");
    assert!(samples.len() >= 3);
    assert_eq!(samples[0]["ego"][0].as_f64(), Some(7.0));
    assert_eq!(v["model"], "unicycle");
    assert!(v["replay"]
        .as_str()
        .expect("replay")
        .contains("ecam run networks/highway-3lane/case-i.toml"));
    // the paper's Case I: the ego first turns right (r < 0), later left (r > 0)
    let r: Vec<f64> = samples.iter().map(|s| s["u"][0].as_f64().expect("r")).collect();
    assert!(r[0] < 0.0, "first yaw-rate input {} should turn right", r[0]);
    assert!(r.iter().any(|&x| x > 0.0), "the ego should turn left later: {r:?}");
    let svg_text = std::fs::read_to_string(&svg).expect("svg written");
    assert!(svg_text.contains("<svg") && svg_text.contains("Case I"));
    let out = ecam()
        .args([
            "run",
            "networks/highway-3lane/case-i.toml",
            "--model",
            "bicycle",
            "--protection",
            "off",
            "--plot",
        ])
        .arg(&png)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("[bicycle model, protection off]"));
    let bytes = std::fs::read(&png).expect("png written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

/// A case with `cooperative` vehicles runs them as egos of one MPC (paper Case IV: the two
/// egos avoid the collision the ego alone cannot), an outcome line per ego; the JSON and the
/// plot are the cooperative run's; `--no-cooperative` controls the ego alone (it ran alone,
/// silently, before).
#[test]
fn run_of_a_cooperative_case_controls_every_ego() {
    let d = scratch("case-iv");
    let (json, svg) = (d.join("iv.json"), d.join("iv.svg"));
    let out = ecam()
        .args(["run", "networks/highway-2lane/case-iv.toml", "--json"])
        .arg(&json)
        .arg("--plot")
        .arg(&svg)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.starts_with("Case IV [unicycle model, protection on, 2 cooperating egos]: "),
        "{stdout}"
    );
    assert!(stdout.contains("\n  ego 0 (the scenario's ego): success"), "{stdout}");
    assert!(stdout.contains("\n  ego 1 (obstacle 1 of the file): success"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    assert_eq!(v["ego_sources"], serde_json::json!([null, 1]));
    assert_eq!(v["outcomes"].as_array().map(Vec::len), Some(2));
    assert_eq!(v["samples"][0]["egos"][1][1].as_f64(), Some(1.8));
    assert_eq!(
        v["replay"],
        "ecam run networks/highway-2lane/case-iv.toml --model unicycle --protection on --q 3 --qp auto"
    );
    assert!(std::fs::read_to_string(&svg)
        .expect("svg written")
        .contains("2 egos, cooperative MPC"));
    let out = ecam()
        .args(["run", "networks/highway-2lane/case-iv.toml", "--no-cooperative", "--json"])
        .arg(&json)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.starts_with("Case IV [unicycle model, protection on]: collision with obstacle 0"),
        "{stdout}"
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    assert!(v["replay"].as_str().expect("replay").ends_with(" --no-cooperative"));
}

/// `ecam run` prints the strict rule's collision beside a success by the paper's rule (scenario
/// 2 case 9: the paper's rule ends the run, the road is met later), as its JSON has them.
#[test]
fn run_prints_the_strict_rules_collision_after_a_paper_success() {
    let d = scratch("strict-line");
    let json = d.join("run.json");
    let out = ecam()
        .args(["run", "networks/highway-merge/scenario-2.toml", "--case", "9", "--json"])
        .arg(&json)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("JSON");
    let (paper, strict) = (&v["outcome"], &v["strict"]);
    assert_eq!(paper["result"], "success", "{v}");
    assert_eq!(strict["result"], "collision", "{strict}");
    let printed = String::from_utf8_lossy(&out.stdout);
    let t = |o: &serde_json::Value, key: &str| format!("{:.2}", o[key].as_f64().expect("a time"));
    assert!(
        printed.contains(&format!("success (no collision; ended at t = {} s", t(paper, "t_end")))
            && printed.contains(&format!(
                "; strict rule (every contact until t = 3 s): collision with road boundary 0 at t = {} s",
                t(strict, "t")
            )),
        "{printed}\n{v}"
    );
}

#[test]
fn field_plot_is_written() {
    let d = scratch("field-plot");
    let png = d.join("field.png");
    let out = ecam()
        .args(["field", "networks/highway-2lane/case-ii.toml", "--cells", "80", "--plot"])
        .arg(&png)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&png).expect("png written");
    assert!(bytes.len() > 1000 && &bytes[..4] == b"\x89PNG");
}

#[test]
fn bad_input_gives_a_clear_error_and_exit_code_2() {
    let d = scratch("bad-input");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\nroad = \"road.toml\"\n[ego]\nstate = [0.0, 1.0, 0.0]\n").expect("write");
    let out = ecam().arg("run").arg(&bad).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml"), "{err}");
    let out = ecam()
        .args(["run", "networks/highway-3lane/case-i.toml", "--case", "3"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--case 3 out of range"));
    let out = ecam()
        .args(["run", "networks/highway-3lane/case-i.toml", "--plot", "x.pdf"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains(".svg or .png"));
    let out = ecam().args(["run", "no/such/file.toml"]).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.toml"));
    // --set on a text field names the flag that sets it
    let out = ecam()
        .args(["run", "networks/highway-3lane/case-i.toml", "--set", "mpc.qp=1"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`mpc.qp` is text, not a number: give it with --qp"), "{err}");
    // a scenario copied without its road says where the road's path comes from; a misspelt
    // [sample] table is told the name
    let text = std::fs::read_to_string("../networks/highway-3lane/scenario-1.toml").expect("read");
    let copy = d.join("copy.toml");
    std::fs::write(&copy, &text).expect("write");
    let out = ecam().arg("run").arg(&copy).output().expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("road file (`road = \"road.toml\"`, relative to the scenario file)") && err.contains("cannot read"),
        "{err}"
    );
    std::fs::copy("../networks/highway-3lane/road.toml", d.join("road.toml")).expect("road");
    std::fs::write(&copy, text.replace("[sample]", "[sampel]")).expect("write");
    let out = ecam().arg("run").arg(&copy).output().expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown field `sampel`") && err.contains("`sample`"), "{err}");
    // a misspelt profile names the profiles there, in every command that takes one
    for args in [
        &["run", "networks/highway-3lane/case-i.toml", "--profile", "papr"][..],
        &["campaign", "--scenarios", "1", "--profile", "papr"],
        &["profile", "check", "papr"],
    ] {
        let out = ecam().args(args).output().expect("runs");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("profile `papr`: no file networks/profiles/papr.toml (the profiles there: paper)"),
            "{args:?}: {err}"
        );
    }
    // an HJ cache that is not there: an error (not a listing that exits 0) with the build command
    let out = ecam().args(["hj", "info", "--dir"]).arg(d.join("no-cache")).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let (printed, err) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(
        printed.contains("(build it with `ecam hj build --out ") && printed.contains("no-cache`)"),
        "{printed}"
    );
    assert!(err.contains("3 of the 3 value functions cannot be read"), "{err}");
}

#[test]
fn ga_campaign_is_reproducible_with_an_evaluation_budget() {
    let d = scratch("ga");
    // scenario 1's runs end in a few tenths of a second; t_max = 0.2 s keeps the debug build quick
    let run = |name: &str, seed: &str| -> serde_json::Value {
        let json = d.join(name);
        let out = ecam()
            .args([
                "campaign",
                "--controller",
                "ga",
                "--model",
                "unicycle",
                "--scenarios",
                "1",
                "--ga-evals",
                "6",
                "--ga-pop",
                "4",
                "--seed",
                seed,
                "--set",
                "sim.t_max=0.2",
                "--set",
                "sim.strict_until=0.2",
                "--quiet",
                "--json",
            ])
            .arg(&json)
            .output()
            .expect("runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("GA+APF (6 closed-loop evaluations per case)"), "{stdout}");
        // one scenario: the paper's figures, of all eight, are not beside it
        assert!(!stdout.contains("48.95 %") && stdout.contains("APF+MPC protection on"), "{stdout}");
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
        // wall times differ between runs; everything else must not
        v["wall_time_s"] = 0.into();
        for s in v["summaries"].as_array_mut().expect("summaries") {
            s["ga_time_mean_s"] = 0.into();
            s["ga_time_max_s"] = 0.into();
        }
        for c in v["cases"].as_array_mut().expect("cases") {
            assert_eq!(c["evaluations"], 6);
            c["ga_time_s"] = 0.into();
            c["final_run_s"] = 0.into();
        }
        v
    };
    let a = run("ga-a.json", "5");
    let b = run("ga-b.json", "5");
    let c = run("ga-c.json", "6");
    assert_eq!(a["cases"].as_array().map(|x| x.len()), Some(24));
    assert_eq!(a, b);
    assert_ne!(a["cases"], c["cases"]);
    // bad GA flags are named
    for (flag, val, msg) in [
        ("--ga-pop", "5", "--ga-pop 5"),
        ("--ga-evals", "0", "--ga-evals 0"),
        ("--budget-s=-1", "", "--budget-s -1"),
    ] {
        let out = ecam()
            .args(["campaign", "--controller", "ga", "--scenarios", "1", "--quiet", flag])
            .args((!val.is_empty()).then_some(val))
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(2), "{flag} {val}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(msg),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// `--baseline`: a baseline's JSON on the same cases becomes a column of the report; one that
/// misses cases, a JSON of something else, or of APF+MPC itself, is refused with the file
/// named.
#[test]
fn campaign_report_takes_baselines_on_the_same_cases_only() {
    let d = scratch("baselines");
    let ours = d.join("base-ours.json");
    let base = |extra: &[&str]| {
        let mut c = ecam();
        c.args(SCENARIO_8);
        c.args(extra);
        c.output().expect("runs")
    };
    let out = base(&["--json", ours.to_str().expect("utf-8 path")]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // a stand-in HJ baseline: our own results relabelled, with every other case a failure
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&ours).expect("json")).expect("valid");
    v["controller"] = "hj".into();
    let cases = v["cases"].as_array_mut().expect("cases");
    assert_eq!(cases.len(), 24);
    for (i, c) in cases.iter_mut().enumerate() {
        c["success"] = (i % 2 == 0).into();
    }
    let hj = d.join("base-hj.json");
    std::fs::write(&hj, serde_json::to_string(&v).expect("json")).expect("write");
    let dir = d.join("base-report");
    let out = base(&["--baseline", hj.to_str().expect("path"), "--report", dir.to_str().expect("path")]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("HJ reachability (unicycle"), "{stdout}");
    assert!(stdout.contains("50.00 %"), "{stdout}");
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report");
    assert!(md.contains("## Baselines on the same cases"), "{md}");
    assert!(md.contains("| 8 |") && md.contains("50.00 % / "), "{md}");
    // one scenario of eight: the paper's per-scenario values beside ours, not its averages
    // (of all eight scenarios)
    assert!(md.contains("45.83 %") && md.contains("29.17 %"), "{md}");
    for average in ["56.71 %", "57.81 %", "35.94 %", "6.24 %", "−43 %", "The paper (unicycle)"] {
        assert!(!md.contains(average), "{average} beside one scenario: {md}");
    }
    // the same cases with other settings: refused before any run
    let out = base(&["--set", "mpc.horizon=10", "--baseline", hj.to_str().expect("path")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("base-hj.json")
            && err.contains("ran with no --set or --profile, the campaign's with `--set mpc.horizon=10`"),
        "{err}"
    );
    // one case missing: refused, naming the file
    v["cases"].as_array_mut().expect("cases").pop();
    let short = d.join("base-short.json");
    std::fs::write(&short, serde_json::to_string(&v).expect("json")).expect("write");
    let out = base(&["--baseline", short.to_str().expect("path"), "--report", dir.to_str().expect("path")]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("base-short.json") && err.contains("1 of the campaign's cases missing"),
        "{err}"
    );
    // not a baseline at all: refused before any run
    let other = d.join("base-other.json");
    std::fs::write(&other, r#"{"controller": "mpc", "cases": []}"#).expect("write");
    let out = base(&["--baseline", other.to_str().expect("path")]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("base-other.json") && err.contains("not a campaign JSON"), "{err}");
    // APF+MPC beside itself: a baseline only as the ego alone of a cooperative study
    let out = base(&["--baseline", ours.to_str().expect("path")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("base-ours.json") && err.contains("--no-cooperative"),
        "{err}"
    );
}

/// A campaign run with `--set` records a replay command that reproduces the run: `ecam run`
/// takes the same `--set` (scenario 2 case 3 is a success at N = 20 and a road contact at
/// N = 14, so a replay that dropped the override would not match).
#[test]
fn campaign_replay_commands_carry_the_set_overrides() {
    let d = scratch("set-replay");
    let json = d.join("set-campaign.json");
    let out = ecam()
        .args([
            "campaign",
            "--model",
            "unicycle",
            "--protection",
            "on",
            "--scenarios",
            "2",
            "--no-bound",
            "--quiet",
        ])
        .args(["--set", "mpc.horizon=14", "--json"])
        .arg(&json)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("valid");
    let case = v["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .find(|c| c["case"] == 3)
        .expect("case 3")
        .clone();
    let replay = case["replay"].as_str().expect("replay");
    assert!(replay.ends_with("--set mpc.horizon=14"), "{replay}");
    let run = |args: &[&str]| {
        let doc = d.join("set-replay.json");
        let out = ecam().args(args).arg("--json").arg(&doc).output().expect("runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let d: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&doc).expect("json")).expect("valid");
        d
    };
    let args: Vec<&str> = replay.split(' ').skip(1).collect();
    let again = run(&args);
    assert_eq!(again["replay"].as_str(), Some(replay));
    assert_eq!(again["outcome"]["result"], "collision");
    assert_eq!(again["outcome"]["t"], case["t_end"]);
    assert_eq!(case["success"], false);
    // without the override the same case is a success
    let without = run(&args[..args.len() - 2]);
    assert_eq!(without["outcome"]["result"], "success");
}

/// A study of a file with `cooperative` vehicles runs each case with its egos (paper Case IV):
/// per-ego records, the report ego by ego with the egos' plot, the bound over both egos' inputs
/// (a bound of the ego alone against it is refused, the egos' is compared); `--no-cooperative`
/// runs the ego alone (Case II), with its replay saying so, and its JSON is a baseline of the
/// cooperative study. (How the egos' outcomes make the record's:
/// `campaign::tests`.)
#[test]
fn a_cooperative_study_runs_each_case_with_its_egos() {
    let d = scratch("cooperative-study");
    let (json, report, alone) = (d.join("c.json"), d.join("report"), d.join("alone.json"));
    let run = |extra: &[&str], json: &std::path::Path| {
        let out = ecam()
            .args([
                "campaign",
                "--quiet",
                "--model",
                "unicycle",
                "--file",
                "networks/highway-2lane/case-iv.toml",
            ])
            .args(extra)
            .arg("--json")
            .arg(json)
            .output()
            .expect("runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(json).expect("json written")).expect("valid json");
        (v, String::from_utf8_lossy(&out.stdout).into_owned())
    };
    let (v, said) = run(&["--report", report.to_str().expect("utf-8")], &json);
    assert!(
        said.contains("1 of the 1 cases run cooperatively (up to 2 egos each)")
            && said.contains("over all egos' inputs on the cooperative cases"),
        "{said}"
    );
    // the bound searched both egos' inputs: the case they avoid together is avoidable
    let bound = v["bound"].as_array().expect("bound");
    assert_eq!(bound.len(), 1, "{bound:?}");
    assert_eq!(bound[0]["avoidable"], serde_json::json!([[1, 0]]), "{bound:?}");
    let cases = v["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 2, "protection on and off");
    for c in cases {
        let egos = c["egos"].as_array().expect("per-ego records");
        assert_eq!(egos.len(), 2);
        assert_eq!(
            (egos[0]["source"].clone(), egos[1]["source"].clone()),
            (serde_json::Value::Null, 1.into())
        );
        assert!(c["replay"]
            .as_str()
            .expect("replay")
            .starts_with("ecam run networks/highway-2lane/case-iv.toml"));
        assert!(!c["replay"].as_str().expect("replay").contains("--no-cooperative"));
    }
    // Case IV: the two egos avoid what the ego alone (Case II) hits
    assert_eq!(cases[0]["protection"], "on");
    assert_eq!(cases[0]["success"], true, "{}", cases[0]);
    let md = std::fs::read_to_string(report.join("report.md")).expect("report written");
    assert!(
        md.contains("## Cooperative runs, ego by ego") && md.contains("| 1 (obstacle 1) |"),
        "{md}"
    );
    assert!(report.join("scenario-1.png").is_file(), "the egos' trajectory plot");
    let bound_against = |how: &str| {
        ecam()
            .args([
                "bound",
                "--quiet",
                "--random",
                "10",
                how,
                "--file",
                "networks/highway-2lane/case-iv.toml",
                "--against",
            ])
            .arg(&json)
            .output()
            .expect("runs")
    };
    let o = bound_against("--no-cooperative");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && e.contains("several cooperating egos"), "{e}");
    // searched cooperatively too, the bound compares: the cooperative run solved its case
    let o = bound_against("--first-moves");
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(said.contains("1/1 avoidable"), "{said}");
    let (v, _) = run(&["--no-cooperative", "--no-bound"], &alone);
    let c = &v["cases"][0];
    assert!(c.get("egos").is_none(), "{c}");
    assert_eq!(c["success"], false, "the ego alone is Case II: {c}");
    assert!(c["replay"].as_str().expect("replay").ends_with("--no-cooperative"), "{c}");
    // the ego alone beside the cooperative run in one report; not beside another study
    let beside = d.join("beside");
    run(
        &[
            "--baseline",
            alone.to_str().expect("utf-8"),
            "--report",
            beside.to_str().expect("utf-8"),
        ],
        &json,
    );
    let md = std::fs::read_to_string(beside.join("report.md")).expect("report written");
    assert!(
        md.contains("| scenario | APF+MPC, cooperative, protection on | APF+MPC, the ego alone (ours) |")
            && md.contains("| 1 (`case-iv.toml`) | 100.00 % / 0.00 % (1, 0 of 1) | 0.00 % / 0.00 % (0, 0 of 1) |"),
        "{md}"
    );
    let o = ecam()
        .args(["campaign", "--quiet", "--scenarios", "3", "--model", "unicycle", "--baseline"])
        .arg(&alone)
        .output()
        .expect("runs");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("run both on the same scenarios"), "{e}");
    // nor beside other settings
    let o = ecam()
        .args([
            "campaign",
            "--quiet",
            "--no-bound",
            "--model",
            "unicycle",
            "--file",
            "networks/highway-2lane/case-iv.toml",
        ])
        .args(["--set", "mpc.horizon=10", "--baseline"])
        .arg(&alone)
        .output()
        .expect("runs");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("run both with the same settings"), "{e}");
}

/// A scenario file of one's own in `d` (with the road it names): an oncoming car drifting
/// into the ego's lane, a grid of two ego speeds.
fn oncoming_file(d: &std::path::Path) -> std::path::PathBuf {
    std::fs::copy("../networks/two-lane-two-way/road.toml", d.join("road.toml")).expect("road");
    let mine = d.join("oncoming.toml");
    std::fs::write(
        &mine,
        "name = \"Oncoming drift\"\nroad = \"road.toml\"\n[ego]\nstate = [0.0, 1.8, 0.0, 20.0]\n\
         [[obstacle]]\nstate = [40.0, 5.4, 3.141592653589793, 15.0]\ninputs = [0.3, 0.0]\n\
         [grid]\n[[grid.axis]]\nfield = \"ego.state.3\"\nvalues = [15.0, 25.0]\n",
    )
    .expect("scenario");
    mine
}

/// A study of one's own scenario files (`--file`): every case of each file's grid, the files
/// named in the JSON and the report, no paper values beside ours; a bound against a campaign of
/// other files and `--file` with `--scenarios` are refused.
#[test]
fn campaign_of_ones_own_files() {
    let d = scratch("own-files");
    let mine = oncoming_file(&d);
    let (json, report) = (d.join("c.json"), d.join("report"));
    let out = ecam()
        .args(["campaign", "--no-bound", "--quiet", "--model", "unicycle", "--file"])
        .arg(&mine)
        .args(["--file", "networks/two-lane-two-way/case-wrong-way.toml", "--json"])
        .arg(&json)
        .arg("--report")
        .arg(&report)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    assert_eq!(v["files"][0].as_str(), mine.to_str());
    assert_eq!(v["files"][1], "networks/two-lane-two-way/case-wrong-way.toml");
    let cases = v["cases"].as_array().expect("cases");
    // 2 + 1 cases, protection on and off
    assert_eq!(cases.len(), 6);
    assert!(cases.iter().all(|c| c["scenario"] == 1 || c["scenario"] == 2));
    assert!(cases[0]["replay"].as_str().expect("replay").contains("oncoming.toml --case 0"));
    let md = std::fs::read_to_string(report.join("report.md")).expect("report written");
    assert!(
        md.contains("| 1 (`oncoming.toml`) |") && md.contains("| 2 (`case-wrong-way.toml`) |"),
        "{md}"
    );
    assert!(!md.contains("paper, on"), "no paper values beside one's own scenarios: {md}");
    assert!(
        md.contains("| scenario | case | model | protection | outcome | strict rule | replay |"),
        "{md}"
    );
    let refused = |args: &[&str], words: &[&str]| {
        let o = ecam().args(args).output().expect("runs");
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        for w in words {
            assert!(e.contains(w), "{w:?} not in {e}");
        }
    };
    // a bound compared with a campaign of other files
    let (mine_s, json_s) = (mine.to_str().expect("utf-8"), json.to_str().expect("utf-8"));
    refused(
        &["bound", "--quiet", "--random", "10", "--file", mine_s, "--against", json_s],
        &["--against", "the bound", "run both on the same scenarios"],
    );
    refused(
        &["campaign", "--file", "networks/highway-2lane/case-ii.toml", "--scenarios", "1"],
        &["cannot be used with"],
    );
}

/// The baselines on one's own files: `--controller hj` (with a small cache built here) and
/// `--controller ga` run a file's cases, their JSON names the file, an HJ record's replay
/// command (`ecam hj run`) gives its outcome, the GA prints and reports no paper values, and
/// both become the report's columns beside APF+MPC on the same file. HJ with the bicycle model,
/// either baseline on a cooperative file without --no-cooperative, and a GA JSON of one's own
/// file beside the paper's study are refused.
#[test]
fn baselines_run_on_ones_own_files() {
    let d = scratch("own-baselines");
    let mine = oncoming_file(&d);
    let ok = |args: &[&std::ffi::OsStr]| -> String {
        let o = ecam().args(args).output().expect("runs");
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let os = |s: &'static str| std::ffi::OsStr::new(s);
    let cache = d.join("hj-cache");
    let grid = ["--grid", "6d=7,7,6,6,6,6", "--grid", "4d=11,11,11,11"];
    let mut build = vec![
        os("hj"),
        os("build"),
        os("--horizon"),
        os("0.5"),
        os("--scheme"),
        os("first"),
        os("--quiet"),
    ];
    build.extend(grid.map(os));
    build.extend([os("--out"), cache.as_os_str()]);
    ok(&build);
    let (hj, ga) = (d.join("hj.json"), d.join("ga.json"));
    let (cache_s, mine_s) = (cache.to_str().expect("utf-8"), mine.to_str().expect("utf-8"));
    let hj_campaign = [
        "campaign",
        "--controller",
        "hj",
        "--model",
        "unicycle",
        "--protection",
        "on",
        "--no-bound",
        "--quiet",
    ];
    let mut args: Vec<&std::ffi::OsStr> = hj_campaign.map(os).to_vec();
    args.extend([
        os("--hj-cache"),
        cache.as_os_str(),
        os("--file"),
        mine.as_os_str(),
        os("--json"),
        hj.as_os_str(),
    ]);
    ok(&args);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&hj).expect("HJ JSON")).expect("JSON");
    assert_eq!(v["files"][0].as_str(), Some(mine_s));
    let cases = v["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 2);
    for c in cases {
        let replay = c["replay"].as_str().expect("replay");
        assert_eq!(
            replay,
            format!("ecam hj run {mine_s} --case {} --cache {cache_s}", c["case"]),
            "the HJ record replays with `ecam hj run`"
        );
        let words: Vec<&std::ffi::OsStr> = replay.split(' ').skip(1).map(std::ffi::OsStr::new).collect();
        let printed = ok(&words);
        let t = format!("t = {:.2} s", c["t_end"].as_f64().expect("t_end"));
        match c["collided_with"].as_str() {
            Some(what) => assert!(printed.contains(&format!("collision with {what} at {t}")), "{c}: {printed}"),
            None => assert!(
                c["success"].as_bool().expect("success") && printed.contains(&format!("success (no collision; ended at {t}")),
                "{c}: {printed}"
            ),
        }
    }
    let printed = ok(&[
        os("campaign"),
        os("--controller"),
        os("ga"),
        os("--model"),
        os("unicycle"),
        os("--ga-evals"),
        os("4"),
        os("--ga-pop"),
        os("4"),
        os("--quiet"),
        os("--file"),
        mine.as_os_str(),
        os("--json"),
        ga.as_os_str(),
        os("--report"),
        d.join("ga-report").as_os_str(),
    ]);
    assert!(
        printed.contains("GA+APF (4 closed-loop evaluations per case)") && !printed.contains("paper"),
        "{printed}"
    );
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&ga).expect("GA JSON")).expect("JSON");
    assert_eq!(g["files"][0].as_str(), Some(mine_s));
    let md = std::fs::read_to_string(d.join("ga-report/ga-report.md")).expect("GA report");
    assert!(!md.contains("paper") && md.contains("| 1 (`oncoming.toml`) | 2 |"), "{md}");
    let report = d.join("report");
    // the same file, its path spelt otherwise
    let spelt = d.join(".").join("oncoming.toml");
    ok(&[
        os("campaign"),
        os("--model"),
        os("unicycle"),
        os("--no-bound"),
        os("--quiet"),
        os("--file"),
        spelt.as_os_str(),
        os("--baseline"),
        hj.as_os_str(),
        os("--baseline"),
        ga.as_os_str(),
        os("--report"),
        report.as_os_str(),
    ]);
    let md = std::fs::read_to_string(report.join("report.md")).expect("report");
    assert!(
        md.contains("| scenario | APF+MPC, protection on | HJ reachability (ours) | GA+APF (ours) |")
            && md.contains("| 1 (`oncoming.toml`) |"),
        "{md}"
    );
    assert!(!md.contains("paper, HJ"), "{md}");
    let refused = |args: &[&str], words: &[&str]| {
        let o = ecam().args(args).output().expect("runs");
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        for w in words {
            assert!(e.contains(w), "{w:?} not in {e}");
        }
    };
    refused(
        &["campaign", "--controller", "hj", "--hj-cache", cache_s, "--file", mine_s, "--quiet"],
        &["--controller hj with --model both", "unicycle model only", "give --model unicycle"],
    );
    for controller in ["hj", "ga"] {
        refused(
            &[
                "campaign",
                "--controller",
                controller,
                "--model",
                "unicycle",
                "--hj-cache",
                cache_s,
                "--quiet",
                "--file",
                "networks/highway-2lane/case-iv.toml",
            ],
            &[
                &format!("--controller {controller} with networks/highway-2lane/case-iv.toml"),
                "only APF+MPC controls several egos",
                "--no-cooperative",
            ],
        );
    }
    refused(
        &[
            "campaign",
            "--scenarios",
            "1",
            "--model",
            "unicycle",
            "--quiet",
            "--baseline",
            ga.to_str().expect("utf-8"),
        ],
        &[
            "--baseline",
            "ga.json",
            "it ran",
            "oncoming.toml",
            "the campaign the paper's scenarios",
        ],
    );
}

/// `ecam run FILE --profile NAME` reads the profile of the networks folder holding FILE (as a
/// campaign with `--networks` does, so that its replay commands run from anywhere), not only
/// ./networks/profiles.
#[test]
fn run_reads_the_profile_beside_its_scenario_file() {
    let d = scratch("profile-beside");
    let folder = d.join("networks/highway-3lane");
    std::fs::create_dir_all(&folder).expect("dir");
    std::fs::create_dir_all(d.join("networks/profiles")).expect("dir");
    for f in ["case-i.toml", "road.toml"] {
        std::fs::copy(repo().join("networks/highway-3lane").join(f), folder.join(f)).expect("copy");
    }
    let paper = std::fs::read_to_string(repo().join("networks/profiles/paper.toml")).expect("read");
    std::fs::write(
        d.join("networks/profiles/wide.toml"),
        paper.replace("name = \"paper\"", "name = \"wide\""),
    )
    .expect("write");
    assert!(!repo().join("networks/profiles/wide.toml").exists());
    let json = d.join("run.json");
    let out = ecam()
        .arg("run")
        .arg(folder.join("case-i.toml"))
        .args([
            "--profile",
            "wide",
            "--set",
            "sim.t_max=0.2",
            "--set",
            "sim.strict_until=0.2",
            "--json",
        ])
        .arg(&json)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    assert!(v["replay"].as_str().expect("replay").ends_with("--profile wide"), "{v}");
}
