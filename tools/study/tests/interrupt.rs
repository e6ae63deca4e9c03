//! A plan whose interrupt is set (`ecam campaign` sets it on SIGINT and SIGTERM) starts no
//! new run, and each study says what did not run: the campaign, the bound's search, the Monte
//! Carlo study, the GA+APF baseline and the charge sweep.

use ecam_core::model::ModelKind;
use ecam_core::scenario::Protection;
use ecam_study::campaign::{campaign, CampaignJson};
use ecam_study::Plan;
use std::path::PathBuf;

/// Unicycle, protection on, over `scenarios`, with short runs (the debug-build tests stay quick).
fn plan(scenarios: Vec<u32>) -> Plan {
    Plan {
        networks: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks"),
        models: vec![ModelKind::Unicycle],
        protections: vec![Protection::On],
        scenarios,
        jobs: 2,
        overrides: vec![("sim.t_max".into(), 0.4), ("sim.strict_until".into(), 0.4)],
        ..Plan::default()
    }
}

/// A plan whose interrupt is set starts no run: the campaign counts every run as not run and
/// none as a case; the bound's search stops with `Interrupted`; such a campaign's JSON is
/// refused where a whole one is needed.
#[test]
fn an_interrupted_plan_runs_nothing_more_and_says_so() {
    let plan = plan(vec![8, 4]);
    plan.interrupt.raise(2);
    let c = campaign(&plan).expect("campaign");
    let i = c.interrupted.as_ref().expect("interrupted");
    assert_eq!((i.signal.as_str(), i.not_run), ("SIGINT", 48));
    assert!(c.cases.is_empty() && c.runs[0].counts.cases == 0);
    match ecam_study::bound::bound(&plan, &[]) {
        Err(ecam_study::StudyError::Interrupted { signal }) => assert_eq!(signal, "SIGINT"),
        other => panic!("{other:?}"),
    }
    let e = c.check_complete("--against", "c.json".as_ref()).expect_err("refused");
    assert_eq!(
        e.to_string(),
        "--against c.json: the campaign was interrupted by SIGINT: 48 of the 48 runs did not run; run it again in full"
    );
    // the JSON says so, and reads back
    let back: CampaignJson = serde_json::from_str(&serde_json::to_string(&c).expect("json")).expect("reads");
    assert_eq!(back.interrupted, c.interrupted);
    // `ecam bound`'s search keeps what it searched (here nothing), and says what it did not
    let cfg = ecam_core::sim::bound::BoundConfig::default();
    let s = ecam_study::bound::search(&plan, ModelKind::Unicycle, &cfg, &Default::default()).expect("search");
    assert!(s.cases.is_empty());
    assert_eq!(s.interrupted.map(|i| i.not_run), Some(48));
    // a charge of the sweep cut short is no row
    assert!(ecam_study::sweep::row(&plan, 3.0).expect("row").is_none());
}

/// A Monte Carlo study interrupted: its grid campaign ends whole, its sampled runs are not run
/// and counted as such.
#[test]
fn an_interrupted_sample_keeps_its_grid_whole() {
    let plan = Plan {
        sample: Some(ecam_study::Sampling { n: 5, seed: 1 }),
        ..plan(vec![8])
    };
    plan.interrupt.raise(15);
    let (mc, _) = ecam_study::monte_carlo::run(&plan).expect("study");
    assert_eq!(mc.runs[0].grid.success.cases, 24);
    assert_eq!((mc.runs[0].sampled.success.cases, mc.cases.len()), (0, 0));
    let i = mc.interrupted.as_ref().expect("interrupted");
    assert_eq!((i.signal.as_str(), i.not_run), ("SIGTERM", 5));
    let md = ecam_study::report::monte_carlo_markdown(&mc, "test");
    assert!(md.contains("Interrupted by SIGTERM: 5 of the 5 sampled runs did not run"), "{md}");
}

/// A GA+APF campaign interrupted: no GA case runs, its APF+MPC comparison ends whole, and the
/// GA JSON is refused as a baseline.
#[test]
fn an_interrupted_ga_campaign_is_no_baseline() {
    let plan = plan(vec![8]);
    plan.interrupt.raise(2);
    let ga = ecam_study::ga::GaSettings {
        evals: Some(4),
        ..ecam_study::ga::GaSettings::default()
    };
    let (g, mpc) = ecam_study::ga::campaign(&plan, &ga).expect("campaign");
    assert_eq!(g.interrupted.as_ref().map(|i| i.not_run), Some(24));
    assert!(g.cases.is_empty());
    assert_eq!((mpc.cases.len(), mpc.interrupted), (24, None));
    let dir = std::env::temp_dir().join(format!("ecam-interrupted-ga-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let f = dir.join("ga.json");
    std::fs::write(&f, serde_json::to_string(&g).expect("json")).expect("write");
    let e = ecam_study::baseline::Baseline::load(&f).expect_err("refused");
    assert!(
        e.to_string()
            .contains("the GA campaign was interrupted by SIGINT: 24 of the 24 GA+APF cases did not run"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).expect("cleanup");
}
