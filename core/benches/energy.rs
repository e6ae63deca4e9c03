//! Line-charge energy kernels: closed forms vs the paper's Gauss–Legendre route.
//!
//! `cargo bench -p ecam-core --bench energy`. After the criterion runs, a plain timing loop
//! prints the closed form / 32-point GL speed ratio and their relative difference for each
//! configuration, and polygon_polygon vs 16 separate segment_segment calls.

use criterion::Criterion;
use ecam_core::charge::quad::segment_segment_gl;
use ecam_core::charge::{point_segment, polygon_polygon, segment_line, segment_segment};
use ecam_core::geometry::{v2, Line, V2};
use ecam_core::{Dual3, Real};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Ego end points `c + R(ψ)·(±half, 0)` as dual numbers in (X, Y, ψ).
fn ego_side(c: V2, psi: f64, half: f64, lat: f64) -> (V2<Dual3>, V2<Dual3>) {
    let (x, y, p) = (Dual3::var(c.x, 0), Dual3::var(c.y, 1), Dual3::var(psi, 2));
    let (s, co) = (p.sin(), p.cos());
    let tr = |lx: f64, ly: f64| V2 {
        x: x + co * lx - s * ly,
        y: y + s * lx + co * ly,
    };
    (tr(-half, lat), tr(half, lat))
}

fn ego_rect(c: V2, psi: f64) -> [V2<Dual3>; 4] {
    let (x, y, p) = (Dual3::var(c.x, 0), Dual3::var(c.y, 1), Dual3::var(psi, 2));
    let (s, co) = (p.sin(), p.cos());
    [(2.25, 0.9), (-2.25, 0.9), (-2.25, -0.9), (2.25, -0.9)].map(|(lx, ly)| V2 {
        x: x + co * lx - s * ly,
        y: y + s * lx + co * ly,
    })
}

fn rect(c: V2, psi: f64) -> [V2; 4] {
    let (s, co) = psi.sin_cos();
    [(2.25, 0.9), (-2.25, 0.9), (-2.25, -0.9), (2.25, -0.9)].map(|(lx, ly)| v2(c.x + co * lx - s * ly, c.y + s * lx + co * ly))
}

fn sum16(ego: &[V2<Dual3>; 4], other: &[V2; 4]) -> Dual3 {
    let mut acc = Dual3::default();
    for i in 0..4 {
        for j in 0..4 {
            acc += segment_segment(ego[i], ego[(i + 1) % 4], other[j], other[(j + 1) % 4]);
        }
    }
    acc
}

struct Config {
    name: &'static str,
    p: (V2<Dual3>, V2<Dual3>),
    q: (V2, V2),
}

fn configs() -> Vec<Config> {
    vec![
        Config {
            name: "generic",
            p: ego_side(v2(1.0, 2.5), 0.6, 2.25, 0.0),
            q: (v2(-2.0, 0.0), v2(2.5, 0.3)),
        },
        Config {
            // Side-by-side cars 1.8 m apart, headings 1e-4 rad apart (ε-form route).
            name: "near-parallel side by side",
            p: ego_side(v2(0.4, 1.8), 1e-4, 2.25, 0.0),
            q: (v2(-2.25, 0.0), v2(2.25, 0.0)),
        },
        Config {
            // Left sides of two cars in one lane, 3 m gap, 1e-4 rad apart (interpolation route).
            name: "near-collinear, car ahead",
            p: ego_side(v2(7.5, 0.0), 1e-4, 2.25, 0.0),
            q: (v2(-2.25, 0.0), v2(2.25, 0.0)),
        },
    ]
}

fn time_ns(mut f: impl FnMut(), min: Duration) -> f64 {
    for _ in 0..1000 {
        f();
    }
    let mut n = 1000u64;
    loop {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        let el = t.elapsed();
        if el >= min {
            return el.as_nanos() as f64 / n as f64;
        }
        n *= 2;
    }
}

