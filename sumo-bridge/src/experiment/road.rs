//! The road the MPC and the collision check use when the experiment file gives none: derived
//! from the network around the egos' routes, and extended wherever an ego goes beyond them (an
//! evasive manoeuvre that leaves the route, or the way SUMO routes it back after a hand-back).

use super::*;
use ecam_core::geometry::{v2, V2};

/// The road derived from the network covers this much around the egos' routes (m).
pub const ROAD_WINDOW: f64 = 150.0;

/// The road is extended around a bridge-driven ego once it is closer than this to the edge of
/// the derived part (m): the MPC's horizon and the vehicles around it stay inside.
const ROAD_MARGIN: f64 = 60.0;

impl Experiment<'_> {
    /// The road: the file's, or the one derived from the network within [`ROAD_WINDOW`] of the
    /// egos' routes.
    pub(super) fn derive_road(&mut self) -> Result<(), RunError> {
        if self.loaded.road_given {
            return Ok(());
        }
        let routes: Vec<String> = self.egos.iter().flat_map(|e| e.route.iter().cloned()).collect();
        self.window = RoadWindow {
            points: self.route_points(&routes),
            radius: ROAD_WINDOW,
        };
        self.road = self.net.road("passenger", Some(&self.window))?;
        self.notes.push(format!(
            "road derived from the network: {} boundaries, {} line charges within {ROAD_WINDOW} m of the egos' routes",
            self.road.boundaries.len(),
            self.road.polyline_segments()
        ));
        Ok(())
    }

    /// The points of the centre lines of `route`'s lanes, each edge once (a route may pass one
    /// again, and egos share edges).
    fn route_points(&self, route: &[String]) -> Vec<V2> {
        let mut seen = std::collections::HashSet::new();
        route
            .iter()
            .filter(|edge| seen.insert(edge.as_str()))
            .flat_map(|edge| self.net.lanes_of(edge))
            .flat_map(|l| l.shape.iter().copied())
            .collect()
    }

    /// A derived road also covers the bridge-driven egos with [`ROAD_MARGIN`] to spare.
    pub(super) fn cover_egos(&mut self, t: f64) -> Result<(), RunError> {
        if self.loaded.road_given {
            return Ok(());
        }
        let (ids, out): (Vec<&str>, Vec<V2>) = self
            .egos
            .iter()
            .filter(|e| e.bridge_driven())
            .map(|e| (e.id.as_str(), v2(e.z[0], e.z[1])))
            .filter(|(_, p)| self.window.distance(*p) > ROAD_WINDOW - ROAD_MARGIN)
            .unzip();
        if !out.is_empty() {
            let ids = ids.join(", ");
            self.extend_road(t, &ids, out, "around it")?;
        }
        Ok(())
    }

    /// A derived road also covers `route` (the route SUMO got at a hand-back).
    pub(super) fn cover_route(&mut self, t: f64, id: &str, route: &[String]) -> Result<(), RunError> {
        if self.loaded.road_given {
            return Ok(());
        }
        let new: Vec<V2> = self
            .route_points(route)
            .into_iter()
            .filter(|p| self.window.distance(*p) > 1e-6)
            .collect();
        if !new.is_empty() {
            self.extend_road(t, id, new, "along the route SUMO got")?;
        }
        Ok(())
    }

    /// The road derived again with `points` added to its window (for `vehicle`, an event); the
    /// controllers get it.
    fn extend_road(&mut self, t: f64, vehicle: &str, points: Vec<V2>, why: &str) -> Result<(), RunError> {
        self.window.points.extend(points);
        self.road = self.net.road("passenger", Some(&self.window))?;
        if let Some(c) = self.controllers.as_mut() {
            c.set_road(self.road.clone())?;
        }
        let what = format!(
            "road extended {why}: {} boundaries, {} line charges",
            self.road.boundaries.len(),
            self.road.polyline_segments()
        );
        self.event(t, vehicle, what);
        Ok(())
    }
}
