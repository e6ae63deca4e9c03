//! Analytic solutions: translation and rotation of a circle's signed distance, growth and
//! (blocked) shrinkage at constant speed, periodic transport.

use super::*;

/// ẋ = c (no inputs): H = p·c, v(x, τ) = g(x + c τ).
struct Translate(Vec<f32>);
impl Dynamics for Translate {
    fn ndim(&self) -> usize {
        self.0.len()
    }
    fn hamiltonian(&self, _: &[usize; MAX_DIM], _: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32 {
        self.0.iter().zip(p).map(|(c, p)| c * p).sum()
    }
    fn partial_max(&self, _: &[usize; MAX_DIM], _: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]) {
        for (o, c) in out.iter_mut().zip(&self.0) {
            *o = c.abs();
        }
    }
}

/// ẋ = ω(−y, x): v(x, τ) = g(R(ωτ) x).
struct Rotate(f32);
impl Dynamics for Rotate {
    fn ndim(&self) -> usize {
        2
    }
    fn hamiltonian(&self, _: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32 {
        self.0 * (-x[1] * p[0] + x[0] * p[1])
    }
    fn partial_max(&self, _: &[usize; MAX_DIM], x: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]) {
        out[0] = (self.0 * x[1]).abs();
        out[1] = (self.0 * x[0]).abs();
    }
}

/// 1D ẋ = w, |w| ≤ s. `disturbance`: w = b minimises (H = −s|p|, the set grows at speed s);
/// otherwise w = a maximises (H = s|p|, the set would shrink, but the tube keeps it).
struct Speed {
    s: f32,
    disturbance: bool,
}
impl Dynamics for Speed {
    fn ndim(&self) -> usize {
        1
    }
    fn hamiltonian(&self, _: &[usize; MAX_DIM], _: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32 {
        if self.disturbance {
            -self.s * p[0].abs()
        } else {
            self.s * p[0].abs()
        }
    }
    fn partial_max(&self, _: &[usize; MAX_DIM], _: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]) {
        out[0] = self.s;
    }
}

fn all_schemes() -> Vec<Settings> {
    ["low", "medium", "very_high"]
        .iter()
        .map(|a| Settings::with_accuracy(a).expect("preset"))
        .collect()
}

fn grid2(n: usize, h: f64) -> Grid {
    Grid::new(vec![-h, -h], vec![h, h], vec![n, n], vec![false, false]).expect("grid")
}

/// Max error over the nodes with |exact| < band.
fn band_error(grid: &Grid, v: &[f32], exact: &dyn Fn(&[f64]) -> f64, band: f64) -> f64 {
    let mut err: f64 = 0.0;
    let mut idx = [0; MAX_DIM];
    for &vi in v {
        let x = grid.point(&idx);
        let e = exact(&x[..grid.ndim()]);
        if e.abs() < band {
            err = err.max((vi as f64 - e).abs());
        }
        advance(&mut idx, &grid.n);
    }
    err
}

#[test]
fn translation_of_a_circle_moves_its_signed_distance() {
    let grid = grid2(81, 2.0);
    let dx = grid.spacing(0);
    let (c0, r, tau) = ([0.3, -0.2], 0.6, 0.5);
    let vel = [0.8f32, -0.6];
    let mut g = vec![0.0; grid.len()];
    grid.sample(&mut g, &|x| ((x[0] - c0[0]).powi(2) + (x[1] - c0[1]).powi(2)).sqrt() - r);
    let exact = |x: &[f64]| {
        let (px, py) = (x[0] + vel[0] as f64 * tau, x[1] + vel[1] as f64 * tau);
        ((px - c0[0]).powi(2) + (py - c0[1]).powi(2)).sqrt() - r
    };
    let dynamics = Translate(vel.to_vec());
    for mut s in all_schemes() {
        s.tube = false;
        let mut solver = Solver::new(grid.clone(), &dynamics, s.clone(), g.clone()).expect("solver");
        solver.solve_to(tau, &mut |_, _| {});
        assert!((solver.tau() - tau).abs() < 1e-12);
        let err = band_error(&grid, solver.values(), &exact, 0.3);
        // grid accuracy: the zero level set within a fraction of a cell; higher orders tighter
        let tol = match s.scheme {
            Scheme::First => dx,
            Scheme::Eno2 => 0.25 * dx,
            Scheme::Weno5 => 0.05 * dx,
        };
        println!("translation {:?}: {err:.3e} (dx {dx})", s.scheme);
        assert!(err < tol, "{:?}: error {err:.2e} ≥ {tol:.2e} (dx {dx})", s.scheme);
    }
}

