//! The games: Air3D (the classic benchmark, hj_reachability's `Air3d`), and the paper's
//! decomposition (section II.F): subsystem one, the 6D relative ego–obstacle game; subsystem
//! two, the 4D ego-vs-road problem. All are control- and disturbance-affine with box inputs:
//! `H = pᵀf₀ + max_a pᵀG_a a + min_b pᵀG_b b`, and `α_i = |f₀_i| + |G_a|_i·|a|max + |G_b|_i·|b|max`
//! (hj_reachability's `partial_max_magnitudes`).

use crate::grid::{Grid, MAX_DIM};
use crate::solver::Dynamics;
use ecam_core::model::Unicycle;
use serde::{Deserialize, Serialize};

/// Box bounds of a unicycle's inputs [r, a]: |r| ≤ r_max, a ∈ [a_min, a_max].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputBox {
    pub r_max: f64,
    pub a_min: f64,
    pub a_max: f64,
}

impl InputBox {
    pub fn from_unicycle(u: &Unicycle) -> Self {
        InputBox {
            r_max: u.r_max,
            a_min: u.a_min,
            a_max: u.a_max,
        }
    }
    fn a_mag(&self) -> f32 {
        self.a_min.abs().max(self.a_max.abs()) as f32
    }
    /// max over a of p·a
    #[inline]
    fn max_a(&self, p: f32) -> f32 {
        if p > 0.0 {
            p * self.a_max as f32
        } else {
            p * self.a_min as f32
        }
    }
    /// min over a of p·a
    #[inline]
    fn min_a(&self, p: f32) -> f32 {
        if p > 0.0 {
            p * self.a_min as f32
        } else {
            p * self.a_max as f32
        }
    }
    /// The maximising (bang-bang) input [r, a] for the costates of ψ and u: r = r_max·sign(p_ψ),
    /// a = a_max if p_u > 0, a_min if p_u < 0 (0 costate: r = 0, a = 0 clipped into the box).
    pub fn bang_bang(&self, p_psi: f64, p_u: f64) -> [f64; 2] {
        let r = if p_psi > 0.0 {
            self.r_max
        } else if p_psi < 0.0 {
            -self.r_max
        } else {
            0.0
        };
        let a = if p_u > 0.0 {
            self.a_max
        } else if p_u < 0.0 {
            self.a_min
        } else {
            0.0f64.clamp(self.a_min, self.a_max)
        };
        [r, a]
    }
}

fn angle_tables(grid: &Grid, d: usize) -> (Vec<f32>, Vec<f32>) {
    (0..grid.n[d])
        .map(|i| (grid.coord(d, i).cos() as f32, grid.coord(d, i).sin() as f32))
        .unzip()
}

/// Air3D (Mitchell's toolbox, hj_reachability `Air3d`): evader at the origin facing +x, pursuer
/// at (x, y) with relative heading ψ; ẋ = −v_a + v_b cos ψ + a y, ẏ = v_b sin ψ − a x,
/// ψ̇ = b − a; the evader's turn rate a (|a| ≤ ω_a) maximises, the pursuer's b (|b| ≤ ω_b) minimises.
#[derive(Clone, Debug)]
pub struct Air3d {
    pub evader_speed: f32,
    pub pursuer_speed: f32,
    pub evader_max_turn: f32,
    pub pursuer_max_turn: f32,
    cos: Vec<f32>,
    sin: Vec<f32>,
}

impl Air3d {
    /// hj_reachability's defaults: speeds 5, turn rates 1.
    pub fn new(grid: &Grid) -> Self {
        Self::with(grid, 5.0, 5.0, 1.0, 1.0)
    }
    pub fn with(grid: &Grid, va: f32, vb: f32, wa: f32, wb: f32) -> Self {
        let (cos, sin) = angle_tables(grid, 2);
        Air3d {
            evader_speed: va,
            pursuer_speed: vb,
            evader_max_turn: wa,
            pursuer_max_turn: wb,
            cos,
            sin,
        }
    }
}

impl Dynamics for Air3d {
    fn ndim(&self) -> usize {
        3
    }
    #[inline]
    fn hamiltonian(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32 {
        let (c, s) = (self.cos[idx[2]], self.sin[idx[2]]);
        let f0 = -self.evader_speed + self.pursuer_speed * c;
        let f1 = self.pursuer_speed * s;
        let ga = p[0] * x[1] - p[1] * x[0] - p[2];
        p[0] * f0 + p[1] * f1 + self.evader_max_turn * ga.abs() - self.pursuer_max_turn * p[2].abs()
    }
    #[inline]
    fn partial_max(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]) {
        let (c, s) = (self.cos[idx[2]], self.sin[idx[2]]);
        out[0] = (-self.evader_speed + self.pursuer_speed * c).abs() + x[1].abs() * self.evader_max_turn;
        out[1] = (self.pursuer_speed * s).abs() + x[0].abs() * self.evader_max_turn;
        out[2] = self.evader_max_turn + self.pursuer_max_turn;
    }
}

/// Subsystem one (paper section II.F): z = [x_rel, y_rel, ψ_ego, ψ_obs, u_ego, u_obs], the
/// obstacle's position relative to the ego in the world frame;
/// ẋ_rel = u_o cos ψ_o − u_e cos ψ_e, ẏ_rel = u_o sin ψ_o − u_e sin ψ_e, ψ̇_e = r_e, ψ̇_o = r_o,
/// u̇_e = a_e, u̇_o = a_o. The ego's [r_e, a_e] maximise, the obstacle's [r_o, a_o] minimise.
#[derive(Clone, Debug)]
pub struct Relative6d {
    pub ego: InputBox,
    pub obstacle: InputBox,
    ce: Vec<f32>,
    se: Vec<f32>,
    co: Vec<f32>,
    so: Vec<f32>,
}

