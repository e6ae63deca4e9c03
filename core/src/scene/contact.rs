//! Where the ego's footprint touches something: an obstacle it overlaps, else the road
//! it leaves, with the contact region and whether it touches the driver zone. The closed
//! loop's collision check and the controller's predicted first contact are this one query.

use super::{EgoBody, Road};
use crate::geometry::{Contact, Pose, V2};

/// What the footprint touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Touched {
    /// The obstacle with this index in the list given.
    Obstacle(usize),
    /// A road boundary, by its index in the road file.
    Road(usize),
}

/// A contact of the ego's footprint.
#[derive(Clone, Debug, PartialEq)]
pub struct EgoContact {
    pub with: Touched,
    pub contact: Contact,
    /// Whether the contact region touches the driver zone.
    pub driver_zone: bool,
}

/// The ego at `pose` against the obstacles' footprints (the first overlapping one whose contact
/// touches the driver zone, else the first overlapping one) and then the road; None when it
/// touches nothing.
pub fn ego_contact(body: &EgoBody, pose: Pose, obstacles: impl IntoIterator<Item = [V2; 4]>, road: &Road) -> Option<EgoContact> {
    ego_contact_of(body, pose, &body.obb(pose).corners(), obstacles, Some(road))
}

/// [`ego_contact`] with the ego's corners (`body.obb(pose).corners()`) already known, and the
/// road left out (`None`) when it is known to be clear.
pub(crate) fn ego_contact_of(
    body: &EgoBody,
    pose: Pose,
    ego: &[V2; 4],
    obstacles: impl IntoIterator<Item = [V2; 4]>,
    road: Option<&Road>,
) -> Option<EgoContact> {
    let ego = *ego;
    let zone = || body.driver_zone(pose);
    // of several obstacles touched at once, one whose contact reaches the driver zone (the
    // driver is hit whatever the obstacles' order), else the first
    let mut first = None;
    for (i, oc) in obstacles.into_iter().enumerate() {
        if let Some(c) = Contact::between(&ego, &oc) {
            let hit = EgoContact {
                with: Touched::Obstacle(i),
                driver_zone: c.touches(&zone()),
                contact: c,
            };
            if hit.driver_zone {
                return Some(hit);
            }
            first = first.or(Some(hit));
        }
    }
    if first.is_some() {
        return first;
    }
    let road = road?;
    let (i, region) = road.first_offroad(&ego)?;
    let c = Contact::of_region(region);
    Some(EgoContact {
        with: Touched::Road(i),
        driver_zone: c.touches(&zone()),
        contact: c,
    })
}
