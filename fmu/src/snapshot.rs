//! The FMU state of `fmi2GetFMUstate`/`fmi2SetFMUstate` and its serialised form: every
//! variable value, the time, the state-machine state and the controller's memory
//! (warm-start plan, curvature memory, damping) or the vehicle's state. The byte format is
//! little-endian with exact f64 bits, so a round trip reproduces a run bit for bit.

use crate::instance::LifeState;
use crate::variables::FmuKind;
use ecam_core::mpc::ControllerMemory;

/// Tag at the start of a serialised state (format version 1).
const TAG: &[u8; 8] = b"ECAMFMU1";

/// A saved FMU state.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub kind: FmuKind,
    pub state: LifeState,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub last_h: f64,
    pub init_dirty: bool,
    pub warned_dt: bool,
    pub reals: Vec<f64>,
    pub ints: Vec<i32>,
    pub bools: Vec<bool>,
    pub strings: Vec<Vec<u8>>,
    /// Whether the model was built (after initialisation).
    pub built: bool,
    pub memory: Option<ControllerMemory>,
    pub z: Vec<f64>,
}

/// A serialised state that could not be read or applied.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SnapshotError(pub String);

impl std::fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[derive(Default)]
struct W(Vec<u8>);

impl W {
    fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    fn b(&mut self, x: bool) {
        self.0.push(x as u8);
    }
    fn len(&mut self, n: usize) {
        self.u64(n as u64);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        for &x in v {
            self.f64(x);
        }
    }
    fn bools(&mut self, v: &[bool]) {
        self.len(v.len());
        for &x in v {
            self.b(x);
        }
    }
    fn arrays<const N: usize>(&mut self, v: &[[f64; N]]) {
        self.len(v.len());
        for a in v {
            for &x in a {
                self.f64(x);
            }
        }
    }
}

struct R<'a> {
    b: &'a [u8],
    at: usize,
}

impl R<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        match end {
            Some(e) => {
                let s = &self.b[self.at..e];
                self.at = e;
                Ok(s)
            }
            None => Err(SnapshotError(format!("serialised state truncated at byte {}", self.at))),
        }
    }
    fn u64(&mut self) -> Result<u64, SnapshotError> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, SnapshotError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn b(&mut self) -> Result<bool, SnapshotError> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            o => Err(SnapshotError(format!("bad boolean {o} at byte {}", self.at - 1))),
        }
    }
    fn len(&mut self) -> Result<usize, SnapshotError> {
        let n = self.u64()?;
        // every element takes at least one byte
        if n as usize > self.b.len() {
            return Err(SnapshotError(format!("bad length {n} at byte {}", self.at - 8)));
        }
        Ok(n as usize)
    }
    fn f64s(&mut self) -> Result<Vec<f64>, SnapshotError> {
        let n = self.len()?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn bools(&mut self) -> Result<Vec<bool>, SnapshotError> {
        let n = self.len()?;
        (0..n).map(|_| self.b()).collect()
    }
    fn arrays<const N: usize>(&mut self) -> Result<Vec<[f64; N]>, SnapshotError> {
        let n = self.len()?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            let mut a = [0.0; N];
            for x in a.iter_mut() {
                *x = self.f64()?;
            }
            v.push(a);
        }
        Ok(v)
    }
}

impl Snapshot {
    pub fn serialize(&self) -> Vec<u8> {
        let mut w = W::default();
        w.0.extend_from_slice(TAG);
        w.0.push(match self.kind {
            FmuKind::Controller => 0,
            FmuKind::Vehicle => 1,
        });
        w.0.push(self.state as u8);
        w.f64(self.time);
        w.f64(self.start_time);
        w.b(self.stop_time.is_some());
        w.f64(self.stop_time.unwrap_or(0.0));
        w.f64(self.last_h);
        w.b(self.init_dirty);
        w.b(self.warned_dt);
        w.f64s(&self.reals);
        w.len(self.ints.len());
        for &i in &self.ints {
            w.u64(i as i64 as u64);
        }
        w.bools(&self.bools);
        w.len(self.strings.len());
        for s in &self.strings {
            w.len(s.len());
            w.0.extend_from_slice(s);
        }
        w.b(self.built);
        w.b(self.memory.is_some());
        if let Some(m) = &self.memory {
            w.arrays(&m.plan);
            w.b(m.has_plan);
            w.b(m.collision_predicted);
            w.f64(m.mu);
            w.arrays(&m.hk);
            w.bools(&m.hk_valid);
            w.arrays(&m.pose_prev);
            w.arrays(&m.g_prev);
            w.b(m.mitigating);
        }
        w.f64s(&self.z);
        w.0
    }

