//! MPC settings with a validating builder; their ranges (`crate::limits`).

use crate::limits::{self, Check, Checked, FieldError, Range};
use crate::scene::ChargeParams;
use serde::{Deserialize, Serialize};

/// Which solver handles the QP subproblem of each SQP iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum QpBackend {
    /// The dense box-QP while the condensed QP is small (at most [`QpBackend::AUTO_DENSE_MAX`]
    /// variables: N ≤ 32 for one ego), the Riccati backend above (default). Measured: at N = 20
    /// the dense solver makes Case II's warm step 20 % faster (0.99 against 1.24 ms), at N = 40
    /// the Riccati one makes the step 2.5× faster, at N = 80 18× (docs/performance.md).
    #[default]
    Auto,
    /// Dense active-set box-QP on the condensed problem (allocation-free).
    Boxqp,
    /// Clarabel interior point on the same condensed QP (for comparison and as a reference).
    Clarabel,
    /// The QP before condensing (states kept, dynamics as stage equations), solved by a
    /// primal–dual interior point whose Newton systems are Riccati recursions: O(N) per
    /// iteration instead of the dense backends' O(N³).
    Riccati,
}

impl QpBackend {
    /// The largest condensed QP (inputs × horizon × egos) that `Auto` gives the dense solver.
    pub const AUTO_DENSE_MAX: usize = 64;

    /// The backend that runs for a QP of `n_vars` condensed variables: `Auto` resolved, the
    /// others as they are.
    pub fn resolve(self, n_vars: usize) -> QpBackend {
        match self {
            QpBackend::Auto if n_vars <= Self::AUTO_DENSE_MAX => QpBackend::Boxqp,
            QpBackend::Auto => QpBackend::Riccati,
            other => other,
        }
    }
}

impl std::str::FromStr for QpBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "boxqp" => Ok(QpBackend::Boxqp),
            "clarabel" => Ok(QpBackend::Clarabel),
            "riccati" => Ok(QpBackend::Riccati),
            "auto" => Ok(QpBackend::Auto),
            o => Err(format!("unknown QP backend {o:?} (expected auto, boxqp, clarabel or riccati)")),
        }
    }
}

/// Settings of the APF+MPC controller (paper section II.E).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcSettings {
    /// Prediction horizon N (stages).
    pub horizon: usize,
    /// Time step T (s) of the prediction z_{k+1} = z_k + f(z_k, u_k)·T; also the control period.
    pub dt: f64,
    /// SQP iteration limit per control step.
    pub max_iter: usize,
    /// Wall-clock limit per control step (s); 0 = none.
    pub time_limit: f64,
    /// Stop when the infinity norm of the projected gradient, scaled by the input ranges,
    /// falls below this.
    pub tol: f64,
    /// Weight ρ of the collision penalty ρ·Σ depth² (m⁻²) added to the energy: the paper's
    /// energy is finite when charges cross, so collision is penalised explicitly.
    pub penalty_weight: f64,
    /// Regularisation weight on the inputs, scaled by their ranges: Σ w·(u/u_range)².
    /// Small: it only makes inputs without effect on the horizon's energy well defined.
    pub input_weight: f64,
    /// The stages after an ego's first predicted contact repeat the contact stage's merit
    /// instead of describing a motion through the obstacle (off by default: measured on the
    /// study, docs/performance.md).
    pub freeze_after_contact: bool,
    /// Try a few extra initial plans (straight, brake, full left, full right, and their
    /// combinations) on the first step and whenever a collision is newly predicted.
    pub multi_start: bool,
    /// Add the dynamics' curvature to the QP's Hessian: at each stage, the multiplier-weighted
    /// second derivatives of the prediction step (`VehicleModel::curvature`), clipped positive
    /// semidefinite. Without it the Hessian is the stage energies' curvature seen through the
    /// linearised dynamics (Gauss–Newton), which misses the bending of the predicted path
    /// under a large change of heading (the bicycle model's).
    pub dynamics_curvature: bool,
    /// QP backend.
    pub qp: QpBackend,
    /// Line densities, point charge and weights (eq. PEEQ).
    pub charges: ChargeParams,
    /// Mitigation mode: where the collision happens when it is unavoidable.
    pub mitigation: MitigationSettings,
}

/// Settings of mitigation mode (see [`crate::mpc`]'s `mitigation` module docs: when a
/// collision is unavoidable, the plan is chosen by its predicted first contact).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MitigationSettings {
    /// Mitigation mode on (our addition to the paper); off: the MPC's plan always.
    pub enabled: bool,
    /// Sub-step of the rollout that locates the first contact (s); the plant's (T / 10) by
    /// default, so that predicted and simulated contacts agree.
    pub contact_step: f64,
    /// Mitigation starts only when even the latest first contact of the escape set is at most
    /// this far ahead (s).
    pub trigger: f64,
    /// A contact closer than this to the driver zone falls short of protecting the driver (m).
    pub zone_margin: f64,
    /// Check every plan by the sub-stepped rollout, and when it collides while a plan of the
    /// escape set does not, apply that escape plan instead (the coarse stages of the MPC can
    /// miss a contact between them).
    pub escape: bool,
    /// When no escape plan is free and the contact is not imminent, an escape plan that
    /// postpones the first contact by at least this much (s) is applied instead.
    pub postpone: f64,
    /// In mitigation mode, take the slowest of the contacts that protect the driver (those
    /// the zone margin keeps), the MPC's plan among them. Off (the default): the MPC's plan is
    /// kept as soon as its contact keeps the margin (paper Case I's behaviour), so with the
    /// driver protected the impact speed counts only between plans that fall short of it.
    pub slowest_contact: bool,
}

