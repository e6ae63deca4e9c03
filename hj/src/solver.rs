//! Level-set solver for the HJI variational inequality (paper Appendix A)
//!
//! ```text
//! D_t v + min[0, H(x, D_x v)] = 0,   v(x, 0) = g(x),   H(x, p) = max_a min_b pᵀ f(x, a, b),
//! ```
//!
//! integrated backward in time. We step in the time-to-go τ = −t ≥ 0, where the equation reads
//! `v_τ = min[0, Ĥ]` (tube) or `v_τ = Ĥ` (set), with the Lax–Friedrichs numerical Hamiltonian
//!
//! ```text
//! Ĥ = H(x, (p⁻ + p⁺)/2) + Σ_i α_i (p⁺_i − p⁻_i)/2,
//! ```
//!
//! `p⁻`, `p⁺` the upwind one-sided derivatives (first order, ENO2 or WENO5), `α_i ≥ max |∂H/∂p_i|`
//! the dissipation coefficients. This is exactly hj_reachability's update
//! (`time_integration.euler_step` with a negative time step and `backwards_reachable_tube`).
//! Time stepping: TVD Runge–Kutta of order 1, 2 or 3 (Shu–Osher), with the CFL-limited step
//! `Δτ = CFL / max_x Σ_i α_i(x)/Δx_i` (the last step is shortened to land on the horizon).
//!
//! Boundaries: periodic dimensions wrap; the others are padded by hj_reachability's
//! `extrapolate_away_from_zero` (ghost values grow in magnitude away from zero with the edge slope).
//!
//! Storage is f32; the three buffers are allocated once, a time step allocates nothing; the
//! stencil sweep runs in parallel (rayon) over contiguous chunks of the grid.

use crate::grid::{advance, Grid, MAX_DIM};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Upwind one-sided derivative approximations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// First-order one-sided differences (hj_reachability `first_order`, accuracy "low").
    First,
    /// Second-order ENO (hj_reachability `ENO2`, accuracy "medium").
    Eno2,
    /// Fifth-order WENO (Jiang–Shu weights, ε = 1e-6; hj_reachability `WENO5`, "very_high").
    Weno5,
}

impl Scheme {
    /// Ghost cells needed on each side.
    pub fn pad(self) -> usize {
        match self {
            Scheme::First => 1,
            Scheme::Eno2 => 2,
            Scheme::Weno5 => 3,
        }
    }
}

impl std::str::FromStr for Scheme {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "first" => Ok(Scheme::First),
            "eno2" => Ok(Scheme::Eno2),
            "weno5" => Ok(Scheme::Weno5),
            _ => Err(format!("scheme {s:?}: expected first, eno2 or weno5")),
        }
    }
}

/// TVD Runge–Kutta order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeIntegrator {
    Rk1,
    Rk2,
    Rk3,
}

/// Lax–Friedrichs dissipation coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dissipation {
    /// Classical global LF: α_i = max over the grid of the per-state bound (constant per dimension).
    Global,
    /// Local LF: the per-state bound α_i(x). This is what hj_reachability's
    /// `global_lax_friedrichs` (and its local variants) compute for control- and
    /// disturbance-affine dynamics, whose partial bounds do not depend on the gradient box.
    Local,
}

/// Solver settings; the defaults are hj_reachability's `SolverSettings` with the tube.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub scheme: Scheme,
    pub integrator: TimeIntegrator,
    pub dissipation: Dissipation,
    pub cfl: f64,
    /// Backward reachable tube (`min[0, H]`, the paper's equation); false: the reachable set.
    pub tube: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            scheme: Scheme::Weno5,
            integrator: TimeIntegrator::Rk3,
            dissipation: Dissipation::Local,
            cfl: 0.75,
            tube: true,
        }
    }
}

impl Settings {
    /// hj_reachability's accuracy presets: low (first order + RK1), medium (ENO2 + RK2),
    /// very_high (WENO5 + RK3).
    pub fn with_accuracy(acc: &str) -> Result<Settings, String> {
        let (scheme, integrator) = match acc {
            "low" => (Scheme::First, TimeIntegrator::Rk1),
            "medium" => (Scheme::Eno2, TimeIntegrator::Rk2),
            "very_high" => (Scheme::Weno5, TimeIntegrator::Rk3),
            _ => return Err(format!("accuracy {acc:?}: expected low, medium or very_high")),
        };
        Ok(Settings {
            scheme,
            integrator,
            ..Settings::default()
        })
    }
}

/// The dynamics of a differential game, through its Hamiltonian.
pub trait Dynamics: Sync {
    fn ndim(&self) -> usize;
    /// `H(x, p) = max_a min_b pᵀ f(x, a, b)` at the node `idx` (coordinates `x`).
    fn hamiltonian(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32;
    /// `α_i(x) ≥ max_{a,b} |f_i(x, a, b)|` (a bound of |∂H/∂p_i|), into `out[..ndim]`.
    fn partial_max(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]);
}

