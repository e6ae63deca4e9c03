//! Tests of the closed forms against high-accuracy quadrature oracles, finite-difference checks
//! of the `Dual3` gradients, and the degenerate cases.

use super::quad::{
    point_ray_oracle, point_segment_oracle, rule, segment_line_oracle, segment_ray_oracle, segment_segment_gl, segment_segment_oracle,
    GaussLegendre,
};
use super::*;
use crate::ad::{Dual3, Real};
use crate::geometry::{v2, Line, Ray, V2};
use crate::rng::Rng;

/// A random point in the square [-r, r]².
fn point(rng: &mut Rng, r: f64) -> V2 {
    v2(rng.range(-r, r), rng.range(-r, r))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Ego segment as a function of the pose: end points `c + R(ψ)·local`.
#[derive(Clone, Copy, Debug)]
struct Ego {
    c: V2,
    psi: f64,
    l1: V2,
    l2: V2,
}
impl Ego {
    fn from_ends(p1: V2, p2: V2) -> Self {
        let c = (p1 + p2) * 0.5;
        Ego {
            c,
            psi: 0.0,
            l1: p1 - c,
            l2: p2 - c,
        }
    }
    fn ends<T: Real>(&self, x: T, y: T, psi: T) -> (V2<T>, V2<T>) {
        let (s, c) = (psi.sin(), psi.cos());
        let tr = |l: V2| V2 {
            x: x + c * l.x - s * l.y,
            y: y + s * l.x + c * l.y,
        };
        (tr(self.l1), tr(self.l2))
    }
    fn f64_ends(&self) -> (V2, V2) {
        self.ends(self.c.x, self.c.y, self.psi)
    }
    fn dual_ends(&self) -> (V2<Dual3>, V2<Dual3>) {
        self.ends(Dual3::var(self.c.x, 0), Dual3::var(self.c.y, 1), Dual3::var(self.psi, 2))
    }
}

/// Checks the Dual3 gradient of `f` (a function of the ego's end points) against central
/// finite differences in (X, Y, ψ); returns the worst relative error.
fn grad_check(ego: &Ego, f: impl Fn(V2<f64>, V2<f64>) -> f64, fd: impl Fn(V2<Dual3>, V2<Dual3>) -> Dual3) -> f64 {
    let (a, b) = ego.dual_ends();
    let g = fd(a, b);
    let (p1, p2) = ego.f64_ends();
    assert!(rel(g.v, f(p1, p2)) < 1e-13, "dual value {} vs {}", g.v, f(p1, p2));
    let h = 1e-5;
    let mut fdg = [0.0; 3];
    for (k, slot) in fdg.iter_mut().enumerate() {
        let mut d = [0.0; 3];
        d[k] = h;
        let e = |s: f64| {
            let (p1, p2) = ego.ends(ego.c.x + s * d[0], ego.c.y + s * d[1], ego.psi + s * d[2]);
            f(p1, p2)
        };
        // 4th-order central difference.
        *slot = (8.0 * (e(1.0) - e(-1.0)) - (e(2.0) - e(-2.0))) / (12.0 * h);
    }
    let scale = g.g.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-3);
    (0..3).map(|k| (g.g[k] - fdg[k]).abs() / scale).fold(0.0, f64::max)
}

fn ss(p1: V2, p2: V2, q1: V2, q2: V2) -> (f64, f64) {
    let v = segment_segment(p1, p2, q1, q2);
    let o = segment_segment_oracle(p1, p2, q1, q2);
    (v, rel(v, o.value))
}

fn dist_point_seg(p: V2, a: V2, b: V2) -> f64 {
    let d = b - a;
    let t = ((p - a).dot(d) / d.norm2()).clamp(0.0, 1.0);
    (p - (a + d * t)).norm()
}

// ----------------------------------------------------------------------------------------------

#[test]
fn gauss_legendre_rules_are_exact_for_polynomials() {
    for n in [1usize, 2, 3, 7, 16, 20, 32, 64] {
        let r = rule(n).expect("cached rule");
        let ws: f64 = r.weights.iter().sum();
        assert!((ws - 2.0).abs() < 1e-14, "n={n} weight sum {ws}");
        // ∫_{-1}^{1} x^k = 2/(k+1) for even k ≤ 2n−1.
        for k in (0..2 * n).step_by(2) {
            let v: f64 = r.integrate(-1.0, 1.0, |x| x.powi(k as i32));
            assert!((v - 2.0 / (k as f64 + 1.0)).abs() < 1e-14, "n={n} k={k}: {v}");
        }
    }
    assert_eq!(GaussLegendre::new(0).nodes.len(), 0);
    assert!(rule(65).is_none());
}