impl Default for MitigationSettings {
    fn default() -> Self {
        MitigationSettings {
            enabled: true,
            contact_step: 0.005,
            trigger: 0.4,
            zone_margin: 0.3,
            escape: true,
            postpone: 0.3,
            slowest_contact: false,
        }
    }
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon: 20,
            dt: 0.05,
            max_iter: 8,
            time_limit: 0.0,
            tol: 1e-4,
            penalty_weight: 1e3,
            input_weight: 1e-4,
            freeze_after_contact: false,
            multi_start: true,
            dynamics_curvature: true,
            qp: QpBackend::Auto,
            charges: ChargeParams::default(),
            mitigation: MitigationSettings::default(),
        }
    }
}

/// A settings field that failed validation (the field of [`MpcSettings`], `charges.…` for
/// the charges).
pub type SettingsError = FieldError;

impl MpcSettings {
    pub fn builder() -> MpcSettingsBuilder {
        MpcSettingsBuilder { s: MpcSettings::default() }
    }
}

impl Checked for MpcSettings {
    fn check(&self, c: &mut Check) {
        c.count("horizon", self.horizon, Range::new(1.0, 400.0, ""));
        c.num("dt", self.dt, Range::new(1e-3, 1.0, "s"));
        c.count("max_iter", self.max_iter, Range::new(1.0, 1000.0, ""));
        c.num("time_limit", self.time_limit, Range::new(0.0, 60.0, "s"));
        c.num("tol", self.tol, Range::new(1e-12, 1.0, ""));
        c.num("penalty_weight", self.penalty_weight, limits::PENALTY);
        c.num("input_weight", self.input_weight, limits::WEIGHT);
        c.within("charges", &self.charges);
        c.within("mitigation", &self.mitigation);
        let step = self.mitigation.contact_step;
        c.rule(
            "mitigation.contact_step",
            step <= self.dt,
            || limits::num(step),
            || "must be at most dt".into(),
        );
    }
}

impl Checked for MitigationSettings {
    fn check(&self, c: &mut Check) {
        c.num("contact_step", self.contact_step, Range::new(1e-4, 1.0, "s"));
        c.num("trigger", self.trigger, Range::new(0.0, 10.0, "s"));
        c.num("postpone", self.postpone, Range::new(0.01, 10.0, "s"));
        c.num("zone_margin", self.zone_margin, Range::new(0.0, 5.0, "m"));
    }
}

limits::validate_method!(MpcSettings, MitigationSettings);

/// Builder for [`MpcSettings`]; `build` validates.
#[derive(Debug, Clone)]
pub struct MpcSettingsBuilder {
    s: MpcSettings,
}

macro_rules! setter {
    ($name:ident, $t:ty) => {
        pub fn $name(mut self, v: $t) -> Self {
            self.s.$name = v;
            self
        }
    };
}

impl MpcSettingsBuilder {
    setter!(horizon, usize);
    setter!(dt, f64);
    setter!(max_iter, usize);
    setter!(time_limit, f64);
    setter!(tol, f64);
    setter!(penalty_weight, f64);
    setter!(input_weight, f64);
    setter!(mitigation, MitigationSettings);
    setter!(multi_start, bool);
    setter!(dynamics_curvature, bool);
    setter!(freeze_after_contact, bool);
    setter!(qp, QpBackend);
    setter!(charges, ChargeParams);
    /// Line density λ of the ego, the obstacles and the road at once.
    pub fn lambda(mut self, v: f64) -> Self {
        self.s.charges.lambda_ego = v;
        self.s.charges.lambda_obstacle = v;
        self.s.charges.lambda_road = v;
        self
    }
    /// Driver's point charge Q (C); 0 turns protection off.
    pub fn q_driver(mut self, v: f64) -> Self {
        self.s.charges.q_driver = v;
        self
    }
    pub fn build(self) -> Result<MpcSettings, SettingsError> {
        self.s.validate()?;
        Ok(self.s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_qp_is_dense_for_small_condensed_qps_and_riccati_above() {
        assert_eq!(QpBackend::default(), QpBackend::Auto);
        assert_eq!(QpBackend::Auto.resolve(2 * 20), QpBackend::Boxqp);
        assert_eq!(QpBackend::Auto.resolve(2 * 32), QpBackend::Boxqp);
        assert_eq!(QpBackend::Auto.resolve(2 * 33), QpBackend::Riccati);
        // the cooperative controller at N = 20 with two egos
        assert_eq!(QpBackend::Auto.resolve(2 * 2 * 20), QpBackend::Riccati);
        for q in [QpBackend::Boxqp, QpBackend::Clarabel, QpBackend::Riccati] {
            assert_eq!(q.resolve(1000), q);
            assert_eq!(q.resolve(1), q);
        }
        assert_eq!("auto".parse::<QpBackend>(), Ok(QpBackend::Auto));
        assert!("dense".parse::<QpBackend>().unwrap_err().contains("riccati"));
    }

    #[test]
    fn builder_validates_and_names_the_field() {
        assert!(MpcSettings::builder().horizon(20).dt(0.05).build().is_ok());
        let e = MpcSettings::builder().dt(-1.0).build().unwrap_err();
        assert_eq!(e.field, "dt");
        assert!(e.to_string().contains("-1"));
        let e = MpcSettings::builder().horizon(0).build().unwrap_err();
        assert_eq!(e.field, "horizon");
        let e = MpcSettings::builder().q_driver(f64::NAN).build().unwrap_err();
        assert_eq!(e.field, "charges.q_driver");
    }
}
