//! Integration tests against real SUMO (libsumo 1.28 from the repo's venv), no mocks.
//!
//! libsumo is one simulation per process, so every test runs the `ecam-sumo` binary in its own
//! process and reads its JSON report; the tests themselves may run in parallel.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ecam-sumo-tests-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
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
    let json = tmp(&format!("{tag}.json"));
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

#[test]
#[ignore = "the cooperative Case IV still ends in ego-ego contact at t = 0.61 s in SUMO, as the standalone cooperative run does at 0.60 s (docs/cooperative.md; the ignored test in core/src/mpc/coop.rs)"]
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
    assert_eq!(e["outcome"]["result"], "vanished", "{}", e["outcome"]);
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
    for want in ["loc removed", "braker removed", "leaving ego vanished"] {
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

    // an experiment whose .sumocfg does not exist
    let dir = tmp("badcfg");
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
    let out = ecam_sumo(&[&scen.display().to_string()]);
    assert_eq!(out.status.code(), Some(1), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("libsumo.start(") && err.contains("broken.sumocfg"), "{err}");
}

#[test]
fn a_case_of_a_paper_scenario_grid_runs_like_the_standalone_case() {
    // scenario 1 (Case I's grid): the ego is engaged at t = 0 and hit as in the standalone run
    let r = experiment("networks/highway-3lane/sumo-scenario-1.toml", &["--case", "5"], "scenario-1-case-5");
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
    assert!(String::from_utf8_lossy(&out.stderr).contains("case_index"));
}