/// The solver state: the grid, the dynamics, the value function and two work buffers.
#[derive(Debug)]
pub struct Solver<'a, D: Dynamics> {
    grid: Grid,
    dynamics: &'a D,
    settings: Settings,
    v: Vec<f32>,
    s1: Vec<f32>,
    s2: Vec<f32>,
    coords: Vec<Vec<f32>>,
    inv_dx: [f32; MAX_DIM],
    /// Per-dimension grid maxima of α (for [`Dissipation::Global`]).
    alpha_max: [f32; MAX_DIM],
    dt: f64,
    tau: f64,
    steps: usize,
}

const CHUNK: usize = 2048;

impl<'a, D: Dynamics> Solver<'a, D> {
    /// A solver starting from `g` (the values at τ = 0, length `grid.len()`).
    pub fn new(grid: Grid, dynamics: &'a D, settings: Settings, g: Vec<f32>) -> Result<Self, String> {
        let nd = grid.ndim();
        if dynamics.ndim() != nd {
            return Err(format!("dynamics has {} dimensions, grid {nd}", dynamics.ndim()));
        }
        if g.len() != grid.len() {
            return Err(format!("initial values: {} entries for a {} grid", g.len(), grid.shape_string()));
        }
        if !(settings.cfl > 0.0 && settings.cfl <= 1.0) {
            return Err(format!("cfl = {}: must be in (0, 1]", settings.cfl));
        }
        for d in 0..nd {
            if grid.n[d] < 2 * settings.scheme.pad() {
                return Err(format!("grid n[{d}] = {}: the scheme needs at least {}", grid.n[d], 2 * settings.scheme.pad()));
            }
        }
        let coords: Vec<Vec<f32>> = (0..nd).map(|d| (0..grid.n[d]).map(|i| grid.coord(d, i) as f32).collect()).collect();
        let mut inv_dx = [0.0f32; MAX_DIM];
        for (d, v) in inv_dx.iter_mut().enumerate().take(nd) {
            *v = (1.0 / grid.spacing(d)) as f32;
        }
        // α is state-only (time-invariant dynamics): its grid maxima and the CFL bound once.
        let (amax, rate_local) = {
            let n = grid.len();
            let strides_n = grid.n.clone();
            (0..n.div_ceil(CHUNK))
                .into_par_iter()
                .map(|k| {
                    let mut idx = grid.unravel(k * CHUNK);
                    let mut am = [0.0f32; MAX_DIM];
                    let mut rate = 0.0f32;
                    let mut x = [0.0f32; MAX_DIM];
                    let mut a = [0.0f32; MAX_DIM];
                    for _ in k * CHUNK..((k + 1) * CHUNK).min(n) {
                        for d in 0..nd {
                            x[d] = coords[d][idx[d]];
                        }
                        dynamics.partial_max(&idx, &x, &mut a);
                        let mut r = 0.0;
                        for d in 0..nd {
                            am[d] = am[d].max(a[d]);
                            r += a[d] * inv_dx[d];
                        }
                        rate = rate.max(r);
                        advance(&mut idx, &strides_n);
                    }
                    (am, rate)
                })
                .reduce(
                    || ([0.0f32; MAX_DIM], 0.0f32),
                    |(a, r), (b, s)| {
                        let mut m = a;
                        for d in 0..MAX_DIM {
                            m[d] = m[d].max(b[d]);
                        }
                        (m, r.max(s))
                    },
                )
        };
        let rate = match settings.dissipation {
            Dissipation::Local => rate_local as f64,
            Dissipation::Global => (0..nd).map(|d| (amax[d] * inv_dx[d]) as f64).sum(),
        };
        let dt = if rate > 0.0 { settings.cfl / rate } else { f64::INFINITY };
        let n = grid.len();
        Ok(Solver {
            grid,
            dynamics,
            settings,
            v: g,
            s1: vec![0.0; n],
            s2: vec![0.0; n],
            coords,
            inv_dx,
            alpha_max: amax,
            dt,
            tau: 0.0,
            steps: 0,
        })
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// The CFL-limited time step.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Time-to-go reached so far.
    pub fn tau(&self) -> f64 {
        self.tau
    }
    /// Time steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }
    pub fn values(&self) -> &[f32] {
        &self.v
    }
    pub fn into_values(self) -> Vec<f32> {
        self.v
    }

    /// Number of steps needed to reach time-to-go `horizon` from the current τ.
    pub fn steps_to(&self, horizon: f64) -> usize {
        let rem = horizon - self.tau;
        if rem <= 0.0 {
            0
        } else {
            (rem / self.dt - 1e-9).ceil().max(1.0) as usize
        }
    }

    /// Integrate to time-to-go `horizon`; `progress(steps done, steps total)` after each step.
    pub fn solve_to(&mut self, horizon: f64, progress: &mut dyn FnMut(usize, usize)) {
        let total = self.steps_to(horizon);
        for k in 0..total {
            let h = (horizon - self.tau).min(self.dt);
            self.step(h);
            if k + 1 == total {
                self.tau = horizon;
            }
            progress(k + 1, total);
        }
    }

    /// One TVD-RK step of size `h`.
    pub fn step(&mut self, h: f64) {
        let h = h as f32;
        match self.settings.integrator {
            TimeIntegrator::Rk1 => {
                self.apply(Src::V, Dst::S1, None, h);
                std::mem::swap(&mut self.v, &mut self.s1);
            }
            TimeIntegrator::Rk2 => {
                self.apply(Src::V, Dst::S1, None, h);
                // v ← ½ v + ½ (s1 + h L(s1))
                self.apply(Src::S1, Dst::V, Some((0.5, 0.5)), h);
            }
            TimeIntegrator::Rk3 => {
                self.apply(Src::V, Dst::S1, None, h);
                // s2 ← ¾ v + ¼ (s1 + h L(s1))
                self.apply(Src::S1, Dst::S2FromV, Some((0.75, 0.25)), h);
                // v ← ⅓ v + ⅔ (s2 + h L(s2))
                self.apply(Src::S2, Dst::V, Some((1.0 / 3.0, 2.0 / 3.0)), h);
            }
        }
        self.tau += h as f64;
        self.steps += 1;
    }

    /// `out = a·other + b·(inp + h·L(inp))` (or `inp + h·L(inp)` without weights), where
    /// `other` is `v`.
    fn apply(&mut self, src: Src, dst: Dst, w: Option<(f32, f32)>, h: f32) {
        let (inp, out, other): (&[f32], &mut [f32], Option<&[f32]>) = match (src, dst) {
            (Src::V, Dst::S1) => (&self.v, &mut self.s1, None),
            (Src::S1, Dst::V) => (&self.s1, &mut self.v, None),
            (Src::S1, Dst::S2FromV) => (&self.s1, &mut self.s2, Some(&self.v)),
            (Src::S2, Dst::V) => (&self.s2, &mut self.v, None),
            _ => unreachable!("stage combination not used"),
        };
        let k = Kernel {
            grid: &self.grid,
            dynamics: self.dynamics,
            settings: &self.settings,
            coords: &self.coords,
            inv_dx: self.inv_dx,
            alpha_max: self.alpha_max,
            strides: self.grid.strides(),
        };
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
            let start = c * CHUNK;
            let mut idx = k.grid.unravel(start);
            for (j, o) in chunk.iter_mut().enumerate() {
                let i = start + j;
                let upd = inp[i] + h * k.rate(inp, i, &idx);
                *o = match w {
                    None => upd,
                    Some((a, b)) => {
                        let base = match other {
                            Some(ov) => ov[i],
                            None => *o,
                        };
                        a * base + b * upd
                    }
                };
                advance(&mut idx, &k.grid.n);
            }
        });
    }
}

