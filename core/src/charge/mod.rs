//! Line-charge potential energies (paper §II.C–II.D): closed forms with exact gradients.
//!
//! Kernel `1/R` with the Coulomb constant and all densities set to 1: callers multiply by
//! `k·λ₁·λ₂` (line–line) or `k·λ·Q` (point–line). Lengths in m; potentials are dimensionless
//! (m/m), energies of a line pair are in m.
//!
//! The "ego" side of every pair is generic over [`Real`](crate::ad::Real) (it moves with the
//! optimised pose: evaluate with [`Dual3`](crate::ad::Dual3) to get the exact gradient with
//! respect to X, Y, ψ); the other side (obstacle, road) is plain `f64`.
//!
//! | function | paper |
//! |---|---|
//! | [`point_segment`] | FLEQ (and QFEQ = Q·FLEQ) |
//! | [`point_line`] | IFLEQ (and QIEQ = Q·IFLEQ) |
//! | [`point_ray`] | semi-infinite line of §II.C (regularised, see its doc) |
//! | [`segment_segment`] | FFEQ (closed form; the paper integrates numerically) |
//! | [`segment_line`] | FIEQ (stable form of the paper's explicit result) |
//! | [`segment_ray`] | FIEQ for a semi-infinite line |
//! | [`polygon_polygon`] | Σ FFEQ over the 4×4 sides of two rectangles |
//! | [`polygon_segments`] | Σ FFEQ over a rectangle's 4 sides, per segment of a road polyline |
//!
//! Singular contact (a point on a line charge, collinear overlapping segments, a segment lying
//! on a line or ray) counts the charges [`CONTACT_GAP`] (1e-9 m) apart: a large finite energy,
//! never `+∞` or NaN. Crossing segments, a segment crossing a road
//! line, and touching ends of non-parallel segments have *finite* energy (integrable
//! singularity) and return it. See `docs/maths.md` for derivations and accuracy figures.

mod point;
mod polygon;
mod polyline;
pub mod quad;
mod segment;
mod util;

pub use point::{point_line, point_ray, point_segment};
pub use polygon::polygon_polygon;
pub use polyline::polygon_segments;
pub use segment::{segment_line, segment_ray, segment_segment, EPS_FORM_TAN, INTERP_TAU};
pub use util::CONTACT_GAP;

#[cfg(test)]
mod tests;
