use super::*;
use crate::ad::Dual3;

pub(crate) fn highway_2lane() -> Road {
    Road::new(
        "test-2lane",
        vec![
            Boundary::Line {
                a: [0.0, 0.0],
                b: [100.0, 0.0],
                offroad: Side::Right,
            },
            Boundary::Line {
                a: [0.0, 7.2],
                b: [100.0, 7.2],
                offroad: Side::Left,
            },
        ],
    )
    .expect("valid road")
}

fn obstacles() -> Vec<[V2; 4]> {
    vec![
        Obb::new(Pose::new(19.5, 5.4, 0.0), 4.5, 1.8).corners(),
        Obb::new(Pose::new(6.0, 1.8, 0.1), 4.5, 1.8).corners(),
    ]
}

#[test]
fn stage_energy_gradient_matches_finite_differences() {
    let scene = Scene {
        body: EgoBody::default(),
        charges: ChargeParams::default(),
        road: highway_2lane(),
    };
    let obs = obstacles();
    let w = [1.0, 1.0];
    let f = |x: f64, y: f64, p: f64| scene.eval(Pose::new(x, y, p), &obs, &w).energy;
    for (x, y, p) in [(4.0, 5.4, 0.0), (9.0, 4.9, 0.2), (12.0, 3.0, -0.4)] {
        let d = scene.eval(Pose::new(Dual3::var(x, 0), Dual3::var(y, 1), Dual3::var(p, 2)), &obs, &w);
        assert!((d.energy.v - f(x, y, p)).abs() < 1e-12 * (1.0 + d.energy.v.abs()));
        let h = 1e-6;
        let fd = [
            (f(x + h, y, p) - f(x - h, y, p)) / (2.0 * h),
            (f(x, y + h, p) - f(x, y - h, p)) / (2.0 * h),
            (f(x, y, p + h) - f(x, y, p - h)) / (2.0 * h),
        ];
        for (i, (g, f)) in d.energy.g.iter().zip(&fd).enumerate() {
            let tol = 1e-5 * (1.0 + f.abs());
            assert!((g - f).abs() < tol, "pose ({x},{y},{p}) component {i}: AD {g} vs FD {f}");
        }
    }
}

#[test]
fn a_centred_ego_feels_no_lateral_road_force() {
    let scene = Scene {
        body: EgoBody {
            driver_seat: [0.4, 0.0],
            ..EgoBody::default()
        },
        charges: ChargeParams::default(),
        road: highway_2lane(),
    };
    let d = scene.eval(Pose::new(Dual3::var(10.0, 0), Dual3::var(3.6, 1), Dual3::var(0.0, 2)), &[], &[]);
    assert!(d.energy.g[1].abs() < 1e-9, "{:?}", d.energy.g);
    assert!(d.energy.g[0].abs() < 1e-9, "an infinite straight road has no longitudinal force");
    // off-centre towards the left edge: pushed back to the right (dE/dY > 0)
    let d = scene.eval(Pose::new(Dual3::var(10.0, 0), Dual3::var(5.0, 1), Dual3::var(0.0, 2)), &[], &[]);
    assert!(d.energy.g[1] > 0.0);
}

#[test]
fn penalty_is_zero_when_clear_and_positive_in_collision() {
    let scene = Scene {
        body: EgoBody::default(),
        charges: ChargeParams::default(),
        road: highway_2lane(),
    };
    let obs = obstacles();
    let w = [1.0, 1.0];
    let clear = scene.eval(Pose::new(4.0, 5.4, 0.0), &obs, &w);
    assert_eq!(clear.penalty, 0.0);
    assert!(clear.max_penetration < 0.0);
    let hit = scene.eval(Pose::new(16.0, 5.4, 0.0), &obs, &w);
    assert!(hit.penalty > 0.0 && (hit.max_penetration - 1.0).abs() < 1e-9, "{hit:?}");
    let off = scene.eval(Pose::new(40.0, 6.8, 0.0), &obs, &w);
    assert!((off.max_penetration - (6.8 + 0.9 - 7.2)).abs() < 1e-9, "{off:?}");
}

