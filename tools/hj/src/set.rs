//! The value functions of the paper's decomposition as the controller uses them: where the
//! cache keeps them (`ecam hj build`), the problem each was built for, loading the set, and
//! whether a case's physics fit it.

use crate::cache;
use crate::error::HjError;
use crate::grid::Grid;
use crate::interp::ValueFn;
use crate::problems::{Kind, Spec};
use crate::solver::Settings;
use crate::systems::InputBox;
use ecam_core::model::Unicycle;
use ecam_core::scenario::Case;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use crate::cache::DEFAULT_CACHE;
/// The default horizon (s); docs/hj.md explains the choice.
pub const DEFAULT_HORIZON: f64 = 1.0;
/// The problems of the decomposition, in the order of the cache's files.
pub const KINDS: [Kind; 3] = [Kind::Relative6d, Kind::RoadHalfPlane, Kind::RoadCorner];
/// The vehicles' rectangle (length, width) the value functions are built for (m).
const SIZE: [f64; 2] = [4.5, 1.8];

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

/// The input box of the default unicycle (ego and obstacles alike).
pub fn ego_box() -> InputBox {
    InputBox::from_unicycle(&Unicycle::default())
}

/// The spec of one problem with the default physics (the unicycle's input box for both
/// vehicles, 4.5 m × 1.8 m rectangles).
pub fn spec_of(kind: Kind, grid: Grid, settings: Settings, horizon: f64) -> Spec {
    let rel = kind == Kind::Relative6d;
    Spec {
        kind,
        grid,
        ego_inputs: ego_box(),
        obstacle_inputs: rel.then(ego_box),
        ego_size: SIZE,
        obstacle_size: rel.then_some(SIZE),
        settings,
        horizon,
    }
}

/// The cache file of one problem.
pub fn cache_path(dir: &Path, kind: Kind) -> PathBuf {
    dir.join(format!("{}.hjv", kind.file_stem()))
}

impl ValueSet {
    /// Load the cached value functions. The grid, scheme and horizon are the build's choice
    /// (read from the headers); the physics must be the default ones (checked per case by
    /// [`ValueSet::check_case`]).
    pub fn load(dir: &Path) -> Result<Arc<ValueSet>, HjError> {
        let read = |kind: Kind| -> Result<ValueFn, HjError> {
            let p = cache_path(dir, kind);
            let h = cache::read_header(&p)?;
            let expected = spec_of(kind, h.spec.grid.clone(), h.spec.settings.clone(), h.spec.horizon);
            Ok(cache::read(&p, &expected)?.1)
        };
        let [relative, half_plane, corner] = KINDS;
        Ok(Arc::new(ValueSet {
            relative: read(relative)?,
            half_plane: read(half_plane)?,
            corner: read(corner)?,
            ego_inputs: ego_box(),
        }))
    }

    /// Whether the cached physics fit the case (the same input box and rectangles).
    pub fn check_case(&self, case: &Case) -> Result<(), HjError> {
        let src = case.source.display();
        let u = &case.file.unicycle;
        let d = Unicycle::default();
        if u != &d {
            return Err(HjError::Unsupported(format!(
                "{src}: unicycle input limits {u:?} differ from the cached value functions' {d:?}"
            )));
        }
        let b = case.body();
        if [b.length, b.width] != SIZE {
            return Err(HjError::Unsupported(format!(
                "{src}: ego {} × {} m, the cache is for {} × {} m",
                b.length, b.width, SIZE[0], SIZE[1]
            )));
        }
        for (i, o) in case.file.obstacles.iter().enumerate() {
            if [o.length, o.width] != SIZE {
                return Err(HjError::Unsupported(format!(
                    "{src}: obstacle[{i}] {} × {} m, the cache is for {} × {} m",
                    o.length, o.width, SIZE[0], SIZE[1]
                )));
            }
        }
        Ok(())
    }
}
