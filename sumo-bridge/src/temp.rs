//! Files the bridge makes for itself in the temporary directory (SUMO's error log when the
//! sumocfg names none, a campaign's per-experiment reports when no `--out-dir` keeps them):
//! owned by a guard that removes them however the run ends. A path the user names is never one.

use std::path::{Path, PathBuf};

/// A file or directory of the bridge's own, removed (with its contents) when dropped.
#[derive(Debug)]
pub struct Owned(PathBuf);

impl Owned {
    /// `NAME-PID` (`NAME-PID.EXT` with `ext`) in the system's temporary directory; nothing is
    /// created.
    pub fn in_temp_dir(name: &str, ext: Option<&str>) -> Owned {
        let stem = format!("{name}-{}", std::process::id());
        Owned(std::env::temp_dir().join(match ext {
            Some(e) => format!("{stem}.{e}"),
            None => stem,
        }))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Owned {
    fn drop(&mut self) {
        let _ = if self.0.is_dir() {
            std::fs::remove_dir_all(&self.0)
        } else {
            std::fs::remove_file(&self.0)
        };
    }
}
