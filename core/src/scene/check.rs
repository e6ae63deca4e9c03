//! Ranges of the scene's structs: the ego's body, the charges, the obstacles (see
//! `crate::limits`).

use super::{ChargeParams, EgoBody, Obstacle};
use crate::limits::{self, Check, Checked, Range};

/// A pose and speed `[X, Y, ψ, u]` (the ego's or an obstacle's state) under `field`.
pub fn check_pose_speed(c: &mut Check, field: &str, s: &[f64; 4]) {
    c.num(&format!("{field}[0] (X)"), s[0], limits::POSITION);
    c.num(&format!("{field}[1] (Y)"), s[1], limits::POSITION);
    c.num(&format!("{field}[2] (psi)"), s[2], limits::HEADING);
    c.num(&format!("{field}[3] (u)"), s[3], limits::SPEED);
}

/// An obstacle's inputs `[r, a]` under `field`.
pub fn check_obstacle_inputs(c: &mut Check, field: &str, u: &[f64; 2]) {
    c.num(&format!("{field}[0] (r)"), u[0], limits::YAW_RATE);
    c.num(&format!("{field}[1] (a)"), u[1], limits::ACCEL);
}

impl Checked for EgoBody {
    fn check(&self, c: &mut Check) {
        c.num("length", self.length, limits::SIZE);
        c.num("width", self.width, limits::SIZE);
        for (k, (half, name)) in [(0.5 * self.length, "length"), (0.5 * self.width, "width")].into_iter().enumerate() {
            let v = self.driver_seat[k];
            c.rule(
                &format!("driver_seat[{k}]"),
                Range::new(-half, half, "m").contains(v),
                || limits::num(v),
                || format!("must lie inside the footprint: within ±{name}/2"),
            );
        }
        c.nums("driver_zone_half", &self.driver_zone_half, limits::HALF_SIZE);
    }
}

impl Checked for ChargeParams {
    fn check(&self, c: &mut Check) {
        c.num("lambda_ego", self.lambda_ego, limits::CHARGE_DENSITY);
        c.num("lambda_obstacle", self.lambda_obstacle, limits::CHARGE_DENSITY);
        c.num("lambda_road", self.lambda_road, limits::CHARGE_DENSITY);
        c.num("q_driver", self.q_driver, limits::CHARGE);
        c.num("w_obstacle", self.w_obstacle, limits::WEIGHT);
        c.num("w_road", self.w_road, limits::WEIGHT);
        c.num("d0_road", self.d0_road, Range::new(1e-3, limits::POSITION.hi, "m"));
        c.num("driver_penalty", self.driver_penalty, limits::WEIGHT);
    }
}

impl Checked for Obstacle {
    fn check(&self, c: &mut Check) {
        check_pose_speed(c, "state", &self.state);
        check_obstacle_inputs(c, "inputs", &self.inputs);
        c.num("length", self.length, limits::SIZE);
        c.num("width", self.width, limits::SIZE);
        c.num("weight", self.weight, limits::WEIGHT);
    }
}

limits::validate_method!(EgoBody, ChargeParams, Obstacle);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_fails_where_comparisons_used_to_pass() {
        // Regression (issue 15): `driver_seat = [nan, 0]` and `driver_zone_half = [-1, nan]`
        // were accepted: `nan.abs() > half` is false.
        let seat = EgoBody {
            driver_seat: [f64::NAN, 0.0],
            ..EgoBody::default()
        };
        assert_eq!(seat.validate().unwrap_err().field, "driver_seat[0]");
        let zone = EgoBody {
            driver_zone_half: [-1.0, f64::NAN],
            ..EgoBody::default()
        };
        assert_eq!(zone.validate().unwrap_err().field, "driver_zone_half[0]");
        let zone = EgoBody {
            driver_zone_half: [0.6, f64::NAN],
            ..EgoBody::default()
        };
        assert_eq!(zone.validate().unwrap_err().field, "driver_zone_half[1]");
        assert_eq!(EgoBody::default().validate(), Ok(()));
        assert_eq!(ChargeParams::default().validate(), Ok(()));
    }

    #[test]
    fn huge_finite_values_are_out_of_range() {
        let o = Obstacle {
            state: [9.0, 9.0, 0.0, 1e6],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        };
        let e = o.validate().unwrap_err();
        assert_eq!((e.field.as_str(), e.value.as_str()), ("state[3] (u)", "1e6"));
        let o = Obstacle {
            state: [1e300, 9.0, 0.0, 25.0],
            ..o
        };
        assert_eq!(o.validate().unwrap_err().value, "1e300");
        let big = EgoBody {
            length: 1e300,
            ..EgoBody::default()
        };
        assert_eq!(big.validate().unwrap_err().field, "length");
        let c = ChargeParams {
            driver_penalty: f64::INFINITY,
            ..ChargeParams::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "driver_penalty");
    }
}