#[test]
fn point_segment_matches_oracle() {
    let mut rng = Rng::new(1);
    let (a, b) = (v2(-1.0, 0.5), v2(2.5, -0.3));
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        let p = point(&mut rng, 5.0);
        let v = point_segment(p, a, b);
        worst = worst.max(rel(v, point_segment_oracle(p, a, b).value));
    }
    // Close to the segment (the stable S − L form), beyond its ends: well-conditioned offsets
    // on a general segment, and extreme but exactly representable ones on an axis-aligned one.
    let e = (b - a) * (1.0 / (b - a).norm());
    let n = e.perp();
    for (t, h) in [(0.3, 1e-6), (0.5, 1e-4), (-1e-4, 1e-5), (1.0 + 1e-4, 0.0), (-0.5, 0.0)] {
        let p = a + (b - a) * t + n * h;
        let v = point_segment(p, a, b);
        worst = worst.max(rel(v, point_segment_oracle(p, a, b).value));
    }
    // Axis-aligned segment, exactly representable extreme offsets: against the independent
    // form asinh((L−u)/h) + asinh(u/h) (or the logs on the carrier line).
    let (a0, b0) = (v2(0.0, 0.0), v2(4.0, 0.0));
    for p in [v2(1.25, 1e-12), v2(3.0, -1e-150), v2(-2.0, 1e-12), v2(5.0, 3e-9)] {
        let want = ((4.0 - p.x) / p.y.abs()).asinh() + (p.x / p.y.abs()).asinh();
        worst = worst.max(rel(point_segment(p, a0, b0), want));
    }
    for p in [v2(4.0 + 1.0 / 1024.0, 0.0), v2(-1e-9, 0.0), v2(-3.0, 0.0)] {
        let (da, db) = ((p.x - 0.0).abs(), (p.x - 4.0).abs());
        let want = (da.max(db) / da.min(db)).ln();
        worst = worst.max(rel(point_segment(p, a0, b0), want));
    }
    assert_contact(point_segment(v2(3.0, -1e-300), a0, b0));
    let far = v2(1000.0, 400.0);
    worst = worst.max(rel(point_segment(far, a, b), point_segment_oracle(far, a, b).value));
    println!("point_segment: worst rel err {worst:.2e}");
    assert!(worst < 1e-12, "worst {worst:e}");
    // Contact: +∞; zero length: 0.
    assert_contact(point_segment((a + b) * 0.5, a, b));
    assert_contact(point_segment(a, a, b));
    assert_eq!(point_segment(v2(3.0, 3.0), a, a), 0.0);
}

#[test]
fn point_line_and_ray_conventions() {
    let line = Line::through(v2(0.0, 1.0), v2(4.0, 4.0));
    let p = v2(2.0, -1.0);
    let rho = line.signed_distance(p).abs();
    assert!(rel(point_line(p, &line, 3.5), -2.0 * (rho / 3.5).ln()) < 1e-15);
    assert_contact(point_line(v2(4.0, 4.0), &line, 1.0));
    // Two opposite rays from one origin = the line.
    let mut rng = Rng::new(2);
    for _ in 0..100 {
        let o = point(&mut rng, 3.0);
        let d = point(&mut rng, 1.0);
        let q = point(&mut rng, 5.0);
        let r1 = Ray::new(o, d);
        let r2 = Ray::new(o, -d);
        let l = Line { origin: o, dir: r1.dir };
        let s = point_ray(q, &r1, 2.0) + point_ray(q, &r2, 2.0);
        assert!((s - point_line(q, &l, 2.0)).abs() < 1e-13 * (1.0 + s.abs()), "{s}");
        // Against the regularised quadrature oracle, which loses the narrow peak of a point
        // within millimetres of the ray (it returns NaN there, where mpmath confirms the closed
        // form); the block below checks chosen points close to a ray.
        if l.signed_distance(q).abs() < 1e-2 {
            continue;
        }
        let want = point_ray_oracle(q, &r1) + 2f64.ln();
        assert!((point_ray(q, &r1, 2.0) - want).abs() < 1e-12, "{q:?}");
    }
    // Close to the ray and behind it.
    let ray = Ray::new(v2(0.0, 0.0), v2(1.0, 0.0));
    for q in [v2(5.0, 1e-7), v2(-3.0, 1e-9), v2(-2.0, 0.0), v2(1e3, 1.0)] {
        let want = point_ray_oracle(q, &ray);
        let got = point_ray(q, &ray, 1.0);
        assert!((got - want).abs() < 1e-11 * (1.0 + want.abs()), "{q:?}: {got} vs {want}");
    }
    assert_contact(point_ray(v2(3.0, 0.0), &ray, 1.0));
    assert_contact(point_ray(v2(0.0, 0.0), &ray, 1.0));
}

#[test]
fn segment_segment_random_matches_oracle() {
    let mut rng = Rng::new(3);
    let mut worst: f64 = 0.0;
    let mut n_cross = 0;
    for _ in 0..400 {
        let c1 = point(&mut rng, 4.0);
        let c2 = point(&mut rng, 4.0);
        let (a1, a2) = (rng.range(0.0, 6.3), rng.range(0.0, 6.3));
        let (h1, h2) = (rng.range(0.2, 3.0), rng.range(0.2, 3.0));
        let d1 = v2(a1.cos(), a1.sin()) * h1;
        let d2 = v2(a2.cos(), a2.sin()) * h2;
        let (p1, p2, q1, q2) = (c1 - d1, c1 + d1, c2 - d2, c2 + d2);
        let near = [
            dist_point_seg(p1, q1, q2),
            dist_point_seg(p2, q1, q2),
            dist_point_seg(q1, p1, p2),
            dist_point_seg(q2, p1, p2),
        ]
        .into_iter()
        .fold(f64::INFINITY, f64::min);
        if near < 1e-3 {
            continue;
        }
        let s = (p1 - q1).cross(q2 - q1) * (p2 - q1).cross(q2 - q1);
        let t = (q1 - p1).cross(p2 - p1) * (q2 - p1).cross(p2 - p1);
        if s < 0.0 && t < 0.0 {
            n_cross += 1;
        }
        let (_, e) = ss(p1, p2, q1, q2);
        worst = worst.max(e);
    }
    println!("segment_segment random: worst rel err {worst:.2e}, {n_cross} crossing");
    assert!(n_cross > 10);
    assert!(worst < 1e-12, "worst {worst:e}");
}