#[derive(Clone, Copy)]
enum Src {
    V,
    S1,
    S2,
}
#[derive(Clone, Copy)]
enum Dst {
    V,
    S1,
    S2FromV,
}

struct Kernel<'k, D: Dynamics> {
    grid: &'k Grid,
    dynamics: &'k D,
    settings: &'k Settings,
    coords: &'k [Vec<f32>],
    inv_dx: [f32; MAX_DIM],
    alpha_max: [f32; MAX_DIM],
    strides: [usize; MAX_DIM],
}

impl<D: Dynamics> Kernel<'_, D> {
    /// `v_τ` at node `i`: `min[0, Ĥ]` (tube) or `Ĥ`.
    #[inline]
    fn rate(&self, v: &[f32], i: usize, idx: &[usize; MAX_DIM]) -> f32 {
        let nd = self.grid.ndim();
        let mut x = [0.0f32; MAX_DIM];
        let mut pbar = [0.0f32; MAX_DIM];
        let mut dp = [0.0f32; MAX_DIM];
        for d in 0..nd {
            x[d] = self.coords[d][idx[d]];
            let s = self.stencil(v, i, idx, d);
            let (l, r) = one_sided(&s, self.settings.scheme, self.inv_dx[d]);
            pbar[d] = 0.5 * (l + r);
            dp[d] = 0.5 * (r - l);
        }
        let ham = self.dynamics.hamiltonian(idx, &x, &pbar);
        let mut diss = 0.0f32;
        match self.settings.dissipation {
            Dissipation::Global => {
                for d in 0..nd {
                    diss += self.alpha_max[d] * dp[d];
                }
            }
            Dissipation::Local => {
                let mut a = [0.0f32; MAX_DIM];
                self.dynamics.partial_max(idx, &x, &mut a);
                for d in 0..nd {
                    diss += a[d] * dp[d];
                }
            }
        }
        let hn = ham + diss;
        if self.settings.tube {
            hn.min(0.0)
        } else {
            hn
        }
    }

    /// The 7-point stencil `v[i-3..=i+3]` along dimension `d` (entries beyond the scheme's pad
    /// are left 0), with the boundary conditions.
    #[inline]
    fn stencil(&self, v: &[f32], i: usize, idx: &[usize; MAX_DIM], d: usize) -> [f32; 7] {
        let pad = self.settings.scheme.pad() as isize;
        let n = self.grid.n[d] as isize;
        let st = self.strides[d] as isize;
        let id = idx[d] as isize;
        let mut s = [0.0f32; 7];
        if id >= pad && id + pad < n {
            for k in -pad..=pad {
                s[(3 + k) as usize] = v[(i as isize + k * st) as usize];
            }
        } else if self.grid.periodic[d] {
            for k in -pad..=pad {
                let j = (id + k).rem_euclid(n);
                s[(3 + k) as usize] = v[(i as isize + (j - id) * st) as usize];
            }
        } else {
            let at = |j: isize| v[(i as isize + (j - id) * st) as usize];
            for k in -pad..=pad {
                let j = id + k;
                s[(3 + k) as usize] = if j < 0 {
                    let (v0, v1) = (at(0), at(1));
                    v0 + sign(v0) * (v1 - v0).abs() * (-j) as f32
                } else if j >= n {
                    let (v0, v1) = (at(n - 1), at(n - 2));
                    v0 + sign(v0) * (v0 - v1).abs() * (j - n + 1) as f32
                } else {
                    at(j)
                };
            }
        }
        s
    }
}