/// A corner block: off-road east of X = 14.4 and south of Y = 10.8.
fn corner_road() -> Road {
    Road::new(
        "corner",
        vec![Boundary::Corner {
            origin: [14.4, 10.8],
            dir1: [0.0, -1.0],
            dir2: [1.0, 0.0],
        }],
    )
    .expect("valid corner")
}

#[test]
fn corner_blocks_are_off_road_and_repel() {
    let road = corner_road();
    assert!(!road.on_road(v2(16.0, 9.0)));
    assert!(road.on_road(v2(12.0, 9.0)));
    assert!(road.on_road(v2(16.0, 12.0)));
    let scene = Scene {
        body: EgoBody::default(),
        charges: ChargeParams::default(),
        road,
    };
    // approaching the block from the west: pushed west (dE/dX > 0 means energy grows eastwards)
    let d = scene.eval(
        Pose::new(Dual3::var(11.0, 0), Dual3::var(8.0, 1), Dual3::var(std::f64::consts::FRAC_PI_2, 2)),
        &[],
        &[],
    );
    assert!(d.energy.g[0] > 0.0, "{:?}", d.energy.g);
    let hit = scene.eval(Pose::new(14.6, 9.0, std::f64::consts::FRAC_PI_2), &[], &[]);
    assert!(hit.max_penetration > 0.0);
}

#[test]
fn driver_zone_is_inside_the_body_around_the_seat() {
    let b = EgoBody::default();
    let pose = Pose::new(1.0, 2.0, 0.3);
    let z = b.driver_zone(pose);
    let body = b.obb(pose).corners();
    let inside = crate::geometry::obb::clip_convex(&z, &body);
    assert!((crate::geometry::obb::area(&inside) - crate::geometry::obb::area(&z)).abs() < 1e-9);
    let seat = pose.to_world(v2(b.driver_seat[0], b.driver_seat[1]));
    assert!(crate::geometry::obb::overlaps(
        &z,
        &[seat, seat + v2(1e-3, 0.0), seat + v2(1e-3, 1e-3), seat + v2(0.0, 1e-3)]
    ));
}

#[test]
fn protection_raises_the_energy_near_the_driver_side() {
    // an obstacle on the ego's left (driver side) costs more with Q > 0 than the same obstacle
    // mirrored to the right
    let c = ChargeParams {
        q_driver: 3.0,
        ..ChargeParams::default()
    };
    let scene = Scene {
        body: EgoBody::default(),
        charges: c,
        road: Road::default(),
    };
    let left = [Obb::new(Pose::new(0.0, 2.6, 0.0), 4.5, 1.8).corners()];
    let right = [Obb::new(Pose::new(0.0, -2.6, 0.0), 4.5, 1.8).corners()];
    let el = scene.eval(Pose::new(0.0, 0.0, 0.0), &left, &[1.0]).energy;
    let er = scene.eval(Pose::new(0.0, 0.0, 0.0), &right, &[1.0]).energy;
    assert!(el > er, "{el} vs {er}");
}

#[test]
fn polylines_are_simplified_within_tolerance_and_windowed() {
    // a quarter circle of radius 40 sampled every ~0.5 m
    let pts: Vec<[f64; 2]> = (0..=125)
        .map(|i| {
            let a = std::f64::consts::FRAC_PI_2 * i as f64 / 125.0;
            [40.0 * a.sin(), 40.0 - 40.0 * a.cos()]
        })
        .collect();
    let road = Road::new(
        "arc",
        vec![Boundary::Polyline {
            points: pts.clone(),
            offroad: Side::Right,
        }],
    )
    .expect("road");
    let n = road.polyline_segments();
    assert!(n < 40 && n > 5, "{n} segments");
    // every original point is within the tolerance of the simplified polyline
    let mut win = Road::default();
    road.window_into(v2(0.0, 0.0), 1e9, &mut win);
    assert_eq!(win.polyline_segments(), n);
    road.window_into(v2(0.0, 0.0), 10.0, &mut win);
    let k = win.polyline_segments();
    assert!(k >= 1 && k < n / 2, "window kept {k} of {n}");
    // on-road/off-road agrees with the true circle away from it
    assert!(road.on_road(v2(20.0, 20.0)) != road.on_road(v2(35.0, 5.0)));
}

