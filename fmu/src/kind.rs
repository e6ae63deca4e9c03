//! The FMUs of the shared library: each kind names its model and its variable table. The same
//! binary is shipped under every model identifier; `fmi2Instantiate` picks the kind from the
//! GUID (this is the only place that maps a kind to a model).

use crate::model::Model;
use crate::models::{controller, vehicle};
use crate::variables::describe::markdown_table;
use crate::variables::Table;
use std::fmt::Write as _;

/// Which FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmuKind {
    Controller,
    Vehicle,
}

impl FmuKind {
    pub const ALL: [FmuKind; 2] = [FmuKind::Controller, FmuKind::Vehicle];

    pub fn table(self) -> &'static Table {
        match self {
            FmuKind::Controller => controller::table(),
            FmuKind::Vehicle => vehicle::table(),
        }
    }
    /// A new, unbuilt model of this kind.
    pub fn new_model(self) -> Box<dyn Model> {
        match self {
            FmuKind::Controller => Box::new(controller::ControllerModel::default()),
            FmuKind::Vehicle => Box::new(vehicle::VehicleFmu::default()),
        }
    }
    /// The model identifier (file name of the binary, `binaries/linux64/<id>.so`).
    pub fn model_identifier(self) -> &'static str {
        self.table().model_identifier
    }
    /// The GUID: a hash of the table (and the crate version), formatted as a UUID.
    pub fn guid(self) -> &'static str {
        &self.table().guid
    }
    /// The kind whose GUID this is.
    pub fn from_guid(guid: &str) -> Option<FmuKind> {
        FmuKind::ALL.into_iter().find(|k| k.guid() == guid)
    }
    /// Code in a serialised FMU state.
    pub fn code(self) -> u8 {
        self as u8
    }
    pub fn from_code(c: u8) -> Option<FmuKind> {
        FmuKind::ALL.into_iter().find(|k| k.code() == c)
    }
}

