//! Collision detection of the closed loop: each ego against the obstacles, the road and the
//! other egos, with the contact region and whether it touches the driver zone.

use super::outcome::{Hit, Outcome};
use super::policy::Plant;
use crate::geometry::{relative_speed, Contact, Pose};
use crate::model::{AnyModel, VehicleModel};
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

/// The speed of an ego of `model` in state `z` relative to what `hit` names among `obstacles`
/// (m/s; its own speed for the road): [`Outcome::Collision`]'s `relative_speed`. Another ego
/// is not among the obstacles: for an ego–ego contact take [`relative_speed`] of the two egos'
/// velocities instead.
pub fn impact_speed(model: &AnyModel, z: &[f64], obstacles: &[Obstacle], hit: &Hit) -> f64 {
    let other = match *hit {
        Hit::Obstacle { index } => obstacles[index].velocity(),
        _ => [0.0; 2],
    };
    relative_speed(model.velocity(z), other)
}

/// Collisions of all egos at time `t`: (ego, outcome) for every ego in a collision. Obstacle
/// hits name the obstacle by `obstacle_ids[i]` (its index in the scenario); an ego already
/// hitting an obstacle or the road is not reported again for an ego–ego contact.
pub(crate) fn collisions(t: f64, z: &[Vec<f64>], obstacles: &[Obstacle], obstacle_ids: &[usize], plant: &Plant) -> Vec<(usize, Outcome)> {
    let (body, road) = (&plant.body, &plant.road);
    let mut out: Vec<(usize, Outcome)> = vec![];
    let poses: Vec<Pose> = z.iter().map(|s| Pose::new(s[0], s[1], s[2])).collect();
    for (e, s) in z.iter().enumerate() {
        if let Some((with, contact, driver_zone)) = check_collision(s, obstacles, body, road) {
            let relative_speed = impact_speed(&plant.model, s, obstacles, &with);
            let with = match with {
                Hit::Obstacle { index } => Hit::Obstacle {
                    index: obstacle_ids[index],
                },
                other => other,
            };
            out.push((
                e,
                Outcome::Collision {
                    t,
                    with,
                    driver_zone,
                    contact,
                    ego_speed: s[3],
                    relative_speed,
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
                        relative_speed: relative_speed(plant.model.velocity(&z[me]), plant.model.velocity(&z[other])),
                    },
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelKind;

    fn car(x: f64, psi: f64, v: f64) -> Obstacle {
        Obstacle {
            state: [x, 0.0, psi, v],
            inputs: [0.0, 0.0],
            length: 4.5,
            width: 1.8,
            weight: 1.0,
        }
    }

    /// The impact speed is the speed relative to what is hit: the difference of the speeds in
    /// a rear-end, their sum head-on, the ego's own against the road; the same for the
    /// bicycle, whose lateral velocity counts.
    #[test]
    fn impact_speed_is_relative_to_what_is_hit() {
        let model = AnyModel::default_of(ModelKind::Unicycle);
        let ego = [0.0, 0.0, 0.0, 20.0];
        let obstacles = [car(4.0, 0.0, 15.0), car(4.0, std::f64::consts::PI, 10.0)];
        let at = |index| impact_speed(&model, &ego, &obstacles, &Hit::Obstacle { index });
        assert!((at(0) - 5.0).abs() < 1e-9 && (at(1) - 30.0).abs() < 1e-9, "{} {}", at(0), at(1));
        assert!((impact_speed(&model, &ego, &obstacles, &Hit::Road { index: 0 }) - 20.0).abs() < 1e-9);
        let bicycle = AnyModel::default_of(ModelKind::Bicycle);
        let sliding = [0.0, 0.0, 0.0, 20.0, 3.0, 0.0];
        let v = impact_speed(&bicycle, &sliding, &obstacles, &Hit::Obstacle { index: 0 });
        assert!((v - 5.0_f64.hypot(3.0)).abs() < 1e-9, "{v}");
    }
}
