//! Output paths, checked before anything runs, and report directories written whole.
//!
//! Every file is written through `ecam_core::output::write_atomic` (a temporary sibling,
//! renamed over the target). A report directory is written into a temporary sibling directory
//! and moved into place when complete: a kill or an error leaves either the old report or the
//! new one, never new figures beside an old `report.md`.

use crate::error::StudyError;
use ecam_core::output::temp_sibling;
use std::fs;
use std::path::{Path, PathBuf};

/// Whether `a` and `b` name the same place, however spelt (through links, `.` and `..`; see
/// [`resolved`]).
fn same_file(a: &Path, b: &Path) -> bool {
    resolved(a) == resolved(b)
}

/// The directory `path` is written in ("." for a bare file name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Create the parent directory of `path` and prove that a file can be created in it.
fn check_writable(flag: &str, path: &Path) -> Result<(), StudyError> {
    let dir = parent_of(path);
    if dir.is_file() {
        return Err(StudyError::path(
            flag,
            path,
            format!("{} is a file, not a directory", dir.display()),
        ));
    }
    fs::create_dir_all(dir).map_err(|e| StudyError::path(flag, path, format!("cannot create directory {}: {e}", dir.display())))?;
    // the probe is the temporary sibling the atomic writer will use
    let probe = temp_sibling(path);
    let _ = fs::remove_file(&probe);
    fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| StudyError::path(flag, path, format!("cannot write in {}: {e}", dir.display())))?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

/// Check a study's outputs before anything runs: the JSON (`--json`) as [`check_file`], the
/// report directory (`--report`, with the main file of its kind) as [`check_dir`], and the
/// JSON not inside the report directory, which the report replaces as a whole.
pub fn check_outputs(json: Option<&Path>, report: Option<(&Path, &str)>, inputs: &[PathBuf]) -> Result<(), StudyError> {
    if let (Some(j), Some((d, _))) = (json, report) {
        if resolved(j).starts_with(resolved(d)) {
            return Err(StudyError::path(
                "--json",
                j,
                format!(
                    "is inside --report {}, which the report replaces as a whole: put the JSON beside the report",
                    d.display()
                ),
            ));
        }
    }
    if let Some(j) = json {
        check_file("--json", j, inputs)?;
    }
    if let Some((d, main)) = report {
        check_dir("--report", d, main, inputs)?;
    }
    Ok(())
}

/// Check that a command's output files (`(flag, path)`) are all different places, however
/// their paths are spelt: the last one written would replace the others.
pub fn check_apart(outputs: &[(&str, &Path)]) -> Result<(), StudyError> {
    let paths: Vec<&Path> = outputs.iter().map(|(_, p)| *p).collect();
    match first_repeat(&paths) {
        None => Ok(()),
        Some((i, earlier)) => Err(StudyError::path(
            outputs[i].0,
            outputs[i].1,
            format!("is also given as {}; each output needs a file of its own", outputs[earlier].0),
        )),
    }
}

/// The first of `paths` that names the same place as an earlier one ([`same_file`]): its index
/// and the earlier one's.
pub(crate) fn first_repeat<P: AsRef<Path>>(paths: &[P]) -> Option<(usize, usize)> {
    (0..paths.len()).find_map(|i| {
        paths[..i]
            .iter()
            .position(|p| same_file(p.as_ref(), paths[i].as_ref()))
            .map(|earlier| (i, earlier))
    })
}

/// Check the JSON Lines file a study streams its records to (`--jsonl` of `python -m
/// ecam.distributed`) before anything runs, beside the study's outputs: not the `json` file
/// (which the JSON written at the end would overwrite the records with), not inside the
/// `report` directory (which the report replaces as a whole, deleting them), and as
/// [`check_file`] (not a directory, none of `inputs`, writable).
pub fn check_stream(flag: &str, path: &Path, json: Option<&Path>, report: Option<&Path>, inputs: &[PathBuf]) -> Result<(), StudyError> {
    if let Some(j) = json.filter(|j| same_file(path, j)) {
        return Err(StudyError::path(
            flag,
            path,
            format!(
                "is also --json {}, which the study's JSON overwrites at the end: give the records a file of their own",
                j.display()
            ),
        ));
    }
    if let Some(d) = report.filter(|d| resolved(path).starts_with(resolved(d))) {
        return Err(StudyError::path(
            flag,
            path,
            format!(
                "is inside --report {}, which the report replaces as a whole, deleting the records: put the JSON Lines file beside the report",
                d.display()
            ),
        ));
    }
    check_file(flag, path, inputs)
}

