//! The "paper" parameter profile: fit the values the paper does not state (the vehicles' size,
//! the unicycle's input limits) to the paper's seven published case outcomes.
//!
//! The paper (section III.B) describes: the HJ-comparison states of Cases I–III avoided by
//! APF+MPC; their protection-comparison states colliding, Case I's contact off the driver zone;
//! and Case IV avoided by two cooperating egos. [`fit`] runs every profile of a grid on those
//! seven cases and keeps the one matching most of them, the nearest to today's defaults on a tie.

use crate::error::StudyError;
use crate::plan::Interruption;
use ecam_batch::Interrupt;
use ecam_core::model::Unicycle;
use ecam_core::scenario::{self, Case, Profile, Protection};
use ecam_core::scene::EgoBody;
use ecam_core::sim::Outcome;
use serde::Serialize;
use std::path::Path;

/// What the paper reports for a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Expect {
    /// No collision.
    Avoided,
    /// A collision (the protection-comparison states: unavoidable).
    Collision,
    /// A collision whose contact stays off the driver zone.
    CollisionOffDriverZone,
    /// The ego and its `cooperative` obstacles, controlled together, all avoid.
    CooperativeAvoided,
}

/// One published outcome: the case file (under the networks folder) and what the paper reports.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PaperCase {
    pub name: &'static str,
    pub file: &'static str,
    pub expect: Expect,
}

/// The paper's seven case outcomes (unicycle, protection on).
pub const PAPER_CASES: [PaperCase; 7] = [
    PaperCase {
        name: "I, HJ comparison",
        file: "highway-3lane/case-i-hj.toml",
        expect: Expect::Avoided,
    },
    PaperCase {
        name: "II, HJ comparison",
        file: "highway-2lane/case-ii-hj.toml",
        expect: Expect::Avoided,
    },
    PaperCase {
        name: "III, HJ comparison",
        file: "intersection/case-iii-hj.toml",
        expect: Expect::Avoided,
    },
    PaperCase {
        name: "I, protection",
        file: "highway-3lane/case-i.toml",
        expect: Expect::CollisionOffDriverZone,
    },
    PaperCase {
        name: "II, protection",
        file: "highway-2lane/case-ii.toml",
        expect: Expect::Collision,
    },
    PaperCase {
        name: "III, protection",
        file: "intersection/case-iii.toml",
        expect: Expect::Collision,
    },
    PaperCase {
        name: "IV, two cooperating egos",
        file: "highway-2lane/case-iv.toml",
        expect: Expect::CooperativeAvoided,
    },
];

/// Whether `case` (with `profile` applied, if any) ends as the paper reports.
fn matches(networks: &Path, c: &PaperCase, profile: Option<&Profile>) -> Result<bool, StudyError> {
    let mut case: Case = scenario::load(&networks.join(c.file))?.remove(0).with_protection(Protection::On);
    if let Some(p) = profile {
        p.apply(&mut case)?;
    }
    let run_err = |source| StudyError::Run {
        case: case.name.clone(),
        source,
    };
    if c.expect == Expect::CooperativeAvoided {
        return Ok(case.run_cooperative().map_err(run_err)?.all_success());
    }
    let o = case.run().map_err(run_err)?.outcome;
    Ok(match c.expect {
        Expect::Avoided => o.is_success(),
        Expect::Collision => o.is_collision(),
        Expect::CollisionOffDriverZone => matches!(o, Outcome::Collision { driver_zone: false, .. }),
        Expect::CooperativeAvoided => unreachable!("handled above"),
    })
}

/// Each paper case and whether it ends as the paper reports under `profile` (None: the case
/// files' own values).
pub fn check(networks: &Path, profile: Option<&Profile>) -> Result<Vec<(PaperCase, bool)>, StudyError> {
    PAPER_CASES.iter().map(|c| Ok((*c, matches(networks, c, profile)?))).collect()
}

