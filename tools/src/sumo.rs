//! `ecam sumo ...`: runs the `ecam-sumo` binary (crate `sumo-bridge/`) with the same arguments.
//!
//! The SUMO bridge embeds CPython (pyo3) to call libsumo in process; keeping it in its own binary
//! keeps libpython out of `ecam`, which therefore runs on machines without Python. `ecam-sumo` is
//! looked up beside the `ecam` executable (cargo puts both into the same target directory), then
//! on PATH. See docs/sumo.md.

use std::path::PathBuf;
use std::process::Command;

const BUILD_HINT: &str = "build it with `cargo build --release -p ecam-sumo` (it needs the Python venv: tools/setup-python.sh)";

/// Where `ecam-sumo` is: beside this executable, else on PATH.
fn locate() -> Option<PathBuf> {
    let dir = std::env::current_exe().ok().and_then(|p| p.parent().map(|d| d.to_path_buf()));
    locate_in(dir.as_deref(), std::env::var_os("PATH").as_deref())
}

fn locate_in(beside: Option<&std::path::Path>, path_var: Option<&std::ffi::OsStr>) -> Option<PathBuf> {
    let name = format!("ecam-sumo{}", std::env::consts::EXE_SUFFIX);
    if let Some(p) = beside.map(|d| d.join(&name)).filter(|p| p.is_file()) {
        return Some(p);
    }
    path_var.and_then(|paths| std::env::split_paths(paths).map(|d| d.join(&name)).find(|p| p.is_file()))
}

/// Replace this process by `ecam-sumo ARGS` (Unix), or run it and exit with its exit code.
pub fn exec(args: &[String]) -> anyhow::Result<()> {
    let Some(bin) = locate() else {
        anyhow::bail!(
            "`ecam sumo` needs the ecam-sumo binary, which is not beside {} nor on PATH: {BUILD_HINT}",
            std::env::current_exe()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|_| "ecam".into())
        );
    };
    let mut cmd = Command::new(&bin);
    cmd.args(args);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let e = cmd.exec();
        anyhow::bail!("cannot run {}: {e} ({BUILD_HINT})", bin.display())
    }
    #[cfg(not(unix))]
    {
        let st = cmd
            .status()
            .map_err(|e| anyhow::anyhow!("cannot run {}: {e} ({BUILD_HINT})", bin.display()))?;
        std::process::exit(st.code().unwrap_or(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_binary_beside_then_on_path() {
        let root = std::env::temp_dir().join(format!("ecam-sumo-locate-{}", std::process::id()));
        let (a, b) = (root.join("a"), root.join("b"));
        std::fs::create_dir_all(&a).expect("dir");
        std::fs::create_dir_all(&b).expect("dir");
        let name = format!("ecam-sumo{}", std::env::consts::EXE_SUFFIX);
        assert_eq!(locate_in(Some(&a), Some(b.as_os_str())), None);
        std::fs::write(b.join(&name), "").expect("write");
        assert_eq!(locate_in(Some(&a), Some(b.as_os_str())), Some(b.join(&name)));
        std::fs::write(a.join(&name), "").expect("write");
        assert_eq!(locate_in(Some(&a), Some(b.as_os_str())), Some(a.join(&name)));
        std::fs::remove_dir_all(&root).ok();
    }
}