#[test]
fn segment_segment_named_cases() {
    let cases: Vec<(&str, V2, V2, V2, V2)> = vec![
        ("parallel side by side", v2(0.0, 1.0), v2(4.5, 1.0), v2(0.5, 0.0), v2(5.0, 0.0)),
        ("parallel, 5 cm gap", v2(0.0, 0.05), v2(4.5, 0.05), v2(0.5, 0.0), v2(5.0, 0.0)),
        ("anti-parallel", v2(4.5, 1.0), v2(0.0, 1.0), v2(0.5, 0.0), v2(5.0, 0.0)),
        ("parallel, offset along", v2(6.0, 0.8), v2(9.0, 0.8), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("collinear with gap", v2(5.0, 0.0), v2(9.0, 0.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("collinear, anti, gap", v2(9.0, 0.0), v2(5.0, 0.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("collinear touching ends", v2(4.0, 0.0), v2(9.0, 0.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("touching ends at an angle", v2(4.0, 0.0), v2(6.0, 2.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("L-shape touching", v2(0.0, 0.0), v2(0.0, 3.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("T-shape, 1 mm off", v2(2.0, 0.001), v2(2.0, 3.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("T near an end", v2(3.99, 0.01), v2(3.99, 3.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("T-contact", v2(2.0, 0.0), v2(2.0, 3.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("perpendicular apart", v2(6.0, -1.0), v2(6.0, 2.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("crossing (X)", v2(1.0, -1.0), v2(3.0, 1.5), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("crossing (+)", v2(2.0, -1.0), v2(2.0, 1.0), v2(0.0, 0.0), v2(4.0, 0.0)),
        ("far apart 1 km", v2(1000.0, 3.0), v2(1004.5, 3.0), v2(0.0, 0.0), v2(4.5, 1.0)),
        ("far, parallel 1 km", v2(1000.0, 0.5), v2(1004.5, 0.5), v2(0.0, 0.0), v2(4.5, 0.0)),
        ("far, collinear 1 km", v2(1000.0, 0.0), v2(1004.5, 0.0), v2(0.0, 0.0), v2(4.5, 0.0)),
    ];
    for (name, p1, p2, q1, q2) in cases {
        let (v, e) = ss(p1, p2, q1, q2);
        println!("{name:28} I = {v:.15e}  rel err {e:.1e}");
        assert!(v.is_finite());
        let tol = if name.contains("1 km") { 1e-9 } else { 1e-11 };
        assert!(e < tol, "{name}: {v} rel err {e:e}");
        // Symmetry: swapping the roles and orientations gives the same energy.
        let w = segment_segment(q2, q1, p2, p1);
        assert!(rel(w, v) < 1e-11, "{name}: swapped {w} vs {v}");
    }
    // Contact: overlapping collinear segments count as CONTACT_GAP apart.
    assert_contact(segment_segment(v2(2.0, 0.0), v2(6.0, 0.0), v2(0.0, 0.0), v2(4.0, 0.0)));
    assert_contact(segment_segment(v2(0.0, 0.0), v2(4.0, 0.0), v2(0.0, 0.0), v2(4.0, 0.0)));
    // Zero length.
    let z = v2(1.0, 1.0);
    assert_eq!(segment_segment(z, z, v2(0.0, 0.0), v2(4.0, 0.0)), 0.0);
    assert_eq!(segment_segment(v2(0.0, 0.0), v2(4.0, 0.0), z, z), 0.0);
    let zd: Dual3 = segment_segment(V2::cst(z), V2::cst(z), v2(0.0, 0.0), v2(4.0, 0.0));
    assert_eq!(zd, Dual3::default());
}

/// Near-parallel sweep: relative angle ε through 0 for side-by-side segments (ε-form regime)
/// and for nearly collinear ones (interpolation regime).
#[test]
fn segment_segment_near_parallel_sweep() {
    let eps_list = [
        0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-7, -1e-7, 1e-5, -1e-5, 1e-3, -1e-3, 2e-3, -3e-3, 1e-2, -1e-2, 1.1e-2, -0.05,
    ];
    let mut worst: f64 = 0.0;
    let mut worst_at = String::new();
    // (lateral offset, along offset, length 1, length 2), rotated about the ego mid-point;
    // plus a global rotation to avoid axis-aligned coordinates.
    let configs = [
        ("side by side 1.8 m", 1.8, 0.3, 4.5, 4.5),
        ("side by side 0.5 m", 0.5, 0.0, 4.5, 4.5),
        ("side by side 0.05 m", 0.05, 0.7, 4.5, 4.0),
        ("collinear ahead, 1 m gap", 0.0, 5.5, 4.5, 4.5),
        ("nearly collinear, 1e-9 off", 1e-9, 5.5, 4.5, 4.5),
        ("nearly collinear, 1e-4 off", 1e-4, 6.0, 4.5, 2.0),
        ("collinear, 0.1 m gap", 0.0, 4.6, 4.5, 4.5),
    ];
    let g = 0.7f64;
    let rg = |p: V2| v2(g.cos() * p.x - g.sin() * p.y, g.sin() * p.x + g.cos() * p.y);
    for (name, lat, along, la, lb) in configs {
        let mut prev = f64::NAN;
        for &eps in &eps_list {
            let m = v2(along, lat);
            let d = v2(eps.cos(), eps.sin()) * (0.5 * la);
            let (p1, p2) = (rg(m - d), rg(m + d));
            let (q1, q2) = (rg(v2(-0.5 * lb, 0.0)), rg(v2(0.5 * lb, 0.0)));
            let (v, e) = ss(p1, p2, q1, q2);
            if e > worst {
                worst = e;
                worst_at = format!("{name}, ε = {eps:e}");
            }
            assert!(e < 1e-9, "{name} ε={eps:e}: {v} rel err {e:e}");
            if eps == 1e-12 {
                assert!(rel(v, prev) < 1e-10, "{name}: jump at 0: {v} vs {prev}");
            }
            prev = v;
        }
    }
    println!("near-parallel sweep: worst rel err {worst:.2e} ({worst_at})");
}

#[test]
fn segment_segment_gradients_match_finite_differences() {
    let mut rng = Rng::new(4);
    let (q1, q2) = (v2(-2.0, 0.0), v2(2.5, 0.0));
    let mut egos = vec![];
    // Random poses.
    for _ in 0..60 {
        let c = point(&mut rng, 5.0);
        let a = rng.range(0.0, 6.3);
        let d = v2(a.cos(), a.sin()) * rng.range(0.5, 3.0);
        egos.push(Ego::from_ends(c - d, c + d));
    }
    // Near-parallel, both regimes, and exact parallel.
    for eps in [0.0, 1e-12, 1e-9, -1e-7, 1e-5, 5e-4, -2e-3, 9e-3, 0.02] {
        let d = v2(eps.cos(), eps.sin()) * 2.25;
        egos.push(Ego::from_ends(v2(0.3, 0.6) - d, v2(0.3, 0.6) + d));
        egos.push(Ego::from_ends(v2(0.1, 0.05) - d, v2(0.1, 0.05) + d));
        egos.push(Ego::from_ends(v2(7.5, 0.0) - d, v2(7.5, 0.0) + d));
        egos.push(Ego::from_ends(v2(7.5, 1e-6) - d, v2(7.5, 1e-6) + d));
    }
    // Crossing and T-shape near an end.
    egos.push(Ego::from_ends(v2(0.0, -1.0), v2(1.0, 2.0)));
    egos.push(Ego::from_ends(v2(2.49, 0.02), v2(2.49, 3.0)));
    let mut worst: f64 = 0.0;
    for ego in &egos {
        let e = grad_check(ego, |a, b| segment_segment(a, b, q1, q2), |a, b| segment_segment(a, b, q1, q2));
        assert!(e < 1e-6, "{ego:?}: gradient rel err {e:e}");
        worst = worst.max(e);
    }
    println!("segment_segment gradient vs FD: worst {worst:.2e}");
}

#[test]
fn segment_line_matches_oracle_and_gradients() {
    let mut rng = Rng::new(5);
    let line = Line::through(v2(-3.0, -1.0), v2(5.0, 1.0));
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let c = point(&mut rng, 4.0);
        let a = rng.range(0.0, 6.3);
        let d = v2(a.cos(), a.sin()) * rng.range(0.3, 3.0);
        let (p1, p2) = (c - d, c + d);
        let o = segment_line_oracle(p1, p2, &line, 2.5);
        let v = segment_line(p1, p2, &line, 2.5);
        worst = worst.max((v - o.value).abs() / o.abs);
    }
    // Parallel (θ = 0 exactly and nearly), crossing, touching, one end very close, far.
    let t = line.dir;
    let n = t.perp();
    let base = line.origin + t * 2.0;
    let named = [
        ("parallel", base + n * 0.7, base + n * 0.7 + t * 4.5),
        ("nearly parallel", base + n * 0.7, base + n * (0.7 + 1e-12) + t * 4.5),
        ("crossing", base - n * 0.5, base + n * 1.5 + t),
        ("touching", base, base + n * 2.0 + t),
        ("end at 1e-9", base + n * 1e-9, base + n * 2.0 + t),
        ("below, parallel", base - n * 3.0, base - n * 3.0 - t * 2.0),
        ("far 1 km", base + n * 1000.0, base + n * 1001.0 + t * 3.0),
    ];
    for (name, p1, p2) in named {
        let o = segment_line_oracle(p1, p2, &line, 2.5);
        let v = segment_line(p1, p2, &line, 2.5);
        let e = (v - o.value).abs() / o.abs;
        println!("segment_line {name:16} E = {v:.15e}  rel err {e:.1e}");
        assert!(e < 1e-12, "{name}: {v} vs {}", o.value);
        worst = worst.max(e);
    }
    println!("segment_line: worst rel err {worst:.2e}");
    assert!(worst < 1e-12, "worst {worst:e}");
    assert_contact(segment_line(base, base + t * 3.0, &line, 1.0));
    assert_eq!(segment_line(base, base, &line, 1.0), 0.0);
    // Gradients, including θ = 0 exactly and crossing.
    for (p1, p2) in [
        (base + n * 0.7, base + n * 0.7 + t * 4.5),
        (base - n * 0.5, base + n * 1.5 + t),
        (base + n * 0.3, base + n * 0.30001 + t * 4.0),
        (base + n * 2.0, base - n * 0.01 + t),
    ] {
        let ego = Ego::from_ends(p1, p2);
        let e = grad_check(&ego, |a, b| segment_line(a, b, &line, 2.5), |a, b| segment_line(a, b, &line, 2.5));
        assert!(e < 1e-6, "segment_line gradient {e:e}");
    }
}

#[test]
fn segment_ray_matches_oracle_and_limits() {
    let ray = Ray::new(v2(1.0, -0.5), v2(2.0, 1.0));
    let mut rng = Rng::new(6);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let c = point(&mut rng, 5.0);
        let a = rng.range(0.0, 6.3);
        let d = v2(a.cos(), a.sin()) * rng.range(0.3, 3.0);
        let (p1, p2) = (c - d, c + d);
        if dist_point_seg(ray.origin, p1, p2) < 1e-3 {
            continue;
        }
        let o = segment_ray_oracle(p1, p2, &ray, 1.7);
        let v = segment_ray(p1, p2, &ray, 1.7);
        worst = worst.max((v - o.value).abs() / o.abs);
    }
    println!("segment_ray random: worst rel err {worst:.2e}");
    assert!(worst < 1e-11, "worst {worst:e}");
    // Opposite rays add up to the line.
    let back = Ray::new(ray.origin, -ray.dir);
    let line = Line {
        origin: ray.origin,
        dir: ray.dir,
    };
    for _ in 0..50 {
        let (p1, p2) = (point(&mut rng, 4.0), point(&mut rng, 4.0));
        let s = segment_ray(p1, p2, &ray, 1.3) + segment_ray(p1, p2, &back, 1.3);
        let l = segment_line(p1, p2, &line, 1.3);
        assert!((s - l).abs() < 1e-11 * (1.0 + l.abs()), "{s} vs {l}");
    }
    // Near-parallel sweep: alongside the ray (ε-form), near its carrier line behind the origin
    // (interpolation), and beside its origin.
    let f = ray.dir;
    let n = f.perp();
    for (name, lat, along) in [
        ("alongside 1.5 m", 1.5, 6.0),
        ("alongside 0.2 m, over the origin", 0.2, 1.0),
        ("behind, collinear", 0.0, -4.0),
        ("behind, 1e-6 off", 1e-6, -4.0),
    ] {
        for eps in [0.0, 1e-12, -1e-9, 1e-7, -1e-5, 1e-3, -4e-3, 1e-2, 0.05] {
            for flip in [false, true] {
                let m = ray.origin + f * along + n * lat;
                let mut d = (f * eps.cos() + n * eps.sin()) * 2.25;
                if flip {
                    d = -d;
                }
                let (p1, p2) = (m - d, m + d);
                let o = segment_ray_oracle(p1, p2, &ray, 1.7);
                let v = segment_ray(p1, p2, &ray, 1.7);
                let e = (v - o.value).abs() / o.abs;
                assert!(e < 1e-9, "{name} ε={eps:e} flip={flip}: {v} vs {} ({e:e})", o.value);
                worst = worst.max(e);
            }
        }
    }
    println!("segment_ray incl. near-parallel: worst rel err {worst:.2e}");
    // Contact and crossing.
    let on = ray.origin + f * 2.0;
    assert_contact(segment_ray(on, on + f * 3.0, &ray, 1.0));
    let cross = segment_ray(on - n, on + n, &ray, 1.0);
    assert!(cross.is_finite());
    // Gradients.
    for (p1, p2) in [
        (ray.origin + n * 1.5, ray.origin + n * 1.5 + f * 4.5),
        (ray.origin + n * 1.5 + f * 1e-6, ray.origin + n * 1.50001 + f * 4.5),
        (ray.origin - f * 6.0, ray.origin - f * 1.5 + n * 1e-9),
        (on - n, on + n * 2.0 + f),
        (v2(-3.0, 2.0), v2(0.5, 4.0)),
    ] {
        let ego = Ego::from_ends(p1, p2);
        let e = grad_check(&ego, |a, b| segment_ray(a, b, &ray, 1.7), |a, b| segment_ray(a, b, &ray, 1.7));
        assert!(e < 1e-6, "segment_ray gradient {e:e} at {p1:?} {p2:?}");
    }
}

#[test]
fn point_potentials_gradients() {
    let (a, b) = (v2(-1.0, 0.0), v2(3.0, 0.5));
    let line = Line::through(v2(0.0, -2.0), v2(1.0, -1.5));
    let ray = Ray::new(v2(0.0, 3.0), v2(-1.0, 0.2));
    // The "segment" helper drives a point: use the first end point only.
    let ego = Ego::from_ends(v2(0.7, 0.9), v2(1.9, 1.4));
    for k in 0..3 {
        let e = grad_check(
            &ego,
            |p, _| match k {
                0 => point_segment(p, a, b),
                1 => point_line(p, &line, 2.0),
                _ => point_ray(p, &ray, 2.0),
            },
            |p, _| match k {
                0 => point_segment(p, a, b),
                1 => point_line(p, &line, 2.0),
                _ => point_ray(p, &ray, 2.0),
            },
        );
        assert!(e < 1e-7, "point potential {k}: {e:e}");
    }
}

fn rect(c: V2, psi: f64, len: f64, wid: f64) -> [V2; 4] {
    let (s, co) = psi.sin_cos();
    let f = v2(co, s);
    let l = f.perp();
    let (hl, hw) = (0.5 * len, 0.5 * wid);
    [c + f * hl + l * hw, c - f * hl + l * hw, c - f * hl - l * hw, c + f * hl - l * hw]
}

fn sum16<T: Real>(ego: &[V2<T>; 4], other: &[V2; 4]) -> T {
    let mut acc = T::zero();
    for i in 0..4 {
        for j in 0..4 {
            acc += segment_segment(ego[i], ego[(i + 1) % 4], other[j], other[(j + 1) % 4]);
        }
    }
    acc
}

#[test]
fn polygon_polygon_equals_sum_of_sides() {
    let mut rng = Rng::new(7);
    let other = rect(v2(0.0, 0.0), 0.1, 4.5, 1.8);
    let mut cases = vec![];
    for _ in 0..100 {
        cases.push(rect(point(&mut rng, 12.0), rng.range(-3.2, 3.2), 4.5, 1.8));
    }
    // Aligned and nearly aligned: beside, ahead in the same lane, reversed winding.
    for dpsi in [0.0, 1e-12, -1e-9, 1e-6, 1e-4, -2e-3, 9e-3, std::f64::consts::PI] {
        cases.push(rect(v2(0.3, 3.0), 0.1 + dpsi, 4.5, 1.8));
        cases.push(rect(v2(7.0 * 0.1f64.cos(), 7.0 * 0.1f64.sin()), 0.1 + dpsi, 4.5, 1.8));
        let mut r = rect(v2(-0.5, -2.2), 0.1 + dpsi, 4.0, 1.7);
        r.reverse();
        cases.push(r);
    }
    for ego in &cases {
        let a = polygon_polygon(ego, &other);
        let b = sum16(ego, &other);
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        let ed = ego.map(V2::<Dual3>::cst);
        let ad: Dual3 = polygon_polygon(&ed, &other);
        assert!((ad.v - a).abs() <= 1e-12 * a.abs());
    }
    // Gradient through the pose.
    let ego_at = |x: Dual3, y: Dual3, psi: Dual3| {
        let (s, c) = (psi.sin(), psi.cos());
        rect(v2(0.0, 0.0), 0.0, 4.5, 1.8).map(|l| V2 {
            x: x + c * l.x - s * l.y,
            y: y + s * l.x + c * l.y,
        })
    };
    for (x0, y0, p0) in [(0.3, 3.0, 0.1), (7.0, 0.7, 0.1 + 1e-9), (2.0, -4.0, 1.0)] {
        let g: Dual3 = polygon_polygon(&ego_at(Dual3::var(x0, 0), Dual3::var(y0, 1), Dual3::var(p0, 2)), &other);
        let f = |x: f64, y: f64, p: f64| {
            let e = ego_at(Dual3::cst(x), Dual3::cst(y), Dual3::cst(p)).map(|v| v.val());
            polygon_polygon(&e, &other)
        };
        let h = 1e-5;
        let fd = [
            (f(x0 + h, y0, p0) - f(x0 - h, y0, p0)) / (2.0 * h),
            (f(x0, y0 + h, p0) - f(x0, y0 - h, p0)) / (2.0 * h),
            (f(x0, y0, p0 + h) - f(x0, y0, p0 - h)) / (2.0 * h),
        ];
        let sc = g.g.iter().map(|v| v.abs()).fold(1e-3, f64::max);
        for (k, (a, b)) in g.g.iter().zip(fd).enumerate() {
            assert!((a - b).abs() < 1e-6 * sc, "k={k}: {a} vs {b}");
        }
    }
}

/// `polygon_segments` returns, per segment, exactly (bitwise, value and gradient) the four
/// `segment_segment` calls summed in order: on polylines (shared vertices), broken chains,
/// repeated and zero-length segments, and segments parallel, collinear and crossing the sides.
#[test]
fn polygon_segments_equals_the_segment_calls_bitwise() {
    let mut rng = Rng::new(11);
    let ego_at = |x: f64, y: f64, psi: f64| {
        let (x, y, psi) = (Dual3::var(x, 0), Dual3::var(y, 1), Dual3::var(psi, 2));
        let (s, c) = (psi.sin(), psi.cos());
        rect(v2(0.0, 0.0), 0.0, 4.5, 1.8).map(|l| V2 {
            x: x + c * l.x - s * l.y,
            y: y + s * l.x + c * l.y,
        })
    };
    let mut chains: Vec<Vec<(V2, V2)>> = vec![];
    for _ in 0..40 {
        let mut p = point(&mut rng, 15.0);
        let mut segs = vec![];
        for _ in 0..8 {
            let q = p + point(&mut rng, 3.0);
            segs.push((p, q));
            p = q;
        }
        chains.push(segs);
    }
    // a lane edge beside the ego (parallel and nearly so, collinear with a side), a repeated
    // segment, a zero-length one, a broken chain, a segment through the ego
    let edge = |y: f64, tilt: f64| (v2(-20.0, y), v2(20.0, y + 40.0 * tilt));
    for tilt in [0.0, 1e-12, 1e-7, 1e-4, 5e-3, 2e-2] {
        let (a, b) = edge(0.9, tilt);
        let m = (a + b) * 0.5;
        chains.push(vec![(a, m), (m, b), (m, b), (b, b), (a, b), (v2(-1.0, -3.0), v2(1.0, 3.0))]);
        chains.push(vec![edge(2.5, tilt), edge(-0.9, -tilt)]);
    }
    let poses = [(0.0, 0.0, 0.0), (0.3, -0.2, 1e-9), (1.0, 0.5, 0.4), (-2.0, 1.0, -3.1)];
    let mut checked = 0;
    for segs in &chains {
        for &(x, y, psi) in &poses {
            let ego = ego_at(x, y, psi);
            let mut got = vec![];
            polygon_segments(&ego, segs, |j, e: Dual3| got.push((j, e)));
            assert_eq!(got.len(), segs.len());
            for (j, e) in got {
                let (a, b) = segs[j];
                let mut want = Dual3::cst(0.0);
                for i in 0..4 {
                    want += segment_segment(ego[i], ego[(i + 1) % 4], a, b);
                }
                assert!(e.v.to_bits() == want.v.to_bits(), "segment {j}: {} vs {}", e.v, want.v);
                for k in 0..3 {
                    assert!(
                        e.g[k].to_bits() == want.g[k].to_bits(),
                        "segment {j}, d/dx{k}: {} vs {}",
                        e.g[k],
                        want.g[k]
                    );
                }
                checked += 1;
            }
            // and in plain f64 (the line search's evaluations)
            let ego = ego.map(|c| v2(c.x.v, c.y.v));
            polygon_segments(&ego, segs, |j, e: f64| {
                let (a, b) = segs[j];
                let mut want = 0.0;
                for i in 0..4 {
                    want += segment_segment(ego[i], ego[(i + 1) % 4], a, b);
                }
                assert!(e.to_bits() == want.to_bits(), "segment {j} (f64): {e} vs {want}");
            });
        }
    }
    assert!(checked > 1000);
}

/// The paper's numerical route (n-point Gauss–Legendre over the ego segment of the inner closed
/// form) against the closed form, for car sides at 0.5 m and 0.05 m gaps (printed for the docs).
#[test]
fn gl16_error_of_the_papers_route() {
    for gap in [0.5, 0.05] {
        let configs = [
            ("parallel, ends aligned", v2(0.0, gap), v2(4.5, gap), v2(0.0, 0.0), v2(4.5, 0.0)),
            ("parallel, offset 1 m", v2(0.0, gap), v2(4.5, gap), v2(1.0, 0.0), v2(5.5, 0.0)),
            (
                "T, end facing the middle",
                v2(2.25, gap),
                v2(2.25, gap + 1.8),
                v2(0.0, 0.0),
                v2(4.5, 0.0),
            ),
            ("T, side facing an end", v2(-2.25, gap), v2(2.25, gap), v2(0.0, 0.0), v2(0.0, -1.8)),
        ];
        for (name, p1, p2, q1, q2) in configs {
            let exact = segment_segment(p1, p2, q1, q2);
            let o = segment_segment_oracle(p1, p2, q1, q2).value;
            assert!(rel(exact, o) < 1e-12, "{name}: {exact} vs {o}");
            let errs: Vec<String> = [16usize, 32, 64]
                .iter()
                .map(|&n| format!("{n}-pt {:.1e}", rel(segment_segment_gl(p1, p2, q1, q2, n), exact)))
                .collect();
            println!("gap {gap:4} m, {name:26}: GL rel err {}", errs.join(", "));
        }
    }
}

/// Measurement behind [`INTERP_TAU`]: value and gradient error of the angle interpolation
/// (the route for nearly collinear pairs) as a function of τ, against the oracle and a
/// 4th-order finite difference of the oracle. Prints the table used in `docs/maths.md`.
#[test]
fn interp_tau_measurement() {
    use super::segment::ss_interp;
    let g = 0.7f64;
    let rg = |p: V2| v2(g.cos() * p.x - g.sin() * p.y, g.sin() * p.x + g.cos() * p.y);
    let (q1, q2) = (rg(v2(-2.25, 0.0)), rg(v2(2.25, 0.0)));
    let e2 = (q2 - q1) * (1.0 / (q2 - q1).norm());
    let interp = |tau: f64, p1: V2<Dual3>, p2: V2<Dual3>| -> Dual3 {
        let d = p2 - p1;
        let l1 = d.norm();
        let e1 = d.scale(Dual3::cst(1.0) / l1);
        let cr = e1.x * e2.y - e1.y * e2.x;
        let dt = e1.x * e2.x + e1.y * e2.y;
        ss_interp(tau, p1, p2, e1, l1, q1, q2, e2, 4.5, cr, dt)
    };
    let mut egos = vec![];
    for gap in [0.1, 0.3, 1.0, 3.0] {
        for y0 in [0.0, 1e-6] {
            for eps in [1e-7, 2e-5, -4e-5] {
                let m = v2(4.5 + gap, y0);
                let d = v2(eps.cos(), eps.sin()) * 2.25;
                egos.push(Ego::from_ends(rg(m - d), rg(m + d)));
            }
        }
    }
    // Reference values and gradients from the oracle.
    let refs: Vec<(f64, [f64; 3])> = egos
        .iter()
        .map(|ego| {
            let (p1, p2) = ego.f64_ends();
            let v = segment_segment_oracle(p1, p2, q1, q2).value;
            let h = 1e-4;
            let mut gr = [0.0; 3];
            for (k, slot) in gr.iter_mut().enumerate() {
                let mut dd = [0.0; 3];
                dd[k] = h;
                let e = |s: f64| {
                    let (a, b) = ego.ends(ego.c.x + s * dd[0], ego.c.y + s * dd[1], ego.psi + s * dd[2]);
                    segment_segment_oracle(a, b, q1, q2).value
                };
                *slot = (8.0 * (e(1.0) - e(-1.0)) - (e(2.0) - e(-2.0))) / (12.0 * h);
            }
            (v, gr)
        })
        .collect();
    println!("tau      max value rel err   max gradient rel err");
    let mut chosen = (0.0, 0.0);
    for tau in [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2] {
        let (mut ev, mut eg) = (0.0f64, 0.0f64);
        for (ego, (v, gr)) in egos.iter().zip(&refs) {
            let (a, b) = ego.dual_ends();
            let r = interp(tau, a, b);
            ev = ev.max(rel(r.v, *v));
            let sc = gr.iter().map(|x| x.abs()).fold(1e-3, f64::max);
            for (a, b) in r.g.iter().zip(gr) {
                eg = eg.max((a - b).abs() / sc);
            }
        }
        println!("{tau:7.0e}  {ev:18.1e}  {eg:20.1e}");
        if tau == INTERP_TAU {
            chosen = (ev, eg);
        }
    }
    assert!(chosen.0 < 1e-12 && chosen.1 < 1e-8, "{chosen:?}");
}

/// Degenerate and contact configurations never produce NaN (value or Dual3 value): contact is
/// `+∞`, touching/crossing configurations are finite.
#[test]
fn contact_and_degenerate_configurations_are_never_nan() {
    let mut rng = Rng::new(8);
    for _ in 0..300 {
        let (a, b) = (point(&mut rng, 5.0), point(&mut rng, 5.0));
        let t = rng.range(0.0, 1.0);
        let m = a + (b - a) * t;
        let c = point(&mut rng, 5.0);
        let sub = (a + (b - a) * 0.2, a + (b - a) * 0.7);
        let ray = Ray::new(m, b - a);
        let ray_back = Ray::new(a, a - b);
        let line = Line { origin: m, dir: ray.dir };
        let others = [(a, b), (b, a), (a, c), (c, m), (m, c), sub, (b, b + (b - a)), (m, m)];
        for (q1, q2) in others {
            let v = segment_segment(a, b, q1, q2);
            let d: Dual3 = segment_segment(V2::cst(a), V2::cst(b), q1, q2);
            assert!(!v.is_nan() && !d.v.is_nan(), "{a:?} {b:?} {q1:?} {q2:?}");
            assert!(v >= 0.0, "negative {v} for {a:?} {b:?} {q1:?} {q2:?}");
        }
        let vals = [
            segment_ray(a, b, &ray, 1.0),
            segment_ray(a, b, &ray_back, 1.0),
            segment_ray(c, m, &ray, 1.0),
            segment_line(a, b, &line, 1.0),
            segment_line(c, m, &line, 1.0),
            point_segment(m, a, b),
            point_ray(m, &ray, 1.0),
            point_line(m, &line, 1.0),
        ];
        assert!(vals.iter().all(|v| !v.is_nan()), "{vals:?}");
        let rect_a = [a, b, b + (c - a), c];
        let rect_b = [m, c, b, a];
        assert!(!polygon_polygon(&rect_a, &rect_b).is_nan());
    }
    // The named contact cases.
    let (a, b) = (v2(0.0, 0.0), v2(4.0, 0.0));
    assert_contact(segment_segment(a, b, a, b));
    assert_contact(segment_segment(a, b, v2(1.0, 0.0), v2(2.0, 0.0)));
    assert!(segment_segment(a, b, v2(2.0, 0.0), v2(2.0, 1.0)).is_finite());
    assert!(segment_segment(a, b, v2(4.0, 0.0), v2(5.0, 0.0)).is_finite());
}

/// Measurement behind [`EPS_FORM_TAN`]: error of the *general* form for side-by-side pairs as
/// the relative angle shrinks (the ε-form, used below the threshold, stays at rounding level:
/// see `segment_segment_near_parallel_sweep`). Prints the table used in `docs/maths.md`.
#[test]
fn general_form_near_parallel_measurement() {
    use super::segment::ss_general;
    let g = 0.7f64;
    let rg = |p: V2| v2(g.cos() * p.x - g.sin() * p.y, g.sin() * p.x + g.cos() * p.y);
    let (q1, q2) = (rg(v2(-2.25, 0.0)), rg(v2(2.25, 0.0)));
    let e2 = (q2 - q1) * (1.0 / (q2 - q1).norm());
    let general = |p1: V2<Dual3>, p2: V2<Dual3>| -> Dual3 {
        let d = p2 - p1;
        let l1 = d.norm();
        let e1 = d.scale(Dual3::cst(1.0) / l1);
        let cr = e1.x * e2.y - e1.y * e2.x;
        ss_general(p1, p2, e1, l1, q1, q2, e2, 4.5, cr)
    };
    println!("eps      general: max value rel err   max gradient rel err   eps-form value");
    for eps in [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5] {
        let (mut ev, mut eg, mut ee) = (0.0f64, 0.0f64, 0.0f64);
        for (lat, along) in [(0.5, 0.3), (1.8, -1.0), (3.5, 2.0)] {
            let m = v2(along, lat);
            let d = v2(eps.cos(), eps.sin()) * 2.25;
            let ego = Ego::from_ends(rg(m - d), rg(m + d));
            let (p1, p2) = ego.f64_ends();
            let v = segment_segment_oracle(p1, p2, q1, q2).value;
            let (a, b) = ego.dual_ends();
            let r = general(a, b);
            ev = ev.max(rel(r.v, v));
            ee = ee.max(rel(segment_segment(p1, p2, q1, q2), v));
            let h = 1e-4;
            let sc = r.g.iter().map(|x| x.abs()).fold(1e-3, f64::max);
            for k in 0..3 {
                let mut dd = [0.0; 3];
                dd[k] = h;
                let e = |s: f64| {
                    let (a, b) = ego.ends(ego.c.x + s * dd[0], ego.c.y + s * dd[1], ego.psi + s * dd[2]);
                    segment_segment_oracle(a, b, q1, q2).value
                };
                let fd = (8.0 * (e(1.0) - e(-1.0)) - (e(2.0) - e(-2.0))) / (12.0 * h);
                eg = eg.max((r.g[k] - fd).abs() / sc);
            }
        }
        println!("{eps:7.0e}  {ev:27.1e}  {eg:21.1e}  {ee:14.1e}");
        if eps <= 1e-2 {
            assert!(ee < 1e-13, "segment_segment {ee:e} at {eps:e}");
        }
    }
}

/// Exact contact counts the charges `CONTACT_GAP` apart: finite, and above what a gap of a
/// micron gives (the ray's potential, of the finite-part convention, is the smallest: −ln 1e-9).
fn assert_contact(v: f64) {
    assert!(v.is_finite() && v > 20.0, "contact energy {v}");
}
