//! Vehicle models behind one trait: the unicycle (paper eqs. UN1–UN4) and the dynamic bicycle
//! with the linear tyre model (eqs. DB1–DB8).
//!
//! State vectors always start with the pose `[X, Y, ψ, ...]` (m, m, rad) followed by the
//! longitudinal speed `u` (m/s); the energy only depends on the pose.

mod bicycle;
mod check;
mod unicycle;

pub use bicycle::{Bicycle, BicycleParams};
pub use unicycle::Unicycle;

use serde::{Deserialize, Serialize};

/// Largest state dimension of any model (the bicycle's 6).
pub const NX_MAX: usize = 6;
/// Input dimension of every model.
pub const NU: usize = 2;

/// A continuous-time vehicle model ż = f(z, u) with box-bounded inputs.
pub trait VehicleModel: std::fmt::Debug + Send + Sync {
    /// State dimension (≤ [`NX_MAX`]).
    fn nx(&self) -> usize;
    /// Human-readable names of the states, with units.
    fn state_names(&self) -> &'static [&'static str];
    /// Human-readable names of the inputs, with units.
    fn input_names(&self) -> &'static [&'static str];
    /// Lower and upper input bounds.
    fn input_bounds(&self) -> ([f64; NU], [f64; NU]);
    /// ż = f(z, u).
    fn f(&self, z: &[f64], u: &[f64; NU], dz: &mut [f64]);
    /// Jacobians ∂f/∂z (row-major `nx × nx`, into `a`) and ∂f/∂u (row-major `nx × NU`, into `b`).
    fn jacobians(&self, z: &[f64], u: &[f64; NU], a: &mut [f64], b: &mut [f64]);
    /// `Σ_i λ_i ∇²_z f_i(z, u)` (row-major `nx × nx`, into `out`): the dynamics' curvature
    /// weighted by the multipliers `λ` (`nx` of them). Both models are linear in the inputs (∂f/∂u
    /// depends on neither z nor u), so this is the whole second-order term of λᵀf.
    fn curvature(&self, z: &[f64], u: &[f64; NU], lam: &[f64], out: &mut [f64]);
    /// World velocity (Ẋ, Ẏ) in state `z` (m/s): the first two components of f, which in
    /// both models depend on the state alone.
    fn velocity(&self, z: &[f64]) -> [f64; 2] {
        let mut dz = [0.0; NX_MAX];
        self.f(z, &self.neutral_input(z), &mut dz[..self.nx()]);
        [dz[0], dz[1]]
    }
    /// Index of the longitudinal speed in the state (3 for both models).
    fn speed_index(&self) -> usize {
        3
    }
    /// Inputs that hold the current speed and go straight (used to pad a shifted plan).
    fn neutral_input(&self, _z: &[f64]) -> [f64; NU] {
        [0.0; NU]
    }
    /// Full-braking, straight-ahead input: the fallback when no plan is usable.
    fn braking_input(&self) -> [f64; NU];
    /// The longest period T for which the explicit Euler step of the MPC's prediction
    /// ([`VehicleModel::euler_step`]) is stable (s); `∞` when no state decays (the unicycle).
    fn euler_dt_max(&self) -> f64 {
        f64::INFINITY
    }

    /// One explicit Euler step of length `t` as in the paper's MPC constraint
    /// z_{k+1} = z_k + f(z_k, u_k)·T, with the speed kept non-negative (braking stops the car,
    /// it does not reverse). Returns whether the speed was clamped.
    fn euler_step(&self, z: &[f64], u: &[f64; NU], t: f64, out: &mut [f64]) -> bool {
        let n = self.nx();
        let mut dz = [0.0; NX_MAX];
        self.f(z, u, &mut dz[..n]);
        for i in 0..n {
            out[i] = z[i] + t * dz[i];
        }
        let s = self.speed_index();
        if out[s] < 0.0 {
            out[s] = 0.0;
            true
        } else {
            false
        }
    }

    /// Jacobians of [`VehicleModel::euler_step`]: A = I + T ∂f/∂z, B = T ∂f/∂u (rows of a
    /// clamped speed are zero).
    fn euler_jacobians(&self, z: &[f64], u: &[f64; NU], t: f64, a: &mut [f64], b: &mut [f64]) {
        let n = self.nx();
        self.jacobians(z, u, a, b);
        for v in a[..n * n].iter_mut() {
            *v *= t;
        }
        for v in b[..n * NU].iter_mut() {
            *v *= t;
        }
        for i in 0..n {
            a[i * n + i] += 1.0;
        }
        let mut next = [0.0; NX_MAX];
        if self.euler_step(z, u, t, &mut next[..n]) {
            let s = self.speed_index();
            for j in 0..n {
                a[s * n + j] = 0.0;
            }
            for j in 0..NU {
                b[s * NU + j] = 0.0;
            }
        }
    }

    /// The curvature of [`VehicleModel::euler_step`] weighted by `λ`: `T·Σ_i λ_i ∇²_z f_i`,
    /// without the speed's row when the step clamps it (that row is then constant).
    fn euler_curvature(&self, z: &[f64], u: &[f64; NU], t: f64, lam: &[f64], out: &mut [f64]) {
        let n = self.nx();
        let mut l = [0.0; NX_MAX];
        l[..n].copy_from_slice(&lam[..n]);
        let mut next = [0.0; NX_MAX];
        if self.euler_step(z, u, t, &mut next[..n]) {
            l[self.speed_index()] = 0.0;
        }
        self.curvature(z, u, &l[..n], out);
        for v in out[..n * n].iter_mut() {
            *v *= t;
        }
    }

    /// Integrate the continuous dynamics over `t` with `substeps` classical Runge–Kutta steps,
    /// the input held constant (zero-order hold). The plant of the closed loop. Braking stops
    /// the car, it does not reverse it: the speed is kept ≥ 0 in every stage (a stage state
    /// with a negative speed is the car at standstill), not only after the step, so a stopped
    /// car that keeps braking stays where it is.
    fn rk4(&self, z: &mut [f64], u: &[f64; NU], t: f64, substeps: usize) {
        let n = self.nx();
        let h = t / substeps.max(1) as f64;
        let s = self.speed_index();
        // standstill: speed and the states after it (lateral speed, yaw rate) are zero
        let stop = |x: &mut [f64]| {
            if x[s] < 0.0 {
                x[s] = 0.0;
                for v in x.iter_mut().take(n).skip(s + 1) {
                    *v = 0.0;
                }
            }
        };
        for _ in 0..substeps.max(1) {
            let mut k1 = [0.0; NX_MAX];
            let mut k2 = [0.0; NX_MAX];
            let mut k3 = [0.0; NX_MAX];
            let mut k4 = [0.0; NX_MAX];
            let mut tmp = [0.0; NX_MAX];
            self.f(z, u, &mut k1[..n]);
            for i in 0..n {
                tmp[i] = z[i] + 0.5 * h * k1[i];
            }
            stop(&mut tmp[..n]);
            self.f(&tmp[..n], u, &mut k2[..n]);
            for i in 0..n {
                tmp[i] = z[i] + 0.5 * h * k2[i];
            }
            stop(&mut tmp[..n]);
            self.f(&tmp[..n], u, &mut k3[..n]);
            for i in 0..n {
                tmp[i] = z[i] + h * k3[i];
            }
            stop(&mut tmp[..n]);
            self.f(&tmp[..n], u, &mut k4[..n]);
            for i in 0..n {
                z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            stop(z);
        }
    }
}

