//! Handing an ego back to SUMO: once the threat is over, a tracking controller in the bridge
//! steers it to the centre of a nearby lane, of its route if one is near, else of any road
//! (pure pursuit on the lane's centre line), at a safe speed (the lane's limit, lower behind a
//! slower vehicle), and the ego is returned to SUMO when it is on that lane's centre, heading
//! along it.

use ecam_core::geometry::{v2, V2};
use ecam_core::model::{AnyModel, VehicleModel, NU};
use ecam_core::scene::sumo_net::{LaneKind, Net, NetLane};
use ecam_core::scene::Obstacle;

/// Returned to SUMO within this distance of the lane centre (m) ...
pub const RELEASE_LATERAL: f64 = 0.3;
/// ... and this heading error (rad).
pub const RELEASE_HEADING: f64 = 0.1;
/// The gap kept to a vehicle ahead at standstill (m), and the deceleration the safe speed
/// allows for (m/s², less than [`DECEL`]): at that speed the ego can stop behind it.
const STANDSTILL_GAP: f64 = 3.0;
const SAFE_DECEL: f64 = 3.0;
/// Gentle braking and acceleration while returning (m/s²).
const ACCEL: f64 = 2.0;
const DECEL: f64 = -4.0;

/// The lane an ego returns to.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    pub lane: String,
    pub edge: String,
    /// Centre line, continued along the next edges of the route.
    pub path: Vec<V2>,
    pub speed_limit: f64,
    /// Whether the lane's edge is on the ego's route (else SUMO routes it back from there).
    pub on_route: bool,
}

/// Where an ego is relative to a path: lateral offset (m, left positive) and heading error (rad).
pub fn offset(path: &[V2], p: V2, psi: f64) -> (f64, f64, usize, f64) {
    let (mut best, mut bd, mut bi, mut bt) = (f64::INFINITY, 0.0, 0, 0.0);
    for (i, w) in path.windows(2).enumerate() {
        let ab = w[1] - w[0];
        let t = ((p - w[0]).dot(ab) / ab.norm2()).clamp(0.0, 1.0);
        let d = (p - (w[0] + ab * t)).norm();
        if d < best {
            best = d;
            bd = ab.cross(p - w[0]) / ab.norm();
            bi = i;
            bt = t;
        }
    }
    let ab = path[bi + 1] - path[bi];
    let e = wrap(psi - ab.y.atan2(ab.x));
    (bd, e, bi, bt)
}

fn wrap(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * std::f64::consts::PI);
    if r > std::f64::consts::PI {
        r -= 2.0 * std::f64::consts::PI;
    }
    r
}

/// Whether `p` lies beside the polyline (its projection between the two ends), or before its
/// start by at most [`REACH`] (an ego in the junction the lane leaves from).
fn beside(path: &[V2], p: V2) -> bool {
    let (a, b) = (path[0], path[path.len() - 1]);
    let (d0, d1) = (path[1] - a, b - path[path.len() - 2]);
    (p - a).dot(d0) >= -REACH * d0.norm() && (p - b).dot(d1) <= 0.0
}

/// Only lanes whose centre line is within this distance of the ego are returned to (m).
pub const REACH: f64 = 10.0;

/// The lane to return to: beside the ego, within [`REACH`] of it and roughly along its heading,
/// the nearest centre line (a lane blocked ahead, its safe speed below 5 m/s, counting a lane
/// width farther). A lane of `route` (the route still ahead) if there is one; else any lane of
/// the network, from which SUMO routes the ego back to its route (`on_route` false).
pub fn choose(net: &Net, route: &[String], p: V2, psi: f64, z: &[f64], length: f64, around: &[Obstacle]) -> Option<Target> {
    let on_route = route
        .iter()
        .enumerate()
        .flat_map(|(k, edge)| net.lanes_of(edge).map(move |l| (Some(k), l)));
    let elsewhere = net.lanes.iter().filter(|l| !route.contains(&l.edge)).map(|l| (None, l));
    let (k, l) = nearest(on_route, p, psi, z, length, around).or_else(|| nearest(elsewhere, p, psi, z, length, around))?;
    let mut path = l.shape.clone();
    // on the route: continued along its next edges (the lane of the same index, or the last)
    for next in k.map_or(&[][..], |k| &route[k + 1..]).iter().take(3) {
        let lanes: Vec<_> = net.lanes_of(next).filter(|x| x.kind == LaneKind::Normal).collect();
        if let Some(n) = lanes.iter().find(|x| x.index == l.index).or(lanes.last()) {
            path.extend(n.shape.iter().copied());
        }
    }
    Some(Target {
        lane: l.id.clone(),
        edge: l.edge.clone(),
        path,
        speed_limit: l.speed,
        on_route: k.is_some(),
    })
}