/// Whether two lists of files name the same files in the same order, however their paths are
/// spelt (`./mine.toml`, an absolute path, through a link).
pub fn same_files(a: &[PathBuf], b: &[PathBuf]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same_file(x, y))
}

/// `path` absolute, its deepest existing ancestor with the links resolved (so that two paths
/// to one place compare equal whether or not they exist yet).
fn resolved(path: &Path) -> PathBuf {
    use std::path::Component;
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let parts: Vec<Component> = abs.components().collect();
    let mut k = parts.len();
    while k > 0 && !parts[..k].iter().collect::<PathBuf>().exists() {
        k -= 1;
    }
    let base: PathBuf = parts[..k].iter().collect();
    let mut out = fs::canonicalize(&base).unwrap_or(base);
    // the rest does not exist, so holds no link: its `..` are lexical
    for c in &parts[k..] {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// Check an output file given as `flag` before anything runs: not a directory, not one of
/// the command's `inputs`, and writable.
pub fn check_file(flag: &str, path: &Path, inputs: &[PathBuf]) -> Result<(), StudyError> {
    if path.is_dir() {
        return Err(StudyError::path(flag, path, "is a directory; give a file name"));
    }
    if let Some(input) = inputs.iter().find(|i| same_file(path, i)) {
        return Err(StudyError::path(
            flag,
            path,
            format!("is an input of this command ({}); refusing to overwrite it", input.display()),
        ));
    }
    check_writable(flag, path)
}

/// The file [`write_dir`] puts in every report directory: what marks a directory as an earlier
/// report, which a new report may replace as a whole.
pub const REPORT_STAMP: &str = ".ecam-report";

/// Check a report directory given as `flag` before anything runs. It may be new, empty, or an
/// earlier report of the same kind (holding [`REPORT_STAMP`] and `main_file`), which is then
/// replaced as a whole; a file, a directory of other things, the working directory or one
/// above it, or one holding an input is refused.
pub fn check_dir(flag: &str, dir: &Path, main_file: &str, inputs: &[PathBuf]) -> Result<(), StudyError> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(StudyError::path(flag, dir, "is a file; the report needs a directory"));
        }
        let full = fs::canonicalize(dir).map_err(|e| StudyError::path(flag, dir, e.to_string()))?;
        if std::env::current_dir().is_ok_and(|cwd| fs::canonicalize(cwd).is_ok_and(|cwd| cwd.starts_with(&full))) {
            return Err(StudyError::path(
                flag,
                dir,
                "is the working directory or holds it; the report replaces its directory as a whole: choose a new one",
            ));
        }
        if let Some(i) = inputs.iter().find(|i| fs::canonicalize(i).is_ok_and(|i| i.starts_with(&full))) {
            return Err(StudyError::path(
                flag,
                dir,
                format!("holds an input of this command ({})", i.display()),
            ));
        }
        let empty = fs::read_dir(dir)
            .map_err(|e| StudyError::path(flag, dir, e.to_string()))?
            .next()
            .is_none();
        let earlier_report = dir.join(REPORT_STAMP).is_file() && dir.join(main_file).is_file();
        if !(empty || earlier_report) {
            return Err(StudyError::path(
                flag,
                dir,
                format!("exists and is not an earlier report of this kind (no {REPORT_STAMP} and {main_file}); the report replaces its directory as a whole: choose a new or empty one"),
            ));
        }
    }
    check_writable(flag, dir)
}