/// Which model, as named in scenario files and on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    #[default]
    Unicycle,
    Bicycle,
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ModelKind::Unicycle => "unicycle",
            ModelKind::Bicycle => "bicycle",
        })
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "unicycle" => Ok(ModelKind::Unicycle),
            "bicycle" => Ok(ModelKind::Bicycle),
            o => Err(format!("unknown model {o:?} (expected unicycle or bicycle)")),
        }
    }
}

/// Either model, dispatched by `match` (no allocation, inlinable).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum AnyModel {
    Unicycle(Unicycle),
    Bicycle(Bicycle),
}

impl AnyModel {
    /// The model of that kind with default parameters and bounds.
    pub fn default_of(kind: ModelKind) -> Self {
        match kind {
            ModelKind::Unicycle => AnyModel::Unicycle(Unicycle::default()),
            ModelKind::Bicycle => AnyModel::Bicycle(Bicycle::default()),
        }
    }
    pub fn kind(&self) -> ModelKind {
        match self {
            AnyModel::Unicycle(_) => ModelKind::Unicycle,
            AnyModel::Bicycle(_) => ModelKind::Bicycle,
        }
    }
    /// Builds the full state from the pose-and-speed `[X, Y, ψ, u]` (v = r = 0 for the bicycle).
    pub fn state_from_unicycle(&self, s: [f64; 4]) -> Vec<f64> {
        let mut z = vec![0.0; self.nx()];
        z[..4].copy_from_slice(&s);
        z
    }
    fn inner(&self) -> &dyn VehicleModel {
        match self {
            AnyModel::Unicycle(m) => m,
            AnyModel::Bicycle(m) => m,
        }
    }
}

