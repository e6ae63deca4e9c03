//! Dynamic bicycle model with the linear tyre model, paper eqs. DB1–DB8:
//! z = [X, Y, ψ, u, v, r], inputs [F_xT, δ].

use super::{VehicleModel, NU};
use serde::{Deserialize, Serialize};

/// Vehicle parameters of the dynamic bicycle model.
///
/// The paper does not list its parameters. Defaults are the mid-size passenger car commonly
/// quoted after R. Rajamani, *Vehicle Dynamics and Control* (2nd ed., Springer 2012), ch. 2–3:
/// m = 1573 kg, I_z = 2873 kg·m², l_f = 1.10 m, l_r = 1.58 m, and axle cornering stiffnesses
/// C_f = C_r = 80 000 N/rad. Input limits are ours: F_xT ∈ [−8·m, 4·m] N (the unicycle's
/// acceleration limits times the mass) and |δ| ≤ 0.5 rad.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BicycleParams {
    /// Mass m (kg).
    pub m: f64,
    /// Yaw inertia I_z (kg·m²).
    pub iz: f64,
    /// Distance from the centre of gravity to the front axle l_f (m).
    pub lf: f64,
    /// Distance from the centre of gravity to the rear axle l_r (m).
    pub lr: f64,
    /// Front axle cornering stiffness C_f (N/rad).
    pub cf: f64,
    /// Rear axle cornering stiffness C_r (N/rad).
    pub cr: f64,
    /// Speed floor used in the slip angles α = …/u (m/s): below it the tyre forces are those at
    /// `u_floor`, which keeps the model finite as u → 0 and the explicit Euler step of the MPC
    /// (T = 0.05 s) stable (the controller refuses a period T ≥ [`VehicleModel::euler_dt_max`],
    /// 0.083 s at the defaults). Above it the model is exactly DB1–DB8.
    pub u_floor: f64,
    /// Limits of the total longitudinal tyre force F_xT (N).
    pub fx_min: f64,
    pub fx_max: f64,
    /// Steering limit |δ| ≤ delta_max (rad).
    pub delta_max: f64,
}

impl Default for BicycleParams {
    fn default() -> Self {
        let m = 1573.0;
        BicycleParams {
            m,
            iz: 2873.0,
            lf: 1.10,
            lr: 1.58,
            cf: 80_000.0,
            cr: 80_000.0,
            u_floor: 5.0,
            fx_min: -8.0 * m,
            fx_max: 4.0 * m,
            delta_max: 0.5,
        }
    }
}

/// The dynamic bicycle model (eqs. DB1–DB8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Bicycle {
    pub params: BicycleParams,
}

impl Bicycle {
    /// Effective speed in the slip angles, and whether `u` is above the floor (∂/∂u ≠ 0).
    #[inline]
    fn ue(&self, u: f64) -> (f64, bool) {
        if u > self.params.u_floor {
            (u, true)
        } else {
            (self.params.u_floor, false)
        }
    }
}

