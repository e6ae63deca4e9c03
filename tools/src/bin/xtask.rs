//! `cargo xtask`: project chores that are not part of the `ecam` tool.
//!
//! - `cargo xtask lint`: `cargo fmt --check` and `cargo clippy --all-targets -- -D warnings`.
//! - `cargo xtask fmu`: build the ecam-fmu cdylib (release) and zip `dist/ecam_controller.fmu`
//!   and `dist/ecam_vehicle.fmu` (by `ecam-fmu-pack`, which generates `modelDescription.xml`
//!   from the same variable table the binary uses).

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

/// `cargo xtask fmu`: build (release) and package both FMUs into `dist/`.
fn fmu() -> bool {
    let root = root();
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let lib = target.join("release").join("libecam_fmu.so");
    let (networks, dist) = (root.join("networks"), root.join("dist"));
    let s = |p: &Path| p.display().to_string();
    run(
        "cargo",
        &["build", "--release", "-p", "ecam-fmu", "--lib", "--bin", "ecam-fmu-pack"],
    ) && run(
        &s(&target.join("release").join("ecam-fmu-pack")),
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