/// A road departure names the boundary crossed, on the full road and on the window of it that
/// the controller's predicted contacts use (a window keeps no boundary records, only the
/// prepared geometry: its departures were all reported as boundary 0).
#[test]
fn a_road_departure_names_its_boundary_also_on_a_window() {
    let polyline = |y: f64, offroad| Boundary::Polyline {
        points: (0..=40).map(|i| [i as f64 * 2.5, y]).collect(),
        offroad,
    };
    let road = Road::new("two curbs", vec![polyline(0.0, Side::Right), polyline(7.0, Side::Left)]).expect("road");
    let mut win = Road::default();
    road.window_into(v2(50.0, 3.5), 30.0, &mut win);
    let body = EgoBody::default();
    for (y, want) in [(0.3, Some(0)), (6.7, Some(1)), (3.5, None)] {
        let pose = Pose::new(50.0, y, 0.0);
        for r in [&road, &win] {
            let got = ego_contact(&body, pose, std::iter::empty(), r).map(|c| c.with);
            assert_eq!(got, want.map(Touched::Road), "y = {y}");
        }
    }
}

#[test]
fn the_driver_zone_penalty_applies_only_to_overlaps_reaching_the_driver() {
    let mk = |dp: f64, q: f64| Scene {
        body: EgoBody::default(),
        charges: ChargeParams {
            q_driver: q,
            driver_penalty: dp,
            ..ChargeParams::default()
        },
        road: Road::default(),
    };
    // an obstacle overlapping the ego's front-left corner (the driver's side) …
    let left = [Obb::new(Pose::new(2.5, 1.5, 0.0), 4.5, 1.8).corners()];
    // … and one overlapping the rear-right corner, away from the driver
    let right = [Obb::new(Pose::new(-2.5, -1.5, 0.0), 4.5, 1.8).corners()];
    let at = Pose::new(0.0, 0.0, 0.0);
    let base_l = mk(0.0, 3.0).eval(at, &left, &[1.0]).penalty;
    let with_l = mk(100.0, 3.0).eval(at, &left, &[1.0]).penalty;
    assert!(with_l > base_l, "{with_l} vs {base_l}");
    assert_eq!(
        mk(100.0, 0.0).eval(at, &left, &[1.0]).penalty,
        mk(0.0, 0.0).eval(at, &left, &[1.0]).penalty
    );
    assert_eq!(
        mk(100.0, 3.0).eval(at, &right, &[1.0]).penalty,
        mk(0.0, 3.0).eval(at, &right, &[1.0]).penalty
    );
}

/// A rounded curb drawn as a polyline: the block x ≥ 10, y ≤ 0 with its corner (10, 0) rounded
/// at radius 5 (a quarter circle about (15, −5), 48 chords), north along x = 10, then east along
/// y = 0. `offroad` = right: the block is off the road; left: the block is the road.
fn rounded_curb(offroad: Side) -> (Road, Vec<V2>) {
    let mut pts = vec![[10.0, -100.0], [10.0, -5.0]];
    for i in 1..48 {
        let a = std::f64::consts::PI - std::f64::consts::FRAC_PI_2 * i as f64 / 48.0;
        pts.push([15.0 + 5.0 * a.cos(), -5.0 + 5.0 * a.sin()]);
    }
    pts.extend([[15.0, 0.0], [100.0, 0.0]]);
    let road = Road::new("rounded curb", vec![Boundary::Polyline { points: pts, offroad }]).expect("road");
    // the block as the road sees it: the simplified polyline closed by the far corner
    let mut block: Vec<V2> = road.prepared_polyline_points(0);
    block.push(v2(100.0, -100.0));
    block.reverse(); // counter-clockwise
    (road, block)
}

