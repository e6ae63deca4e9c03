//! What the CLI's end-to-end tests share: the `ecam` binary run in the repository, scratch
//! directories, and a time limit.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The repository's root (the tests run the binary there).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `ecam` binary, run in the repository's root.
pub fn ecam() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ecam"));
    c.current_dir(repo());
    c
}

mod scratch;
pub use scratch::Scratch;

/// A fresh scratch directory named `name` for one test (removed when the test passes).
pub fn scratch(name: &str) -> Scratch {
    Scratch::new("ecam-cli", name)
}

/// Run `cmd`, failing the test if it takes longer than `limit` (a hang or an unbounded run).
pub fn within(mut cmd: Command, limit: Duration) -> Output {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("runs");
    let t0 = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("still running after {limit:?}: {cmd:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// The flags of the quickest campaign of the tests: scenario 8, unicycle, protection on.
pub const SCENARIO_8: [&str; 9] = [
    "campaign",
    "--scenarios",
    "8",
    "--model",
    "unicycle",
    "--protection",
    "on",
    "--no-bound",
    "--quiet",
];
