//! Integration tests against real SUMO (libsumo 1.28 from the repo's venv), no mocks.
//!
//! libsumo is one simulation per process, so every test runs the `ecam-sumo` binary in its own
//! process and reads its JSON report; the tests themselves may run in parallel.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[path = "../../tools/tests/common/scratch.rs"]
mod scratch;
use scratch::Scratch;

/// A fresh scratch directory for one test (removed when the test passes).
fn scratch(name: &str) -> Scratch {
    Scratch::new("ecam-sumo-tests", name)
}

fn ecam_sumo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ecam-sumo"))
        .args(args)
        .current_dir(repo())
        .output()
        .expect("run ecam-sumo")
}

/// Run an experiment and return its JSON report.
fn experiment(file: &str, extra: &[&str], tag: &str) -> Value {
    let d = scratch(&format!("run-{tag}"));
    let json = d.join("report.json");
    let j = json.display().to_string();
    let mut args = vec![file, "--json", &j, "--standalone"];
    args.extend_from_slice(extra);
    let out = ecam_sumo(&args);
    assert!(
        out.status.success(),
        "ecam-sumo {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("JSON report")
}

fn ego<'a>(r: &'a Value, id: &str) -> &'a Value {
    r["egos"]
        .as_array()
        .and_then(|a| a.iter().find(|e| e["id"] == id))
        .expect("ego in report")
}

#[test]
fn every_network_loads_and_a_vehicle_drives_its_route() {
    let cases = [
        ("highway-3lane", "r_east"),
        ("highway-2lane", "r_east"),
        ("highway-merge", "r_ramp"),
        ("intersection", "r_south_left"),
        ("curved-road", "r_east_north"),
        ("two-lane-two-way", "r_west"),
    ];
    for (net, route) in cases {
        let cfg = format!("networks/{net}/{net}.sumocfg");
        let out = ecam_sumo(&["drive", &cfg, "--route", route, "--seconds", "30"]);
        assert!(out.status.success(), "{net}: {}", String::from_utf8_lossy(&out.stderr));
        let v: Value = serde_json::from_slice(&out.stdout).expect("drive JSON");
        let edges: Vec<&str> = v["edges"].as_array().expect("edges").iter().filter_map(|e| e.as_str()).collect();
        let route_edges: Vec<&str> = v["route_edges"]
            .as_array()
            .expect("route")
            .iter()
            .filter_map(|e| e.as_str())
            .collect();
        assert!(!edges.is_empty(), "{net}: the vehicle never appeared");
        assert_eq!(edges[..], route_edges[..edges.len()], "{net}: left its route");
        let d = v["distance"].as_f64().expect("distance");
        assert!(d > 250.0, "{net}: drove only {d:.1} m in 30 s");
    }
}

#[test]
fn red_light_runner_hits_the_uncontrolled_ego_but_not_the_ecam_ego() {
    let file = "networks/intersection/sumo-red-light.toml";
    let plain = experiment(file, &["--uncontrolled"], "red-plain");
    let e = ego(&plain, "ego");
    assert_eq!(e["outcome"]["result"], "collision", "{}", e["outcome"]);
    assert_eq!(e["outcome"]["with"], "runner");
    // SUMO itself reports it (a junction collision), and the footprints do overlap
    assert_eq!(e["sumo_reported"]["with"], "runner", "{}", e["sumo_reported"]);
    assert_eq!(e["sumo_reported"]["footprints_overlap"], true);
    assert!(plain["sumo_collisions"].as_array().is_some_and(|c| !c.is_empty()));

    let ecam = experiment(file, &[], "red-ecam");
    let e = ego(&ecam, "ego");
    assert_eq!(e["outcome"]["result"], "success", "{}", e["outcome"]);
    assert!(e["engaged_at"].as_f64().is_some(), "ecam never engaged");
    assert!(e["sumo_reported"].is_null(), "SUMO saw a collision: {}", e["sumo_reported"]);
    // the standalone simulator solves the same case
    assert_eq!(ecam["standalone"]["success"][0], true, "{}", ecam["standalone"]["outcomes"]);
}

/// Largest distance between the SUMO and the standalone ego positions at common sample times.
fn max_deviation(sumo: &Value, alone: &Value) -> (f64, usize) {
    let s = sumo["samples"].as_array().expect("samples");
    let a = alone.as_array().expect("trajectory");
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for x in s {
        let t = x["t"].as_f64().expect("t");
        if let Some(y) = a.iter().find(|y| (y[0].as_f64().unwrap_or(f64::NAN) - t).abs() < 1e-6) {
            let (sx, sy) = (x["state"][0].as_f64().expect("x"), x["state"][1].as_f64().expect("y"));
            let (ax, ay) = (y[1].as_f64().expect("x"), y[2].as_f64().expect("y"));
            worst = worst.max((sx - ax).hypot(sy - ay));
            n += 1;
        }
    }
    (worst, n)
}

