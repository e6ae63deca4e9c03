//! The scenario fuzz target (issue 15; cargo-fuzz needs a nightly toolchain, so this is a
//! seeded random-mutation test, bounded in time): the shipped scenario files with random
//! numbers, lines, bytes and fields changed. Loading never panics, and every file that is
//! accepted builds its controller and runs one control step with finite outputs.

use super::*;
use std::time::{Duration, Instant};

use crate::rng::Rng;

/// One of `xs`, uniformly.
fn pick<'a>(rng: &mut Rng, xs: &[&'a str]) -> &'a str {
    xs[rng.below(xs.len())]
}

/// Byte spans of the numbers in `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (b[i - 1].is_ascii_alphabetic() || b[i - 1] == b'_');
        if starts && !after_word {
            let j = i
                + 1
                + b[i + 1..]
                    .iter()
                    .take_while(|c| c.is_ascii_digit() || b".eE+-_".contains(c))
                    .count();
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Extreme, boundary and ordinary values.
const VALUES: [&str; 24] = [
    "nan", "inf", "-inf", "1e300", "-1e300", "0", "-0.0", "-1", "1", "2", "1e6", "-1e6", "1e-9", "400", "401", "100", "100.5", "0.1",
    "0.05", "30", "3600", "3601", "9.22e18", "1e-320",
];

/// Lines a mutant may gain (fields of every table, some out of place).
const LINES: [&str; 16] = [
    "cooperative = [0]",
    "cooperative = [0, 0]",
    "model = \"bicycle\"",
    "protection = \"off\"",
    "road = \"../highway-2lane/road.toml\"",
    "road = \"\"",
    "[mpc]\nqp = \"riccati\"",
    "[mpc]\nqp = \"clarabel\"",
    "[sim]\nsubsteps = 1",
    "[mpc.charges]\ndriver_penalty = 100.0",
    "[grid]\n[[grid.axis]]\nfield = \"ego.state.3\"\nvalues = [10, 20]",
    "[[obstacle]]\nstate = [30.0, 5.4, 3.14, 10.0]",
    "[[obstacle]]\nstate = [7.0, 5.4, 0.0, 25.0]",
    "[bicycle]\nm = 100.0",
    "[unicycle]\nr_max = 10.0",
    "driver_seat = [2.25, -0.9]",
];

fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut t = text.to_string();
    for _ in 0..1 + rng.below(3) {
        let lines: Vec<&str> = t.lines().collect();
        let n = lines.len().max(1);
        t = match rng.below(8) {
            0..=2 => {
                let spans = numbers(&t);
                if spans.is_empty() {
                    continue;
                }
                let (a, b) = spans[rng.below(spans.len())];
                let old: f64 = t[a..b].replace('_', "").parse().unwrap_or(1.0);
                let new = match rng.below(4) {
                    0 => format!("{:?}", old * 10.0),
                    1 => format!("{:?}", -old),
                    _ => pick(rng, &VALUES).to_string(),
                };
                format!("{}{new}{}", &t[..a], &t[b..])
            }
            3 => {
                let k = rng.below(n);
                lines
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i != k)
                    .map(|(_, l)| *l)
                    .collect::<Vec<_>>()
                    .join("\n")
            }
            4 => {
                let k = rng.below(n);
                let mut l = lines.clone();
                l.insert(k, lines.get(k).copied().unwrap_or(""));
                l.join("\n")
            }
            5 => format!("{t}\n{}\n", pick(rng, &LINES)),
            6 => {
                let mut bytes = t.into_bytes();
                if !bytes.is_empty() {
                    let k = rng.below(bytes.len());
                    let alphabet = b" =[]{}\".,#\n0123456789abcxyz-";
                    bytes[k] = alphabet[rng.below(alphabet.len())];
                }
                String::from_utf8_lossy(&bytes).into_owned()
            }
            _ => {
                let cut = rng.below(t.len() + 1);
                t.char_indices()
                    .map(|(i, _)| i)
                    .find(|i| *i >= cut)
                    .map_or(t.clone(), |i| t[..i].to_string())
            }
        };
    }
    t
}

/// One control step of `case` from its initial state: it must build and give finite outputs.
/// A case that starts in a collision has nothing to control: its run ends at t = 0.
fn step_once(case: &Case, text: &str) {
    let (z, obstacles) = (case.ego_state(), case.obstacles());
    if sim::check_collision(&z, &obstacles, &case.body(), &case.road).is_some() {
        let run = case.run().unwrap_or_else(|e| panic!("accepted but the run fails: {e}\n{text}"));
        assert!(
            matches!(run.outcome, sim::Outcome::Collision { t, .. } if t == 0.0) && run.samples.is_empty(),
            "{:?}\n{text}",
            run.outcome
        );
        return;
    }
    let mut ctrl = case
        .controller()
        .unwrap_or_else(|e| panic!("accepted but no controller: {e}\n{text}"));
    let out = ctrl
        .step(&z, &obstacles)
        .unwrap_or_else(|e| panic!("accepted but the step fails: {e}\n{text}"));
    let finite = out
        .u
        .iter()
        .chain(&out.next_state)
        .chain([&out.cost, &out.energy, &out.energy_next]);
    assert!(
        finite.clone().all(|v| v.is_finite()),
        "non-finite output {:?} / cost {} energy {} {}\n{text}",
        out.u,
        out.cost,
        out.energy,
        out.energy_next
    );
}

#[test]
fn mutated_scenario_files_never_panic_and_accepted_ones_step_finitely() {
    let seeds: Vec<(PathBuf, String)> = super::tests::shipped_scenario_files()
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("scenario file");
            (p, text)
        })
        .collect();
    assert!(!seeds.is_empty());
    // longer or other runs: ECAM_FUZZ_SECS=600 ECAM_FUZZ_SEED=7 cargo test --release -p ecam-core fuzz
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let mut rng = Rng::new(env("ECAM_FUZZ_SEED").unwrap_or(0));
    let secs = env("ECAM_FUZZ_SECS").unwrap_or(4);
    let (t0, budget) = (Instant::now(), Duration::from_secs(secs));
    let (mut tried, mut accepted) = (0, 0);
    while t0.elapsed() < budget && tried < 5000 * secs.max(1) {
        let (path, text) = &seeds[rng.below(seeds.len())];
        let mutant = mutate(text, &mut rng);
        tried += 1;
        let loaded = std::panic::catch_unwind(|| load_str(&mutant, path));
        let cases = match loaded {
            Err(_) => panic!("loading panicked on this mutant of {}:\n{mutant}", path.display()),
            Ok(Err(_)) => continue,
            Ok(Ok(cases)) => cases,
        };
        accepted += 1;
        if let Some(case) = cases.get(rng.below(cases.len().max(1))) {
            step_once(case, &mutant);
        }
    }
    eprintln!(
        "scenario fuzz: {tried} mutants, {accepted} accepted and stepped, {:?}",
        t0.elapsed()
    );
    assert!(tried >= 50 && accepted >= 10, "too few runs: {tried} mutants, {accepted} accepted");
}