impl Relative6d {
    pub fn new(grid: &Grid, ego: InputBox, obstacle: InputBox) -> Self {
        let (ce, se) = angle_tables(grid, 2);
        let (co, so) = angle_tables(grid, 3);
        Relative6d {
            ego,
            obstacle,
            ce,
            se,
            co,
            so,
        }
    }
    /// The paper's grid: 21×31×11×11×11×11 over [−15,15]×[−20,20]×[−π,π)²×[0,25]².
    pub fn paper_grid() -> Grid {
        Self::grid_with(&[21, 31, 11, 11, 11, 11])
    }
    /// The paper's bounds with other node counts.
    pub fn grid_with(n: &[usize]) -> Grid {
        let pi = std::f64::consts::PI;
        Grid {
            lo: vec![-15.0, -20.0, -pi, -pi, 0.0, 0.0],
            hi: vec![15.0, 20.0, pi, pi, 25.0, 25.0],
            n: n.to_vec(),
            periodic: vec![false, false, true, true, false, false],
        }
    }
}

impl Dynamics for Relative6d {
    fn ndim(&self) -> usize {
        6
    }
    #[inline]
    fn hamiltonian(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32 {
        let (ce, se, co, so) = (self.ce[idx[2]], self.se[idx[2]], self.co[idx[3]], self.so[idx[3]]);
        let f0 = x[5] * co - x[4] * ce;
        let f1 = x[5] * so - x[4] * se;
        p[0] * f0 + p[1] * f1 + self.ego.r_max as f32 * p[2].abs() - self.obstacle.r_max as f32 * p[3].abs()
            + self.ego.max_a(p[4])
            + self.obstacle.min_a(p[5])
    }
    #[inline]
    fn partial_max(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]) {
        let (ce, se, co, so) = (self.ce[idx[2]], self.se[idx[2]], self.co[idx[3]], self.so[idx[3]]);
        out[0] = (x[5] * co - x[4] * ce).abs();
        out[1] = (x[5] * so - x[4] * se).abs();
        out[2] = self.ego.r_max as f32;
        out[3] = self.obstacle.r_max as f32;
        out[4] = self.ego.a_mag();
        out[5] = self.obstacle.a_mag();
    }
    #[inline]
    fn hamiltonian_llf(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM], dp: &[f32; MAX_DIM]) -> f32 {
        let (ce, se, co, so) = (self.ce[idx[2]], self.se[idx[2]], self.co[idx[3]], self.so[idx[3]]);
        let f0 = x[5] * co - x[4] * ce;
        let f1 = x[5] * so - x[4] * se;
        let (re, ro) = (self.ego.r_max as f32, self.obstacle.r_max as f32);
        p[0] * f0 + p[1] * f1 + re * p[2].abs() - ro * p[3].abs()
            + self.ego.max_a(p[4])
            + self.obstacle.min_a(p[5])
            + f0.abs() * dp[0]
            + f1.abs() * dp[1]
            + re * dp[2]
            + ro * dp[3]
            + self.ego.a_mag() * dp[4]
            + self.obstacle.a_mag() * dp[5]
    }
}

/// Subsystem two (paper section II.F): the ego alone, z = [x, y, ψ, u], ẋ = u cos ψ,
/// ẏ = u sin ψ, ψ̇ = r, u̇ = a; [r, a] maximise (no disturbance). Solved in a boundary's frame
/// (see [`crate::sdf::RoadFrame`]).
#[derive(Clone, Debug)]
pub struct Road4d {
    pub ego: InputBox,
    c: Vec<f32>,
    s: Vec<f32>,
}

impl Road4d {
    pub fn new(grid: &Grid, ego: InputBox) -> Self {
        let (c, s) = angle_tables(grid, 2);
        Road4d { ego, c, s }
    }
    /// The paper's grid: 41×41×21×41 over [−5,25]²×[−π,π)×[0,40].
    pub fn paper_grid() -> Grid {
        Self::grid_with(&[41, 41, 21, 41])
    }
    pub fn grid_with(n: &[usize]) -> Grid {
        let pi = std::f64::consts::PI;
        Grid {
            lo: vec![-5.0, -5.0, -pi, 0.0],
            hi: vec![25.0, 25.0, pi, 40.0],
            n: n.to_vec(),
            periodic: vec![false, false, true, false],
        }
    }
}

impl Dynamics for Road4d {
    fn ndim(&self) -> usize {
        4
    }
    #[inline]
    fn hamiltonian(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], p: &[f32; MAX_DIM]) -> f32 {
        let (c, s) = (self.c[idx[2]], self.s[idx[2]]);
        x[3] * (p[0] * c + p[1] * s) + self.ego.r_max as f32 * p[2].abs() + self.ego.max_a(p[3])
    }
    #[inline]
    fn partial_max(&self, idx: &[usize; MAX_DIM], x: &[f32; MAX_DIM], out: &mut [f32; MAX_DIM]) {
        let (c, s) = (self.c[idx[2]], self.s[idx[2]]);
        out[0] = (x[3] * c).abs();
        out[1] = (x[3] * s).abs();
        out[2] = self.ego.r_max as f32;
        out[3] = self.ego.a_mag();
    }
}
