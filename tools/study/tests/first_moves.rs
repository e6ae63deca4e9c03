//! The bound's seeds from the controller's other first moves: a case the MPC loses by the
//! strict rule is proven avoidable by the MPC itself after another first move, which the
//! open-loop search alone does not find.

use ecam_core::model::ModelKind;
use ecam_core::scenario::Protection;
use ecam_core::sim::bound::{BoundConfig, BoundRule};
use ecam_study::bound::{first_move_seeds_of, search_one};
use ecam_study::Plan;
use std::path::PathBuf;

#[test]
fn another_first_move_leads_the_controller_out_of_a_case_it_loses() {
    let plan = Plan {
        networks: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks"),
        models: vec![ModelKind::Bicycle],
        protections: vec![Protection::On],
        scenarios: vec![8],
        jobs: 1,
        ..Plan::default()
    };
    // scenario 8 case 11 (bicycle): the MPC alone is hit by the oncoming car
    let (_, case) = plan.cases().expect("cases").into_iter().nth(11).expect("case 11");
    let case = case.with_model(ModelKind::Bicycle).with_protection(Protection::On);
    assert_eq!(case.grid_index, Some(11));
    assert!(!case.run().expect("run").strict.is_success());
    let own = first_move_seeds_of(&case, false, &BoundConfig::default());
    assert!(!own.is_empty());
    // a small search (each constant input, no random sequences) finds the case strictly
    // avoidable only with those seeds
    let cfg = BoundConfig {
        switches: vec![],
        random: 0,
        rule: BoundRule::Strict,
        ..BoundConfig::default()
    };
    let with = search_one(&case, true, &own, &cfg).expect("search");
    assert!(with.avoidable, "{with:?}");
    assert!(with.plan.expect("plan").t_end >= case.file.sim.strict_until - 1e-9);
    assert!(!search_one(&case, true, &[], &cfg).expect("search").avoidable);
}