/// The variable tables of every FMU, as in docs/fmu.md (between its GENERATED markers).
pub fn markdown_tables() -> String {
    let mut s = String::new();
    for k in FmuKind::ALL {
        let t = k.table();
        let _ = writeln!(s, "### Variables of `{}`\n\n{}", t.model_identifier, markdown_table(t));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::describe::{known_unit, model_description, xml_escape};
    use crate::variables::{Causality, InitialDependencies, Start, Type};

    #[test]
    fn tables_are_consistent() {
        for k in FmuKind::ALL {
            let t = k.table();
            let mut names: Vec<&str> = t.vars.iter().map(|v| v.name.as_str()).collect();
            names.sort();
            let n = names.len();
            names.dedup();
            assert_eq!(names.len(), n, "{k:?}: duplicate names");
            for (i, v) in t.vars.iter().enumerate() {
                assert_eq!(v.vr as usize, i);
                assert!(!v.description.is_empty(), "{} has no description", v.name);
                if v.ty == Type::Real {
                    let u = v.unit.unwrap_or_else(|| panic!("{} has no unit", v.name));
                    assert!(known_unit(u), "{}: unit {u} is not defined", v.name);
                }
                // start values exactly where FMI 2.0 requires them
                assert_eq!(v.causality != Causality::Output, v.start != Start::None, "{}", v.name);
                assert_eq!(
                    v.causality == Causality::Output,
                    v.initial_dependencies != InitialDependencies::NotAnOutput,
                    "{}",
                    v.name
                );
            }
        }
    }

    #[test]
    fn xml_lists_every_variable_and_declares_the_dependencies() {
        for k in FmuKind::ALL {
            let t = k.table();
            let x = model_description(t);
            assert!(x.contains(&format!("guid=\"{}\"", t.guid)));
            assert!(x.contains(&format!("modelIdentifier=\"{}\"", t.model_identifier)));
            assert_eq!(x.matches("<ScalarVariable ").count(), t.vars.len());
            let outs = t.vars.iter().filter(|v| v.causality == Causality::Output).count();
            assert_eq!(x.matches("<Unknown ").count(), 2 * outs);
            // issue 15: without `dependencies` an output depends on every input (a false
            // algebraic loop between plant and controller); within a step none does
            let (o0, o1) = (x.find("<Outputs>").unwrap_or(0), x.find("</Outputs>").unwrap_or(0));
            assert_eq!(x[o0..o1].matches("dependencies=\"\"").count(), outs, "{k:?}");
            assert!(!x.contains("<Unknown index=\"1\"/>"), "an Unknown without dependencies");
            for v in &t.vars {
                if let Some(u) = v.unit {
                    assert!(x.contains(&format!("<Unit name=\"{}\">", xml_escape(u))), "{u}");
                }
            }
            assert_eq!(x.matches("<ScalarVariable ").count(), x.matches("</ScalarVariable>").count());
            assert!(!x
                .replace("&amp;", "")
                .replace("&lt;", "")
                .replace("&gt;", "")
                .replace("&quot;", "")
                .replace("&apos;", "")
                .contains('&'));
        }
        // the vehicle's state in initialization mode is its initial state x0
        let t = FmuKind::Vehicle.table();
        let x = model_description(t);
        let (xx, x0) = (t.vr("x.X").unwrap_or(0) + 1, t.vr("x0.X").unwrap_or(0) + 1);
        assert!(x.contains(&format!("<Unknown index=\"{xx}\" dependencies=\"{x0}\"/>")), "{x}");
    }

    /// The value references of every FMU as released, model by model: `vr name type
    /// causality` per line (`fmu/value-references.txt`).
    fn released_references() -> String {
        let mut s = String::from("# The value references of the FMUs, as released: `cargo test -p ecam-fmu value_references` checks\n# that each keeps its name, type and causality (importers keep value references across\n# versions). New variables are appended; ECAM_BLESS=1 on that test appends them here.\n");
        for k in FmuKind::ALL {
            let t = k.table();
            let _ = writeln!(s, "[{}]", t.model_identifier);
            for v in &t.vars {
                let _ = writeln!(s, "{} {} {:?} {:?}", v.vr, v.name, v.ty, v.causality);
            }
        }
        s
    }

    /// A variable keeps its value reference, type and causality across versions: new ones are
    /// appended to a table, never put between (that renumbered every later one before).
    #[test]
    fn value_references_keep_their_variables() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("value-references.txt");
        let released = std::fs::read_to_string(&p).unwrap_or_default();
        let now = released_references();
        let lines = |s: &str| -> Vec<String> { s.lines().filter(|l| !l.starts_with('#')).map(str::to_string).collect() };
        let is = lines(&now);
        // every released line is still there, in place: a table only grows at its end
        let mut at = 0;
        for (i, line) in released.lines().enumerate().filter(|(_, l)| !l.starts_with('#')) {
            let line = &line.to_string();
            if line.starts_with('[') {
                at = is
                    .iter()
                    .position(|l| l == line)
                    .unwrap_or_else(|| panic!("{}: the FMU {line} is gone", p.display()));
                continue;
            }
            at += 1;
            let found = is.get(at).filter(|l| !l.starts_with('['));
            assert_eq!(
                found,
                Some(line),
                "{}, line {}: value reference `{line}` changed; declare new variables after every released one",
                p.display(),
                i + 1
            );
        }
        if released != now {
            if std::env::var_os("ECAM_BLESS").is_some() {
                std::fs::write(&p, &now).expect("write value-references.txt");
            } else {
                panic!(
                    "{}: new variables are not listed; run `ECAM_BLESS=1 cargo test -p ecam-fmu value_references` to append them",
                    p.display()
                );
            }
        }
    }

    #[test]
    fn docs_list_every_variable() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/fmu.md");
        let doc = std::fs::read_to_string(&p).unwrap_or_default();
        assert!(
            doc.contains(&markdown_tables()),
            "{}: the generated variable tables are out of date; regenerate them with `ecam-fmu-pack --markdown` (between the GENERATED markers)",
            p.display()
        );
    }

    #[test]
    fn guids_are_distinct_and_identify_the_kind() {
        let (a, b) = (FmuKind::Controller.guid(), FmuKind::Vehicle.guid());
        assert_ne!(a, b);
        assert_eq!(FmuKind::from_guid(a), Some(FmuKind::Controller));
        assert_eq!(FmuKind::from_guid(b), Some(FmuKind::Vehicle));
        assert_eq!(FmuKind::from_guid("{nope}"), None);
        for k in FmuKind::ALL {
            assert_eq!(FmuKind::from_code(k.code()), Some(k));
            assert!(std::ptr::eq(k.new_model().table(), k.table()));
        }
        assert_eq!(FmuKind::Controller.model_identifier(), "ecam_controller");
        assert_eq!(FmuKind::Vehicle.model_identifier(), "ecam_vehicle");
    }
}
