//! NSGA-II on standard problems with known Pareto fronts (Deb et al. 2002, Table I), checked
//! against the convergence figures that paper published for its real-coded NSGA-II with the
//! same settings (N = 100, 250 generations, p_c = 0.9, η_c = η_m = 20, p_m = 1/n).

use crate::metrics::{generational_distance, hypervolume_2d, Curve};
use crate::nsga2::{self, crowding_distance, dominates, fast_non_dominated_sort, Budget, Config, Evaluation, Problem};
use ecam_core::rng::Rng;
use std::time::Duration;

/// ZDT1: n = 30 genes in [0, 1]; f1 = x1, g = 1 + 9 Σ_{i≥2} x_i/(n−1), f2 = g (1 − √(f1/g)).
/// Pareto front: g = 1, f2 = 1 − √f1, f1 ∈ [0, 1].
struct Zdt1;
impl Problem for Zdt1 {
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.0; 30], vec![1.0; 30])
    }
    fn evaluate(&mut self, x: &[f64]) -> Evaluation {
        let f1 = x[0];
        let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64;
        Evaluation::feasible(vec![f1, g * (1.0 - (f1 / g).sqrt())])
    }
}

/// Schaffer's SCH: one gene in [−10³, 10³]; f1 = x², f2 = (x − 2)². Front: x ∈ [0, 2].
struct Sch;
impl Problem for Sch {
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-1e3], vec![1e3])
    }
    fn evaluate(&mut self, x: &[f64]) -> Evaluation {
        Evaluation::feasible(vec![x[0] * x[0], (x[0] - 2.0).powi(2)])
    }
}

fn front_points(out: &nsga2::RunOutcome) -> Vec<[f64; 2]> {
    out.front().iter().map(|i| [i.eval.objectives[0], i.eval.objectives[1]]).collect()
}

fn deb_settings(seed: u64) -> Config {
    Config {
        pop_size: 100,
        seed,
        ..Config::default()
    }
}

/// Deb (2002) Table II, real-coded NSGA-II, convergence metric γ (mean over 10 runs):
/// ZDT1 0.033482, SCH 0.003391. A correct implementation with the same settings and budget
/// should reach them on every seed; we check seeds 1..=3 against the published means, and
/// hypervolume (reference (1, 1) for ZDT1, optimum 2/3; (4, 4) for SCH, optimum 40/3) within
/// 1 % of the reference box's area (0.01 and 0.16) of what N = 100 points exactly on the true
/// front, evenly spread in f1, achieve.
#[test]
fn zdt1_converges_to_the_known_front() {
    let zdt1_front = |s: f64| [s * s, 1.0 - s]; // f1 = s², f2 = 1 − √f1
    let curve = Curve {
        f: &zdt1_front,
        t0: 0.0,
        t1: 1.0,
    };
    let ideal: Vec<[f64; 2]> = (0..100).map(|i| i as f64 / 99.0).map(|f1| [f1, 1.0 - f1.sqrt()]).collect();
    let hv_ideal = hypervolume_2d(&ideal, [1.0, 1.0]);
    assert!(hv_ideal < 2.0 / 3.0 && hv_ideal > 0.655, "{hv_ideal}");
    for seed in 1..=3 {
        let out = nsga2::run(&mut Zdt1, &deb_settings(seed), Budget::evaluations(100 * 251)).unwrap();
        assert_eq!(out.evaluations, 25_100);
        assert_eq!(out.generations, 250);
        let pts = front_points(&out);
        let gd = generational_distance(&pts, &curve);
        let hv = hypervolume_2d(&pts, [1.0, 1.0]);
        eprintln!(
            "ZDT1 seed {seed}: {} points on the first front, GD γ = {gd:.6} (Deb 2002: 0.033482), HV = {hv:.6} (ideal 100-point {hv_ideal:.6}, optimum 0.666667)",
            pts.len()
        );
        assert!(gd < 0.033482, "ZDT1 seed {seed}: γ = {gd}");
        assert!(hv > hv_ideal - 0.01, "ZDT1 seed {seed}: HV = {hv}");
    }
}

