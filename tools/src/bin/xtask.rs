//! `cargo xtask`: project chores that are not part of the `ecam` tool.
//!
//! - `cargo xtask lint`: `cargo fmt --check` and `cargo clippy --all-targets -- -D warnings`.
//! - `cargo xtask fmu`: build the ecam-fmu cdylib (release, for glibc 2.17 by `cargo zigbuild`,
//!   stripped) and zip `dist/ecam_controller.fmu` and `dist/ecam_vehicle.fmu` (by
//!   `ecam-fmu-pack`, which generates `modelDescription.xml` from the same variable table the
//!   binary uses).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn run(cmd: &str, args: &[&str]) -> bool {
    eprintln!("$ {cmd} {}", args.join(" "));
    match Command::new(cmd).args(args).status() {
        Ok(s) => s.success(),
        Err(e) => {
            eprintln!("error: cannot run {cmd}: {e}");
            false
        }
    }
}

/// The workspace root (this file is tools/src/bin/xtask.rs).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The FMU binary's target: x86_64 Linux with glibc 2.17 (Ubuntu 14.04, RHEL 7 and later), by
/// `cargo zigbuild` with zig from the repo's venv (both pinned in tools/requirements.txt).
const FMU_TRIPLE: &str = "x86_64-unknown-linux-gnu";
const FMU_GLIBC: &str = "2.17";

/// `cargo xtask fmu`: build the cdylib (release, for glibc 2.17, stripped, no build paths in
/// it) and package both FMUs into `dist/`.
fn fmu() -> bool {
    let root = root();
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let out = target.join(FMU_TRIPLE).join("release");
    let (lib, networks, dist) = (out.join("libecam_fmu.so"), root.join("networks"), root.join("dist"));
    let venv_bin = root.join(".venv").join("bin");
    if !venv_bin.join("cargo-zigbuild").is_file() {
        eprintln!(
            "error: {} is missing: run `bash tools/setup-python.sh` (it installs cargo-zigbuild and zig from tools/requirements.txt)",
            venv_bin.join("cargo-zigbuild").display()
        );
        return false;
    }
    let path =
        std::env::join_paths(std::iter::once(venv_bin.clone()).chain(std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())));
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
        .unwrap_or_default();
    // stripped, without debug info, and every source path rewritten (applies to the target's
    // artifacts only: the host's build scripts keep their flags)
    let flags = [
        "-Cstrip=symbols".to_string(),
        "-Cdebuginfo=0".to_string(),
        format!("--remap-path-prefix={}=/ecam", root.display()),
        format!("--remap-path-prefix={}=/cargo", cargo_home.display()),
    ];
    let zig_target = format!("{FMU_TRIPLE}.{FMU_GLIBC}");
    let args = [
        "zigbuild",
        "--release",
        "--target",
        &zig_target,
        "-p",
        "ecam-fmu",
        "--lib",
        "--bin",
        "ecam-fmu-pack",
    ];
    eprintln!("$ cargo {}", args.join(" "));
    let built = Command::new("cargo")
        .args(args)
        .env("PATH", path.unwrap_or_default())
        .env("CARGO_ENCODED_RUSTFLAGS", flags.join("\x1f"))
        .status()
        .map(|s| s.success())
        .unwrap_or_else(|e| {
            eprintln!("error: cannot run cargo zigbuild: {e}");
            false
        });
    let s = |p: &Path| p.display().to_string();
    built
        && run(
            &s(&out.join("ecam-fmu-pack")),
            &["--lib", &s(&lib), "--networks", &s(&networks), "--out", &s(&dist)],
        )
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("lint") => {
            let ok = run("cargo", &["fmt", "--all", "--check"])
                && run("cargo", &["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]);
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Some("fmu") => {
            if fmu() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        _ => {
            eprintln!(
                "usage: cargo xtask <task>\n\ntasks:\n  lint    cargo fmt --check, then cargo clippy --all-targets -D warnings\n  fmu     build and zip dist/ecam_controller.fmu and dist/ecam_vehicle.fmu"
            );
            ExitCode::from(2)
        }
    }
}