#[test]
fn polyline_curbs_off_road_and_depth_agree_with_the_exact_overlap() {
    let body = EgoBody::default();
    let c = ChargeParams::default();
    for offroad in [Side::Right, Side::Left] {
        let (road, block) = rounded_curb(offroad);
        assert!(crate::geometry::obb::area(&block) > 0.0);
        // the exact answer: the block is convex, so the ego overlaps it iff the clip is non-empty,
        // and the ego lies inside it iff all corners do
        let exact = |ego: &[V2; 4]| -> Option<bool> {
            let inside = crate::geometry::obb::area(&crate::geometry::obb::clip_convex(ego, &block));
            let off = match offroad {
                Side::Right => inside,
                Side::Left => body.length * body.width - inside,
            };
            // grazing contacts (below 1e-6 m²) are left out of the comparison
            if off < 1e-12 {
                Some(false)
            } else if off > 1e-6 {
                Some(true)
            } else {
                None
            }
        };
        let mut seed = 0x2545f4914f6cdd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut hits, mut clear) = (0, 0);
        for _ in 0..20_000 {
            let pose = Pose::new(3.0 + 17.0 * next(), -12.0 + 17.0 * next(), 2.0 * std::f64::consts::PI * next());
            let ego = body.obb(pose).corners();
            let seat = pose.to_world(v2(body.driver_seat[0], body.driver_seat[1]));
            let (_, pen, depth) = road.eval(&ego, seat, &c);
            let regions = road.offroad_regions(&ego);
            // one rule: the MPC's depth and the closed loop's check agree on every pose
            assert_eq!(depth > 0.0, !regions.is_empty(), "{pose:?}: depth {depth}");
            assert_eq!(pen > 0.0, depth > 0.0);
            if let Some(want) = exact(&ego) {
                assert_eq!(!regions.is_empty(), want, "{offroad:?} {pose:?}: depth {depth}");
                if want {
                    hits += 1;
                } else {
                    clear += 1;
                }
            }
        }
        assert!(hits > 1000 && clear > 1000, "{hits} hits, {clear} clear");
    }
    // the reported case: an ego on the road, its side 0.76 m from the arc, is on the road
    let (road, _) = rounded_curb(Side::Right);
    let centre = v2(15.0, -5.0) + v2(-1.0, 1.0) * ((5.0 + 0.76 + 0.9) / 2f64.sqrt());
    let ego = body.obb(Pose::new(centre.x, centre.y, std::f64::consts::FRAC_PI_4)).corners();
    assert!(road.offroad_regions(&ego).is_empty());
    // and an ego whose side touches the arc between its corners is off the road
    let centre = v2(15.0, -5.0) + v2(-1.0, 1.0) * ((5.0 + 0.9 - 0.1) / 2f64.sqrt());
    let ego = body.obb(Pose::new(centre.x, centre.y, std::f64::consts::FRAC_PI_4)).corners();
    assert!(ego.iter().all(|p| road.on_road(*p)), "no corner is off the road");
    assert!(!road.offroad_regions(&ego).is_empty());
}

#[test]
fn a_polyline_says_nothing_beyond_its_ends() {
    let road = Road::new(
        "stub",
        vec![Boundary::Polyline {
            points: vec![[0.0, 0.0], [10.0, 0.0]],
            offroad: Side::Right,
        }],
    )
    .expect("road");
    assert!(!road.on_road(v2(5.0, -0.5)));
    assert!(road.on_road(v2(5.0, 0.5)));
    assert!(road.on_road(v2(-1.0, -0.5)) && road.on_road(v2(11.0, -0.5)));
}

