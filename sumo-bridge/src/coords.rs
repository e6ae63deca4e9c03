//! The only place where SUMO's and ecam's conventions meet.
//!
//! SUMO: `vehicle.getPosition` / `moveToXY` use the centre of the **front bumper**; the angle is
//! in **degrees clockwise from north** (0 = north, 90 = east).
//! ecam: the **centre** of the vehicle; the heading ψ in **radians counter-clockwise from east**.
//! Both use the same metric x (east), y (north) frame (the networks are built with
//! `--offset.disable-normalization`, netOffset 0,0).
//!
//! centre = front − L/2·(cos ψ, sin ψ), ψ = (90° − angle)·π/180;  sin θ = cos ψ, cos θ = sin ψ.

use std::f64::consts::PI;

/// A pose in SUMO's convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SumoPose {
    /// front-bumper centre (m)
    pub x: f64,
    pub y: f64,
    /// degrees clockwise from north
    pub angle_deg: f64,
}

/// A pose in ecam's convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EcamPose {
    /// vehicle centre (m)
    pub x: f64,
    pub y: f64,
    /// radians counter-clockwise from east
    pub psi: f64,
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// The value of `a` (mod 2π) closest to `reference`: keeps a heading continuous over time.
pub fn unwrap_near(a: f64, reference: f64) -> f64 {
    reference + wrap_pi(a - reference)
}

/// SUMO's `INVALID_DOUBLE_VALUE` (−2³⁰) and anything below: a vehicle that is not placed.
pub fn is_invalid(v: f64) -> bool {
    !v.is_finite() || v <= -1.0e9
}

/// SUMO (front bumper, degrees CW from north) → ecam (centre, radians CCW from east, in (−π, π]).
pub fn to_ecam(p: &SumoPose, length: f64) -> EcamPose {
    let psi = wrap_pi((90.0 - p.angle_deg).to_radians());
    EcamPose {
        x: p.x - 0.5 * length * psi.cos(),
        y: p.y - 0.5 * length * psi.sin(),
        psi,
    }
}

/// ecam → SUMO; the angle in [0, 360).
pub fn to_sumo(p: &EcamPose, length: f64) -> SumoPose {
    SumoPose {
        x: p.x + 0.5 * length * p.psi.cos(),
        y: p.y + 0.5 * length * p.psi.sin(),
        angle_deg: (90.0 - p.psi.to_degrees()).rem_euclid(360.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_poses() {
        // eastbound car, centre (10, 5), 4.5 m: front bumper at (12.25, 5), SUMO angle 90
        let s = to_sumo(&EcamPose { x: 10.0, y: 5.0, psi: 0.0 }, 4.5);
        assert!((s.x - 12.25).abs() < 1e-12 && (s.y - 5.0).abs() < 1e-12 && (s.angle_deg - 90.0).abs() < 1e-12);
        // northbound: ψ = π/2, angle 0, front 2.25 m north of the centre
        let s = to_sumo(
            &EcamPose {
                x: 0.0,
                y: 0.0,
                psi: PI / 2.0,
            },
            4.5,
        );
        assert!(s.x.abs() < 1e-12 && (s.y - 2.25).abs() < 1e-12 && s.angle_deg.abs() < 1e-9);
        // westbound: SUMO 270 -> ψ = ±π, centre east of the front
        let e = to_ecam(
            &SumoPose {
                x: 0.0,
                y: 0.0,
                angle_deg: 270.0,
            },
            4.0,
        );
        assert!((e.psi.abs() - PI).abs() < 1e-12 && (e.x - 2.0).abs() < 1e-12 && e.y.abs() < 1e-12);
        // south-west (SUMO 225): ψ = −3π/4
        let e = to_ecam(
            &SumoPose {
                x: 0.0,
                y: 0.0,
                angle_deg: 225.0,
            },
            2.0,
        );
        assert!((e.psi + 0.75 * PI).abs() < 1e-12);
    }

    #[test]
    fn round_trip() {
        // a deterministic sweep of poses, headings over several turns, lengths 3..16 m
        let mut rng = ecam_core::rng::Rng::new(1);
        let mut next = || rng.uniform();
        for _ in 0..10_000 {
            let p = EcamPose {
                x: -500.0 + 1000.0 * next(),
                y: -500.0 + 1000.0 * next(),
                psi: -10.0 + 20.0 * next(),
            };
            let l = 3.0 + 13.0 * next();
            let s = to_sumo(&p, l);
            assert!((0.0..360.0).contains(&s.angle_deg));
            let q = to_ecam(&s, l);
            assert!((q.x - p.x).abs() < 1e-9 && (q.y - p.y).abs() < 1e-9, "{p:?} -> {s:?} -> {q:?}");
            assert!(wrap_pi(q.psi - p.psi).abs() < 1e-12);
            assert!((unwrap_near(q.psi, p.psi) - p.psi).abs() < 1e-12);
            let a = SumoPose {
                x: s.x,
                y: s.y,
                angle_deg: 360.0 * next(),
            };
            let b = to_sumo(&to_ecam(&a, l), l);
            assert!((a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9);
            let da = (a.angle_deg - b.angle_deg).rem_euclid(360.0);
            assert!(da.min(360.0 - da) < 1e-9);
        }
    }
}
