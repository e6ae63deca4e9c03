//! One warm-started MPC step on the paper's Case II (two obstacles, two road edges), N = 20,
//! T = 0.05 s, for the unicycle and the bicycle, with the three QP backends (Riccati; the dense
//! condensed box-QP, which the default `auto` picks at N = 20; Clarabel on the condensed QP).
//!
//! Besides criterion's estimate of a single warm-started step, this prints the distribution of
//! the per-step solve time along whole closed-loop runs (every step warm started from the
//! previous one, as in use): median, p99 and max, against the targets (median ≤ 1 ms,
//! max ≤ 5 ms for the unicycle).

use criterion::{criterion_group, Criterion};
use ecam_core::model::ModelKind;
use ecam_core::mpc::QpBackend;
use ecam_core::scenario::{self, Case};
use std::hint::black_box;
use std::path::PathBuf;

fn case_ii(model: ModelKind, qp: QpBackend) -> Case {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../networks/highway-2lane/case-ii.toml");
    let mut c = scenario::load(&p).expect("case-ii.toml").remove(0).with_model(model);
    c.file.mpc.qp = qp;
    c.file.mpc.horizon = 20;
    c.file.mpc.dt = 0.05;
    c
}

fn pct(v: &[f64], p: f64) -> f64 {
    v[(((v.len() - 1) as f64) * p).round() as usize]
}

fn closed_loop_distribution() {
    println!("\n== per-step solve time along closed-loop Case II runs (N = 20, T = 0.05 s, warm started) ==");
    for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
        for qp in [QpBackend::Riccati, QpBackend::Boxqp, QpBackend::Clarabel] {
            let c = case_ii(model, qp);
            let mut times = vec![];
            let mut outcome = String::new();
            let reps = 5;
            for _ in 0..reps {
                let run = c.run().expect("run");
                // the first step is cold (no previous plan): report it separately
                times.extend(run.solve_times().into_iter().skip(1));
                outcome = run.outcome.summary();
            }
            times.sort_by(|a, b| a.total_cmp(b));
            let (med, p99, max) = (pct(&times, 0.5), pct(&times, 0.99), times[times.len() - 1]);
            let target = if model == ModelKind::Unicycle && qp == QpBackend::default().resolve(2 * c.file.mpc.horizon) {
                format!(
                    "  [target median <= 1 ms: {}; max <= 5 ms: {}]",
                    if med <= 1e-3 { "met" } else { "NOT met" },
                    if max <= 5e-3 { "met" } else { "NOT met" }
                )
            } else {
                String::new()
            };
            println!(
                "mpc_step {model:>8} {qp:?}: {} warm steps, median {:.3} ms, p99 {:.3} ms, max {:.3} ms{target}\n    outcome: {outcome}",
                times.len(),
                med * 1e3,
                p99 * 1e3,
                max * 1e3,
            );
        }
    }
}

fn bench_step(cr: &mut Criterion) {
    for (model, qp) in [
        (ModelKind::Unicycle, QpBackend::Riccati),
        (ModelKind::Unicycle, QpBackend::Boxqp),
        (ModelKind::Bicycle, QpBackend::Riccati),
        (ModelKind::Bicycle, QpBackend::Boxqp),
    ] {
        let c = case_ii(model, qp);
        let x0 = c.ego_state();
        let obs = c.obstacles();
        let mut ctrl = c.controller().expect("controller");
        // warm up the plan from the initial state
        let first = ctrl.step(&x0, &obs).expect("step");
        let plan = ctrl.plan().to_vec();
        let x1 = first.next_state.clone();
        cr.bench_function(&format!("mpc_step_warm/{model}/{qp:?}/case_ii_N20"), |b| {
            b.iter(|| {
                ctrl.set_plan(&plan, true);
                black_box(ctrl.step(black_box(&x1), &obs).expect("step"))
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench_step
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    closed_loop_distribution();
}
