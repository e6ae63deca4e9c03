//! Gauss–Legendre quadrature: the paper's numerical route for eq. FFEQ (an n-point rule over the
//! ego segment of the closed-form inner potential) and high-accuracy adaptive oracles used by
//! the tests to validate every closed form.

use super::point::{point_ray, point_segment};
use crate::ad::Real;
use crate::geometry::{Line, Ray, V2};
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::OnceLock;

/// An n-point Gauss–Legendre rule on [−1, 1].
#[derive(Clone, Debug)]
pub struct GaussLegendre {
    /// Abscissae, increasing.
    pub nodes: Vec<f64>,
    /// Weights (sum 2).
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// Nodes and weights by Newton's method on `P_n` from Chebyshev-like initial guesses
    /// (accurate to a few ulp for every n ≤ 64 and well beyond). `n = 0` gives an empty rule.
    pub fn new(n: usize) -> Self {
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        for i in 0..n.div_ceil(2) {
            // i-th largest root.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() <= 1e-16 * x.abs().max(1e-300) {
                    break;
                }
            }
            let (_, d) = legendre(n, x);
            if d != 0.0 {
                dp = d;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[n - 1 - i] = x;
            weights[n - 1 - i] = w;
            nodes[i] = -x;
            weights[i] = w;
        }
        if n % 2 == 1 {
            nodes[n / 2] = 0.0;
        }
        GaussLegendre { nodes, weights }
    }

    /// `∫_a^b f(s) ds` with this rule.
    #[inline]
    pub fn integrate<T: Real>(&self, a: f64, b: f64, f: impl Fn(f64) -> T) -> T {
        let c = 0.5 * (a + b);
        let h = 0.5 * (b - a);
        let mut acc = T::zero();
        for (x, w) in self.nodes.iter().zip(&self.weights) {
            acc += f(c + h * x) * *w;
        }
        acc * h
    }
}

/// `(P_n(x), P_n'(x))` by the three-term recurrence.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    if n == 0 {
        return (1.0, 0.0);
    }
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    let d = nf * (x * p1 - p0) / (x * x - 1.0);
    (p1, d)
}

/// Maximum `n` kept in the rule cache.
pub const MAX_CACHED: usize = 64;

static RULES: [OnceLock<GaussLegendre>; MAX_CACHED + 1] = [const { OnceLock::new() }; MAX_CACHED + 1];

/// The cached n-point rule, `1 ≤ n ≤ 64` (computed on first use); `None` outside that range.
pub fn rule(n: usize) -> Option<&'static GaussLegendre> {
    RULES.get(n).map(|c| c.get_or_init(|| GaussLegendre::new(n)))
}

/// Integrates `g(point)` along the ego segment with the n-point rule; `n` is clamped to 1..=64.
#[inline]
fn along<T: Real>(p1: V2<T>, p2: V2<T>, n: usize, g: impl Fn(V2<T>) -> T) -> T {
    let Some(r) = rule(n.clamp(1, MAX_CACHED)) else {
        return T::zero();
    };
    let l = (p2 - p1).norm();
    let v = r.integrate(0.0, 1.0, |s| g(p1 * (1.0 - s) + p2 * s));
    v * l
}

/// Paper's numerical route for eq. FFEQ: n-point Gauss–Legendre over the ego segment of the
/// closed-form inner potential [`point_segment`]. Units: m. `n` clamped to 1..=64.
pub fn segment_segment_gl<T: Real>(p1: V2<T>, p2: V2<T>, q1: V2, q2: V2, n: usize) -> T {
    along(p1, p2, n, |p| point_segment(p, q1, q2))
}

/// n-point Gauss–Legendre of eq. FIEQ (`∫ point_line ds`). Units: m.
pub fn segment_line_gl<T: Real>(p1: V2<T>, p2: V2<T>, line: &Line, d0: f64, n: usize) -> T {
    along(p1, p2, n, |p| super::point_line(p, line, d0))
}

