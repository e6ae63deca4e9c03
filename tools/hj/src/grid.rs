//! Uniform Cartesian grids (row-major, the last dimension fastest), hj_reachability's layout:
//! a periodic dimension has `n` nodes over `[lo, hi)` (spacing `(hi − lo)/n`), any other `n`
//! nodes over `[lo, hi]` (spacing `(hi − lo)/(n − 1)`).

use crate::error::HjError;
use serde::{Deserialize, Serialize};

/// The largest supported dimension.
pub const MAX_DIM: usize = 6;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub n: Vec<usize>,
    pub periodic: Vec<bool>,
}

impl Grid {
    /// A grid; errors name the offending dimension and value.
    pub fn new(lo: Vec<f64>, hi: Vec<f64>, n: Vec<usize>, periodic: Vec<bool>) -> Result<Grid, HjError> {
        let d = n.len();
        if d == 0 || d > MAX_DIM {
            return Err(HjError::setup(format!("grid: {d} dimensions"), format!("supported: 1..={MAX_DIM}")));
        }
        if lo.len() != d || hi.len() != d || periodic.len() != d {
            return Err(HjError::setup(
                format!("grid: lo/hi/n/periodic lengths {}/{}/{}/{}", lo.len(), hi.len(), d, periodic.len()),
                "must be equal",
            ));
        }
        for k in 0..d {
            if n[k] < 4 {
                return Err(HjError::setup(format!("grid: n[{k}] = {}", n[k]), "needs at least 4 nodes"));
            }
            if hi[k] <= lo[k] || !lo[k].is_finite() || !hi[k].is_finite() {
                return Err(HjError::setup(
                    format!("grid: dimension {k}: bounds [{}, {}]", lo[k], hi[k]),
                    "must be finite with lo < hi",
                ));
            }
        }
        Ok(Grid { lo, hi, n, periodic })
    }
    pub fn ndim(&self) -> usize {
        self.n.len()
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.n.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn spacing(&self, d: usize) -> f64 {
        if self.periodic[d] {
            (self.hi[d] - self.lo[d]) / self.n[d] as f64
        } else {
            (self.hi[d] - self.lo[d]) / (self.n[d] - 1) as f64
        }
    }
    pub fn coord(&self, d: usize, i: usize) -> f64 {
        self.lo[d] + i as f64 * self.spacing(d)
    }
    /// Row-major strides.
    pub fn strides(&self) -> [usize; MAX_DIM] {
        let mut s = [0; MAX_DIM];
        let mut acc = 1;
        for d in (0..self.ndim()).rev() {
            s[d] = acc;
            acc *= self.n[d];
        }
        s
    }
    /// Multi-index of a flat index.
    pub fn unravel(&self, mut flat: usize) -> [usize; MAX_DIM] {
        let mut idx = [0; MAX_DIM];
        for d in (0..self.ndim()).rev() {
            idx[d] = flat % self.n[d];
            flat /= self.n[d];
        }
        idx
    }
    /// Coordinates of a node.
    pub fn point(&self, idx: &[usize]) -> [f64; MAX_DIM] {
        let mut x = [0.0; MAX_DIM];
        for d in 0..self.ndim() {
            x[d] = self.coord(d, idx[d]);
        }
        x
    }
    /// `n0×n1×…` for humans.
    pub fn shape_string(&self) -> String {
        self.n.iter().map(|n| n.to_string()).collect::<Vec<_>>().join("×")
    }
    /// Fill `out` (length `len()`) with `g(x)` at every node, in parallel.
    pub fn sample(&self, out: &mut [f32], g: &(dyn Fn(&[f64]) -> f64 + Sync)) {
        use rayon::prelude::*;
        let nd = self.ndim();
        out.par_chunks_mut(4096).enumerate().for_each(|(k, chunk)| {
            let mut idx = self.unravel(k * 4096);
            for o in chunk.iter_mut() {
                let x = self.point(&idx);
                *o = g(&x[..nd]) as f32;
                advance(&mut idx, &self.n);
            }
        });
    }
}

/// Odometer increment of a multi-index (last dimension fastest).
#[inline]
pub fn advance(idx: &mut [usize; MAX_DIM], n: &[usize]) {
    for d in (0..n.len()).rev() {
        idx[d] += 1;
        if idx[d] < n[d] {
            return;
        }
        idx[d] = 0;
    }
}
