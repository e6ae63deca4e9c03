//! Collision detection of the closed loop: each ego against the obstacles, the road and the
//! other egos, with the contact region and whether it touches the driver zone.

use super::outcome::{Hit, Outcome};
use crate::geometry::{Contact, Pose};
use crate::scene::{EgoBody, Obstacle, Road};

/// Collision check of the ego at `z` against obstacles and road. Returns the hit, the
/// contact region's centroid and whether the region touches the driver zone.
pub fn check_collision(z: &[f64], obstacles: &[Obstacle], body: &EgoBody, road: &Road) -> Option<(Hit, [f64; 2], bool)> {
    let pose = Pose::new(z[0], z[1], z[2]);
    let ego = body.obb(pose).corners();
    let dz = body.driver_zone(pose);
    for (i, o) in obstacles.iter().enumerate() {
        if let Some(c) = Contact::between(&ego, &o.corners()) {
            return Some((Hit::Obstacle { index: i }, c.centroid, c.touches(&dz)));
        }
    }
    let mut regions = road.offroad_regions(&ego);
    if !regions.is_empty() {
        let index = road_index_of(road, &ego).unwrap_or(0);
        let c = Contact::of_region(regions.swap_remove(0));
        return Some((Hit::Road { index }, c.centroid, c.touches(&dz)));
    }
    None
}

/// The first boundary whose single-boundary road sees the ego off-road.
fn road_index_of(road: &Road, ego: &[crate::geometry::V2; 4]) -> Option<usize> {
    for (i, b) in road.boundaries.iter().enumerate() {
        if let Ok(r) = Road::new("probe", vec![b.clone()]) {
            if !r.offroad_regions(ego).is_empty() {
                return Some(i);
            }
        }
    }
    None
}

/// Collisions of all egos at time `t`: (ego, outcome) for every ego in a collision. Obstacle
/// hits name the obstacle by `obstacle_ids[i]` (its index in the scenario); an ego already
/// hitting an obstacle or the road is not reported again for an ego–ego contact.
pub(crate) fn collisions(
    t: f64,
    z: &[Vec<f64>],
    obstacles: &[Obstacle],
    obstacle_ids: &[usize],
    body: &EgoBody,
    road: &Road,
) -> Vec<(usize, Outcome)> {
    let mut out: Vec<(usize, Outcome)> = vec![];
    let poses: Vec<Pose> = z.iter().map(|s| Pose::new(s[0], s[1], s[2])).collect();
    for (e, s) in z.iter().enumerate() {
        if let Some((with, contact, driver_zone)) = check_collision(s, obstacles, body, road) {
            let with = match with {
                Hit::Obstacle { index } => Hit::Obstacle {
                    index: obstacle_ids[index],
                },
                other => other,
            };
            let ego_speed = s[3];
            out.push((
                e,
                Outcome::Collision {
                    t,
                    with,
                    driver_zone,
                    contact,
                    ego_speed,
                },
            ));
        }
    }
    for i in 0..z.len() {
        for j in i + 1..z.len() {
            let (ci, cj) = (body.obb(poses[i]).corners(), body.obb(poses[j]).corners());
            let Some(c) = Contact::between(&ci, &cj) else {
                continue;
            };
            for (me, other) in [(i, j), (j, i)] {
                if out.iter().any(|(e, _)| *e == me) {
                    continue;
                }
                out.push((
                    me,
                    Outcome::Collision {
                        t,
                        with: Hit::Ego { index: other },
                        driver_zone: c.touches(&body.driver_zone(poses[me])),
                        contact: c.centroid,
                        ego_speed: z[me][3],
                    },
                ));
            }
        }
    }
    out
}
