//! The hand-back of an ego to SUMO once its threat is over: the route still ahead of it when
//! ecam took it, the lane it returns to (of that route if one is near, else any lane near it),
//! and the release, with the route SUMO drives it on from there.

use super::*;
use crate::handback;
use ecam_core::geometry::v2;
use ecam_core::model::VehicleModel;

/// How many edges of the route ahead are tried, in order, as the place to rejoin it from a lane
/// off the route (the first that SUMO finds a way to).
const REJOIN_TRIES: usize = 4;

impl Experiment<'_> {
    /// The route still ahead of ego `i` as SUMO has it now (from the edge it is on), kept when
    /// ecam takes it over: the hand-back returns it to that route, not to edges already driven.
    pub(super) fn keep_route_ahead(&mut self, i: usize) -> Result<(), RunError> {
        let id = self.egos[i].id.clone();
        let ahead = self.session.route_of(&id).and_then(|r| Ok((r, self.session.route_index(&id)?)));
        match ahead {
            Ok((route, k)) => {
                let k = usize::try_from(k).unwrap_or(0).min(route.len().saturating_sub(1));
                self.egos[i].route = route[k..].to_vec();
                Ok(())
            }
            Err(err) if err.is_vanished() => Ok(()),
            Err(err) => Err(err.into()),
        }
    }

    /// The lane ego `i` returns to now, if one is near.
    pub(super) fn return_target(&self, i: usize) -> Option<Target> {
        let e = &self.egos[i];
        let around: Vec<Obstacle> = self.obs_of[i].iter().map(|(_, o)| o.clone()).collect();
        handback::choose(&self.net, &e.route, v2(e.z[0], e.z[1]), e.z[2], &e.z, self.body.length, &around)
    }

    /// A returning ego: follow the nearest lane (see [`handback::choose`]); hand it back when it
    /// is on the lane's centre, heading along it.
    pub(super) fn returning(&mut self, i: usize, t: f64) -> Result<(), RunError> {
        if let Some(target) = self.return_target(i) {
            self.egos[i].target = Some(target);
        }
        let Some(target) = self.egos[i].target.clone() else { return Ok(()) };
        let e = &self.egos[i];
        let (d, h, _, _) = handback::offset(&target.path, v2(e.z[0], e.z[1]), e.z[2]);
        if d.abs() <= handback::RELEASE_LATERAL && h.abs() <= handback::RELEASE_HEADING {
            self.release(i, t, &target, d)?;
        }
        Ok(())
    }

    /// An event that the hand-back of ego `i` waits, once per wait.
    pub(super) fn defer(&mut self, i: usize, t: f64, why: String) {
        if !self.egos[i].deferred {
            self.egos[i].deferred = true;
            let id = self.egos[i].id.clone();
            self.event(t, &id, format!("hand-back deferred: {why}"));
        }
    }

    /// The route SUMO is to drive ego `i` on from `edge`: the rest of its route when `edge` is on
    /// it, else SUMO's way from `edge` to one of the next edges of its route, then the rest.
    /// None when there is no way back to it.
    fn route_from(&self, i: usize, edge: &str) -> Result<Option<Vec<String>>, SumoError> {
        let route = &self.egos[i].route;
        if let Some(k) = route.iter().position(|x| x == edge) {
            return Ok(Some(route[k..].to_vec()));
        }
        for (k, to) in route.iter().enumerate().take(REJOIN_TRIES) {
            let way = self.session.find_route(edge, to)?;
            if !way.is_empty() {
                return Ok(Some(way.into_iter().chain(route[k + 1..].iter().cloned()).collect()));
            }
        }
        Ok(None)
    }

    /// Hand ego `i` back to SUMO on `target`'s lane: the route from the edge SUMO has it on
    /// ([`Self::route_from`]; placing with keepRoute=2 may have made SUMO replace its route by
    /// that edge), snapped onto the lane (`moveToXY` keepRoute=1) where the step ends under its
    /// last inputs, SUMO's speed control again.
    /// When SUMO has no way from there back to its route, or refuses, the ego stays with the
    /// bridge (an event).
    fn release(&mut self, i: usize, t: f64, target: &Target, lateral: f64) -> Result<(), RunError> {
        let id = self.egos[i].id.clone();
        let edge = match self.session.road_of(&id) {
            Ok(edge) => edge,
            Err(err) if err.is_vanished() => return Ok(()),
            Err(err) => return Err(err.into()),
        };
        // inside a junction (an internal lane, ":…"): no route starts there; the next edge
        if edge.starts_with(':') {
            self.defer(
                i,
                t,
                format!("SUMO has the ego inside the junction ('{edge}'): it waits for the next edge"),
            );
            return Ok(());
        }
        let rest = match self.route_from(i, &edge) {
            Ok(Some(rest)) => rest,
            Ok(None) => {
                self.defer(
                    i,
                    t,
                    format!("SUMO has the ego on '{edge}' and finds no way from there to its route"),
                );
                return Ok(());
            }
            Err(err) if err.is_vanished() => return Ok(()),
            Err(err) => return Err(err.into()),
        };
        let e = &self.egos[i];
        let (mut z, length, speed) = (e.z.clone(), e.length, e.z[3]);
        // placed where the step ends under the last inputs: SUMO takes the speed of the step
        // from the displacement, so a placement where the ego already is stops it for a step
        // (and SUMO brakes it at its emergency deceleration)
        self.model.rk4(&mut z, &e.u, self.dt, self.substeps);
        let s = &self.session;
        let r = s
            .call("vehicle.setRoute", (id.as_str(), rest.clone()))
            .and_then(|_| place(s, &id, &z, length, 1))
            .and_then(|_| s.call("vehicle.setSpeed", (id.as_str(), -1.0)));
        match r {
            Err(err) if err.is_vanished() => return Ok(()),
            Err(err) => {
                self.defer(i, t, err.to_string());
                return Ok(());
            }
            Ok(()) => {}
        }
        let lane = s.lane_of(&id).unwrap_or_else(|_| target.lane.clone());
        self.cover_route(t, &id, &rest)?;
        let e = &mut self.egos[i];
        e.mode = Mode::Sumo;
        e.target = None;
        e.deferred = false;
        e.route = rest;
        e.releases.push(Release {
            t,
            sumo_t: self.t0_sumo + t,
            lane: lane.clone(),
            lateral,
            speed,
        });
        let back = if target.on_route {
            ""
        } else {
            ", off its route: SUMO routes it back"
        };
        self.event(
            t,
            &id,
            format!("handed back to SUMO on lane {lane} ({lateral:+.2} m off its centre, {speed:.1} m/s{back})"),
        );
        Ok(())
    }
}
