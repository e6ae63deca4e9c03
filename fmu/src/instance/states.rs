//! The FMU-state functions of an instance. The states it hands out are owned by the instance
//! (freed by fmi2FreeFMUstate or with the instance); an `fmi2FMUstate` is the address of one
//! of them and is looked up, never dereferenced. A state set or deserialised is validated
//! like a setter's values: every value checked against its variable, the parameters by
//! ecam-core's validation, the model's memory by the model; a refused state changes nothing.

use super::{check_number, Instance};
use crate::codec::FormatError;
use crate::machine::{Call, LifeState, Status};
use crate::model::ModelError;
use crate::snapshot::Snapshot;
use crate::variables::{Causality, Type};

/// An FMU state handed out: the address of the snapshot the instance owns.
pub type StateId = usize;

/// Why a state cannot be applied.
#[derive(Debug, thiserror::Error)]
enum StateError {
    #[error("the state belongs to a {got:?} FMU, this is a {want:?}")]
    Kind {
        got: crate::kind::FmuKind,
        want: crate::kind::FmuKind,
    },
    #[error("the state was taken from an instance in the Fatal state")]
    Fatal,
    #[error("the state has the wrong number of variables")]
    Length,
    #[error("{name} = {value}: {why}")]
    Value { name: String, value: String, why: String },
    #[error("times: start {start}, now {time}, stop {stop:?}, last step {h}: inconsistent")]
    Times { start: f64, time: f64, stop: Option<f64>, h: f64 },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Format(#[from] FormatError),
}

fn id_of(b: &Snapshot) -> StateId {
    b as *const Snapshot as StateId
}

impl Instance {
    fn state_index(&self, id: StateId) -> Option<usize> {
        self.fmu_states.iter().position(|b| id_of(b) == id)
    }

    /// How many FMU states this instance holds (handed out and not freed).
    pub fn live_fmu_states(&self) -> usize {
        self.fmu_states.len()
    }

    /// Keep `snap`: in the state `reuse` if it is one of ours, else in a new one.
    fn keep(&mut self, snap: Snapshot, reuse: Option<StateId>) -> StateId {
        match reuse.and_then(|id| self.state_index(id)) {
            Some(k) => {
                *self.fmu_states[k] = snap;
                id_of(&self.fmu_states[k])
            }
            None => {
                let b = Box::new(snap);
                let id = id_of(&b);
                self.fmu_states.push(b);
                id
            }
        }
    }

    fn check_state_call(&mut self, fname: &str) -> Result<(), Status> {
        if self.check(Call::StateFunctions, fname) {
            Ok(())
        } else {
            Err(Status::Error)
        }
    }

    fn find(&mut self, fname: &str, id: StateId) -> Result<usize, Status> {
        self.state_index(id)
            .ok_or_else(|| self.error(&format!("{fname}: FMUstate is NULL or not a state of this instance")))
    }

    /// fmi2GetFMUstate.
    pub fn get_fmu_state(&mut self, reuse: Option<StateId>) -> Result<StateId, Status> {
        let f = "fmi2GetFMUstate";
        self.check_state_call(f)?;
        let model = self.model.save().map_err(|e| self.error(&format!("{f}: {e}")))?;
        let snap = Snapshot {
            kind: self.kind,
            state: self.state,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            last_h: self.last_h,
            values: self.values.clone(),
            model,
        };
        Ok(self.keep(snap, reuse))
    }

    /// fmi2SetFMUstate.
    pub fn set_fmu_state(&mut self, id: StateId) -> Status {
        let f = "fmi2SetFMUstate";
        if let Err(s) = self.check_state_call(f) {
            return s;
        }
        let snap = match self.find(f, id) {
            Ok(k) => (*self.fmu_states[k]).clone(),
            Err(s) => return s,
        };
        match self.restore(&snap) {
            Ok(()) => Status::Ok,
            Err(e) => self.error(&format!("{f}: {e}")),
        }
    }

    /// fmi2FreeFMUstate.
    pub fn free_fmu_state(&mut self, id: StateId) -> Status {
        let f = "fmi2FreeFMUstate";
        if let Err(s) = self.check_state_call(f) {
            return s;
        }
        match self.find(f, id) {
            Ok(k) => {
                self.fmu_states.swap_remove(k);
                Status::Ok
            }
            Err(s) => s,
        }
    }

    /// fmi2SerializedFMUstateSize / fmi2SerializeFMUstate.
    pub fn serialize_fmu_state(&mut self, fname: &str, id: StateId) -> Result<Vec<u8>, Status> {
        self.check_state_call(fname)?;
        let k = self.find(fname, id)?;
        Ok(self.fmu_states[k].serialize())
    }

    /// fmi2DeSerializeFMUstate: the bytes become a state of this instance (in `reuse` if it
    /// is one). The format is checked here, the values when the state is set.
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8], reuse: Option<StateId>) -> Result<StateId, Status> {
        let f = "fmi2DeSerializeFMUstate";
        self.check_state_call(f)?;
        let snap = Snapshot::deserialize(bytes).map_err(|e| self.error(&format!("{f}: {e}")))?;
        if snap.kind != self.kind {
            let e = StateError::Kind {
                got: snap.kind,
                want: self.kind,
            };
            return Err(self.error(&format!("{f}: {e}")));
        }
        Ok(self.keep(snap, reuse))
    }

    /// Validate `s` like the setters' values and apply it.
    fn restore(&mut self, s: &Snapshot) -> Result<(), StateError> {
        if s.kind != self.kind {
            return Err(StateError::Kind {
                got: s.kind,
                want: self.kind,
            });
        }
        if s.state == LifeState::Fatal {
            return Err(StateError::Fatal);
        }
        let n = self.table.vars.len();
        let v = &s.values;
        if v.reals.len() != n || v.ints.len() != n || v.bools.len() != n || v.strings.len() != n {
            return Err(StateError::Length);
        }
        let times_ok = s.time >= s.start_time
            && s.stop_time
                .is_none_or(|stop| stop >= s.start_time && s.time <= stop + 1e-9 * stop.abs().max(1.0))
            && s.last_h >= 0.0
            && [s.time, s.start_time, s.last_h].iter().all(|x| x.is_finite());
        if !times_ok {
            return Err(StateError::Times {
                start: s.start_time,
                time: s.time,
                stop: s.stop_time,
                h: s.last_h,
            });
        }
        // every input and parameter as a setter checks it (outputs are the model's results)
        let mut params = vec![];
        for (i, var) in self.table.vars.iter().enumerate() {
            if var.causality == Causality::Output {
                continue;
            }
            let (x, shown) = match var.ty {
                Type::Real => (Some(v.reals[i]), v.reals[i].to_string()),
                Type::Integer => (Some(v.ints[i] as f64), v.ints[i].to_string()),
                Type::Boolean | Type::String => (None, String::new()),
            };
            if let Some(Err(why)) = x.map(|x| check_number(var, x)) {
                return Err(StateError::Value {
                    name: var.name.clone(),
                    value: shown,
                    why: why.to_string(),
                });
            }
            if var.causality == Causality::Parameter {
                params.push(i);
            }
        }
        self.model.check_parameters(v, &params).map_err(ModelError::from)?;
        // the model rebuilds itself from the parameters and takes its memory (or refuses it)
        let memory = s.model.clone();
        let values = v.clone();
        self.with_model(|m, _, env| m.restore(&values, env, &memory))?;
        self.values = values;
        self.state = s.state;
        self.time = s.time;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.last_h = s.last_h;
        Ok(())
    }
}
