use super::*;
use crate::scene::{Boundary, Road, Side};

fn repo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub(crate) fn net(name: &str) -> Net {
    Net::from_file(&repo().join(format!("networks/{name}/{name}.net.xml"))).expect("network")
}

#[test]
fn reads_lanes_and_junctions() {
    let n = net("intersection");
    let l = n.lane("S2C_0").expect("lane S2C_0");
    assert_eq!((l.width, l.kind, l.edge.as_str(), l.index), (3.6, LaneKind::Normal, "S2C", 0));
    assert!(n.lanes.iter().any(|l| l.kind == LaneKind::Internal));
    let c = n.junctions.iter().find(|j| j.id == "C").expect("junction C");
    assert_eq!(c.kind, "traffic_light");
    assert_eq!(c.shape, vec![v2(7.2, 18.0), v2(14.4, 18.0), v2(14.4, 10.8), v2(7.2, 10.8)]);
    // errors name the file, the element and the attribute
    let bad = Net::from_xml(
        r#"<net><edge id="e"><lane id="e_0" index="0" speed="x" length="1" shape="0,0 1,0"/></edge></net>"#,
        Path::new("bad.net.xml"),
    )
    .expect_err("bad speed");
    let msg = bad.to_string();
    assert!(msg.contains("bad.net.xml") && msg.contains("e_0") && msg.contains("speed"), "{msg}");
    assert!(Net::from_xml("<net/>", Path::new("empty.net.xml")).is_err());
}