/// jnp.sign: 0 at 0.
#[inline]
fn sign(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

const WENO_EPS: f32 = 1e-6;

/// Left and right derivative approximations at the stencil centre (s[3]).
#[inline]
pub fn one_sided(s: &[f32; 7], scheme: Scheme, inv_dx: f32) -> (f32, f32) {
    // d[j]: divided difference between stencil points j and j + 1 (i.e. i+j-3 and i+j-2)
    let mut d = [0.0f32; 6];
    for j in 0..6 {
        d[j] = (s[j + 1] - s[j]) * inv_dx;
    }
    match scheme {
        Scheme::First => (d[2], d[3]),
        Scheme::Eno2 => {
            // choose the smoother of the two second differences (ties: the left stencil, as
            // hj_reachability)
            let (a, b) = (d[2] - d[1], d[3] - d[2]);
            let l = d[2] + 0.5 * if b.abs() < a.abs() { b } else { a };
            let (a, b) = (d[3] - d[2], d[4] - d[3]);
            let r = d[3] - 0.5 * if b.abs() < a.abs() { b } else { a };
            (l, r)
        }
        Scheme::Weno5 => (weno5(d[0], d[1], d[2], d[3], d[4]), weno5(d[5], d[4], d[3], d[2], d[1])),
    }
}

/// Jiang–Shu WENO5 combination of the five differences (Osher & Fedkiw, eqs. 3.25–3.35).
#[inline]
fn weno5(v1: f32, v2: f32, v3: f32, v4: f32, v5: f32) -> f32 {
    let p1 = v1 / 3.0 - 7.0 / 6.0 * v2 + 11.0 / 6.0 * v3;
    let p2 = -v2 / 6.0 + 5.0 / 6.0 * v3 + v4 / 3.0;
    let p3 = v3 / 3.0 + 5.0 / 6.0 * v4 - v5 / 6.0;
    let sq = |x: f32| x * x;
    let s1 = 13.0 / 12.0 * sq(v1 - 2.0 * v2 + v3) + 0.25 * sq(v1 - 4.0 * v2 + 3.0 * v3);
    let s2 = 13.0 / 12.0 * sq(v2 - 2.0 * v3 + v4) + 0.25 * sq(v2 - v4);
    let s3 = 13.0 / 12.0 * sq(v3 - 2.0 * v4 + v5) + 0.25 * sq(3.0 * v3 - 4.0 * v4 + v5);
    let a1 = 0.1 / sq(s1 + WENO_EPS);
    let a2 = 0.6 / sq(s2 + WENO_EPS);
    let a3 = 0.3 / sq(s3 + WENO_EPS);
    (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3)
}

#[cfg(test)]
mod tests;
