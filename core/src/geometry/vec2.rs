//! 2-D vectors over any [`Real`] scalar.

use crate::ad::Real;
use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the plane (m), generic over the scalar.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct V2<T = f64> {
    pub x: T,
    pub y: T,
}

/// Shorthand constructor.
#[inline(always)]
pub fn v2<T>(x: T, y: T) -> V2<T> {
    V2 { x, y }
}

impl<T: Real> V2<T> {
    #[inline(always)]
    pub fn new(x: T, y: T) -> Self {
        V2 { x, y }
    }
    /// A constant vector (zero gradient) from `f64` coordinates.
    #[inline(always)]
    pub fn cst(p: V2<f64>) -> Self {
        V2 {
            x: T::cst(p.x),
            y: T::cst(p.y),
        }
    }
    /// The values, without gradients.
    #[inline(always)]
    pub fn val(self) -> V2<f64> {
        V2 {
            x: self.x.val(),
            y: self.y.val(),
        }
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the cross product: `self.x * o.y - self.y * o.x`.
    #[inline(always)]
    pub fn cross(self, o: Self) -> T {
        self.x * o.y - self.y * o.x
    }
    #[inline(always)]
    pub fn norm2(self) -> T {
        self.dot(self)
    }
    #[inline(always)]
    pub fn norm(self) -> T {
        self.norm2().sqrt()
    }
    /// Rotated by +90° (counter-clockwise).
    #[inline(always)]
    pub fn perp(self) -> Self {
        V2 { x: -self.y, y: self.x }
    }
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        V2 {
            x: self.x * s,
            y: self.y * s,
        }
    }
}

impl<T: Real> Add for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
        }
    }
}
impl<T: Real> Sub for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
}
impl<T: Real> Neg for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V2 { x: -self.x, y: -self.y }
    }
}
impl<T: Real> Mul<f64> for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f64) -> Self {
        V2 {
            x: self.x * s,
            y: self.y * s,
        }
    }
}