#[test]
fn schaffer_converges_to_the_known_front() {
    let sch_front = |x: f64| [x * x, (x - 2.0).powi(2)];
    let curve = Curve {
        f: &sch_front,
        t0: 0.0,
        t1: 2.0,
    };
    let ideal: Vec<[f64; 2]> = (0..100)
        .map(|i| 4.0 * i as f64 / 99.0)
        .map(|f1| [f1, (f1.sqrt() - 2.0).powi(2)])
        .collect();
    let hv_ideal = hypervolume_2d(&ideal, [4.0, 4.0]);
    assert!(hv_ideal < 40.0 / 3.0 && hv_ideal > 13.0, "{hv_ideal}");
    for seed in 1..=3 {
        let out = nsga2::run(&mut Sch, &deb_settings(seed), Budget::evaluations(100 * 251)).unwrap();
        let pts = front_points(&out);
        let gd = generational_distance(&pts, &curve);
        let hv = hypervolume_2d(&pts, [4.0, 4.0]);
        eprintln!(
            "SCH seed {seed}: {} points, GD γ = {gd:.3e} (Deb 2002: 0.003391), HV = {hv:.6} (ideal 100-point {hv_ideal:.6}, optimum 13.333333)",
            pts.len()
        );
        assert!(gd < 0.003391, "SCH seed {seed}: γ = {gd}");
        assert!(hv > hv_ideal - 0.16, "SCH seed {seed}: HV = {hv}");
        // every front member lies in the Pareto set x ∈ [0, 2] up to the γ scale
        for i in out.front() {
            assert!(i.x[0] > -0.01 && i.x[0] < 2.01, "x = {}", i.x[0]);
        }
    }
}

#[test]
fn same_seed_same_result_different_seed_different_result() {
    let run = |seed, evals| nsga2::run(&mut Zdt1, &deb_settings(seed), Budget::evaluations(evals)).unwrap();
    let (a, b, c) = (run(5, 1234), run(5, 1234), run(6, 1234));
    assert_eq!(a.population, b.population);
    assert_eq!(a.evaluations, 1234);
    assert_eq!(a.generations, 11); // 100 initial + 11 × 100 + 34 of the 12th
    assert_ne!(a.population, c.population);
}

#[test]
fn wall_clock_budget_stops_the_run() {
    struct Slow(usize);
    impl Problem for Slow {
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![0.0], vec![1.0])
        }
        fn evaluate(&mut self, x: &[f64]) -> Evaluation {
            self.0 += 1;
            std::thread::sleep(Duration::from_millis(2));
            Evaluation::feasible(vec![x[0], 1.0 - x[0]])
        }
    }
    let mut p = Slow(0);
    let cfg = Config {
        pop_size: 4,
        ..Config::default()
    };
    let out = nsga2::run(&mut p, &cfg, Budget::wall_clock(Duration::from_millis(60))).unwrap();
    assert_eq!(out.stopped_by, nsga2::StopReason::WallClock);
    assert_eq!(out.evaluations, p.0);
    // at 2 ms per evaluation at most 30 fit in 60 ms, plus the one started at the limit
    assert!(out.evaluations >= 1 && out.evaluations <= 31, "{}", out.evaluations);
    assert!(out.elapsed >= Duration::from_millis(60));
    // a zero budget still evaluates one candidate
    let out = nsga2::run(&mut Slow(0), &cfg, Budget::wall_clock(Duration::ZERO)).unwrap();
    assert_eq!(out.evaluations, 1);
    assert_eq!(out.population.len(), 1);
}

#[test]
fn bad_settings_are_rejected_with_the_field() {
    let e = nsga2::run(
        &mut Sch,
        &Config {
            pop_size: 5,
            ..Config::default()
        },
        Budget::evaluations(10),
    )
    .unwrap_err();
    assert_eq!((e.field.as_str(), e.value.as_str()), ("pop_size", "5"), "{e}");
    assert!(e.to_string().contains("pop_size = 5"), "{e}");
    let e = nsga2::run(&mut Sch, &Config::default(), Budget::default()).unwrap_err();
    assert_eq!(e.field, "budget", "{e}");
}

fn ev(f: [f64; 2], v: f64) -> Evaluation {
    Evaluation {
        objectives: f.to_vec(),
        violation: v,
    }
}

#[test]
fn constraint_domination() {
    assert!(dominates(&ev([1.0, 1.0], 0.0), &ev([2.0, 2.0], 0.0)));
    assert!(!dominates(&ev([1.0, 3.0], 0.0), &ev([2.0, 2.0], 0.0)));
    assert!(!dominates(&ev([1.0, 1.0], 0.0), &ev([1.0, 1.0], 0.0)));
    // feasible beats infeasible whatever the objectives; less violation beats more
    assert!(dominates(&ev([9.0, 9.0], 0.0), &ev([0.0, 0.0], 1.0)));
    assert!(dominates(&ev([9.0, 9.0], 1.0), &ev([0.0, 0.0], 2.0)));
    // equal violation: the objectives decide
    assert!(dominates(&ev([1.0, 1.0], 1.0), &ev([2.0, 1.0], 1.0)));
    // NaN counts as +∞
    assert!(dominates(&ev([1.0, 1.0], 0.0), &ev([f64::NAN, 1.0], 0.0)));
}

