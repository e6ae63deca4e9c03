//! `ecam profile fit | check`: the "paper" parameter profile (ecam_study::profile).

use crate::terminal::say;
use anyhow::Result;
use clap::Subcommand;
use ecam_core::scenario::Profile;
use ecam_study::output::check_file;
use ecam_study::profile::{check, fit, profile_toml, FitGrid, PaperCase};
use std::path::{Path, PathBuf};

#[derive(Subcommand, Debug)]
pub enum ProfileCmd {
    /// Fit the values the paper does not state (vehicle size, the unicycle's input limits) to
    /// its seven published case outcomes: every profile of a grid (4.0–5.0 m × 1.6–1.9 m,
    /// |r| ≤ π/4 … 2 rad/s, a_min −6 … −10, a_max 3 … 6 m/s²) on the seven cases; the best is
    /// printed and, with --write, written as a profile file (minutes on two cores). SIGINT or
    /// SIGTERM (Ctrl-C) tries no new profile: the best of those tried is printed, nothing is
    /// written, and the exit code is 130 (SIGINT) or 143 (SIGTERM).
    Fit {
        /// Write the fitted profile here (e.g. networks/profiles/paper.toml).
        #[arg(long, value_name = "OUT.toml")]
        write: Option<PathBuf>,
        /// The networks folder holding the case files.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
        /// Parallel jobs (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Which of the paper's case outcomes a profile reproduces (NAME: NETWORKS/profiles/NAME.toml;
    /// `defaults`: the case files' own values).
    Check {
        /// The profile: NETWORKS/profiles/NAME.toml (`paper`), or `defaults`.
        name: String,
        /// The networks folder holding the case files and the profiles.
        #[arg(long, default_value = "networks")]
        networks: PathBuf,
    },
}

fn print(matched: &[(PaperCase, bool)]) {
    for (c, ok) in matched {
        say!(
            "  {:26} {:38} {}",
            c.name,
            c.file,
            if *ok { "as the paper" } else { "NOT as the paper" }
        );
    }
    say!("{} of {} as the paper", matched.iter().filter(|(_, ok)| *ok).count(), matched.len());
}

pub fn run(cmd: &ProfileCmd) -> Result<()> {
    match cmd {
        ProfileCmd::Fit { write, networks, jobs } => {
            if let Some(w) = write {
                check_file("--write", w, &[])?;
            }
            // a signal tries no new profile: the best of those tried is printed, not written
            let stop = ecam_batch::Interrupt::catch();
            let f = fit(networks, &FitGrid::default(), jobs.unwrap_or_else(ecam_batch::cores), true, &stop)?;
            say!(
                "best of {} profiles ({} as good; the nearest to the defaults kept): {}",
                f.tried,
                f.as_good,
                f.profile.description
            );
            print(&f.matched);
            if let Some(i) = &f.interrupted {
                return Err(crate::terminal::interrupted(
                    &i.signal,
                    format!(
                        "interrupted by {}: the best above is of the profiles tried, not the fit{}",
                        i.what_ran(f.tried, "profiles"),
                        if write.is_some() { "; --write not written" } else { "" }
                    ),
                ));
            }
            if let Some(w) = write {
                ecam_core::output::write_atomic(w, profile_toml(&f)?)?;
                say!("wrote {}", w.display());
            }
            Ok(())
        }
        ProfileCmd::Check { name, networks } => {
            let profile = (name != "defaults").then(|| Profile::named(networks, name)).transpose()?;
            print(&check(Path::new(networks), profile.as_ref())?);
            Ok(())
        }
    }
}
