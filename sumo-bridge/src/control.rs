//! The one place where the bridge uses ecam's controller: `CoopController` for every group of
//! egos, a single ego being the group of one (K = 1, step for step the single-ego MPC).
//!
//! A cooperative experiment has one group of all its ecam egos; it runs while the whole group
//! is engaged. An ego engaged outside such a step (a member was handed back or ended) runs alone
//! in a group of its own, the others being obstacles; so does every ego of a non-cooperative
//! experiment.

use ecam_core::model::AnyModel;
use ecam_core::mpc::{CoopController, MpcError, MpcSettings};
use ecam_core::scene::{EgoBody, Obstacle, Road};

/// What the controller needs to know of one ego this step.
#[derive(Debug)]
pub struct EgoInput<'a> {
    /// Index of the ego in the experiment.
    pub index: usize,
    pub state: &'a [f64],
    /// Everything around it, by vehicle id (other egos included).
    pub context: &'a [(String, Obstacle)],
}

/// The input of one ego for the next period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EgoCommand {
    pub index: usize,
    pub u: [f64; 2],
    pub solve_time: f64,
    /// Whether it came from the cooperative group's step.
    pub cooperative: bool,
}

/// The controllers of an experiment.
#[derive(Debug)]
pub struct Controllers {
    model: AnyModel,
    settings: MpcSettings,
    body: EgoBody,
    road: Road,
    /// The cooperative group: its members (ego indices and SUMO ids) and its controller.
    group: Option<(Vec<usize>, Vec<String>, CoopController)>,
    /// Each ego's own controller (made when first needed).
    single: Vec<Option<CoopController>>,
}

impl Controllers {
    /// Controllers for `n` egos; `cooperative` = the egos `members` (with SUMO ids `ids`) form one group.
    pub fn new(
        model: AnyModel,
        settings: MpcSettings,
        body: EgoBody,
        road: Road,
        n: usize,
        cooperative: Option<(Vec<usize>, Vec<String>)>,
    ) -> Result<Self, MpcError> {
        let mut me = Controllers {
            model,
            settings,
            body,
            road,
            group: None,
            single: (0..n).map(|_| None).collect(),
        };
        if let Some((m, ids)) = cooperative.filter(|(m, _)| !m.is_empty()) {
            let c = me.controller(m.len())?;
            me.group = Some((m, ids, c));
        }
        Ok(me)
    }

    /// A controller of `n` egos on the experiment's road.
    fn controller(&self, n: usize) -> Result<CoopController, MpcError> {
        CoopController::new(self.model.clone(), self.settings.clone(), self.body.clone(), self.road.clone(), n)
    }

    /// A new road (the derived one, extended): every controller starts from scratch on it.
    pub fn set_road(&mut self, road: Road) -> Result<(), MpcError> {
        self.road = road;
        if let Some((m, ids, _)) = self.group.take() {
            let c = self.controller(m.len())?;
            self.group = Some((m, ids, c));
        }
        self.single.iter_mut().for_each(|c| *c = None);
        Ok(())
    }

    /// The members of the cooperative group, if there is one.
    pub fn group(&self) -> Option<&[usize]> {
        self.group.as_ref().map(|(m, _, _)| m.as_slice())
    }

    /// An ego left the experiment (collision, vanished): the group, if it was a member, ends and
    /// the others go on alone.
    pub fn drop_ego(&mut self, index: usize) {
        if self.group.as_ref().is_some_and(|(m, _, _)| m.contains(&index)) {
            self.group = None;
        }
    }

    /// An ego is engaged anew: its own controller starts from scratch.
    pub fn engage(&mut self, index: usize) {
        if let Some(c) = self.single[index].as_mut() {
            c.reset();
        }
    }

    fn single(&mut self, index: usize) -> Result<&mut CoopController, MpcError> {
        let c = match self.single[index].take() {
            Some(c) => c,
            None => self.controller(1)?,
        };
        Ok(self.single[index].insert(c))
    }

    /// Inputs of the engaged egos `engaged` (in order): one cooperative step when the whole
    /// group is engaged, each other ego alone.
    pub fn step(&mut self, engaged: &[EgoInput<'_>]) -> Result<Vec<EgoCommand>, MpcError> {
        let mut out = vec![];
        let mut done: Vec<usize> = vec![];
        if let Some((members, ids, ctrl)) = self.group.as_mut() {
            let inputs: Vec<&EgoInput> = members.iter().filter_map(|m| engaged.iter().find(|e| e.index == *m)).collect();
            if inputs.len() == members.len() {
                // everything around the group but its own members, once
                let mut obs: Vec<Obstacle> = vec![];
                let mut seen: Vec<&str> = vec![];
                for e in &inputs {
                    for (id, o) in e.context {
                        if !ids.iter().any(|m| m == id) && !seen.contains(&id.as_str()) {
                            seen.push(id);
                            obs.push(o.clone());
                        }
                    }
                }
                let states: Vec<&[f64]> = inputs.iter().map(|e| e.state).collect();
                let r = ctrl.step(&states, &obs)?;
                for (e, u) in inputs.iter().zip(&r.u) {
                    out.push(EgoCommand {
                        index: e.index,
                        u: *u,
                        solve_time: r.solve.solve_time,
                        cooperative: true,
                    });
                    done.push(e.index);
                }
            }
        }
        for e in engaged.iter().filter(|e| !done.contains(&e.index)) {
            let obs: Vec<Obstacle> = e.context.iter().map(|(_, o)| o.clone()).collect();
            let r = self.single(e.index)?.step(&[e.state], &obs)?;
            out.push(EgoCommand {
                index: e.index,
                u: r.u[0],
                solve_time: r.solve.solve_time,
                cooperative: false,
            });
        }
        Ok(out)
    }
}
