//! Collision detection of the closed loop: each ego against the obstacles, the road and the
//! other egos, with the contact region and whether it touches the driver zone.

use super::outcome::{Hit, Outcome};
use crate::geometry::{Contact, Pose};
use crate::scene::{ego_contact, EgoBody, Obstacle, Road, Touched};

/// Collision check of the ego at `z` against obstacles and road. Returns the hit, the
/// contact region's centroid and whether the region touches the driver zone.
pub fn check_collision(z: &[f64], obstacles: &[Obstacle], body: &EgoBody, road: &Road) -> Option<(Hit, [f64; 2], bool)> {
    let c = ego_contact(body, Pose::new(z[0], z[1], z[2]), obstacles.iter().map(|o| o.corners()), road)?;
    let hit = match c.with {
        Touched::Obstacle(index) => Hit::Obstacle { index },
        Touched::Road(index) => Hit::Road { index },
    };
    Some((hit, c.contact.centroid, c.driver_zone))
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
