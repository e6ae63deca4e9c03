//! `cargo xtask`: project chores that are not part of the `ecam` tool.
//!
//! - `cargo xtask lint`: `cargo fmt --check` and `cargo clippy --all-targets -- -D warnings`.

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
        _ => {
            eprintln!("usage: cargo xtask <task>\n\ntasks:\n  lint    cargo fmt --check, then cargo clippy --all-targets -D warnings");
            ExitCode::from(2)
        }
    }
}
