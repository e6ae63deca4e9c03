//! The threat detector that engages the safe controller: time to collision (TTC).
//!
//! Every vehicle (the ego and each surrounding vehicle) is predicted with the unicycle under its
//! current inputs [r, a] held constant (yaw rate and acceleration estimated by the bridge from
//! two consecutive SUMO steps; for an engaged ego the input it applies), speed kept ≥ 0: the
//! same motion model the MPC assumes for obstacles. The TTC is the first time, on a grid of
//! `dt` up to `horizon`, at which the ego's rectangle overlaps another's (0 if they overlap
//! now); `None` if none does within the horizon. The ego is engaged when TTC ≤ threshold.

use ecam_core::geometry::obb::overlaps;
use ecam_core::scene::Obstacle;

/// First predicted overlap of `ego` with any of `others` within `horizon` (s), sampled every
/// `dt`; returns (time, index into `others`).
pub fn time_to_collision(ego: &Obstacle, others: &[Obstacle], horizon: f64, dt: f64) -> Option<(f64, usize)> {
    let reach = |o: &Obstacle| o.state[3] * horizon + 0.5 * o.inputs[1].abs() * horizon * horizon + 0.5 * o.length.hypot(o.width);
    let re = reach(ego);
    let mut cand: Vec<(usize, Obstacle)> = others
        .iter()
        .enumerate()
        .filter(|(_, o)| {
            let d = (o.state[0] - ego.state[0]).hypot(o.state[1] - ego.state[1]);
            d <= re + reach(o)
        })
        .map(|(i, o)| (i, o.clone()))
        .collect();
    if cand.is_empty() {
        return None;
    }
    let mut e = ego.clone();
    let n = (horizon / dt).round().max(0.0) as usize;
    for k in 0..=n {
        if k > 0 {
            e.advance(dt, 1);
            for (_, o) in cand.iter_mut() {
                o.advance(dt, 1);
            }
        }
        let ec = e.corners();
        for (i, o) in &cand {
            if overlaps(&ec, &o.corners()) {
                return Some((k as f64 * dt, *i));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64, psi: f64, u: f64, r: f64) -> Obstacle {
        Obstacle {
            state: [x, y, psi, u],
            inputs: [r, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        }
    }

    #[test]
    fn head_on_and_parallel() {
        // 30 m apart (centres), closing at 20 m/s: contact when the gap 30 - 4.5 = 25.5 m closes
        let ego = car(0.0, 0.0, 0.0, 10.0, 0.0);
        let other = car(30.0, 0.0, std::f64::consts::PI, 10.0, 0.0);
        let (t, i) = time_to_collision(&ego, &[other], 3.0, 0.05).expect("head-on");
        assert_eq!(i, 0);
        assert!((t - 1.3).abs() < 0.051, "t = {t}");
        // the neighbour lane, parallel: no collision
        assert!(time_to_collision(&ego, &[car(2.0, 3.6, 0.0, 10.0, 0.0)], 3.0, 0.05).is_none());
        // the neighbour turning into the ego's lane (Case I's obstacle): detected
        let t = time_to_collision(
            &car(7.0, 5.4, 0.0, 25.0, 0.0),
            &[car(9.0, 9.0, 0.0, 25.0, -std::f64::consts::FRAC_PI_2)],
            2.0,
            0.05,
        );
        assert!(t.is_some_and(|(t, _)| t < 0.5), "{t:?}");
        // beyond the horizon
        assert!(time_to_collision(&ego, &[car(300.0, 0.0, std::f64::consts::PI, 10.0, 0.0)], 3.0, 0.05).is_none());
    }
}
