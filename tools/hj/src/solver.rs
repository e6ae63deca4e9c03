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

use crate::error::HjError;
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
    type Err = HjError;
    fn from_str(s: &str) -> Result<Self, HjError> {
        match s {
            "first" => Ok(Scheme::First),
            "eno2" => Ok(Scheme::Eno2),
            "weno5" => Ok(Scheme::Weno5),
            _ => Err(HjError::setup(format!("scheme {s:?}"), "expected first, eno2 or weno5")),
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
    pub fn with_accuracy(acc: &str) -> Result<Settings, HjError> {
        let (scheme, integrator) = match acc {
            "low" => (Scheme::First, TimeIntegrator::Rk1),
            "medium" => (Scheme::Eno2, TimeIntegrator::Rk2),
            "very_high" => (Scheme::Weno5, TimeIntegrator::Rk3),
            _ => return Err(HjError::setup(format!("accuracy {acc:?}"), "expected low, medium or very_high")),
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
    /// The local Lax–Friedrichs numerical Hamiltonian `H(x, p) + Σ_i α_i(x)·dp_i`; override to
    /// share work between the two.
    #[inline]
    fn hamiltonian_llf(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM], dp: &[f32; MAX_DIM]) -> f32 {
        let mut a = [0.0f32; MAX_DIM];
        self.partial_max(idx, x, &mut a);
        let mut h = self.hamiltonian(idx, x, p);
        for d in 0..self.ndim() {
            h += a[d] * dp[d];
        }
        h
    }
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
    /// Per dimension: (p⁻ + p⁺)/2 and (p⁺ − p⁻)/2 of the current stage.
    pbar: Vec<Vec<f32>>,
    dp: Vec<Vec<f32>>,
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
    pub fn new(grid: Grid, dynamics: &'a D, settings: Settings, g: Vec<f32>) -> Result<Self, HjError> {
        let nd = grid.ndim();
        if dynamics.ndim() != nd {
            return Err(HjError::setup(
                format!("dynamics of {} dimensions", dynamics.ndim()),
                format!("the grid has {nd}"),
            ));
        }
        if g.len() != grid.len() {
            return Err(HjError::setup(
                format!("initial values: {} entries", g.len()),
                format!("a {} grid has {}", grid.shape_string(), grid.len()),
            ));
        }
        if !(settings.cfl > 0.0 && settings.cfl <= 1.0) {
            return Err(HjError::setup(format!("cfl = {}", settings.cfl), "must be in (0, 1]"));
        }
        if grid.n[nd - 1] > MAX_LAST {
            return Err(HjError::setup(
                format!("grid n[{}] = {}", nd - 1, grid.n[nd - 1]),
                format!("the last dimension may have at most {MAX_LAST} nodes"),
            ));
        }
        for d in 0..nd {
            if grid.n[d] < 2 * settings.scheme.pad() {
                return Err(HjError::setup(
                    format!("grid n[{d}] = {}", grid.n[d]),
                    format!("the scheme needs at least {}", 2 * settings.scheme.pad()),
                ));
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
            pbar: vec![vec![0.0; n]; nd],
            dp: vec![vec![0.0; n]; nd],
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
    /// `other` is `v` (stage 2 of RK3) or `out`'s previous value.
    fn apply(&mut self, src: Src, dst: Dst, w: Option<(f32, f32)>, h: f32) {
        let Solver {
            grid,
            dynamics,
            settings,
            v,
            s1,
            s2,
            pbar,
            dp,
            coords,
            inv_dx,
            alpha_max,
            ..
        } = self;
        let (inp, out, other): (&[f32], &mut [f32], Option<&[f32]>) = match (src, dst) {
            (Src::V, Dst::S1) => (v, s1, None),
            (Src::S1, Dst::V) => (s1, v, None),
            (Src::S1, Dst::S2FromV) => (s1, s2, Some(v)),
            (Src::S2, Dst::V) => (s2, v, None),
            _ => unreachable!("stage combination not used"),
        };
        // pass 1: one-sided derivatives, dimension by dimension, along contiguous rows
        for d in 0..grid.ndim() {
            derivatives(grid, settings.scheme, inp, d, inv_dx[d], &mut pbar[d], &mut dp[d]);
        }
        // pass 2: the numerical Hamiltonian and the stage combination, point by point
        let pass = Pointwise {
            grid,
            dynamics: *dynamics,
            settings,
            coords,
            alpha_max: *alpha_max,
            pbar,
            dp,
            inp,
            other,
            w,
            h,
        };
        match grid.ndim() {
            1 => pass.run::<1>(out),
            2 => pass.run::<2>(out),
            3 => pass.run::<3>(out),
            4 => pass.run::<4>(out),
            5 => pass.run::<5>(out),
            _ => pass.run::<6>(out),
        }
    }
}

/// The pointwise pass of a stage, monomorphised per dimension (unrolled loops).
struct Pointwise<'p, D: Dynamics> {
    grid: &'p Grid,
    dynamics: &'p D,
    settings: &'p Settings,
    coords: &'p [Vec<f32>],
    alpha_max: [f32; MAX_DIM],
    pbar: &'p [Vec<f32>],
    dp: &'p [Vec<f32>],
    inp: &'p [f32],
    other: Option<&'p [f32]>,
    w: Option<(f32, f32)>,
    h: f32,
}

impl<D: Dynamics> Pointwise<'_, D> {
    fn run<const N: usize>(&self, out: &mut [f32]) {
        let Pointwise {
            grid,
            dynamics,
            settings,
            coords,
            alpha_max,
            pbar,
            dp,
            inp,
            other,
            w,
            h,
        } = *self;
        let n: [usize; N] = std::array::from_fn(|d| grid.n[d]);
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
            let start = c * CHUNK;
            let len = chunk.len();
            let pb: [&[f32]; N] = std::array::from_fn(|d| &pbar[d][start..start + len]);
            let dq: [&[f32]; N] = std::array::from_fn(|d| &dp[d][start..start + len]);
            let cs: [&[f32]; N] = std::array::from_fn(|d| &coords[d][..]);
            let inp = &inp[start..start + len];
            let other = other.map(|o| &o[start..start + len]);
            let mut idx = grid.unravel(start);
            let mut x = [0.0f32; MAX_DIM];
            let mut p = [0.0f32; MAX_DIM];
            let mut q = [0.0f32; MAX_DIM];
            for (j, o) in chunk.iter_mut().enumerate() {
                for d in 0..N {
                    x[d] = cs[d][idx[d]];
                    p[d] = pb[d][j];
                    q[d] = dq[d][j];
                }
                let hn = match settings.dissipation {
                    Dissipation::Global => {
                        let mut hh = dynamics.hamiltonian(&idx, &x, &p);
                        for d in 0..N {
                            hh += alpha_max[d] * q[d];
                        }
                        hh
                    }
                    Dissipation::Local => dynamics.hamiltonian_llf(&idx, &x, &p, &q),
                };
                let rate = if settings.tube { hn.min(0.0) } else { hn };
                let upd = inp[j] + h * rate;
                *o = match w {
                    None => upd,
                    Some((wa, wb)) => {
                        let base = match other {
                            Some(ov) => ov[j],
                            None => *o,
                        };
                        wa * base + wb * upd
                    }
                };
                // odometer, last dimension fastest
                let mut d = N;
                while d > 0 {
                    d -= 1;
                    idx[d] += 1;
                    if idx[d] < n[d] {
                        break;
                    }
                    idx[d] = 0;
                }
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

/// Where stencil entry k of a row comes from: a row of `v` (offset of its first element), or a
/// ghost row extrapolated away from zero from the edge rows `r0` (edge) and `r1` (next).
#[derive(Clone, Copy)]
enum Src1 {
    Row(usize),
    Ghost { r0: usize, r1: usize, m: f32 },
}

/// `pbar = (p⁻ + p⁺)/2` and `dp = (p⁺ − p⁻)/2` along dimension `d`, for every node.
///
/// The grid is viewed as (outer, n_d, inner) with inner = stride_d; the stencil of the row
/// (o, i) is the rows (o, i−3..=i+3), each `inner` contiguous values, so the sweep streams
/// seven rows at a time (cache- and prefetch-friendly for every dimension).
fn derivatives(grid: &Grid, scheme: Scheme, v: &[f32], d: usize, inv_dx: f32, pbar: &mut [f32], dp: &mut [f32]) {
    let n = grid.n[d];
    let inner = grid.strides()[d];
    let periodic = grid.periodic[d];
    let pad = scheme.pad() as isize;
    if inner == 1 {
        return derivatives_last(grid, scheme, v, d, inv_dx, pbar, dp);
    }
    // rows per task: at least ~4096 values
    let rows = (4096 / inner).max(1);
    pbar.par_chunks_mut(rows * inner)
        .zip(dp.par_chunks_mut(rows * inner))
        .enumerate()
        .for_each(|(t, (pb, dq))| {
            let r0 = t * rows;
            for (k, (pbr, dqr)) in pb.chunks_mut(inner).zip(dq.chunks_mut(inner)).enumerate() {
                let r = r0 + k;
                let (o, i) = (r / n, (r % n) as isize);
                let base = o * n * inner;
                let row = |j: isize| base + j as usize * inner;
                let mut src = [Src1::Row(0); 7];
                for kk in -pad..=pad {
                    let j = i + kk;
                    src[(3 + kk) as usize] = if j >= 0 && j < n as isize {
                        Src1::Row(row(j))
                    } else if periodic {
                        Src1::Row(row(j.rem_euclid(n as isize)))
                    } else if j < 0 {
                        Src1::Ghost {
                            r0: row(0),
                            r1: row(1),
                            m: (-j) as f32,
                        }
                    } else {
                        Src1::Ghost {
                            r0: row(n as isize - 1),
                            r1: row(n as isize - 2),
                            m: (j - n as isize + 1) as f32,
                        }
                    };
                }
                let all_rows = src.iter().all(|s| matches!(s, Src1::Row(_)));
                if all_rows {
                    let rs: [&[f32]; 7] = std::array::from_fn(|q| match src[q] {
                        Src1::Row(x) => &v[x..x + inner],
                        Src1::Ghost { .. } => &v[..inner],
                    });
                    row_kernel(scheme, inv_dx, pbr, dqr, |q, jj| rs[q][jj]);
                } else {
                    row_kernel(scheme, inv_dx, pbr, dqr, |q, jj| match src[q] {
                        Src1::Row(x) => v[x + jj],
                        Src1::Ghost { r0, r1, m } => {
                            let (a, b) = (v[r0 + jj], v[r1 + jj]);
                            a + sign(a) * (b - a).abs() * m
                        }
                    });
                }
            }
        });
}

/// The longest last dimension (its lines are padded on the stack).
pub const MAX_LAST: usize = 1024 - 6;

/// [`derivatives`] along the last (contiguous) dimension: whole lines, padded on the stack.
fn derivatives_last(grid: &Grid, scheme: Scheme, v: &[f32], d: usize, inv_dx: f32, pbar: &mut [f32], dp: &mut [f32]) {
    let n = grid.n[d];
    let periodic = grid.periodic[d];
    let lines = (4096 / n).max(1);
    pbar.par_chunks_mut(lines * n)
        .zip(dp.par_chunks_mut(lines * n))
        .enumerate()
        .for_each(|(t, (pb, dq))| {
            let mut buf = [0.0f32; MAX_LAST + 6];
            for (k, (pbl, dql)) in pb.chunks_mut(n).zip(dq.chunks_mut(n)).enumerate() {
                let o = (t * lines + k) * n;
                let line = &v[o..o + n];
                buf[3..3 + n].copy_from_slice(line);
                for m in 1..=3usize {
                    if periodic {
                        buf[3 - m] = line[(n - m % n) % n];
                        buf[2 + n + m] = line[(m - 1) % n];
                    } else {
                        let (a, b) = (line[0], line[1]);
                        buf[3 - m] = a + sign(a) * (b - a).abs() * m as f32;
                        let (a, b) = (line[n - 1], line[n - 2]);
                        buf[2 + n + m] = a + sign(a) * (a - b).abs() * m as f32;
                    }
                }
                for i in 0..n {
                    let s: &[f32; 7] = buf[i..i + 7].try_into().unwrap_or(&[0.0; 7]);
                    let (l, r) = one_sided(s, scheme, inv_dx);
                    pbl[i] = 0.5 * (l + r);
                    dql[i] = 0.5 * (r - l);
                }
            }
        });
}

#[inline(always)]
fn row_kernel(scheme: Scheme, inv_dx: f32, pb: &mut [f32], dq: &mut [f32], get: impl Fn(usize, usize) -> f32) {
    match scheme {
        Scheme::First => {
            for j in 0..pb.len() {
                let (a, b, c) = (get(2, j), get(3, j), get(4, j));
                let (l, r) = ((b - a) * inv_dx, (c - b) * inv_dx);
                pb[j] = 0.5 * (l + r);
                dq[j] = 0.5 * (r - l);
            }
        }
        Scheme::Eno2 => {
            for j in 0..pb.len() {
                let s = [0.0, get(1, j), get(2, j), get(3, j), get(4, j), get(5, j), 0.0];
                let (l, r) = one_sided(&s, Scheme::Eno2, inv_dx);
                pb[j] = 0.5 * (l + r);
                dq[j] = 0.5 * (r - l);
            }
        }
        Scheme::Weno5 => {
            for j in 0..pb.len() {
                let s = [get(0, j), get(1, j), get(2, j), get(3, j), get(4, j), get(5, j), get(6, j)];
                let (l, r) = one_sided(&s, Scheme::Weno5, inv_dx);
                pb[j] = 0.5 * (l + r);
                dq[j] = 0.5 * (r - l);
            }
        }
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
    // weights d_k/(s_k+ε)², normalised; multiplied through by Π(s_k+ε)² (one division)
    let (q1, q2, q3) = (sq(s1 + WENO_EPS), sq(s2 + WENO_EPS), sq(s3 + WENO_EPS));
    let (a1, a2, a3) = (0.1 * q2 * q3, 0.6 * q1 * q3, 0.3 * q1 * q2);
    (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3)
}

#[cfg(test)]
mod tests;
