//! Rectangle–rectangle energy with shared corner data.

use super::polyline::{Segment, Sides, Vertex};
use crate::ad::Real;
use crate::geometry::V2;

/// Mutual energy of two unit-density rectangle outlines: the sum of eq. **FFEQ** over the
/// 4×4 side pairs (multiply by `k·λ₁·λ₂`). Units: m. Corners in order, either winding; a
/// degenerate (zero-length) side contributes 0.
///
/// Equal (to rounding) to the 16 [`segment_segment`](super::segment_segment) calls, but the 16
/// corner-to-corner distances, the 4 + 4 side directions and the 32 corner-to-side potentials
/// are computed once and shared between the pairs (each potential is used by two pairs): 20
/// square roots and 32 logarithms instead of 96 and 64.
pub fn polygon_polygon<T: Real>(ego: &[V2<T>; 4], other: &[V2; 4]) -> T {
    let sides = Sides::of(ego);
    // array literals of inlined constructors, built in place: moving these arrays (2.5 and
    // 1.8 kB for `Dual3`) or zeroing them first costs more than some of their arithmetic
    let vx = |j: usize| Vertex::of(&sides, other[j]);
    let vertices = [vx(0), vx(1), vx(2), vx(3)];
    let sg = |j: usize| Segment::of(&vertices[j], &vertices[(j + 1) % 4], other[j], other[(j + 1) % 4]);
    let segments = [sg(0), sg(1), sg(2), sg(3)];
    let mut acc = T::zero();
    for i in 0..4 {
        if !sides.ok[i] {
            continue;
        }
        for (j, seg) in segments.iter().enumerate() {
            if let Some(seg) = seg {
                acc += sides.pair_energy(i, &vertices[j], &vertices[(j + 1) % 4], seg);
            }
        }
    }
    acc
}