#[test]
fn rotation_of_an_off_centre_circle() {
    let grid = grid2(101, 2.0);
    let dx = grid.spacing(0);
    let (c0, r, w) = ([0.8, 0.0], 0.5, 1.0f32);
    let tau = std::f64::consts::FRAC_PI_2;
    let mut g = vec![0.0; grid.len()];
    grid.sample(&mut g, &|x| ((x[0] - c0[0]).powi(2) + (x[1] - c0[1]).powi(2)).sqrt() - r);
    // v(x, τ) = g(R(ωτ) x)
    let exact = |x: &[f64]| {
        let (s, c) = (w as f64 * tau).sin_cos();
        let (px, py) = (c * x[0] - s * x[1], s * x[0] + c * x[1]);
        ((px - c0[0]).powi(2) + (py - c0[1]).powi(2)).sqrt() - r
    };
    let dynamics = Rotate(w);
    for mut s in all_schemes().into_iter().skip(1) {
        s.tube = false;
        let mut solver = Solver::new(grid.clone(), &dynamics, s.clone(), g.clone()).expect("solver");
        solver.solve_to(tau, &mut |_, _| {});
        let err = band_error(&grid, solver.values(), &exact, 0.2);
        let tol = match s.scheme {
            Scheme::Eno2 => 0.25 * dx,
            _ => 0.1 * dx,
        };
        println!("rotation {:?}: {err:.3e} (dx {dx})", s.scheme);
        assert!(err < tol, "{:?}: error {err:.2e} ≥ {tol:.2e}", s.scheme);
    }
}

#[test]
fn growth_at_constant_speed_and_the_tube() {
    let grid = Grid::new(vec![-3.0], vec![3.0], vec![121], vec![false]).expect("grid");
    let dx = grid.spacing(0);
    let (r, sp, tau) = (1.0, 1.5, 0.8);
    let mut g = vec![0.0; grid.len()];
    grid.sample(&mut g, &|x| x[0].abs() - r);
    for s in all_schemes() {
        // growth: v = max(|x| − s τ, 0) − r (the min over the ball of radius s τ)
        let grow = Speed {
            s: sp as f32,
            disturbance: true,
        };
        let mut solver = Solver::new(grid.clone(), &grow, s.clone(), g.clone()).expect("solver");
        solver.solve_to(tau, &mut |_, _| {});
        let err = band_error(&grid, solver.values(), &|x: &[f64]| (x[0].abs() - sp * tau).max(0.0) - r, 0.5);
        println!("grow {:?}: {err:.3e} (dx {dx})", s.scheme);
        let tol = if s.scheme == Scheme::First { dx } else { 0.05 * dx };
        assert!(err < tol, "grow {:?}: {err:.2e}", s.scheme);
        // the escaping control would shrink the set (|x| − r + s τ), the tube keeps v = g
        let esc = Speed {
            s: sp as f32,
            disturbance: false,
        };
        let mut tube = Solver::new(grid.clone(), &esc, s.clone(), g.clone()).expect("solver");
        tube.solve_to(tau, &mut |_, _| {});
        let diff = tube.values().iter().zip(&g).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(diff < 1e-5, "tube {:?}: changed by {diff:.2e}", s.scheme);
        let mut set = Solver::new(grid.clone(), &esc, Settings { tube: false, ..s.clone() }, g.clone()).expect("solver");
        set.solve_to(tau, &mut |_, _| {});
        let err = band_error(&grid, set.values(), &|x: &[f64]| x[0].abs() - r + sp * tau, 0.2);
        println!("shrink {:?}: {err:.3e}", s.scheme);
        assert!(err < tol, "shrink {:?}: {err:.2e}", s.scheme);
    }
}

#[test]
fn periodic_transport_over_one_period_returns_the_initial_values() {
    let tp = std::f64::consts::TAU;
    let grid = Grid::new(vec![-std::f64::consts::PI], vec![std::f64::consts::PI], vec![64], vec![true]).expect("grid");
    let mut g = vec![0.0; grid.len()];
    grid.sample(&mut g, &|x| x[0].sin() + 0.3 * (2.0 * x[0]).cos());
    let dynamics = Translate(vec![1.0]);
    let s = Settings {
        tube: false,
        ..Settings::default()
    };
    let mut solver = Solver::new(grid.clone(), &dynamics, s, g.clone()).expect("solver");
    solver.solve_to(tp, &mut |_, _| {});
    let err = solver.values().iter().zip(&g).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    println!("periodic WENO5: {err:.3e}");
    assert!(err < 2e-3, "periodic WENO5 error {err:.2e}");
}

#[test]
fn cfl_step_and_boundary_do_not_blow_up() {
    // an inflow boundary with extrapolation: values stay bounded by the initial range
    let grid = grid2(41, 1.0);
    let mut g = vec![0.0; grid.len()];
    grid.sample(&mut g, &|x| (x[0] * x[0] + x[1] * x[1]).sqrt() - 0.3);
    let dynamics = Translate(vec![2.0, 1.0]);
    let mut solver = Solver::new(grid.clone(), &dynamics, Settings::default(), g.clone()).expect("solver");
    let expect = 0.75 / (2.0 / grid.spacing(0) + 1.0 / grid.spacing(1));
    assert!((solver.dt() - expect).abs() < 1e-6 * expect);
    solver.solve_to(0.5, &mut |_, _| {});
    assert!(solver.values().iter().all(|v| v.is_finite() && v.abs() < 5.0));
}

#[test]
fn bad_input_is_rejected() {
    let grid = grid2(21, 1.0);
    let d = Translate(vec![1.0, 0.0]);
    assert!(Solver::new(grid.clone(), &d, Settings::default(), vec![0.0; 3]).is_err());
    assert!(Solver::new(grid, &Translate(vec![1.0]), Settings::default(), vec![0.0; 441]).is_err());
    assert!(Grid::new(vec![0.0], vec![0.0], vec![10], vec![false]).is_err());
}