/// The best of `lanes` (each with its index on the route, if it is on it) by [`choose`]'s rule.
fn nearest<'a>(
    lanes: impl Iterator<Item = (Option<usize>, &'a NetLane)>,
    p: V2,
    psi: f64,
    z: &[f64],
    length: f64,
    around: &[Obstacle],
) -> Option<(Option<usize>, &'a NetLane)> {
    let mut best: Option<(f64, Option<usize>, &NetLane)> = None;
    for (k, l) in lanes.filter(|(_, l)| l.kind == LaneKind::Normal && l.allows("passenger")) {
        let (d, e, _, _) = offset(&l.shape, p, psi);
        if d.abs() > REACH || e.abs() > 1.0 || !beside(&l.shape, p) {
            continue;
        }
        let probe = Target {
            lane: l.id.clone(),
            edge: l.edge.clone(),
            path: l.shape.clone(),
            speed_limit: l.speed,
            on_route: k.is_some(),
        };
        let blocked = safe_speed_on(&probe, z, length, around) < 5.0;
        let score = d.abs() + 2.0 * e.abs() + if blocked { l.width } else { 0.0 };
        if best.as_ref().is_none_or(|(s, _, _)| score < *s) {
            best = Some((score, k, l));
        }
    }
    best.map(|(_, k, l)| (k, l))
}

/// The speed to return at: the lane's limit, less behind a vehicle ahead on the lane (the speed
/// from which the ego stops within the gap at [`SAFE_DECEL`], the leader braking as hard).
pub fn safe_speed(target: &Target, z: &[f64], length: f64, around: &[Obstacle]) -> f64 {
    safe_speed_on(target, z, length, around)
}

fn safe_speed_on(target: &Target, z: &[f64], length: f64, around: &[Obstacle]) -> f64 {
    let p = v2(z[0], z[1]);
    let (_, _, i, _) = offset(&target.path, p, z[2]);
    let dir = target.path[i + 1] - target.path[i];
    let (c, s) = (dir.x / dir.norm(), dir.y / dir.norm());
    let mut v = target.speed_limit;
    for o in around {
        // ahead of the ego along the lane, and on the lane
        let (dx, dy) = (o.state[0] - z[0], o.state[1] - z[1]);
        let ahead = dx * c + dy * s;
        let (side, _, _, _) = offset(&target.path, v2(o.state[0], o.state[1]), o.state[2]);
        if ahead > 0.0 && side.abs() < 0.5 * (o.width + 1.8) + 0.3 {
            let gap = ahead - 0.5 * (length + o.length);
            // its speed along the ego's heading, and what the gap allows
            let lead = (o.state[3] * (o.state[2].cos() * c + o.state[2].sin() * s)).max(0.0);
            v = v.min((lead * lead + 2.0 * SAFE_DECEL * (gap - STANDSTILL_GAP).max(0.0)).sqrt());
        }
    }
    v.max(0.0)
}

