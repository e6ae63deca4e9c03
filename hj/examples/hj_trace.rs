//! Trace the HJ controller on one case: `cargo run --release -p ecam-hj --example hj_trace -- CACHE_DIR SCENARIO.toml [CASE]`
//! prints per step t, ego state, V, the active subsystem and the input.

use ecam_core::scenario;
use ecam_hj::cache;
use ecam_hj::controller::{HjController, ValueSet};
use ecam_hj::systems::InputBox;
use std::sync::Arc;

fn main() -> Result<(), String> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 3 {
        return Err("usage: hj_trace CACHE_DIR SCENARIO.toml [CASE]".into());
    }
    let dir = std::path::Path::new(&a[1]);
    let mut v = vec![];
    for stem in ["relative6d", "road4d-half_plane", "road4d-corner"] {
        let p = dir.join(format!("{stem}.hjv"));
        let h = cache::read_header(&p)?;
        v.push(cache::read(&p, &h.spec)?.1);
    }
    let set = Arc::new(ValueSet {
        corner: v.pop().ok_or("corner")?,
        half_plane: v.pop().ok_or("half plane")?,
        relative: v.pop().ok_or("relative")?,
        ego_inputs: InputBox::from_unicycle(&ecam_core::model::Unicycle::default()),
    });
    let cases = scenario::load(std::path::Path::new(&a[2])).map_err(|e| e.to_string())?;
    let k: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let case = cases.get(k).ok_or("no such case")?;
    let mut ctrl = HjController::new(&case.model(), case.road.clone(), set)?;
    let run = case.run_policy(&mut ctrl).map_err(|e| e.to_string())?;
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