impl VehicleModel for Bicycle {
    fn nx(&self) -> usize {
        6
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["X [m]", "Y [m]", "psi [rad]", "u [m/s]", "v [m/s]", "r [rad/s]"]
    }
    fn input_names(&self) -> &'static [&'static str] {
        &["F_xT [N]", "delta [rad]"]
    }
    fn input_bounds(&self) -> ([f64; NU], [f64; NU]) {
        let p = &self.params;
        ([p.fx_min, -p.delta_max], [p.fx_max, p.delta_max])
    }
    #[inline]
    fn f(&self, z: &[f64], u: &[f64; NU], dz: &mut [f64]) {
        let p = &self.params;
        let (psi, vu, vv, r) = (z[2], z[3], z[4], z[5]);
        let (fx, delta) = (u[0], u[1]);
        let (s, c) = psi.sin_cos();
        let (ue, _) = self.ue(vu);
        let fyf = p.cf * (delta - (vv + p.lf * r) / ue);
        let fyr = p.cr * (-(vv - p.lr * r) / ue);
        dz[0] = vu * c - vv * s;
        dz[1] = vv * c + vu * s;
        dz[2] = r;
        dz[3] = vv * r + fx / p.m;
        dz[4] = -vu * r + (fyf + fyr) / p.m;
        dz[5] = (p.lf * fyf - p.lr * fyr) / p.iz;
    }
    #[inline]
    fn jacobians(&self, z: &[f64], _u: &[f64; NU], a: &mut [f64], b: &mut [f64]) {
        let p = &self.params;
        let (psi, vu, vv, r) = (z[2], z[3], z[4], z[5]);
        let (s, c) = psi.sin_cos();
        let (ue, live) = self.ue(vu);
        a[..36].fill(0.0);
        b[..12].fill(0.0);
        let n = 6;
        // Ẋ, Ẏ
        a[2] = -vu * s - vv * c;
        a[3] = c;
        a[4] = -s;
        a[n + 2] = -vv * s + vu * c;
        a[n + 3] = s;
        a[n + 4] = c;
        // ψ̇ = r
        a[2 * n + 5] = 1.0;
        // u̇ = v r + F/m
        a[3 * n + 4] = r;
        a[3 * n + 5] = vv;
        b[3 * NU] = 1.0 / p.m;
        // slip-angle derivatives
        let dfu = if live { (vv + p.lf * r) / (ue * ue) } else { 0.0 };
        let dru = if live { (vv - p.lr * r) / (ue * ue) } else { 0.0 };
        let (dfv, dfr) = (-1.0 / ue, -p.lf / ue);
        let (drv, drr) = (-1.0 / ue, p.lr / ue);
        // v̇ = −u r + (C_f α_f + C_r α_r)/m
        a[4 * n + 3] = -r + (p.cf * dfu + p.cr * dru) / p.m;
        a[4 * n + 4] = (p.cf * dfv + p.cr * drv) / p.m;
        a[4 * n + 5] = -vu + (p.cf * dfr + p.cr * drr) / p.m;
        b[4 * NU + 1] = p.cf / p.m;
        // ṙ = (l_f C_f α_f − l_r C_r α_r)/I_z
        a[5 * n + 3] = (p.lf * p.cf * dfu - p.lr * p.cr * dru) / p.iz;
        a[5 * n + 4] = (p.lf * p.cf * dfv - p.lr * p.cr * drv) / p.iz;
        a[5 * n + 5] = (p.lf * p.cf * dfr - p.lr * p.cr * drr) / p.iz;
        b[5 * NU + 1] = p.lf * p.cf / p.iz;
    }
    /// The kinematic rows (Ẋ, Ẏ in ψ, u, v), the products u·r and v·r, and the slip angles'
    /// 1/u (above the speed floor).
    fn curvature(&self, z: &[f64], _u: &[f64; NU], lam: &[f64], out: &mut [f64]) {
        let p = &self.params;
        let (psi, vu, vv, r) = (z[2], z[3], z[4], z[5]);
        let (s, c) = psi.sin_cos();
        let (ue, live) = self.ue(vu);
        let n = 6;
        out[..36].fill(0.0);
        let mut set = |i: usize, j: usize, v: f64| {
            out[i * n + j] += v;
            if i != j {
                out[j * n + i] += v;
            }
        };
        // Ẋ = u c − v s, Ẏ = v c + u s
        set(2, 2, lam[0] * (-vu * c + vv * s) + lam[1] * (-vv * c - vu * s));
        set(2, 3, -lam[0] * s + lam[1] * c);
        set(2, 4, -lam[0] * c - lam[1] * s);
        // u̇ = v r + F/m
        set(4, 5, lam[3]);
        // v̇ = −u r + (C_f α_f + C_r α_r)/m, ṙ = (l_f C_f α_f − l_r C_r α_r)/I_z with
        // α_f = δ − (v + l_f r)/u, α_r = −(v − l_r r)/u
        set(3, 5, -lam[4]);
        if live {
            let (u2, u3) = (ue * ue, ue * ue * ue);
            // second derivatives of α_f and α_r in (u, u), (u, v), (u, r)
            let af = [-2.0 * (vv + p.lf * r) / u3, 1.0 / u2, p.lf / u2];
            let ar = [-2.0 * (vv - p.lr * r) / u3, 1.0 / u2, -p.lr / u2];
            for (k, j) in [3, 4, 5].into_iter().enumerate() {
                let fv = (p.cf * af[k] + p.cr * ar[k]) / p.m;
                let fr = (p.lf * p.cf * af[k] - p.lr * p.cr * ar[k]) / p.iz;
                set(3, j, lam[4] * fv + lam[5] * fr);
            }
        }
    }
    fn braking_input(&self) -> [f64; NU] {
        [self.params.fx_min, 0.0]
    }
    /// The lateral speed and yaw rate decay with the eigenvalues λ of their 2×2 block of ∂f/∂z
    /// (straight driving, v = r = 0); Euler's step is stable when |1 + Tλ| < 1, i.e.
    /// T < −2 Re λ / |λ|². The fastest decay is at standstill (the slip angles taken at
    /// `u_floor`, no u·r coupling): at the defaults T < 0.083 s. Checked at speeds 0–100 m/s (the states' range); eigenvalues
    /// with Re λ ≥ 0 (a continuous instability, not the step's) are left out.
    fn euler_dt_max(&self) -> f64 {
        let (mut a, mut b) = ([0.0; 36], [0.0; 12]);
        let mut t_max = f64::INFINITY;
        for i in 0..=200 {
            let z = [0.0, 0.0, 0.0, 0.5 * i as f64, 0.0, 0.0];
            self.jacobians(&z, &[0.0; NU], &mut a, &mut b);
            let (p, q, r, s) = (a[4 * 6 + 4], a[4 * 6 + 5], a[5 * 6 + 4], a[5 * 6 + 5]);
            let (half_tr, det) = (0.5 * (p + s), p * s - q * r);
            let disc = half_tr * half_tr - det;
            let eigen: Vec<(f64, f64)> = if disc >= 0.0 {
                vec![(half_tr + disc.sqrt(), 0.0), (half_tr - disc.sqrt(), 0.0)]
            } else {
                vec![(half_tr, (-disc).sqrt())]
            };
            for (re, im) in eigen {
                if re < 0.0 {
                    t_max = t_max.min(-2.0 * re / (re * re + im * im));
                }
            }
        }
        t_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_is_stable_below_euler_dt_max_and_diverges_above() {
        let m = Bicycle::default();
        let t_max = m.euler_dt_max();
        assert!((t_max - 0.083).abs() < 1e-3, "{t_max}");
        // a lateral disturbance at standstill (the binding speed): Euler at 0.95 T_max
        // decays, at 1.05 T_max it grows
        let lateral = |t: f64| {
            let mut z = [0.0, 0.0, 0.0, 0.0, 0.5, 0.2];
            let mut next = [0.0; 6];
            for _ in 0..400 {
                m.euler_step(&z, &[0.0, 0.0], t, &mut next);
                z = next;
                z[3] = 0.0; // hold the speed
            }
            z[4].hypot(z[5])
        };
        assert!(lateral(0.95 * t_max) < 1e-3, "{}", lateral(0.95 * t_max));
        assert!(lateral(1.05 * t_max) > 1.0, "{}", lateral(1.05 * t_max));
        assert_eq!(crate::model::Unicycle::default().euler_dt_max(), f64::INFINITY);
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let m = Bicycle::default();
        for (z, u) in [
            ([7.0, 5.4, 0.0, 25.0, 0.3, -0.2], [2000.0, 0.05]),
            ([1.0, -2.0, 2.5, 12.0, -0.5, 0.4], [-9000.0, -0.3]),
            ([0.0, 0.0, -1.2, 30.0, 0.0, 0.0], [0.0, 0.0]),
            // below the speed floor: finite, and the Jacobian is that of the floored model
            ([0.0, 0.0, 0.3, 2.0, 0.1, 0.05], [100.0, 0.1]),
        ] {
            crate::model::tests::check_jacobians(&m, &z, &u);
            crate::model::tests::check_curvature(&m, &z, &u, &[1.5, -0.7, 2.0, 0.3, -1.1, 0.8]);
        }
    }

    #[test]
    fn finite_at_standstill() {
        let m = Bicycle::default();
        let mut dz = [0.0; 6];
        m.f(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0, 0.5], &mut dz);
        assert!(dz.iter().all(|v| v.is_finite()));
        let mut z = [0.0, 0.0, 0.0, 0.5, 0.0, 0.0];
        m.rk4(&mut z, &[-10_000.0, 0.5], 1.0, 20);
        assert!(z.iter().all(|v| v.is_finite()));
        assert_eq!(z[3], 0.0, "braking to standstill holds at zero speed");
    }

    #[test]
    fn steady_turn_has_understeer_sign() {
        // Constant small steering at 20 m/s: positive δ turns left (positive yaw rate).
        let m = Bicycle::default();
        let mut z = [0.0, 0.0, 0.0, 20.0, 0.0, 0.0];
        let fx_hold = 0.0;
        m.rk4(&mut z, &[fx_hold, 0.02], 3.0, 300);
        assert!(z[5] > 0.0 && z[1] > 0.0, "{z:?}");
        // Linear-model steady-state yaw rate: r = u δ / (L + K u²) with
        // K = m (l_r C_r − l_f C_f) / (L C_f C_r).
        let p = &m.params;
        let l = p.lf + p.lr;
        let k = p.m * (p.lr * p.cr - p.lf * p.cf) / (l * p.cf * p.cr);
        let r_ss = z[3] * 0.02 / (l + k * z[3] * z[3]);
        assert!((z[5] - r_ss).abs() < 0.02 * r_ss, "r {} vs {}", z[5], r_ss);
    }
}