/// The values a fit tries (every combination).
#[derive(Clone, Debug, Serialize)]
pub struct FitGrid {
    pub length: Vec<f64>,
    pub width: Vec<f64>,
    pub r_max: Vec<f64>,
    pub a_min: Vec<f64>,
    pub a_max: Vec<f64>,
}

impl Default for FitGrid {
    /// Physically plausible passenger cars (4.0–5.0 m × 1.6–1.9 m), yaw-rate limits from
    /// today's π/4 to 2 rad/s, decelerations of 6–10 m/s², accelerations of 3–6 m/s².
    fn default() -> Self {
        FitGrid {
            length: vec![4.0, 4.25, 4.5, 4.75, 5.0],
            width: vec![1.6, 1.7, 1.8, 1.9],
            r_max: vec![std::f64::consts::FRAC_PI_4, 1.0, 1.1, 1.2, 1.3, 1.4, 1.6, 1.8, 2.0],
            a_min: vec![-6.0, -8.0, -10.0],
            a_max: vec![3.0, 4.0, 6.0],
        }
    }
}

impl FitGrid {
    /// Every profile of the grid.
    pub fn profiles(&self) -> Vec<Profile> {
        let mut out = vec![];
        for &length in &self.length {
            for &width in &self.width {
                for &r_max in &self.r_max {
                    for &a_min in &self.a_min {
                        for &a_max in &self.a_max {
                            out.push(Profile {
                                name: "paper".into(),
                                description: String::new(),
                                length,
                                width,
                                unicycle: Unicycle { r_max, a_min, a_max },
                            });
                        }
                    }
                }
            }
        }
        out
    }
}

/// How far a profile is from today's defaults (each value relative to a plausible step).
pub fn distance_from_defaults(p: &Profile) -> f64 {
    let (b, u) = (EgoBody::default(), Unicycle::default());
    (p.length - b.length).abs() / 0.5
        + (p.width - b.width).abs() / 0.1
        + (p.unicycle.r_max - u.r_max).abs() / u.r_max
        + (p.unicycle.a_min - u.a_min).abs() / 2.0
        + (p.unicycle.a_max - u.a_max).abs() / 2.0
}

/// A fitted profile and what it matches.
#[derive(Clone, Debug, Serialize)]
pub struct Fit {
    pub profile: Profile,
    pub matched: Vec<(PaperCase, bool)>,
    /// Profiles of the grid tried, and how many matched as many cases.
    pub tried: usize,
    pub as_good: usize,
    /// Set when a signal stopped the fit: the profiles not tried (the fit is then the best of
    /// those tried, not of the grid).
    pub interrupted: Option<Interruption>,
}

/// A profile, how many paper cases it matches, and which.
type Scored<'a> = (usize, &'a Profile, Vec<(PaperCase, bool)>);