/// `n` egos at the poses `pose` draws, each moved 8 times rigidly (turned by up to 0.5 rad,
/// its farthest-moving point by less than the clearance): off the road the clearance is 0, and
/// a moved ego is still on the road. How many were clear (clearance > 0) and how many off.
fn moved_within_clearance(road: &Road, n: usize, rng: &mut crate::rng::Rng, pose: impl Fn(&mut crate::rng::Rng) -> Pose) -> (usize, usize) {
    let body = EgoBody::default();
    let (mut clear, mut off) = (0, 0);
    for _ in 0..n {
        let pose = pose(rng);
        let ego = body.obb(pose).corners();
        let c = road.clearance(&ego);
        if !road.offroad_regions(&ego).is_empty() {
            assert_eq!(c, 0.0, "{}: off the road at {pose:?}", road.name);
            off += 1;
            continue;
        }
        if c <= 0.0 {
            continue;
        }
        clear += 1;
        for _ in 0..8 {
            let (dpsi, dir) = (rng.range(-0.5, 0.5), rng.range(-3.2, 3.2));
            let turned = body.obb(Pose::new(pose.x, pose.y, pose.psi + dpsi)).corners();
            let spin = ego.iter().zip(&turned).map(|(a, b)| (*b - *a).norm()).fold(0.0, f64::max);
            if spin >= 0.999 * c {
                continue;
            }
            let shift = (0.999 * c - spin) * rng.range(0.5, 1.0);
            let moved = body
                .obb(Pose::new(pose.x + shift * dir.cos(), pose.y + shift * dir.sin(), pose.psi + dpsi))
                .corners();
            assert!(
                road.offroad_regions(&moved).is_empty(),
                "{}: {pose:?} moved within its clearance {c} left the road",
                road.name
            );
        }
    }
    (clear, off)
}

/// `Road::clearance` is what the contact locator relies on: an ego moved by less than it (no
/// point farther) is still on the road; it is 0 once off the road. Lines and a corner.
#[test]
fn clearance_is_a_distance_the_ego_can_move_and_stay_on_the_road() {
    let mut boundaries = highway_2lane().boundaries;
    boundaries.push(Boundary::Corner {
        origin: [40.0, 3.6],
        dir1: [0.0, -1.0],
        dir2: [1.0, 0.0],
    });
    let road = Road::new("lines and a corner", boundaries).expect("valid road");
    let mut rng = crate::rng::Rng::new(3);
    let (clear, off) = moved_within_clearance(&road, 3000, &mut rng, |r| {
        Pose::new(r.range(20.0, 60.0), r.range(-1.0, 8.2), r.range(-1.0, 1.0))
    });
    assert!(clear > 500 && off > 200, "{clear} clear, {off} off the road");
}

/// The same for polylines: the curved road's edges, an open stub (its ends within reach), a
/// zigzag curb with corners both ways, and a closed island; poses all around them.
#[test]
fn a_polylines_clearance_is_a_distance_the_ego_can_move_and_stay_on_the_road() {
    let curved =
        Road::from_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../networks/curved-road/road.toml")).expect("curved road");
    let polyline = |points: Vec<[f64; 2]>, offroad| Boundary::Polyline { points, offroad };
    let stub_and_zigzag = Road::new(
        "stub and zigzag",
        vec![
            polyline(vec![[0.0, 0.0], [10.0, 0.0]], Side::Right),
            polyline(
                vec![[-10.0, 8.0], [0.0, 8.0], [3.0, 11.0], [6.0, 8.0], [9.0, 12.0], [20.0, 12.0]],
                Side::Left,
            ),
        ],
    )
    .expect("stub and zigzag");
    let island = Road::new(
        "island",
        vec![polyline(
            vec![[0.0, 0.0], [8.0, 0.0], [8.0, 4.0], [0.0, 4.0], [0.0, 0.0]],
            Side::Left,
        )],
    )
    .expect("island");
    let mut rng = crate::rng::Rng::new(5);
    for (road, (x0, x1), (y0, y1)) in [
        (curved, (-30.0, 20.0), (-1.0, 9.0)),
        (stub_and_zigzag, (-5.0, 15.0), (-2.0, 10.0)),
        (island, (-6.0, 14.0), (-6.0, 10.0)),
    ] {
        let (clear, off) = moved_within_clearance(&road, 6000, &mut rng, |r| {
            Pose::new(r.range(x0, x1), r.range(y0, y1), r.range(-3.2, 3.2))
        });
        assert!(clear > 150 && off > 100, "{}: {clear} clear, {off} off the road", road.name);
    }
}