#[test]
fn non_dominated_sort_and_crowding_by_hand() {
    // front 0: a(0,4) b(1,2) c(4,0); front 1: d(2,3) e(5,1); front 2: f(6,6); g infeasible
    let es = [
        ev([0.0, 4.0], 0.0),
        ev([1.0, 2.0], 0.0),
        ev([4.0, 0.0], 0.0),
        ev([2.0, 3.0], 0.0),
        ev([5.0, 1.0], 0.0),
        ev([6.0, 6.0], 0.0),
        ev([0.0, 0.0], 1.0),
    ];
    let r: Vec<&Evaluation> = es.iter().collect();
    let mut fronts = fast_non_dominated_sort(&r);
    for f in fronts.iter_mut() {
        f.sort();
    }
    assert_eq!(fronts, vec![vec![0, 1, 2], vec![3, 4], vec![5], vec![6]]);
    // crowding of front 0: extremes ∞; b: (4−0)/4 + (4−0)/4 = 2
    let cd = crowding_distance(&r, &[0, 1, 2]);
    assert_eq!(cd[0], f64::INFINITY);
    assert_eq!(cd[2], f64::INFINITY);
    assert!((cd[1] - 2.0).abs() < 1e-12);
    // four points on a line: interior ones get (gap in f1 + gap in f2) / ranges
    let line = [ev([0.0, 3.0], 0.0), ev([1.0, 2.0], 0.0), ev([3.0, 0.5], 0.0), ev([4.0, 0.0], 0.0)];
    let r: Vec<&Evaluation> = line.iter().collect();
    let cd = crowding_distance(&r, &[0, 1, 2, 3]);
    assert!((cd[1] - (3.0 / 4.0 + 2.5 / 3.0)).abs() < 1e-12);
    assert!((cd[2] - (3.0 / 4.0 + 2.0 / 3.0)).abs() < 1e-12);
}

#[test]
fn sbx_keeps_bounds_and_the_parents_mean() {
    let mut rng = Rng::new(3);
    let (lo, hi) = (vec![-1.0, 0.0, 10.0], vec![1.0, 5.0, 20.0]);
    for _ in 0..2000 {
        let p1: Vec<f64> = (0..3).map(|i| rng.range(lo[i], hi[i])).collect();
        let p2: Vec<f64> = (0..3).map(|i| rng.range(lo[i], hi[i])).collect();
        let (c1, c2) = nsga2::sbx(&p1, &p2, &lo, &hi, 20.0, &mut rng);
        for i in 0..3 {
            assert!(c1[i] >= lo[i] && c1[i] <= hi[i] && c2[i] >= lo[i] && c2[i] <= hi[i]);
        }
        let mut m = p1.clone();
        nsga2::polynomial_mutation(&mut m, &lo, &hi, 20.0, 1.0, &mut rng);
        for i in 0..3 {
            assert!(m[i] >= lo[i] && m[i] <= hi[i]);
        }
    }
}

#[test]
fn sbx_far_from_the_bounds_preserves_the_parents_mean() {
    // far from the bounds both spread factors of bounded SBX tend to the unbounded one, and
    // unbounded SBX's children are symmetric about the parents' mean: (c1 + c2)/2 = (p1 + p2)/2
    let mut rng = Rng::new(11);
    let (lo, hi) = (vec![-1e9; 4], vec![1e9; 4]);
    let mut crossed = 0;
    for _ in 0..1000 {
        let p1: Vec<f64> = (0..4).map(|_| rng.range(-1.0, 1.0)).collect();
        let p2: Vec<f64> = (0..4).map(|_| rng.range(-1.0, 1.0)).collect();
        let (c1, c2) = nsga2::sbx(&p1, &p2, &lo, &hi, 20.0, &mut rng);
        for i in 0..4 {
            assert!(((c1[i] + c2[i]) - (p1[i] + p2[i])).abs() < 1e-6, "gene {i}");
            if c1[i] != p1[i] && c1[i] != p2[i] {
                crossed += 1;
            }
        }
    }
    // each gene crosses with probability 1/2: 2000 of 4000 expected (sd ≈ 32)
    assert!((1800..2200).contains(&crossed), "{crossed}");
}