/// A gzipped network (`.net.xml.gz`, osmWebWizard's) reads as the plain one; a file that is
/// neither names itself.
#[test]
fn a_gzipped_network_reads_as_the_plain_one() {
    use std::io::Write;
    let plain = repo().join("networks/intersection/intersection.net.xml");
    let dir = std::env::temp_dir().join(format!("ecam-net-gz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let gz = dir.join("intersection.net.xml.gz");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(&std::fs::read(&plain).expect("network")).expect("compress");
    std::fs::write(&gz, enc.finish().expect("gzip")).expect("write");
    let bad = dir.join("binary.net.xml");
    std::fs::write(&bad, [0xff, 0xfe, 0x00]).expect("write");
    let (a, b, e) = (Net::from_file(&plain), Net::from_file(&gz), Net::from_file(&bad));
    std::fs::remove_dir_all(&dir).ok();
    let (a, b) = (a.expect("plain"), b.expect("gzipped"));
    assert_eq!((a.lanes, a.junctions, a.offset), (b.lanes, b.junctions, b.offset));
    let e = e.expect_err("not XML").to_string();
    assert!(e.contains("binary.net.xml"), "{e}");
}

/// A road is derived for SUMO's vehicle classes only: a misspelt one (which no lane allows, so
/// that every `disallow` list would let it pass) is an error naming it, not a road.
#[test]
fn the_road_of_an_unknown_vehicle_class_is_an_error() {
    let n = net("intersection");
    assert!(n.road("passenger", None).is_ok() && n.road("bus", None).is_ok());
    let msg = n.road("buss", None).expect_err("no such class").to_string();
    assert!(
        msg.contains("intersection.net.xml") && msg.contains("\"buss\"") && msg.contains("passenger"),
        "{msg}"
    );
}

fn seg_distance(p: V2, a: V2, b: V2) -> f64 {
    let ab = b - a;
    let t = if ab.norm2() > 0.0 {
        ((p - a).dot(ab) / ab.norm2()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Points along a boundary every `step` m with the off-road normal there, lines and rays cut to
/// the box `lo..hi`; points within `keep_off` m of an end, a ray's origin or a polyline bend of
/// more than 0.5 rad have no normal (no side check there).
pub(crate) fn samples(b: &Boundary, lo: V2, hi: V2, step: f64) -> Vec<(V2, Option<V2>)> {
    let inside = |p: V2| p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y;
    let mut out = samples_all(b, lo, hi, step);
    out.retain(|(p, _)| inside(*p));
    out
}

/// Whether `p` is beside a lane of the network (within its half width + 0.3 m, between its ends).
pub(crate) fn beside_a_lane(net: &Net, p: V2) -> bool {
    net.lanes.iter().filter(|l| l.allows("passenger")).any(|l| {
        l.shape.windows(2).any(|w| {
            let ab = w[1] - w[0];
            let t = (p - w[0]).dot(ab) / ab.norm2();
            (0.0..=1.0).contains(&t) && (ab.cross(p - w[0]) / ab.norm()).abs() <= 0.5 * l.width + 0.3
        })
    })
}

fn samples_all(b: &Boundary, lo: V2, hi: V2, step: f64) -> Vec<(V2, Option<V2>)> {
    let inside = |_p: V2| true;
    let along = |a: V2, d: V2, off: V2, t0: f64, t1: f64, out: &mut Vec<(V2, Option<V2>)>| {
        let k = ((t1 - t0) / step).ceil() as usize;
        for i in 0..=k {
            let t = t0 + (t1 - t0) * i as f64 / k.max(1) as f64;
            let p = a + d * t;
            if inside(p) {
                let far = t - t0 > 1.0 && t1 - t > 1.0;
                out.push((p, far.then_some(off)));
            }
        }
    };
    let mut out = vec![];
    let span = (hi - lo).norm() + 10.0;
    match b {
        Boundary::Line { a, b, offroad } => {
            let (a, b) = (v2(a[0], a[1]), v2(b[0], b[1]));
            let d = (b - a) * (1.0 / (b - a).norm());
            let off = if *offroad == Side::Left { d.perp() } else { -d.perp() };
            along(a, d, off, -span, span, &mut out);
        }
        Boundary::Corner { origin, dir1, dir2 } => {
            let o = v2(origin[0], origin[1]);
            let (d1, d2) = (v2(dir1[0], dir1[1]), v2(dir2[0], dir2[1]));
            let (d1, d2) = (d1 * (1.0 / d1.norm()), d2 * (1.0 / d2.norm()));
            // the block is between the rays: off-road towards the other ray
            for (d, other) in [(d1, d2), (d2, d1)] {
                let n = if d.perp().dot(other) > 0.0 { d.perp() } else { -d.perp() };
                along(o, d, n, 0.0, span, &mut out);
            }
        }
        Boundary::Polyline { points, offroad } => {
            let pts: Vec<V2> = points.iter().map(|p| v2(p[0], p[1])).collect();
            for (i, w) in pts.windows(2).enumerate() {
                let len = (w[1] - w[0]).norm();
                if len == 0.0 {
                    continue;
                }
                let d = (w[1] - w[0]) * (1.0 / len);
                let off = if *offroad == Side::Left { d.perp() } else { -d.perp() };
                let bend = |j: usize| {
                    j == 0 || j + 1 >= pts.len() || {
                        let (u, v) = (pts[j] - pts[j - 1], pts[j + 1] - pts[j]);
                        u.cross(v).atan2(u.dot(v)).abs() > 0.5
                    }
                };
                let k = (len / step).ceil() as usize;
                for s in 0..=k {
                    let t = len * s as f64 / k as f64;
                    let p = w[0] + d * t;
                    let near_end = (t < 1.0 && bend(i)) || (len - t < 1.0 && bend(i + 1));
                    out.push((p, (!near_end).then_some(off)));
                }
            }
        }
    }
    out
}

/// Distance from `p` to the nearest boundary of `road` (lines and rays cut to nothing).
pub(crate) fn distance_to(road: &Road, p: V2) -> f64 {
    road.boundaries
        .iter()
        .map(|b| match b {
            Boundary::Line { a, b, .. } => {
                let (a, b) = (v2(a[0], a[1]), v2(b[0], b[1]));
                ((b - a).cross(p - a) / (b - a).norm()).abs()
            }
            Boundary::Corner { origin, dir1, dir2 } => {
                let o = v2(origin[0], origin[1]);
                [dir1, dir2]
                    .iter()
                    .map(|d| {
                        let d = v2(d[0], d[1]);
                        seg_distance(p, o, o + d * (1e5 / d.norm()))
                    })
                    .fold(f64::INFINITY, f64::min)
            }
            Boundary::Polyline { points, .. } => points
                .windows(2)
                .map(|w| seg_distance(p, v2(w[0][0], w[0][1]), v2(w[1][0], w[1][1])))
                .fold(f64::INFINITY, f64::min),
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_derived_road_of_every_shipped_network_matches_its_road_toml() {
    for name in [
        "highway-3lane",
        "highway-2lane",
        "highway-merge",
        "intersection",
        "curved-road",
        "two-lane-two-way",
    ] {
        let n = net(name);
        let derived = n.road("passenger", None).expect("derived road");
        let shipped = Road::from_file(&repo().join(format!("networks/{name}/road.toml"))).expect("road.toml");
        let (lo, hi) = n.bounds();
        let (lo, hi) = (lo - v2(3.0, 3.0), hi + v2(3.0, 3.0));
        let near = |p: &V2| beside_a_lane(&n, *p);
        let mut worst: f64 = 0.0;
        // every shipped boundary is there (within 0.05 m), with the off-road side on the same side
        for (i, b) in shipped.boundaries.iter().enumerate() {
            let mut s = samples(b, lo, hi, 1.0);
            s.retain(|(p, _)| near(p));
            assert!(s.len() > 10, "{name}: boundary {i} has {} samples", s.len());
            for (p, off) in s {
                let d = distance_to(&derived, p);
                worst = worst.max(d);
                assert!(d <= 0.05, "{name}: shipped boundary {i} at {p:?} is {d:.3} m from the derived road");
                // the same side is off the road, 0.1 m to either side (twice the tolerance; not
                // where another shipped boundary is nearer, as in the gore's tip)
                if let Some(n) = off {
                    for q in [p + n * 0.1, p - n * 0.1].into_iter().filter(|q| distance_to(&shipped, *q) > 0.095) {
                        assert_eq!(
                            derived.on_road(q),
                            shipped.on_road(q),
                            "{name}: at {q:?} the derived and the shipped road disagree"
                        );
                    }
                }
            }
        }
        // and nothing more
        for (i, b) in derived.boundaries.iter().enumerate() {
            for (p, _) in samples(b, lo, hi, 1.0).into_iter().filter(|(p, _)| near(p)) {
                let d = distance_to(&shipped, p);
                worst = worst.max(d);
                assert!(
                    d <= 0.05,
                    "{name}: derived boundary {i} at {p:?} is {d:.3} m from every shipped boundary"
                );
            }
        }
        eprintln!(
            "{name}: {} derived boundaries, largest distance {worst:.4} m",
            derived.boundaries.len()
        );
    }
}

/// Whether `p` is on a lane the class may use (within its half width of the centre line,
/// between its ends) or inside a junction shape and no walking area: the drivable area,
/// computed independently of the derivation.
fn drivable(net: &Net, p: V2, shrink: f64) -> bool {
    let on_lane = net.lanes.iter().filter(|l| l.allows("passenger")).any(|l| {
        l.shape.windows(2).any(|w| {
            let ab = w[1] - w[0];
            if ab.norm2() == 0.0 {
                return false;
            }
            let t = (p - w[0]).dot(ab) / ab.norm2();
            (0.0..=1.0).contains(&t) && (ab.cross(p - w[0]) / ab.norm()).abs() <= 0.5 * l.width - shrink
        })
    });
    let inside = |poly: &[V2]| {
        let mut c = false;
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
                c = !c;
            }
        }
        c
    };
    let walking = net.lanes.iter().any(|l| l.kind == LaneKind::WalkingArea && inside(&l.shape));
    on_lane
        || (!walking
            && net
                .junctions
                .iter()
                .any(|j| j.kind != "dead_end" && j.shape.len() >= 3 && inside(&j.shape)))
}

/// On a generated network: no point of a drivable lane is off the road, and every point 0.2 m
/// outside the outer edges of the drivable lanes is.
fn check_generated(path: &Path) {
    let n = Net::from_file(path).expect("network");
    let road = n.road("passenger", None).expect("road");
    let (mut on, mut off) = (0, 0);
    let mut win = Road::default();
    for l in n.lanes.iter().filter(|l| l.allows("passenger")) {
        // the road near the lane (as the controller windows it), for speed
        let (lo, hi) = (
            l.shape.iter().fold(l.shape[0], |a, p| v2(a.x.min(p.x), a.y.min(p.y))),
            l.shape.iter().fold(l.shape[0], |a, p| v2(a.x.max(p.x), a.y.max(p.y))),
        );
        road.window_into((lo + hi) * 0.5, 0.5 * (hi - lo).norm() + 15.0, &mut win);
        let road = &win;
        for w in l.shape.windows(2) {
            let ab = w[1] - w[0];
            let len = ab.norm();
            if len < 1e-6 {
                continue;
            }
            let (d, nl) = (ab * (1.0 / len), ab.perp() * (1.0 / len));
            let k = (len / 2.0).ceil() as usize;
            for i in 0..=k {
                let c = w[0] + d * (len * i as f64 / k as f64);
                // the lane: its centre line and 0.1 m inside its borders (the line charges follow the
                // outline to 0.05 m, POLYLINE_TOLERANCE)
                // (inside a junction its shape is the road: of an internal lane only the centre line)
                let sides: &[f64] = if l.kind == LaneKind::Normal { &[-1.0, 0.0, 1.0] } else { &[0.0] };
                for &s in sides {
                    let p = c + nl * (s * (0.5 * l.width - 0.1));
                    assert!(road.on_road(p), "{}: lane {} at {p:?} is off the road", path.display(), l.id);
                    on += 1;
                }
                // 0.2 m outside its borders, where no other drivable lane or junction is
                if l.kind == LaneKind::Normal && i > 0 && i < k {
                    for s in [-1.0, 1.0] {
                        let p = c + nl * (s * (0.5 * l.width + 0.2));
                        if !drivable(&n, p, -0.05) {
                            assert!(
                                !road.on_road(p),
                                "{}: {p:?}, 0.2 m outside lane {}, is on the road",
                                path.display(),
                                l.id
                            );
                            off += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(on > 1000 && off > 300, "{on} points on lanes, {off} outside");
    eprintln!(
        "{}: {} boundaries, {on} lane points on the road, {off} points outside off it",
        path.display(),
        road.boundaries.len()
    );
}

#[test]
fn generated_grid_and_spider_networks() {
    for name in ["arterial-grid", "spider"] {
        check_generated(&repo().join(format!("networks/{name}/{name}.net.xml")));
    }
}