/// The standalone collision time from its one-line summary.
fn standalone_collision_time(text: &str) -> f64 {
    text.split("at t = ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("standalone collision time")
}

/// The experiment reproduces the standalone run: same outcome (collision with `with`, driver zone
/// not hit), same collision time, ego trajectory within `tol` m at every common control step.
fn matches_standalone(file: &str, tag: &str, with: &str, tol: f64) {
    let r = experiment(file, &[], tag);
    let e = ego(&r, "ego");
    let o = &e["outcome"];
    assert_eq!(o["result"], "collision", "{o}");
    assert_eq!(o["with"], with);
    assert_eq!(o["driver_zone"], false);
    assert_eq!(e["engaged_at"].as_f64(), Some(0.0));
    let alone = &r["standalone"];
    assert_eq!(alone["success"][0], false);
    let text = alone["outcomes"][0].as_str().expect("outcome");
    assert!(
        text.contains("collision with obstacle 0") && text.contains("driver zone not hit"),
        "{text}"
    );
    let (t_sumo, t_alone) = (o["t"].as_f64().expect("t"), standalone_collision_time(text));
    assert!(
        (t_sumo - t_alone).abs() < 0.006,
        "collision at {t_sumo} s in SUMO, {t_alone} s standalone"
    );
    let (dev, n) = max_deviation(e, &alone["trajectories"][0]);
    assert!(n >= 5, "only {n} common samples");
    assert!(dev <= tol, "ego trajectory deviates {dev:.4} m from the standalone run");
}

#[test]
fn case_i_loss_of_control_matches_the_standalone_run() {
    // Tolerance: 1 mm at every common control step, collision time within one plant sub-step
    // (0.005 s; the summary rounds to 0.01 s). Measured: 0.0 m, 0.39 s in both. The obstacle's
    // inputs are known to the MPC (`known_inputs`, as in the standalone run); with the bridge's
    // estimate instead, the MPC sees the loss of control one step late (docs/sumo.md).
    matches_standalone("networks/highway-3lane/sumo-case-i.toml", "case-i", "loc", 1e-3);
}

#[test]
fn case_iii_intersection_violator_matches_the_standalone_run() {
    matches_standalone("networks/intersection/sumo-case-iii.toml", "case-iii", "violator", 1e-3);
}

#[test]
fn case_ii_one_ego_alone_hits_the_stopped_car_as_standalone() {
    let r = experiment("networks/highway-2lane/sumo-case-iv.toml", &["--egos", "1"], "case-ii");
    let e = ego(&r, "ego1");
    assert_eq!(e["outcome"]["result"], "collision", "{}", e["outcome"]);
    assert_eq!(e["outcome"]["with"], "stopped");
    assert_eq!(r["standalone"]["success"][0], false);
}

/// The paper's Case IV in SUMO: two cooperating egos avoid what one cannot (met since the
/// controller's sub-stepped escape check; before it they touched at t = 0.61 s).
#[test]
fn case_iv_two_cooperating_egos_avoid_the_collision() {
    let r = experiment(
        "networks/highway-2lane/sumo-case-iv.toml",
        &["--egos", "2", "--cooperative"],
        "case-iv",
    );
    for id in ["ego1", "ego2"] {
        let e = ego(&r, id);
        assert_eq!(e["outcome"]["result"], "success", "{id}: {}", e["outcome"]);
    }
}

/// Case IV with the yaw-rate limit at 1 rad/s (case-iv-r1.toml), where the standalone
/// cooperative run avoids the collision that one ego alone cannot (docs/cooperative.md): the same
/// in SUMO. SUMO's lane-based collision check reports contacts between the two egos driving
/// side by side in adjacent lanes; the outcome is ecam's footprint check (docs/sumo.md).
#[test]
fn case_iv_r1_two_cooperating_egos_avoid_the_collision_one_ego_cannot() {
    let one = experiment("networks/highway-2lane/sumo-case-iv-r1.toml", &["--egos", "1"], "case-iv-r1-one");
    let e = ego(&one, "ego1");
    assert_eq!(e["outcome"]["result"], "collision", "{}", e["outcome"]);
    let r = experiment(
        "networks/highway-2lane/sumo-case-iv-r1.toml",
        &["--egos", "2", "--cooperative"],
        "case-iv-r1-two",
    );
    for id in ["ego1", "ego2"] {
        let e = ego(&r, id);
        assert_eq!(e["outcome"]["result"], "success", "{id}: {}", e["outcome"]);
    }
}

#[test]
fn vanishing_vehicles_are_events_not_crashes() {
    let file = repo().join("sumo-bridge/tests/data/vanish.toml");
    let r = experiment(&file.display().to_string(), &[], "vanish");
    // ego "leaving" reaches the end of its route and leaves the network
    let e = ego(&r, "leaving");
    assert_eq!(e["outcome"]["result"], "arrived", "{}", e["outcome"]);
    // the other ego drives on; the two breakers were removed mid-run (one while ecam placed it
    // off SUMO's control, one driven by SUMO)
    let e = ego(&r, "ego");
    assert_eq!(e["outcome"]["result"], "success", "{}", e["outcome"]);
    let events: Vec<String> = r["events"]
        .as_array()
        .expect("events")
        .iter()
        .map(|v| format!("{} {}", v["vehicle"].as_str().unwrap_or(""), v["what"].as_str().unwrap_or("")))
        .collect();
    for want in ["loc removed", "braker removed", "leaving ego arrived"] {
        assert!(events.iter().any(|e| e.starts_with(want)), "no event {want:?} in {events:?}");
    }
    assert!(
        r["steps"].as_u64().is_some_and(|s| s >= 40),
        "the run stopped early: {}",
        r["steps"]
    );
}

#[test]
fn bad_config_path_is_a_clear_error_and_a_clean_exit() {
    // a missing experiment file
    let out = ecam_sumo(&["networks/nowhere/sumo-missing.toml"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("networks/nowhere/sumo-missing.toml"), "{err}");

    // a scenario file of the standalone simulator instead of an experiment: told so
    let out = ecam_sumo(&["networks/intersection/case-iii.toml"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("case-iii.toml: a scenario file of the standalone simulator") && err.contains("sumo-*.toml"),
        "{err}"
    );

    // an experiment whose .sumocfg does not exist
    let dir = scratch("badcfg");
    std::fs::create_dir_all(&dir).expect("dir");
    let case = repo().join("networks/highway-3lane/case-i.toml");
    let scen = dir.join("sumo-bad.toml");
    let text = |cfg: &str| {
        format!(
            "name = \"bad\"\nsumocfg = \"{cfg}\"\ncase = \"{}\"\n[[ego]]\nid = \"ego\"\nroute = \"r_east\"\n",
            case.display()
        )
    };
    std::fs::write(&scen, text("missing.sumocfg")).expect("write");
    let out = ecam_sumo(&[&scen.display().to_string()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sumocfg") && err.contains("missing.sumocfg"), "{err}");

    // a .sumocfg that exists but names a network file that does not: SUMO itself fails to start
    std::fs::write(
        dir.join("broken.sumocfg"),
        "<configuration><input><net-file value=\"no-such.net.xml\"/></input></configuration>\n",
    )
    .expect("write");
    std::fs::write(&scen, text("broken.sumocfg")).expect("write");
    let child = Command::new(env!("CARGO_BIN_EXE_ecam-sumo"))
        .arg(&scen)
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run ecam-sumo");
    let own_log = std::env::temp_dir().join(format!("ecam-sumo-{}.log", child.id()));
    let out = child.wait_with_output().expect("ecam-sumo ends");
    assert_eq!(out.status.code(), Some(1), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("libsumo.start(") && err.contains("broken.sumocfg"), "{err}");
    // the error log the bridge named for SUMO is gone, though SUMO failed to start
    assert!(!own_log.exists(), "{} left behind", own_log.display());
}

#[test]
fn a_case_of_a_paper_scenario_grid_runs_like_the_standalone_case() {
    // scenario 1 (Case I's grid): the ego is engaged at t = 0 and hit as in the standalone run
    let r = experiment("networks/highway-3lane/sumo-scenario-1.toml", &["--case", "4"], "scenario-1-case-4");
    let e = ego(&r, "ego");
    assert_eq!(e["outcome"]["result"], "collision", "{}", e["outcome"]);
    assert_eq!(e["outcome"]["with"], "obstacle0");
    assert_eq!(r["standalone"]["success"][0], false);
    let t_alone = standalone_collision_time(r["standalone"]["outcomes"][0].as_str().expect("outcome"));
    let t_sumo = e["outcome"]["t"].as_f64().expect("t");
    assert!(
        (t_sumo - t_alone).abs() < 0.006,
        "collision at {t_sumo} s in SUMO, {t_alone} s standalone"
    );
    // a grid without a case index is refused with the reason; so is a case beyond the grid
    let out = ecam_sumo(&["networks/highway-3lane/sumo-scenario-1.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a grid of 24 cases"));
    let out = ecam_sumo(&["networks/highway-3lane/sumo-scenario-1.toml", "--case", "24"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--case 24: the case file has 24 case(s), 0..=23"), "{err}");
}

fn max_speed(e: &Value) -> f64 {
    e["samples"]
        .as_array()
        .expect("samples")
        .iter()
        .filter_map(|s| s["state"][3].as_f64())
        .fold(0.0, f64::max)
}

/// Hand-back (issue 14 item 3): after the swerve the ego is steered back to a lane centre and
/// returned to SUMO, and 60 s in heavy traffic (background ×5) end without a collision, a road
/// departure or a stopped ego being hit, at no more than the lane's speed.
#[test]
fn the_ego_is_handed_back_and_survives_60_s_of_heavy_traffic() {
    let d = scratch("heavy");
    for (file, tag) in [
        ("networks/highway-2lane/sumo-sudden-stop.toml", "heavy-sudden-stop"),
        ("networks/intersection/sumo-red-light.toml", "heavy-red-light"),
    ] {
        let json = d.join(format!("{tag}.json"));
        let j = json.display().to_string();
        let out = ecam_sumo(&[file, "--steps", "1200", "--background", "5", "--json", &j]);
        assert!(out.status.success(), "{file}: {}", String::from_utf8_lossy(&out.stderr));
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("JSON");
        let e = ego(&r, "ego");
        let result = e["outcome"]["result"].as_str().unwrap_or("?");
        assert!(result == "success" || result == "arrived", "{file}: {}", e["outcome"]);
        assert!(e["engaged_at"].as_f64().is_some(), "{file}: ecam never engaged");
        let rel = e["releases"].as_array().expect("releases");
        assert!(!rel.is_empty(), "{file}: never handed back: {:?}", r["events"]);
        for x in rel {
            assert!(x["lateral"].as_f64().is_some_and(|d| d.abs() <= 0.3), "{x}");
            // a lane of an edge, never one inside a junction (no route starts there)
            assert!(x["lane"].as_str().is_some_and(|l| !l.is_empty() && !l.starts_with(':')), "{x}");
        }
        let v = max_speed(e);
        assert!(v <= 34.0, "{file}: reached {v} m/s");
        // SUMO reports no collision of the ego either
        assert!(e["sumo_reported"].is_null(), "{file}: {}", e["sumo_reported"]);
    }
}

/// An ego that ecam takes off its route in a city grid is handed back all the same, on the lane
/// it is near, and SUMO routes it back to its route; the road derived around the route grows with
/// it. Before: ecam drove the ego straight through the junction where its route turned, the
/// hand-back chose the route's lane 170 m away and steered the ego through a block into a road
/// boundary at 81.8 s; with the road given everywhere, ecam kept the ego (stopped in the next
/// junction) for the rest of the run, the queue behind it holding the threat-over rule.
#[test]
fn an_ego_taken_off_its_route_is_handed_back_and_routed_back_by_sumo() {
    let d = scratch("off-route");
    let json = d.join("off-route.json");
    let j = json.display().to_string();
    let out = ecam_sumo(&["sumo-bridge/tests/data/long-drive.toml", "--steps", "1400", "--json", &j]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("JSON");
    let e = ego(&r, "ego");
    assert_eq!(e["outcome"]["result"], "success", "{}", e["outcome"]);
    let events: Vec<&str> = r["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter_map(|v| v["what"].as_str())
        .collect();
    assert!(
        events.iter().any(|w| w.contains("off its route: SUMO routes it back")),
        "{events:?}"
    );
    assert!(events.iter().any(|w| w.starts_with("road extended")), "{events:?}");
    // every engagement ends in a hand-back within the 70 s: the ego is SUMO's at the end
    let engaged = events.iter().filter(|w| w.starts_with("ecam engaged")).count();
    let releases = e["releases"].as_array().expect("releases");
    assert!(
        engaged >= 1 && releases.len() == engaged,
        "{engaged} engagements, {} releases: {events:?}",
        releases.len()
    );
    assert!(
        releases.iter().all(|x| x["lane"].as_str().is_some_and(|l| !l.starts_with(':'))),
        "{releases:?}"
    );
    let last = e["samples"].as_array().and_then(|s| s.last()).expect("samples");
    assert_eq!(last["mode"], "sumo", "{last}");
}

/// The warm-up keeps the signal plan as the experiment declares it (issue 14 item 4): after 60 s
/// the ego still has green (the signal is switched), so the uncontrolled ego is hit by the runner.
#[test]
fn after_a_warm_up_the_red_light_runner_still_runs_a_red_light() {
    let r = experiment(
        "networks/intersection/sumo-red-light.toml",
        &["--uncontrolled", "--warmup", "60", "--background", "1"],
        "red-warm",
    );
    let e = ego(&r, "ego");
    assert_eq!(e["outcome"]["result"], "collision", "{}", e["outcome"]);
    assert_eq!(e["outcome"]["with"], "runner");
    let events = r["events"].as_array().expect("events");
    assert!(
        events
            .iter()
            .any(|v| v["what"].as_str().is_some_and(|w| w.contains("green for the ego"))),
        "{events:?}"
    );
    // times in SUMO's clock as well
    let off = r["sumo_time_offset"].as_f64().expect("offset");
    assert!(off > 60.0, "{off}");
    let s = &e["samples"][3];
    assert!((s["sumo_t"].as_f64().expect("sumo_t") - s["t"].as_f64().expect("t") - off).abs() < 1e-9);
}

/// Faults (issue 14 item 7): SIGTERM and SIGINT end the run cleanly — SUMO closed (the FCD file
/// complete), the JSON written with what was run and why it ended; a closed stdout loses nothing.
#[test]
fn signals_end_the_run_cleanly_and_a_closed_stdout_loses_nothing() {
    let d = scratch("signals");
    for (sig, name) in [("TERM", "SIGTERM"), ("INT", "SIGINT")] {
        let json = d.join(format!("sig-{sig}.json"));
        let fcd = d.join(format!("sig-{sig}.fcd.xml"));
        // SUMO drives the ego (`--uncontrolled`): the run lasts until t_max (about 100 s of wall
        // time), whatever the controller would meet in 3000 s of dense traffic
        let mut child = Command::new(env!("CARGO_BIN_EXE_ecam-sumo"))
            .args(["sumo-bridge/tests/data/long-drive.toml", "--uncontrolled"])
            .arg("--json")
            .arg(&json)
            .arg("--fcd")
            .arg(&fcd)
            .current_dir(repo())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn");
        // let it run a little (its JSON's steps count only after the egos are in), then signal it
        std::thread::sleep(std::time::Duration::from_secs(4));
        let kill = Command::new("kill")
            .args([&format!("-{sig}"), &child.id().to_string()])
            .status()
            .expect("kill");
        assert!(kill.success());
        let status = child.wait().expect("wait");
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("JSON written")).expect("valid JSON");
        assert_eq!(r["ended"], format!("signal {name}"), "{}", r["ended"]);
        assert_eq!(status.code(), Some(1), "{name}: {status:?}");
        assert!(r["steps"].as_u64().is_some_and(|s| s > 0));
        let text = std::fs::read_to_string(&fcd).expect("FCD");
        assert!(
            text.trim_end().ends_with("</fcd-export>"),
            "{name}: FCD cut: …{}",
            &text[text.len().saturating_sub(200)..]
        );
    }
    // stdout closed before the report is printed: exit 0 and the JSON is there
    let json = d.join("closed-stdout.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ecam-sumo"))
        .args(["networks/intersection/sumo-red-light.toml", "--json"])
        .arg(&json)
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    let status = child.wait().expect("wait");
    assert!(status.success(), "{status:?}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("JSON")).expect("valid JSON");
    assert_eq!(r["ended"], "t_max");
}

/// A flow of the route files that makes a vehicle with an ego's id later in the run ends the run
/// with SUMO's reason, and the JSON keeps everything run until then.
#[test]
fn a_route_file_vehicle_with_an_ego_id_ends_the_run_with_the_reason() {
    let dir = scratch("idclash");
    std::fs::create_dir_all(&dir).expect("dir");
    let net = repo().join("networks/highway-2lane");
    std::fs::write(
        dir.join("clash.rou.xml"),
        r#"<routes><vType id="car" length="4.5" width="1.8"/><route id="r_east" edges="hw_in hw"/>
<flow id="f" type="car" route="r_east" begin="0" end="100" period="1"/></routes>"#,
    )
    .expect("routes");
    std::fs::write(
        dir.join("clash.sumocfg"),
        format!(
            r#"<configuration><input><net-file value="{}"/><route-files value="clash.rou.xml"/></input></configuration>"#,
            net.join("highway-2lane.net.xml").display()
        ),
    )
    .expect("cfg");
    let scen = dir.join("sumo-clash.toml");
    std::fs::write(
        &scen,
        format!(
            "name = \"clash\"\nsumocfg = \"clash.sumocfg\"\ncase = \"{}\"\nvtype = \"car\"\nt_max = 6.0\n[[ego]]\nid = \"f.3\"\nroute = \"r_east\"\nstate = [20.0, 1.8, 0.0, 25.0]\n",
            net.join("case-sudden-stop.toml").display()
        ),
    )
    .expect("scenario");
    let json = dir.join("clash.json");
    let out = ecam_sumo(&[&scen.display().to_string(), "--json", &json.display().to_string()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("Another vehicle with the id 'f.3' exists"), "{err}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("JSON kept")).expect("valid JSON");
    assert!(r["ended"].as_str().is_some_and(|e| e.starts_with("error")), "{}", r["ended"]);
    assert!(r["steps"].as_u64().is_some_and(|s| s >= 10), "{}", r["steps"]);
}

/// SUMO conventions (issue 14 item 6): the user's sumocfg wins unless the experiment sets an
/// option (a note says so); `--no-warnings false` in sumo_options works; any vType, with a
/// warning when it is not ecam's body; a route given as edges; the user's demand kept.
#[test]
fn the_sumocfg_wins_any_vtype_and_routes_as_edges() {
    let dir = scratch("conventions");
    std::fs::create_dir_all(&dir).expect("dir");
    let net = repo().join("networks/highway-2lane");
    std::fs::write(
        dir.join("own.rou.xml"),
        r#"<routes><vType id="big" length="6.0" width="2.2"/><vType id="car" length="4.5" width="1.8"/>
<flow id="mine" type="car" begin="0" end="100" vehsPerHour="1800" from="hw_in" to="hw"/></routes>"#,
    )
    .expect("routes");
    std::fs::write(
        dir.join("own.sumocfg"),
        format!(
            r#"<configuration><input><net-file value="{}"/><route-files value="own.rou.xml"/></input>
<time><step-length value="0.1"/></time><processing><collision.action value="warn"/></processing>
<report><error-log value="own.log"/></report></configuration>"#,
            net.join("highway-2lane.net.xml").display()
        ),
    )
    .expect("cfg");
    let scen = dir.join("sumo-own.toml");
    std::fs::write(
        &scen,
        format!(
            "name = \"own\"\nsumocfg = \"own.sumocfg\"\ncase = \"{}\"\nvtype = \"big\"\nt_max = 2.0\nwarmup = 5.0\nsumo_options = [\"--no-warnings\", \"false\", \"--tripinfo-output\", \"trips.xml\"]\n[[ego]]\nid = \"ego\"\nedges = [\"hw_in\", \"hw\"]\nstate = [0.0, 1.8, 0.0, 20.0]\n",
            net.join("case-sudden-stop.toml").display()
        ),
    )
    .expect("scenario");
    let r = experiment(&scen.display().to_string(), &[], "conventions");
    let notes: Vec<&str> = r["notes"].as_array().expect("notes").iter().filter_map(|n| n.as_str()).collect();
    assert!(
        notes.iter().any(|n| n.contains("--step-length 0.05") && n.contains("0.1")),
        "{notes:?}"
    );
    assert!(notes.iter().any(|n| n.contains("vType 'big' is 6 × 2.2 m")), "{notes:?}");
    let cmd: Vec<&str> = r["sumo_command"]
        .as_array()
        .expect("command")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    assert_eq!(cmd.iter().filter(|a| **a == "--no-warnings").count(), 1, "{cmd:?}");
    assert!(!cmd.contains(&"--collision.action"), "the sumocfg's collision.action wins: {cmd:?}");
    assert!(!cmd.contains(&"--scale"), "the user's demand is kept: {cmd:?}");
    // the tripinfo file is relative to the experiment file
    assert!(dir.join("trips.xml").exists(), "{cmd:?}");
    // the user's error log is the bridge's too, and stays (in the temporary directory as here)
    assert!(dir.join("own.log").exists(), "{cmd:?}");
    // the demand of the user's route file drives in the network during the warm-up
    let ev = r["events"].as_array().expect("events");
    let warm = ev
        .iter()
        .find_map(|v| v["what"].as_str().filter(|w| w.contains("warm-up")))
        .expect("warm-up event");
    assert!(!warm.starts_with("after 5 s of warm-up: 0 background"), "{warm}");
}

/// A trigger that never fires is an event, and the ego's "success" is inconclusive: the
/// emergency the experiment declares never happened.
#[test]
fn a_trigger_that_never_fires_makes_the_run_inconclusive() {
    let dir = scratch("never");
    std::fs::create_dir_all(&dir).expect("dir");
    let net = repo().join("networks/intersection");
    let text = std::fs::read_to_string(net.join("sumo-red-light.toml")).expect("file");
    let text = text
        .replace(
            "sumocfg = \"intersection.sumocfg\"",
            &format!("sumocfg = \"{}\"", net.join("intersection.sumocfg").display()),
        )
        .replace(
            "case = \"case-red-light.toml\"",
            &format!("case = \"{}\"", net.join("case-red-light.toml").display()),
        )
        .replace("trigger = { time = 0.0 }", "trigger = { time = 100.0 }");
    assert!(text.contains("time = 100.0"), "{text}");
    let scen = dir.join("sumo-never.toml");
    std::fs::write(&scen, text).expect("write");
    let r = experiment(&scen.display().to_string(), &["--steps", "20"], "never");
    let e = ego(&r, "ego");
    assert_eq!(e["outcome"]["result"], "inconclusive", "{}", e["outcome"]);
    assert!(e["outcome"]["reason"].as_str().is_some_and(|w| w.contains("runner never fired")));
    let events = r["events"].as_array().expect("events");
    assert!(
        events
            .iter()
            .any(|v| v["vehicle"] == "runner" && v["what"] == "trigger never fired"),
        "{events:?}"
    );
}

/// A networks folder `d/networks` of one road (highway-2lane's network, routes and Case IV with
/// |r| ≤ 1 rad/s) holding the experiments `names` (copies of `sumo-case-iv-r1.toml`).
fn one_road_networks(d: &Scratch, names: &[&str]) -> PathBuf {
    let src = repo().join("networks/highway-2lane");
    let hw = d.join("networks/hw");
    std::fs::create_dir_all(&hw).expect("dir");
    for f in [
        "highway-2lane.sumocfg",
        "highway-2lane.net.xml",
        "highway-2lane.rou.xml",
        "case-iv-r1.toml",
        "road.toml",
    ] {
        std::fs::copy(src.join(f), hw.join(f)).expect("copy");
    }
    for n in names {
        std::fs::copy(src.join("sumo-case-iv-r1.toml"), hw.join(n)).expect("copy");
    }
    d.join("networks")
}

/// `ecam-sumo campaign` on `networks` without warm-up, one run at a time, its summary in `json`.
fn campaign_command(networks: &Path, json: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ecam-sumo"));
    c.arg("campaign")
        .arg("--networks")
        .arg(networks)
        .args(["--warmup", "0", "--jobs", "1", "--json"])
        .arg(json)
        .current_dir(repo());
    c
}

/// `ecam-sumo campaign` on a networks folder of one experiment: its summary, and the
/// experiment's report kept in `--out-dir`, or, without it, removed with the campaign (the
/// help's "keep each experiment's JSON report in this folder").
#[test]
fn a_campaign_keeps_the_reports_only_in_its_out_dir() {
    let d = scratch("campaign");
    let networks = one_road_networks(&d, &["sumo-case-iv-r1.toml"]);
    let campaign = |extra: &[&std::ffi::OsStr]| {
        let child = campaign_command(&networks, &d.join("campaign.json"))
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("run ecam-sumo campaign");
        let own = std::env::temp_dir().join(format!("ecam-sumo-campaign-{}", child.id()));
        let out = child.wait_with_output().expect("ends");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: Value = serde_json::from_str(&std::fs::read_to_string(d.join("campaign.json")).expect("summary")).expect("JSON");
        assert_eq!(v["experiments"].as_array().map(Vec::len), Some(1), "{v}");
        assert_eq!(v["errors"], 0, "{v}");
        assert!(!own.exists(), "{} left behind", own.display());
    };
    campaign(&[]);
    let out = ecam_sumo(&["campaign", "--networks", &networks.display().to_string(), "--jobs", "0"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--jobs 0"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let keep = d.join("reports");
    campaign(&["--out-dir".as_ref(), keep.as_os_str()]);
    let report: Value = serde_json::from_str(&std::fs::read_to_string(keep.join("0-sumo-case-iv-r1.json")).expect("kept")).expect("JSON");
    assert!(report["egos"].as_array().is_some_and(|e| !e.is_empty()), "{report}");
}

/// A campaign none of whose runs ends (here: no Python environment) prints no rate of nothing:
/// a dash in the table, no success rate, the runs counted as failed, exit 1.
#[test]
fn a_campaign_of_failed_runs_prints_no_rates() {
    let d = scratch("all-failed");
    let networks = one_road_networks(&d, &["sumo-case-iv-r1.toml"]);
    let out = campaign_command(&networks, &d.join("campaign.json"))
        .env("ECAM_VENV", d.join("no-venv"))
        .output()
        .expect("run ecam-sumo campaign");
    let printed = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{printed}");
    assert!(
        printed.contains("no ecam ego ran to its end: no success rate (1 run FAILED)"),
        "{printed}"
    );
    assert!(!printed.contains("0/0"), "{printed}");
}

/// SIGINT to a campaign: no new run starts, and the summary is written with the runs that ended
/// and the others marked as not run; exit 1 naming the signal, the temporary reports removed.
#[test]
fn an_interrupted_campaign_writes_the_summary_of_what_ran() {
    let d = scratch("interrupted");
    let networks = one_road_networks(
        &d,
        &[
            "sumo-a.toml",
            "sumo-b.toml",
            "sumo-c.toml",
            "sumo-d.toml",
            "sumo-e.toml",
            "sumo-f.toml",
        ],
    );
    let reports = d.join("reports");
    let mut child = campaign_command(&networks, &d.join("campaign.json"))
        .arg("--out-dir")
        .arg(&reports)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run ecam-sumo campaign");
    // the signal once the first run has written its report
    let t0 = std::time::Instant::now();
    while std::fs::read_dir(&reports).map_or(0, |r| r.count()) == 0 {
        assert!(t0.elapsed().as_secs() < 120, "no run ended in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill");
    assert!(kill.success());
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().expect("stderr"), &mut err).expect("stderr");
    let status = child.wait().expect("ends");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(d.join("campaign.json")).expect("summary")).expect("JSON");
    let rows = v["experiments"].as_array().expect("experiments");
    assert_eq!(rows.len(), 6, "{v}");
    let not_run = rows
        .iter()
        .filter(|r| r["error"].as_str().is_some_and(|e| e.starts_with("not run")))
        .count();
    let ended = rows.iter().filter(|r| r["report"].is_object()).count();
    assert!(
        ended >= 1 && not_run >= 1 && ended + not_run <= 6,
        "{ended} ended, {not_run} not run: {v}"
    );
}

/// The ego's speed in SUMO's FCD output at SUMO time `t` (one `<vehicle>` per line).
fn fcd_speed(fcd: &str, id: &str, t: f64) -> Option<f64> {
    let attr = |line: &str, name: &str| -> Option<f64> {
        let start = line.find(&format!(" {name}=\""))? + name.len() + 3;
        line[start..].split('"').next()?.parse().ok()
    };
    let mut now = f64::NAN;
    for line in fcd.lines() {
        if line.trim_start().starts_with("<timestep") {
            now = attr(line, "time").unwrap_or(f64::NAN);
        } else if (now - t).abs() < 1e-6 && line.contains(&format!("<vehicle id=\"{id}\"")) {
            return attr(line, "speed");
        }
    }
    None
}

/// The hand-back places the ego where its step ends: SUMO takes the step's speed from the
/// displacement, and a placement where the ego already was stopped it for a step (5.87 → 5.42
/// m/s in the red-light run, with SUMO's emergency-braking warning).
#[test]
fn the_hand_back_keeps_the_egos_speed() {
    let d = scratch("handback-speed");
    let (json, fcd) = (d.join("r.json"), d.join("fcd.xml"));
    let (j, f) = (json.display().to_string(), fcd.display().to_string());
    let out = ecam_sumo(&[
        "networks/intersection/sumo-red-light.toml",
        "--steps",
        "140",
        "--json",
        &j,
        "--fcd",
        &f,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("JSON");
    let release = &ego(&r, "ego")["releases"][0];
    let t = release["sumo_t"].as_f64().expect("handed back");
    let text = std::fs::read_to_string(&fcd).expect("fcd");
    let (before, after) = (fcd_speed(&text, "ego", t - 0.05), fcd_speed(&text, "ego", t));
    let (before, after) = (before.expect("speed before"), after.expect("speed after"));
    assert!(after >= before - 0.2, "the hand-back step: {before} → {after} m/s");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !err.lines()
            .any(|l| l.contains("emergency braking") && l.contains(&format!("time={t:.2}"))),
        "{err}"
    );
}

/// Refused before the run: a declared ego state off the ego's route (SUMO would replace the
/// route by the edge it finds there), a vehicle type SUMO does not know (it was told as a
/// vanished vehicle), and a step length in sumo_options other than the MPC's.
#[test]
fn a_state_off_its_route_an_unknown_vtype_and_another_step_length_are_refused() {
    let dir = repo().join("networks/intersection");
    let text = std::fs::read_to_string(dir.join("sumo-red-light.toml")).expect("experiment");
    let d = scratch("refusals");
    for (tag, edited, says) in [
        (
            "offroute",
            text.replacen("route = \"r_south_straight\"", "route = \"r_west_straight\"", 1),
            "is off its route \"r_west_straight\": SUMO put it on edge 'S2C'",
        ),
        (
            "vtype",
            text.replacen("vtype = \"car\"", "vtype = \"carr\"", 1),
            "vtype = \"carr\" (the egos' vehicle type) is none of SUMO's: ",
        ),
        (
            "steplength",
            text.replacen("[[ego]]", "sumo_options = [\"--step-length\", \"0.1\"]\n[[ego]]", 1),
            "sumo_options sets --step-length 0.1",
        ),
    ] {
        assert_ne!(edited, text, "{tag}: the edit applies");
        // beside the original, so that its relative paths hold, but not named sumo-*.toml (the
        // campaigns' pattern); removed at once
        let file = dir.join(format!(".test-{tag}-{}.toml", std::process::id()));
        std::fs::write(&file, &edited).expect("write");
        let out = ecam_sumo(&[
            &file.display().to_string(),
            "--steps",
            "20",
            "--json",
            &d.join("x.json").display().to_string(),
        ]);
        std::fs::remove_file(&file).ok();
        assert_eq!(out.status.code(), Some(1), "{tag}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says) && err.contains(&format!(".test-{tag}")), "{tag}: {err}");
    }
}
