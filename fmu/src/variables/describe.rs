//! What is generated from a variable table: `modelDescription.xml`, `documentation/index.html`
//! and the Markdown tables of `docs/fmu.md`.

use super::{Causality, InitialDependencies, Start, Table, Type, Variability};
use crate::machine::LOG_CATEGORIES;
use std::fmt::Write as _;

/// Units used by the tables: name and SI base-unit exponents (kg, m, s, A, rad).
const UNITS: &[(&str, [i32; 5])] = &[
    ("1", [0, 0, 0, 0, 0]),
    ("m", [0, 1, 0, 0, 0]),
    ("s", [0, 0, 1, 0, 0]),
    ("rad", [0, 0, 0, 0, 1]),
    ("m/s", [0, 1, -1, 0, 0]),
    ("rad/s", [0, 0, -1, 0, 1]),
    ("m/s2", [0, 1, -2, 0, 0]),
    ("N", [1, 1, -2, 0, 0]),
    ("N/rad", [1, 1, -2, 0, -1]),
    ("kg", [1, 0, 0, 0, 0]),
    ("kg.m2", [1, 2, 0, 0, 0]),
    ("C", [0, 0, 1, 1, 0]),
    ("C/m", [0, -1, 1, 1, 0]),
    ("1/m2", [0, -2, 0, 0, 0]),
];

/// The units a table may use.
pub fn known_unit(u: &str) -> bool {
    UNITS.iter().any(|(n, _)| *n == u)
}

/// Escape text for an XML attribute.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

fn fmt_real(x: f64) -> String {
    // Rust's shortest round-trip representation; integral values get no exponent
    format!("{x:?}")
}