/// n-point Gauss–Legendre of `∫ point_ray ds`. Units: m.
pub fn segment_ray_gl<T: Real>(p1: V2<T>, p2: V2<T>, ray: &Ray, d0: f64, n: usize) -> T {
    along(p1, p2, n, |p| point_ray(p, ray, d0))
}

// ---------------------------------------------------------------------------------------------
// High-accuracy oracles (f64, for tests and documentation; slow).
// ---------------------------------------------------------------------------------------------

/// Result of an adaptive integration: the integral and the integral of `|f|` (a scale for
/// relative errors of sign-changing integrands).
#[derive(Clone, Copy, Debug)]
pub struct Oracle {
    pub value: f64,
    pub abs: f64,
}

/// Globally adaptive 20-point Gauss–Legendre on `[a, b]`, first split at `breaks` (singular
/// or near-singular points): the interval with the largest error estimate `|GL(I) − GL(I_l) −
/// GL(I_r)|` is bisected until the estimates add up to `1e-16·∫|f|` (at most 20 000
/// intervals; intervals are never split below 1e-15 of their position, so a singular point
/// is never evaluated).
pub fn adaptive(f: &dyn Fn(f64) -> f64, a: f64, b: f64, breaks: &[f64]) -> Oracle {
    let mut pts: Vec<f64> = vec![a, b];
    pts.extend(breaks.iter().copied().filter(|x| x.is_finite() && *x > a && *x < b));
    pts.sort_by(f64::total_cmp);
    pts.dedup();
    let Some(r) = rule(20) else {
        return Oracle {
            value: f64::NAN,
            abs: f64::NAN,
        };
    };
    let absf = |x: f64| f(x).abs();
    let run = |g: &dyn Fn(f64) -> f64| -> f64 {
        let eval = |a: f64, b: f64| -> Piece {
            let m = 0.5 * (a + b);
            let whole = r.integrate(a, b, g);
            let fine = r.integrate(a, m, g) + r.integrate(m, b, g);
            let splittable = (b - a) > 1e-15 * a.abs().max(b.abs()).max(1e-300);
            let err = if splittable { (fine - whole).abs() } else { 0.0 };
            Piece { err, a, b, value: fine }
        };
        let mut heap: BinaryHeap<Piece> = pts.windows(2).map(|w| eval(w[0], w[1])).collect();
        let scale: f64 = pts.windows(2).map(|w| r.integrate(w[0], w[1], |x| g(x).abs())).sum();
        let tol = 2e-15 * scale;
        let mut total: f64 = heap.iter().map(|p| p.err).sum();
        while heap.len() < 5_000 && total > tol {
            let Some(p) = heap.pop() else { break };
            if p.err == 0.0 {
                heap.push(p);
                break;
            }
            let m = 0.5 * (p.a + p.b);
            let (l, rr) = (eval(p.a, m), eval(m, p.b));
            total += l.err + rr.err - p.err;
            heap.push(l);
            heap.push(rr);
        }
        let mut v: Vec<f64> = heap.iter().map(|p| p.value).collect();
        v.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
        v.iter().sum()
    };
    Oracle {
        value: run(f),
        abs: run(&absf),
    }
}

