//! Scalars for exact gradients: every energy, penalty and geometric predicate in ecam is
//! written once, generic over [`Real`], and evaluated either with `f64` (value only) or with
//! [`Dual3`] (value and gradient with respect to the three pose variables X, Y, ψ of one ego).
//!
//! Forward-mode automatic differentiation gives gradients that are exact to rounding, so the
//! finite-difference tests check the closed forms' *derivatives* rather than a hand-written
//! gradient that could silently disagree with the value.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar: `f64`, or a dual number carrying a gradient.
pub trait Real:
    Copy
    + Debug
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant (zero gradient).
    fn cst(v: f64) -> Self;
    /// The value, without the gradient.
    fn val(self) -> f64;
    fn sqrt(self) -> Self;
    fn ln(self) -> Self;
    fn ln_1p(self) -> Self;
    fn exp(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn asinh(self) -> Self;
    fn atanh(self) -> Self;
    fn atan2(self, x: Self) -> Self;
    fn abs(self) -> Self {
        if self.val() < 0.0 {
            -self
        } else {
            self
        }
    }
    fn hypot(self, other: Self) -> Self {
        (self * self + other * other).sqrt()
    }
    fn max(self, other: Self) -> Self {
        if self.val() >= other.val() {
            self
        } else {
            other
        }
    }
    fn min(self, other: Self) -> Self {
        if self.val() <= other.val() {
            self
        } else {
            other
        }
    }
    fn zero() -> Self {
        Self::cst(0.0)
    }
    fn one() -> Self {
        Self::cst(1.0)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn val(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn ln_1p(self) -> Self {
        f64::ln_1p(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn asinh(self) -> Self {
        f64::asinh(self)
    }
    #[inline(always)]
    fn atanh(self) -> Self {
        f64::atanh(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

/// Dual number with a 3-component gradient: `v + g·ε`, ε² = 0. Its value is computed by the
/// same `f64` operations as the `f64` evaluation of the same expression, so a `Dual3`
/// evaluation's value is bitwise the `f64` one (the line search relies on it).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Dual3 {
    pub v: f64,
    pub g: [f64; 3],
}

impl Dual3 {
    /// The `i`-th independent variable with value `v`.
    #[inline(always)]
    pub fn var(v: f64, i: usize) -> Self {
        let mut g = [0.0; 3];
        g[i] = 1.0;
        Dual3 { v, g }
    }
    /// Chain rule: `f(self)` given `f` and `f'` at `self.v`.
    #[inline(always)]
    fn chain(self, f: f64, df: f64) -> Self {
        Dual3 {
            v: f,
            g: [self.g[0] * df, self.g[1] * df, self.g[2] * df],
        }
    }
}

impl PartialOrd for Dual3 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.v.partial_cmp(&other.v)
    }
}

impl Add for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Dual3 {
            v: self.v + o.v,
            g: [self.g[0] + o.g[0], self.g[1] + o.g[1], self.g[2] + o.g[2]],
        }
    }
}
impl Sub for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Dual3 {
            v: self.v - o.v,
            g: [self.g[0] - o.g[0], self.g[1] - o.g[1], self.g[2] - o.g[2]],
        }
    }
}
impl Mul for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Dual3 {
            v: self.v * o.v,
            g: [
                self.g[0] * o.v + self.v * o.g[0],
                self.g[1] * o.v + self.v * o.g[1],
                self.g[2] * o.v + self.v * o.g[2],
            ],
        }
    }
}
impl Div for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        // the value as f64 divides it (bitwise the same), the gradient by the reciprocal
        let q = self.v / o.v;
        Dual3 {
            v: q,
            g: [
                (self.g[0] - q * o.g[0]) * inv,
                (self.g[1] - q * o.g[1]) * inv,
                (self.g[2] - q * o.g[2]) * inv,
            ],
        }
    }
}
impl Neg for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Dual3 {
            v: -self.v,
            g: [-self.g[0], -self.g[1], -self.g[2]],
        }
    }
}
impl AddAssign for Dual3 {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl SubAssign for Dual3 {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl MulAssign for Dual3 {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}
impl Add<f64> for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: f64) -> Self {
        Dual3 { v: self.v + o, g: self.g }
    }
}
impl Sub<f64> for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: f64) -> Self {
        Dual3 { v: self.v - o, g: self.g }
    }
}
impl Mul<f64> for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        Dual3 {
            v: self.v * o,
            g: [self.g[0] * o, self.g[1] * o, self.g[2] * o],
        }
    }
}
impl Div<f64> for Dual3 {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        let inv = 1.0 / o;
        Dual3 {
            v: self.v / o,
            g: [self.g[0] * inv, self.g[1] * inv, self.g[2] * inv],
        }
    }
}

impl Real for Dual3 {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Dual3 { v, g: [0.0; 3] }
    }
    #[inline(always)]
    fn val(self) -> f64 {
        self.v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    #[inline(always)]
    fn ln_1p(self) -> Self {
        self.chain(self.v.ln_1p(), 1.0 / (1.0 + self.v))
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(s, c)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(c, -s)
    }
    #[inline(always)]
    fn asinh(self) -> Self {
        self.chain(self.v.asinh(), 1.0 / (self.v * self.v + 1.0).sqrt())
    }
    #[inline(always)]
    fn atanh(self) -> Self {
        self.chain(self.v.atanh(), 1.0 / (1.0 - self.v * self.v))
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        // d atan2(y, x) = (x dy - y dx) / (x² + y²)
        let r2 = x.v * x.v + self.v * self.v;
        let v = self.v.atan2(x.v);
        Dual3 {
            v,
            g: [
                (x.v * self.g[0] - self.v * x.g[0]) / r2,
                (x.v * self.g[1] - self.v * x.g[1]) / r2,
                (x.v * self.g[2] - self.v * x.g[2]) / r2,
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd<F: Fn(f64) -> f64>(f: F, x: f64) -> f64 {
        let h = 1e-6 * (1.0 + x.abs());
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn elementary_derivatives_match_finite_differences() {
        let x0 = 0.37;
        let x = Dual3::var(x0, 1);
        type Case = (Dual3, fn(f64) -> f64);
        let cases: Vec<Case> = vec![
            (x.sqrt(), f64::sqrt),
            (x.ln(), f64::ln),
            (x.ln_1p(), f64::ln_1p),
            (x.exp(), f64::exp),
            (x.sin(), f64::sin),
            (x.cos(), f64::cos),
            (x.asinh(), f64::asinh),
            (x.atanh(), f64::atanh),
        ];
        for (d, f) in cases {
            assert!((d.v - f(x0)).abs() < 1e-15);
            assert!((d.g[1] - fd(f, x0)).abs() < 1e-8, "{d:?}");
            assert_eq!(d.g[0], 0.0);
        }
    }

    #[test]
    fn products_quotients_and_atan2() {
        let a = Dual3::var(1.3, 0);
        let b = Dual3::var(-0.4, 2);
        let q = (a * b + a) / (b * b + 2.0);
        let f = |x: f64, y: f64| (x * y + x) / (y * y + 2.0);
        assert!((q.g[0] - fd(|x| f(x, -0.4), 1.3)).abs() < 1e-8);
        assert!((q.g[2] - fd(|y| f(1.3, y), -0.4)).abs() < 1e-8);
        let t = b.atan2(a);
        assert!((t.g[0] - fd(|x| (-0.4f64).atan2(x), 1.3)).abs() < 1e-8);
        assert!((t.g[2] - fd(|y| y.atan2(1.3), -0.4)).abs() < 1e-8);
    }
}
