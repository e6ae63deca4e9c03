//! A stored value function: multilinear interpolation (periodic dimensions wrap, the others
//! clamp to the grid) and gradients by central differences of the interpolant (step = one cell).

use crate::error::HjError;
use crate::grid::{Grid, MAX_DIM};

#[derive(Clone, Debug)]
pub struct ValueFn {
    pub grid: Grid,
    pub data: Vec<f32>,
}

impl ValueFn {
    pub fn new(grid: Grid, data: Vec<f32>) -> Result<Self, HjError> {
        if data.len() != grid.len() {
            return Err(HjError::setup(
                format!("value function: {} values", data.len()),
                format!("a {} grid has {}", grid.shape_string(), grid.len()),
            ));
        }
        Ok(ValueFn { grid, data })
    }

    /// V(x) by multilinear interpolation.
    pub fn value(&self, x: &[f64]) -> f64 {
        let g = &self.grid;
        let nd = g.ndim();
        let strides = g.strides();
        let mut i0 = [0usize; MAX_DIM];
        let mut i1 = [0usize; MAX_DIM];
        let mut t = [0.0f64; MAX_DIM];
        for d in 0..nd {
            let n = g.n[d];
            let mut pos = (x[d] - g.lo[d]) / g.spacing(d);
            if g.periodic[d] {
                pos = pos.rem_euclid(n as f64);
                let f = (pos.floor() as usize).min(n - 1);
                i0[d] = f;
                i1[d] = (f + 1) % n;
                t[d] = pos - f as f64;
            } else {
                pos = pos.clamp(0.0, (n - 1) as f64);
                let f = (pos.floor() as usize).min(n - 2);
                i0[d] = f;
                i1[d] = f + 1;
                t[d] = pos - f as f64;
            }
        }
        let mut acc = 0.0;
        for corner in 0..(1usize << nd) {
            let mut w = 1.0;
            let mut flat = 0;
            for d in 0..nd {
                if corner >> d & 1 == 1 {
                    w *= t[d];
                    flat += i1[d] * strides[d];
                } else {
                    w *= 1.0 - t[d];
                    flat += i0[d] * strides[d];
                }
            }
            if w != 0.0 {
                acc += w * self.data[flat] as f64;
            }
        }
        acc
    }

    /// ∇V(x) (central differences of the interpolant), into `out[..ndim]`.
    pub fn gradient(&self, x: &[f64], out: &mut [f64]) {
        let nd = self.grid.ndim();
        let mut y = [0.0; MAX_DIM];
        y[..nd].copy_from_slice(&x[..nd]);
        for d in 0..nd {
            let h = self.grid.spacing(d);
            y[d] = x[d] + h;
            let vp = self.value(&y[..nd]);
            y[d] = x[d] - h;
            let vm = self.value(&y[..nd]);
            y[d] = x[d];
            out[d] = (vp - vm) / (2.0 * h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_exact_on_multilinear_functions_and_wraps() {
        let g = Grid::new(
            vec![0.0, -1.0, -std::f64::consts::PI],
            vec![2.0, 1.0, std::f64::consts::PI],
            vec![5, 9, 8],
            vec![false, false, true],
        )
        .expect("grid");
        let mut data = vec![0.0; g.len()];
        g.sample(&mut data, &|x| 1.0 + 2.0 * x[0] - 0.5 * x[1] + x[0] * x[1]);
        let v = ValueFn::new(g.clone(), data).expect("vf");
        for x in [[0.3, 0.2, 0.1], [1.7, -0.9, 3.0], [1.0, 0.5, -3.1]] {
            let e = 1.0 + 2.0 * x[0] - 0.5 * x[1] + x[0] * x[1];
            assert!((v.value(&x) - e).abs() < 1e-5);
        }
        let mut gr = [0.0; 3];
        v.gradient(&[1.0, 0.3, 0.0], &mut gr);
        assert!((gr[0] - 2.3).abs() < 1e-5 && (gr[1] - 0.5).abs() < 1e-5 && gr[2].abs() < 1e-6);
        // periodic: cos(ψ) sampled, value at ψ and ψ + 2π agree
        let mut d2 = vec![0.0; g.len()];
        g.sample(&mut d2, &|x| x[2].cos());
        let v2 = ValueFn::new(g, d2).expect("vf");
        assert!((v2.value(&[1.0, 0.0, 3.0]) - v2.value(&[1.0, 0.0, 3.0 - std::f64::consts::TAU])).abs() < 1e-6);
    }
}