impl VehicleModel for AnyModel {
    fn nx(&self) -> usize {
        self.inner().nx()
    }
    fn state_names(&self) -> &'static [&'static str] {
        self.inner().state_names()
    }
    fn input_names(&self) -> &'static [&'static str] {
        self.inner().input_names()
    }
    fn input_bounds(&self) -> ([f64; NU], [f64; NU]) {
        self.inner().input_bounds()
    }
    fn euler_dt_max(&self) -> f64 {
        self.inner().euler_dt_max()
    }
    #[inline]
    fn f(&self, z: &[f64], u: &[f64; NU], dz: &mut [f64]) {
        match self {
            AnyModel::Unicycle(m) => m.f(z, u, dz),
            AnyModel::Bicycle(m) => m.f(z, u, dz),
        }
    }
    #[inline]
    fn jacobians(&self, z: &[f64], u: &[f64; NU], a: &mut [f64], b: &mut [f64]) {
        match self {
            AnyModel::Unicycle(m) => m.jacobians(z, u, a, b),
            AnyModel::Bicycle(m) => m.jacobians(z, u, a, b),
        }
    }
    fn curvature(&self, z: &[f64], u: &[f64; NU], lam: &[f64], out: &mut [f64]) {
        self.inner().curvature(z, u, lam, out)
    }
    fn neutral_input(&self, z: &[f64]) -> [f64; NU] {
        self.inner().neutral_input(z)
    }
    fn braking_input(&self) -> [f64; NU] {
        self.inner().braking_input()
    }
    // the integrators run per model, so that each is compiled for its own state size (the
    // same operations: bitwise the same results, without a dispatch per derivative)
    fn euler_step(&self, z: &[f64], u: &[f64; NU], t: f64, out: &mut [f64]) -> bool {
        match self {
            AnyModel::Unicycle(m) => m.euler_step(z, u, t, out),
            AnyModel::Bicycle(m) => m.euler_step(z, u, t, out),
        }
    }
    fn rk4(&self, z: &mut [f64], u: &[f64; NU], t: f64, substeps: usize) {
        match self {
            AnyModel::Unicycle(m) => m.rk4(z, u, t, substeps),
            AnyModel::Bicycle(m) => m.rk4(z, u, t, substeps),
        }
    }
    fn euler_jacobians(&self, z: &[f64], u: &[f64; NU], t: f64, a: &mut [f64], b: &mut [f64]) {
        match self {
            AnyModel::Unicycle(m) => m.euler_jacobians(z, u, t, a, b),
            AnyModel::Bicycle(m) => m.euler_jacobians(z, u, t, a, b),
        }
    }
    fn euler_curvature(&self, z: &[f64], u: &[f64; NU], t: f64, lam: &[f64], out: &mut [f64]) {
        match self {
            AnyModel::Unicycle(m) => m.euler_curvature(z, u, t, lam, out),
            AnyModel::Bicycle(m) => m.euler_curvature(z, u, t, lam, out),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Central finite-difference check of both Jacobians at (z, u).
    pub(crate) fn check_jacobians(m: &dyn VehicleModel, z: &[f64], u: &[f64; NU]) {
        let n = m.nx();
        let mut a = vec![0.0; n * n];
        let mut b = vec![0.0; n * NU];
        m.jacobians(z, u, &mut a, &mut b);
        let mut fp = vec![0.0; n];
        let mut fm = vec![0.0; n];
        for j in 0..n {
            let h = 1e-6 * (1.0 + z[j].abs());
            let mut zp = z.to_vec();
            let mut zm = z.to_vec();
            zp[j] += h;
            zm[j] -= h;
            m.f(&zp, u, &mut fp);
            m.f(&zm, u, &mut fm);
            for i in 0..n {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let an = a[i * n + j];
                assert!(
                    (fd - an).abs() <= 1e-6 * (1.0 + an.abs()),
                    "{m:?}: dA[{i}][{j}] analytic {an} vs fd {fd}"
                );
            }
        }
        for j in 0..NU {
            let h = 1e-6 * (1.0 + u[j].abs());
            let mut up = *u;
            let mut um = *u;
            up[j] += h;
            um[j] -= h;
            m.f(z, &up, &mut fp);
            m.f(z, &um, &mut fm);
            for i in 0..n {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let an = b[i * NU + j];
                assert!(
                    (fd - an).abs() <= 1e-6 * (1.0 + an.abs()),
                    "{m:?}: dB[{i}][{j}] analytic {an} vs fd {fd}"
                );
            }
        }
    }

    /// Central finite-difference check of the curvature at (z, u) with multipliers `lam`
    /// (row j of it is ∂(λᵀ ∂f/∂z)/∂z_j), and of the inputs entering linearly (∂f/∂z does not
    /// depend on u, ∂f/∂u on neither).
    pub(crate) fn check_curvature(m: &dyn VehicleModel, z: &[f64], u: &[f64; NU], lam: &[f64]) {
        let n = m.nx();
        let mut c = vec![0.0; n * n];
        m.curvature(z, u, lam, &mut c);
        let (mut ap, mut am, mut bp, mut bm) = (vec![0.0; n * n], vec![0.0; n * n], vec![0.0; n * NU], vec![0.0; n * NU]);
        for j in 0..n {
            let h = 1e-6 * (1.0 + z[j].abs());
            let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
            zp[j] += h;
            zm[j] -= h;
            m.jacobians(&zp, u, &mut ap, &mut bp);
            m.jacobians(&zm, u, &mut am, &mut bm);
            assert_eq!(bp, bm, "{m:?}: ∂f/∂u depends on z[{j}]");
            for l in 0..n {
                let fd: f64 = (0..n).map(|i| lam[i] * (ap[i * n + l] - am[i * n + l]) / (2.0 * h)).sum();
                let an = c[j * n + l];
                assert!(
                    (fd - an).abs() <= 1e-5 * (1.0 + an.abs()),
                    "{m:?}: curvature[{j}][{l}] analytic {an} vs fd {fd}"
                );
            }
        }
        m.jacobians(z, u, &mut ap, &mut bp);
        m.jacobians(z, &[u[0] * 0.5 + 1.0, -u[1] + 0.1], &mut am, &mut bm);
        assert_eq!((ap, bp), (am, bm), "{m:?}: the Jacobians depend on the input");
    }

    #[test]
    fn euler_step_never_reverses() {
        let m = Unicycle::default();
        let z = [0.0, 0.0, 0.0, 0.1];
        let mut out = [0.0; 4];
        assert!(m.euler_step(&z, &[0.0, -8.0], 0.05, &mut out));
        assert_eq!(out[3], 0.0);
        let mut a = [0.0; 16];
        let mut b = [0.0; 8];
        m.euler_jacobians(&z, &[0.0, -8.0], 0.05, &mut a, &mut b);
        assert_eq!(b[3 * NU + 1], 0.0);
    }

    #[test]
    fn a_braking_stopped_car_does_not_creep_backwards() {
        // both models, stopped (and nearly stopped) with full braking held for 2 s: the
        // position never moves against the heading and the speed stays 0
        let models: [AnyModel; 2] = [AnyModel::Unicycle(Unicycle::default()), AnyModel::Bicycle(Bicycle::default())];
        for m in models {
            let brake = m.braking_input();
            for u0 in [0.0, 0.01, 0.3] {
                let mut z = m.state_from_unicycle([5.0, -2.0, 0.7, u0]);
                let (x0, y0) = (z[0], z[1]);
                for _ in 0..40 {
                    m.rk4(&mut z, &brake, 0.05, 10);
                    let along = (z[0] - x0) * 0.7f64.cos() + (z[1] - y0) * 0.7f64.sin();
                    assert!(along >= -1e-15, "{m:?}, u0 = {u0}: moved {along} m backwards");
                    assert!(z[3] >= 0.0);
                }
                assert_eq!(z[3], 0.0, "{m:?}: still moving");
                // stopped: it stays exactly where it stopped
                let before = z.clone();
                m.rk4(&mut z, &brake, 0.05, 10);
                assert_eq!(z[..2], before[..2], "{m:?}, u0 = {u0}: a stopped car moved");
            }
        }
    }

    #[test]
    fn rk4_matches_closed_form_circle() {
        // Constant yaw rate and speed: a circle of radius u/r.
        let m = Unicycle::default();
        let mut z = [0.0, 0.0, 0.0, 10.0];
        m.rk4(&mut z, &[0.5, 0.0], 1.0, 50);
        let r = 10.0 / 0.5;
        assert!((z[0] - r * 0.5f64.sin()).abs() < 1e-8);
        assert!((z[1] - r * (1.0 - 0.5f64.cos())).abs() < 1e-8);
        assert!((z[2] - 0.5).abs() < 1e-12);
    }
}
