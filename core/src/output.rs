//! Output files that are never half written: every writer of the workspace (CLI, SUMO bridge,
//! FMU packaging, Python) writes through [`write_atomic`], which writes a temporary sibling,
//! syncs it and renames it over the target. A full disk or a kill leaves the old file intact.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary sibling of `path` used while it is written (`.name.tmp-<pid>` in the same
/// directory, so that the rename stays on one file system).
pub fn temp_sibling(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Remove what killed writers of `path` left beside it: its siblings `.name.<kind>-<pid>`, for
/// each of `kinds` ("tmp": [`temp_sibling`]), whose process no longer runs and that nothing
/// wrote for [`STALE_AFTER`]. A sibling of a running process (another writer of the same file)
/// is kept, and so is a recent one (a writer on another host of a shared file system, whose
/// pid means nothing here); so is every sibling where the processes cannot be told (`/proc`
/// is Linux's).
pub fn remove_stale_siblings(path: &Path, kinds: &[&str]) {
    let (Some(name), Some(dir)) = (path.file_name(), path.parent()) else {
        return;
    };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let prefix = format!(".{}.", name.to_string_lossy());
    let Ok(entries) = fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let sibling = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = sibling.strip_prefix(&prefix) else { continue };
        let stale = kinds.iter().any(|kind| {
            rest.strip_prefix(kind)
                .and_then(|r| r.strip_prefix('-'))
                .and_then(|pid| pid.parse::<u32>().ok())
                .is_some_and(|pid| pid != std::process::id() && has_ended(pid))
        });
        let idle = e.metadata().and_then(|m| m.modified()).ok().and_then(|t| t.elapsed().ok());
        if stale && idle.is_some_and(|d| d >= STALE_AFTER) {
            let p = e.path();
            let _ = if p.is_dir() { fs::remove_dir_all(&p) } else { fs::remove_file(&p) };
        }
    }
}

/// How long a killed writer's temporary sibling is left untouched before a write removes it:
/// far longer than any write takes (a report directory: seconds).
pub const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(600);

/// Whether process `pid` is known to have ended (false where that cannot be told).
fn has_ended(pid: u32) -> bool {
    let proc = Path::new("/proc");
    proc.join("self").exists() && !proc.join(pid.to_string()).exists()
}

/// Write `path` atomically: `fill` writes the content into a temporary sibling, which is
/// flushed, synced and renamed over `path`. On any error the temporary file is removed and
/// `path` is left as it was. Temporary siblings that killed writers left are removed first
/// ([`remove_stale_siblings`]).
pub fn write_atomic_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    remove_stale_siblings(path, &["tmp"]);
    let tmp = temp_sibling(path);
    let result = (|| {
        let mut w = io::BufWriter::new(fs::File::create(&tmp)?);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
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

    /// A write removes the temporary siblings of writers that were killed (no such process:
    /// pids above Linux's largest, 2^22) once they are old, not recent ones, not those of
    /// running writers, nor other files.
    #[test]
    #[cfg(target_os = "linux")]
    fn a_write_removes_what_killed_writers_left() {
        let dir = std::env::temp_dir().join(format!("ecam-output-stale-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("out.json");
        let dead = dir.join(".out.json.tmp-4194305");
        let dead_dir = dir.join(".out.json.tmp-4194306");
        let recent = dir.join(".out.json.tmp-4194307");
        let running = dir.join(format!(".out.json.tmp-{}", std::os::unix::process::parent_id()));
        let others = [
            dir.join(".other.json.tmp-4194305"),
            dir.join(".out.json.tmp-x"),
            dir.join(".out.json.old-4194305"),
        ];
        fs::write(&dead, "half").unwrap();
        fs::create_dir(&dead_dir).unwrap();
        fs::write(dead_dir.join("plot.svg"), "half").unwrap();
        fs::write(&recent, "half, a minute ago").unwrap();
        fs::write(&running, "being written").unwrap();
        for o in &others {
            fs::write(o, "keep").unwrap();
        }
        let age = |p: &Path, ago: u64| {
            let t = std::time::SystemTime::now() - std::time::Duration::from_secs(ago);
            fs::File::open(p).unwrap().set_modified(t).unwrap();
        };
        for p in others.iter().chain([&dead, &dead_dir, &running]) {
            age(p, STALE_AFTER.as_secs() + 60);
        }
        age(&recent, 60);
        write_atomic(&p, "new").unwrap();
        assert!(!dead.exists() && !dead_dir.exists());
        assert!(recent.exists() && running.exists() && others.iter().all(|o| o.exists()));
        assert_eq!(fs::read_to_string(&p).unwrap(), "new");
        fs::remove_dir_all(&dir).unwrap();
    }
}
