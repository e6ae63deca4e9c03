//! The HJ controller (paper section II.F): V = min over the subsystems — subsystem one per
//! obstacle (6D relative game), subsystem two per road boundary (4D, in the boundary's frame) —
//! and the optimal control of the minimising subsystem, bang-bang from the sign of pᵀ∂f/∂a with
//! p the interpolated gradient: r = r_max·sign(∂V/∂ψ_ego), a = a_max or a_min by the sign of
//! ∂V/∂u_ego. It is applied at every control period (not only near the boundary of the
//! unsafe set), as the paper describes; hence the switching between subsystems and the
//! chattering inputs.

use crate::interp::ValueFn;
use crate::sdf::{frames_at, wrap, RoadKind};
use crate::systems::InputBox;
use ecam_core::geometry::v2;
use ecam_core::model::AnyModel;
use ecam_core::scene::{Obstacle, Road};
use ecam_core::sim::{Decision, Policy, PolicyError};
use std::sync::Arc;

/// The value functions the controller composes.
#[derive(Debug)]
pub struct ValueSet {
    /// Subsystem one, z = [x_rel, y_rel, ψ_e, ψ_o, u_e, u_o].
    pub relative: ValueFn,
    /// Subsystem two in a half-plane frame, z = [x, y, ψ, u].
    pub half_plane: ValueFn,
    /// Subsystem two in a 90° corner frame.
    pub corner: ValueFn,
    /// The ego's input box the values were computed with.
    pub ego_inputs: InputBox,
}

/// Which subsystem attained the minimum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Active {
    Obstacle(usize),
    Road(usize),
}

#[derive(Debug)]
pub struct HjController {
    road: Road,
    set: Arc<ValueSet>,
    /// The subsystem and value of the last step.
    pub last: Option<(Active, f64)>,
}

impl HjController {
    /// A controller for a unicycle ego; errors when the model is not the unicycle or the road has
    /// unsupported boundaries.
    pub fn new(model: &AnyModel, road: Road, set: Arc<ValueSet>) -> Result<Self, String> {
        if !matches!(model, AnyModel::Unicycle(_)) {
            return Err("the HJ controller supports the unicycle model only (the paper's comparison)".into());
        }
        frames_at(&road, v2(0.0, 0.0))?;
        Ok(HjController { road, set, last: None })
    }

    /// V and its minimising subsystem with the gradient, at ego state z.
    pub fn evaluate(&self, z: &[f64], obstacles: &[Obstacle]) -> (f64, Active, [f64; 6]) {
        let mut best = (f64::INFINITY, Active::Road(0), [0.0; 6]);
        for (i, o) in obstacles.iter().enumerate() {
            let x = [o.state[0] - z[0], o.state[1] - z[1], wrap(z[2]), wrap(o.state[2]), z[3], o.state[3]];
            let v = self.set.relative.value(&x);
            if v < best.0 {
                let mut p = [0.0; 6];
                self.set.relative.gradient(&x, &mut p);
                best = (v, Active::Obstacle(i), [p[2], p[4], 0.0, 0.0, 0.0, v]);
            }
        }
        if let Ok(frames) = frames_at(&self.road, v2(z[0], z[1])) {
            for (k, f) in frames.iter().enumerate() {
                let l = f.to_local(z[0], z[1], z[2]);
                let x = [l[0], l[1], l[2], z[3]];
                let vf = match f.kind {
                    RoadKind::HalfPlane => &self.set.half_plane,
                    RoadKind::Corner => &self.set.corner,
                };
                let v = vf.value(&x);
                if v < best.0 {
                    let mut p = [0.0; 4];
                    vf.gradient(&x, &mut p);
                    best = (v, Active::Road(k), [p[2], p[3], 0.0, 0.0, 0.0, v]);
                }
            }
        }
        best
    }
}

impl Policy for HjController {
    fn decide(&mut self, egos: &[Vec<f64>], obstacles: &[Obstacle]) -> Result<Decision, PolicyError> {
        let [z] = egos else {
            return Err(format!("the HJ controller drives one ego, got {}", egos.len()).into());
        };
        let t0 = std::time::Instant::now();
        let (v, active, p) = self.evaluate(z, obstacles);
        // pᵀ∂f/∂r = ∂V/∂ψ_ego, pᵀ∂f/∂a = ∂V/∂u_ego: maximise
        let u = self.set.ego_inputs.bang_bang(p[0], p[1]);
        self.last = Some((active, v));
        Ok(Decision {
            u: vec![u],
            solve_time: t0.elapsed().as_secs_f64(),
            solver: None,
            modes: vec![],
            contacts: vec![],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems::{build, Kind, Spec};
    use crate::systems::{Relative6d, Road4d};
    use ecam_core::model::Unicycle;

    fn spec(kind: Kind, grid: crate::Grid) -> Spec {
        let b = InputBox::from_unicycle(&Unicycle::default());
        let rel = kind == Kind::Relative6d;
        Spec {
            kind,
            grid,
            ego_inputs: b,
            obstacle_inputs: rel.then_some(b),
            ego_size: [4.5, 1.8],
            obstacle_size: rel.then_some([4.5, 1.8]),
            settings: crate::Settings::with_accuracy("medium").expect("preset"),
            horizon: 0.5,
        }
    }

    #[test]
    fn tube_values_bound_g_and_the_controller_steers_away_from_the_edge() {
        let g4 = Road4d::grid_with(&[11, 11, 11, 11]);
        let (hp, _) = build(&spec(Kind::RoadHalfPlane, g4.clone()), &mut |_, _| {}).expect("build");
        let (co, _) = build(&spec(Kind::RoadCorner, g4), &mut |_, _| {}).expect("build");
        let sp = spec(Kind::Relative6d, Relative6d::grid_with(&[7, 7, 6, 6, 6, 6]));
        let (rel, _) = build(&sp, &mut |_, _| {}).expect("build");
        // the tube never exceeds g (min with 0 in the PDE)
        let g = sp.initial();
        assert!(rel.data.iter().zip(&g).all(|(v, g)| *v <= g + 1e-5));
        let set = Arc::new(ValueSet {
            relative: rel,
            half_plane: hp,
            corner: co,
            ego_inputs: InputBox::from_unicycle(&Unicycle::default()),
        });
        let road = Road::from_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../networks/highway-3lane/road.toml"
        )))
        .expect("road");
        let mut c = HjController::new(&AnyModel::Unicycle(Unicycle::default()), road, set).expect("ctrl");
        // 2 m from the right edge (y = 0), heading into it: the road subsystem is the minimum,
        // the input turns left (r = +r_max)
        let z = [20.0, 2.0, -0.4, 20.0];
        let out = c.decide(&[z.to_vec()], &[]).expect("step");
        assert!(matches!(c.last, Some((Active::Road(0), _))), "{:?}", c.last);
        assert!(out.u[0][0] > 0.0, "{:?}", out.u);
        // mirrored at the left edge (y = 10.8): turns right
        let z = [20.0, 8.8, 0.4, 20.0];
        let out = c.decide(&[z.to_vec()], &[]).expect("step");
        assert!(out.u[0][0] < 0.0, "{:?}", out.u);
    }
}
