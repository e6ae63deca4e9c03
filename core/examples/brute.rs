//! Quick offline check: is there any collision-free two-phase constant-input trajectory?
use ecam_core::model::VehicleModel;
use ecam_core::scenario;
use ecam_core::sim::check_collision;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cases = scenario::load(Path::new(&args[1])).expect("load");
    let c = &cases[0];
    let model = c.model();
    let (lo, hi) = model.input_bounds();
    let body = c.body();
    let mut found = 0;
    let mut total = 0;
    let n = 9;
    for i1 in 0..n {
        for j1 in 0..5 {
            for t1k in 1..=8 {
                for i2 in 0..n {
                    for j2 in 0..5 {
                        total += 1;
                        let u1 = [
                            lo[0] + (hi[0] - lo[0]) * i1 as f64 / (n - 1) as f64,
                            lo[1] + (hi[1] - lo[1]) * j1 as f64 / 4.0,
                        ];
                        let u2 = [
                            lo[0] + (hi[0] - lo[0]) * i2 as f64 / (n - 1) as f64,
                            lo[1] + (hi[1] - lo[1]) * j2 as f64 / 4.0,
                        ];
                        let t1 = 0.1 * t1k as f64;
                        let mut z = c.ego_state();
                        let mut obs = c.obstacles();
                        let dt = 0.005;
                        let mut ok = true;
                        let mut t = 0.0;
                        while t < 2.0 {
                            let u = if t < t1 { u1 } else { u2 };
                            model.rk4(&mut z, &u, dt, 1);
                            for o in obs.iter_mut() {
                                o.advance(dt, 1);
                            }
                            t += dt;
                            if check_collision(&z, &obs, &body, &c.road).is_some() {
                                ok = false;
                                break;
                            }
                        }
                        if ok {
                            found += 1;
                            if found <= 5 {
                                println!("free: u1 {u1:?} until {t1:.1}, then u2 {u2:?}");
                            }
                        }
                    }
                }
            }
        }
    }
    println!("{found} / {total} collision-free two-phase plans");
}
