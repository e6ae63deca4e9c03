//! Unicycle model, paper eqs. UN1–UN4: z = [X, Y, ψ, u], inputs [r, a].

use super::{VehicleModel, NU};
use serde::{Deserialize, Serialize};

/// Ẋ = u cos ψ, Ẏ = u sin ψ, ψ̇ = r, u̇ = a (eqs. UN1–UN4).
///
/// The paper does not state the ego's input limits. The defaults are ours: yaw rate
/// |r| ≤ π/4 rad/s, acceleration a ∈ [−8, 4] m/s² (emergency braking at ≈0.8 g on dry asphalt,
/// and a strong but plausible forward acceleration). All are configurable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Unicycle {
    /// Yaw-rate limit (rad/s), symmetric.
    pub r_max: f64,
    /// Deceleration limit (m/s², negative).
    pub a_min: f64,
    /// Acceleration limit (m/s²).
    pub a_max: f64,
}

impl Default for Unicycle {
    fn default() -> Self {
        Unicycle {
            r_max: std::f64::consts::FRAC_PI_4,
            a_min: -8.0,
            a_max: 4.0,
        }
    }
}

impl VehicleModel for Unicycle {
    fn nx(&self) -> usize {
        4
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["X [m]", "Y [m]", "psi [rad]", "u [m/s]"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["r [rad/s]", "a [m/s^2]"]
    }
    fn input_bounds(&self) -> ([f64; NU], [f64; NU]) {
        ([-self.r_max, self.a_min], [self.r_max, self.a_max])
    }
    #[inline]
    fn f(&self, z: &[f64], u: &[f64; NU], dz: &mut [f64]) {
        let (s, c) = z[2].sin_cos();
        dz[0] = z[3] * c;
        dz[1] = z[3] * s;
        dz[2] = u[0];
        dz[3] = u[1];
    }
    #[inline]
    fn jacobians(&self, z: &[f64], _u: &[f64; NU], a: &mut [f64], b: &mut [f64]) {
        let (s, c) = z[2].sin_cos();
        a[..16].fill(0.0);
        b[..8].fill(0.0);
        a[2] = -z[3] * s;
        a[3] = c;
        a[4 + 2] = z[3] * c;
        a[4 + 3] = s;
        b[2 * NU] = 1.0;
        b[3 * NU + 1] = 1.0;
    }
    /// Ẋ = u cos ψ and Ẏ = u sin ψ are the only nonlinear rows.
    fn curvature(&self, z: &[f64], _u: &[f64; NU], lam: &[f64], out: &mut [f64]) {
        let (s, c) = z[2].sin_cos();
        out[..16].fill(0.0);
        // ∂²/∂ψ², ∂²/∂ψ∂u
        out[2 * 4 + 2] = -z[3] * (lam[0] * c + lam[1] * s);
        let pu = -lam[0] * s + lam[1] * c;
        out[2 * 4 + 3] = pu;
        out[3 * 4 + 2] = pu;
    }
    fn braking_input(&self) -> [f64; NU] {
        [0.0, self.a_min]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences() {
        let m = Unicycle::default();
        for (z, u) in [
            ([7.0, 5.4, 0.0, 25.0], [-0.3, 2.0]),
            ([1.0, -2.0, 2.5, 3.0], [0.7, -8.0]),
            ([0.0, 0.0, -1.2, 0.0], [0.0, 0.0]),
        ] {
            crate::model::tests::check_jacobians(&m, &z, &u);
            crate::model::tests::check_curvature(&m, &z, &u, &[1.5, -0.7, 2.0, 0.3]);
        }
    }
}
