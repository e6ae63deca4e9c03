//! Trace the HJ controller on one case: `cargo run --release -p ecam-hj --example hj_trace -- CACHE_DIR SCENARIO.toml [CASE]`
//! prints per step t, ego state, V, the active subsystem and the input.

use ecam_core::scenario;
use ecam_hj::controller::HjController;
use ecam_hj::set::ValueSet;
use std::error::Error;
use std::path::Path;

fn main() -> Result<(), Box<dyn Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 3 {
        return Err("usage: hj_trace CACHE_DIR SCENARIO.toml [CASE]".into());
    }
    let set = ValueSet::load(Path::new(&a[1]))?;
    let cases = scenario::load(Path::new(&a[2]))?;
    let k: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let case = cases.get(k).ok_or("no such case")?;
    let mut ctrl = HjController::for_case(case, set)?;
    let run = case.run_policy(&mut ctrl)?;
    for s in &run.samples {
        let mut obs = case.obstacles();
        for (o, st) in obs.iter_mut().zip(&s.obstacles) {
            o.state = *st;
        }
        let (vv, act, _) = ctrl.evaluate(&s.ego, &obs);
        println!(
            "t {:.2} ego [{:.2} {:.2} {:.3} {:.2}] obs {:?} V {vv:.3} {act:?} u [{:.3} {:.1}]",
            s.t,
            s.ego[0],
            s.ego[1],
            s.ego[2],
            s.ego[3],
            s.obstacles.first(),
            s.u[0],
            s.u[1]
        );
    }
    println!("{}", run.outcome.summary());
    Ok(())
}
