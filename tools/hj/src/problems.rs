//! The HJ problems we solve, each fully described by a [`Spec`] (the cache key), and their build.

use crate::error::HjError;
use crate::grid::Grid;
use crate::interp::ValueFn;
use crate::sdf::{relative_g, road_g, RoadKind};
use crate::solver::{Settings, Solver};
use crate::systems::{Air3d, InputBox, Relative6d, Road4d};
use serde::{Deserialize, Serialize};

/// Which problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Subsystem one: the 6D relative ego–obstacle game.
    Relative6d,
    /// Subsystem two in a half-plane boundary's frame.
    RoadHalfPlane,
    /// Subsystem two in a 90° corner's frame.
    RoadCorner,
    /// The Air3D benchmark (capture radius 5, hj_reachability's `Air3d` defaults).
    Air3d,
}

impl Kind {
    pub fn file_stem(self) -> &'static str {
        match self {
            Kind::Relative6d => "relative6d",
            Kind::RoadHalfPlane => "road4d-half_plane",
            Kind::RoadCorner => "road4d-corner",
            Kind::Air3d => "air3d",
        }
    }
    pub fn road(self) -> Option<RoadKind> {
        match self {
            Kind::RoadHalfPlane => Some(RoadKind::HalfPlane),
            Kind::RoadCorner => Some(RoadKind::Corner),
            _ => None,
        }
    }
}

/// Everything the value function depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub kind: Kind,
    pub grid: Grid,
    /// The ego's input box (maximising).
    pub ego_inputs: InputBox,
    /// The obstacle's input box (minimising; subsystem one only).
    pub obstacle_inputs: Option<InputBox>,
    /// Ego rectangle [length, width] (m).
    pub ego_size: [f64; 2],
    /// Obstacle rectangle [length, width] (m; subsystem one only).
    pub obstacle_size: Option<[f64; 2]>,
    pub settings: Settings,
    /// Time horizon T (s): the value is v(x, −T) of the tube.
    pub horizon: f64,
}

/// Cache format version (bump when the layout or the numerics change).
pub const FORMAT_VERSION: u32 = 1;

impl Spec {
    /// FNV-1a 64 of the canonical JSON of the spec and the format version, as 16 hex digits.
    pub fn hash(&self) -> String {
        let s = format!("{FORMAT_VERSION}:{}", serde_json::to_string(self).unwrap_or_default());
        let mut h: u64 = 0xcbf29ce484222325;
        for b in s.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
        format!("{h:016x}")
    }

    /// The initial values g on the grid.
    pub fn initial(&self) -> Vec<f32> {
        let mut g = vec![0.0f32; self.grid.len()];
        let ego = (self.ego_size[0], self.ego_size[1]);
        match self.kind {
            Kind::Relative6d => {
                let o = self.obstacle_size.unwrap_or(self.ego_size);
                let ob = (o[0], o[1]);
                self.grid.sample(&mut g, &|x| relative_g(x, ego, ob));
            }
            Kind::RoadHalfPlane | Kind::RoadCorner => {
                let k = self.kind.road().unwrap_or(RoadKind::HalfPlane);
                self.grid.sample(&mut g, &|x| road_g(k, x, ego));
            }
            Kind::Air3d => self.grid.sample(&mut g, &|x| (x[0] * x[0] + x[1] * x[1]).sqrt() - 5.0),
        }
        g
    }
}

/// What a build measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildInfo {
    pub steps: usize,
    pub dt: f64,
    pub seconds: f64,
}

/// Solve the problem to its horizon; `progress(done, total)` after each time step.
pub fn build(spec: &Spec, progress: &mut dyn FnMut(usize, usize)) -> Result<(ValueFn, BuildInfo), HjError> {
    let t0 = std::time::Instant::now();
    let g = spec.initial();
    let grid = spec.grid.clone();
    Grid::new(grid.lo.clone(), grid.hi.clone(), grid.n.clone(), grid.periodic.clone())?;
    let (v, steps, dt) = match spec.kind {
        Kind::Relative6d => {
            let d = Relative6d::new(&grid, spec.ego_inputs, spec.obstacle_inputs.unwrap_or(spec.ego_inputs));
            run(grid.clone(), &d, spec, g, progress)?
        }
        Kind::RoadHalfPlane | Kind::RoadCorner => {
            let d = Road4d::new(&grid, spec.ego_inputs);
            run(grid.clone(), &d, spec, g, progress)?
        }
        Kind::Air3d => {
            let d = Air3d::new(&grid);
            run(grid.clone(), &d, spec, g, progress)?
        }
    };
    Ok((
        ValueFn::new(grid, v)?,
        BuildInfo {
            steps,
            dt,
            seconds: t0.elapsed().as_secs_f64(),
        },
    ))
}

fn run<D: crate::solver::Dynamics>(
    grid: Grid,
    d: &D,
    spec: &Spec,
    g: Vec<f32>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Vec<f32>, usize, f64), HjError> {
    let mut s = Solver::new(grid, d, spec.settings.clone(), g)?;
    s.solve_to(spec.horizon, progress);
    let (steps, dt) = (s.steps(), s.dt());
    Ok((s.into_values(), steps, dt))
}

/// The default settings of our builds: WENO5, TVD-RK3, local LF, CFL 0.75, tube.
pub fn default_settings() -> Settings {
    Settings::default()
}
