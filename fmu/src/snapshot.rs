//! The FMU state of `fmi2GetFMUstate`/`fmi2SetFMUstate` and its serialised form: the
//! state-machine state, the times, every variable value and the model's memory (its own
//! bytes, [`crate::model::Model::save`]). A round trip reproduces a run bit for bit. Reading
//! checks the format only; the instance validates the values like a setter's before it
//! applies them.

use crate::codec::{FormatError, Reader, Writer};
use crate::kind::FmuKind;
use crate::machine::LifeState;
use crate::model::Values;
use std::ffi::CString;

/// Tag at the start of a serialised state (format version 2).
const TAG: &[u8; 8] = b"ECAMFMU2";

/// A saved FMU state.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub kind: FmuKind,
    pub state: LifeState,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub last_h: f64,
    pub values: Values,
    /// The model's memory, in the model's own format.
    pub model: Vec<u8>,
}

impl Snapshot {
    pub fn serialize(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.bytes(TAG);
        w.u8(self.kind.code());
        w.u8(self.state as u8);
        w.f64(self.time);
        w.f64(self.start_time);
        w.bool(self.stop_time.is_some());
        w.f64(self.stop_time.unwrap_or(0.0));
        w.f64(self.last_h);
        let v = &self.values;
        w.f64s(&v.reals);
        w.len(v.ints.len());
        for &i in &v.ints {
            w.u64(i as i64 as u64);
        }
        w.bools(&v.bools);
        w.len(v.strings.len());
        for s in &v.strings {
            w.blob(s.to_bytes());
        }
        w.blob(&self.model);
        w.0
    }

    pub fn deserialize(b: &[u8]) -> Result<Snapshot, FormatError> {
        let mut r = Reader::new(b);
        if r.take(8)? != TAG {
            return Err(FormatError("not a serialised ecam FMU state (bad tag)".into()));
        }
        let k = r.u8()?;
        let kind = FmuKind::from_code(k).ok_or_else(|| FormatError(format!("bad FMU kind {k}")))?;
        let sc = r.u8()?;
        let state = LifeState::from_code(sc).ok_or_else(|| FormatError(format!("bad state {sc}")))?;
        let time = r.finite("time")?;
        let start_time = r.finite("start time")?;
        let has_stop = r.bool()?;
        let stop = r.finite("stop time")?;
        let last_h = r.finite("last step size")?;
        let reals = r.f64s()?;
        let n = r.len(8)?;
        let ints = (0..n)
            .map(|_| {
                let x = r.u64()? as i64;
                i32::try_from(x).map_err(|_| FormatError(format!("integer value {x} out of range")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let bools = r.bools()?;
        let n = r.len(8)?;
        let mut strings = Vec::with_capacity(n);
        for _ in 0..n {
            let s = CString::new(r.blob()?).map_err(|_| FormatError("a string value contains NUL".into()))?;
            strings.push(s);
        }
        let model = r.blob()?.to_vec();
        r.end()?;
        Ok(Snapshot {
            kind,
            state,
            time,
            start_time,
            stop_time: has_stop.then_some(stop),
            last_h,
            values: Values {
                reals,
                ints,
                bools,
                strings,
            },
            model,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_rejects_garbage() {
        let s = Snapshot {
            kind: FmuKind::Controller,
            state: LifeState::StepComplete,
            time: 0.1 + 0.2,
            start_time: 0.0,
            stop_time: Some(5.0),
            last_h: 0.05,
            values: Values {
                reals: vec![1.0 / 3.0, -0.0, 1e-300],
                ints: vec![-1, 7, i32::MAX],
                bools: vec![true, false, true],
                strings: vec![c"a".into(), CString::default(), c"road.toml".into()],
            },
            model: vec![1, 2, 3],
        };
        let b = s.serialize();
        assert_eq!(Snapshot::deserialize(&b), Ok(s));
        assert!(Snapshot::deserialize(&b[..b.len() - 1]).is_err());
        assert!(Snapshot::deserialize(b"garbage!garbage!").is_err());
        let mut long = b.clone();
        long.push(0);
        assert!(Snapshot::deserialize(&long).is_err());
        // a non-finite time is refused by the format
        let mut bad = b.clone();
        bad[10..18].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
        assert!(Snapshot::deserialize(&bad).is_err());
    }
}