fn benches(c: &mut Criterion) {
    for cf in configs() {
        let (p1, p2) = cf.p;
        let (q1, q2) = cf.q;
        let mut g = c.benchmark_group(format!("segment_segment/{}", cf.name));
        g.bench_function("closed form (Dual3)", |b| {
            b.iter(|| segment_segment(black_box(p1), black_box(p2), black_box(q1), black_box(q2)))
        });
        g.bench_function("32-pt GL (Dual3)", |b| {
            b.iter(|| segment_segment_gl(black_box(p1), black_box(p2), q1, q2, black_box(32)))
        });
        let (f1, f2) = (p1.val(), p2.val());
        g.bench_function("closed form (f64)", |b| {
            b.iter(|| segment_segment(black_box(f1), black_box(f2), black_box(q1), black_box(q2)))
        });
        g.bench_function("32-pt GL (f64)", |b| {
            b.iter(|| segment_segment_gl(black_box(f1), black_box(f2), q1, q2, black_box(32)))
        });
        g.finish();
    }
    let other = rect(v2(0.0, 0.0), 0.0);
    for (name, ego) in [
        ("generic", ego_rect(v2(3.0, 3.5), 0.7)),
        ("aligned beside", ego_rect(v2(1.0, 3.5), 1e-4)),
    ] {
        let mut g = c.benchmark_group(format!("polygon/{name}"));
        g.bench_function("polygon_polygon (Dual3)", |b| {
            b.iter(|| polygon_polygon(black_box(&ego), black_box(&other)))
        });
        g.bench_function("16 x segment_segment (Dual3)", |b| {
            b.iter(|| sum16(black_box(&ego), black_box(&other)))
        });
        g.finish();
    }
    let (p1, p2) = ego_side(v2(1.0, 2.5), 0.6, 2.25, 0.0);
    let line = Line::through(v2(-10.0, -1.5), v2(10.0, -1.4));
    let mut g = c.benchmark_group("point and line");
    g.bench_function("point_segment (Dual3)", |b| {
        b.iter(|| point_segment(black_box(p1), v2(-2.0, 0.0), v2(2.5, 0.3)))
    });
    g.bench_function("segment_line (Dual3)", |b| {
        b.iter(|| segment_line(black_box(p1), black_box(p2), black_box(&line), 3.0))
    });
    g.finish();
}

fn report() {
    let min = Duration::from_millis(300);
    println!("\n=== energy kernels: closed form vs 32-point Gauss-Legendre (Dual3, value+gradient) ===");
    for cf in configs() {
        let (p1, p2) = cf.p;
        let (q1, q2) = cf.q;
        let exact = segment_segment(p1, p2, q1, q2);
        let gl = segment_segment_gl(p1, p2, q1, q2, 32);
        let t_cf = time_ns(
            || {
                black_box(segment_segment(black_box(p1), black_box(p2), q1, q2));
            },
            min,
        );
        let t_gl = time_ns(
            || {
                black_box(segment_segment_gl(black_box(p1), black_box(p2), q1, q2, 32));
            },
            min,
        );
        let rd = (gl.v - exact.v).abs() / exact.v.abs();
        let gn = exact.g.iter().map(|x| x * x).sum::<f64>().sqrt();
        let rg = exact.g.iter().zip(gl.g).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt() / gn;
        println!(
            "{:28} closed form {:7.1} ns, 32-pt GL {:7.1} ns: ratio {:5.1}x; rel. diff value {:.1e}, gradient {:.1e}",
            cf.name,
            t_cf,
            t_gl,
            t_gl / t_cf,
            rd,
            rg
        );
    }
    let other = rect(v2(0.0, 0.0), 0.0);
    for (name, ego) in [
        ("generic", ego_rect(v2(3.0, 3.5), 0.7)),
        ("aligned beside", ego_rect(v2(1.0, 3.5), 1e-4)),
    ] {
        let a = polygon_polygon(&ego, &other);
        let b = sum16(&ego, &other);
        let t_p = time_ns(
            || {
                black_box(polygon_polygon(black_box(&ego), &other));
            },
            min,
        );
        let t_s = time_ns(
            || {
                black_box(sum16(black_box(&ego), &other));
            },
            min,
        );
        println!(
            "polygon_polygon {:14} {:7.1} ns vs 16 x segment_segment {:7.1} ns: ratio {:4.2}x; rel. diff {:.1e}",
            name,
            t_p,
            t_s,
            t_s / t_p,
            (a.v - b.v).abs() / b.v.abs()
        );
    }
    let (p1, p2) = ego_side(v2(1.0, 2.5), 0.6, 2.25, 0.0);
    let line = Line::through(v2(-10.0, -1.5), v2(10.0, -1.4));
    let t_ps = time_ns(
        || {
            black_box(point_segment(black_box(p1), v2(-2.0, 0.0), v2(2.5, 0.3)));
        },
        min,
    );
    let t_sl = time_ns(
        || {
            black_box(segment_line(black_box(p1), black_box(p2), &line, 3.0));
        },
        min,
    );
    println!("point_segment (Dual3) {t_ps:.1} ns/call; segment_line (Dual3) {t_sl:.1} ns/call");
}

fn main() {
    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .configure_from_args();
    benches(&mut c);
    c.final_summary();
    report();
}