/// Write the report directory `dir`: `fill` writes every file into a fresh temporary sibling
/// directory, which then replaces `dir` (the old report is moved aside and removed only once
/// the new one is in place). On an error `dir` is left as it was.
pub fn write_dir<T>(dir: &Path, fill: impl FnOnce(&Path) -> Result<T, StudyError>) -> Result<T, StudyError> {
    ecam_core::output::remove_stale_siblings(dir, &["tmp"]);
    let tmp = temp_sibling(dir);
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(StudyError::io(&tmp, "cannot remove"))?;
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(StudyError::io(parent, "cannot create directory"))?;
    }
    fs::create_dir(&tmp).map_err(StudyError::io(&tmp, "cannot create directory"))?;
    let stamp = "A report written by ecam: a new report of the same kind replaces this directory as a whole.\n";
    let result = write_text(&tmp, REPORT_STAMP, stamp).and_then(|()| fill(&tmp)).and_then(|value| {
        let old = old_sibling(dir);
        let moved = dir.exists();
        if moved {
            fs::rename(dir, &old).map_err(StudyError::io(dir, "cannot move the old report aside"))?;
        }
        if let Err(e) = fs::rename(&tmp, dir) {
            // the old report goes back where it was (or stays named in the error)
            if moved && fs::rename(&old, dir).is_err() {
                return Err(StudyError::io(
                    &old,
                    "cannot move the new report into place, and the old one is left here",
                )(e));
            }
            return Err(StudyError::io(dir, "cannot move the new report into place")(e));
        }
        if moved {
            fs::remove_dir_all(&old).map_err(StudyError::io(&old, "cannot remove the old report"))?;
        }
        Ok(value)
    });
    if result.is_err() {
        let _ = fs::remove_dir_all(&tmp);
    }
    result
}

/// Write `text` as `name` in the directory `dir` (a report being filled), atomically.
pub fn write_text(dir: &Path, name: &str, text: &str) -> Result<(), StudyError> {
    let p = dir.join(name);
    ecam_core::output::write_atomic(&p, text).map_err(StudyError::io(p, "cannot write"))
}

/// Write `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), StudyError> {
    let text = serde_json::to_vec_pretty(value).map_err(|e| StudyError::Io {
        path: path.to_path_buf(),
        what: "cannot serialise",
        source: e.into(),
    })?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(StudyError::io(dir, "cannot create directory"))?;
    }
    ecam_core::output::write_atomic(path, text).map_err(StudyError::io(path, "cannot write"))
}