/// The line search evaluates a trial plan with `f64` or with `Dual3` and compares the merits:
/// the two evaluations of a stage must give bitwise the same value, penalty and depth (lines,
/// a corner and a polyline road; obstacles with and without the driver's charge; clear,
/// touching and overlapping poses).
#[test]
fn dual_and_f64_evaluations_have_bitwise_the_same_value() {
    let roads = [highway_2lane(), corner_road(), rounded_curb(Side::Right).0];
    let obs = obstacles();
    let mut rng = crate::rng::Rng::new(11);
    let mut compared = 0;
    for road in roads {
        for q_driver in [0.0, 3.0] {
            let scene = Scene {
                body: EgoBody::default(),
                charges: ChargeParams {
                    q_driver,
                    ..ChargeParams::default()
                },
                road: road.clone(),
            };
            for _ in 0..300 {
                let (x, y, p) = (rng.range(0.0, 30.0), rng.range(-3.0, 10.0), rng.range(-3.2, 3.2));
                let w = [rng.range(0.0, 2.0), 1.0];
                let f = scene.eval(Pose::new(x, y, p), &obs, &w);
                let d = scene.eval(Pose::new(Dual3::var(x, 0), Dual3::var(y, 1), Dual3::var(p, 2)), &obs, &w);
                let pose = (x, y, p);
                assert_eq!(f.energy.to_bits(), d.energy.v.to_bits(), "energy at {pose:?}");
                assert_eq!(f.penalty.to_bits(), d.penalty.v.to_bits(), "penalty at {pose:?}");
                assert_eq!(f.penalty_road.to_bits(), d.penalty_road.v.to_bits(), "road penalty at {pose:?}");
                assert_eq!(f.max_penetration.to_bits(), d.max_penetration.to_bits(), "depth at {pose:?}");
                compared += usize::from(f.penalty > 0.0);
            }
        }
    }
    assert!(compared > 100, "only {compared} overlapping poses");
}

/// Two obstacles touched at once, one at the rear corner and one beside the driver's seat:
/// the driver zone is hit whichever of them comes first in the list.
#[test]
fn a_driver_zone_contact_is_found_whatever_the_obstacles_order() {
    let body = EgoBody::default();
    let pose = Pose::new(0.0, 0.0, 0.0);
    let rear = crate::geometry::Obb::new(Pose::new(-2.6, -1.2, 0.0), 1.0, 1.0).corners();
    let seat = crate::geometry::Obb::new(Pose::new(0.4, 1.3, 0.0), 1.0, 1.0).corners();
    for (obstacles, at) in [([rear, seat], 1), ([seat, rear], 0)] {
        let c = ego_contact(&body, pose, obstacles, &Road::default()).expect("both overlap");
        assert_eq!((c.with, c.driver_zone), (Touched::Obstacle(at), true));
    }
    let c = ego_contact(&body, pose, [rear], &Road::default()).expect("overlaps");
    assert!(!c.driver_zone, "the rear corner is off the driver zone");
}
