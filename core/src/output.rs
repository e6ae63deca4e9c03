//! Output files that are never half written: every writer of the workspace (CLI, SUMO bridge,
//! FMU packaging, Python) writes through [`write_atomic`], which writes a temporary sibling,
//! syncs it and renames it over the target. A full disk or a kill leaves the old file intact;
//! what a killed writer left beside it is removed by the next write of the same target
//! ([`remove_stale_siblings`]).

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary sibling of `path` used while it is written (`.name.tmp-<pid>` in the same
/// directory, so that the rename stays on one file system).
pub fn temp_sibling(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Write `path` atomically: `fill` writes the content into a temporary sibling, which is
/// flushed, synced and renamed over `path`. On any error the temporary file is removed and
/// `path` is left as it was.
pub fn write_atomic_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let tmp = temp_sibling(path);
    let result = (|| {
        let mut w = io::BufWriter::new(fs::File::create(&tmp)?);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    match result {
        Ok(()) => remove_stale_siblings(path),
        Err(_) => {
            let _ = fs::remove_file(&tmp);
        }
    }
    result
}

/// Remove what writers of `path` that no longer run left beside it: a process killed between
/// creating its temporary sibling and renaming it (a second Ctrl-C, a `kill -9`) leaves
/// `.name.tmp-<pid>` (and a report directory `.name.old-<pid>`). Only where the end of a
/// process can be told (Linux: no `/proc/<pid>`); elsewhere nothing is removed. Best effort:
/// a sibling that cannot be removed stays.
pub fn remove_stale_siblings(path: &Path) {
    let (Some(name), true) = (path.file_name(), Path::new("/proc/self").exists()) else {
        return;
    };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = name.to_string_lossy();
    let prefixes = [format!(".{name}.tmp-"), format!(".{name}.old-")];
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = prefixes.iter().find_map(|p| file.strip_prefix(p.as_str())) else {
            continue;
        };
        let ended = pid
            .parse::<u32>()
            .is_ok_and(|pid| pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists());
        if ended {
            let p = e.path();
            let _ = if p.is_dir() { fs::remove_dir_all(&p) } else { fs::remove_file(&p) };
        }
    }
}

/// Write `bytes` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes.as_ref()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("ecam-output-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("out.json");
        write_atomic(&p, "old").unwrap();
        let err = write_atomic_with(&p, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read_to_string(&p).unwrap(), "old");
        assert!(!temp_sibling(&p).exists());
        write_atomic(&p, "new").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "new");
        fs::remove_dir_all(&dir).unwrap();
    }

    /// A write removes the temporary siblings that killed writers of the same file left, and
    /// keeps those of a process that still runs (pid 1) and of other files.
    #[test]
    #[cfg(target_os = "linux")]
    fn a_write_removes_what_killed_writers_left() {
        let dir = std::env::temp_dir().join(format!("ecam-output-stale-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("out.json");
        // beyond Linux's largest pid (2^22): no such process
        let (dead, alive, other) = (
            dir.join(".out.json.tmp-999999999"),
            dir.join(".out.json.tmp-1"),
            dir.join(".other.json.tmp-999999999"),
        );
        for f in [&dead, &alive, &other] {
            fs::write(f, "half").unwrap();
        }
        fs::create_dir(dir.join(".out.json.old-999999998")).unwrap();
        write_atomic(&p, "new").unwrap();
        assert!(!dead.exists() && !dir.join(".out.json.old-999999998").exists());
        assert!(alive.exists() && other.exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
