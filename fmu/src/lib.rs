//! ecam's FMI 2.0 Co-Simulation FMUs, from one cdylib:
//!
//! - `ecam_controller`: the APF+MPC controller of ecam-core (inputs: the egos' and the
//!   obstacles' states; outputs: the first control of the plan, the predicted next state,
//!   energies, status), for one ego or, with `n_egos` > 1, several planned jointly;
//! - `ecam_vehicle`: the plant (unicycle or dynamic bicycle integrated by RK4).
//!
//! Layers, as the Modelica Reference-FMUs separate `fmi2Functions.c`/`cosimulation.c` from
//! each model's code:
//! - [`ffi`]: the 34 `extern "C"` functions; converts pointers and statuses only (every body
//!   inside `catch_unwind`);
//! - [`instance`]: one generic instance, the FMI 2.0 state machine ([`machine`]), the values,
//!   the checks of every setter and restored FMU state, the FMU states it hands out
//!   ([`snapshot`], in the byte format of [`codec`]);
//! - [`model`]: the trait a model implements (build from parameters, check them with
//!   ecam-core's validation, step, save and restore its memory), and [`models`]: the
//!   controller and the vehicle, each with its variable table ([`variables`]: the one table
//!   from which `modelDescription.xml`, its GUID, the documentation and the value references
//!   all come);
//! - [`kind`]: which models the binary holds; an instance picks its kind from the GUID
//!   passed to `fmi2Instantiate`.
//!
//! Imports go one way: ffi → instance → {snapshot, model, kind} → models → {params,
//! variables, codec, machine}; a test checks that no module imports one that imports it.

pub mod codec;
pub mod ffi;
pub mod instance;
pub mod kind;
pub mod machine;
pub mod model;
pub mod models;
pub mod snapshot;
pub mod variables;

pub use instance::Instance;
pub use kind::FmuKind;
pub use machine::{LifeState, Status};

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};
    use std::path::Path;

    /// The module of a source file (`models/controller/mod.rs` → `models::controller`).
    fn module_of(rel: &Path) -> Vec<String> {
        let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
        if let Some(last) = parts.pop() {
            let stem = last.trim_end_matches(".rs");
            if stem != "mod" && stem != "lib" {
                parts.push(stem.to_string());
            }
        }
        parts
    }

    /// The unit imports are checked between: a top-level module, or a model (`models::x`).
    fn unit(path: &[String]) -> String {
        match path {
            [m, x, ..] if m == "models" => format!("models::{x}"),
            [m, ..] => m.clone(),
            [] => String::new(),
        }
    }

    fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() && !p.ends_with("bin") {
                files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }

    /// Issue 12: `instance.rs` and `snapshot.rs` imported each other. Every `crate::…` and
    /// `super::…` path in the code (comments aside) is an edge between the units of
    /// [`unit`]; the graph must have no cycle.
    #[test]
    fn modules_import_each_other_in_one_direction() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut all = vec![];
        files(&src, &mut all);
        assert!(all.len() > 15, "{} files", all.len());
        let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for f in &all {
            let here = module_of(f.strip_prefix(&src).unwrap_or(f));
            let text = std::fs::read_to_string(f).unwrap_or_default();
            for line in text.lines().filter(|l| !l.trim_start().starts_with("//")) {
                for (key, base) in [("crate::", vec![]), ("super::", here[..here.len().saturating_sub(1)].to_vec())] {
                    for (at, _) in line.match_indices(key) {
                        let rest = &line[at + key.len()..];
                        let mut target = base.clone();
                        target.extend(
                            rest.split("::")
                                .map(|s| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>())
                                .take_while(|s| !s.is_empty() && s.chars().next().is_some_and(|c| c.is_lowercase())),
                        );
                        let (a, b) = (unit(&here), unit(&target));
                        if !a.is_empty() && !b.is_empty() && a != b {
                            edges.entry(a).or_default().insert(b);
                        }
                    }
                }
            }
        }
        assert!(edges.get("instance").is_some_and(|e| e.contains("snapshot")), "{edges:?}");
        // depth-first search for a cycle
        fn visit(n: &str, edges: &BTreeMap<String, BTreeSet<String>>, path: &mut Vec<String>, done: &mut BTreeSet<String>) {
            if let Some(i) = path.iter().position(|p| p == n) {
                panic!("import cycle: {}", path[i..].join(" -> ") + " -> " + n);
            }
            if done.contains(n) {
                return;
            }
            path.push(n.to_string());
            for m in edges.get(n).into_iter().flatten() {
                visit(m, edges, path, done);
            }
            path.pop();
            done.insert(n.to_string());
        }
        let mut done = BTreeSet::new();
        for n in edges.keys() {
            visit(n, &edges, &mut vec![], &mut done);
        }
    }
}
