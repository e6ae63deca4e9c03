//! Quality measures of a two-objective front: generational distance to a known Pareto front
//! and the exact two-dimensional hypervolume.

/// A known two-objective Pareto front as a parametric curve t ↦ (f1, f2), t ∈ [t0, t1].
#[derive(Clone, Copy)]
pub struct Curve<'a> {
    pub f: &'a dyn Fn(f64) -> [f64; 2],
    pub t0: f64,
    pub t1: f64,
}

impl std::fmt::Debug for Curve<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Curve [{}, {}]", self.t0, self.t1)
    }
}

/// Euclidean distance from `p` to the curve: the closest of 4001 parameter samples, refined
/// by golden-section search between its neighbours (exact to ~1e-12 for a curve that is
/// smooth at that resolution).
pub fn distance_to_curve(p: [f64; 2], c: &Curve) -> f64 {
    let d2 = |t: f64| {
        let q = (c.f)(t);
        (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)
    };
    let n = 4000;
    let h = (c.t1 - c.t0) / n as f64;
    let (mut best, mut bt) = (f64::INFINITY, 0usize);
    for i in 0..=n {
        let v = d2(c.t0 + h * i as f64);
        if v < best {
            best = v;
            bt = i;
        }
    }
    let (mut a, mut b) = (c.t0 + h * bt.saturating_sub(1) as f64, c.t0 + h * (bt + 1).min(n) as f64);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut v1, mut v2) = (d2(x1), d2(x2));
    for _ in 0..80 {
        if v1 < v2 {
            b = x2;
            x2 = x1;
            v2 = v1;
            x1 = b - g * (b - a);
            v1 = d2(x1);
        } else {
            a = x1;
            x1 = x2;
            v1 = v2;
            x2 = a + g * (b - a);
            v2 = d2(x2);
        }
    }
    best.min(v1).min(v2).sqrt()
}

/// Generational distance in Deb (2002)'s convergence form γ: the mean over the points of their
/// distance to the true front (here the continuous curve, not a 500-point sample of it, which
/// can only make γ smaller than Deb's for the same points).
pub fn generational_distance(points: &[[f64; 2]], c: &Curve) -> f64 {
    if points.is_empty() {
        return f64::INFINITY;
    }
    points.iter().map(|p| distance_to_curve(*p, c)).sum::<f64>() / points.len() as f64
}

/// Exact hypervolume (area) dominated by `points` and bounded by the reference point `r`
/// (minimisation); points not strictly better than `r` in both objectives add nothing.
pub fn hypervolume_2d(points: &[[f64; 2]], r: [f64; 2]) -> f64 {
    let mut p: Vec<[f64; 2]> = points.iter().copied().filter(|q| q[0] < r[0] && q[1] < r[1]).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut hv = 0.0;
    let mut y = r[1];
    for q in p {
        if q[1] < y {
            hv += (r[0] - q[0]) * (y - q[1]);
            y = q[1];
        }
    }
    hv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hypervolume_of_simple_sets() {
        assert_eq!(hypervolume_2d(&[[0.0, 0.0]], [1.0, 1.0]), 1.0);
        // two points: union of [0.2,1]×[0.6,1] and [0.5,1]×[0.1,1] = 0.32 + 0.45 - 0.2 = 0.57
        let hv = hypervolume_2d(&[[0.2, 0.6], [0.5, 0.1]], [1.0, 1.0]);
        assert!((hv - 0.57).abs() < 1e-12, "{hv}");
        // a dominated point and one outside the box add nothing
        let hv2 = hypervolume_2d(&[[0.2, 0.6], [0.5, 0.1], [0.6, 0.7], [1.5, 0.0]], [1.0, 1.0]);
        assert!((hv2 - 0.57).abs() < 1e-12);
    }

    #[test]
    fn distance_to_a_circle_and_a_line() {
        let circle = |t: f64| [t.cos(), t.sin()];
        let c = Curve {
            f: &circle,
            t0: 0.0,
            t1: std::f64::consts::FRAC_PI_2,
        };
        assert!((distance_to_curve([0.0, 0.0], &c) - 1.0).abs() < 1e-12);
        assert!((distance_to_curve([2.0, 2.0], &c) - (8f64.sqrt() - 1.0)).abs() < 1e-9);
        let line = |t: f64| [t, 1.0 - t];
        let l = Curve {
            f: &line,
            t0: 0.0,
            t1: 1.0,
        };
        // (1,1) to x + y = 1: 1/√2
        assert!((distance_to_curve([1.0, 1.0], &l) - 0.5f64.sqrt()).abs() < 1e-9);
        // beyond the end: distance to the end point (1, 0)
        assert!((distance_to_curve([2.0, -1.0], &l) - 2f64.sqrt()).abs() < 1e-9);
    }
}