/// The grid's profile matching most paper cases, the nearest to the defaults on a tie. Once
/// `stop` is set no new profile is tried: the fit is of those tried
/// ([`Fit::interrupted`]; [`StudyError::Interrupted`] when none was).
pub fn fit(networks: &Path, grid: &FitGrid, jobs: usize, progress: bool, stop: &Interrupt) -> Result<Fit, StudyError> {
    let profiles = grid.profiles();
    let bar = ecam_batch::progress_bar(progress, profiles.len(), "profiles");
    let scores = ecam_batch::par_map_until(jobs, &profiles, &bar, stop, |p| check(networks, Some(p)))?;
    let mut scored: Vec<Scored> = vec![];
    for (p, s) in profiles.iter().zip(scores) {
        if let Some(s) = s {
            let s = s?;
            scored.push((s.iter().filter(|(_, ok)| *ok).count(), p, s));
        }
    }
    let tried = scored.len();
    let interrupted = Interruption::of(stop, profiles.len() - tried);
    if let (Some(i), 0) = (&interrupted, tried) {
        return Err(StudyError::Interrupted { signal: i.signal.clone() });
    }
    let top = scored.iter().map(|s| s.0).max().unwrap_or(0);
    let as_good = scored.iter().filter(|s| s.0 == top).count();
    let (_, best, matched) = scored
        .into_iter()
        .filter(|s| s.0 == top)
        .min_by(|a, b| distance_from_defaults(a.1).total_cmp(&distance_from_defaults(b.1)))
        .ok_or_else(|| StudyError::invalid("the fit grid", "has no profile"))?;
    let mut profile = best.clone();
    let how = match &interrupted {
        None => "fitted by `ecam profile fit` to the paper's case outcomes".to_string(),
        Some(i) => format!("the best of the {tried} profiles tried before {} (not the fit)", i.signal),
    };
    profile.description = format!(
        "{how} ({top} of {} matched): {} m x {} m, |r| <= {} rad/s, a in [{}, {}] m/s^2",
        PAPER_CASES.len(),
        profile.length,
        profile.width,
        profile.unicycle.r_max,
        profile.unicycle.a_min,
        profile.unicycle.a_max
    );
    Ok(Fit {
        profile,
        matched,
        tried,
        as_good,
        interrupted,
    })
}

/// The profile file's text: a header saying where it comes from, then the values.
pub fn profile_toml(fit: &Fit) -> Result<String, StudyError> {
    let body = toml::to_string(&fit.profile).map_err(|e| StudyError::invalid("the fitted profile", e.to_string()))?;
    let mut head = String::from(
        "# The \"paper\" parameter profile (`--profile paper`): the values the paper does not state,\n# written by `ecam profile fit` (do not edit; rerun it). Matched paper cases:\n",
    );
    for (c, ok) in &fit.matched {
        head += &format!(
            "#   {} ({}): {}\n",
            c.name,
            c.file,
            if *ok { "as the paper" } else { "NOT as the paper" }
        );
    }
    Ok(head + &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn networks() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../networks")
    }

    /// The shipped profile is what the fit writes (values and matches), and matches more of
    /// the paper's outcomes than the defaults.
    #[test]
    fn the_shipped_paper_profile_matches_its_record_and_beats_the_defaults() {
        let n = networks();
        let p = Profile::load(&Profile::path(&n, "paper")).expect("the paper profile loads");
        let with = check(&n, Some(&p)).expect("runs");
        let without = check(&n, None).expect("runs");
        let count = |v: &[(PaperCase, bool)]| v.iter().filter(|(_, ok)| *ok).count();
        assert!(count(&with) > count(&without), "{} vs {}", count(&with), count(&without));
        let text = std::fs::read_to_string(Profile::path(&n, "paper")).expect("read");
        for (c, ok) in &with {
            let line = format!("{} ({}): {}", c.name, c.file, if *ok { "as the paper" } else { "NOT as the paper" });
            assert!(text.contains(&line), "the file's record of {} is stale: {line}", c.name);
        }
        // a one-point grid at the shipped values selects them
        let grid = FitGrid {
            length: vec![p.length],
            width: vec![p.width],
            r_max: vec![p.unicycle.r_max],
            a_min: vec![p.unicycle.a_min],
            a_max: vec![p.unicycle.a_max],
        };
        let f = fit(&n, &grid, 1, false, &Interrupt::default()).expect("fits");
        assert!(f.interrupted.is_none());
        // stopped before any profile was tried: no fit, the signal named
        let stop = Interrupt::default();
        stop.raise(15);
        match fit(&n, &grid, 1, false, &stop) {
            Err(StudyError::Interrupted { signal }) => assert_eq!(signal, "SIGTERM"),
            other => panic!("expected Interrupted, got {other:?}"),
        }
        assert_eq!(f.profile.unicycle, p.unicycle);
        assert_eq!((f.profile.length, f.profile.width), (p.length, p.width));
    }
}