/// Where the old report waits while the new one moves in (`.name.old-<pid>`).
fn old_sibling(dir: &Path) -> PathBuf {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    dir.with_file_name(format!(".{name}.old-{}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecam_core::output::write_atomic;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ecam-study-output-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).expect("scratch dir");
        d
    }

    /// File lists compare by place: a path spelt through `.`, `..` or absolutely is the same
    /// file, whether or not it exists yet; order and length count.
    #[test]
    fn file_lists_compare_by_place() {
        let d = scratch("same-files");
        fs::write(d.join("a.toml"), "").expect("write");
        let (a, b) = (d.join("a.toml"), d.join("b.toml"));
        let spelt = |p: &Path| d.join(".").join("x").join("..").join(p.file_name().expect("name"));
        assert!(same_files(&[a.clone(), b.clone()], &[spelt(&a), spelt(&b)]));
        assert!(!same_files(&[a.clone(), b.clone()], &[b.clone(), a.clone()]));
        assert!(!same_files(std::slice::from_ref(&a), &[a.clone(), b]));
        assert!(!same_files(&[a], &[]));
        fs::remove_dir_all(&d).expect("clean");
    }

    fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = fs::read_dir(dir)
            .expect("dir")
            .map(|e| {
                let e = e.expect("entry");
                (e.file_name().to_string_lossy().into_owned(), fs::read(e.path()).expect("file"))
            })
            .collect();
        v.sort();
        v
    }

    /// A report that fails half-way (a figure written, then an error) leaves the old report
    /// exactly as it was and no temporary directory; a complete one replaces it whole.
    #[test]
    fn a_failed_report_leaves_the_old_one_and_a_complete_one_replaces_it() {
        let root = scratch("dir");
        let dir = root.join("report");
        write_dir(&dir, |d| {
            write_atomic(&d.join("report.md"), "old").map_err(StudyError::io(d, "cannot write"))?;
            write_atomic(&d.join("a.png"), "old figure").map_err(StudyError::io(d, "cannot write"))
        })
        .map_err(|e| e.to_string())
        .expect("first report");
        let before = listing(&dir);
        let failed = write_dir(&dir, |d| {
            write_atomic(&d.join("a.png"), "").map_err(StudyError::io(d, "cannot write"))?;
            Err::<(), _>(StudyError::invalid("test", "fails half-way"))
        });
        assert!(failed.is_err());
        assert_eq!(listing(&dir), before);
        write_dir(&dir, |d| {
            write_atomic(&d.join("report.md"), "new").map_err(StudyError::io(d, "cannot write"))
        })
        .map_err(|e| e.to_string())
        .expect("second report");
        assert!(dir.join(REPORT_STAMP).is_file(), "every report is stamped");
        let names: Vec<String> = listing(&dir).into_iter().map(|(n, _)| n).collect();
        assert_eq!(names, [REPORT_STAMP, "report.md"]);
        assert_eq!(fs::read(dir.join("report.md")).expect("report"), b"new");
        // nothing but the report is left beside it
        let names: Vec<String> = fs::read_dir(&root)
            .expect("root")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["report"]);
        fs::remove_dir_all(&root).ok();
    }

    #[test]
    fn outputs_that_are_inputs_files_or_foreign_directories_are_refused() {
        let root = scratch("check");
        let input = root.join("case.toml");
        fs::write(&input, "x").expect("write");
        let inputs = vec![input.clone()];
        let e = check_file("--json", &input, &inputs).expect_err("an input").to_string();
        assert!(e.contains("--json") && e.contains("is an input"), "{e}");
        assert!(check_file("--json", &root.join("new/out.json"), &inputs).is_ok());
        let e = check_file("--json", &root, &inputs).expect_err("a directory").to_string();
        assert!(e.contains("is a directory"), "{e}");
        let e = check_file("--plot", &input.join("x.png"), &inputs)
            .expect_err("under a file")
            .to_string();
        assert!(e.contains("is a file, not a directory"), "{e}");
        let e = check_dir("--report", &input, "report.md", &inputs).expect_err("a file").to_string();
        assert!(e.contains("is a file"), "{e}");
        let e = check_dir("--report", &root, "report.md", &inputs)
            .expect_err("holds inputs")
            .to_string();
        assert!(e.contains("holds an input"), "{e}");
        let other = root.join("notes");
        fs::create_dir_all(&other).expect("dir");
        fs::write(other.join("mine.txt"), "keep").expect("write");
        let e = check_dir("--report", &other, "report.md", &inputs)
            .expect_err("foreign")
            .to_string();
        assert!(e.contains("not an earlier report"), "{e}");
        fs::write(other.join("report.md"), "old report").expect("write");
        let e = check_dir("--report", &other, "report.md", &inputs)
            .expect_err("a report.md of one's own is not a report")
            .to_string();
        assert!(e.contains("not an earlier report") && e.contains(REPORT_STAMP), "{e}");
        fs::write(other.join(REPORT_STAMP), "").expect("write");
        assert!(check_dir("--report", &other, "report.md", &inputs).is_ok());
        let (a, b) = (root.join("out.json"), root.join("sub/../out.json"));
        let e = check_apart(&[("--json", &a), ("--plot", &b)]).expect_err("one file").to_string();
        assert!(e.contains("--plot") && e.contains("also given as --json"), "{e}");
        assert!(check_apart(&[("--json", &a), ("--plot", &root.join("out.png"))]).is_ok());
        let e = check_dir("--report", &std::env::current_dir().expect("cwd"), "report.md", &[])
            .expect_err("the working directory")
            .to_string();
        assert!(e.contains("working directory"), "{e}");
        fs::remove_dir_all(&root).ok();
    }
}