    pub fn deserialize(b: &[u8]) -> Result<Snapshot, SnapshotError> {
        let mut r = R { b, at: 0 };
        if r.take(8)? != TAG {
            return Err(SnapshotError("not a serialised ecam FMU state (bad tag)".into()));
        }
        let kind = match r.take(1)?[0] {
            0 => FmuKind::Controller,
            1 => FmuKind::Vehicle,
            o => return Err(SnapshotError(format!("bad FMU kind {o}"))),
        };
        let sc = r.take(1)?[0];
        let state = LifeState::from_code(sc).ok_or_else(|| SnapshotError(format!("bad state {sc}")))?;
        let time = r.f64()?;
        let start_time = r.f64()?;
        let has_stop = r.b()?;
        let stop = r.f64()?;
        let last_h = r.f64()?;
        let init_dirty = r.b()?;
        let warned_dt = r.b()?;
        let reals = r.f64s()?;
        let n = r.len()?;
        let ints = (0..n).map(|_| r.u64().map(|x| x as i64 as i32)).collect::<Result<Vec<_>, _>>()?;
        let bools = r.bools()?;
        let n = r.len()?;
        let mut strings = Vec::with_capacity(n);
        for _ in 0..n {
            let l = r.len()?;
            strings.push(r.take(l)?.to_vec());
        }
        let built = r.b()?;
        let memory = if r.b()? {
            Some(ControllerMemory {
                plan: r.arrays()?,
                has_plan: r.b()?,
                collision_predicted: r.b()?,
                mu: r.f64()?,
                hk: r.arrays()?,
                hk_valid: r.bools()?,
                pose_prev: r.arrays()?,
                g_prev: r.arrays()?,
                mitigating: r.b()?,
                // one-ego controller: no per-ego modes, no pair blocks
                ..Default::default()
            })
        } else {
            None
        };
        let z = r.f64s()?;
        if r.at != b.len() {
            return Err(SnapshotError(format!(
                "{} trailing bytes after the serialised state",
                b.len() - r.at
            )));
        }
        Ok(Snapshot {
            kind,
            state,
            time,
            start_time,
            stop_time: has_stop.then_some(stop),
            last_h,
            init_dirty,
            warned_dt,
            reals,
            ints,
            bools,
            strings,
            built,
            memory,
            z,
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
            init_dirty: false,
            warned_dt: true,
            reals: vec![1.0 / 3.0, -0.0, 1e-300],
            ints: vec![-1, 7, i32::MAX],
            bools: vec![true, false, true],
            strings: vec![b"a".to_vec(), vec![], b"road.toml".to_vec()],
            built: true,
            memory: Some(ControllerMemory {
                plan: vec![[0.1, 0.2]; 3],
                has_plan: true,
                collision_predicted: false,
                mu: 1e-6,
                hk: vec![[0.5; 9]; 4],
                hk_valid: vec![true, false, true, true],
                pose_prev: vec![[1.0, 2.0, 3.0]; 4],
                g_prev: vec![[4.0, 5.0, 6.0]; 4],
                mitigating: true,
                ..Default::default()
            }),
            z: vec![],
        };
        let b = s.serialize();
        assert_eq!(Snapshot::deserialize(&b), Ok(s));
        assert!(Snapshot::deserialize(&b[..b.len() - 1]).is_err());
        assert!(Snapshot::deserialize(b"garbage!garbage!").is_err());
        let mut long = b.clone();
        long.push(0);
        assert!(Snapshot::deserialize(&long).is_err());
    }
}