fn causality_str(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability_str(v: Variability) -> &'static str {
    match v {
        Variability::Fixed => "fixed",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn type_str(t: Type) -> &'static str {
    match t {
        Type::Real => "Real",
        Type::Integer => "Integer",
        Type::Boolean => "Boolean",
        Type::String => "String",
    }
}

fn start_str(s: &Start) -> Option<String> {
    match s {
        Start::None => None,
        Start::Real(x) => Some(fmt_real(*x)),
        Start::Integer(i) => Some(i.to_string()),
        Start::Boolean(b) => Some(b.to_string()),
        Start::String(s) => Some(s.clone()),
    }
}

/// The 1-based indices an output depends on in initialization mode.
fn initial_dependencies(t: &Table, d: &InitialDependencies) -> Vec<usize> {
    match d {
        InitialDependencies::NotAnOutput => vec![],
        InitialDependencies::On(v) => {
            let mut v: Vec<usize> = v.iter().map(|i| i + 1).collect();
            v.sort_unstable();
            v
        }
        InitialDependencies::AllKnowns => (0..t.vars.len())
            .filter(|&i| t.vars[i].causality != Causality::Output)
            .map(|i| i + 1)
            .collect(),
    }
}

/// `modelDescription.xml` of a table.
pub fn model_description(t: &Table) -> String {
    let id = t.model_identifier;
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{id}" guid="{}" description="{}" author="ecam developers" version="{}" generationTool="ecam-fmu {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        t.guid,
        xml_escape(t.description),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{id}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>"#
    );
    let _ = writeln!(x, "  <UnitDefinitions>");
    for (name, e) in UNITS.iter().filter(|u| t.vars.iter().any(|v| v.unit == Some(u.0))) {
        let mut attrs = String::new();
        for (k, n) in ["kg", "m", "s", "A", "rad"].iter().zip(e) {
            if *n != 0 {
                let _ = write!(attrs, r#" {k}="{n}""#);
            }
        }
        let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit{attrs}/></Unit>"#, xml_escape(name));
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
    let _ = writeln!(x, "  <LogCategories>");
    for (c, d) in LOG_CATEGORIES {
        let _ = writeln!(x, r#"    <Category name="{c}" description="{}"/>"#, xml_escape(d));
    }
    let _ = writeln!(x, "  </LogCategories>");
    let _ = writeln!(x, r#"  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.05"/>"#);
    let _ = writeln!(x, "  <ModelVariables>");
    for (i, v) in t.vars.iter().enumerate() {
        let _ = writeln!(x, "    <!-- index {} -->", i + 1);
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{}" variability="{}">"#,
            xml_escape(&v.name),
            v.vr,
            xml_escape(&v.description),
            causality_str(v.causality),
            variability_str(v.variability),
        );
        let mut attrs = String::new();
        if let Some(s) = start_str(&v.start) {
            let _ = write!(attrs, r#" start="{}""#, xml_escape(&s));
        }
        if let Some(u) = v.unit {
            let _ = write!(attrs, r#" unit="{}""#, xml_escape(u));
        }
        for (k, b) in [("min", v.min), ("max", v.max)] {
            if let Some(b) = b {
                let s = if v.ty == Type::Integer {
                    format!("{}", b as i64)
                } else {
                    fmt_real(b)
                };
                let _ = write!(attrs, r#" {k}="{s}""#);
            }
        }
        let _ = writeln!(x, "      <{}{attrs}/>", type_str(v.ty));
        let _ = writeln!(x, "    </ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outs: Vec<usize> = (0..t.vars.len()).filter(|&i| t.vars[i].causality == Causality::Output).collect();
    // at communication points every output is computed in fmi2DoStep: no direct feedthrough
    let _ = writeln!(x, "    <Outputs>");
    for i in &outs {
        let _ = writeln!(x, r#"      <Unknown index="{}" dependencies=""/>"#, i + 1);
    }
    let _ = writeln!(x, "    </Outputs>");
    let _ = writeln!(x, "    <InitialUnknowns>");
    for &i in &outs {
        let deps: Vec<String> = initial_dependencies(t, &t.vars[i].initial_dependencies)
            .iter()
            .map(|d| d.to_string())
            .collect();
        let _ = writeln!(x, r#"      <Unknown index="{}" dependencies="{}"/>"#, i + 1, deps.join(" "));
    }
    let _ = writeln!(x, "    </InitialUnknowns>");
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// A table as Markdown (for docs/fmu.md).
pub fn markdown_table(t: &Table) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| vr | name | type | causality | variability | unit | start | range | description |"
    );
    let _ = writeln!(s, "|---:|---|---|---|---|---|---|---|---|");
    for v in &t.vars {
        let range = match (v.min, v.max) {
            (None, None) => String::new(),
            (a, b) => format!(
                "[{}, {}]",
                a.map(|x| format!("{x}")).unwrap_or_else(|| "-inf".into()),
                b.map(|x| format!("{x}")).unwrap_or_else(|| "inf".into())
            ),
        };
        let start = match &v.start {
            Start::String(s) if s.is_empty() => "\"\"".to_string(),
            s => start_str(s).unwrap_or_default(),
        };
        let _ = writeln!(
            s,
            "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} |",
            v.vr,
            v.name,
            type_str(v.ty),
            causality_str(v.causality),
            variability_str(v.variability),
            v.unit.unwrap_or(""),
            start,
            range,
            v.description.replace('|', "\\|")
        );
    }
    s
}

/// `documentation/index.html` of a table.
pub fn documentation_html(t: &Table) -> String {
    let mut s = String::new();
    let id = t.model_identifier;
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{id}</title></head><body>\n<h1>{id}</h1>\n<p>{}</p>\n<p>GUID {}</p>",
        xml_escape(t.description),
        t.guid
    );
    let _ = writeln!(s, "<p>{}</p>", xml_escape(t.semantics));
    let _ = writeln!(
        s,
        "<table border=\"1\"><tr><th>vr</th><th>name</th><th>type</th><th>causality</th><th>variability</th><th>unit</th><th>start</th><th>description</th></tr>"
    );
    for v in &t.vars {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            v.vr,
            xml_escape(&v.name),
            type_str(v.ty),
            causality_str(v.causality),
            variability_str(v.variability),
            v.unit.unwrap_or(""),
            xml_escape(&start_str(&v.start).unwrap_or_default()),
            xml_escape(&v.description)
        );
    }
    let _ = writeln!(s, "</table>\n<p>See docs/fmu.md in the ecam repository.</p>\n</body></html>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping() {
        assert_eq!(xml_escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        assert_eq!(fmt_real(0.05), "0.05");
        assert_eq!(fmt_real(1000.0), "1000.0");
    }
}