/// Pure pursuit of the path at speed `v_ref`: the model's inputs, within its bounds.
pub fn track(model: &AnyModel, z: &[f64], target: &Target, v_ref: f64) -> [f64; NU] {
    let (p, psi, u) = (v2(z[0], z[1]), z[2], z[3].max(0.0));
    let look = (0.8 * u).clamp(4.0, 20.0);
    let (_, _, i, t) = offset(&target.path, p, psi);
    // the point `look` m ahead along the path from the ego's projection
    let mut rest = look;
    let mut q = target.path[i] + (target.path[i + 1] - target.path[i]) * t;
    let mut j = i + 1;
    loop {
        let seg = target.path[j] - q;
        let len = seg.norm();
        if len >= rest || j + 1 >= target.path.len() {
            q = q + seg * (rest / len.max(1e-9));
            break;
        }
        rest -= len;
        q = target.path[j];
        j += 1;
    }
    let d = q - p;
    let alpha = wrap(d.y.atan2(d.x) - psi);
    let kappa = 2.0 * alpha.sin() / d.norm().max(1e-6);
    // brake firmly towards a lower safe speed, accelerate gently towards a higher one
    let gain = if v_ref < u { 4.0 } else { 1.0 };
    let a = (gain * (v_ref - u)).clamp(DECEL, ACCEL);
    let (lo, hi) = model.input_bounds();
    let u_cmd = match model {
        AnyModel::Unicycle(_) => [u * kappa, a],
        AnyModel::Bicycle(b) => [b.params.m * a, (kappa * (b.params.lf + b.params.lr)).atan()],
    };
    [u_cmd[0].clamp(lo[0], hi[0]), u_cmd[1].clamp(lo[1], hi[1])]
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecam_core::model::Unicycle;

    #[test]
    fn pure_pursuit_brings_the_ego_back_to_the_lane_centre() {
        let target = Target {
            lane: "l".into(),
            edge: "e".into(),
            path: vec![v2(0.0, 1.8), v2(1000.0, 1.8)],
            speed_limit: 20.0,
            on_route: true,
        };
        let model = AnyModel::Unicycle(Unicycle::default());
        // 1.7 m off the centre, heading 0.2 rad away from it, too fast
        let mut z = vec![0.0, 3.5, 0.2, 30.0];
        for _ in 0..400 {
            let u = track(&model, &z, &target, safe_speed(&target, &z, 4.5, &[]));
            model.rk4(&mut z, &u, 0.05, 10);
        }
        let (d, e, _, _) = offset(&target.path, v2(z[0], z[1]), z[2]);
        assert!(d.abs() < 0.05 && e.abs() < 0.01, "offset {d}, heading error {e}");
        assert!((z[3] - 20.0).abs() < 0.1, "speed {}", z[3]);
        // behind a stopped car: stops short of it
        let stopped = Obstacle {
            state: [z[0] + 120.0, 1.8, 0.0, 0.0],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        };
        for _ in 0..400 {
            let u = track(&model, &z, &target, safe_speed(&target, &z, 4.5, std::slice::from_ref(&stopped)));
            model.rk4(&mut z, &u, 0.05, 10);
        }
        let gap = stopped.state[0] - z[0] - 4.5;
        assert!(gap > 1.0 && z[3] < 0.5, "gap {gap} m at {} m/s", z[3]);
    }

    /// Two parallel roads 50 m apart, the route on the first: an ego near the route returns to
    /// it; one near the other road only returns to that one (SUMO routes it back from there);
    /// one near neither, or before a lane by more than the reach, returns to none.
    #[test]
    fn the_lane_returned_to_is_near_the_route_or_else_any_near_lane() {
        let net = Net::from_xml(
            r#"<net>
<edge id="a"><lane id="a_0" index="0" speed="13.9" length="200" shape="0,0 200,0"/></edge>
<edge id="b"><lane id="b_0" index="0" speed="13.9" length="200" shape="0,50 200,50"/></edge>
</net>"#,
            std::path::Path::new("two-roads.net.xml"),
        )
        .expect("net");
        let route = vec!["a".to_string()];
        let at = |x: f64, y: f64| choose(&net, &route, v2(x, y), 0.0, &[x, y, 0.0, 10.0], 4.5, &[]);
        let near_route = at(50.0, 4.0).expect("a lane near the route");
        assert_eq!((near_route.lane.as_str(), near_route.on_route), ("a_0", true));
        let elsewhere = at(50.0, 47.0).expect("a lane near the ego");
        assert_eq!((elsewhere.lane.as_str(), elsewhere.on_route), ("b_0", false));
        assert_eq!(at(50.0, 25.0), None, "no lane within {REACH} m");
        // in the junction before a lane's start: that lane; farther before it: none
        assert_eq!(at(-5.0, 1.0).map(|t| t.lane), Some("a_0".to_string()));
        assert_eq!(at(-15.0, 1.0), None);
        // heading against both roads: none
        assert_eq!(choose(&net, &route, v2(50.0, 1.0), 3.0, &[50.0, 1.0, 3.0, 10.0], 4.5, &[]), None);
    }
}
