//! The campaign's two halves give the campaign of the whole: records made one by one (as a
//! stream would make them, in any order, through JSON Lines) aggregate into the same campaign
//! JSON as `campaign()`.

use ecam_core::model::ModelKind;
use ecam_core::scenario::Protection;
use ecam_study::campaign::{aggregate, campaign, run_case, CampaignJson, CaseRecord};
use ecam_study::policies::Policies;
use ecam_study::Plan;
use std::path::PathBuf;

/// The campaign JSON without what depends on the clock (wall time, solve times).
fn outcomes(c: &CampaignJson) -> serde_json::Value {
    let mut v = serde_json::to_value(c).expect("json");
    v["wall_time_s"] = 0.into();
    v.as_object_mut().expect("object").remove("solve_time");
    v.as_object_mut().expect("object").remove("solve_cpu_time");
    for r in v["cases"].as_array_mut().expect("cases") {
        r["solve_times_s"] = serde_json::json!([]);
        r["solve_cpu_times_s"] = serde_json::json!([]);
    }
    v
}

#[test]
fn streamed_records_aggregate_into_the_campaign() {
    let plan = Plan {
        networks: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks"),
        models: vec![ModelKind::Unicycle],
        protections: vec![Protection::On, Protection::Off],
        scenarios: vec![8],
        jobs: 2,
        // short runs keep the debug-build test quick
        overrides: vec![("sim.t_max".into(), 0.4), ("sim.strict_until".into(), 0.4)],
        ..Plan::default()
    };
    let whole = campaign(&plan).expect("campaign");
    assert_eq!(whole.cases.len(), 48);
    // one record at a time, through JSON Lines, in reverse order
    let policies = Policies::load(&plan).expect("policies");
    let lines: Vec<String> = plan
        .jobs()
        .expect("jobs")
        .iter()
        .rev()
        .map(|job| serde_json::to_string(&run_case(&policies, job).expect("run")).expect("line"))
        .collect();
    let records: Vec<CaseRecord> = lines.iter().map(|l| serde_json::from_str(l).expect("record")).collect();
    let streamed = aggregate(&plan, records, 0.0);
    assert_eq!(outcomes(&streamed), outcomes(&whole));
    let steps: usize = streamed.cases.iter().map(|c| c.solve_times_s.len()).sum();
    assert_eq!(streamed.solve_time.map(|s| s.steps), Some(steps));
    // every MPC step measured its thread CPU time too
    assert_eq!(streamed.solve_cpu_time.map(|s| s.steps), Some(steps));
}
