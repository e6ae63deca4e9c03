//! Ranges of the vehicle-model parameters (see `crate::limits`): masses, lengths, tyre
//! stiffnesses and input limits of a road vehicle.

use super::{AnyModel, Bicycle, BicycleParams, Unicycle};
use crate::limits::{self, Check, Checked, Range};

impl Checked for Unicycle {
    fn check(&self, c: &mut Check) {
        c.num("r_max", self.r_max, Range::new(0.01, limits::YAW_RATE.hi, "rad/s"));
        c.num("a_min", self.a_min, limits::BRAKING);
        c.num("a_max", self.a_max, limits::DRIVING);
    }
}

impl Checked for BicycleParams {
    fn check(&self, c: &mut Check) {
        c.num("m", self.m, Range::new(100.0, 60_000.0, "kg"));
        c.num("iz", self.iz, Range::new(10.0, 1e6, "kg·m²"));
        c.num("lf", self.lf, limits::HALF_SIZE);
        c.num("lr", self.lr, limits::HALF_SIZE);
        c.num("cf", self.cf, Range::new(1e3, 1e7, "N/rad"));
        c.num("cr", self.cr, Range::new(1e3, 1e7, "N/rad"));
        c.num("u_floor", self.u_floor, Range::new(0.1, 30.0, "m/s"));
        // the force limits as accelerations of the mass (m is checked first)
        if c.failed() {
            return;
        }
        c.num("fx_min / m", self.fx_min / self.m, limits::BRAKING);
        c.num("fx_max / m", self.fx_max / self.m, limits::DRIVING);
        c.num("delta_max", self.delta_max, Range::new(0.01, 1.2, "rad"));
    }
}

impl Checked for Bicycle {
    fn check(&self, c: &mut Check) {
        self.params.check(c);
    }
}

impl Checked for AnyModel {
    fn check(&self, c: &mut Check) {
        match self {
            AnyModel::Unicycle(m) => m.check(c),
            AnyModel::Bicycle(m) => m.check(c),
        }
    }
}

limits::validate_method!(Unicycle, BicycleParams, Bicycle, AnyModel);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_limits_stay_within_what_a_road_vehicle_can_do() {
        assert_eq!(Unicycle::default().validate(), Ok(()));
        assert_eq!(AnyModel::default_of(super::super::ModelKind::Bicycle).validate(), Ok(()));
        // Regression (issue 15): a_max = 1e300 was accepted and jumped the ego past the obstacle.
        let u = Unicycle {
            a_max: 1e300,
            ..Unicycle::default()
        };
        assert_eq!(u.validate().unwrap_err().field, "a_max");
        for r_max in [f64::NAN, 0.0, 1e-320] {
            // (found by the scenario fuzz test: 1e-320 made the scaled inputs infinite)
            let u = Unicycle {
                r_max,
                ..Unicycle::default()
            };
            assert_eq!(u.validate().unwrap_err().field, "r_max");
        }
        let b = BicycleParams {
            fx_max: 1e7,
            ..BicycleParams::default()
        };
        let e = b.validate().unwrap_err();
        assert_eq!(e.field, "fx_max / m");
        assert!(e.why.contains("[0.1, 15] m/s²"), "{e}");
    }
}
