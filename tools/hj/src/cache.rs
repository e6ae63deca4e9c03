//! On-disk value functions.
//!
//! Layout (little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `ECAMHJV\0` |
//! | 4 | format version (u32) |
//! | 8 | header length L (u64) |
//! | L | header: UTF-8 JSON `{ "spec": Spec, "input_hash": "16 hex", "build": BuildInfo, "created_by": "ecam-hj x.y.z" }` |
//! | 4·N | the values, f32, row-major over the grid (last dimension fastest), N = Π n_i |
//!
//! A reader states the [`Spec`] it needs; the file is rejected (with the differing fields named)
//! when the magic, version, hash, spec or data length do not match — a stale or foreign cache is
//! never silently used.

use crate::error::HjError;
use crate::interp::ValueFn;
use crate::problems::{BuildInfo, Spec, FORMAT_VERSION};
use ecam_core::output::write_atomic;
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"ECAMHJV\0";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    pub spec: Spec,
    pub input_hash: String,
    pub build: BuildInfo,
    pub created_by: String,
}

fn cache_error(path: &Path, why: impl Into<String>) -> HjError {
    HjError::Cache {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

/// Write a value function with its header (atomically: a kill or a full disk leaves the old file).
pub fn write(path: &Path, spec: &Spec, build: &BuildInfo, v: &ValueFn) -> Result<(), HjError> {
    if v.grid != spec.grid || v.data.len() != spec.grid.len() {
        return Err(cache_error(path, "the values do not match the spec's grid"));
    }
    let header = Header {
        spec: spec.clone(),
        input_hash: spec.hash(),
        build: build.clone(),
        created_by: format!("ecam-hj {}", env!("CARGO_PKG_VERSION")),
    };
    let h = serde_json::to_vec(&header).map_err(|e| cache_error(path, format!("header: {e}")))?;
    let mut buf = Vec::with_capacity(20 + h.len() + 4 * v.data.len());
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    buf.extend_from_slice(&(h.len() as u64).to_le_bytes());
    buf.extend_from_slice(&h);
    for x in &v.data {
        buf.extend_from_slice(&x.to_le_bytes());
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| HjError::Io { path, source }
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    write_atomic(path, &buf).map_err(io(path))
}

/// The default cache directory (relative to the working directory).
pub const DEFAULT_CACHE: &str = "target/hj-cache";

/// The command that builds the cache holding `path` (`--out` unless it is the default cache).
fn build_command(path: &Path) -> String {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) if d != Path::new(DEFAULT_CACHE) => format!("`ecam hj build --out {}`", d.display()),
        _ => "`ecam hj build`".into(),
    }
}

/// Read only the header.
pub fn read_header(path: &Path) -> Result<Header, HjError> {
    let bad = |why: String| cache_error(path, why);
    let build = build_command(path);
    let mut f = std::fs::File::open(path).map_err(|e| bad(format!("cannot open: {e} (build it with {build})")))?;
    let mut pre = [0u8; 20];
    f.read_exact(&mut pre).map_err(|e| bad(format!("truncated header: {e}")))?;
    if &pre[..8] != MAGIC {
        return Err(bad("not an ecam HJ value function (bad magic)".into()));
    }
    let ver = u32::from_le_bytes([pre[8], pre[9], pre[10], pre[11]]);
    if ver != FORMAT_VERSION {
        return Err(bad(format!(
            "format version {ver}, this build reads {FORMAT_VERSION}: rebuild with {build}"
        )));
    }
    let hl = header_length(&pre).ok_or_else(|| bad("bad header length".into()))?;
    if hl > 1 << 24 {
        return Err(bad(format!("header length {hl} is implausible")));
    }
    let mut h = vec![0u8; hl];
    f.read_exact(&mut h).map_err(|e| bad(format!("truncated header: {e}")))?;
    serde_json::from_slice(&h).map_err(|e| bad(format!("header: {e}")))
}

/// The header length stored in the file's first 20 bytes.
fn header_length(pre: &[u8]) -> Option<usize> {
    Some(u64::from_le_bytes(pre.get(12..20)?.try_into().ok()?) as usize)
}

/// Read a value function, requiring it to have been built for `expected`.
pub fn read(path: &Path, expected: &Spec) -> Result<(Header, ValueFn), HjError> {
    let bad = |why: String| cache_error(path, why);
    let build = build_command(path);
    let header = read_header(path)?;
    if header.input_hash != header.spec.hash() {
        return Err(bad(format!(
            "header hash {} does not match its own spec ({}): corrupt or written by another version; rebuild with {build}",
            header.input_hash,
            header.spec.hash()
        )));
    }
    if header.spec != *expected {
        return Err(bad(format!(
            "stale or foreign cache: built for a different problem ({}); rebuild with {build}",
            diff(&header.spec, expected)
        )));
    }
    let bytes = std::fs::read(path).map_err(|source| HjError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let hl = header_length(&bytes).ok_or_else(|| bad("bad header".into()))?;
    let body = bytes.get(20 + hl..).unwrap_or_default();
    let n = expected.grid.len();
    if body.len() != 4 * n {
        return Err(bad(format!(
            "{} data bytes, expected {} for the {} grid",
            body.len(),
            4 * n,
            expected.grid.shape_string()
        )));
    }
    let data: Vec<f32> = body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        return Err(bad(format!("value {i} is not finite")));
    }
    Ok((header, ValueFn::new(expected.grid.clone(), data)?))
}

/// The top-level spec fields that differ, as "field: file … vs expected …".
fn diff(a: &Spec, b: &Spec) -> String {
    let (ja, jb) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    let mut out = vec![];
    if let (Some(ma), Some(mb)) = (ja.as_object(), jb.as_object()) {
        for (k, va) in ma {
            let vb = mb.get(k).cloned().unwrap_or_default();
            if *va != vb {
                out.push(format!("{k}: file has {va}, expected {vb}"));
            }
        }
    }
    out.join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems::{build, default_settings, Kind};
    use crate::systems::{InputBox, Road4d};

    fn spec() -> Spec {
        Spec {
            kind: Kind::RoadHalfPlane,
            grid: Road4d::grid_with(&[6, 9, 8, 6]),
            ego_inputs: InputBox::from_unicycle(&ecam_core::model::Unicycle::default()),
            obstacle_inputs: None,
            ego_size: [4.5, 1.8],
            obstacle_size: None,
            settings: default_settings(),
            horizon: 0.1,
        }
    }

    #[test]
    fn round_trip_and_stale_caches_are_rejected() {
        let s = spec();
        let (v, info) = build(&s, &mut |_, _| {}).expect("build");
        let dir = std::env::temp_dir().join(format!("ecam-hj-cache-{}", std::process::id()));
        let p = dir.join("t.hjv");
        write(&p, &s, &info, &v).expect("write");
        let (h, r) = read(&p, &s).expect("read");
        assert_eq!(r.data, v.data);
        assert_eq!(h.input_hash, s.hash());
        // a different horizon: rejected, naming the field
        let mut other = s.clone();
        other.horizon = 0.2;
        let e = read(&p, &other).expect_err("stale").to_string();
        assert!(e.contains("horizon") && e.contains("stale"), "{e}");
        // a foreign file
        std::fs::write(dir.join("x.hjv"), b"hello world, not a cache").expect("write");
        assert!(read(&dir.join("x.hjv"), &s).expect_err("foreign").to_string().contains("magic"));
        // a truncated body
        let bytes = std::fs::read(&p).expect("read");
        std::fs::write(&p, &bytes[..bytes.len() - 4]).expect("write");
        assert!(read(&p, &s).expect_err("truncated").to_string().contains("data bytes"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