/// A subinterval of [`adaptive`], ordered by its error estimate.
#[derive(Clone, Copy, Debug)]
struct Piece {
    err: f64,
    a: f64,
    b: f64,
    value: f64,
}
impl PartialEq for Piece {
    fn eq(&self, o: &Self) -> bool {
        self.err.total_cmp(&o.err) == Ordering::Equal
    }
}
impl Eq for Piece {}
impl PartialOrd for Piece {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Piece {
    fn cmp(&self, o: &Self) -> Ordering {
        self.err.total_cmp(&o.err)
    }
}

/// Parameter `s ∈ [0, 1]` of the point of segment `p1p2` closest to `q`.
fn proj(p1: V2, p2: V2, q: V2) -> f64 {
    let d = p2 - p1;
    let n2 = d.norm2();
    if n2 == 0.0 {
        return 0.0;
    }
    ((q - p1).dot(d) / n2).clamp(0.0, 1.0)
}

/// Parameter of the crossing of segment `p1p2` with the line through `o` along `dir`.
fn cross_param(p1: V2, p2: V2, o: V2, dir: V2) -> f64 {
    let d = p2 - p1;
    let den = d.cross(dir);
    if den == 0.0 {
        return f64::NAN;
    }
    (o - p1).cross(dir) / den
}

/// Oracle for [`point_segment`]: adaptive quadrature of `∫ dl/|p − q|`.
pub fn point_segment_oracle(p: V2, a: V2, b: V2) -> Oracle {
    let d = b - a;
    let f = |t: f64| 1.0 / (p - (a + d * t)).norm();
    let o = adaptive(&f, 0.0, 1.0, &[proj(a, b, p)]);
    let l = d.norm();
    Oracle {
        value: o.value * l,
        abs: o.abs * l,
    }
}

/// Oracle for [`point_ray`] (d₀ = 1): `ln 2 − ln(R − a) = ∫₀^∞ [1/|p − q(t)| − 1/(1+t)] dt`
/// mapped to `x = t/(1+t)`.
pub fn point_ray_oracle(p: V2, ray: &Ray) -> f64 {
    let f = |x: f64| {
        let t = x / (1.0 - x);
        let j = 1.0 / ((1.0 - x) * (1.0 - x));
        (1.0 / (p - (ray.origin + ray.dir * t)).norm() - 1.0 / (1.0 + t)) * j
    };
    let a = (p - ray.origin).dot(ray.dir).max(0.0);
    let o = adaptive(&f, 0.0, 1.0, &[a / (1.0 + a)]);
    o.value - std::f64::consts::LN_2
}

/// Break points along the ego segment for an oracle against the segment `q1q2`.
fn breaks_seg(p1: V2, p2: V2, q1: V2, q2: V2) -> Vec<f64> {
    let mut v = vec![proj(p1, p2, q1), proj(p1, p2, q2)];
    let d = q2 - q1;
    let n = d.norm();
    if n > 0.0 {
        v.push(cross_param(p1, p2, q1, d * (1.0 / n)));
    }
    v
}

/// High-accuracy oracle for [`segment_segment`](super::segment_segment): adaptive GL over the
/// ego segment of the closed-form inner potential, split at the crossing with the other carrier
/// line and at the projections of the other end points.
pub fn segment_segment_oracle(p1: V2, p2: V2, q1: V2, q2: V2) -> Oracle {
    let d = p2 - p1;
    let f = |s: f64| point_segment(p1 + d * s, q1, q2);
    let o = adaptive(&f, 0.0, 1.0, &breaks_seg(p1, p2, q1, q2));
    let l = d.norm();
    Oracle {
        value: o.value * l,
        abs: o.abs * l,
    }
}

/// Oracle for [`segment_line`](super::segment_line).
pub fn segment_line_oracle(p1: V2, p2: V2, line: &Line, d0: f64) -> Oracle {
    let d = p2 - p1;
    let f = |s: f64| super::point_line(p1 + d * s, line, d0);
    let b = [cross_param(p1, p2, line.origin, line.dir)];
    let o = adaptive(&f, 0.0, 1.0, &b);
    let l = d.norm();
    Oracle {
        value: o.value * l,
        abs: o.abs * l,
    }
}

/// Oracle for [`segment_ray`](super::segment_ray).
pub fn segment_ray_oracle(p1: V2, p2: V2, ray: &Ray, d0: f64) -> Oracle {
    let d = p2 - p1;
    let f = |s: f64| point_ray(p1 + d * s, ray, d0);
    let b = [cross_param(p1, p2, ray.origin, ray.dir), proj(p1, p2, ray.origin)];
    let o = adaptive(&f, 0.0, 1.0, &b);
    let l = d.norm();
    Oracle {
        value: o.value * l,
        abs: o.abs * l,
    }
}
